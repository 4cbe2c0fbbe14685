import numpy as np
import pytest

from eigenpose.cli import main
from eigenpose.model import EigenposeModel
from eigenpose.segmentation import Segmentation
from eigenpose.subspace import ActionSubspace
from hoap2_description.joints import WALKING_JOINTS
from hoap2_description.trajectory import JointTrajectory


@pytest.fixture
def clip_file(tmp_path, clip):
    return str(clip.save(tmp_path / "clip.npz"))


def _one_error_line(capsys, *needles):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("eigenpose: error: ")
    for needle in needles:
        assert needle in err
    return err


def test_fit_embed_plot(tmp_path, clip_file, capsys):
    model_path, subspace_path = str(tmp_path / "m.npz"), str(tmp_path / "s.npz")
    assert main(["fit", clip_file, "-o", model_path, "--rows", "3"]) == 0
    out = capsys.readouterr().out
    assert "accuracy" in out and len(out.strip().splitlines()) == 5
    assert EigenposeModel.load(model_path).joint_names == WALKING_JOINTS
    assert main(["cycle", clip_file]) == 0
    assert "period 0.80" in capsys.readouterr().out
    assert main(["embed", clip_file, "--model", model_path, "-o", subspace_path]) == 0
    assert ActionSubspace.load(subspace_path).method == "rbf"
    assert main(["embed", clip_file, "-n", "6", "--frames", "100:180",
                 "-o", str(tmp_path / "s6.npz")]) == 0
    assert ActionSubspace.load(tmp_path / "s6.npz").coords.shape == (80, 6)
    for figure, source in (("accuracy", clip_file), ("loop", clip_file),
                           ("embedding", subspace_path), ("scales", subspace_path)):
        assert main(["plot", figure, source, "-o", str(tmp_path / f"{figure}.png")]) == 0
        assert (tmp_path / f"{figure}.png").stat().st_size > 5000


def test_segment_joined_files(tmp_path, periodic_clip, capsys):
    paths = []
    for k, (seed, period) in enumerate(((1, 0.6), (2, 0.45))):
        path = tmp_path / f"c{k}.npz"
        JointTrajectory(WALKING_JOINTS, 100.0, periodic_clip(240, period, seed=seed)).save(path)
        paths.append(str(path))
    assert main(["segment", *paths, "--n", "20", "-o", str(tmp_path / "seg.npz"),
                 "--plot", str(tmp_path / "seg.png")]) == 0
    assert "joins at [240]" in capsys.readouterr().out
    assert Segmentation.load(tmp_path / "seg.npz").segments[0].start == 0
    assert (tmp_path / "seg.png").exists()


def test_errors_are_one_line_naming_the_file(tmp_path, clip_file, capsys):
    missing = str(tmp_path / "missing.npz")
    assert main(["fit", missing, "-o", str(tmp_path / "m.npz")]) == 1
    _one_error_line(capsys, missing)
    assert main(["fit", clip_file, "-o", str(tmp_path / "m.npz"), "--joints", "nose"]) == 1
    _one_error_line(capsys, clip_file, "nose")
    assert main(["embed", clip_file, "--frames", "9:3", "-o", str(tmp_path / "s.npz")]) == 1
    _one_error_line(capsys, clip_file, "frame_range")
    assert main(["plot", "embedding", clip_file, "-o", str(tmp_path / "e.png")]) == 1
    _one_error_line(capsys, clip_file, "ActionSubspace")
    still = tmp_path / "still.npz"
    JointTrajectory(WALKING_JOINTS, 100.0, np.zeros((50, 20))).save(still)
    assert main(["fit", str(still), "-o", str(tmp_path / "m.npz")]) == 1
    _one_error_line(capsys, str(still), "no joint moves")
    assert not (tmp_path / "m.npz").exists()
