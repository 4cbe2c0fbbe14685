import numpy as np
import pytest

from eigenpose.cylindrical import CylindricalFrame
from eigenpose.exceptions import EmbeddingError, InsufficientDataError


@pytest.mark.parametrize("dim", [3, 5, 20])
def test_frame_is_orthonormal_and_right_handed(ellipse_cycle, dim):
    frame = CylindricalFrame.fit(ellipse_cycle(dim=dim))
    np.testing.assert_allclose(frame.basis.T @ frame.basis, np.eye(dim), atol=1e-12)
    assert np.linalg.det(frame.basis) == pytest.approx(1.0)


def test_3d_frame_is_eq_3_22(ellipse_cycle):
    points = ellipse_cycle(dim=3)
    frame = CylindricalFrame.fit(points)
    centred = points - points.mean(axis=0)
    spin = np.sum(np.cross(centred, np.roll(centred, -1, axis=0)), axis=0)
    np.testing.assert_allclose(frame.origin, points.mean(axis=0))
    np.testing.assert_allclose(frame.basis[:, 2], spin / np.linalg.norm(spin), atol=1e-12)
    x, y, z = frame.basis.T
    np.testing.assert_allclose(np.cross(x, y), z, atol=1e-12)
    # x_θ: the direction of largest variance within the plane orthogonal to z_θ.
    in_plane = centred - np.outer(centred @ z, z)
    variance = [np.var(in_plane @ np.array([np.cos(a) * x + np.sin(a) * y]).T)
                for a in np.linspace(0, np.pi, 181)]
    assert np.argmax(variance) in (0, 180)


@pytest.mark.parametrize("dim", [3, 20])
def test_phase_increases_along_the_cycle_and_coordinates_round_trip(ellipse_cycle, dim):
    points = ellipse_cycle(dim=dim)
    frame = CylindricalFrame.fit(points)
    coords = frame.to_cylindrical(points)
    assert np.all((0 <= coords[:, 0]) & (coords[:, 0] < 2 * np.pi))
    assert np.all(np.diff(np.unwrap(coords[:, 0])) > 0)
    assert np.all(coords[:, 1] > 0)
    np.testing.assert_allclose(frame.to_cartesian(coords), points, atol=1e-12)
    # Run backwards, the loop gets the opposite y_θ so φ still increases.
    backwards = CylindricalFrame.fit(points[::-1]).to_cylindrical(points[::-1])
    assert np.all(np.diff(np.unwrap(backwards[:, 0])) > 0)


def test_degenerate_input(ellipse_cycle):
    line = np.outer(np.linspace(-1, 1, 20), [1.0, 2.0, 3.0])
    with pytest.raises(EmbeddingError, match="do not rotate"):
        CylindricalFrame.fit(line)
    with pytest.raises(InsufficientDataError, match="at least 3"):
        CylindricalFrame.fit(ellipse_cycle(dim=3)[:, :2])
