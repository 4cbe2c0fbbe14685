"""The learning loop (thesis §4.2 steps 3–7, §5.2): execute, record, retrain, re-plan, re-fit.

One *run* executes a motion cycle on a robot: from the home pose (held ``hold_duration``), a
minimum-jerk transition of ``transition_duration`` into the cycle's first posture, then the
cycle ``cycles_per_episode`` times. Joints the subspace does not drive hold the home pose.

1. Start scale (§5.2): the initial cycle is executed at each of ``probe_scales`` (largest first,
   none above ``target_scale``) until one completes without a fall; that run is the first
   episode. ``start_scale`` skips the search.
2. Episode: the cycle part of the run's log (up to a fall, if any) becomes an ``Episode``; the
   predictor is refitted on every episode so far; the ``MotionGenerator`` plans one cycle from
   the last recorded history; the subspace's curve g is refitted to the plan (§4.2: "the
   constraint function is adapted for every learning iteration"). The plan is the next run.
3. Scale schedule: ``episodes_per_scale`` episodes at each scale of ``scale_ladder`` above the
   start scale up to ``target_scale`` (thesis: 0.3, 0.5, 0.7 then 0.8, with 5, 5, 5, 10).
   Moving up scales the last plan and the refitted subspace by the ratio of the scales. If the
   last episode at a scale fell, the schedule stops there: the motion is not ready for more.
4. A final run executes the last plan: the learned motion, as measured.

Every run is checkpointed in ``out_dir/runs/NNN`` (log, executed cycle, plan, predictor,
subspace, report so far), written to a temporary directory and renamed, and then committed by
rewriting ``out_dir/state.json`` atomically. ``LearningLoop.run`` resumes from the last
committed run; the simulation, the fits and the optimiser are seeded, so a resumed run gives the
same results as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import shutil
import time
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from eigenpose.subspace import ActionSubspace
from hoap2_description.angles import wrap_angle
from hoap2_description.fileio import (
    atomic_write_bytes,
    load_archive,
    require,
    save_archive,
    software_versions,
)
from hoap2_description.joints import index_of
from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorLog
from hoap2_description.trajectory import minimum_jerk_profile
from hoap2_description.walk import analyse_walk, first_fall
from hw.robot import Robot, execute
from planner.balance import BalanceFilter, BalanceOptions, ContactSchedule
from planner.episode import Episode
from planner.exceptions import LearningError
from planner.generator import MotionGenerator
from planner.narx import NARX
from planner.objective import (
    THESIS_GYRO_WEIGHTS,
    CenterOfPressureObjective,
    GyroObjective,
    Objective,
)
from planner.plan import Plan
from planner.predictor import Predictor
from planner.rbf import TimeDelayRBF
from planner.search import BruteForce

log = logging.getLogger(__name__)

STATE_FILE = "state.json"
RUNS_DIR = "runs"
CYCLE_KIND = "ExecutedCycle"
PREDICTORS = ("rbf", "narx")
OPTIMISERS = ("fast", "brute_force")
EPSILON_PHASE_RULES = {"max": np.max, "median": np.median}
LEARNED_PLAN_RULES = ("best", "last")
CONTACT_SOURCES = ("motion", "heights")
PREDICTOR_INPUTS = ("points", "polar")


@dataclass(frozen=True)
class LearningConfig:
    """Parameters of a learning run (SI units, rad). Recorded in every checkpoint.

    mode: "phase" (1-D motion-phase optimisation, eq 4.14) or "full" (φ and every offset,
        the thesis's 3-D optimisation for 3-D eigenposes).
    predictor: "rbf" (time-delay RBF, Ch. 4) or "narx" (Ch. 6; sees φ only, eq 6.11);
        predictor_options: keyword arguments of its class.
    predictor_inputs: "points", (φ, r) as the point (r cos φ, r sin φ) and its step
        (``Predictor(radius_column=1)``: shrinking the loop and slowing it are then the same
        input, a shorter step; planner/README.md, "Predictors"), or "polar", the thesis's
        (cos φ, sin φ, r) and per-coordinate steps. A φ-only model is the same either way.
    epsilon_phase: ε_φ, rad; None = ``epsilon_phase_factor`` × the initial cycle's per-step
        phase change by ``epsilon_phase_rule``: "max" its largest (§5.2: ε_φ above the
        motion's largest phase step), "median" its median — robust to a few large steps
        (the closed 20-D sidestep cycle: largest 0.30 rad, median 0.09; with "max" its plans
        ran the cycle 2–3× fast and stood still; see planner/README.md).
    min_phase_step_factor: the phase advances at least this fraction of the initial cycle's
        mean step (2π / L) per step, so that a plan completes its cycle in at most L / factor
        steps: Γ alone would be least for a motion that stops (see planner/README.md).
    max_phase_change_factor: consecutive phase steps of a plan differ by at most this
        fraction of the initial cycle's mean step (``MotionGenerator(max_phase_change=…)``);
        None (the thesis): unbounded, and greedy plans switch between the slowest and the
        fastest step the box allows.
    epsilon_offsets: ε of r, h… in "full" mode (thesis: 0.5), eigenpose units.
    out_of_range_cost: the planner's cost per predictor input outside the training range
        (``MotionGenerator(out_of_range_cost=…)``; 0 = the thesis's unbounded search).
    objective_weights: λ of Γ for gyro x, y, z (default: the thesis's, yaw doubled).
    pressure_weight: per m², weight of the feet's centre-of-pressure term added to Γ
        (``CenterOfPressureObjective``; the thesis's §7.8 proposal); > 0 puts the 8 foot
        forces in the predictor's state. 0 (default): the gyro alone, as the thesis. 2500
        makes a 2 cm CoP offset count as much as 1 rad/s of gyro.
    optimiser: "fast" (golden section / cross-entropy) or "brute_force" (the thesis's grid).
    cycles_per_episode: cycles executed per run.  hold_duration, transition_duration: s at
        home and s of the blend into the first posture.  settle: s the robot settles at home
        before the clock starts.
    target_scale: no scale above it is probed or learned at.  scale_ladder: the scales
        learned at after the start scale (those above it, up to ``target_scale``).
        probe_scales: scales tried, largest first, when searching the start scale.
    episodes_per_scale: learning episodes at each scale; final_episodes: at the last scale
        (None: the same).  start_scale: skip the search and start here, even if the motion
        falls there (the episodes learn from what was recorded before the fall).
    seed: seeds the predictor fits, the optimiser and the simulation.
    kp, kv, friction: the simulated robot's servo gains and floor friction.
    balance: run every run's joint targets through the ``planner.balance.BalanceFilter``
        (feet planted, the CoM on a pendulum path over the support, the heading smoothed) with
        ``balance_options`` (``BalanceOptions`` fields; default True, beyond the thesis);
        False (the thesis): the motion as scaled and planned. The episodes' actions stay the
        planned coordinates: the filter is part of the plant the predictor learns.
    contacts: which soles the balance filter takes to be on the floor. "heights" (default):
        judged from the soles' heights in the trunk's frame (``BalanceFilter``); "motion": the
        source motion's own stance at each command's phase (the loop's ``contacts``, a
        ``ContactSchedule``), where the source has one. "motion" makes the filtered cycles
        step as the human did (the sidestep to its side, the walk at 0.5 forward where
        "heights" steps in place); in the simulation the sidestep then needs a swing floor
        (``balance_options={"min_clearance": 0.01}``) and walks the human's way, the walk
        falls (planner/README.md, "Contacts"), so it is not the default.
    learned_plan: which plan the job gives as the learned one. "last" (the thesis): the
        last plan, which the final run executes. "best" (default): of the runs that executed,
        unperturbed, a plan made at their scale (the final run is one) and did not fall, those
        at the highest such scale — the last one unless every plan there fell — and of them
        the one whose measured Γ (``measured_cost``: the objective's mean over the run's
        cycles) is least; the last plan if none qualifies. Episodes of the learned cycles
        alternate between falling and walking (planner/README.md, case 3).
    min_step_fraction: a "best" candidate must also take at least this fraction of the
        touch-downs of the first episode (the unoptimised motion): a plan that calms the gyro
        by sliding its soles instead of stepping has given up the motion (planner/README.md,
        case 2: 0 touch-downs in 8 cycles). 0 = any run.
    exploration: std, eigenpose units, of smooth seeded perturbations added to r, h… of every
        executed cycle but the first and the last of each episode (``explored_coords``), so
        that the predictor sees the offsets varied for a given state; 0 (default): the cycle
        is repeated unchanged, as the thesis.  exploration_smoothing: s, the std of the
        Gaussian low-pass applied to the perturbations.
    """

    mode: str = "phase"
    predictor: str = "rbf"
    predictor_options: dict[str, Any] = field(default_factory=dict)
    predictor_inputs: str = "points"
    epsilon_phase: float | None = None
    epsilon_phase_factor: float = 2.0
    epsilon_phase_rule: str = "max"
    min_phase_step_factor: float = 0.5
    max_phase_change_factor: float | None = None
    epsilon_offsets: float = 0.5
    out_of_range_cost: float = 0.0
    objective_weights: tuple[float, float, float] = THESIS_GYRO_WEIGHTS
    pressure_weight: float = 0.0
    optimiser: str = "fast"
    cycles_per_episode: int = 8
    hold_duration: float = 0.5
    transition_duration: float = 1.0
    settle: float = 0.5
    target_scale: float = 1.0
    scale_ladder: tuple[float, ...] = (0.3, 0.5, 0.7, 0.8, 1.0)
    probe_scales: tuple[float, ...] = (1.0, 0.8, 0.7, 0.5, 0.3, 0.2, 0.1)
    episodes_per_scale: int = 3
    final_episodes: int | None = None
    start_scale: float | None = None
    seed: int = 0
    kp: float = 300.0
    kv: float = 3.0
    friction: float = 1.0
    exploration: float = 0.0
    exploration_smoothing: float = 0.1
    balance: bool = True
    balance_options: dict[str, Any] = field(default_factory=dict)
    contacts: str = "heights"
    learned_plan: str = "best"
    min_step_fraction: float = 0.5

    def __post_init__(self) -> None:
        choices = {"mode": ("phase", "full"), "predictor": PREDICTORS,
                   "epsilon_phase_rule": tuple(EPSILON_PHASE_RULES),
                   "contacts": CONTACT_SOURCES, "predictor_inputs": PREDICTOR_INPUTS,
                   "learned_plan": LEARNED_PLAN_RULES, "optimiser": OPTIMISERS}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise LearningError(f"LearningConfig.{name} is {getattr(self, name)!r}, "
                                    f"expected one of {tuple(allowed)}")
        for name in ("cycles_per_episode", "episodes_per_scale"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise LearningError(f"LearningConfig.{name} is {getattr(self, name)!r}, "
                                    "expected an int >= 1")
        if self.final_episodes is not None and not self.final_episodes >= 1:
            raise LearningError(f"LearningConfig.final_episodes is {self.final_episodes!r}, "
                                "expected >= 1 or None")
        scales = (self.target_scale, *self.scale_ladder, *self.probe_scales,
                  *(() if self.start_scale is None else (self.start_scale,)))
        if not all(np.isfinite(s) and s > 0 for s in scales):
            raise LearningError(f"LearningConfig scales {scales}: expected positive numbers")
        if self.start_scale is None and not any(s <= self.target_scale
                                                for s in self.probe_scales):
            raise LearningError(f"no probe scale in {self.probe_scales} is at or below the "
                                f"target scale {self.target_scale}")
        if self.start_scale is not None and self.start_scale > self.target_scale:
            raise LearningError(f"start_scale {self.start_scale} is above target_scale "
                                f"{self.target_scale}")
        for name in ("hold_duration", "transition_duration", "settle", "exploration",
                     "exploration_smoothing", "min_step_fraction"):
            if not getattr(self, name) >= 0:
                raise LearningError(f"LearningConfig.{name} is {getattr(self, name)}, "
                                    "expected >= 0")

        if self.max_phase_change_factor is not None and not self.max_phase_change_factor > 0:
            raise LearningError(f"LearningConfig.max_phase_change_factor is "
                                f"{self.max_phase_change_factor}, expected > 0 or None")
        known = {f.name for f in dataclasses.fields(BalanceOptions)}
        unknown = sorted(set(self.balance_options) - known)
        if unknown:
            raise LearningError(f"LearningConfig.balance_options has unknown settings "
                                f"{unknown}; expected some of {sorted(known)}")
        BalanceOptions(**self.balance_options)  # validates the values now, not at a run

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> LearningConfig:
        known = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise LearningError(f"unknown learning settings {unknown}; expected some of "
                                f"{sorted(known)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})

    def schedule(self, start: float) -> list[tuple[float, int]]:
        """(scale, episodes): ``start``, then the ladder's scales above it up to
        ``target_scale`` (an empty ladder learns at the start scale only)."""
        scales = [start, *sorted(s for s in set(self.scale_ladder)
                                  if start < s <= self.target_scale + 1e-12)]
        last = self.final_episodes or self.episodes_per_scale
        return [(s, last if i == len(scales) - 1 else self.episodes_per_scale)
                for i, s in enumerate(scales)]

    def probes(self) -> list[float]:
        """Scales to try for the start, largest first."""
        if self.start_scale is not None:
            return [self.start_scale]
        return sorted({s for s in self.probe_scales if s <= self.target_scale + 1e-12},
                      reverse=True)

    @property
    def sensors(self) -> tuple[str, ...]:
        """The sensors of a learning episode's state (gyro first)."""
        return ("gyro", "foot_forces") if self.pressure_weight > 0 else ("gyro",)

    def make_objective(self) -> Objective:
        """Γ: the gyro term (eq 4.6), plus the foot-pressure term if ``pressure_weight``."""
        gyro = GyroObjective(self.objective_weights)
        if self.pressure_weight <= 0:
            return gyro
        return gyro + self.pressure_weight * CenterOfPressureObjective(range(3, 11))

    def make_balance_filter(self) -> BalanceFilter | None:
        """The run's ``BalanceFilter`` if ``balance``, else None."""
        return BalanceFilter(BalanceOptions(**self.balance_options)) if self.balance else None

    def make_predictor(self) -> Predictor:
        # the coordinates are [φ, r, h…] (eigenpose.cylindrical), so r is column 1
        chosen = {"seed": self.seed,
                  "radius_column": 1 if self.predictor_inputs == "points" else None,
                  **self.predictor_options}
        if self.predictor == "narx":
            return NARX(**{"action_columns": (0,), **chosen})
        return TimeDelayRBF(**chosen)


RobotFactory = Callable[[LearningConfig], Robot]
"""Makes a robot standing at the home pose, ready for one run."""


def simulated_robot(config: LearningConfig, command_period: float = 0.01) -> Robot:
    """The MuJoCo HOAP-2 behind the safety layer, settled at the home pose."""
    from hw.safety import SafeRobot
    from sim.backend import MujocoRobot
    from sim.model import ServoGains
    from sim.simulation import Simulation

    simulation = Simulation(command_period=command_period, seed=config.seed,
                            gains=ServoGains(kp=config.kp, kv=config.kv),
                            friction=config.friction)
    simulation.reset(home_pose(), settle=config.settle)
    return SafeRobot(MujocoRobot(simulation))


def scale_coords(coords: np.ndarray, factor: float) -> np.ndarray:
    """(N, n) coordinates [φ, r, h…] with r, h… multiplied by ``factor`` (§3.4). Executed
    through ``subspace.scaled(factor)`` they are postures scaled about the subspace's centre
    (the frame's origin, or the posture of ``ActionSubspace.with_centre``)."""
    scaled = np.array(coords, dtype=float)
    scaled[:, 1:] *= factor
    return scaled


def minimum_jerk(q_from: np.ndarray, q_to: np.ndarray, n: int) -> np.ndarray:
    """(n, J) blend strictly between two poses (both ends excluded), minimum-jerk timing."""
    return q_from + minimum_jerk_profile(n)[:, None] * (q_to - q_from)


@dataclass(frozen=True)
class RunTargets:
    """targets: (T, 25) joint targets, rad, canonical order, one per command period.
    cycle_start: row of the first cycle command.  cycle_length: commands per cycle."""

    targets: np.ndarray
    cycle_start: int
    cycle_length: int


def run_targets(joint_names: tuple[str, ...], cycle_q: np.ndarray, n_cycles: int,
                command_period: float, hold_duration: float,
                transition_duration: float, balance: BalanceFilter | None = None,
                cycle_contacts: np.ndarray | None = None) -> RunTargets:
    """Home (held), a blend into the cycle's first posture, then the (L, m) cycle n times;
    joints not in ``joint_names`` hold the home pose. With ``balance`` the whole run is passed
    through that filter, with ``cycle_contacts`` ((L, 2) bool, the soles on the floor at the
    cycle's rows, if known; both at home, the first row's in the blend toward it: held on both
    soles, the blend of the CMU walk fell in 0.6 s)."""
    home = home_pose()
    cycle = np.tile(home, (len(cycle_q), 1))
    cycle[:, index_of(list(joint_names))] = cycle_q
    hold = np.tile(home, (round(hold_duration / command_period), 1))
    blend = minimum_jerk(home, cycle[0], round(transition_duration / command_period))
    targets = np.vstack([hold, blend, np.tile(cycle, (n_cycles, 1))])
    if balance is not None:
        contacts = None if cycle_contacts is None else np.vstack([
            np.ones((len(hold), 2), dtype=bool), np.tile(cycle_contacts[0], (len(blend), 1)),
            np.tile(cycle_contacts, (n_cycles, 1))])
        targets = balance(targets, 1.0 / command_period, contacts).q
    return RunTargets(targets, len(hold) + len(blend), len(cycle))


def explored_coords(coords: np.ndarray, n_cycles: int, std: float, smoothing: float,
                    rng: np.random.Generator) -> np.ndarray:
    """(n_cycles · L, n): the (L, n) cycle repeated, its r, h… perturbed in every cycle but the
    first and the last by Gaussian noise low-passed with a Gaussian of ``smoothing`` steps,
    tapered to 0 at both ends (no jump into or out of the perturbed cycles; the last cycle,
    the planner's history, is the plain cycle) and scaled to ``std`` per coordinate over
    the perturbed cycles.
    ``std`` 0 or fewer than 3 cycles: the plain repetition."""
    from scipy.ndimage import gaussian_filter1d
    from scipy.signal.windows import tukey

    repeated = np.tile(coords, (n_cycles, 1))
    if std <= 0 or n_cycles < 3:
        return repeated
    length = len(coords)
    rows = (n_cycles - 2) * length
    noise = gaussian_filter1d(rng.standard_normal((rows, coords.shape[1] - 1)),
                              max(smoothing, 1e-9), axis=0, mode="nearest")
    noise *= tukey(rows, min(1.0, 6 * max(smoothing, 1.0) / rows))[:, None]
    repeated[length:length + rows, 1:] += noise * (std / noise.std(axis=0))
    return repeated


def slice_log(sensor_log: SensorLog, start: int, stop: int) -> SensorLog:
    """Rows [start, stop) of a log."""
    return dataclasses.replace(sensor_log, **{name: getattr(sensor_log, name)[start:stop]
                                              for name in SensorLog.ARRAYS})


def cycle_episode(sensor_log: SensorLog, coords: np.ndarray, cycle_start: int,
                  order: int, sensors: tuple[str, ...] = ("gyro",)) -> Episode | None:
    """The cycle part of a run's log, up to its first fall, paired with the (L, n) coordinates
    of the executed cycle; None when too little of it was recorded to learn from."""
    stop = first_fall(sensor_log)
    stop = len(sensor_log) if stop is None else stop
    if stop - cycle_start < order + 2:
        return None
    rows = stop - cycle_start
    tiled = np.tile(coords, (int(np.ceil(rows / len(coords))), 1))[:rows]
    return Episode.from_sensor_log(slice_log(sensor_log, cycle_start, stop), tiled, sensors)


def executed_coords(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """The coordinates a checkpointed run executed (``executed.npz``): its explored cycles if
    it had any, else its cycle."""
    return arrays.get("explored", arrays["coords"])


def run_summary(sensor_log: SensorLog, targets: RunTargets) -> dict[str, Any]:
    """Figures of a run's cycle part: gyro RMS per axis, fall, distance, drift, steps and the
    share of the time one sole alone carries the robot (``single_support``)."""
    walk = analyse_walk(slice_log(sensor_log, targets.cycle_start, len(sensor_log)))
    fall = first_fall(sensor_log)
    return {
        "gyro_rms": list(walk.gyro_rms), "fell": fall is not None,
        "fall_time": None if fall is None else float(sensor_log.time[fall]),
        "distance": walk.distance, "lateral_drift": walk.lateral_drift,
        "yaw_drift_deg": walk.yaw_drift_deg, "max_yaw_deg": walk.max_yaw_deg,
        "steps": walk.steps, "single_support": walk.single_support_fraction,
        "speed": walk.speed, "duration": walk.duration,
    }


@dataclass
class LearningState:
    """What a checkpoint holds to continue (everything else is recomputed from the runs).

    runs: one summary dict per committed run, in order.  stage: index into the schedule (−1
    while searching the start scale).  episodes_done: episodes completed at this stage.
    schedule: (scale, episodes) list once the start scale is known.
    """

    runs: list[dict[str, Any]] = field(default_factory=list)
    stage: int = -1
    episodes_done: int = 0
    schedule: list[tuple[float, int]] = field(default_factory=list)
    finished: bool = False


class LearningLoop:
    """subspace: the ``ActionSubspace`` of the motion at scale 1.
    initial_coords: (L, n) coordinates of its cycle, one per command period (e.g.
        ``subspace.coords`` sampled at the command rate), executed first.
    out_dir: checkpoint directory (created).  config: ``LearningConfig``.
    command_period: s per command.  robot_factory: a fresh robot at home for each run
    (default: ``simulated_robot``).  source: a description of the motion, for the report.
    contacts: the motion's ``ContactSchedule`` (``planner.pipeline.motion_contacts``), used by
    the balance filter when ``config.contacts`` is "motion"; None: judged from heights.
    """

    def __init__(self, subspace: ActionSubspace, initial_coords: np.ndarray,
                 out_dir: str | Path, config: LearningConfig | None = None, *,
                 command_period: float = 0.01, robot_factory: RobotFactory | None = None,
                 source: dict[str, Any] | None = None,
                 contacts: ContactSchedule | None = None) -> None:
        self.subspace = subspace
        self.initial_coords = np.asarray(initial_coords, dtype=float)
        if self.initial_coords.ndim != 2 or self.initial_coords.shape[1] != subspace.dim:
            raise LearningError(f"initial_coords has shape {self.initial_coords.shape}, "
                                f"expected (L, {subspace.dim})")
        self.out_dir = Path(out_dir)
        self.config = config or LearningConfig()
        self.command_period = float(command_period)
        self.robot_factory = robot_factory or (
            lambda cfg: simulated_robot(cfg, self.command_period))
        self.source = dict(source or {})
        self.contacts = contacts if self.config.contacts == "motion" else None
        self.joint_names = tuple(subspace.model.joint_names)
        steps = np.diff(np.unwrap(self.initial_coords[:, 0]))
        typical = EPSILON_PHASE_RULES[self.config.epsilon_phase_rule](np.abs(steps))
        self.epsilon_phase = float(self.config.epsilon_phase or min(
            self.config.epsilon_phase_factor * typical, 2 * np.pi - 1e-6))
        self.min_phase_step = self.config.min_phase_step_factor * 2 * np.pi / len(
            self.initial_coords)
        if not 0 <= self.min_phase_step < self.epsilon_phase:
            raise LearningError(f"the minimum phase step {self.min_phase_step:.4f} rad is not "
                                f"below ε_φ = {self.epsilon_phase:.4f} rad: lower "
                                "min_phase_step_factor")
        mean_step = 2 * np.pi / len(self.initial_coords)
        factor = self.config.max_phase_change_factor
        self.max_phase_change = None if factor is None else factor * mean_step
        self.objective = self.config.make_objective()
        self.balance_filter = self.config.make_balance_filter()
        self.order = self.config.make_predictor().order
        self.episodes: list[Episode] = []
        self.state = LearningState()
        self.current_coords = self.initial_coords
        self.predictor: Predictor | None = None
        self.plan: Plan | None = None

    # ---------------------------------------------------------------- public API
    def run(self, progress: bool = True, max_runs: int | None = None) -> LearningState:
        """Learn until the schedule is done (or ``max_runs`` more runs), resuming from the
        checkpoint in ``out_dir`` if there is one. Returns the state (``runs`` = report rows)."""
        self._resume()
        bar = tqdm(total=self._expected_runs(), initial=len(self.state.runs), unit="run",
                   desc="learning", disable=not progress)
        done = 0
        try:
            while not self.state.finished and (max_runs is None or done < max_runs):
                self._step()
                done += 1
                bar.total = max(self._expected_runs(), len(self.state.runs))
                bar.update(1)
                last = self.state.runs[-1]
                bar.set_postfix_str(f"{last['kind']} scale {last['scale']:.2f} gyro "
                                    + "/".join(f"{v:.3f}" for v in last["gyro_rms"])
                                    + (" FELL" if last["fell"] else ""))
        finally:
            bar.close()
        return self.state

    def report(self) -> dict[str, Any]:
        """The report so far: configuration, source, start scale and one row per run."""
        episodes = [r for r in self.state.runs if r["kind"] != "probe"]
        return {
            "source": self.source, "config": self.config.to_dict(),
            "epsilon_phase": self.epsilon_phase, "min_phase_step": self.min_phase_step,
            "max_phase_change": self.max_phase_change,
            "joint_names": list(self.joint_names),
            "dim": self.subspace.dim, "method": self.subspace.method,
            "command_period": self.command_period,
            "start_scale": episodes[0]["scale"] if episodes else None,
            "schedule": [list(s) for s in self.state.schedule],
            "finished": self.state.finished, "learned_run": self.learned_run(),
            "runs": self.state.runs,
            "software_versions": software_versions(),
        }

    def learned_run(self) -> int | None:
        """Index (into ``state.runs``) of the run that executed the learned plan, by
        ``config.learned_plan``; None until the final run."""
        runs = self.state.runs
        if not self.state.finished:
            return None
        last = len(runs) - 1
        if self.config.learned_plan == "last":
            return last
        first = next(r for r in runs if r["kind"] != "probe")
        min_steps = self.config.min_step_fraction * first["steps"]
        standing = [k for k in range(1, last + 1)
                    if runs[k - 1]["kind"] == "episode"  # made the plan run k executed
                    and runs[k - 1]["scale"] == runs[k]["scale"]
                    and not runs[k]["fell"] and not runs[k].get("explored")
                    and runs[k]["steps"] >= min_steps
                    and runs[k].get("measured_cost") is not None]
        if not standing:
            return last
        scale = max(runs[k]["scale"] for k in standing)
        return min((k for k in standing if runs[k]["scale"] == scale),
                   key=lambda k: runs[k]["measured_cost"])

    def learned_plan(self) -> tuple[Plan, ActionSubspace] | None:
        """The learned ``Plan`` (``learned_run``'s) and the subspace it was executed in; None
        until the final run or if no plan was made."""
        run = self.learned_run()
        if run is None or run == 0 or self.state.runs[run - 1]["kind"] != "episode":
            return None
        planned = self.run_dir(run - 1)
        return Plan.load(planned / "plan.npz"), ActionSubspace.load(planned / "subspace.npz")

    # ---------------------------------------------------------------- one run
    def _step(self) -> None:
        state, config = self.state, self.config
        index = len(state.runs)
        if state.stage < 0:
            probes = config.probes()
            tried = sum(r["kind"] == "probe" for r in state.runs)
            scale = probes[tried]
            coords = scale_coords(self.initial_coords, scale)
            probed = self.subspace.scaled(scale)
            summary, sensor_log, episode, explored = self._execute(coords, scale, probed)
            searching = config.start_scale is None
            if searching and summary["fell"] and tried + 1 < len(probes):
                summary["kind"] = "probe"
                self._commit(index, summary, sensor_log, coords, executed=probed,
                             explored=explored)
                return
            if searching and summary["fell"]:
                raise LearningError(
                    f"the motion falls at every probe scale {probes}: try smaller scales "
                    "(probe_scales)")
            state.schedule = config.schedule(scale)
            state.stage, state.episodes_done = 0, 0
            summary["kind"] = "episode"
            self.subspace = probed
        else:
            scale, _ = state.schedule[min(state.stage, len(state.schedule) - 1)]
            coords = self.current_coords
            final = state.stage >= len(state.schedule)
            summary, sensor_log, episode, explored = self._execute(coords, scale,
                                                                   explore=not final)
            summary["kind"] = "final" if final else "episode"
        if summary["kind"] == "final":
            state.finished = True
            self._commit(index, summary, sensor_log, coords)
            return
        self._learn(index, summary, sensor_log, coords, episode, explored)

    def _learn(self, index: int, summary: dict[str, Any], sensor_log: SensorLog,
               coords: np.ndarray, episode: Episode | None,
               explored: np.ndarray | None) -> None:
        state, config = self.state, self.config
        if episode is not None:
            self.episodes.append(episode)
        if not self.episodes:
            raise LearningError(f"run {index} recorded no cycle before falling: nothing to "
                                "learn from")
        started = time.perf_counter()
        predictor = config.make_predictor().fit(self.episodes)
        summary["fit_s"] = time.perf_counter() - started
        summary["training_rows"] = predictor.fit_info.get("n_rows")
        history, order = self.episodes[-1], self.order
        generator = MotionGenerator(
            predictor, self.subspace, epsilon_phase=self.epsilon_phase, mode=config.mode,
            epsilon_offsets=config.epsilon_offsets, objective=self.objective,
            optimiser=BruteForce() if config.optimiser == "brute_force" else None,
            joint_names=self.joint_names, seed=config.seed + index,
            min_phase_step=self.min_phase_step, out_of_range_cost=config.out_of_range_cost,
            max_phase_change=self.max_phase_change)
        # a_{t-1} led to s_t (Episode's alignment): the actions before the last state.
        last = len(history) - 1
        previous_step = (float(wrap_angle(history.actions[last - 1, 0]
                                          - history.actions[last - 2, 0]))
                         if last >= 2 else None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            plan = generator.plan_cycle(history.states[-order:],
                                        history.actions[len(history) - order:last],
                                        self.command_period,
                                        max_steps=4 * len(self.initial_coords), episode=index,
                                        previous_step=previous_step)
        summary["warnings"] = [str(w.message) for w in caught]
        timings = plan.metadata["timings"]
        summary.update(planning_s=timings["planning_s"], plan_steps=plan.n_steps,
                       plan_completed=plan.metadata["completed"],
                       predicted_cost=float(plan.predicted_cost.mean()),
                       plan_out_of_range=int(np.count_nonzero(plan.out_of_range)))
        subspace = self.subspace.refit(plan.coords)
        state.episodes_done += 1
        next_coords = plan.coords
        scale, episodes = state.schedule[state.stage]
        if state.episodes_done >= episodes:
            if summary["fell"] and state.stage + 1 < len(state.schedule):
                log.warning("the last episode at scale %.2f fell: not scaling up", scale)
                state.schedule = state.schedule[: state.stage + 1]
            state.stage += 1
            state.episodes_done = 0
            if state.stage < len(state.schedule):
                factor = state.schedule[state.stage][0] / scale
                subspace = subspace.scaled(factor)
                next_coords = scale_coords(plan.coords, factor)
        executed = self.subspace
        self.predictor, self.plan = predictor, plan
        self.subspace, self.current_coords = subspace, next_coords
        self._commit(index, summary, sensor_log, coords, predictor, plan, executed, explored)

    def _execute(self, coords: np.ndarray, scale: float, subspace: ActionSubspace | None = None,
                 explore: bool = True
                 ) -> tuple[dict[str, Any], SensorLog, Episode | None, np.ndarray | None]:
        """Run ``coords`` (L, n); with ``config.exploration`` (and ``explore``), perturbed by
        ``explored_coords`` (seeded by the run), returned as the 4th element (else None). The
        3rd is the run's ``cycle_episode`` (the executed coordinates paired with the readings),
        also the source of its ``measured_cost``."""
        config = self.config
        subspace = subspace or self.subspace
        explored = None
        if explore and config.exploration > 0 and config.cycles_per_episode >= 3:
            explored = explored_coords(
                coords, config.cycles_per_episode, config.exploration,
                config.exploration_smoothing / self.command_period,
                np.random.default_rng([config.seed, len(self.state.runs)]))
            targets = dataclasses.replace(
                run_targets(self.joint_names, subspace.to_joints(explored), 1,
                            self.command_period, config.hold_duration,
                            config.transition_duration, self.balance_filter,
                            self._contacts(explored)),
                cycle_length=len(coords))
        else:
            targets = run_targets(self.joint_names, subspace.to_joints(coords),
                                  config.cycles_per_episode, self.command_period,
                                  config.hold_duration, config.transition_duration,
                                  self.balance_filter, self._contacts(coords))
        started = time.perf_counter()
        with self.robot_factory(config) as robot:
            sensor_log = execute(robot, targets.targets,
                                 {"cycle_start": targets.cycle_start,
                                  "cycle_length": targets.cycle_length, "scale": scale})
        episode = cycle_episode(sensor_log, coords if explored is None else explored,
                                targets.cycle_start, self.order, config.sensors)
        summary = {"run": len(self.state.runs), "scale": float(scale),
                   "cycle_steps": len(coords), "cycle_duration": len(coords) * self.command_period,
                   "execute_s": time.perf_counter() - started, "explored": explored is not None,
                   "measured_cost": None if episode is None
                   else float(self.objective(episode.states).mean()),
                   **run_summary(sensor_log, targets)}
        log.info("run %d scale %.2f: gyro %s, %s", summary["run"], scale,
                 np.round(summary["gyro_rms"], 3), "fell" if summary["fell"] else "no fall")
        return summary, sensor_log, episode, explored

    def _contacts(self, coords: np.ndarray) -> np.ndarray | None:
        """(N, 2) soles on the floor at the phases of (N, n) coordinates, if known."""
        return None if self.contacts is None else self.contacts.at(coords[:, 0])

    # ---------------------------------------------------------------- checkpoints
    def run_dir(self, index: int) -> Path:
        return self.out_dir / RUNS_DIR / f"{index:03d}"

    def _commit(self, index: int, summary: dict[str, Any], sensor_log: SensorLog,
                coords: np.ndarray, predictor: Predictor | None = None,
                plan: Plan | None = None, executed: ActionSubspace | None = None,
                explored: np.ndarray | None = None) -> None:
        """Checkpoint a run; ``executed``: the subspace it ran in (default: the current);
        ``explored``: its perturbed coordinates, all cycles (``explored_coords``), if any."""
        self.state.runs.append(summary)
        final = self.run_dir(index)
        staging = final.with_name(final.name + ".partial")
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        sensor_log.save(staging / "log.npz")
        save_archive(staging / "executed.npz", CYCLE_KIND,
                     {"coords": coords, "q": (executed or self.subspace).to_joints(coords),
                      **({} if explored is None else {"explored": explored})},
                     {"kind": summary["kind"], "scale": summary["scale"]})
        if plan is not None:
            plan.save(staging / "plan.npz")
            predictor.save(staging / "predictor.npz")
        self.subspace.save(staging / "subspace.npz")
        save_archive(staging / "next.npz", CYCLE_KIND, {"coords": self.current_coords}, {})
        atomic_write_bytes(staging / "report.json",
                           json.dumps(self.report(), indent=1, default=_json).encode())
        shutil.rmtree(final, ignore_errors=True)
        staging.rename(final)
        state = {"runs": self.state.runs, "stage": self.state.stage,
                 "episodes_done": self.state.episodes_done,
                 "schedule": self.state.schedule, "finished": self.state.finished,
                 "config": self.config.to_dict(), "source": self.source}
        atomic_write_bytes(self.out_dir / STATE_FILE,
                           json.dumps(state, indent=1, default=_json).encode())

    def _resume(self) -> None:
        path = self.out_dir / STATE_FILE
        if not path.exists() or self.state.runs:
            return
        try:
            saved = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise LearningError(f"{path}: cannot read the checkpoint state ({exc})") from None
        if saved.get("config") != self.config.to_dict():
            raise LearningError(
                f"{path}: the checkpoint was made with different settings; use another "
                "output directory (or delete it) to start afresh")
        self.state = LearningState(saved["runs"], saved["stage"], saved["episodes_done"],
                                   [tuple(s) for s in saved["schedule"]], saved["finished"])
        for index, summary in enumerate(self.state.runs):
            run = self.run_dir(index)
            if summary["kind"] == "probe":
                continue
            arrays, _ = load_archive(run / "executed.npz", CYCLE_KIND)
            require(arrays, run / "executed.npz", "coords")
            sensor_log = SensorLog.load(run / "log.npz")
            episode = cycle_episode(sensor_log, executed_coords(arrays),
                                    int(sensor_log.metadata["cycle_start"]), self.order,
                                    self.config.sensors)
            if episode is not None and summary["kind"] == "episode":
                self.episodes.append(episode)
        last = self.run_dir(len(self.state.runs) - 1)
        self.subspace = ActionSubspace.load(last / "subspace.npz")
        arrays, _ = load_archive(last / "next.npz", CYCLE_KIND)
        self.current_coords = arrays["coords"]
        if (last / "plan.npz").exists():
            self.plan = Plan.load(last / "plan.npz")
            self.predictor = Predictor.load(last / "predictor.npz")
        log.info("resumed from %s after %d runs", path, len(self.state.runs))

    def _expected_runs(self) -> int:
        schedule = self.state.schedule or self.config.schedule(self.config.probes()[0])
        probes = sum(r["kind"] == "probe" for r in self.state.runs)
        return probes + sum(e for _, e in schedule) + 1


def _json(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} as JSON")
