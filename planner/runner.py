"""Run execution: one run of a motion cycle on a robot, from targets to a summary of its log.

A *run* (thesis §4.2 step 3) executes a cycle on a fresh robot standing at home: the home pose
held ``hold_duration``, a minimum-jerk transition of ``transition_duration`` into the cycle's
first posture, then the cycle ``cycles_per_episode`` times, optionally through the balance
filter. Joints the subspace does not drive hold the home pose. ``Runner`` does this with a
``LearningConfig``'s settings (``coords_targets``/``joint_targets``, then ``run``); the
learning loop and ``bench/learning.py`` both run through it. The functions below build the
targets (``run_targets``, ``explored_coords``) and read the log back (``cycle_episode``,
``run_summary``).
"""

from __future__ import annotations

import dataclasses
import importlib
import logging
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from eigenpose.subspace import ActionSubspace
from hoap2_description.joints import index_of
from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorFrame, SensorLog
from hoap2_description.trajectory import minimum_jerk_profile
from hoap2_description.walk import WalkAnalysis, analyse_walk, first_fall, is_stepping, slice_log
from hw.exceptions import RobotError
from hw.robot import Robot, execute
from planner.balance import BalanceFilter, ContactSchedule
from planner.config import LearningConfig
from planner.episode import Episode
from planner.exceptions import LearningError

if TYPE_CHECKING:
    from sim.robots import SimulatedRobots

log = logging.getLogger(__name__)

RobotFactory = Callable[[LearningConfig], Robot]
"""Makes a robot standing at the home pose, ready for one run."""

BRIDGE_PREFIX = "bridge "
"""A ``LearningConfig.robot`` spelled ``bridge HOST:PORT`` is the robot behind ``hoap2-bridge``
at that address: the physical HOAP-2, or the emulated one (``hoap2-bridge --emulated``)."""
ROBOT_SPECS = ("sim", "sim-gap:SEED", BRIDGE_PREFIX + "HOST:PORT")
"""Every robot spec: ``sim.robots.ROBOT_SPECS`` and the bridge's."""
PACINGS = ("realtime", "lockstep")
"""``hw.Hoap2Robot``'s pacings: "realtime" for the physical robot, "lockstep" only against an
emulated bridge (it sends the next command as soon as the last one is simulated)."""
FALL_CHECK_PERIODS = 5
"""A run on a bridge robot evaluates the fall rule (``first_fall``) on its log so far every
this many command periods (50 ms at 10 ms)."""


def bridge_address(spec: str) -> tuple[str, int] | None:
    """(host, port) of a ``bridge HOST:PORT`` spec, None for another spec; ``LearningError``
    naming the spec for a malformed address."""
    if not spec.startswith(BRIDGE_PREFIX):
        return None
    address = spec[len(BRIDGE_PREFIX):].strip()
    host, _, port = address.rpartition(":")
    if not (host and port.isascii() and port.isdigit() and 0 < int(port) < 65536):
        raise LearningError(f"robot '{spec}': expected {BRIDGE_PREFIX}HOST:PORT (a port "
                            "1-65535), e.g. 'bridge 127.0.0.1:15000'")
    return host, int(port)


def bridge_spec_as_one(argv: Sequence[str]) -> list[str]:
    """A command line with ``--robot bridge HOST:PORT`` (two arguments) joined into the one
    spec ``--robot "bridge HOST:PORT"``: both spellings for ``hoap2-learn`` and ``hoap2-play``."""
    args = list(argv)
    for k in range(len(args) - 2):
        if args[k] == "--robot" and args[k + 1] == BRIDGE_PREFIX.strip():
            args[k + 1:k + 3] = [BRIDGE_PREFIX + args[k + 2]]
    return args


class StdinOperator:
    """The operator at the terminal: ``confirm`` prints what is about to run to stderr and reads
    one line from stdin (a test feeds it through a pipe)."""

    def confirm(self, message: str) -> bool:
        """True to go on (an empty line), False to stop ("q", or no stdin to read: closed,
        or none at all)."""
        print(f"{message}\nreset the robot at home, then press Enter to run it (q: stop)",
              file=sys.stderr, flush=True)
        try:
            answer = sys.stdin.readline()
        except (OSError, ValueError):  # e.g. captured, or closed: nobody to confirm
            answer = ""
        return bool(answer) and answer.strip().lower() != "q"


@dataclass(frozen=True)
class BridgeOptions:
    """How ``hoap2-learn`` and ``hoap2-play`` drive a robot behind a bridge.

    pacing: one of ``PACINGS``.  confirm: wait for the operator (``StdinOperator``) before each
    run after the first; False: unattended, for an emulated bridge.
    """

    pacing: str = "realtime"
    confirm: bool = True

    def __post_init__(self) -> None:
        if self.pacing not in PACINGS:
            raise LearningError(f"bridge pacing {self.pacing!r}: expected one of {PACINGS}")


class BridgeRobots:
    """Makes one robot per run behind the bridge at ``host``:``port``: ``hw.Hoap2Robot`` behind
    ``hw.SafeRobot``, commanded every ``command_period`` s with ``options.pacing``.

    The runs are supervised (``Runner.run``): Ctrl-C and a fall seen by ``first_fall`` are
    emergency stops, which latch on the bridge. A latch is released when the next robot
    connects only after ``confirm`` said yes (the operator has reset the robot; always, without
    an operator). gap: None (a bridge robot's perturbations are unknown); last_robot: None (it
    has no ground truth).
    """

    supervised = True
    gap = None
    last_robot = None

    def __init__(self, host: str, port: int, command_period: float,
                 options: BridgeOptions = BridgeOptions()) -> None:
        self.host, self.port = host, port
        self.command_period = command_period
        self.options = options
        self.operator = StdinOperator() if options.confirm else None
        self._release_estop = self.operator is None
        # The fall rule's filter (scipy.signal) takes up to a second to import: now, not while
        # a connected robot waits for its commands (the bridge's watchdog would hold it).
        importlib.import_module("scipy.signal")

    def confirm(self, message: str) -> bool:
        """Ask the operator to reset the robot for the run ``message`` describes; True to run
        it. Without an operator: True at once."""
        ready = self.operator is None or self.operator.confirm(message)
        self._release_estop = ready
        return ready

    def __call__(self, config: object = None) -> Robot:
        from hw import Hoap2Robot, SafeRobot

        backend = Hoap2Robot(self.host, self.port, command_period=self.command_period,
                             pacing=self.options.pacing)
        backend.connect(release_estop=self._release_estop)
        self._release_estop = self.operator is None
        return SafeRobot(backend)


def robot_factory_of(config: LearningConfig, command_period: float,
                     bridge: BridgeOptions | None = None) -> SimulatedRobots | BridgeRobots:
    """The factory of ``config.robot``: for ``sim`` / ``sim-gap:SEED``, ``sim.robots.make_robot``
    (one fresh, settled robot per call, with ``config``'s gains, friction, seed and settling
    time); for ``bridge HOST:PORT``, ``BridgeRobots`` with ``bridge`` (default
    ``BridgeOptions()``: real time, the operator confirms). Commanded every ``command_period``
    s."""
    address = bridge_address(config.robot)
    if address is not None:
        return BridgeRobots(*address, command_period, bridge or BridgeOptions())
    from sim.robots import make_robot

    return make_robot(config.robot, kp=config.kp, kv=config.kv, friction=config.friction,
                      command_period=command_period, seed=config.seed, settle=config.settle)


def simulated_robot(config: LearningConfig, command_period: float) -> Robot:
    """One robot of ``robot_factory_of(config, command_period)``, behind the safety layer."""
    return robot_factory_of(config, command_period)()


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
    cycle_start: row of the first cycle command.  cycle_length: commands per cycle.
    stance: (first, stop) rows in which the robot is commanded to stand still before the
    blend, the opening stance the gyro's bias is measured over
    (``planner.physics_model.stance_rows``); None: not known."""

    targets: np.ndarray
    cycle_start: int
    cycle_length: int
    stance: tuple[int, int] | None = None


def run_targets(joint_names: tuple[str, ...], cycle_q: np.ndarray, n_cycles: int,
                command_period: float, hold_duration: float,
                transition_duration: float, balance: BalanceFilter | None = None,
                cycle_contacts: np.ndarray | None = None,
                balanced_cycle: int | None = None, from_start: bool = False) -> RunTargets:
    """Home (held), a blend into the cycle's first posture, then the (L, m) cycle n times;
    joints not in ``joint_names`` hold the home pose. With ``balance`` the whole run is passed
    through that filter, with ``cycle_contacts`` ((L, 2) bool, the soles on the floor at the
    cycle's rows, if known; both at home, the first row's in the blend toward it: a blend into
    a posture on one sole, filtered as if on both, can fall). ``balanced_cycle``: the filter
    solves only that cycle's rows (0 … n − 1; the whole run is planned as without it), the
    others are left as commanded: for a caller that keeps that cycle alone; with
    ``from_start``, every row from the run's start through that cycle (the entry into it).

    The robot starts the run at rest at home (settled or reset there). Through the filter the
    hold is twice ``hold_duration``: the filter's correction of the held pose is phased in with
    minimum-jerk timing over the first, and the robot stands still through the second, the
    opening stance (``RunTargets.stance``). Stepped in at once, the correction rocks the robot
    through the hold; and the gyro's bias (of the order of 0.02 rad/s) is measured over the
    stance, so the robot must have stopped swaying by then: 0.5 s after a 0.5 s lean its mean
    pitch rate is 0.006 rad/s, 0.25 s after a 0.25 s one 0.045
    (docs/experiments/2026-12-18-cycle-start-and-stance.md)."""
    if balanced_cycle is not None and not 0 <= balanced_cycle < n_cycles:
        raise LearningError(f"balanced_cycle is {balanced_cycle}, expected a cycle of the run: "
                            f"0 … {n_cycles - 1}")
    home = home_pose()
    cycle = np.tile(home, (len(cycle_q), 1))
    cycle[:, index_of(list(joint_names))] = cycle_q
    still = round(hold_duration / command_period)
    hold = np.tile(home, (2 * still if balance is not None else still, 1))
    blend = minimum_jerk(home, cycle[0], round(transition_duration / command_period))
    targets = np.vstack([hold, blend, np.tile(cycle, (n_cycles, 1))])
    if balance is not None:
        contacts = None if cycle_contacts is None else np.vstack([
            np.ones((len(hold), 2), dtype=bool), np.tile(cycle_contacts[0], (len(blend), 1)),
            np.tile(cycle_contacts, (n_cycles, 1))])
        start = len(hold) + len(blend)
        rows = (None if balanced_cycle is None else
                slice(0 if from_start else start + balanced_cycle * len(cycle),
                      start + (balanced_cycle + 1) * len(cycle)))
        targets = balance(targets, 1.0 / command_period, contacts, rows).q
        lean = len(hold) - still
        targets[:lean] = home + minimum_jerk_profile(lean)[:, None] * (targets[:lean] - home)
    return RunTargets(targets, len(hold) + len(blend), len(cycle), (len(hold) - still, len(hold)))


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


TRUNK_POSE_FIGURES = ("distance", "lateral_drift", "yaw_drift_deg", "max_yaw_deg", "speed")
"""``run_summary``'s figures measured from the trunk pose: None (unknown) where there is none."""


def _known(value: float) -> float | None:
    return None if math.isnan(value) else value


def run_summary(sensor_log: SensorLog, targets: RunTargets,
                truth: SensorLog | None = None) -> dict[str, Any]:
    """Figures of a run's cycle part, up to a fall (``analyse_walk``): gyro RMS per axis, fall,
    distance, drift, yaw, steps, the share of the time one sole alone carries the robot
    (``single_support``) and whether it stepped (``hoap2_description.walk.is_stepping``, with
    its touch-downs per cycle and the share of the time a sole is lifted). A run that fell
    before its cycle began (``fell_before_cycle``: in the blend from home) is measured from
    its start to the fall.

    Figures that need the trunk pose (distance, drift, yaw, speed) are None, unknown, for a
    robot that reports none and has no ``truth`` (the physical robot, a ``sim-gap`` robot
    behind a bridge); steps and stepping come from the foot forces, which every robot reports.

    ``truth``: the simulator's exact log of the same run (``sim.backend.GroundTruthLog.log``),
    where there is one: the evaluation figures (fall, distance, drift, yaw, steps, stepping)
    are then its, the gyro RMS stays what the robot reported. ``fell_detected``,
    ``fall_time_detected``, ``fell_before_cycle_detected``, ``steps_detected`` and
    ``stepping_detected`` are always the reported log's (``first_fall``: the IMU's when it has
    no trunk pose; the steps from its foot forces, noise and all): what the learning loop
    decides by."""
    detected = first_fall(sensor_log)
    evaluated = sensor_log if truth is None else truth
    fall = detected if truth is None else first_fall(truth)
    before_cycle = fall is not None and fall <= targets.cycle_start

    def measured(log: SensorLog) -> WalkAnalysis:
        return analyse_walk(slice_log(log, 0 if before_cycle else targets.cycle_start, len(log)))

    walk = measured(evaluated)
    reported = walk if truth is None else measured(sensor_log)
    cycle_duration = targets.cycle_length * sensor_log.command_period
    return {
        "gyro_rms": list(reported.gyro_rms), "fell": fall is not None,
        "fall_time": None if fall is None else float(evaluated.time[fall]),
        "fell_before_cycle": before_cycle,
        "fell_detected": detected is not None,
        "fall_time_detected": None if detected is None else float(sensor_log.time[detected]),
        "fell_before_cycle_detected": detected is not None and detected <= targets.cycle_start,
        **{name: _known(getattr(walk, name)) for name in TRUNK_POSE_FIGURES},
        "steps": walk.steps, "single_support": walk.single_support_fraction,
        "lifted_share": walk.lifted_fraction,
        "touchdowns_per_cycle": walk.touchdowns_per_cycle(cycle_duration),
        "stepping": is_stepping(walk, cycle_duration),
        "steps_detected": reported.steps,
        "stepping_detected": is_stepping(reported, cycle_duration),
        "duration": walk.duration,
        "measured_duration": walk.measured_duration,
    }


@dataclass(frozen=True)
class ExecutedRun:
    """targets: what the run commanded.  log: what followed, as the robot reported it (its
    metadata has the cycle's ``cycle_start`` and ``cycle_length``).  summary: ``run_summary``
    of the log (and of ``truth``).  execute_s: s of wall time the robot took.
    truth: the simulator's exact log of the run, for evaluation; None for a robot without one."""

    targets: RunTargets
    log: SensorLog
    summary: dict[str, Any]
    execute_s: float
    truth: SensorLog | None = None


class Runner:
    """Executes runs with ``config``'s timing, cycle count and balance filter, each on a fresh
    robot from ``robot_factory`` (default: ``robot_factory_of(config, command_period)``,
    the robot ``config.robot`` names).

    command_period: s per command, the period the cycles' rows are sampled at.  contacts: the
    motion's ``ContactSchedule`` (``planner.pipeline.motion_contacts``), given to the balance
    filter when ``config.contacts`` is "motion"; otherwise the filter judges from heights.
    """

    def __init__(self, config: LearningConfig, command_period: float,
                 robot_factory: RobotFactory | None = None,
                 contacts: ContactSchedule | None = None) -> None:
        self.config = config
        self.command_period = float(command_period)
        self.robot_factory = robot_factory or robot_factory_of(config, self.command_period)
        self.contacts = contacts if config.contacts == "motion" else None
        self.balance_filter = config.make_balance_filter()

    def cycle_contacts(self, coords: np.ndarray) -> np.ndarray | None:
        """(N, 2) soles on the floor at the phases of (N, n) coordinates, if known."""
        return None if self.contacts is None else self.contacts.at(coords[:, 0])

    def joint_targets(self, joint_names: tuple[str, ...], cycle_q: np.ndarray,
                      cycle_contacts: np.ndarray | None = None,
                      n_cycles: int | None = None,
                      transition_duration: float | None = None,
                      balanced_cycle: int | None = None, from_start: bool = False
                      ) -> RunTargets:
        """``run_targets`` of an (L, m) joint cycle, rad, repeated ``n_cycles`` times (default
        ``config.cycles_per_episode``), blending from home over ``transition_duration`` s
        (default ``config.transition_duration``); ``cycle_contacts``, ``balanced_cycle`` and
        ``from_start`` as ``run_targets``'s."""
        config = self.config
        return run_targets(joint_names, cycle_q,
                           config.cycles_per_episode if n_cycles is None else n_cycles,
                           self.command_period, config.hold_duration,
                           config.transition_duration if transition_duration is None
                           else transition_duration, self.balance_filter, cycle_contacts,
                           balanced_cycle, from_start)

    def coords_targets(self, subspace: ActionSubspace, coords: np.ndarray,
                       explored: np.ndarray | None = None,
                       transition_duration: float | None = None) -> RunTargets:
        """The run of (L, n) cycle coordinates in ``subspace``: repeated
        ``config.cycles_per_episode`` times, or, given ``explored`` ((k · L, n), the
        ``explored_coords`` of every cycle), those once, with cycles of L commands;
        ``transition_duration`` as ``joint_targets``'s."""
        names = tuple(subspace.model.joint_names)
        if explored is None:
            return self.joint_targets(names, subspace.to_joints(coords),
                                      self.cycle_contacts(coords),
                                      transition_duration=transition_duration)
        return dataclasses.replace(
            self.joint_targets(names, subspace.to_joints(explored),
                               self.cycle_contacts(explored), n_cycles=1,
                               transition_duration=transition_duration),
            cycle_length=len(coords))

    def run(self, targets: RunTargets, metadata: dict[str, Any] | None = None,
            index: int | None = None) -> ExecutedRun:
        """Execute ``targets`` on a fresh robot; ``metadata`` goes into the log's. ``index``:
        the run's number in its job, which seeds a simulated robot's sensor noise
        (``sim.robots.SimulatedRobots``), so that a resumed job draws what an uninterrupted
        one would; None: the factory's next."""
        if index is not None and hasattr(self.robot_factory, "episodes"):
            self.robot_factory.episodes = index
        info = {"cycle_start": targets.cycle_start, "cycle_length": targets.cycle_length,
                **({} if targets.stance is None else {"stance": list(targets.stance)}),
                **(metadata or {})}
        started = time.perf_counter()
        stop = None
        with self.robot_factory(self.config) as robot:
            if getattr(self.robot_factory, "supervised", False):
                sensor_log, stop = supervised_execute(robot, targets.targets, info)
            else:
                sensor_log = execute(robot, targets.targets, info)
        execute_s = time.perf_counter() - started
        simulated = getattr(self.robot_factory, "last_robot", None)
        truth = None if simulated is None else simulated.ground_truth().log
        summary = run_summary(sensor_log, targets, truth)
        if stop is not None:
            summary["emergency_stop"] = stop
        return ExecutedRun(targets, sensor_log, summary, execute_s, truth)


class _Supervisor:
    """The ``stop`` of ``hw.execute`` on a supervised robot: Ctrl-C (SIGINT, in the main
    thread) sets ``reason`` "interrupt" and stops at the end of the period; every
    ``check_every`` periods ``first_fall`` of the log so far, if it finds one, sets "fall"."""

    def __init__(self, joint_names: tuple[str, ...], command_period: float,
                 check_every: int) -> None:
        self.joint_names = joint_names
        self.info = {"command_period": command_period}
        self.check_every = check_every
        self.reason: str | None = None
        self._previous = None

    def __enter__(self) -> _Supervisor:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._interrupt)
        return self

    def __exit__(self, *exc_info) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)

    def _interrupt(self, signum: int, frame: object) -> None:
        self.reason = "interrupt"

    def __call__(self, commands: list[np.ndarray], frames: list[SensorFrame]) -> bool:
        if self.reason is None and len(frames) % self.check_every == 0 and first_fall(
                SensorLog.from_frames(self.joint_names, commands, frames, self.info)) is not None:
            self.reason = "fall"
        return self.reason is not None


def supervised_execute(robot: Robot, q_targets: np.ndarray, metadata: dict[str, Any],
                       check_every: int = FALL_CHECK_PERIODS
                       ) -> tuple[SensorLog, dict[str, Any] | None]:
    """``hw.execute`` on a robot behind a bridge, with its two emergency stops (the robot's
    ``emergency_stop()``: the servos hold the measured pose, latched on the bridge too):

    - a fall by ``first_fall`` (the IMU's rule where the robot reports no trunk pose), checked
      every ``check_every`` periods: the run ends there, its log up to the check;
    - Ctrl-C: the run ends at the end of the period, then ``KeyboardInterrupt`` is raised.

    Returns the log and what stopped it (None, or {"reason", "time" s of the log's last row,
    "row", "acknowledged": whether the robot confirmed the stop, "error"})."""
    with _Supervisor(tuple(robot.joint_names), robot.command_period, check_every) as watch:
        sensor_log = execute(robot, q_targets, metadata, stop=watch)
        # still under the supervisor: a second Ctrl-C does not cut the stop short
        stop = None if watch.reason is None else _emergency_stop(robot, sensor_log, watch.reason)
    if watch.reason == "interrupt":  # (stop is None if it came after the run's last period)
        raise KeyboardInterrupt("after the run's last period" if stop is None else (
            f"emergency stop at {stop['time']:.2f} s of the run: the servos hold their pose"
            + _unacknowledged(stop)))
    if stop is not None:
        log.warning("emergency stop: the robot fell at %.2f s of the run%s", stop["time"],
                    _unacknowledged(stop))
    return sensor_log, stop


def _emergency_stop(robot: Robot, sensor_log: SensorLog, reason: str) -> dict[str, Any]:
    stop = {"reason": reason, "row": len(sensor_log) - 1, "time": float(sensor_log.time[-1]),
            "acknowledged": True, "error": None}
    try:
        robot.emergency_stop()
    except RobotError as error:  # the local latch holds; the bridge's watchdog takes over
        stop.update(acknowledged=False, error=str(error))
    return stop


def _unacknowledged(stop: dict[str, Any]) -> str:
    return "" if stop["acknowledged"] else f" (not acknowledged: {stop['error']})"
