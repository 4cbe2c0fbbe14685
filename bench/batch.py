"""Batches on the engine (``hoap2_description.engine``): throughput, per-task overhead, resume,
and the driver's memory, in one run.

Part ``retarget``:

- **Throughput.** The shared recordings (../shared/data/mocap) symlinked ``--clips`` times over
  (≥ 40 clips) and retarget as one batch (``retarget.batch``) by each engine: serial (the
  in-process loop), pool and Ray (local, ``--workers`` 2). Timed from the first task to the
  last result, outputs written and manifest lines appended included. Reported apart: the
  engine's start-up (``ray.init``, the pool's spawn) and its warm-up, which imports the
  solver's libraries in each worker (2-3 s a process; the serial engine's in the driver).
  Target: Ray ≥ ``TARGET_SPEEDUP`` × serial.
- **Overhead per task.** Ray's extra time per clip against the pool on the same batch, and the
  round trip of a no-op task (``math.sqrt``) on each engine, ``NOOP_TASKS`` of them.
- **Resume.** ``retarget DIR --engine ray`` as a subprocess, killed (SIGKILL) once the manifest
  has a quarter of the clips, then rerun: the rerun does only the rest, and every clip has
  exactly one manifest line.
- **Memory.** The driver's peak RSS (``ru_maxrss`` of the ``retarget`` process itself, not its
  workers or Ray's processes) for ``--engine ray`` at 40 and at ``--many`` (400) clips; target:
  growth ≤ ``TARGET_RSS_GROWTH``. To bound the run time both batches replicate the smallest
  recording (the OpenSim TRC, 41 frames), so they differ only in their number of clips.

Part ``sweep``: the learning sweep, ``bench/_sweep_bench.py`` (its docstring says what it
measures; ``--sweep-out``, ``--seeds``, ``--motions``).

The peer is the serial loop (throughput) and the process pool (overhead). The load average is
printed: the machine is shared, so figures taken under load are slower than an idle machine's.

    python bench/batch.py [--part retarget|sweep|all] [--clips 42] [--many 400] [--workers 2]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import math
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _sweep_bench import add_arguments, bench_sweep

from hoap2_description.engine import make_engine
from hoap2_description.fileio import software_versions_line
from retarget.batch import MANIFEST_NAME, motion_files, plan_batch, run_batch

ROOT = Path(__file__).resolve().parents[1]
MOCAP = ROOT / ".." / "shared" / "data" / "mocap"
SMALLEST = "opensim_walking2_markers.trc"
OPTIONS = {"markerset": None, "units": None, "up": None, "start": None, "end": None,
           "rate": None, "accept_implausible": False}
TARGET_SPEEDUP = 1.7
TARGET_RSS_GROWTH = 0.10
NOOP_TASKS = 200
TASK_TIMEOUT_S = 600.0


def replicate(folder: Path, names: list[str], clips: int) -> Path:
    """``folder`` with ``clips`` symlinks cycling over the recordings ``names``."""
    folder.mkdir(parents=True)
    for i in range(clips):
        name = names[i % len(names)]
        (folder / f"{i:04d}_{name}").symlink_to((MOCAP / name).resolve())
    return folder


def warm_up() -> None:
    """Each worker's warm-up: import the solver's libraries."""
    import retarget.pipeline  # noqa: F401


def timed_batch(engine_name: str, clips: Path, out: Path, workers: int) -> dict:
    """One batch on ``engine_name``: start-up s, warm-up s, batch s (first task to last
    result), clips, statuses, no-op ms."""
    plan = plan_batch(motion_files(clips), out, OPTIONS)
    with make_engine(engine_name, workers=workers, warm_up=warm_up) as engine:
        warm_s = engine.warm_up_s
        started = time.perf_counter()
        records = run_batch(plan, engine, timeout_s=TASK_TIMEOUT_S, progress=False)
        seconds = time.perf_counter() - started
        startup = engine.startup_s - engine.warm_up_s
        noop = noop_round_trip(engine)
    statuses = {s: sum(r.status == s for r in records) for s in ("ok", "implausible", "failed")}
    return {"startup_s": startup, "warm_s": warm_s, "batch_s": seconds, "clips": len(records),
            "statuses": statuses, "noop_ms": noop}


def noop_round_trip(engine) -> float:
    """Mean ms per task of ``NOOP_TASKS`` no-op tasks through ``engine``."""
    started = time.perf_counter()
    results = list(engine.run(math.sqrt, ((str(i), float(i)) for i in range(NOOP_TASKS))))
    assert all(r.status == "ok" for r in results)
    return (time.perf_counter() - started) / NOOP_TASKS * 1e3


def cli(clips: Path, out: Path, workers: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "retarget.cli", str(clips), "-o", str(out), "--engine", "ray",
            "--workers", str(workers), *extra]


def manifest_names(out: Path) -> list[str]:
    path = out / MANIFEST_NAME
    if not path.exists():
        return []
    names = []
    for line in path.read_text().splitlines():
        try:
            names.append(json.loads(line)["name"])
        except (json.JSONDecodeError, KeyError):
            pass
    return names


def resume(clips: Path, out: Path, workers: int) -> dict:
    """Kill the driver once a quarter of the clips are in the manifest, rerun, count."""
    total = len(motion_files(clips))
    driver = subprocess.Popen(cli(clips, out, workers), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    while len(manifest_names(out)) < total // 4 and driver.poll() is None:
        time.sleep(0.05)
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    before = manifest_names(out)
    started = time.perf_counter()
    rerun = subprocess.run(cli(clips, out, workers), capture_output=True, text=True)
    names = manifest_names(out)
    return {"total": total, "before_kill": len(before), "rerun_did": len(names) - len(before),
            "rerun_s": time.perf_counter() - started, "rerun_rc": rerun.returncode,
            "each_once": sorted(names) == sorted(set(names)) and len(names) == total,
            "reported_done_before": rerun.stdout.count("(done before)")}


PEAK_RSS_DRIVER = ("import resource, sys\nfrom retarget.cli import main\nrc = main(sys.argv[1:])\n"
                   "print('peak_rss_kb', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
                   "file=sys.stderr)\nsys.exit(rc)")
"""``retarget`` run in a process that prints its own peak RSS (kB) at the end."""


def driver_peak_rss_mb(clips: Path, out: Path, workers: int) -> tuple[float, float]:
    """(the ``retarget`` driver's own peak RSS MB, wall s) for a Ray batch of ``clips``."""
    started = time.perf_counter()
    run = subprocess.run([sys.executable, "-c", PEAK_RSS_DRIVER, *cli(clips, out, workers)[3:]],
                         capture_output=True, text=True)
    seconds = time.perf_counter() - started
    if run.returncode != 0:
        raise RuntimeError(f"the {clips.name} batch exited {run.returncode}: {run.stderr[-500:]}")
    line = next(line for line in run.stderr.splitlines() if line.startswith("peak_rss_kb"))
    return int(line.split()[1]) / 1024, seconds


def bench_retarget(args: argparse.Namespace) -> bool:
    """The retarget half; True when every target is met."""
    names = [p.name for p in motion_files(MOCAP)]
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        tmp = Path(tmp)
        clips = replicate(tmp / "clips", names, args.clips)
        print(f"retarget: {args.clips} clips ({len(names)} recordings replicated), workers "
              f"{args.workers}, load average {os.getloadavg()[0]:.1f} at the start", flush=True)
        runs = {}
        for engine in ("serial", "pool", "ray"):
            runs[engine] = timed_batch(engine, clips, tmp / f"out-{engine}", args.workers)
            run = runs[engine]
            print(f"  {engine:<7} start-up {run['startup_s']:6.2f} s   warm-up "
                  f"{run['warm_s']:5.2f} s   batch "
                  f"{run['batch_s']:7.2f} s   {run['clips'] / run['batch_s']:5.2f} clips/s   "
                  f"{run['statuses']}   no-op task {run['noop_ms']:.2f} ms", flush=True)
        speedup = runs["serial"]["batch_s"] / runs["ray"]["batch_s"]
        pool_speedup = runs["serial"]["batch_s"] / runs["pool"]["batch_s"]
        overhead = (runs["ray"]["batch_s"] - runs["pool"]["batch_s"]) / args.clips * 1e3
        print(f"  Ray throughput {speedup:.2f}× serial (target ≥ {TARGET_SPEEDUP}×; pool "
              f"{pool_speedup:.2f}×); Ray − pool {overhead:+.0f} ms per clip in the batch, "
              f"{runs['ray']['noop_ms'] - runs['pool']['noop_ms']:+.2f} ms per no-op task; "
              f"ray.init {runs['ray']['startup_s']:.2f} s apart", flush=True)

        result = resume(clips, tmp / "out-resume", args.workers)
        resumed_ok = (result["each_once"] and result["rerun_rc"] == 0
                      and result["rerun_did"] == result["total"] - result["before_kill"]
                      and result["reported_done_before"] == result["before_kill"])
        print(f"  resume: killed (SIGKILL) with {result['before_kill']}/{result['total']} in "
              f"the manifest; the rerun did {result['rerun_did']} in {result['rerun_s']:.1f} s "
              f"(exit {result['rerun_rc']}), each clip once: {result['each_once']}", flush=True)

        few = replicate(tmp / "few", [SMALLEST], 40)
        many = replicate(tmp / "many", [SMALLEST], args.many)
        few_mb, few_s = driver_peak_rss_mb(few, tmp / "out-few", args.workers)
        many_mb, many_s = driver_peak_rss_mb(many, tmp / "out-many", args.workers)
        growth = many_mb / few_mb - 1
        print(f"  driver peak RSS (--engine ray, {SMALLEST} replicated): 40 clips {few_mb:.1f} MB "
              f"({few_s:.0f} s), {args.many} clips {many_mb:.1f} MB ({many_s:.0f} s): "
              f"{growth:+.1%} (target ≤ +{TARGET_RSS_GROWTH:.0%})", flush=True)
    met = {"Ray ≥ 1.7× serial": speedup >= TARGET_SPEEDUP, "resume does only the rest":
           resumed_ok, "driver RSS growth ≤ 10 %": growth <= TARGET_RSS_GROWTH}
    print("  " + "; ".join(f"{name}: {'met' if ok else 'NOT met'}" for name, ok in met.items()))
    print(f"  load average at the end {os.getloadavg()[0]:.1f}", flush=True)
    return all(met.values())


PARTS = {"retarget": bench_retarget, "sweep": bench_sweep}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--part", choices=[*PARTS, "all"], default="all")
    parser.add_argument("--clips", type=int, default=42,
                        help="clips in the throughput batch (≥ 40; default %(default)s)")
    parser.add_argument("--many", type=int, default=400,
                        help="clips in the large memory batch (default %(default)s)")
    parser.add_argument("--workers", type=int, default=2)
    add_arguments(parser)
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    parts = PARTS if args.part == "all" else {args.part: PARTS[args.part]}
    met = [part(args) for part in parts.values()]
    return 0 if all(met) else 1


if __name__ == "__main__":
    sys.exit(main())
