"""A cycle described by a duration, a phase-rate profile and offset profiles."""

import numpy as np
import pytest

from planner.cycle_parameters import RATE_AMPLITUDE, CycleParameterisation, periodic_profile
from planner.exceptions import SearchSpaceError
from planner.tempo import retime_coords

TWO_PI = 2 * np.pi


@pytest.fixture(scope="module")
def base():
    """(60, 3) an uneven cycle: φ from 0.4 rad around once with a varying step, r and h
    periodic in φ."""
    steps = 1 + 0.5 * np.sin(TWO_PI * np.arange(60) / 60)
    phase = 0.4 + np.concatenate([[0.0], np.cumsum(steps[:-1])]) * TWO_PI / steps.sum()
    return np.column_stack([np.mod(phase, TWO_PI), 1 + 0.3 * np.cos(2 * phase),
                            0.2 * np.sin(phase)])


def test_the_zero_vector_is_the_unoptimised_cycle(base):
    at_source = CycleParameterisation(base, 40, 60, 90, rate_knots=4, offset_knots=4)
    assert at_source.dim == 1 + 4 + 2 * 4
    np.testing.assert_allclose(at_source.coords(at_source.zero()), base, atol=1e-12)
    # at another nominal duration: the base re-timed evenly, as the baselines re-time it
    longer = CycleParameterisation(base, 40, 75, 90, rate_knots=4, offset_knots=4)
    np.testing.assert_allclose(longer.coords(longer.zero()), retime_coords(base, 75),
                               atol=1e-12)


def test_the_duration_runs_from_fewest_through_nominal_to_most(base):
    cycle = CycleParameterisation(base, 40, 60, 90)
    durations = [cycle.steps(np.array([d, 0, 0, 0, 0])) for d in (-1, -0.5, 0, 0.5, 1, 3)]
    assert durations == [40, round(60 * (40 / 60) ** 0.5), 60, round(60 * 1.5 ** 0.5), 90, 90]
    assert len(cycle.coords(np.array([1.0, 0, 0, 0, 0]))) == 90


def test_the_rate_profile_warps_the_timing_monotonically_once_around(base):
    cycle = CycleParameterisation(base, 40, 60, 90, rate_knots=4)
    x = np.array([0.0, 1.0, -1.0, 0.5, 0.0])
    coords = cycle.coords(x)
    phase = np.unwrap(coords[:, 0])
    assert len(coords) == 60 and phase[0] == pytest.approx(base[0, 0])
    assert np.all(np.diff(phase) > 0) and phase[-1] - phase[0] < TWO_PI
    # the base's start (knot 0, rate 2×) is passed faster than evenly, its first quarter
    # (knot 1, ½×) slower
    s = cycle.base_times(x)
    assert np.all(np.diff(s) > 0) and s[0] == 0
    ds = np.diff(s)
    assert ds[0] > 1 / 60 > ds[np.searchsorted(s, 0.25)]
    ratio = ds[0] / ds[np.searchsorted(s, 0.25)]
    assert ratio == pytest.approx(np.exp(2 * RATE_AMPLITUDE), rel=0.15)
    # the shape is the base's: r and h at each phase are the base path's
    np.testing.assert_allclose(coords[:, 1:], cycle._path(s)[:, 1:])


def test_offset_profiles_add_to_r_and_h_by_phase(base):
    cycle = CycleParameterisation(base, 40, 60, 90, rate_knots=0, offset_knots=3,
                                  offset_bounds=(0.2, 0.1))
    x = np.array([0.0, 1.0, -0.5, 0.0, 0.25, 0.0, -1.0])
    coords = cycle.coords(x)
    np.testing.assert_allclose(coords[:, 0], base[:, 0], atol=1e-12)
    shift = coords[:, 1:] - base[:, 1:]
    np.testing.assert_allclose(shift[:, 0], 0.2 * periodic_profile([1.0, -0.5, 0.0],
                                                                   TWO_PI)(base[:, 0]))
    np.testing.assert_allclose(shift[:, 1], 0.1 * periodic_profile([0.25, 0.0, -1.0],
                                                                   TWO_PI)(base[:, 0]))
    knot = np.argmin(np.abs(base[:, 0] - TWO_PI / 3))
    assert shift[knot, 0] == pytest.approx(-0.5 * 0.2, abs=0.01)
    # entries outside [−1, 1] are clipped to the bounds
    far = x.copy()
    far[1] = 7.0
    np.testing.assert_allclose(cycle.coords(far), coords)
    assert cycle.describe(far)["vector"][1] == 1.0


def test_a_phase_that_steps_back_at_some_rows_is_followed_row_for_row(base):
    """A mocap cycle's phase steps back a few mrad at some rows (CMU 07_01): the search still
    starts from that cycle, and re-times it as the baselines do."""
    stepping_back = base.copy()
    stepping_back[10:12, 0] = stepping_back[9, 0] - np.array([0.005, 0.01])
    cycle = CycleParameterisation(stepping_back, 40, 60, 90, rate_knots=4)
    np.testing.assert_allclose(cycle.coords(cycle.zero()), stepping_back, atol=1e-12)
    longer = CycleParameterisation(stepping_back, 40, 75, 90, rate_knots=4)
    np.testing.assert_allclose(longer.coords(longer.zero()), retime_coords(stepping_back, 75),
                               atol=1e-12)


def test_impossible_parameterisations_are_refused(base):
    with pytest.raises(SearchSpaceError, match="fewest 70, nominal 60"):
        CycleParameterisation(base, 70, 60, 90)
    with pytest.raises(SearchSpaceError, match="rate_knots is 2"):
        CycleParameterisation(base, 40, 60, 90, rate_knots=2)
    with pytest.raises(SearchSpaceError, match="does not advance once around"):
        CycleParameterisation(base[::-1], 40, 60, 90)
    cycle = CycleParameterisation(base, 40, 60, 90)
    with pytest.raises(SearchSpaceError, match=r"expected finite \(5,\)"):
        cycle.coords(np.zeros(3))
