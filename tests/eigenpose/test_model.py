import numpy as np
import pytest

from eigenpose.exceptions import (
    ConstantDataError,
    InsufficientDataError,
    JointMismatchError,
    ModelFileError,
    NonFiniteDataError,
)
from eigenpose.model import EigenposeModel
from hoap2_description.exceptions import FileFormatError, Hoap2Error
from hoap2_description.joints import JOINT_NAMES, WALKING_JOINTS
from hoap2_description.trajectory import JointTrajectory


def test_statistics_follow_the_thesis_definitions(periodic_clip):
    theta = periodic_clip()
    model = EigenposeModel.fit(theta)
    assert model.joint_names == WALKING_JOINTS
    np.testing.assert_allclose(model.mean, theta.mean(axis=0))
    np.testing.assert_allclose(model.std, np.sqrt(np.mean((theta - theta.mean(0)) ** 2, 0)))
    q = (theta - model.mean) / model.std
    covariance = np.cov(q, rowvar=False)  # divisor n − 1, eq 3.10
    np.testing.assert_allclose(covariance @ model.V, model.V * model.eigenvalues, atol=1e-10)
    assert np.all(np.diff(model.eigenvalues) <= 1e-12)


def test_round_trip_is_exact_with_all_components(clip):
    model = EigenposeModel.fit(clip)
    x = model.to_eigenposes(clip.q, model.m)
    assert x.shape == (clip.n_frames, 20)
    assert np.max(np.abs(model.to_joints(x) - clip.q)) <= 1e-10


def test_V_is_orthonormal(clip):
    V = EigenposeModel.fit(clip).V
    np.testing.assert_allclose(V.T @ V, np.eye(20), atol=1e-12)


def test_fewer_components_pad_with_zeros(clip):
    model = EigenposeModel.fit(clip)
    x3 = model.to_eigenposes(clip.q, 3)
    padded = np.column_stack([x3, np.zeros((len(x3), 17))])
    np.testing.assert_allclose(model.to_joints(x3), model.to_joints(padded), atol=1e-12)
    # Vectorised over frames: one frame at a time gives the same.
    np.testing.assert_allclose(model.to_eigenposes(clip.q[7], 3)[0], x3[7])


def test_accuracy_is_monotone_reaches_one_and_equals_the_reconstruction_share(clip):
    model = EigenposeModel.fit(clip)
    accuracy = model.accuracy()
    assert np.all(np.diff(accuracy) >= -1e-12)
    assert accuracy[-1] == pytest.approx(1.0)
    q = model.normalise(clip.q)
    for count in (1, 3, 8):
        recon = model.normalise(model.to_joints(model.to_eigenposes(clip.q, count)))
        share = 1 - np.sum((q - recon) ** 2) / np.sum(q**2)
        assert accuracy[count - 1] == pytest.approx(share, abs=1e-10)
    rms = model.rms_error(clip)
    assert np.all(np.diff(rms) <= 1e-12) and rms[-1] < 1e-10
    table = model.accuracy_table(clip.q)
    assert table[2]["components"] == 3
    assert table[2]["rms_error_deg"] == pytest.approx(np.degrees(rms[2]))


def test_still_joint_is_held_at_its_mean_never_nan(periodic_clip):
    theta = periodic_clip(still=(4,))
    model = EigenposeModel.fit(theta)
    assert model.std[4] == 0 and not model.moving[4]
    assert np.all(np.isfinite(model.V)) and np.all(np.isfinite(model.eigenvalues))
    assert model.eigenvalues[-1] == 0 and model.V[4, -1] == 1
    np.testing.assert_allclose(model.V.T @ model.V, np.eye(20), atol=1e-12)
    assert model.accuracy()[18] == pytest.approx(1.0)
    other = theta.copy()
    other[:, 4] = 9.0  # a still joint's input is ignored: it stays at its mean
    back = model.to_joints(model.to_eigenposes(other, 20))
    assert np.all(np.isfinite(back))
    np.testing.assert_allclose(back[:, 4], 0.25)
    assert np.max(np.abs(model.to_joints(model.to_eigenposes(theta)) - theta)) <= 1e-10


def test_same_data_same_model(clip):
    # Equal to rounding (BLAS results depend on memory alignment); the sign convention is what
    # could make two fits disagree by far more.
    a, b = EigenposeModel.fit(clip), EigenposeModel.fit(clip.q.copy())
    np.testing.assert_allclose(a.V, b.V, atol=1e-8)
    np.testing.assert_allclose(a.eigenvalues, b.eigenvalues, rtol=1e-10)


def test_trajectory_subset_and_order(clip):
    names = ("left_knee", "right_knee", "right_hip_pitch")
    model = EigenposeModel.fit(clip, joints=names)
    assert model.joint_names == names
    np.testing.assert_allclose(model.mean, clip.select(names).mean(axis=0))
    # A trajectory with more joints maps by name.
    np.testing.assert_allclose(model.to_eigenposes(clip), model.to_eigenposes(clip.select(names)))


def test_save_load_round_trip(tmp_path, clip):
    model = EigenposeModel.fit(clip)
    loaded = EigenposeModel.load(model.save(tmp_path / "m.npz"))
    assert loaded.joint_names == model.joint_names and loaded.n_frames == clip.n_frames
    for name in ("mean", "std", "eigenvalues", "V"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(model, name))


def test_load_rejects_other_files_and_inconsistent_fields(tmp_path, clip):
    clip.save(tmp_path / "t.npz")
    with pytest.raises(FileFormatError, match="expected 'EigenposeModel'"):
        EigenposeModel.load(tmp_path / "t.npz")
    model = EigenposeModel.fit(clip)
    from hoap2_description.fileio import save_archive

    arrays = model.arrays()
    arrays["V"] = arrays["V"][:, :5]
    save_archive(tmp_path / "bad.npz", "EigenposeModel", arrays)
    with pytest.raises(ModelFileError, match=r"bad.npz: field 'V'"):
        EigenposeModel.load(tmp_path / "bad.npz")


@pytest.mark.parametrize(("spoil", "error", "match"), [
    (lambda q: q[:2], InsufficientDataError, "2 frames"),
    (lambda q: np.ones_like(q), ConstantDataError, "no joint moves"),
    (lambda q: np.where(np.arange(20) == 3, np.nan, q), NonFiniteDataError, "column 3"),
    (lambda q: q[:, :7], JointMismatchError, "pass joints="),
])
def test_bad_input_raises_typed_errors(clip, spoil, error, match):
    with pytest.raises(error, match=match):
        EigenposeModel.fit(spoil(clip.q))
    assert issubclass(error, Hoap2Error)


def test_mismatched_joint_names(clip):
    with pytest.raises(JointMismatchError, match="3 joint names given for 20"):
        EigenposeModel.fit(clip.q, joints=WALKING_JOINTS[:3])
    with pytest.raises(JointMismatchError, match="unknown HOAP-2 joint"):
        EigenposeModel.fit(clip.q, joints=("nose", *WALKING_JOINTS[1:]))
    with pytest.raises(JointMismatchError, match="no joint"):
        EigenposeModel.fit(clip, joints=("head_yaw",))
    model = EigenposeModel.fit(clip)
    other = JointTrajectory(JOINT_NAMES[20:], 100.0, np.zeros((3, 5)))
    with pytest.raises(JointMismatchError):
        model.to_eigenposes(other)
    with pytest.raises(InsufficientDataError, match="l = 21"):
        model.to_eigenposes(clip.q, 21)
