"""Retargeting speed on one core: our marker IK against mink on the same per-frame targets, and
the ``retarget`` command's start-up.

For every recording in ../shared/data/mocap the targets are built once (reader, marker set,
foot calibration, segment scaling, floor registration, as ``retarget_file`` does); then both
solvers run on them, pinned to one core, timed as CPU time (``time.process_time``) so that other
work on the machine does not count (it still slows the core's caches: the load average is
printed):

- ours: ``retarget.ik.MarkerIK`` (each Gauss–Newton step one compiled call: kinematics,
  Jacobian and a daqp QP, ``retarget.ik_step``; joint and speed limits, stance-foot locks,
  floor, regularisation; warm-started, at most ``max_iterations`` QP steps a frame; the step is
  compiled, or found in the cache, before the timing);
- mink (the IK under GMR, which reports 35-70 frames/s for its whole pipeline): one position
  ``FrameTask`` per target site, a damping task, configuration and velocity limits, ``daqp``,
  warm-started from the previous frame, ``MINK_STEPS`` steps of dt = 1/``MINK_STEPS`` of a
  frame (so that both hold the joints to the same speed per frame).

Printed per file: frames, CPU seconds (least of ``SOLVE_RUNS``) and frames per second of each
solve, the lower-body marker RMS (human scale, mm) and our QP steps per frame. Then the verdicts:
ours >= ``TARGET_FPS`` frames/s on every CMU BVH file (the slowest: every frame has targets);
ours >= ``TARGET_MINK_RATIO`` x mink on each CMU file and over all files (on the OpenSim files
most frames have no marker, and our fixed per-clip costs weigh more there); and the start-up
(wall clock, median of ``STARTUP_RUNS``) of ``retarget --help`` and of one CMU file end to end,
against ``TARGET_HELP_S`` and ``TARGET_FILE_S``, and where the file's time goes (median of
``PHASE_RUNS`` runs of ``bench/_retarget_phases.py``: interpreter, imports, read, scale, solve,
report, write, other).
Run: ``python bench/retarget_speed.py`` (add ``--core N`` to pick the core; ``--startup`` for
the start-up alone).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hoap2_description import VELOCITY_LIMITS, home_pose, load_mujoco_spec
from hoap2_description.configuration import to_mujoco_qpos
from hoap2_description.fileio import software_versions_line
from hoap2_description.joints import JOINT_NAMES
from retarget.ik import IKOptions, MarkerIK
from retarget.pipeline import build_targets
from retarget.presets import detect_markerset
from retarget.reader import read_motion
from retarget.scaling import RobotTargets

MOCAP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"
MINK_STEPS = 3
GMR_REPORTED = "35-70 frames/s (GMR, whole pipeline, as reported)"
TARGET_FPS = 5000.0  # ours, foot constraints on, each CMU file
TARGET_MINK_RATIO = 5.0  # ours / mink, frames per second, each CMU file and overall
TARGET_HELP_S = 0.3
TARGET_FILE_S = 1.0
STARTUP_RUNS = 5
SOLVE_RUNS = 5  # each solve is timed this many times, the least CPU time kept (as timeit does)
STARTUP_FILE = "cmu_07_01_walk_iclone.bvh"
PHASE_RUNS = 3
PHASES = Path(__file__).resolve().parent / "_retarget_phases.py"


def targets_of(path: Path) -> RobotTargets:
    """The targets ``retarget_file`` solves for (preset detected, feet and floor calibrated)."""
    traj = read_motion(path)
    return build_targets(traj, detect_markerset(traj))[0]


def lower_body_rms_mm(residuals_robot: np.ndarray, targets: RobotTargets,
                      lower_body: np.ndarray) -> float:
    human = (residuals_robot * targets.human_scale)[:, lower_body]
    return float(np.sqrt(np.nanmean(human**2)) * 1e3)


PLAIN = IKOptions(stance_height=-1.0, floor_weight=0.0, level_weight=0.0)
"""Ours without stance locks, floor and sole levelling: the same problem mink solves."""


def least_cpu(run, *args):
    """``run(*args)`` (which returns (..., CPU s)) ``SOLVE_RUNS`` times: the first run's results
    with the least CPU time of all runs. The solves are deterministic; a shared machine's bursts
    only ever add time."""
    runs = [run(*args) for _ in range(SOLVE_RUNS)]
    return (*runs[0][:-1], min(r[-1] for r in runs))


def run_ours(targets: RobotTargets, options: IKOptions | None = None):
    ik = MarkerIK(targets.frames, targets.offsets, targets.weights, options or IKOptions(),
                  error_scale=targets.human_scale)
    started = time.process_time()
    solution = ik.solve(targets.positions, targets.valid, targets.rate, home_pose())
    seconds = time.process_time() - started
    return solution, ik.lower_body, seconds


def run_mink(targets: RobotTargets, start_q: np.ndarray, start_base: np.ndarray,
             weights: np.ndarray):
    """Solve the same targets with mink; returns (residuals (T, K) m robot scale, CPU s)."""
    import mink
    import mujoco

    spec = load_mujoco_spec(floating_base=True)
    sites = []
    for k, (frame, offset) in enumerate(zip(targets.frames, targets.offsets, strict=True)):
        spec.body(frame).add_site(name=f"target_{k}", pos=offset)
        sites.append(f"target_{k}")
    model = spec.compile()
    configuration = mink.Configuration(model, to_mujoco_qpos(model, start_q, start_base))
    tasks = [mink.FrameTask(site, "site", position_cost=float(w), orientation_cost=0.0)
             for site, w in zip(sites, weights, strict=True)]
    damping = mink.DampingTask(model, cost=1e-3)
    limits = [mink.ConfigurationLimit(model),
              mink.VelocityLimit(model, dict(zip(JOINT_NAMES, VELOCITY_LIMITS, strict=True)))]
    # Each step may move a joint by its speed limit times dt: MINK_STEPS steps of a third of a
    # frame hold the same per-frame speed limit as ours.
    step = 1.0 / (targets.rate * MINK_STEPS)
    site_ids = [model.site(s).id for s in sites]
    residuals = np.full(targets.valid.shape, np.nan)
    started = time.process_time()
    for t in range(targets.n_frames):
        active = [damping]
        for k in np.flatnonzero(targets.valid[t] & (weights > 0)):
            tasks[k].set_target(mink.SE3.from_translation(targets.positions[t, k]))
            active.append(tasks[k])
        if len(active) > 1:
            for _ in range(MINK_STEPS):
                velocity = mink.solve_ik(configuration, active, step, "daqp", damping=1e-6,
                                         limits=limits)
                configuration.integrate_inplace(velocity, step)
        points = configuration.data.site_xpos[site_ids]
        residuals[t] = np.where(targets.valid[t],
                                np.linalg.norm(points - targets.positions[t], axis=1), np.nan)
    seconds = time.process_time() - started
    del mujoco  # imported for the model types mink builds on
    return residuals, seconds


def wall_seconds(command: list[str]) -> float:
    """Median wall time of ``STARTUP_RUNS`` runs of a command (it must succeed), s."""
    times = []
    for _ in range(STARTUP_RUNS):
        started = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def startup_split(source: Path, output: Path) -> dict[str, float]:
    """Wall seconds of each stage of ``retarget source -o output`` (``_retarget_phases.py``;
    ``interpreter``: the process's start-up before its first line), median of ``PHASE_RUNS``."""
    runs = []
    for _ in range(PHASE_RUNS):
        started = time.perf_counter()
        printed = subprocess.run([sys.executable, str(PHASES), str(source), str(output)],
                                 check=True, capture_output=True, text=True).stdout
        wall = time.perf_counter() - started
        stages = json.loads(printed)
        runs.append({"interpreter": wall - stages.pop("process"), **stages, "total": wall})
    return {stage: statistics.median(run[stage] for run in runs) for stage in runs[0]}


def verdict(met: bool) -> str:
    return "met" if met else "MISSED"


def load_average() -> str:
    return "load average " + " / ".join(f"{v:.2f}" for v in os.getloadavg()) + " (1/5/15 min)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--core", type=int, default=0, help="CPU core to pin to")
    parser.add_argument("--startup", action="store_true",
                        help="only the start-up: the two commands and the file's stages")
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    if not args.startup:
        solver_speed(args.core)
    startup()


def solver_speed(core: int) -> None:
    """Ours, ours plain and mink on every recording, pinned to ``core``; the two verdicts."""
    os.sched_setaffinity(0, {core})
    files = sorted(p for p in MOCAP.iterdir() if p.suffix in (".c3d", ".trc", ".bvh"))
    print(f"one core (#{core}), CPU time of the solve; {load_average()}")
    print(f"peer: mink {MINK_STEPS} daqp steps/frame on the same targets; {GMR_REPORTED}")
    print("ours: full retargeting (stance locks, floor, limits); plain: ours on mink's problem "
          "(marker tasks + limits only). RMS: lower-body markers, human scale, mm")
    header = "".join(f"{'CPU s':>8}{'f/s':>7}{'RMS':>6}" for _ in range(3))
    print(f"{'':<31}{'':>7}{'ours':>12}{'':>9}{'plain':>12}{'':>9}{'mink':>12}")
    print(f"{'file':<31}{'frames':>7}{header}{'ours/mink':>10}{'QP/frame':>9}")
    total = {"frames": 0, "ours": 0.0, "plain": 0.0, "mink": 0.0}
    cmu_fps, ratios = {}, {}
    for path in files:
        targets = targets_of(path)
        solution, lower_body, ours_s = least_cpu(run_ours, targets)
        plain, _, plain_s = least_cpu(run_ours, targets, PLAIN)
        ik_weights = MarkerIK(targets.frames, targets.offsets, targets.weights, IKOptions(),
                              error_scale=targets.human_scale).weights
        first = int(np.argmax(targets.valid.any(axis=1)))
        mink_residuals, mink_s = least_cpu(run_mink, targets, solution.q[first],
                                           solution.base_pose[first], ik_weights)
        frames = targets.n_frames
        total["frames"] += frames
        total["ours"] += ours_s
        total["plain"] += plain_s
        total["mink"] += mink_s
        if path.name.startswith("cmu_"):
            cmu_fps[path.name] = frames / ours_s
            ratios[path.name] = mink_s / ours_s
        columns = [(ours_s, solution.residuals), (plain_s, plain.residuals),
                   (mink_s, mink_residuals)]
        print(f"{path.name:<31}{frames:>7}" + "".join(
            f"{seconds:8.3f}{frames / seconds:7.0f}"
            f"{lower_body_rms_mm(residuals, targets, lower_body):6.1f}"
            for seconds, residuals in columns) + f"{mink_s / ours_s:9.1f}x"
            f"{solution.iterations.sum() / frames:9.2f}")
    print(f"{'all':<31}{total['frames']:>7}" + "".join(
        f"{total[key]:8.3f}{total['frames'] / total[key]:7.0f}{'':>6}"
        for key in ("ours", "plain", "mink")) + f"{total['mink'] / total['ours']:9.1f}x")
    ratios["all"] = total["mink"] / total["ours"]

    slowest = min(cmu_fps, key=cmu_fps.get)
    print(f"\ntarget: ours >= {TARGET_FPS:.0f} frames/s on each CMU file: slowest "
          f"{cmu_fps[slowest]:.0f} ({slowest}): {verdict(cmu_fps[slowest] >= TARGET_FPS)}")
    lowest = min(ratios, key=ratios.get)
    print(f"target: ours >= {TARGET_MINK_RATIO:g}x mink on each CMU file and overall: lowest "
          f"{ratios[lowest]:.1f}x ({lowest}): {verdict(ratios[lowest] >= TARGET_MINK_RATIO)}")


def startup() -> None:
    """The two commands' wall clock in fresh processes, as a user sees it (not pinned), their
    verdicts, and the file's stages."""
    os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
    command = [sys.executable, "-m", "retarget.cli"]
    help_s = wall_seconds([*command, "--help"])
    with tempfile.TemporaryDirectory() as folder:
        output = Path(folder) / "out.npz"
        file_s = wall_seconds([*command, str(MOCAP / STARTUP_FILE), "-o", str(output)])
        split = startup_split(MOCAP / STARTUP_FILE, output)
    print(f"target: retarget --help <= {TARGET_HELP_S:g} s: {help_s:.2f} s: "
          f"{verdict(help_s <= TARGET_HELP_S)}")
    print(f"target: retarget {STARTUP_FILE} end to end <= {TARGET_FILE_S:g} s: {file_s:.2f} s: "
          f"{verdict(file_s <= TARGET_FILE_S)}")
    print(f"(median of {STARTUP_RUNS} runs each, wall clock; {load_average()})")
    print(f"{STARTUP_FILE}, where the time goes (wall s, median of {PHASE_RUNS} runs): "
          + ", ".join(f"{stage} {seconds:.3f}" for stage, seconds in split.items()))


if __name__ == "__main__":
    main()
