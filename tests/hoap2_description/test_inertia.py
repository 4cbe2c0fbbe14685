import numpy as np
import pytest

from hoap2_description.inertia import Inertial, box_inertia, combine, physical_violation


def test_box_inertia_matches_the_closed_form():
    inertia = box_inertia(12.0, (1.0, 2.0, 3.0))
    np.testing.assert_allclose(inertia, np.diag([13.0, 10.0, 5.0]))


def test_combining_two_halves_gives_the_whole_box():
    half = (0.05, 0.02, 0.03)
    parts = [Inertial(0.5, (sign * 0.025, 0.0, 0.0), box_inertia(0.5, half)) for sign in (-1, 1)]
    whole = combine(parts)
    assert whole.mass == pytest.approx(1.0)
    np.testing.assert_allclose(whole.com, 0.0, atol=1e-15)
    np.testing.assert_allclose(whole.inertia, box_inertia(1.0, (0.10, 0.02, 0.03)), rtol=1e-12)


def test_combining_offset_point_masses_gives_products_of_inertia():
    point = np.zeros((3, 3))
    whole = combine([Inertial(1.0, (0.1, 0.1, 0.0), point),
                     Inertial(1.0, (-0.1, -0.1, 0.0), point)])
    # Two masses on the x = y diagonal: Ixy = -sum m x y.
    assert whole.inertia[0, 1] == pytest.approx(-0.02)
    assert whole.inertia[2, 2] == pytest.approx(0.04)


def test_physical_violation_accepts_a_box_and_names_each_failure():
    assert physical_violation(box_inertia(1.0, (0.1, 0.2, 0.3))) is None
    assert "positive definite" in physical_violation(np.diag([1.0, 1.0, -1e-6]))
    assert "triangle" in physical_violation(np.diag([1.0, 0.2, 0.2]))
    assert "symmetric" in physical_violation(np.array([[1.0, 0.1, 0], [0, 1.0, 0], [0, 0, 1.0]]))
