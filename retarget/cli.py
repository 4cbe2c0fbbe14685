"""``retarget`` command: motion files → HOAP-2 joint trajectories (.npz, optional .csv).

    retarget INPUT [-o OUT] [--markerset NAME|FILE] [--units U] [--up AXIS] [--start S]
             [--end S] [--rate HZ] [--csv] [--workers N] [--force] [--view] [--html FILE]

INPUT is a C3D, TRC or BVH file, or a directory: then every motion file in it is retargeted in
a process pool with a progress bar and a summary table; one bad file does not stop the others,
and outputs already present are kept (rerun resumes; ``--force`` redoes them). Every output is
written atomically, so a failed or interrupted run leaves nothing half-written. Bad input gives
one line naming the file and the problem, and a non-zero exit code.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoap2_description.exceptions import Hoap2Error

MOTION_SUFFIXES = (".c3d", ".trc", ".bvh")
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="retarget", description="Retarget human motion capture to HOAP-2 (marker IK).")
    parser.add_argument("input", type=Path, help="a .c3d, .trc or .bvh file, or a directory")
    parser.add_argument("-o", "--output", type=Path,
                        help="output .npz (file input; default: INPUT's name in the current "
                             "folder) or output folder (directory input; default: ./retargeted)")
    parser.add_argument("--markerset", help="preset name, 'topology' (mapped by the skeleton's "
                                            "structure) or TOML marker-set file (default: the "
                                            "preset that fits the names, else the structure)")
    parser.add_argument("--units", help="length unit of the file (mm, cm, m), overriding it")
    parser.add_argument("--up", help="the file's up axis (x, y, z, -y, ...), overriding it")
    parser.add_argument("--start", type=float, help="start time, s from the first frame")
    parser.add_argument("--end", type=float, help="end time, s from the first frame")
    parser.add_argument("--rate", type=float, help="frame rate, Hz, overriding the file's")
    parser.add_argument("--csv", action="store_true", help="also write a .csv of the angles")
    parser.add_argument("--workers", type=int, default=min(4, os.cpu_count() or 1),
                        help="processes for a directory input (default: %(default)s)")
    parser.add_argument("--force", action="store_true",
                        help="directory input: redo files whose output exists")
    parser.add_argument("--view", action="store_true",
                        help="play the result in a meshcat viewer (file input)")
    parser.add_argument("--html", type=Path,
                        help="write a self-contained HTML replay (file input)")
    return parser


@dataclass
class Outcome:
    """One file's result for the summary. error: '' on success."""

    source: Path
    output: Path | None
    error: str = ""
    frames: int = 0
    lower_body_rms_mm: float = float("nan")
    lower_body_max_mm: float = float("nan")
    sliding_mm_s: float = float("nan")
    penetration_mm: float = float("nan")
    skipped: bool = False


def retarget_one(source: Path, output: Path, options: dict, write_csv: bool,
                 keep_run: bool = False):
    """Retarget ``source`` into ``output``; returns (Outcome, the run or None). Never raises for
    bad input: the error is the Outcome's one-line message."""
    from retarget.pipeline import retarget_motion

    try:
        run = retarget_motion(source, **options)
        run.trajectory.save(output)
        if write_csv:
            run.trajectory.to_csv(output.with_suffix(".csv"))
    except (Hoap2Error, OSError, ValueError, RuntimeError) as exc:  # RuntimeError: placo QP
        return Outcome(source, None, _one_line(source, exc)), None
    report = run.report
    outcome = Outcome(source, output, "", report.frames, report.lower_body_rms_mm,
                      report.lower_body_max_mm, report.max_sliding_mm_s,
                      report.floor_penetration_mm)
    return outcome, (run if keep_run else None)


def _one_line(source: Path, exc: BaseException) -> str:
    message = " ".join(str(exc).split()) or type(exc).__name__
    return message if str(source) in message else f"{source}: {message}"


def _file_options(args: argparse.Namespace) -> dict:
    return {"markerset": args.markerset, "units": args.units, "up": args.up,
            "start": args.start, "end": args.end, "rate": args.rate}


def run_file(args: argparse.Namespace) -> int:
    output = args.output or Path.cwd() / f"{args.input.stem}.npz"
    if output.suffix != ".npz":
        print(f"retarget: error: {output}: the output must end in .npz", file=sys.stderr)
        return EXIT_FAILED
    outcome, run = retarget_one(args.input, output, _file_options(args), args.csv,
                                keep_run=True)
    if outcome.error:
        print(f"retarget: error: {outcome.error}", file=sys.stderr)
        return EXIT_FAILED
    print(run.report.table())
    print(f"wrote {output}" + (f" and {output.with_suffix('.csv')}" if args.csv else ""))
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
    trajectory = run.trajectory
    viewer.look_at(np.nanmean(trajectory.base_pose[:, :3], axis=0) * [1.0, 1.0, 0.5])
    viewer.animate(trajectory.rate, trajectory.full(), trajectory.base_pose, points={
        "targets/human": (run.targets.positions, (0.9, 0.15, 0.15, 1.0)),
        "targets/robot": (run.robot_points, (0.1, 0.75, 0.2, 1.0)),
    })


def run_directory(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    sources = sorted(p for p in args.input.iterdir()
                     if p.is_file() and p.suffix.lower() in MOTION_SUFFIXES)
    if not sources:
        print(f"retarget: error: {args.input}: no {', '.join(MOTION_SUFFIXES)} files in it",
              file=sys.stderr)
        return EXIT_FAILED
    folder = args.output or Path.cwd() / "retargeted"
    folder.mkdir(parents=True, exist_ok=True)
    outcomes, pending = [], []
    for source in sources:
        output = folder / f"{source.stem}.npz"
        if output.exists() and not args.force:
            outcomes.append(Outcome(source, output, skipped=True))
        else:
            pending.append((source, output))
    options = _file_options(args)
    try:
        with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
            futures = {pool.submit(retarget_one, source, output, options, args.csv): source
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
    for outcome in failed:
        print(f"retarget: error: {outcome.error}", file=sys.stderr)
    return EXIT_FAILED if failed else 0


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
                  else f"-> {o.output.name}")
        numbers = ("" if o.error or o.skipped else
                   f"{o.frames:7d}{o.lower_body_rms_mm:8.1f}{o.lower_body_max_mm:8.1f}"
                   f"{o.sliding_mm_s:7.1f}{o.penetration_mm:7.2f}")
        lines.append(f"{o.source.name:<36}{numbers:<37}  {status}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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
