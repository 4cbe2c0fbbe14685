import numpy as np
import pytest

from retarget.exceptions import MarkerSetError, MissingMarkersError
from retarget.markers import MarkerTrajectory
from retarget.markerset import (
    STANDARD_TARGETS,
    HipCentre,
    MarkerMean,
    MarkerSetOverride,
    load_markerset,
    with_torso_landmark,
)
from retarget.presets import preset
from retarget.reader import read_motion

USER_SET = """
name = "lab"
[targets.pelvis]
human = ["LHJC", "RHJC"]
[targets.left_hip]
human = "LHJC"
[targets.left_knee]
human = { LLFC = 0.5, LMFC = 0.5 }
alternatives = ["LKJC"]
weight = 2.0
[targets.left_shin]
human = "LTB1"
frame = "left_shank"
offset = [0.02, 0.0, -0.05]
parent = "left_knee"
"""


def test_toml_marker_set_loads_and_evaluates(mocap, tmp_path):
    path = tmp_path / "lab.toml"
    path.write_text(USER_SET)
    markerset = load_markerset(path)
    assert [t.name for t in markerset.targets] == ["pelvis", "left_hip", "left_knee",
                                                    "left_shin"]
    knee = markerset.targets[2]
    assert knee.frame == "left_shank" and knee.weight == 2.0 and knee.parent == "left_hip"
    shin = markerset.targets[3]
    assert shin.offset == (0.02, 0.0, -0.05) and shin.frame == "left_shank"
    traj = read_motion(mocap / "opensim_walking2.c3d")
    resolved, issues = markerset.resolve(traj)
    assert len(resolved) == 4 and issues == []


@pytest.mark.parametrize("text, message", [
    ("[targets.pelvis]\nhuman = 'A'\n[targets.left_elbw]\nhuman = 'B'\n",
     "target 'left_elbw': missing key 'frame'"),
    ("[targets.pelvis]\nhuman = 'A'\ncolour = 1\n", "unknown key\\(s\\) colour"),
    ("[targets.pelvis]\nweight = 1.0\n", "missing key 'human'"),
    ("[targets.pelvis]\nhuman = {A = 0.3, B = 0.3}\n", "sum to 0.6"),
    ("[targets.left_hip]\nhuman = 'A'\n", "needs a 'pelvis' target"),
    ("[targets.pelvis]\nhuman = 'A'\n[targets.x]\nhuman = 'B'\nframe = 'trunk'\n"
     "offset = [0, 0, 0]\nparent = 'nowhere'\n", "cycle or are missing"),
    ("targets = 3\n", "missing table"),
    ("[targets\n", "not valid TOML"),
])
def test_bad_toml_names_the_file_and_entry(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(MarkerSetError, match=message) as info:
        load_markerset(path)
    assert str(info.value).startswith(str(path))


def test_clip_without_the_markers_raises(mocap):
    traj = read_motion(mocap / "cmu_07_01_walk_iclone.bvh")
    with pytest.raises(MissingMarkersError, match=r"cmu_07_01_walk_iclone\.bvh: marker set "
                                                  "'vicon_pig' needs PELO"):
        preset("vicon_pig").resolve(traj)


def test_affine_mean_and_hip_centre_follow_a_rigid_motion():
    # Four pelvis markers moved rigidly: landmarks move with them (body-fixed points).
    pelvis = np.array([[0.0, 0.12, 1.0], [0.0, -0.12, 1.0], [-0.15, 0.05, 1.0],
                       [-0.15, -0.05, 1.0]])
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    moved = pelvis @ turn.T + [1.0, 2.0, 0.0]
    traj = MarkerTrajectory(("LASI", "RASI", "LPSI", "RPSI"), np.stack([pelvis, moved]), 1.0,
                            np.ones((2, 4), bool))
    hip, seen = HipCentre("left", ("LASI", "RASI"), ("LPSI", "RPSI")).evaluate(traj)
    assert seen.all()
    width = 0.24
    assert np.allclose(hip[0], [-0.19 * width, 0.36 * width, 1.0 - 0.30 * width])
    assert np.allclose(hip[1], hip[0] @ turn.T + [1.0, 2.0, 0.0])
    mean, _ = MarkerMean(("LASI", "RASI")).evaluate(traj)
    assert np.allclose(mean[1], [1.0, 2.0, 1.0])


def test_toml_override_changes_a_base_mapping(mocap, tmp_path):
    path = tmp_path / "changes.toml"
    path.write_text('base = "iclone_cc"\nremove = ["left_wrist", "right_wrist"]\n'
                    '[targets.left_knee]\nhuman = "CC_Base_L_KneeShareBone"\n')
    override = load_markerset(path, ("iclone_cc", "topology"))
    assert isinstance(override, MarkerSetOverride) and override.base == "iclone_cc"
    markerset = override.applied_to(preset("iclone_cc"))
    mapping = markerset.mapping(read_motion(mocap / "cmu_07_01_walk_iclone.bvh"))
    assert mapping["left_knee"] == ["CC_Base_L_KneeShareBone"]
    assert mapping["right_knee"] == ["CC_Base_R_Calf"]
    assert "left_wrist" not in mapping and "left_elbow" in mapping


@pytest.mark.parametrize("text, message", [
    ('base = "nowhere"\n', "base is 'nowhere', expected one of iclone_cc, topology"),
    ('remove = ["left_hip"]\n[targets.pelvis]\nhuman = "A"\n', "remove needs a base"),
    ('base = "iclone_cc"\nremove = "left_hip"\n', "remove is 'left_hip', expected a list"),
])
def test_bad_override_names_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(MarkerSetError, match=message):
        load_markerset(path, ("iclone_cc", "topology"))


def test_chest_torso_landmark_puts_a_skeletons_torso_back_on_the_chest():
    skeleton = preset("iclone_cc")
    chest = with_torso_landmark(skeleton, "chest")
    torso = next(t for t in chest.targets if t.name == "torso")
    assert torso.frame == STANDARD_TARGETS["torso"].frame
    assert "waist" in [t.name for t in skeleton.targets]
    assert "waist" not in [t.name for t in chest.targets]
    assert with_torso_landmark(skeleton, "neck_base") == skeleton
    assert with_torso_landmark(preset("vicon_pig"), "chest") == preset("vicon_pig")
    with pytest.raises(MarkerSetError, match="torso_landmark 'hips': expected one of "
                                             "neck_base, chest"):
        with_torso_landmark(skeleton, "hips")
