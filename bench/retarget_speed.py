"""Retargeting speed on one core: our placo marker IK against mink on the same per-frame targets.

For every recording in ../shared/data/mocap the targets are built once (reader, marker set,
foot calibration, segment scaling); then both solvers run on them, pinned to one core:

- ours: ``retarget.ik.MarkerIK`` (placo QP; joint and speed limits, stance-foot locks, floor,
  regularisation; warm-started, at most ``max_iterations`` QP steps a frame);
- mink (the IK under GMR, which reports 35-70 frames/s for its whole pipeline): one position
  ``FrameTask`` per target site, a damping task, configuration and velocity limits, ``daqp``,
  warm-started from the previous frame, ``MINK_STEPS`` steps of dt = one frame period.

Printed per file: frames per second of the solve and the lower-body marker RMS (human scale,
mm) of each. Run: ``python bench/retarget_speed.py`` (add ``--core N`` to pick the core).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import time
from pathlib import Path

import numpy as np

from hoap2_description import VELOCITY_LIMITS, home_pose, load_mujoco_spec
from hoap2_description.configuration import to_mujoco_qpos
from hoap2_description.joints import JOINT_NAMES
from retarget.calibration import calibrate_feet
from retarget.ik import IKOptions, MarkerIK
from retarget.presets import detect_markerset
from retarget.reader import read_motion
from retarget.scaling import RobotTargets

MOCAP = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"
MINK_STEPS = 3
GMR_REPORTED = "35-70 frames/s (GMR, whole pipeline, as reported)"


def build_targets(path: Path) -> RobotTargets:
    traj = read_motion(path)
    markerset, _ = calibrate_feet(traj, detect_markerset(traj))
    return RobotTargets.from_markers(traj, markerset)


def lower_body_rms_mm(residuals_robot: np.ndarray, targets: RobotTargets,
                      lower_body: np.ndarray) -> float:
    human = (residuals_robot * targets.human_scale)[:, lower_body]
    return float(np.sqrt(np.nanmean(human**2)) * 1e3)


def run_ours(targets: RobotTargets):
    ik = MarkerIK(targets.frames, targets.offsets, targets.weights, IKOptions(),
                  error_scale=targets.human_scale)
    started = time.perf_counter()
    solution = ik.solve(targets.positions, targets.valid, targets.rate, home_pose())
    seconds = time.perf_counter() - started
    return solution, seconds, ik.lower_body


def run_mink(targets: RobotTargets, start_q: np.ndarray, start_base: np.ndarray,
             weights: np.ndarray):
    """Solve the same targets with mink; returns (residuals (T, K) m robot scale, seconds)."""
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
    period = 1.0 / targets.rate
    site_ids = [model.site(s).id for s in sites]
    residuals = np.full(targets.valid.shape, np.nan)
    started = time.perf_counter()
    for t in range(targets.n_frames):
        active = [damping]
        for k in np.flatnonzero(targets.valid[t] & (weights > 0)):
            tasks[k].set_target(mink.SE3.from_translation(targets.positions[t, k]))
            active.append(tasks[k])
        if len(active) > 1:
            for _ in range(MINK_STEPS):
                velocity = mink.solve_ik(configuration, active, period, "daqp", damping=1e-6,
                                         limits=limits)
                configuration.integrate_inplace(velocity, period)
        points = configuration.data.site_xpos[site_ids]
        residuals[t] = np.where(targets.valid[t],
                                np.linalg.norm(points - targets.positions[t], axis=1), np.nan)
    seconds = time.perf_counter() - started
    del mujoco  # imported for the model types mink builds on
    return residuals, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--core", type=int, default=0, help="CPU core to pin to")
    args = parser.parse_args()
    os.sched_setaffinity(0, {args.core})
    files = sorted(p for p in MOCAP.iterdir() if p.suffix in (".c3d", ".trc", ".bvh"))
    print(f"one core (#{args.core}); peer: mink {MINK_STEPS} daqp steps/frame on the same "
          f"targets; {GMR_REPORTED}")
    print(f"{'file':<34}{'frames':>7}  {'ours f/s':>9}{'RMS mm':>8}  {'mink f/s':>9}{'RMS mm':>8}"
          f"{'speed-up':>10}")
    total = {"frames": 0, "ours": 0.0, "mink": 0.0}
    for path in files:
        targets = build_targets(path)
        solution, ours_s, lower_body = run_ours(targets)
        ik_weights = MarkerIK(targets.frames, targets.offsets, targets.weights, IKOptions(),
                              error_scale=targets.human_scale).weights
        first = int(np.argmax(targets.valid.any(axis=1)))
        mink_residuals, mink_s = run_mink(targets, solution.q[first], solution.base_pose[first],
                                          ik_weights)
        frames = targets.n_frames
        total["frames"] += frames
        total["ours"] += ours_s
        total["mink"] += mink_s
        print(f"{path.name:<34}{frames:>7}  {frames / ours_s:9.0f}"
              f"{lower_body_rms_mm(solution.residuals, targets, lower_body):8.1f}  "
              f"{frames / mink_s:9.0f}"
              f"{lower_body_rms_mm(mink_residuals, targets, lower_body):8.1f}"
              f"{mink_s / ours_s:9.1f}x")
    print(f"{'all':<34}{total['frames']:>7}  {total['frames'] / total['ours']:9.0f}{'':>8}  "
          f"{total['frames'] / total['mink']:9.0f}{'':>8}{total['mink'] / total['ours']:9.1f}x")


if __name__ == "__main__":
    main()
