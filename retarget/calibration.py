"""Fit the robot-side height of foot targets to the subject's own foot, from its stance phases.

A marker set places toe and heel targets at fixed heights on the robot's sole. The human
markers they follow sit wherever the subject's shoes and the lab put them: seen from the
ankle, the toe marker of a flat foot may point 7° below horizontal in one lab and 23° in
another, while a point on the robot's sole 46 mm ahead of and 40 mm below the ankle points 41°
down. Segment scaling keeps the human directions, so with such a mismatch a flat robot foot
can never reach its targets: the IK either tilts the stance foot or leaves errors of several
centimetres (human scale).

``calibrate_feet`` measures, over the frames where the foot is in stance (see ``stance``), the
median elevation of each foot target seen from its parent (the ankle), and moves the target's
robot point up or down in the sole frame (keeping its horizontal place) so that a flat robot
foot sees the same elevation. It is the robot counterpart of placing model markers from a
static trial in OpenSim's scaling step.

``register_floor`` then moves the targets vertically so that, in stance, the foot targets sit at
the heights they have when the robot's foot is flat on the floor (median over the stance
frames of both feet). Grounding on the lowest samples of the clip instead leaves the stance
feet about a centimetre (robot scale) above the floor, because a rolling foot dips its toe and
heel markers below their flat-foot heights at push-off and heel strike; locking the stance foot
flat on the floor then pulls every leg target down by that much.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hoap2_description.poses import SOLE_FRAMES
from retarget.markers import MarkerTrajectory
from retarget.markerset import MarkerSet
from retarget.scaling import RobotTargets, robot_rest_points
from retarget.stance import StanceThresholds, detect_stance

MIN_STANCE_FRAMES = 5  # fewer stance frames than this: leave the foot as the marker set has it


def calibrate_feet(traj: MarkerTrajectory, markerset: MarkerSet,
                   thresholds: StanceThresholds | None = None
                   ) -> tuple[MarkerSet, dict[str, dict]]:
    """``markerset`` with the sole-frame height of every foot target fitted to ``traj``.

    Returns the new marker set and, per adjusted target, the elevation measured (degrees below
    horizontal, from its parent) and the offsets before and after (m, robot scale).
    """
    thresholds = thresholds or StanceThresholds()
    targets = RobotTargets.from_markers(traj, markerset)
    names = targets.names
    offsets: dict[str, np.ndarray] = {}
    report: dict[str, dict] = {}
    for sole in SOLE_FRAMES.values():
        points = [k for k, frame in enumerate(targets.frames)
                  if frame == sole and targets.parents[k] in names]
        if not points:
            continue
        parents = [names.index(targets.parents[k]) for k in points]
        chain = sorted(set(points) | set(parents))
        stance = detect_stance(targets.positions[:, chain], targets.valid[:, chain],
                               targets.rate, thresholds)
        sole_rest = _sole_rest_position(targets, sole)
        for k, p in zip(points, parents, strict=True):
            seen = stance & targets.valid[:, k] & targets.valid[:, p]
            if seen.sum() < MIN_STANCE_FRAMES:
                continue
            vector = targets.positions[seen, k] - targets.positions[seen, p]
            elevation = float(np.median(np.arctan2(-vector[:, 2],
                                                   np.linalg.norm(vector[:, :2], axis=1))))
            parent_in_sole = targets.rest_positions[p] - sole_rest
            offset = targets.offsets[k].copy()
            reach = np.linalg.norm(offset[:2] - parent_in_sole[:2])
            offset[2] = max(0.0, parent_in_sole[2] - reach * np.tan(elevation))
            offsets[names[k]] = offset
            report[names[k]] = {"elevation_deg": np.degrees(elevation),
                                "offset_before": targets.offsets[k].tolist(),
                                "offset_after": offset.tolist(),
                                "stance_frames": int(seen.sum())}
    calibrated = tuple(replace(t, offset=tuple(float(v) for v in offsets[t.name]))
                       if t.name in offsets else t for t in markerset.targets)
    return MarkerSet(markerset.name, markerset.description, calibrated), report


def register_floor(targets: RobotTargets, thresholds: StanceThresholds | None = None
                   ) -> tuple[RobotTargets, float]:
    """``targets`` shifted vertically so that stance feet stand on z = 0; and the shift, m."""
    thresholds = thresholds or StanceThresholds()
    names = targets.names
    clearances = []
    for sole in SOLE_FRAMES.values():
        points = [k for k, frame in enumerate(targets.frames)
                  if frame == sole and targets.parents[k] in names]
        chain = sorted(set(points) | {names.index(targets.parents[k]) for k in points})
        if not chain:
            continue
        stance = detect_stance(targets.positions[:, chain], targets.valid[:, chain],
                               targets.rate, thresholds)
        heights = targets.positions[stance][:, chain, 2] - targets.rest_positions[chain, 2]
        clearances.append(heights[targets.valid[stance][:, chain]])
    seen = np.concatenate(clearances) if clearances else np.empty(0)
    if seen.size < MIN_STANCE_FRAMES:
        return targets, 0.0
    shift = float(np.median(seen))
    positions = targets.positions.copy()
    positions[..., 2] -= shift
    metadata = dict(targets.metadata, stance_floor_shift=-shift)
    return replace(targets, positions=positions, metadata=metadata), -shift


def _sole_rest_position(targets: RobotTargets, sole: str) -> np.ndarray:
    """(3,) the sole frame's position at the robot's zero pose (its rotation is the identity
    there: legs straight, soles level), in the frame of ``rest_positions``."""
    return robot_rest_points([sole], np.zeros((1, 3)))[0]


def calibrate_waist(traj: MarkerTrajectory, markerset: MarkerSet) -> tuple[MarkerSet, dict]:
    """``markerset`` with the robot point of its ``waist`` target fitted to the subject's pelvis.

    The hip targets lie on the hip axis and leave the pelvis's pitch to the waist target (the
    subject's lowest spine joint). Its robot point, on the trunk at the waist joint's height, is
    turned fore or aft to the median direction of that joint from the subject's hip centre in
    the pelvis's sagittal plane (forward = left-hip-to-right-hip × up), so that the robot's
    pelvis is upright where the subject's is at its median tilt. Returns the new marker set and
    the tilt (deg) and offset (m, trunk frame); unchanged without the targets or their markers.
    """
    needed = ("pelvis", "waist", "left_hip", "right_hip")
    found = {t.name: t.landmark_for(traj.names) for t in markerset.targets if t.name in needed}
    if any(found.get(n) is None for n in needed):
        return markerset, {}
    points = {n: landmark.evaluate(traj) for n, landmark in found.items()}
    seen = np.logical_and.reduce([valid for _, valid in points.values()])
    if seen.sum() < MIN_STANCE_FRAMES:
        return markerset, {}
    p = {n: position[seen] for n, (position, _) in points.items()}
    forward = np.cross(p["left_hip"] - p["right_hip"], [0.0, 0.0, 1.0])
    lumbar = p["waist"] - p["pelvis"]
    tilt = float(np.median(np.arctan2(np.einsum("ij,ij->i", lumbar, forward)
                                      / np.linalg.norm(forward, axis=1), lumbar[:, 2])))
    waist = next(t for t in markerset.targets if t.name == "waist")
    offset = (float(waist.offset[2] * np.tan(tilt)), waist.offset[1], waist.offset[2])
    fitted = tuple(replace(t, offset=offset) if t.name == "waist" else t
                   for t in markerset.targets)
    report = {"pelvis_tilt_deg": np.degrees(tilt), "offset_before": list(waist.offset),
              "offset_after": list(offset)}
    return MarkerSet(markerset.name, markerset.description, fitted), report
