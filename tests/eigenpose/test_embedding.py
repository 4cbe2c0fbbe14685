import numpy as np
import pytest

from eigenpose.embedding import PeriodicRBF, PeriodicSpline
from eigenpose.exceptions import InsufficientDataError

# 60 phases, unevenly spaced but none nearer than 0.4 of the mean spacing (2π / 60)
PHI = (np.arange(60) + np.random.default_rng(0).uniform(-0.3, 0.3, 60)) * 2 * np.pi / 60 + 0.05
VALUES = np.column_stack([2 + 0.5 * np.cos(PHI), np.sin(PHI) + 0.2 * np.sin(2 * PHI)])


def test_spline_reproduces_its_points_and_is_periodic():
    g = PeriodicSpline.fit(PHI, VALUES)
    np.testing.assert_allclose(g(PHI), VALUES, atol=1e-12)
    np.testing.assert_allclose(g(PHI + 2 * np.pi), g(PHI), atol=1e-12)
    np.testing.assert_allclose(g(PHI - 4 * np.pi), g(PHI), atol=1e-12)
    # Smooth across 0 = 2π: first derivative continuous at the wrap.
    eps = 1e-6
    left, right = g([2 * np.pi - eps, 2 * np.pi - 2 * eps]), g([eps, 2 * eps])
    np.testing.assert_allclose((left[0] - left[1]) / eps, (right[1] - right[0]) / eps, atol=1e-4)


def test_rbf_passes_near_its_points_and_is_periodic():
    g = PeriodicRBF.fit(PHI, VALUES)
    assert np.max(np.abs(g(PHI) - VALUES)) < 1e-3
    np.testing.assert_allclose(g(PHI + 2 * np.pi), g(PHI), atol=1e-12)
    assert g(np.linspace(0, 1, 7)).shape == (7, 2)


def test_open_loop_is_closed_smoothly():
    # Points cover 0 … 5.5 rad only: both functions must bridge the gap continuously.
    phi = np.linspace(0, 5.5, 50)
    values = np.column_stack([phi, np.cos(phi)])
    for g in (PeriodicSpline.fit(phi, values), PeriodicRBF.fit(phi, values)):
        bridge = g(np.linspace(5.5, 2 * np.pi, 50))
        assert np.all(np.isfinite(bridge))
        assert np.max(np.abs(np.diff(bridge, axis=0))) < 0.5
        np.testing.assert_allclose(g([2 * np.pi]), g([0.0]), atol=1e-12)


def test_spline_merges_repeated_phases():
    phi = np.concatenate([PHI, PHI[:5]])
    values = np.vstack([VALUES, VALUES[:5] + 0.1])
    g = PeriodicSpline.fit(phi, values)
    np.testing.assert_allclose(g(PHI[:5]), VALUES[:5] + 0.05, atol=1e-12)


def test_spline_makes_one_knot_of_phases_nearer_than_a_quarter_of_the_spacing():
    """A recorded cycle's phase steps back by 0.001 rad between two different poses: one knot
    at their mean, so that the curve between the knots stays within the motion's range (a
    spline through both swings to about 100 times it)."""
    phi = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    values = np.column_stack([np.cos(phi), np.sin(phi)])
    jittered_phi = np.insert(phi, 21, phi[20] - 0.001)
    jittered = np.insert(values, 21, values[20] + 0.1, axis=0)
    g = PeriodicSpline.fit(jittered_phi, jittered)
    between = g(np.linspace(0, 2 * np.pi, 2000))
    assert np.max(np.abs(between)) < 1.1
    np.testing.assert_allclose(g([phi[20] - 0.0005]), [values[20] + 0.05], atol=0.01)
    np.testing.assert_allclose(g(phi[30:40]), values[30:40], atol=1e-12)  # the others exact
    # the same near the wrap: a point 0.001 rad before 2π joins the knot at 0
    wrapped = PeriodicSpline.fit(np.append(phi, 2 * np.pi - 0.001), np.vstack([values, [1.1, 0]]))
    assert np.max(np.abs(wrapped(np.linspace(0, 2 * np.pi, 2000)))) < 1.1
    np.testing.assert_allclose(wrapped([-0.0005]), [[1.05, 0.0]], atol=0.01)


def test_too_few_points():
    with pytest.raises(InsufficientDataError):
        PeriodicSpline.fit([0.0, 1.0], [[1.0], [2.0]])
    with pytest.raises(InsufficientDataError):
        PeriodicRBF.fit([0.0, 1.0], [[1.0], [2.0]])
    with pytest.raises(InsufficientDataError, match="3 phases given for 2"):
        PeriodicSpline.fit([0.0, 1.0, 2.0], [[1.0], [2.0]])
