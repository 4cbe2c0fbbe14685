"""The learning-sweep half of ``bench/batch.py`` (issue 16, "What must be shown"):

    python bench/batch.py --part sweep [--sweep-out DIR] [--seeds 0,…,5] [--motions reference,walk]
    python bench/_sweep_bench.py [the same options]

- **Speed.** A 12-cell sweep, the reference gait and CMU 07_01 each × seeds 0–5 (seed s on the
  robot ``sim-gap:s``), ``hoap2-learn``'s default settings, run serially (the peer, in this
  process) and on an embedded local Ray with ``--workers`` (2), each into its own OUT: Ray
  must finish ≥ 1.7× faster than serial on 2 cores, timed as the retarget half times it, from
  the first cell to the last result, with each engine's start-up reported apart (``ray.init``,
  then the warm-up, ``planner.sweep.import_learning`` in each worker; the serial engine warms
  up in this process). The whole wall times' ratio is printed beside it. Both learn the same
  reference-gait file.
- **Resume.** Reference-gait seeds 0 and 1 as ``hoap2-sweep`` on Ray with one worker, killed
  (SIGTERM) once the first cell has finished and the second has committed a run, then run
  again: the finished cell is skipped, untouched, and the other resumes from its checkpoint.

Both engines must give every cell the same figures (seeded runs). Costly: the full sweep is
about 20 min of 2 cores; ``--seeds 0 --motions reference`` runs the smallest grid.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import software_versions_line
from planner.checkpoint import STATE_FILE
from planner.report import format_table
from planner.sweep import CELL_FILE, REFERENCE_GAIT_FILE, format_sweep, load_spec, run_sweep

ROOT = Path(__file__).resolve().parents[1]

WALK = ROOT / ".." / "shared" / "data" / "mocap" / "cmu_07_01_walk_iclone.bvh"
MOTIONS = {"reference": '"reference-gait"', "walk": f'"{os.path.abspath(WALK)}"'}
TARGET_SPEED_UP = 1.7
COMPARED = ("status", "exit_status", "scale", "gyro_x", "gyro_y", "gyro_z", "gamma",
            "distance_m", "steps", "episodes")
"""The figures both engines must give each cell alike."""


def spec_text(motions: list[str], seeds: list[int]) -> str:
    """The bench's sweep: ``motions`` × ``seeds``, each seed on ``sim-gap:SEED``, the defaults
    (``MOCAP_LEARNING`` for the walk, as ``hoap2-learn``)."""
    lines = ["[sweep]", 'name = "batch-bench"', "plots = false", ""]
    for name in motions:
        lines += [f"[motions.{name}]", f"source = {MOTIONS[name]}", ""]
    lines += ["[grid]", f"motions = {motions!r}".replace("'", '"'), f"seeds = {seeds!r}",
              'robots = ["sim-gap:{seed}"]', ""]
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The sweep part's options (``bench/batch.py`` adds them to its own)."""
    parser.add_argument("--sweep-out", default="/tmp/hoap2-bench-sweep",
                        help="the sweep part's output directory (default %(default)s)")
    parser.add_argument("--seeds", default="0,1,2,3,4,5",
                        help="the sweep's seeds (default 0,…,5: 12 cells)")
    parser.add_argument("--motions", default="reference,walk",
                        help=f"the sweep's motions, of {', '.join(MOTIONS)} (default both)")


def timed(spec, out: Path, engine: str, workers: int,
          gait: Path | None = None) -> tuple[float, object]:
    """The sweep into a fresh ``out`` on ``engine``: (wall time s, ``SweepOutcome``); ``gait``:
    a sweep's reference-gait file to learn, so that both engines learn the same gait."""
    shutil.rmtree(out, ignore_errors=True)
    if gait is not None and gait.exists():
        out.mkdir(parents=True)
        shutil.copyfile(gait, out / REFERENCE_GAIT_FILE)
    started = time.perf_counter()
    outcome = run_sweep(spec, out, engine=engine, workers=workers)
    return time.perf_counter() - started, outcome


def resume(spec_path: Path, out: Path) -> tuple[str, bool]:
    """The kill-and-rerun check on ``spec_path``'s first two cells: (what happened, passed)."""
    shutil.rmtree(out, ignore_errors=True)
    spec = load_spec(spec_path)
    first, second = (out / "cells" / c.id for c in spec.cells[:2])
    command = [sys.executable, "-m", "planner.sweep_cli", str(spec_path), "--out", str(out),
               "--engine", "ray", "--workers", "1", "--quiet"]
    driver = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        # the second cell's first run committed to its checkpoint
        while not ((first / CELL_FILE).exists() and (second / STATE_FILE).exists()):
            if driver.poll() is not None:
                return f"the sweep ended (exit {driver.returncode}) before it was killed", False
            time.sleep(0.2)
        driver.send_signal(signal.SIGTERM)
        killed = driver.wait(120)
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
    finished = (first / CELL_FILE).read_bytes()
    started = time.perf_counter()
    outcome = run_sweep(spec, out, engine="ray", workers=1)
    rerun_s = time.perf_counter() - started
    untouched = (first / CELL_FILE).read_bytes() == finished
    resumed = json.loads((second / "report.json").read_text())["invocations"]
    passed = (killed == ExitCode.INTERRUPTED and outcome.skipped == [first.name] and untouched
              and resumed == 2 and not outcome.errored)
    return (f"killed (exit {killed}) after {first.name}; rerun {rerun_s:.0f} s: skipped "
            f"{outcome.skipped}, finished cell {'untouched' if untouched else 'REWRITTEN'}, "
            f"{second.name} resumed over {resumed} invocations"), passed


def bench_sweep(args: argparse.Namespace) -> bool:
    """The sweep part (``bench/batch.py --part sweep``): prints its table; True when every
    target is met."""
    rows = run(args, Path(args.sweep_out))
    print("\n" + format_table(rows, ("measure", "ours", "peer", "verdict"), align="<"),
          flush=True)
    return all(row[3] != "FAIL" for row in rows)


def run(args: argparse.Namespace, out: Path) -> list[list[str]]:
    """The sweep part's rows (measure, figure, peer, verdict), on ``args.workers`` Ray
    workers."""
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    motions = [m for m in args.motions.split(",") if m.strip()]
    unknown = sorted(set(motions) - set(MOTIONS))
    if unknown:
        raise SystemExit(f"--motions: unknown {unknown}; expected some of {list(MOTIONS)}")
    out.mkdir(parents=True, exist_ok=True)
    spec_path = out / "sweep-bench.toml"
    spec_path.write_text(spec_text(motions, seeds))
    spec = load_spec(spec_path)
    cells = len(spec.cells)
    print(f"learning sweep: {cells} cells ({', '.join(motions)} × seeds {seeds}, sim-gap)",
          flush=True)
    serial_s, serial = timed(spec, out / "serial", "serial", 1)
    print(format_sweep(serial.rows), flush=True)
    ray_s, on_ray = timed(spec, out / "ray", "ray", args.workers,
                          out / "serial" / REFERENCE_GAIT_FILE)
    print(format_sweep(on_ray.rows), flush=True)
    serial_cells_s, ray_cells_s = serial_s - serial.startup_s, ray_s - on_ray.startup_s
    speed_up = serial_cells_s / ray_cells_s
    alike = all(a[k] == b[k] for a, b in zip(serial.rows, on_ray.rows, strict=True)
                for k in COMPARED)
    rows = [
        ["sweep, serial (peer): cells, start-up",
         f"{serial_cells_s:.0f} s ({serial_cells_s / cells:.1f} s/cell), "
         f"{serial.startup_s:.1f} s", "-", "-"],
        [f"sweep, Ray, {args.workers} workers: cells, start-up",
         f"{ray_cells_s:.0f} s, {on_ray.startup_s:.1f} s (ray.init, then a warm-up of "
         f"{on_ray.warm_up_s:.1f} s)", "-", "-"],
        ["Ray speed-up over serial, cells (≥ 1.7×)", f"{speed_up:.2f}×",
         f"serial {serial_cells_s:.0f} s", "PASS" if speed_up >= TARGET_SPEED_UP else "FAIL"],
        ["Ray speed-up over serial, whole wall", f"{serial_s / ray_s:.2f}×",
         f"serial {serial_s:.0f} s, Ray {ray_s:.0f} s", "-"],
        ["same figures per cell, serial and Ray", "yes" if alike else "NO", "-",
         "PASS" if alike else "FAIL"],
        ["cells that failed, serial / Ray", f"{len(serial.errored)} / {len(on_ray.errored)}",
         "-", "PASS" if not (serial.errored or on_ray.errored) else "FAIL"],
    ]
    resume_spec = out / "resume.toml"
    resume_spec.write_text(spec_text(["reference"], [0, 1]))
    what, passed = resume(resume_spec, out / "resume")
    rows.append(["killed sweep resumes", what, "-", "PASS" if passed else "FAIL"])
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2, help="Ray workers (default 2)")
    add_arguments(parser)
    args = parser.parse_args(argv)
    print(software_versions_line(), flush=True)
    return 0 if bench_sweep(args) else 1


if __name__ == "__main__":
    sys.exit(main())
