import numpy as np
import pytest

from eigenpose.exceptions import EmbeddingError, InsufficientDataError, ModelFileError
from eigenpose.model import EigenposeModel
from eigenpose.subspace import ActionSubspace
from hoap2_description.fileio import load_archive, save_archive


@pytest.fixture
def model(clip) -> EigenposeModel:
    return EigenposeModel.fit(clip)


@pytest.fixture
def cycle_points(model, clip):
    """(80, 20) eigenposes of one cycle of the clip."""
    return model.to_eigenposes(clip.q[100:180])


@pytest.mark.parametrize(("dim", "method"), [(3, "rbf"), (3, "spline"), (20, "spline"),
                                             (5, "rbf")])
def test_shapes_and_reproduction_of_training_points(model, cycle_points, dim, method):
    subspace = ActionSubspace.fit(model, cycle_points[:, :dim], method)
    assert subspace.dim == dim and subspace.method == method
    coords = subspace.to_coordinates(cycle_points[:, :dim])
    assert coords.shape == (80, dim)
    tolerance = 1e-10 if method == "spline" else 0.02 * np.max(np.abs(coords[:, 1:]))
    assert np.max(np.abs(subspace.g(coords[:, 0]) - coords[:, 1:])) < tolerance
    loop = subspace.loop(np.linspace(0, 2 * np.pi, 9))
    assert loop.shape == (9, dim) and subspace.g(np.zeros(4)).shape == (4, dim - 1)
    np.testing.assert_allclose(subspace.to_points(coords), cycle_points[:, :dim], atol=1e-10)
    assert subspace.to_joints(coords).shape == (80, 20)


def test_a_stretched_loop_is_the_cycle_evenly_slowed_on_its_curve(model, cycle_points):
    """80 rows stretched over 120: row j is on the curve g at the phase of row j · 80 / 120."""
    subspace = ActionSubspace.fit(model, cycle_points[:, :3])
    phi = subspace.coords[:, 0]
    slowed = subspace.stretched_loop(phi, 120)
    assert slowed.shape == (120, 3)
    np.testing.assert_allclose(slowed[::3], subspace.loop(phi[::2]), atol=1e-12)
    row_40, row_41 = np.unwrap(phi)[[40, 41]]  # row 61 is 2/3 of the way from 40 to 41
    np.testing.assert_allclose(slowed[61, 0], np.mod(row_40 + 2 / 3 * (row_41 - row_40),
                                                     2 * np.pi), atol=1e-12)
    np.testing.assert_allclose(slowed[:, 1:], subspace.g(slowed[:, 0]), atol=1e-12)
    np.testing.assert_allclose(subspace.stretched_loop(phi, 80), subspace.loop(phi),
                               atol=1e-12)


def test_thesis_default_method(model, cycle_points):
    assert ActionSubspace.fit(model, cycle_points[:, :3]).method == "rbf"
    assert ActionSubspace.fit(model, cycle_points).method == "spline"


def test_phase_increases_along_the_cycle(model, cycle_points):
    coords = ActionSubspace.fit(model, cycle_points[:, :3]).to_coordinates(cycle_points[:, :3])
    assert np.all(np.diff(np.unwrap(coords[:, 0])) > 0)


def test_full_dimensional_loop_gives_the_clip_back(model, clip, cycle_points):
    subspace = ActionSubspace.fit(model, cycle_points, "spline")
    np.testing.assert_allclose(subspace.to_joints(subspace.coords), clip.q[100:180], atol=1e-10)


def test_scaling_about_the_origin(model, cycle_points):
    subspace = ActionSubspace.fit(model, cycle_points[:, :3])
    phi = np.linspace(0, 2 * np.pi, 50)
    np.testing.assert_array_equal(subspace.scaled(1.0).loop(phi), subspace.loop(phi))
    origin = subspace.frame.origin
    base = np.linalg.norm(subspace.to_points(subspace.loop(phi)) - origin, axis=1)
    for f in (0.3, 0.5, 2.0):
        scaled = subspace.scaled(f)
        distance = np.linalg.norm(scaled.to_points(scaled.loop(phi)) - origin, axis=1)
        np.testing.assert_allclose(distance, f * base, rtol=1e-12)
    np.testing.assert_allclose(subspace.scaled(0.5).scaled(2.0).g(phi), subspace.g(phi))
    with pytest.raises(EmbeddingError, match="scale factor"):
        subspace.scaled(0.0)


def test_scaled_postures_scale_normalised_joints_about_the_mean_pose(model, cycle_points):
    subspace = ActionSubspace.fit(model, cycle_points, "spline")
    phi = np.linspace(0, 2 * np.pi, 30)
    centre = model.normalise(model.to_joints(subspace.frame.origin))
    q1 = model.normalise(subspace.to_joints(subspace.loop(phi))) - centre
    q2 = model.normalise(subspace.scaled(2.0).to_joints(subspace.scaled(2.0).loop(phi))) - centre
    np.testing.assert_allclose(q2, 2 * q1, atol=1e-10)


@pytest.mark.parametrize("dim", [3, 20])
def test_scaling_about_a_centre_posture(model, clip, cycle_points, dim):
    subspace = ActionSubspace.fit(model, cycle_points[:, :dim])
    centre = clip.q[0] + 0.05  # a posture off the loop and off the reduced subspace
    about = subspace.with_centre(centre)
    phi = np.linspace(0, 2 * np.pi, 40)
    original = subspace.to_joints(subspace.loop(phi))
    np.testing.assert_allclose(about.scaled(1.0).to_joints(about.scaled(1.0).loop(phi)),
                               original, atol=1e-12)
    for f in (1e-9, 0.3, 0.8):
        scaled = about.scaled(f)
        postures = scaled.to_joints(scaled.loop(phi))
        np.testing.assert_allclose(postures - centre, f * (original - centre), atol=1e-10)
    np.testing.assert_allclose(about.scaled(1e-9).to_joints(about.scaled(1e-9).loop(phi)),
                               np.tile(centre, (40, 1)), atol=1e-8)
    twice = about.scaled(0.5).scaled(0.4)
    once = about.scaled(0.2)
    np.testing.assert_allclose(twice.to_joints(twice.loop(phi)), once.to_joints(once.loop(phi)),
                               atol=1e-12)
    refitted = about.scaled(0.5).refit(about.scaled(0.5).loop(phi))
    np.testing.assert_allclose(refitted.to_joints(refitted.loop(phi)),
                               about.scaled(0.5).to_joints(about.scaled(0.5).loop(phi)),
                               atol=1e-8 if dim == 20 else 0.02)
    assert subspace.with_centre(None).scaled(0.5).joint_offset is None
    with pytest.raises(EmbeddingError, match="centre has shape"):
        subspace.with_centre(centre[:3])


def test_refit_goes_through_new_points_in_the_same_frame(model, cycle_points):
    subspace = ActionSubspace.fit(model, cycle_points[:, :3], "spline")
    plan = subspace.loop(np.linspace(0, 2 * np.pi, 40, endpoint=False))
    plan[:, 1] *= 1.1
    plan[:, 0] = np.sort(np.mod(plan[:, 0] + 0.05 * np.sin(plan[:, 0]), 2 * np.pi))
    refitted = subspace.scaled(0.5).refit(plan)
    assert refitted.frame is subspace.frame and refitted.scale == 1.0
    np.testing.assert_allclose(refitted.g(plan[:, 0]), plan[:, 1:], atol=1e-10)


def test_same_data_same_subspace(model, cycle_points):
    a = ActionSubspace.fit(model, cycle_points[:, :3])
    b = ActionSubspace.fit(model, cycle_points[:, :3].copy())
    phi = np.linspace(0, 6, 20)
    np.testing.assert_allclose(a.g(phi), b.g(phi), atol=1e-10)
    np.testing.assert_allclose(a.frame.basis, b.frame.basis, atol=1e-12)


def test_save_load(tmp_path, model, cycle_points):
    subspace = ActionSubspace.fit(model, cycle_points[:, :4], "rbf", kernels=12).scaled(0.7)
    loaded = ActionSubspace.load(subspace.save(tmp_path / "s.npz"))
    assert (loaded.method, loaded.options, loaded.scale) == ("rbf", {"kernels": 12}, 0.7)
    phi = np.linspace(0, 2 * np.pi, 33)
    np.testing.assert_allclose(loaded.to_joints(loaded.loop(phi)),
                               subspace.to_joints(subspace.loop(phi)), atol=1e-12)
    centred = subspace.with_centre(subspace.model.mean + 0.1).scaled(0.5)
    loaded = ActionSubspace.load(centred.save(tmp_path / "c.npz"))
    np.testing.assert_array_equal(loaded.centre, centred.centre)
    np.testing.assert_allclose(loaded.to_joints(loaded.loop(phi)),
                               centred.to_joints(centred.loop(phi)), atol=1e-12)
    arrays, metadata = load_archive(tmp_path / "s.npz", "ActionSubspace")
    arrays["basis"] = arrays["basis"][:2]
    save_archive(tmp_path / "bad.npz", "ActionSubspace", arrays, metadata)
    with pytest.raises(ModelFileError, match=r"bad\.npz: field 'basis'"):
        ActionSubspace.load(tmp_path / "bad.npz")


def test_bad_input(model, cycle_points):
    with pytest.raises(EmbeddingError, match="phase gap"):
        ActionSubspace.fit(model, cycle_points[:30, :3])
    with pytest.raises(InsufficientDataError, match="21 components"):
        ActionSubspace.fit(model, np.hstack([cycle_points, cycle_points[:, :1]]))
    with pytest.raises(EmbeddingError, match="method"):
        ActionSubspace.fit(model, cycle_points[:, :3], "linear")
    subspace = ActionSubspace.fit(model, cycle_points[:, :3])
    with pytest.raises(InsufficientDataError, match="columns"):
        subspace.to_points(np.zeros((4, 5)))
