import re

import numpy as np
import pytest

from retarget.markers import MarkerTrajectory
from retarget.pipeline import retarget_motion
from retarget.reader import read_motion
from retarget.topology import map_skeleton

WALK = "cmu_07_01_walk_iclone.bvh"
# iClone joint (without CC_Base_) -> the joint-named and the segment-named conventions.
JOINT_NAMED = {"Hip": "Hips", "Waist": "Spine", "NeckTwist01": "Neck", "Head": "Head"}
SEGMENT_NAMED = {"Hip": "Hips", "Waist": "Spine", "Spine01": "Spine1", "NeckTwist01": "Neck",
                 "Head": "Head"}
for s, side in (("L", "Left"), ("R", "Right")):
    JOINT_NAMED |= {f"{s}_Thigh": f"{side}Hip", f"{s}_Calf": f"{side}Knee",
                    f"{s}_Foot": f"{side}Ankle", f"{s}_ToeBase": f"{side}Toe",
                    f"{s}_Upperarm": f"{side}Shoulder", f"{s}_Forearm": f"{side}Elbow",
                    f"{s}_Hand": f"{side}Wrist"}
    SEGMENT_NAMED |= {f"{s}_Thigh": f"{side}UpLeg", f"{s}_Calf": f"{side}Leg",
                      f"{s}_Foot": f"{side}Foot", f"{s}_ToeBase": f"{side}ToeBase",
                      f"{s}_Clavicle": f"{side}Shoulder", f"{s}_Upperarm": f"{side}Arm",
                      f"{s}_Forearm": f"{side}ForeArm", f"{s}_Hand": f"{side}Hand"}


def renamed_bvh(source, target, rename) -> dict[str, str]:
    """Write ``source`` with every joint renamed by ``rename`` (old name -> new name); returns
    the renaming."""
    text = source.read_text()
    names = re.findall(r"(?:ROOT|JOINT) (\S+)", text)
    mapping = {name: rename(name, k) for k, name in enumerate(names)}
    target.write_text(re.sub(r"(ROOT|JOINT) (\S+)", lambda m: f"{m[1]} {mapping[m[2]]}", text))
    return mapping


def by_table(table):
    return lambda name, _: table.get(name.removeprefix("CC_Base_"), name)


def nonsense(_, k):
    return f"J{k:03d}"


@pytest.fixture(scope="module")
def original(mocap):
    return retarget_motion(mocap / WALK)


@pytest.mark.parametrize("convention, rename, chosen", [
    ("joint_named", by_table(JOINT_NAMED), "preset matched by names"),
    ("cmu_bvh", by_table(SEGMENT_NAMED), "preset matched by names"),
    ("topology", nonsense, "mapped by structure (the file's hierarchy)"),
])
def test_renamed_skeleton_retargets_like_the_original(mocap, tmp_path, original, convention,
                                                      rename, chosen):
    path = tmp_path / f"{convention}.bvh"
    renamed_bvh(mocap / WALK, path, rename)
    run = retarget_motion(path)
    mapping = run.trajectory.metadata["mapping"]
    assert (mapping["markerset"], mapping["chosen"]) == (convention, chosen)
    assert len(mapping["targets"]) == len(original.trajectory.metadata["mapping"]["targets"])
    assert any(issue.startswith(f"mapping: marker set {convention}")
               for issue in run.report.issues)
    reference = original.report.lower_body_rms_mm
    assert abs(run.report.lower_body_rms_mm - reference) <= 0.1 * reference


def test_structure_finds_the_presets_leg_joints(mocap, tmp_path):
    path = tmp_path / "nonsense.bvh"
    names = renamed_bvh(mocap / WALK, path, nonsense)
    back = {new: old for old, new in names.items()}
    mapping = map_skeleton(read_motion(path))
    iclone = {target: [back[n] for n in joints] for target, joints in mapping.joints.items()}
    for side, s in (("left", "L"), ("right", "R")):
        assert [iclone[f"{side}_{j}"] for j in ("hip", "knee", "ankle")] == [
            [f"CC_Base_{s}_{j}"] for j in ("Thigh", "Calf", "Foot")]
        assert iclone[f"{side}_shoulder"] == [f"CC_Base_{s}_Upperarm"]
        assert iclone[f"{side}_wrist"] == [f"CC_Base_{s}_Hand"]
    assert iclone["torso"] == ["CC_Base_NeckTwist01"] and iclone["head"] == ["CC_Base_Head"]
    assert iclone["waist"] == ["CC_Base_Waist"]


def test_joint_centres_without_a_hierarchy_are_mapped_by_rigid_distances(mocap):
    # The preset's joints of the walk, renamed and stripped of the hierarchy: a marker set of
    # joint centres, as a C3D of a model's outputs would hold.
    walk = read_motion(mocap / WALK)
    joints = ["CC_Base_Hip"] + [f"CC_Base_{s}_{j}" for s in "LR" for j in (
        "Thigh", "Calf", "Foot", "ToeBase", "Upperarm", "Forearm", "Hand")] + [
        "CC_Base_Waist", "CC_Base_Spine02", "CC_Base_NeckTwist01", "CC_Base_Head"]
    columns = [walk.index(n) for n in joints]
    order = np.random.default_rng(0).permutation(len(joints))
    traj = MarkerTrajectory(tuple(f"P{k}" for k in range(len(joints))),
                            walk.positions[:, columns][:, order], walk.rate,
                            walk.valid[:, columns][:, order], source="centres")
    mapping = map_skeleton(traj)
    assert mapping.tree == "spanning tree of rigid distances"
    named = {target: [joints[order[int(n[1:])]] for n in found]
             for target, found in mapping.joints.items()}
    assert named["left_knee"] == ["CC_Base_L_Calf"] and named["right_ankle"] == ["CC_Base_R_Foot"]
    assert named["left_elbow"] == ["CC_Base_L_Forearm"]
    assert sorted(named["pelvis"]) == ["CC_Base_L_Thigh", "CC_Base_R_Thigh"]


def test_toml_override_of_the_structural_mapping(mocap, tmp_path, original):
    path = tmp_path / "nonsense.bvh"
    names = renamed_bvh(mocap / WALK, path, nonsense)
    shin = names["CC_Base_L_CalfTwist02"]  # a point halfway down the left shank
    changes = tmp_path / "changes.toml"
    changes.write_text(f'base = "topology"\n[targets.left_knee]\nhuman = "{shin}"\n')
    run = retarget_motion(path, changes)
    mapping = run.trajectory.metadata["mapping"]
    assert mapping["chosen"].startswith("TOML changes to topology (mapped by structure")
    assert mapping["targets"]["left_knee"] == [shin]
    knee = run.trajectory.marker_names.index("left_knee")
    before = original.trajectory.marker_names.index("left_knee")
    assert not np.allclose(run.trajectory.marker_residuals[:, knee],
                           original.trajectory.marker_residuals[:, before])
