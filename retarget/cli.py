"""``retarget`` command: motion files → HOAP-2 joint trajectories (.npz, .csv or motion library).

    retarget INPUT [-o OUT] [--format npz|csv|motionlib] [--markerset NAME|FILE] [--units U]
             [--up AXIS] [--start S] [--end S] [--rate HZ] [--csv] [--accept-implausible]
             [--workers N] [--engine pool|ray|serial] [--address ADDR] [--timeout S]
             [--force] [--view] [--html FILE]

INPUT is a C3D, TRC or BVH file, or a directory: then every motion file in it is one task of a
batch (``retarget.batch``) on a process pool or on Ray, with a progress bar, a manifest
(``OUT/manifest.jsonl``) and a summary table; a file that fails, crashes its worker or runs
past ``--timeout`` does not stop the others, and a rerun skips the files the manifest has done
with the same content and settings (``--force`` redoes them). Every output is
written atomically, so a failed or interrupted run leaves nothing half-written. Bad input gives
one line naming the file and the problem, and a non-zero exit code. A result the plausibility
gate refuses (``retarget.quality.plausibility``) is not written, its report is printed, and the
exit code is 3 (a batch: 1 if any file failed, else 3 if any was refused, else 0);
``--accept-implausible`` writes it anyway, with the verdict in its report.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from retarget.outputs import FORMAT_SUFFIXES, output_problem, write_output

# Everything heavier (NumPy, the solver's libraries, the process pool, the viewer) is imported
# where it is used, so that ``retarget --help`` starts in a fraction of a second.

MOTION_SUFFIXES = (".c3d", ".trc", ".bvh")
EXIT_FAILED = 1
EXIT_IMPLAUSIBLE = 3
EXIT_INTERRUPTED = 130
BATCH_ENGINES = ("pool", "ray", "serial")
DEFAULT_TIMEOUT_S = 600.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="retarget", description="Retarget human motion capture to HOAP-2 (marker IK).")
    parser.add_argument("input", type=Path, help="a .c3d, .trc or .bvh file, or a directory")
    parser.add_argument("-o", "--output", type=Path,
                        help="output file (file input; default: INPUT's name with the "
                             "format's suffix in the current folder) or output folder "
                             "(directory input; default: ./retargeted)")
    parser.add_argument("--format", choices=tuple(FORMAT_SUFFIXES), default="npz",
                        help="npz: the JointTrajectory archive; csv: one row per frame (time, "
                             "root pose, joint angles); motionlib: an .npz for motion-tracking "
                             "RL code (default: %(default)s)")
    parser.add_argument("--markerset", help="preset name, 'topology' (mapped by the skeleton's "
                                            "structure) or TOML marker-set file (default: the "
                                            "preset that fits the names, else the structure)")
    parser.add_argument("--units", help="length unit of the file, overriding it: m, cm, mm, dm, "
                                        "in, or cmu (CMU's ASF unit, 1/0.45 in)")
    parser.add_argument("--up", help="the file's up axis (x, y, z, -y, ...), overriding it")
    parser.add_argument("--start", type=float, help="start time, s from the first frame")
    parser.add_argument("--end", type=float, help="end time, s from the first frame")
    parser.add_argument("--rate", type=float, help="frame rate, Hz, overriding the file's")
    parser.add_argument("--csv", action="store_true",
                        help="also write OUT with the suffix .csv (as --format csv writes it)")
    parser.add_argument("--accept-implausible", action="store_true",
                        help="write results the plausibility gate refuses (exit 3 otherwise), "
                             "with the verdict in their report")
    parser.add_argument("--workers", type=_process_count, default=min(4, os.cpu_count() or 1),
                        help="directory input: files retargeted at once, on either engine "
                             "(default: %(default)s)")
    parser.add_argument("--engine", choices=BATCH_ENGINES, default="pool",
                        help="directory input: pool (processes on this machine), ray (an "
                             "embedded local Ray, or the cluster at --address) or serial (one "
                             "file after the other, in this process) (default: %(default)s)")
    parser.add_argument("--address", help="--engine ray: join the Ray cluster at ADDR "
                                          "(HOST:6379, or 'auto')")
    parser.add_argument("--timeout", type=_seconds, default=DEFAULT_TIMEOUT_S,
                        help="directory input: a file still running after S seconds is "
                             "stopped and failed (default: %(default)g; serial: reported, "
                             "not enforced)")
    parser.add_argument("--force", action="store_true",
                        help="directory input: redo the files the manifest has done")
    parser.add_argument("--view", action="store_true",
                        help="play the result in a meshcat viewer (file input)")
    parser.add_argument("--html", type=Path,
                        help="write a self-contained HTML replay (file input)")
    return parser


def _process_count(text: str) -> int:
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number of processes") from None
    if count < 1:
        raise argparse.ArgumentTypeError(f"{count} processes; expected 1 or more")
    return count


def _seconds(text: str) -> float:
    try:
        seconds = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not seconds > 0:
        raise argparse.ArgumentTypeError(f"{text} s; expected more than 0")
    return seconds


def _option_problem(args: argparse.Namespace) -> str:
    """The first option that cannot work for INPUT, checked before any file is read ('' if
    none)."""
    if args.units is not None:
        from retarget.conventions import UNITS_OPTION, unit_factor
        from retarget.exceptions import UnitsError

        try:
            unit_factor(args.units, str(args.input), UNITS_OPTION)
        except UnitsError as exc:
            return str(exc)
    if args.markerset is not None:
        from retarget.markerset import TOPOLOGY
        from retarget.presets import PRESETS

        if args.markerset not in (*PRESETS, TOPOLOGY) and not Path(args.markerset).is_file():
            return (f"{args.input}: --markerset {args.markerset}: neither a preset nor a file; "
                    f"presets are {', '.join(PRESETS)}; or {TOPOLOGY} (mapped by the "
                    "skeleton's structure), or a TOML marker-set file")
    return ""


def _file_options(args: argparse.Namespace) -> dict:
    return {"markerset": args.markerset, "units": args.units, "up": args.up,
            "start": args.start, "end": args.end, "rate": args.rate,
            "accept_implausible": args.accept_implausible}


def run_file(args: argparse.Namespace) -> int:
    from hoap2_description.exceptions import Hoap2Error
    from retarget.exceptions import ImplausibleRetargetError, source_line
    from retarget.pipeline import retarget_motion

    suffix = FORMAT_SUFFIXES[args.format]
    output = args.output or Path.cwd() / f"{args.input.stem}{suffix}"
    extension = "." + suffix.rsplit(".", 1)[1]
    if output.suffix != extension:
        print(f"retarget: error: {output}: --format {args.format} writes a file ending in "
              f"{extension}", file=sys.stderr)
        return EXIT_FAILED
    problem = output_problem(output)
    if problem:
        print(f"retarget: error: {output}: cannot write it: {problem}", file=sys.stderr)
        return EXIT_FAILED
    source = str(args.input)
    try:
        run = retarget_motion(args.input, **_file_options(args))
    except ImplausibleRetargetError as exc:
        print(exc.report.table())  # what the gate saw
        print(f"retarget: error: {source_line(source, exc)}", file=sys.stderr)
        return EXIT_IMPLAUSIBLE
    except (Hoap2Error, OSError, ValueError, RuntimeError) as exc:  # RuntimeError: placo QP
        print(f"retarget: error: {source_line(source, exc)}", file=sys.stderr)
        return EXIT_FAILED
    try:
        write_output(run.trajectory, output, args.format, args.csv)
    except OSError as exc:  # the real output's name, not the temporary file's
        problem = output_problem(output) or exc.strerror or type(exc).__name__
        print(f"retarget: error: {source}: cannot write {output}: {problem}", file=sys.stderr)
        return EXIT_FAILED
    except Hoap2Error as exc:
        print(f"retarget: error: {source_line(source, exc)}", file=sys.stderr)
        return EXIT_FAILED
    print(run.report.table())
    csv = output.with_suffix(".csv")
    print(f"wrote {output}" + (f" and {csv}" if args.csv and csv != output else "")
          + ("" if run.report.verdict.plausible
             else " (implausible, kept by --accept-implausible)"))
    if args.html or args.view:
        from hoap2_description.viewer import Viewer

        with Viewer() as viewer:
            show_run(viewer, run)
            if args.html:
                viewer.save_html(args.html)
                print(f"wrote {args.html}")
            if args.view:
                print(f"meshcat viewer: {viewer.url} (Ctrl-C to quit)")
                try:
                    input()
                except (KeyboardInterrupt, EOFError):
                    pass
    return 0


def show_run(viewer, run) -> None:
    """Draw a retargeting run: the robot moving, the robot-scale human landmarks (red) and
    the robot's own target points (green)."""
    import numpy as np

    trajectory = run.trajectory
    viewer.look_at(np.nanmean(trajectory.base_pose[:, :3], axis=0) * [1.0, 1.0, 0.5])
    viewer.animate(trajectory.rate, trajectory.full(), trajectory.base_pose, points={
        "targets/human": (run.targets.positions, (0.9, 0.15, 0.15, 1.0)),
        "targets/robot": (run.robot_points, (0.1, 0.75, 0.2, 1.0)),
    })


def run_directory(args: argparse.Namespace) -> int:
    from hoap2_description.engine import make_engine
    from hoap2_description.exceptions import EngineError
    from retarget.batch import exit_status, motion_files, plan_batch, run_batch, summary_table

    sources = motion_files(args.input)
    if not sources:
        print(f"retarget: error: {args.input}: no {', '.join(MOTION_SUFFIXES)} files in it",
              file=sys.stderr)
        return EXIT_FAILED
    folder = args.output or Path.cwd() / "retargeted"
    problem = "" if folder.is_dir() else output_problem(folder / "any.npz")
    if problem:
        print(f"retarget: error: {folder}: cannot write into it: {problem}", file=sys.stderr)
        return EXIT_FAILED
    plan = plan_batch(sources, folder, _file_options(args), output_format=args.format,
                      write_csv=args.csv, force=args.force)
    records = plan.resumed
    try:
        if plan.pending:
            with make_engine(args.engine, workers=args.workers, address=args.address) as engine:
                records = run_batch(plan, engine, timeout_s=args.timeout)
    except EngineError as exc:
        print(f"retarget: error: --engine {args.engine}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"retarget: interrupted; the files finished are in {folder}/manifest.jsonl, "
              "rerun to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(summary_table(records))
    for record in records:
        if record.status == "failed" or record.refused:
            print(f"retarget: error: {record.message}", file=sys.stderr)
    return exit_status(records)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.address is not None and args.engine != "ray":
        parser.error("--address joins a Ray cluster: it needs --engine ray")
    problem = _option_problem(args)
    if problem:
        print(f"retarget: error: {problem}", file=sys.stderr)
        return EXIT_FAILED
    if not args.input.exists():
        print(f"retarget: error: {args.input}: no such file or directory", file=sys.stderr)
        return EXIT_FAILED
    if args.input.is_dir():
        if args.view or args.html:
            print("retarget: error: --view and --html take a single file", file=sys.stderr)
            return EXIT_FAILED
        return run_directory(args)
    if args.address is not None or args.engine != "pool":
        print("retarget: error: --engine and --address take a directory INPUT",
              file=sys.stderr)
        return EXIT_FAILED
    try:
        return run_file(args)
    except KeyboardInterrupt:
        print("retarget: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
