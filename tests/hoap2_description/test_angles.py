import numpy as np

from hoap2_description.angles import wrap_angle


def test_wrap_angle_gives_the_shortest_signed_difference():
    angles = np.array([0.0, 3.0, 3.5, -3.5, 7.0, -0.1 - 4 * np.pi])
    wrapped = wrap_angle(angles)
    assert np.all((wrapped >= -np.pi) & (wrapped < np.pi))
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)
    np.testing.assert_allclose(wrapped[[0, 1, 5]], [0.0, 3.0, -0.1], atol=1e-12)


def test_wrap_angle_keeps_the_shape():
    assert wrap_angle(np.zeros((2, 3))).shape == (2, 3)
    assert abs(float(wrap_angle(2 * np.pi + 0.25)) - 0.25) < 1e-12
