"""Retargeting speed on one core: our placo marker IK against mink on the same per-frame targets.

For every recording in ../shared/data/mocap the targets are built once (reader, marker set,
foot calibration, segment scaling, floor registration, as ``retarget_file`` does); then both
solvers run on them, pinned to one core:

- ours: ``retarget.ik.MarkerIK`` (placo QP; joint and speed limits, stance-foot locks, floor,
  regularisation; warm-started, at most ``max_iterations`` QP steps a frame);
- mink (the IK under GMR, which reports 35-70 frames/s for its whole pipeline): one position
  ``FrameTask`` per target site, a damping task, configuration and velocity limits, ``daqp``,
  warm-started from the previous frame, ``MINK_STEPS`` steps of dt = 1/``MINK_STEPS`` of a
  frame (so that both hold the joints to the same speed per frame).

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


def run_ours(targets: RobotTargets, options: IKOptions | None = None):
    ik = MarkerIK(targets.frames, targets.offsets, targets.weights, options or IKOptions(),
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
    # Each step may move a joint by its speed limit times dt: MINK_STEPS steps of a third of a
    # frame hold the same per-frame speed limit as ours.
    step = 1.0 / (targets.rate * MINK_STEPS)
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
                velocity = mink.solve_ik(configuration, active, step, "daqp", damping=1e-6,
                                         limits=limits)
                configuration.integrate_inplace(velocity, step)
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
    print(software_versions_line(), flush=True)
    os.sched_setaffinity(0, {args.core})
    files = sorted(p for p in MOCAP.iterdir() if p.suffix in (".c3d", ".trc", ".bvh"))
    print(f"one core (#{args.core}); peer: mink {MINK_STEPS} daqp steps/frame on the same "
          f"targets; {GMR_REPORTED}")
    print("ours: full retargeting (stance locks, floor, limits); plain: ours on mink's problem "
          "(marker tasks + limits only). RMS: lower-body markers, human scale")
    print(f"{'file':<34}{'frames':>7}  {'ours f/s':>9}{'RMS mm':>8}  {'plain f/s':>9}"
          f"{'RMS mm':>8}  {'mink f/s':>9}{'RMS mm':>8}{'mink/plain':>11}")
    total = {"frames": 0, "ours": 0.0, "plain": 0.0, "mink": 0.0}
    for path in files:
        targets = targets_of(path)
        solution, ours_s, lower_body = run_ours(targets)
        plain, plain_s, _ = run_ours(targets, PLAIN)
        ik_weights = MarkerIK(targets.frames, targets.offsets, targets.weights, IKOptions(),
                              error_scale=targets.human_scale).weights
        first = int(np.argmax(targets.valid.any(axis=1)))
        mink_residuals, mink_s = run_mink(targets, solution.q[first], solution.base_pose[first],
                                          ik_weights)
        frames = targets.n_frames
        total["frames"] += frames
        total["ours"] += ours_s
        total["plain"] += plain_s
        total["mink"] += mink_s
        print(f"{path.name:<34}{frames:>7}  {frames / ours_s:9.0f}"
              f"{lower_body_rms_mm(solution.residuals, targets, lower_body):8.1f}  "
              f"{frames / plain_s:9.0f}"
              f"{lower_body_rms_mm(plain.residuals, targets, lower_body):8.1f}  "
              f"{frames / mink_s:9.0f}"
              f"{lower_body_rms_mm(mink_residuals, targets, lower_body):8.1f}"
              f"{mink_s / plain_s:10.1f}x")
    print(f"{'all':<34}{total['frames']:>7}  {total['frames'] / total['ours']:9.0f}{'':>8}  "
          f"{total['frames'] / total['plain']:9.0f}{'':>8}  "
          f"{total['frames'] / total['mink']:9.0f}{'':>8}{total['mink'] / total['plain']:10.1f}x")


if __name__ == "__main__":
    main()
