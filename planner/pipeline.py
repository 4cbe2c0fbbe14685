"""The main job: a periodic motion in, a learned motion out (thesis §4.2 steps 1–7, Ch. 5–6).

    motion (reference gait | JointTrajectory .npz | mocap file → ``retarget.retarget_file``
            with ``ROBOT_RETARGET_OPTIONS``)
      → one cycle (``eigenpose.extract_cycle``), resampled to the command rate and started at
        the posture nearest the home pose (so the run blends into it from standing)
      → ``EigenposeModel`` of the walking joints over that cycle, ``ActionSubspace`` of its
        first ``dim`` components (steps 1–2), scaled about its mean (the thesis) or, for
        mocap, about the home pose (``ActionSubspace.with_centre``)
      → ``LearningLoop`` (steps 3–7)
      → out_dir: plan.npz, learned_trajectory.npz, report.json, plots, replay.html,
        report.html (``planner.html_report``).

The output directory is checked before anything runs (``check_output_directory``); the motion's
content hash (``load_motion``'s "sha256") keys the checkpoint with the robot and the
eigenposes, so that another motion in the same directory is refused, not resumed.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from eigenpose.cycle import extract_cycle
from eigenpose.model import EigenposeModel
from eigenpose.subspace import ActionSubspace
from hoap2_description.fileio import atomic_write_bytes
from hoap2_description.geometry import SOLE_SIZE
from hoap2_description.joints import WALKING_JOINTS, index_of
from hoap2_description.poses import SIDES, home_pose, sole_poses_in_trunk
from hoap2_description.sensors import SensorLog
from hoap2_description.trajectory import JointTrajectory
from planner.balance import ContactSchedule
from planner.checkpoint import CheckpointStore, check_output_directory, digest
from planner.config import LearningConfig
from planner.exceptions import LearningError
from planner.html_report import PAGE_NAME, write_report_page
from planner.learning import LearningLoop
from planner.plan import Plan
from planner.runner import BridgeOptions, RobotFactory, robot_factory_of
from retarget.stance import detect_stance

REFERENCE_GAIT = "reference-gait"
"""The ``source`` name of the built-in default motion."""
OUTPUT_FILES = ("plan.npz", "subspace.npz", "learned_trajectory.npz", "report.json", "gyro.png",
                "eigenposes.png", "replay.html", "report.html", "robot_gap.json")
"""What ``learn`` writes into its directory beside the checkpoint (``restart`` removes them)."""
CENTRES = ("origin", "home", "double_support")
"""Scaling centres of ``prepare_motion`` (see ``centre_posture``)."""
STARTS = ("nearest_home", "double_support")
"""Cycle starts of ``prepare_motion``."""
ROBOT_RETARGET_OPTIONS = {"pitch_level_weight": 0.1, "balance_weight": 10.0,
                          "torso_landmark": "chest", "stance_weight": 1000.0}
"""``retarget_file`` options for a motion the robot is to learn: soles kept level in pitch (the
robot has no toes) and the centre of mass kept over the support (the robot's mass is
distributed unlike the human's). ``yaw_weight`` (hip and arm yaw held near home) is not used:
it removes the retargeted hips' swing but makes the mocap motions learn worse
(docs/experiments/2026-12-13-human-walk.md). A skeleton's torso stays on the robot's chest
and its stance feet keep their lock weight (``torso_landmark``, ``stance_weight``): the CoM
task holds the waist either way, and the learned CMU walk was tuned on that retargeting
(retarget/README.md, "Waist pitch")."""

MOCAP_LEARNING = {"epsilon_phase_rule": "median", "out_of_range_cost": 1.0,
                  "pressure_weight": 1000.0}
"""``LearningConfig`` settings for a motion from mocap (``hoap2-learn`` uses them for a mocap
file unless told otherwise; ``bench/learning.py``'s cases 3–4 use them): ε_φ from the median
phase step (robust to a mocap cycle's few large phase steps), the trust region, and the
foot-pressure term (3.2 cm of centre-of-pressure offset weigh as 1 rad/s of gyro), meant to
keep the stance soles off their edges, where balanced mocap runs fall
(docs/experiments/2026-12-13-learning-loop-settings.md)."""


@dataclass(frozen=True)
class MotionSetup:
    """A motion ready to learn.

    trajectory: the whole motion as loaded.  cycle_q: (L, m) one cycle of its walking joints at
    the command rate, rad, starting where ``prepare_motion``'s ``start`` says.  subspace: its
    ``ActionSubspace`` (scale 1).  initial_coords: (L, n) the cycle's coordinates.
    command_period: s per command, the period of the cycle's rows.
    source: where it came from, the cycle's frames and period, the subspace's accuracy.
    contacts: the cycle's ``ContactSchedule`` (``motion_contacts``), None when the motion has no
    trunk pose to tell where its feet are.
    """

    trajectory: JointTrajectory
    cycle_q: np.ndarray
    subspace: ActionSubspace
    initial_coords: np.ndarray
    command_period: float
    source: dict[str, Any] = field(default_factory=dict)
    contacts: ContactSchedule | None = None


def load_motion(source: str | os.PathLike | None = None, retarget_options: dict | None = None
                ) -> tuple[JointTrajectory, dict]:
    """The motion named by ``source``: None or ``REFERENCE_GAIT`` → the reference walk (its
    walking part); a ``.npz`` → a saved ``JointTrajectory``; anything else → a mocap file
    retargeted by ``retarget.retarget_file`` with ``ROBOT_RETARGET_OPTIONS`` updated by
    ``retarget_options``. Returns it and a description, whose "sha256" is the motion's content
    hash: of the file for mocap, of the trajectory's arrays (``trajectory_digest``) for a
    ``.npz``, of the gait's parameters for the reference gait."""
    if source is None or str(source) == REFERENCE_GAIT:
        from planner.reference_gait import generate_reference_gait

        gait = generate_reference_gait()
        start = round(gait.metadata["walk_start_time"] * gait.rate)
        stop = round(gait.metadata["walk_end_time"] * gait.rate)
        walk = gait.slice(start, stop)
        # Its identity is its parameters: placo's solve repeats only to ~1e-12 rad between
        # calls, so the arrays' hash would refuse a resume of the same job.
        parameters = gait.metadata["parameters"]
        return walk, {"kind": REFERENCE_GAIT, "parameters": parameters,
                      "sha256": digest(json.dumps(parameters, sort_keys=True, default=str))}
    path = Path(source)
    if not path.is_file():
        raise LearningError(f"{path}: no such motion file (expected a mocap file or a "
                            "JointTrajectory .npz)")
    if not is_mocap(path):  # a saved JointTrajectory
        trajectory = JointTrajectory.load(path)
        return trajectory, {"kind": "trajectory", "path": str(path),
                            "sha256": trajectory_digest(trajectory)}
    from retarget.pipeline import retarget_file

    options = {**ROBOT_RETARGET_OPTIONS, **(retarget_options or {})}
    trajectory, quality = retarget_file(path, **options)
    return trajectory, {"kind": "mocap", "path": str(path), "sha256": digest(path.read_bytes()),
                        "quality": quality.to_dict(), "retarget_options": options}


def trajectory_digest(trajectory: JointTrajectory) -> str:
    """The content hash of a ``JointTrajectory``: its joint names, rate, joint angles and trunk
    pose (not its metadata)."""
    return digest(",".join(trajectory.joint_names), np.float64(trajectory.rate),
                  trajectory.q, *(() if trajectory.base_pose is None
                                  else (trajectory.base_pose,)))


def is_mocap(source: str | os.PathLike | None) -> bool:
    """True when ``load_motion(source)`` retargets a mocap file: not the reference gait (None or
    ``REFERENCE_GAIT``), not a ``.npz`` trajectory."""
    return (source is not None and str(source) != REFERENCE_GAIT
            and Path(source).suffix.lower() != ".npz")


def close_cycle(samples: np.ndarray) -> np.ndarray:
    """(L, m) one cycle from (L + 1, m) samples whose last is one period after the first: the
    difference between them (a recorded motion is never exactly periodic) is spread linearly
    over the cycle, so that the cycle repeats without a jump. Without it a recorded cycle
    can jump by more than a radian from its last posture to its first, in one command, at
    every repetition."""
    samples = np.asarray(samples, dtype=float)
    length = len(samples) - 1
    drift = samples[-1] - samples[0]
    return samples[:-1] - np.arange(length)[:, None] / length * drift


def motion_contacts(trajectory: JointTrajectory) -> np.ndarray | None:
    """(T, 2) bool: the soles (``SIDES`` order) on the floor in each frame of a motion with a
    trunk pose, by ``retarget.stance.detect_stance`` (low and slow) on the soles' world
    positions; None without a (finite) trunk pose."""
    base = trajectory.base_pose
    if base is None or not np.all(np.isfinite(base)):
        return None
    pose = home_pose()
    columns = index_of(list(trajectory.joint_names))
    positions = np.empty((len(base), 2, 3))
    for t, (q, trunk) in enumerate(zip(trajectory.q, base, strict=True)):
        pose[columns] = q
        soles = sole_poses_in_trunk(pose)
        rotation = Rotation.from_quat(trunk[3:])
        positions[t] = [rotation.apply(soles[side][1]) + trunk[:3] for side in SIDES]
    valid = np.ones((len(base), 1), dtype=bool)
    return np.column_stack([detect_stance(positions[:, [s]], valid, trajectory.rate)
                            for s in range(2)])


def double_support_row(cycle_q: np.ndarray, joints: tuple[str, ...]) -> int:
    """Row of an (L, m) cycle whose soles are most nearly coplanar (both flat on one floor):
    least relative tilt of the soles (rad) plus their height difference in units of the sole
    length; the other joints at home."""
    pose = home_pose()
    columns = index_of(list(joints))
    costs = []
    for q in cycle_q:
        pose[columns] = q
        soles = sole_poses_in_trunk(pose)
        (left, left_at), (right, right_at) = soles["left"], soles["right"]
        tilt = np.arccos(np.clip((left.T @ right)[2, 2], -1.0, 1.0))
        height = abs((left.T @ (right_at - left_at))[2]) / SOLE_SIZE[0]
        costs.append(tilt + height)
    return int(np.argmin(costs))


def centre_posture(centre: str, cycle_q: np.ndarray, joints: tuple[str, ...]) -> np.ndarray | None:
    """The (m,) posture the motion is scaled toward (``ActionSubspace.with_centre``): "origin"
    → None (the cycle's mean, the thesis), "home" → the home pose, "double_support" → the
    cycle's ``double_support_row``."""
    if centre == "origin":
        return None
    if centre == "home":
        return home_pose()[index_of(list(joints))]
    if centre == "double_support":
        return cycle_q[double_support_row(cycle_q, joints)].copy()
    raise LearningError(f"scaling centre is {centre!r}, expected one of {CENTRES}")


def prepare_motion(trajectory: JointTrajectory, dim: int = 3, method: str | None = None,
                   command_period: float = 0.01, description: dict | None = None, *,
                   centre: str | None = None, start: str | None = None) -> MotionSetup:
    """Steps 1–2 of §4.2 on ``trajectory`` (see the module docstring). ``method``: the
    embedding ("rbf" / "spline"; default the thesis's choice for ``dim``).
    centre: what scaling shrinks the motion toward (``CENTRES``, see ``centre_posture``);
    None: "home" for a mocap motion (its mean posture need not stand on the robot), "origin"
    (the thesis) otherwise.  start: the cycle's first posture, "nearest_home" (the default:
    for a walk, the swing sole passing the stance one, so that the blend from home into it
    keeps the soles side by side) or "double_support" (``double_support_row``: for a walk, a
    split stance, into which the blend slides the motion's soles apart while both are down;
    CMU 07_02's by 14 cm, and none of its unoptimised cycles at 1.0 on ``sim-gap:0`` stood
    from there)."""
    mocap = (description or {}).get("kind") == "mocap"
    centre = centre or ("home" if mocap else "origin")
    start = start or "nearest_home"
    if start not in STARTS:
        raise LearningError(f"cycle start is {start!r}, expected one of {STARTS}")
    joints = tuple(n for n in WALKING_JOINTS if n in trajectory.joint_names)
    if len(joints) < dim:
        raise LearningError(f"the motion has {len(joints)} walking joints, fewer than the "
                            f"{dim} eigenpose components asked for")
    theta = trajectory.select(joints)
    cycle = extract_cycle(theta, trajectory.rate)  # the period of the joints that are learned
    n = max(round(cycle.period / command_period), 8)
    frames = cycle.start + np.arange(n + 1) * cycle.period_frames / n
    cycle_q = np.column_stack([np.interp(frames, np.arange(len(theta)), column)
                               for column in theta.T])
    cycle_q = close_cycle(cycle_q)
    home = home_pose()[index_of(list(joints))]
    first = (int(np.argmin(np.sum((cycle_q - home) ** 2, axis=1))) if start == "nearest_home"
             else double_support_row(cycle_q, joints))
    cycle_q = np.roll(cycle_q, -first, axis=0)
    model = EigenposeModel.fit(cycle_q, joints)
    subspace = ActionSubspace.from_joint_cycle(model, cycle_q, dim, method).with_centre(
        centre_posture(centre, cycle_q, joints))
    stance = motion_contacts(trajectory)
    contacts = None if stance is None else ContactSchedule(
        subspace.coords[:, 0],
        np.roll(stance[np.clip(np.round(frames[:-1]).astype(int), 0, len(stance) - 1)],
                -first, axis=0))
    accuracy = float(model.accuracy()[dim - 1])
    source = {**(description or {}), "cycle_frames": [cycle.start, cycle.stop],
              "cycle_period": cycle.period, "cycle_steps": n, "cycle_first_frame": first,
              "cycle_start": start, "scaling_centre": centre,
              "dim": dim, "method": subspace.method, "accuracy": accuracy,
              "joint_names": list(joints),
              "contacts": None if contacts is None else {
                  "left_share": float(contacts.contacts[:, 0].mean()),
                  "right_share": float(contacts.contacts[:, 1].mean())}}
    return MotionSetup(trajectory, cycle_q, subspace, subspace.coords.copy(), command_period,
                       source, contacts)


@dataclass
class LearningResult:
    """out_dir: where everything was written.  report: the report dict (``report.json``).
    plan: the learned ``Plan`` (``LearningConfig.learned_plan``; None if no episode was
    planned).  final_log: the ``SensorLog`` of the run that executed it.  initial_log: the
    first episode's (the unoptimised motion at the start scale).  wall_time: s, the whole
    job's (every invocation's, this one's outputs included)."""

    out_dir: Path
    report: dict[str, Any]
    plan: Plan | None
    final_log: SensorLog | None
    initial_log: SensorLog | None
    wall_time: float
    files: dict[str, Path] = field(default_factory=dict)


def learn(source: str | os.PathLike | None = None, out_dir: str | os.PathLike = "learn-out",
          config: LearningConfig | None = None, *, dim: int = 3, method: str | None = None,
          command_period: float = 0.01, robot_factory: RobotFactory | None = None,
          plots: bool = True, replay: bool = True, progress: bool = True,
          max_runs: int | None = None, restart: bool = False,
          on_start: Callable[[], object] | None = None,
          bridge: BridgeOptions | None = None, retarget_options: dict | None = None,
          motion: tuple[JointTrajectory, dict] | None = None) -> LearningResult:
    """Run the whole job on ``source`` (see ``load_motion``) into ``out_dir``, resuming from
    its checkpoint if there is one (of the same job: ``CheckpointStore.load_state``), or,
    with ``restart``, removing it and its outputs first. ``out_dir`` is checked first
    (``check_output_directory``). ``max_runs`` stops early (the outputs then show the
    progress so far). ``on_start()`` is called when the learning loop starts, after the
    motion is loaded and prepared (``hoap2-learn``'s start-up ends there). ``bridge``: how a
    ``bridge HOST:PORT`` robot is driven (``planner.runner.robot_factory_of``).
    ``retarget_options``: ``load_motion``'s, for a mocap file; ``motion``: what ``load_motion``
    returned, learned instead of loading ``source``. Returns a ``LearningResult``."""
    started = time.perf_counter()
    check_output_directory(out_dir)
    trajectory, description = motion or load_motion(source, retarget_options)
    setup = prepare_motion(trajectory, dim, method, command_period, description)
    return learn_setup(setup, out_dir, config, robot_factory=robot_factory, plots=plots,
                       replay=replay, progress=progress, max_runs=max_runs, started=started,
                       restart=restart, on_start=on_start, bridge=bridge)


def learn_setup(setup: MotionSetup, out_dir: str | os.PathLike,
                config: LearningConfig | None = None, *,
                robot_factory: RobotFactory | None = None, plots: bool = True,
                replay: bool = True, progress: bool = True, max_runs: int | None = None,
                started: float | None = None, restart: bool = False,
                on_start: Callable[[], object] | None = None,
                bridge: BridgeOptions | None = None) -> LearningResult:
    """``learn`` for a prepared motion (commanded at its ``command_period``); ``started``:
    ``time.perf_counter()`` when the invocation began (default: now)."""
    out = check_output_directory(out_dir)
    if robot_factory is None and bridge is not None:
        robot_factory = robot_factory_of(config or LearningConfig(), setup.command_period,
                                         bridge)
    if restart:
        CheckpointStore(out).clear()
        for name in OUTPUT_FILES:
            (out / name).unlink(missing_ok=True)
    loop = LearningLoop(setup.subspace, setup.initial_coords, out, config,
                        command_period=setup.command_period, robot_factory=robot_factory,
                        source=setup.source, contacts=setup.contacts, started=started)
    files: dict[str, Path] = {}
    gap = getattr(loop.runner.robot_factory, "gap", None)
    if gap is not None:  # the perturbations, for evaluation only: never in what the loop reads
        files["robot_gap"] = gap.save(out / "robot_gap.json")
    if on_start is not None:
        on_start()
    state = loop.run(progress=progress, max_runs=max_runs)
    report = loop.report()
    episodes = [i for i, r in enumerate(state.runs) if r["kind"] == "episode"]
    initial_log = loop.store.log(episodes[0]) if episodes else None
    # before the final run (max_runs) the outputs show the last run and the last plan
    shown = loop.learned_run() if state.finished else len(state.runs) - 1
    final_log = loop.store.log(shown) if episodes else None
    learned = loop.learned_plan() if state.finished else (
        None if loop.plan is None else (loop.plan, loop.subspace))
    if learned is not None:
        plan, subspace = learned
        files["plan"] = plan.save(out / "plan.npz")
        files["subspace"] = subspace.save(out / "subspace.npz")
        trajectory = JointTrajectory(final_log.joint_names, 1.0 / setup.command_period,
                                     final_log.q_cmd,
                                     metadata={"source": "planner.learn",
                                               "run": str(loop.store.run_dir(shown))})
        files["learned_trajectory"] = trajectory.save(out / "learned_trajectory.npz")
    figures: dict[str, str] = {}
    if plots and initial_log is not None:
        from planner.plots import eigenpose_figure, gyro_figure_of, save_figure

        files["gyro_plot"], figures["gyro"] = save_figure(gyro_figure_of(loop.store, report),
                                                          out / "gyro.png")
        files["eigenpose_plot"], figures["eigenposes"] = save_figure(
            eigenpose_figure(loop.store, report), out / "eigenposes.png")
    if replay and final_log is not None:
        files["replay"] = write_replay(final_log, out / "replay.html")
    files["report_html"] = out / PAGE_NAME
    report["files"] = {k: str(v) for k, v in files.items()}
    report["wall_time_s"] = loop.wall_time()  # the whole job's, its outputs included
    write_report_page(out, report, figures)
    files["report"] = atomic_write_bytes(out / "report.json",
                                         json.dumps(report, indent=1, default=str).encode())
    loop.save_wall_time()
    return LearningResult(out, report, None if learned is None else learned[0], final_log,
                          initial_log, report["wall_time_s"], files)


def write_replay(sensor_log: SensorLog, path: str | os.PathLike) -> Path:
    """A self-contained meshcat HTML replay of a run (measured joints and trunk pose)."""
    from hoap2_description.viewer import Viewer

    with Viewer() as viewer:
        rate = 1.0 / sensor_log.command_period
        base = sensor_log.base_pose if np.all(np.isfinite(sensor_log.base_pose)) else None
        viewer.animate(rate, q=sensor_log.q, base_pose=base)
        return viewer.save_html(path)
