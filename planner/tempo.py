"""The tempo the servos allow: how fast a cycle may run, the bound on a plan's cycle duration,
and even re-timing.

A cycle is a closed joint-space path: (L, m) joint targets, rad, one per command period, the
row after the last being the first again. As a path it is the periodic cubic spline q(s)
through its rows at s = k / L, s ∈ [0, 1) (``periodic_path``); run in a duration T, its joint
velocity is q'(s) / T and its acceleration q''(s) / T² (uniform time scaling).

- ``even_feasible_duration``: the shortest T at which every joint stays within its URDF speed
  limit (``hoap2_description.configuration.VELOCITY_LIMITS``) and an acceleration bound
  (a setting: the URDF has none; ``DEFAULT_ACCELERATION_LIMIT``).
- ``toppra_feasible_duration``: the time-optimal re-timing of the same path under the same
  bounds, by TOPP-RA (``toppra``). TOPP-RA parameterises an open path from and to given path
  speeds; the cycle's closure is handled by solving over three periods from and to rest and
  keeping the middle one, whose start and end path speeds are then the cruising ones (the
  result reports how far they differ: ``seam_speed_mismatch``).
- ``balanced_cycle`` / ``commanded_cycle``: the cycle's commanded targets after the balance
  filter where it is on (the bound applies to what is commanded). The filter runs at the
  cycle's own command period; re-timed, its output differs a little, which these durations
  ignore.
- ``TempoBound``: a plan's cycle duration by ``natural | source | feasible | free``, as
  command periods per cycle and as the motion generator's phase-step bounds.
- ``peak_joint_speed``: the peak speed of any (T, m) target sequence per joint against its
  limit, for every run's report.
- ``retime_cycle`` / ``retime_coords``: a cycle re-timed evenly to a number of command
  periods; ``best_even_retiming``: the best of a few such durations within a tempo bound, by
  a measured Γ, with no learning.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from scipy.interpolate import CubicSpline

from hoap2_description.configuration import VELOCITY_LIMITS
from hoap2_description.joints import JOINT_NAMES, index_of
from planner.balance import BalanceFilter
from planner.exceptions import TempoError
from planner.runner import Runner, run_targets

DEFAULT_ACCELERATION_LIMIT = 50.0
"""rad/s², the acceleration bound of every joint (the URDF has no acceleration limit)."""
SAMPLES_PER_ROW = 16
"""Points per cycle row at which the path's derivatives are evaluated for the even duration."""
TOPPRA_GRID_PER_ROW = 8
"""TOPP-RA grid points per cycle row (and per period: three periods are solved)."""
TEMPO_TOLERANCE = 0.1
"""± share of the reference duration a plan's cycle may take under a tempo bound."""

TempoMode = Literal["natural", "source", "feasible", "free"]
TEMPO_MODES: tuple[str, ...] = get_args(TempoMode)


def _cycle(cycle_q: np.ndarray) -> np.ndarray:
    cycle = np.asarray(cycle_q, dtype=float)
    if cycle.ndim != 2 or len(cycle) < 4 or not np.all(np.isfinite(cycle)):
        raise TempoError(f"cycle has shape {cycle.shape}, expected finite (L ≥ 4, m) joint "
                         "angles, rad")
    return cycle


def periodic_path(cycle_q: np.ndarray, periods: int = 1) -> CubicSpline:
    """The periodic cubic spline q(s) of an (L, m) cycle: q(k / L) = row k, period 1 in s;
    defined on s ∈ [0, periods]."""
    cycle = _cycle(cycle_q)
    rows = np.vstack([np.tile(cycle, (periods, 1)), cycle[:1]])
    return CubicSpline(np.arange(len(rows)) / len(cycle), rows, bc_type="periodic")


def joint_limits(joint_names: Sequence[str]) -> np.ndarray:
    """(m,) URDF speed limits of the named joints, rad/s."""
    return np.asarray(VELOCITY_LIMITS)[index_of(list(joint_names))]


@dataclass(frozen=True)
class FeasibleDuration:
    """duration: s, the shortest cycle duration found.  velocity_bound / acceleration_bound:
    s, the shortest durations each bound alone allows (even re-timing; for TOPP-RA the even
    ones of the same path, for comparison).  solve_s: s of wall time.
    seam_speed_mismatch: TOPP-RA only, |ṡ(end) − ṡ(start)| / ṡ(start) of the kept period
    (0 for a re-timing that closes exactly)."""

    duration: float
    velocity_bound: float
    acceleration_bound: float
    solve_s: float
    seam_speed_mismatch: float = 0.0

    def command_periods(self, command_period: float) -> int:
        """The fewest whole command periods of at least ``duration``."""
        return int(np.ceil(self.duration / command_period - 1e-9))


def even_feasible_duration(cycle_q: np.ndarray, joint_names: Sequence[str],
                           acceleration_limit: float = DEFAULT_ACCELERATION_LIMIT
                           ) -> FeasibleDuration:
    """The shortest duration T of the (L, m) cycle (joints ``joint_names``) run at an even
    tempo with max |q'(s)| / T ≤ v_max and max |q''(s)| / T² ≤ ``acceleration_limit`` for
    every joint."""
    started = time.perf_counter()
    cycle = _cycle(cycle_q)
    limits = joint_limits(joint_names)
    path = periodic_path(cycle)
    s = np.arange(len(cycle) * SAMPLES_PER_ROW) / (len(cycle) * SAMPLES_PER_ROW)
    by_velocity = float(np.max(np.max(np.abs(path(s, 1)), axis=0) / limits))
    by_acceleration = float(np.sqrt(np.max(np.abs(path(s, 2))) / acceleration_limit))
    return FeasibleDuration(max(by_velocity, by_acceleration), by_velocity, by_acceleration,
                            time.perf_counter() - started)


def toppra_retiming(cycle_q: np.ndarray, joint_names: Sequence[str],
                    acceleration_limit: float = DEFAULT_ACCELERATION_LIMIT
                    ) -> tuple[object, tuple[float, float], tuple[float, float]]:
    """TOPP-RA's time-optimal parameterisation of three periods of the cycle's path, from and
    to rest, under the speed limits and ``acceleration_limit``. Returns the trajectory (a
    ``toppra`` path, t s → (m,) q rad, on [0, its duration]), the times, s, at which s reaches
    1 and 2 (the middle period) and the path speeds ṡ, 1/s, there. Raises ``TempoError`` if
    TOPP-RA finds no parameterisation."""
    import toppra

    cycle = _cycle(cycle_q)
    limits = joint_limits(joint_names)
    spline = periodic_path(cycle, periods=3)
    path = toppra.SplineInterpolator(spline.x, spline(spline.x), bc_type="periodic")
    constraints = [toppra.constraint.JointVelocityConstraint(limits),
                   toppra.constraint.JointAccelerationConstraint(
                       np.full(len(limits), float(acceleration_limit)))]
    grid = np.linspace(0.0, 3.0, 3 * TOPPRA_GRID_PER_ROW * len(cycle) + 1)
    solver = toppra.algorithm.TOPPRA(constraints, path, gridpoints=grid,
                                     parametrizer="ParametrizeConstAccel")
    trajectory = solver.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        raise TempoError("TOPP-RA found no time parameterisation of the cycle within the "
                         f"speed limits and {acceleration_limit} rad/s²")
    sd = solver.problem_data.sd_vec
    times = np.concatenate([[0.0], np.cumsum(2 * np.diff(grid) / (sd[:-1] + sd[1:]))])
    one = TOPPRA_GRID_PER_ROW * len(cycle)  # grid index of s = 1
    two = 2 * one
    return trajectory, (float(times[one]), float(times[two])), (float(sd[one]), float(sd[two]))


def toppra_feasible_duration(cycle_q: np.ndarray, joint_names: Sequence[str],
                             acceleration_limit: float = DEFAULT_ACCELERATION_LIMIT
                             ) -> FeasibleDuration:
    """The time-optimal cycle duration under the speed limits and ``acceleration_limit``
    (``toppra_retiming``'s middle period), beside the even re-timing's bounds."""
    started = time.perf_counter()
    _, (start, stop), (sd_start, sd_stop) = toppra_retiming(cycle_q, joint_names,
                                                            acceleration_limit)
    solve_s = time.perf_counter() - started
    even = even_feasible_duration(cycle_q, joint_names, acceleration_limit)
    return FeasibleDuration(stop - start, even.velocity_bound, even.acceleration_bound, solve_s,
                            abs(sd_stop - sd_start) / sd_start)


def balanced_cycle(joint_names: Sequence[str], cycle_q: np.ndarray, command_period: float,
                   balance: BalanceFilter, cycle_contacts: np.ndarray | None = None,
                   n_cycles: int = 4) -> np.ndarray:
    """(L, 25) the commanded targets of one cycle of the (L, m) ``cycle_q`` after the balance
    filter: the run of ``n_cycles`` cycles (``planner.runner.run_targets``, no hold) filtered,
    its second-to-last cycle kept (the filter's odometry has settled there) and closed
    (``planner.pipeline.close_cycle``: the filtered cycles differ slightly from one another)."""
    from planner.pipeline import close_cycle  # here: the pipeline's loop may import this module

    cycle = _cycle(cycle_q)
    if n_cycles < 2:
        raise TempoError(f"n_cycles is {n_cycles}, expected ≥ 2")
    run = run_targets(tuple(joint_names), cycle, n_cycles, command_period, 0.0, 1.0, balance,
                      cycle_contacts)
    start = run.cycle_start + (n_cycles - 2) * len(cycle)
    return close_cycle(run.targets[start:start + len(cycle) + 1])


def commanded_cycle(runner: Runner, subspace, coords: np.ndarray
                    ) -> tuple[np.ndarray, tuple[str, ...]]:
    """The (L, k) joint targets, rad, that ``runner`` commands for one cycle of the (L, n)
    ``coords`` in ``subspace`` (an ``ActionSubspace``, already scaled), and their k joint names:
    the subspace's joints as they are, or all 25 after the runner's balance filter
    (``balanced_cycle``) where it is on."""
    names = tuple(subspace.model.joint_names)
    cycle = subspace.to_joints(coords)
    if runner.balance_filter is None:
        return cycle, names
    return balanced_cycle(names, cycle, runner.command_period, runner.balance_filter,
                          runner.cycle_contacts(coords)), JOINT_NAMES


@dataclass(frozen=True)
class TempoBound:
    """A plan's cycle duration, s, within [min_duration, max_duration] (max None: unbounded).

    mode: ``TEMPO_MODES``: "natural" (the default) ± ``TEMPO_TOLERANCE`` of the larger of the
    source's duration and the feasible one; "source" / "feasible" ± that of that one alone;
    "free": unbounded (the thesis).  source_duration / feasible_duration: s, what it was made
    from (recorded)."""

    mode: str
    min_duration: float
    max_duration: float | None
    source_duration: float
    feasible_duration: float

    @classmethod
    def of(cls, mode: str, source_duration: float, feasible_duration: float,
           tolerance: float = TEMPO_TOLERANCE) -> TempoBound:
        """The bound of ``mode`` for a cycle whose source lasts ``source_duration`` s and whose
        feasible (shortest allowed) duration is ``feasible_duration`` s."""
        for name, value in (("source_duration", source_duration),
                            ("feasible_duration", feasible_duration)):
            if not (np.isfinite(value) and value > 0):
                raise TempoError(f"{name} is {value}, expected a positive duration, s")
        if not 0 <= tolerance < 1:
            raise TempoError(f"tolerance is {tolerance}, expected 0 ≤ it < 1")
        references = {"natural": max(source_duration, feasible_duration),
                      "source": source_duration, "feasible": feasible_duration}
        if mode == "free":
            return cls(mode, 0.0, None, float(source_duration), float(feasible_duration))
        if mode not in references:
            raise TempoError(f"tempo is {mode!r}, expected one of {TEMPO_MODES}")
        reference = references[mode]
        return cls(mode, (1 - tolerance) * reference, (1 + tolerance) * reference,
                   float(source_duration), float(feasible_duration))

    def command_periods(self, command_period: float) -> tuple[int, int | None]:
        """(fewest, most) whole command periods per cycle within the bound (most None:
        unbounded; fewest at least 1)."""
        fewest = max(1, int(np.ceil(self.min_duration / command_period - 1e-9)))
        if self.max_duration is None:
            return fewest, None
        most = int(np.floor(self.max_duration / command_period + 1e-9))
        if most < fewest:
            raise TempoError(f"the tempo bound [{self.min_duration:.4f}, "
                             f"{self.max_duration:.4f}] s holds no whole command period of "
                             f"{command_period} s")
        return fewest, most

    def phase_step_bounds(self, command_period: float) -> tuple[float, float]:
        """(min_phase_step, epsilon_phase), rad, of ``MotionGenerator``: every step advancing
        the phase by at least 2π / most and at most 2π / fewest keeps any plan's cycle within
        ``command_periods`` (a sufficient bound: it also keeps each step's speed within it).
        ``free``: (0, 2π), the thesis's unbounded search (the caller's own ε_φ applies)."""
        fewest, most = self.command_periods(command_period)
        if most is None:
            return 0.0, 2 * np.pi
        return 2 * np.pi / most, min(2 * np.pi / fewest, 2 * np.pi - 1e-6)

    def contains(self, duration: float) -> bool:
        """Whether a cycle of ``duration`` s is within the bound."""
        return self.min_duration - 1e-9 <= duration and (
            self.max_duration is None or duration <= self.max_duration + 1e-9)

    def to_dict(self) -> dict:
        return {"mode": self.mode, "min_duration": self.min_duration,
                "max_duration": self.max_duration, "source_duration": self.source_duration,
                "feasible_duration": self.feasible_duration}


@dataclass(frozen=True)
class PeakSpeed:
    """per_joint: (m,) peak |Δq| / command period over the sequence, rad/s.  limits: (m,)
    URDF speed limits, rad/s.  joint_names: (m,).  worst_joint: the joint with the highest
    peak relative to its limit; worst_speed, rad/s, and worst_ratio (peak / limit) are its."""

    per_joint: np.ndarray
    limits: np.ndarray
    joint_names: tuple[str, ...]
    worst_joint: str
    worst_speed: float
    worst_ratio: float

    def to_dict(self) -> dict:
        return {"worst_joint": self.worst_joint, "worst_speed": self.worst_speed,
                "worst_limit": float(self.limits[self.joint_names.index(self.worst_joint)]),
                "worst_ratio": self.worst_ratio,
                "per_joint": dict(zip(self.joint_names, self.per_joint.tolist(), strict=True))}


def peak_joint_speed(targets: np.ndarray, command_period: float,
                     joint_names: Sequence[str] = JOINT_NAMES) -> PeakSpeed:
    """The peak joint speeds of (T, m) joint targets, rad, commanded every ``command_period``
    s (finite differences between consecutive commands), against the URDF limits."""
    targets = np.asarray(targets, dtype=float)
    names = tuple(joint_names)
    if targets.ndim != 2 or targets.shape[1] != len(names) or len(targets) < 2:
        raise TempoError(f"targets have shape {targets.shape}, expected (T ≥ 2, {len(names)}) "
                         "joint angles, rad")
    if not command_period > 0:
        raise TempoError(f"command_period is {command_period}, expected > 0 s")
    per_joint = np.max(np.abs(np.diff(targets, axis=0)), axis=0) / command_period
    limits = joint_limits(names)
    worst = int(np.argmax(per_joint / limits))
    return PeakSpeed(per_joint, limits, names, names[worst], float(per_joint[worst]),
                     float(per_joint[worst] / limits[worst]))


def retime_cycle(cycle: np.ndarray, steps: int) -> np.ndarray:
    """(steps, k) the (L, k) cycle re-timed evenly to ``steps`` rows: its periodic path
    (``periodic_path``) sampled at s = j / steps, so row j is the posture at the same phase of
    the cycle as row j · L / steps of the original."""
    if steps < 4:
        raise TempoError(f"steps is {steps}, expected ≥ 4 command periods per cycle")
    return periodic_path(cycle)(np.arange(steps) / steps)


def retime_coords(coords: np.ndarray, steps: int) -> np.ndarray:
    """(steps, n) cycle coordinates [φ, r, h…] (φ rad in [0, 2π), advancing once around per
    cycle) re-timed evenly, as ``retime_cycle``; φ is re-timed unwrapped, its advance of 2π per
    cycle taken out for the periodic interpolation and put back."""
    coords = np.array(_cycle(coords))
    ramp = 2 * np.pi * np.arange(len(coords)) / len(coords)
    coords[:, 0] = np.unwrap(coords[:, 0]) - ramp
    retimed = retime_cycle(coords, steps)
    retimed[:, 0] = np.mod(retimed[:, 0] + 2 * np.pi * np.arange(steps) / steps, 2 * np.pi)
    return retimed


@dataclass(frozen=True)
class EvenRetiming:
    """steps: command periods per cycle of the best duration.  gamma: its measured Γ.
    tried: {steps: Γ} of every duration tried."""

    steps: int
    gamma: float
    tried: dict[int, float]


def even_durations(bound: TempoBound, command_period: float, count: int = 5) -> list[int]:
    """Up to ``count`` command-period counts spread evenly over ``bound`` (both ends
    included); a ``free`` bound has no upper end and needs explicit durations."""
    fewest, most = bound.command_periods(command_period)
    if most is None:
        raise TempoError("a free tempo bound has no upper end: give the durations to try")
    return sorted({round(float(n)) for n in np.linspace(fewest, most, count)})


def best_even_retiming(measure: Callable[[int], float], bound: TempoBound,
                       command_period: float, count: int = 5,
                       durations: Sequence[int] | None = None) -> EvenRetiming:
    """The best even re-timing of a cycle within ``bound``: ``measure(steps)`` executes the
    cycle re-timed to ``steps`` command periods (e.g. ``retime_coords``, then a run) and
    returns its measured Γ (``inf`` for a run that fell); tried at ``durations`` (default
    ``even_durations(bound, command_period, count)``). No learning."""
    chosen = list(durations) if durations is not None else even_durations(
        bound, command_period, count)
    if not chosen:
        raise TempoError("no durations to try")
    tried = {int(steps): float(measure(int(steps))) for steps in chosen}
    best = min(tried, key=tried.__getitem__)
    return EvenRetiming(best, tried[best], tried)
