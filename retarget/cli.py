"""``retarget`` command: motion files → HOAP-2 joint trajectories (.npz, .csv or motion library).

    retarget INPUT [-o OUT] [--format npz|csv|motionlib] [--markerset NAME|FILE] [--units U]
             [--up AXIS] [--start S] [--end S] [--rate HZ] [--csv] [--accept-implausible]
             [--workers N] [--force] [--view] [--html FILE]

INPUT is a C3D, TRC or BVH file, or a directory: then every motion file in it is retargeted in
a process pool with a progress bar and a summary table; one bad file does not stop the others,
and outputs already present are kept (rerun resumes; ``--force`` redoes them). Every output is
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
from dataclasses import dataclass
from pathlib import Path

# Everything heavier (NumPy, the solver's libraries, the process pool, the viewer) is imported
# where it is used, so that ``retarget --help`` starts in a fraction of a second.

MOTION_SUFFIXES = (".c3d", ".trc", ".bvh")
FORMAT_SUFFIXES = {"npz": ".npz", "csv": ".csv", "motionlib": ".motionlib.npz"}
"""--format -> the default output's suffix (the output must end in the last part of it)."""
EXIT_FAILED = 1
EXIT_IMPLAUSIBLE = 3
EXIT_INTERRUPTED = 130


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
                        help="processes for a directory input (default: %(default)s)")
    parser.add_argument("--force", action="store_true",
                        help="directory input: redo files whose output exists")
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


@dataclass
class Outcome:
    """One file's result for the summary. error: '' on success. refused: the gate's message
    when the result was implausible and not written. plausible: the verdict of a written
    result."""

    source: Path
    output: Path | None
    error: str = ""
    refused: str = ""
    plausible: bool = True
    frames: int = 0
    lower_body_rms_mm: float = float("nan")
    lower_body_max_mm: float = float("nan")
    sliding_mm_s: float = float("nan")
    penetration_mm: float = float("nan")
    skipped: bool = False


def retarget_one(source: Path, output: Path, options: dict, write_csv: bool,
                 keep_run: bool = False, output_format: str = "npz"):
    """Retarget ``source`` into ``output`` (``output_format``, a key of ``FORMAT_SUFFIXES``);
    returns (Outcome, with ``keep_run`` the run, or the report the gate refused; else None).
    Never raises for bad input: the error is the Outcome's one-line message."""
    from hoap2_description.exceptions import Hoap2Error
    from retarget.exceptions import ImplausibleRetargetError
    from retarget.pipeline import retarget_motion

    try:
        run = retarget_motion(source, **options)
    except ImplausibleRetargetError as exc:
        return (_outcome(source, None, exc.report, refused=_one_line(source, exc)),
                exc.report if keep_run else None)
    except (Hoap2Error, OSError, ValueError, RuntimeError) as exc:  # RuntimeError: placo QP
        return Outcome(source, None, _one_line(source, exc)), None
    try:
        write_output(run.trajectory, output, output_format, write_csv)
    except OSError as exc:  # the real output's name, not the temporary file's
        problem = output_problem(output) or exc.strerror or type(exc).__name__
        return Outcome(source, None, f"{source}: cannot write {output}: {problem}"), None
    except Hoap2Error as exc:
        return Outcome(source, None, _one_line(source, exc)), None
    return _outcome(source, output, run.report), (run if keep_run else None)


def _outcome(source: Path, output: Path | None, report, refused: str = "") -> Outcome:
    return Outcome(source, output, "", refused, report.verdict.plausible, report.frames,
                   report.lower_body_rms_mm, report.lower_body_max_mm, report.max_sliding_mm_s,
                   report.floor_penetration_mm)


def write_output(trajectory, output: Path, output_format: str, write_csv: bool) -> None:
    """Write ``trajectory`` to ``output`` in ``output_format`` (a key of ``FORMAT_SUFFIXES``),
    and with ``write_csv`` also as the CSV beside it."""
    if output_format == "motionlib":
        from hoap2_description.motionlib import MotionLibrary

        MotionLibrary.from_trajectory(trajectory).save(output)
    elif output_format == "csv":
        trajectory.to_csv(output)
    else:
        trajectory.save(output)
    if write_csv and output.suffix != ".csv":
        trajectory.to_csv(output.with_suffix(".csv"))


def _one_line(source: Path, exc: BaseException) -> str:
    message = " ".join(str(exc).split()) or type(exc).__name__
    return message if str(source) in message else f"{source}: {message}"


def output_problem(path: Path) -> str:
    """Why ``path`` cannot be written ('' when nothing is known against it): a regular file in
    the way of its folder, or a folder without write permission."""
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        return f"{folder} is a file, not a directory"
    if path.is_dir():
        return f"{path} is a directory"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"permission denied: cannot create files in {folder}"
    return ""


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
    outcome, run = retarget_one(args.input, output, _file_options(args), args.csv,
                                keep_run=True, output_format=args.format)
    if outcome.error:
        print(f"retarget: error: {outcome.error}", file=sys.stderr)
        return EXIT_FAILED
    if outcome.refused:
        refused_report = run
        print(refused_report.table())  # what the gate saw
        print(f"retarget: error: {outcome.refused}", file=sys.stderr)
        return EXIT_IMPLAUSIBLE
    print(run.report.table())
    csv = output.with_suffix(".csv")
    print(f"wrote {output}" + (f" and {csv}" if args.csv and csv != output else "")
          + ("" if outcome.plausible else " (implausible, kept by --accept-implausible)"))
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
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm import tqdm

    sources = sorted(p for p in args.input.iterdir()
                     if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES)
    if not sources:
        print(f"retarget: error: {args.input}: no {', '.join(MOTION_SUFFIXES)} files in it",
              file=sys.stderr)
        return EXIT_FAILED
    folder = args.output or Path.cwd() / "retargeted"
    problem = "" if folder.is_dir() else output_problem(folder / "any.npz")
    if problem:
        print(f"retarget: error: {folder}: cannot write into it: {problem}", file=sys.stderr)
        return EXIT_FAILED
    folder.mkdir(parents=True, exist_ok=True)
    outcomes, pending = [], []
    for source in sources:
        output = folder / f"{source.stem}{FORMAT_SUFFIXES[args.format]}"
        if output.exists() and not args.force:
            outcomes.append(Outcome(source, output, skipped=True))
        else:
            pending.append((source, output))
    options = _file_options(args)
    try:
        with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
            futures = {pool.submit(retarget_one, source, output, options, args.csv,
                                   output_format=args.format): source
                       for source, output in pending}
            for future in tqdm(as_completed(futures), total=len(futures), unit="file",
                               desc="retarget", file=sys.stderr):
                outcomes.append(_collect(future, futures[future]))
    except KeyboardInterrupt:
        print("retarget: interrupted; finished files are kept, rerun to resume",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    print(summary_table(outcomes))
    failed = [o for o in outcomes if o.error]
    refused = [o for o in outcomes if o.refused]
    for outcome in failed + refused:
        print(f"retarget: error: {outcome.error or outcome.refused}", file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_IMPLAUSIBLE if refused else 0


def _collect(future, source: Path) -> Outcome:
    try:
        return future.result()[0]
    except Exception as exc:  # a crash in a worker must not stop the other files
        return Outcome(source, None, _one_line(source, exc))


def summary_table(outcomes: Sequence[Outcome]) -> str:
    lines = [f"{'file':<36}{'frames':>7}{'RMS mm':>8}{'max mm':>8}{'slide':>7}{'floor':>7}"
             "  status",
             f"{'':<36}{'':>7}{'(lower body, human)':>16}{'mm/s':>7}{'mm':>7}"]
    for o in sorted(outcomes, key=lambda o: o.source.name):
        status = ("FAILED" if o.error else "kept (exists)" if o.skipped
                  else "IMPLAUSIBLE, not written" if o.refused
                  else f"-> {o.output.name}" + ("" if o.plausible else " (implausible, kept)"))
        numbers = ("" if o.error or o.skipped else
                   f"{o.frames:7d}{o.lower_body_rms_mm:8.1f}{o.lower_body_max_mm:8.1f}"
                   f"{o.sliding_mm_s:7.1f}{o.penetration_mm:7.2f}")
        lines.append(f"{o.source.name:<36}{numbers:<37}  {status}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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
    try:
        return run_file(args)
    except KeyboardInterrupt:
        print("retarget: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
