"""Marker-set presets and their auto-detection from a clip's marker names.

- ``vicon_pig``: Vicon Plug-in Gait full body (39 markers); uses the Plug-in Gait model's
  joint centres (bone outputs ``LFEP`` = hip, ``LFEO`` = knee, ``LTIO`` = ankle, ``LHUP`` =
  shoulder, ``LHUO`` = elbow, ``LRAO`` = wrist, ``PELO`` = mid-hips) when the file has them,
  else marker-based estimates (hip from the pelvis markers, lateral knee/ankle/elbow markers).
- ``opensim_gait``: the OpenSim gait set of walking2 (thigh/shank clusters, epicondyles,
  malleoli, metatarsals, calcaneus, virtual joint centres ``LHJC/LKJC/LAJC``); no arm markers.
- ``cmu_bvh``: the skeleton naming of the CMU BVH conversions (Hips, LeftUpLeg, LeftLeg,
  LeftFoot, LeftToeBase, Spine, Neck, Head, LeftArm, LeftForeArm, LeftHand ...).
- ``iclone_cc``: iClone Character Creator ``CC_Base_*`` rigs (the CMU iClone conversions).
"""

from __future__ import annotations

from retarget.exceptions import MissingMarkersError
from retarget.markers import MarkerTrajectory
from retarget.markerset import HipCentre, Landmark, MarkerMean, MarkerSet, make_target

SIDES = (("left", "L"), ("right", "R"))


def _mean(*markers: str) -> MarkerMean:
    return MarkerMean(markers)


def _build(name: str, description: str, landmarks: dict[str, list[Landmark]],
           weights: dict[str, float] | None = None) -> MarkerSet:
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
    return _build("vicon_pig", "Vicon Plug-in Gait full body", landmarks)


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
    return _build("opensim_gait", "OpenSim gait markers (walking2) with virtual joint centres",
                  landmarks)


LIMB_LANDMARKS = ("hip", "knee", "ankle", "toe", "shoulder", "elbow", "wrist")


def _skeleton_limbs(joint_of: dict[str, str], side_name: dict[str, str]
                    ) -> dict[str, list[Landmark]]:
    """Per side, each of ``LIMB_LANDMARKS`` at one skeleton joint: ``joint_of`` maps a landmark
    to a joint name pattern with ``{s}`` for the side's spelling in ``side_name``."""
    return {f"{side}_{landmark}": [_mean(joint_of[landmark].format(s=side_name[side]))]
            for side in ("left", "right") for landmark in LIMB_LANDMARKS}


def cmu_bvh() -> MarkerSet:
    landmarks: dict[str, list[Landmark]] = {
        "pelvis": [_mean("LeftUpLeg", "RightUpLeg"), _mean("Hips")],
        "torso": [_mean("Neck"), _mean("Spine1")],
        "head": [_mean("Head")],
        **_skeleton_limbs({"hip": "{s}UpLeg", "knee": "{s}Leg", "ankle": "{s}Foot",
                           "toe": "{s}ToeBase", "shoulder": "{s}Arm", "elbow": "{s}ForeArm",
                           "wrist": "{s}Hand"}, {"left": "Left", "right": "Right"}),
    }
    return _build("cmu_bvh", "CMU BVH conversions (Hips, LeftUpLeg, LeftLeg, ...)", landmarks)


def iclone_cc() -> MarkerSet:
    base = "CC_Base_"
    landmarks: dict[str, list[Landmark]] = {
        "pelvis": [_mean(f"{base}L_Thigh", f"{base}R_Thigh")],
        "torso": [_mean(f"{base}NeckTwist01")],
        "head": [_mean(f"{base}Head")],
        **_skeleton_limbs({"hip": base + "{s}_Thigh", "knee": base + "{s}_Calf",
                           "ankle": base + "{s}_Foot", "toe": base + "{s}_ToeBase",
                           "shoulder": base + "{s}_Upperarm", "elbow": base + "{s}_Forearm",
                           "wrist": base + "{s}_Hand"}, dict(SIDES)),
    }
    return _build("iclone_cc", "iClone Character Creator CC_Base_* skeleton", landmarks)


PRESETS = {"vicon_pig": vicon_pig, "opensim_gait": opensim_gait, "cmu_bvh": cmu_bvh,
           "iclone_cc": iclone_cc}


def preset(name: str) -> MarkerSet:
    """The preset called ``name``."""
    if name not in PRESETS:
        raise MissingMarkersError(f"unknown marker-set preset '{name}'; presets are "
                                  f"{', '.join(PRESETS)}")
    return PRESETS[name]()


def detect_markerset(traj: MarkerTrajectory) -> MarkerSet:
    """The preset whose targets the clip's names cover best (ties: the first listed)."""
    scored = [(builder().coverage(traj.names), name) for name, builder in PRESETS.items()]
    best, name = max(scored, key=lambda s: s[0])
    if best == 0.0:
        more = f" ... ({len(traj.names)} in all)" if len(traj.names) > 8 else ""
        raise MissingMarkersError(f"{traj.source}: no marker-set preset matches its markers "
                                  f"({', '.join(traj.names[:8])}{more}): none finds its pelvis "
                                  f"landmark; presets are {', '.join(PRESETS)}; give a TOML "
                                  "marker-set file with markerset (--markerset)")
    return preset(name)
