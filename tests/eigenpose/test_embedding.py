import numpy as np
import pytest

from eigenpose.embedding import PeriodicRBF, PeriodicSpline
from eigenpose.exceptions import InsufficientDataError

PHI = np.sort(np.random.default_rng(0).uniform(0, 2 * np.pi, 60))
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


def test_too_few_points():
    with pytest.raises(InsufficientDataError):
        PeriodicSpline.fit([0.0, 1.0], [[1.0], [2.0]])
    with pytest.raises(InsufficientDataError):
        PeriodicRBF.fit([0.0, 1.0], [[1.0], [2.0]])
    with pytest.raises(InsufficientDataError, match="3 phases given for 2"):
        PeriodicSpline.fit([0.0, 1.0, 2.0], [[1.0], [2.0]])
