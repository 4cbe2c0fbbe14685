"""Marker-set presets and their auto-detection from a clip's marker names.

- ``vicon_pig``: Vicon Plug-in Gait full body (39 markers); uses the Plug-in Gait model's
  joint centres (bone outputs ``LFEP`` = hip, ``LFEO`` = knee, ``LTIO`` = ankle, ``LHUP`` =
  shoulder, ``LHUO`` = elbow, ``LRAO`` = wrist, ``PELO`` = mid-hips) when the file has them,
  else marker-based estimates (hip from the pelvis markers, lateral knee/ankle/elbow markers).
- ``opensim_gait``: the OpenSim gait set of walking2 (thigh/shank clusters, epicondyles,
  malleoli, metatarsals, calcaneus, virtual joint centres ``LHJC/LKJC/LAJC``); no arm markers.
- ``cmu_bvh``: the segment-named skeleton convention of the CMU BVH conversions and Mixamo
  (Hips, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase, Spine, Spine1, Neck, Head, LeftArm,
  LeftForeArm, LeftHand ...): each joint is named after the segment it moves.
- ``joint_named``: the joint-named convention (Hips, LeftHip, LeftKnee, LeftAnkle, LeftToe or
  LeftFoot, Spine, Neck, Head, LeftShoulder, LeftElbow, LeftWrist ...).
- ``iclone_cc``: iClone Character Creator ``CC_Base_*`` rigs (the CMU iClone conversions).

Skeleton presets (``skeleton_markerset``) put the torso target, driven by the neck joint, on the
robot's neck base (``NECK_BASE_FRAME``), and drive the ``waist`` target (the robot's waist joint,
on the trunk) by the lowest spine joint: matched so, the waist pitch follows the subject's trunk
flexion instead of resting on its limit (HOAP-2's waist only bends forward; see
docs/experiments/2026-12-17-skeleton-mapping-and-waist.md). A clip whose names match no preset
is mapped by its structure (``retarget.topology``).
"""

from __future__ import annotations

from dataclasses import replace

from retarget.exceptions import MissingMarkersError
from retarget.markers import MarkerTrajectory
from retarget.markerset import (
    NECK_BASE_FRAME,
    HipCentre,
    Landmark,
    MarkerMean,
    MarkerSet,
    make_target,
)

SIDES = (("left", "L"), ("right", "R"))


def _mean(*markers: str) -> MarkerMean:
    return MarkerMean(markers)


def build_markerset(name: str, description: str, landmarks: dict[str, list[Landmark]],
                    weights: dict[str, float] | None = None) -> MarkerSet:
    """A marker set of standard targets: ``landmarks`` maps each target to its landmarks (tried
    in order), ``weights`` some targets to their weight (default 1)."""
    weights = weights or {}
    return MarkerSet(name, description, tuple(
        make_target(target, options, weights.get(target, 1.0))
        for target, options in landmarks.items()))


def _pelvis_hips(asis: tuple[str, str], psis: tuple[str, str]) -> dict[str, HipCentre]:
    return {side: HipCentre(side, asis, psis) for side in ("left", "right", "mid")}


def vicon_pig() -> MarkerSet:
    hips = _pelvis_hips(("LASI", "RASI"), ("LPSI", "RPSI"))
    landmarks: dict[str, list[Landmark]] = {
        "pelvis": [_mean("PELO"), hips["mid"]],
        "torso": [_mean("C7", "CLAV", "T10", "STRN")],
        "head": [_mean("LFHD", "RFHD", "LBHD", "RBHD")],
    }
    for side, s in SIDES:
        landmarks |= {
            f"{side}_hip": [_mean(f"{s}FEP"), hips[side]],
            f"{side}_knee": [_mean(f"{s}FEO"), _mean(f"{s}KNE")],
            f"{side}_ankle": [_mean(f"{s}TIO"), _mean(f"{s}ANK")],
            f"{side}_toe": [_mean(f"{s}TOE")],
            f"{side}_heel": [_mean(f"{s}HEE")],
            f"{side}_shoulder": [_mean(f"{s}HUP"), _mean(f"{s}SHO")],
            f"{side}_elbow": [_mean(f"{s}HUO"), _mean(f"{s}ELB")],
            f"{side}_wrist": [_mean(f"{s}RAO"), _mean(f"{s}WRA", f"{s}WRB")],
        }
    return build_markerset("vicon_pig", "Vicon Plug-in Gait full body", landmarks)


def opensim_gait() -> MarkerSet:
    hips = _pelvis_hips(("LASI", "RASI"), ("LPSI", "RPSI"))
    landmarks: dict[str, list[Landmark]] = {
        "pelvis": [_mean("LHJC", "RHJC"), hips["mid"]],
        "torso": [_mean("C7", "CLAV", "T10", "STRN")],
        "head": [_mean("LFHD", "RFHD", "LBHD", "RBHD")],
    }
    for side, s in SIDES:
        landmarks |= {
            f"{side}_hip": [_mean(f"{s}HJC"), hips[side]],
            f"{side}_knee": [_mean(f"{s}KJC"), _mean(f"{s}LFC", f"{s}MFC")],
            f"{side}_ankle": [_mean(f"{s}AJC"), _mean(f"{s}LMAL", f"{s}MMAL")],
            f"{side}_toe": [_mean(f"{s}MT1", f"{s}MT2")],
            f"{side}_heel": [_mean(f"{s}CAL")],
        }
    return build_markerset("opensim_gait",
                           "OpenSim gait markers (walking2) with virtual joint centres", landmarks)


LIMB_LANDMARKS = ("hip", "knee", "ankle", "toe", "shoulder", "elbow", "wrist")
SKELETON_TRUNK = ("pelvis", "waist", "torso", "head")


def skeleton_markerset(name: str, description: str, joints: dict[str, list[Landmark]]
                       ) -> MarkerSet:
    """A marker set over a skeleton's joint positions: ``joints`` maps each standard target to
    its landmarks (tried in order); the torso landmark is the neck joint, so its robot point is
    the neck base (module docstring)."""
    markerset = build_markerset(name, description, joints)
    return replace(markerset, targets=tuple(
        replace(t, frame=NECK_BASE_FRAME) if t.name == "torso" else t
        for t in markerset.targets))


def _named_skeleton(name: str, description: str, trunk: dict[str, list[str]],
                    limb: dict[str, list[str]], side_name: dict[str, str]) -> MarkerSet:
    """``skeleton_markerset`` from name patterns: ``trunk`` maps pelvis/waist/torso/head to joint
    names tried in order; ``limb`` maps each of ``LIMB_LANDMARKS`` to patterns with ``{s}`` for
    the side's spelling in ``side_name``. A pelvis entry of two names is their mean."""
    joints: dict[str, list[Landmark]] = {
        "pelvis": [_mean(*n.split("+")) for n in trunk["pelvis"]],
        **{target: [_mean(n) for n in trunk[target]] for target in SKELETON_TRUNK[1:]},
        **{f"{side}_{landmark}": [_mean(p.format(s=side_name[side])) for p in limb[landmark]]
           for side in ("left", "right") for landmark in LIMB_LANDMARKS},
    }
    return skeleton_markerset(name, description, joints)


def cmu_bvh() -> MarkerSet:
    return _named_skeleton(
        "cmu_bvh", "segment-named skeleton: CMU BVH conversions, Mixamo (Hips, LeftUpLeg, "
        "LeftLeg, ...)",
        {"pelvis": ["LeftUpLeg+RightUpLeg", "Hips"], "waist": ["LowerBack", "Spine"],
         "torso": ["Neck"], "head": ["Head"]},
        {"hip": ["{s}UpLeg"], "knee": ["{s}Leg"], "ankle": ["{s}Foot"], "toe": ["{s}ToeBase"],
         "shoulder": ["{s}Arm"], "elbow": ["{s}ForeArm"], "wrist": ["{s}Hand"]},
        {"left": "Left", "right": "Right"})


def joint_named() -> MarkerSet:
    return _named_skeleton(
        "joint_named", "joint-named skeleton (Hips, LeftHip, LeftKnee, LeftAnkle, ...)",
        {"pelvis": ["LeftHip+RightHip", "Hips"], "waist": ["Spine"], "torso": ["Neck"],
         "head": ["Head"]},
        {"hip": ["{s}Hip"], "knee": ["{s}Knee"], "ankle": ["{s}Ankle"],
         "toe": ["{s}Toe", "{s}Foot"], "shoulder": ["{s}Shoulder"], "elbow": ["{s}Elbow"],
         "wrist": ["{s}Wrist"]},
        {"left": "Left", "right": "Right"})


def iclone_cc() -> MarkerSet:
    base = "CC_Base_"
    return _named_skeleton(
        "iclone_cc", "iClone Character Creator CC_Base_* skeleton",
        {"pelvis": [f"{base}L_Thigh+{base}R_Thigh"], "waist": [f"{base}Waist"],
         "torso": [f"{base}NeckTwist01"], "head": [f"{base}Head"]},
        {"hip": [base + "{s}_Thigh"], "knee": [base + "{s}_Calf"], "ankle": [base + "{s}_Foot"],
         "toe": [base + "{s}_ToeBase"], "shoulder": [base + "{s}_Upperarm"],
         "elbow": [base + "{s}_Forearm"], "wrist": [base + "{s}_Hand"]},
        dict(SIDES))


PRESETS = {"vicon_pig": vicon_pig, "opensim_gait": opensim_gait, "cmu_bvh": cmu_bvh,
           "joint_named": joint_named, "iclone_cc": iclone_cc}


def preset(name: str) -> MarkerSet:
    """The preset called ``name``."""
    if name not in PRESETS:
        raise MissingMarkersError(f"unknown marker-set preset '{name}'; presets are "
                                  f"{', '.join(PRESETS)}")
    return PRESETS[name]()


LEG_LANDMARKS = ("hip", "knee", "ankle", "toe", "heel")


def detect_markerset(traj: MarkerTrajectory) -> MarkerSet:
    """The preset whose targets the clip's names cover best (ties: the first listed), among
    those that cover the pelvis and a leg target on each side (a preset that would track only
    the trunk is no match). Raises ``MissingMarkersError`` listing the presets when none does."""
    scored = []
    for name, builder in PRESETS.items():
        markerset = builder()
        covered = {t.name for t in markerset.targets if t.landmark_for(traj.names) is not None}
        legs = all(any(f"{side}_{leg}" in covered for leg in LEG_LANDMARKS)
                   for side in ("left", "right"))
        if legs and "pelvis" in covered:
            scored.append((markerset.coverage(traj.names), name))
    if not scored:
        more = f" ... ({len(traj.names)} in all)" if len(traj.names) > 8 else ""
        raise MissingMarkersError(f"{traj.source}: no marker-set preset matches its markers "
                                  f"({', '.join(traj.names[:8])}{more}): none finds its pelvis "
                                  "and a leg on each side; presets are "
                                  f"{', '.join(PRESETS)}; give a TOML marker-set file with "
                                  "markerset (--markerset)")
    return preset(max(scored, key=lambda s: s[0])[1])
