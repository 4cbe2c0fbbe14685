import numpy as np
import pytest

from eigenpose.cycle import extract_cycle
from eigenpose.exceptions import CycleNotFoundError, NonFiniteDataError
from hoap2_description.joints import WALKING_JOINTS
from hoap2_description.trajectory import JointTrajectory

RATE = 100.0


def test_period_found_to_a_fraction_of_a_frame(clip):
    cycle = extract_cycle(clip)
    assert cycle.period == pytest.approx(0.8, abs=0.005)
    assert cycle.stop - cycle.start == round(cycle.period_frames)
    assert cycle.q.shape == (80, 20) and cycle.joint_names == WALKING_JOINTS
    start, stop = cycle  # unpacks as a frame range
    np.testing.assert_array_equal(cycle.q, clip.q[start:stop])
    # Whole cycles at the chosen phase, back to back, one of them the chosen one.
    assert len(cycle.bounds) == (600 - cycle.start % 80) // 80
    np.testing.assert_array_equal(cycle.bounds[1:, 0], cycle.bounds[:-1, 1])
    assert [start, stop] in cycle.bounds.tolist()


def test_steady_part_is_chosen_over_start_up_and_irregular_end(periodic_clip):
    theta = periodic_clip(900, period=0.9)
    ramp = np.linspace(0, 1, 200)[:, None]
    theta[:200] = theta[200] * (1 - ramp) + theta[:200] * ramp**3  # standing → walking
    theta[750:] += np.linspace(0, 0.5, 150)[:, None]  # drifting end
    cycle = extract_cycle(theta, RATE)
    assert cycle.period == pytest.approx(0.9, abs=0.01)
    assert 200 <= cycle.start and cycle.stop <= 750


def test_average_cycle_smooths_noise(periodic_clip):
    noisy = periodic_clip(800, noise=0.03, seed=3)
    clean = periodic_clip(800, noise=0.0, seed=3)
    best = extract_cycle(noisy, RATE)
    average = extract_cycle(noisy, RATE, method="average")
    assert average.q.shape == best.q.shape
    truth = clean[best.start:best.stop]
    assert np.sqrt(np.mean((average.q - truth) ** 2)) < np.sqrt(np.mean((best.q - truth) ** 2))


def test_first_strong_peak_not_a_multiple_of_the_period(periodic_clip):
    cycle = extract_cycle(periodic_clip(1000, period=0.5), RATE, max_period=3.0)
    assert cycle.period == pytest.approx(0.5, abs=0.005)


def test_manual_range_overrides(clip):
    cycle = extract_cycle(clip, frame_range=(10, 95))
    assert (cycle.start, cycle.stop, cycle.method) == (10, 95, "manual")
    np.testing.assert_array_equal(cycle.q, clip.q[10:95])
    assert cycle.to_trajectory().n_frames == 85
    with pytest.raises(CycleNotFoundError, match="not inside"):
        extract_cycle(clip, frame_range=(500, 700))


def test_bad_clips():
    with pytest.raises(CycleNotFoundError, match="too short"):
        extract_cycle(np.random.default_rng(0).normal(size=(50, 4)), RATE)
    with pytest.raises(CycleNotFoundError, match="no joint moves"):
        extract_cycle(np.ones((500, 4)), RATE)
    with pytest.raises(CycleNotFoundError, match="rate"):
        extract_cycle(np.ones((500, 4)), None)
    with pytest.raises(NonFiniteDataError):
        extract_cycle(np.full((500, 4), np.nan), RATE)
    trajectory = JointTrajectory(WALKING_JOINTS[:2], RATE, np.zeros((500, 2)))
    with pytest.raises(CycleNotFoundError):
        extract_cycle(trajectory)


@pytest.mark.parametrize("method", ["best", "average"])
def test_standing_still_before_the_motion_is_never_the_cycle(method):
    rate = 100.0
    t = np.arange(0.0, 8.0, 1.0 / rate)
    moving = t >= 2.5
    phase = 2 * np.pi * (t - 2.5)
    theta = np.column_stack([np.where(moving, 0.6 * np.sin(phase), 0.0),
                             np.where(moving, 0.3 * np.cos(phase), 0.0)])
    cycle = extract_cycle(theta, rate, method=method)
    assert cycle.period == pytest.approx(1.0, abs=0.02)
    assert cycle.start >= 250
    assert np.ptp(cycle.q[:, 0]) == pytest.approx(1.2, rel=0.02)
    assert np.all(cycle.bounds[:, 0] >= 240)
