"""The tempo the servos allow: feasible durations (even and TOPP-RA) against the analytic ones
of a sinusoid, the TOPP-RA re-timing checked by finite differences, the tempo bound's
arithmetic per mode, peak joint speeds, even re-timing and the best-even-re-timing search, and
the reference gait's commanded cycle with and without the balance filter."""

from __future__ import annotations

import numpy as np
import pytest

from hoap2_description.joints import JOINT_NAMES, WALKING_JOINTS
from planner.config import LearningConfig
from planner.exceptions import TempoError
from planner.pipeline import load_motion, prepare_motion
from planner.runner import Runner
from planner.tempo import (
    DEFAULT_ACCELERATION_LIMIT,
    TempoBound,
    best_even_retiming,
    commanded_cycle,
    even_durations,
    even_feasible_duration,
    peak_joint_speed,
    retime_coords,
    retime_cycle,
    toppra_feasible_duration,
    toppra_retiming,
)

TWO_PI = 2 * np.pi
NAMES = tuple(WALKING_JOINTS[:2])  # both limited to 5 rad/s
V_MAX = 5.0


def sinusoid(amplitudes: tuple[float, ...], rows: int = 200) -> np.ndarray:
    """(rows, k) one period of A_j sin(2π s + j), rad."""
    s = np.arange(rows) / rows
    return np.column_stack([a * np.sin(TWO_PI * s + j) for j, a in enumerate(amplitudes)])


@pytest.mark.parametrize("amplitude", [1.0, 0.2])  # speed-bound, acceleration-bound
def test_even_duration_of_a_sinusoid_is_the_analytic_one(amplitude):
    feasible = even_feasible_duration(sinusoid((amplitude, amplitude / 2)), NAMES)
    by_speed = amplitude * TWO_PI / V_MAX                               # A·2π/T ≤ v_max
    by_acceleration = TWO_PI * np.sqrt(amplitude / DEFAULT_ACCELERATION_LIMIT)  # A(2π/T)² ≤ a
    assert feasible.velocity_bound == pytest.approx(by_speed, rel=1e-4)
    assert feasible.acceleration_bound == pytest.approx(by_acceleration, rel=1e-4)
    assert feasible.duration == pytest.approx(max(by_speed, by_acceleration), rel=1e-4)
    assert feasible.command_periods(0.01) == int(np.ceil(feasible.duration / 0.01))


def test_acceleration_bound_is_a_setting():
    cycle = sinusoid((0.2, 0.1))
    assert (even_feasible_duration(cycle, NAMES, acceleration_limit=200.0).acceleration_bound
            == pytest.approx(TWO_PI * np.sqrt(0.2 / 200.0), rel=1e-4))


@pytest.mark.parametrize("amplitude", [1.0, 0.2])
def test_toppra_is_no_slower_than_even_and_keeps_both_bounds(amplitude):
    # a sinusoid plus a harmonic: its speed varies along the path, so time-optimal beats even
    s = np.arange(200) / 200
    cycle = np.column_stack([amplitude * (np.sin(TWO_PI * s) + 0.3 * np.sin(3 * TWO_PI * s)),
                             amplitude / 2 * np.cos(TWO_PI * s)])
    even = even_feasible_duration(cycle, NAMES)
    optimal = toppra_feasible_duration(cycle, NAMES)
    assert optimal.duration < even.duration
    assert optimal.seam_speed_mismatch < 1e-3
    trajectory, (start, stop), _ = toppra_retiming(cycle, NAMES)
    assert stop - start == pytest.approx(optimal.duration)
    dt = 1e-3
    q = trajectory(np.arange(start, stop, dt))
    speed = np.abs(np.diff(q, axis=0)) / dt
    acceleration = np.abs(np.diff(q, 2, axis=0)) / dt ** 2
    assert speed.max() <= V_MAX * 1.01
    assert acceleration.max() <= DEFAULT_ACCELERATION_LIMIT * 1.02
    # time-optimal: one bound or the other is reached somewhere
    assert max(speed.max() / V_MAX, acceleration.max() / DEFAULT_ACCELERATION_LIMIT) > 0.95
    # the middle period is the path's one period: it starts and ends at the same posture
    np.testing.assert_allclose(trajectory(start), trajectory(stop), atol=1e-6)


def test_bad_cycle_is_refused():
    with pytest.raises(TempoError, match=r"expected finite \(L ≥ 4, m\)"):
        even_feasible_duration(np.full((10, 2), np.nan), NAMES)


@pytest.mark.parametrize(("mode", "low", "high"), [
    ("natural", 1.8, 2.2),    # the larger of source 1.0 s and feasible 2.0 s
    ("source", 0.9, 1.1),
    ("feasible", 1.8, 2.2),
    ("free", 0.0, None),
])
def test_tempo_bound_per_mode(mode, low, high):
    bound = TempoBound.of(mode, source_duration=1.0, feasible_duration=2.0)
    assert bound.min_duration == pytest.approx(low)
    assert (bound.max_duration is None) if high is None else (
        bound.max_duration == pytest.approx(high))
    assert bound.to_dict()["mode"] == mode


def test_natural_takes_the_source_when_it_is_slower():
    bound = TempoBound.of("natural", source_duration=1.12, feasible_duration=0.83)
    assert (bound.min_duration, bound.max_duration) == pytest.approx((1.008, 1.232))
    assert bound.command_periods(0.01) == (101, 123)
    min_step, epsilon = bound.phase_step_bounds(0.01)
    assert (min_step, epsilon) == pytest.approx((TWO_PI / 123, TWO_PI / 101))
    assert bound.contains(1.1) and not bound.contains(1.3) and not bound.contains(1.0)


def test_free_bound_is_unbounded():
    bound = TempoBound.of("free", 1.0, 2.0)
    assert bound.command_periods(0.01) == (1, None)
    assert bound.phase_step_bounds(0.01) == (0.0, TWO_PI)
    assert bound.contains(100.0)
    with pytest.raises(TempoError, match="free tempo bound"):
        even_durations(bound, 0.01)


def test_bad_tempo_settings_name_the_choices():
    with pytest.raises(TempoError, match=r"tempo is 'fast', expected one of \('natural', "
                                         r"'source', 'feasible', 'free'\)"):
        TempoBound.of("fast", 1.0, 1.0)
    with pytest.raises(TempoError, match="feasible_duration is 0"):
        TempoBound.of("natural", 1.0, 0.0)
    with pytest.raises(TempoError, match="holds no whole command period"):
        TempoBound.of("source", 0.0125, 1.0, tolerance=0.01).command_periods(0.01)


def test_peak_joint_speed_names_the_worst_joint_against_its_limit():
    targets = np.zeros((50, len(JOINT_NAMES)))
    targets[:, 3] = 0.02 * np.arange(50)            # 2 rad/s at 10 ms
    targets[10:, 7] = 0.06                           # one jump of 6 rad/s
    peak = peak_joint_speed(targets, 0.01)
    assert peak.per_joint[3] == pytest.approx(2.0)
    assert peak.worst_joint == JOINT_NAMES[7]
    assert peak.worst_speed == pytest.approx(6.0)
    assert peak.worst_ratio == pytest.approx(6.0 / 5.0)
    assert peak.to_dict()["worst_limit"] == 5.0
    with pytest.raises(TempoError, match=r"expected \(T ≥ 2, 25\)"):
        peak_joint_speed(targets[:, :3], 0.01)


def test_retiming_keeps_the_postures_at_the_same_phases():
    cycle = sinusoid((0.5, 0.3), rows=60)
    np.testing.assert_allclose(retime_cycle(cycle, 120)[::2], cycle, atol=1e-12)
    np.testing.assert_allclose(retime_cycle(cycle, 180)[::3], cycle, atol=1e-12)
    # between the rows, the posture of the same phase of the underlying motion
    np.testing.assert_allclose(retime_cycle(cycle, 97), sinusoid((0.5, 0.3), rows=97),
                               atol=1e-5)
    with pytest.raises(TempoError, match="steps is 2"):
        retime_cycle(cycle, 2)


def test_retimed_coords_wrap_the_phase_and_keep_the_curve():
    rows = 40
    phase = np.mod(0.3 + TWO_PI * np.arange(rows) / rows, TWO_PI)
    coords = np.column_stack([phase, 1 + 0.2 * np.cos(phase), 0.1 * np.sin(phase)])
    slow = retime_coords(coords, 3 * rows)
    np.testing.assert_allclose(slow[::3], coords, atol=1e-12)
    assert np.all((slow[:, 0] >= 0) & (slow[:, 0] < TWO_PI))
    steps = np.mod(np.diff(np.concatenate([slow[:, 0], slow[:1, 0]])), TWO_PI)
    np.testing.assert_allclose(steps, TWO_PI / (3 * rows), atol=1e-9)
    np.testing.assert_allclose(slow[:, 1], 1 + 0.2 * np.cos(slow[:, 0]), atol=1e-5)


def test_best_even_retiming_searches_within_the_bound():
    cycle = sinusoid((0.5, 0.3), rows=112)
    bound = TempoBound.of("natural", source_duration=1.12, feasible_duration=0.83)
    # Γ: the peak acceleration of the re-timed cycle, least for the slowest one in the bound
    def measure(steps: int) -> float:
        retimed = retime_cycle(cycle, steps)
        return float(np.abs(np.diff(np.vstack([retimed[-1:], retimed, retimed[:1]]), 2,
                                    axis=0)).max() / 0.01 ** 2)

    best = best_even_retiming(measure, bound, 0.01, count=5)
    assert sorted(best.tried) == [101, 106, 112, 118, 123]
    assert best.steps == 123 and best.gamma == min(best.tried.values())
    free = best_even_retiming(measure, TempoBound.of("free", 1.12, 0.83), 0.01,
                              durations=[150, 200])
    assert free.steps == 200


def test_commanded_cycle_of_the_reference_gait_is_faster_after_the_filter():
    trajectory, description = load_motion(None)
    setup = prepare_motion(trajectory, 3, description=description)
    period = setup.command_period

    def commanded(balance: bool):
        runner = Runner(LearningConfig(balance=balance), period)
        cycle, names = commanded_cycle(runner, setup.subspace, setup.initial_coords)
        assert cycle.shape == (len(setup.initial_coords), len(names))
        peak = peak_joint_speed(np.vstack([cycle, cycle[:1]]), period, names).worst_speed
        return names, peak, even_feasible_duration(cycle, names).duration

    raw_names, raw_peak, raw_duration = commanded(False)
    filtered_names, filtered_peak, filtered_duration = commanded(True)
    assert raw_names == tuple(setup.subspace.model.joint_names)
    assert filtered_names == JOINT_NAMES
    assert 2.0 < raw_peak < filtered_peak < 5.0   # the 2.8 → 3.4 rad/s
    assert filtered_duration > raw_duration
