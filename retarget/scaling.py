"""Human landmarks -> robot-scale target positions, segment by segment.

The thesis scales the robot up to the human's dimensions and solves IK there (§5.1); joint
angles do not change with scale, so they transfer to the real robot. We do the equivalent the
other way round: each human segment (parent landmark -> child landmark) keeps its direction
in every frame but takes the robot's length,

    target[child] = target[parent] + robot_length * unit(human[child] - human[parent]),

so a robot with the right joint angles reaches every target exactly, as the scaled-up robot
would reach the human markers. Per-segment scaling keeps limb directions (hence joint angles)
even where human proportions differ from the robot's, which one global factor would not.

The root (pelvis) moves by the leg-length ratio s = robot (thigh + shank) / human (thigh +
shank), measured about the floor point under the pelvis's first valid position, so strides and
pelvis height scale with the legs. Then one vertical shift puts the feet on the floor: the 5th
percentile over frames of the lowest foot target's height above its rest height is set to 0
(stance feet touch the floor, swing feet clear it). Robot lengths come from the robot
description's zero pose (hoap2_description/hoap2.urdf, soles at z = 0).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hoap2_description.fileio import load_archive, require, save_archive, software_versions
from retarget.exceptions import InvalidMarkerTrajectoryError, NoValidDataError
from retarget.markers import MarkerTrajectory
from retarget.markerset import MarkerSet

KIND = "RobotTargets"
URDF = Path(__file__).parents[1] / "hoap2_description" / "hoap2.urdf"
LEG_SEGMENTS = ("thigh", "shank")
FOOT_SEGMENTS = ("shank", "foot")  # ankles, toes, heels: the targets that touch the floor
STANCE_PERCENTILE = 5.0
FLOOR_PERCENTILE = 2.0


def robot_rest_points(frames: list[str], offsets: np.ndarray,
                      urdf: str | os.PathLike = URDF) -> np.ndarray:
    """(K, 3) world positions (m) of ``offsets`` (K, 3) in ``frames`` at HOAP-2's zero pose,
    trunk above the origin and soles at z = 0."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    unknown = [f for f in frames if not model.existFrame(f)]
    if unknown:
        raise NoValidDataError(f"{urdf}: no robot frame(s) {', '.join(sorted(set(unknown)))}")
    sole = data.oMf[model.getFrameId("left_foot")].translation[2]
    points = np.array([data.oMf[model.getFrameId(f)].act(np.asarray(o, float))
                       for f, o in zip(frames, offsets, strict=True)])
    points[:, 2] -= sole
    return points


@dataclass
class RobotTargets:
    """Per-frame robot-scale position targets for marker IK.

    names: (K,) target names. frames: (K,) robot frame of each target. offsets: (K, 3) m, the
    target point in its frame. weights: (K,) relative IK weights. positions: (T, K, 3) m,
    world, robot scale, z up, soles on z = 0; NaN where invalid. valid: (T, K) bool.
    human_scale: (K,) human length / robot length of the segment ending at each target (the
    root's: 1 / leg-length ratio): multiply a robot-scale residual by it for human-scale metres.
    parents: (K,) parent target name ("" for the root). segments: (K,) segment names.
    rest_positions: (K, 3) m, targets on the robot at its zero pose. rate: Hz.
    """

    names: tuple[str, ...]
    frames: tuple[str, ...]
    offsets: np.ndarray
    weights: np.ndarray
    positions: np.ndarray
    valid: np.ndarray
    human_scale: np.ndarray
    parents: tuple[str, ...]
    segments: tuple[str, ...]
    rest_positions: np.ndarray
    rate: float
    issues: list[str] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        count = len(self.names)
        shapes = {"frames": (len(self.frames),), "offsets": self.offsets.shape,
                  "weights": self.weights.shape, "human_scale": self.human_scale.shape,
                  "parents": (len(self.parents),), "segments": (len(self.segments),),
                  "rest_positions": self.rest_positions.shape}
        expected = {"offsets": (count, 3), "rest_positions": (count, 3)}
        for name, shape in shapes.items():
            if shape != expected.get(name, (count,)):
                raise InvalidMarkerTrajectoryError(
                    f"RobotTargets: {name} has shape {shape}, expected "
                    f"{expected.get(name, (count,))} for {count} targets")
        if self.positions.shape[1:] != (count, 3) or self.valid.shape != self.positions.shape[:2]:
            raise InvalidMarkerTrajectoryError(
                f"RobotTargets: positions {self.positions.shape} / valid {self.valid.shape}, "
                f"expected (T, {count}, 3) / (T, {count})")

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    def segment_scales(self) -> dict[str, float]:
        """Human / robot length per segment (median over the targets of that segment)."""
        return {s: float(np.median([h for h, g in zip(self.human_scale, self.segments,
                                                       strict=True) if g == s]))
                for s in dict.fromkeys(self.segments)}

    @classmethod
    def from_markers(cls, traj: MarkerTrajectory, markerset: MarkerSet,
                     urdf: str | os.PathLike = URDF) -> RobotTargets:
        """Evaluate ``markerset`` on ``traj`` and rebuild it at robot scale (module rules)."""
        resolved, issues = markerset.resolve(traj)
        targets = [t for t, _ in resolved]
        names = tuple(t.name for t in targets)
        human = np.empty((traj.n_frames, len(targets), 3))
        seen = np.empty((traj.n_frames, len(targets)), dtype=bool)
        for k, (_, landmark) in enumerate(resolved):
            human[:, k], seen[:, k] = landmark.evaluate(traj)
        if not seen[:, 0].any():
            raise NoValidDataError(f"{traj.source}: the pelvis landmark of marker set "
                                   f"'{markerset.name}' is never valid")
        offsets = np.array([t.offset for t in targets], dtype=float)
        rest = robot_rest_points([t.frame for t in targets], offsets, urdf)
        parent = [names.index(t.parent) if t.parent else -1 for t in targets]

        robot_length = np.ones(len(targets))
        human_length = np.ones(len(targets))
        for k, p in enumerate(parent):
            if p < 0:
                continue
            robot_length[k] = np.linalg.norm(rest[k] - rest[p])
            both = seen[:, k] & seen[:, p]
            human_length[k] = (np.median(np.linalg.norm(human[both, k] - human[both, p],
                                                        axis=1)) if both.any() else np.nan)
        segments = [t.segment for t in targets]
        legs = [k for k, s in enumerate(segments) if s in LEG_SEGMENTS
                and np.isfinite(human_length[k])]
        ratios = robot_length / human_length
        leg_ratio = (robot_length[legs].sum() / human_length[legs].sum() if legs
                     else float(np.nanmedian(ratios[1:])) if len(targets) > 1 else 1.0)

        feet = [k for k, s in enumerate(segments) if s in FOOT_SEGMENTS]
        floor_source = human[:, feet, 2][seen[:, feet]] if feet else human[seen][:, 2]
        floor = float(np.percentile(floor_source, FLOOR_PERCENTILE))
        first = int(np.flatnonzero(seen[:, 0])[0])
        anchor = np.array([human[first, 0, 0], human[first, 0, 1], floor])

        positions = np.full_like(human, np.nan)
        valid = seen.copy()
        positions[:, 0] = leg_ratio * (human[:, 0] - anchor)
        for k in range(1, len(targets)):
            p = parent[k]
            valid[:, k] &= valid[:, p]
            direction = human[:, k] - human[:, p]
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            positions[:, k] = positions[:, p] + robot_length[k] * direction
        positions[~valid] = np.nan

        shift = 0.0
        if feet and valid[:, feet].any():
            clearance = np.where(valid[:, feet], positions[:, feet, 2] - rest[feet, 2], np.inf)
            lowest = clearance.min(axis=1)
            shift = -float(np.percentile(lowest[np.isfinite(lowest)], STANCE_PERCENTILE))
            positions[:, :, 2] += shift
        human_scale = np.where(np.array(parent) < 0, 1.0 / leg_ratio, human_length /
                               robot_length)
        for k in np.flatnonzero(~np.isfinite(human_scale)):
            issues.append(f"target {names[k]}: never valid together with its parent")
        return cls(names, tuple(t.frame for t in targets), offsets,
                   np.array([t.weight for t in targets]), positions, valid, human_scale,
                   tuple(targets[p].name if p >= 0 else "" for p in parent), tuple(segments),
                   rest, traj.rate, list(traj.issues) + issues,
                   {"source": traj.source, "markerset": markerset.name,
                    "leg_ratio": leg_ratio, "human_floor_z": floor, "ground_shift": shift,
                    "human_lengths": dict(zip(names, human_length.tolist(), strict=True)),
                    "landmarks": {t.name: repr(lm) for t, lm in resolved}})

    def save(self, path: str | os.PathLike) -> Path:
        """Write the archive (``.npz``) atomically."""
        arrays = {"names": np.array(self.names), "frames": np.array(self.frames),
                  "offsets": self.offsets, "weights": self.weights,
                  "positions": self.positions, "valid": self.valid,
                  "human_scale": self.human_scale, "parents": np.array(self.parents),
                  "segments": np.array(self.segments), "rest_positions": self.rest_positions,
                  "rate": np.array(self.rate)}
        return save_archive(path, KIND, arrays, {"issues": self.issues,
                                                 "metadata": self.metadata,
                                                 "software": software_versions()})

    @classmethod
    def load(cls, path: str | os.PathLike) -> RobotTargets:
        arrays, meta = load_archive(path, KIND)
        fields = ("names", "frames", "offsets", "weights", "positions", "valid",
                  "human_scale", "parents", "segments", "rest_positions", "rate")
        require(arrays, path, *fields)
        text = {"names", "frames", "parents", "segments"}
        values = {f: tuple(str(v) for v in arrays[f]) if f in text else arrays[f]
                  for f in fields}
        values["rate"] = float(values["rate"])
        return cls(**values, issues=list(meta.get("issues", [])),
                   metadata=dict(meta.get("metadata", {})))
