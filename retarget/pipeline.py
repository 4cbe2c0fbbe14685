"""``retarget_file``: a motion file in, a HOAP-2 ``JointTrajectory`` and its quality report out.

Read (``reader``) → marker set (preset, TOML file, or detected) → robot-scale targets
(``scaling``) → marker IK (``ik``) → quality report (``quality``) → the plausibility gate
(``quality.plausibility``: an implausible result raises ``ImplausibleRetargetError`` unless
``accept_implausible``). The trajectory's metadata
records the source, the marker set, every IK option, the scaling figures, the quality report
and the software versions, so a result can be traced back and reproduced.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hoap2_description.fileio import software_versions
from hoap2_description.joints import LEG_JOINTS
from hoap2_description.poses import home_pose
from hoap2_description.trajectory import JointTrajectory
from retarget.calibration import calibrate_feet as calibrate_feet_of
from retarget.calibration import calibrate_waist, register_floor
from retarget.conventions import PLAUSIBLE_HEIGHT, body_extent
from retarget.exceptions import (
    ImplausibleRetargetError,
    MissingMarkersError,
    NoValidDataError,
    UnitsError,
)
from retarget.ik import IKOptions, MarkerIK
from retarget.markers import MarkerTrajectory
from retarget.markerset import (
    TOPOLOGY,
    MarkerSet,
    MarkerSetOverride,
    load_markerset,
    with_torso_landmark,
)
from retarget.presets import PRESETS, detect_markerset, preset
from retarget.quality import OVERRIDE, QualityReport, assess
from retarget.reader import read_motion
from retarget.scaling import RobotTargets
from retarget.stance import StanceThresholds


def _check_body_size(traj: MarkerTrajectory) -> None:
    """A clip whose subject is not human-sized has wrong units (given or declared)."""
    extent = body_extent(traj.positions)
    low, high = PLAUSIBLE_HEIGHT
    if extent > 0 and not low <= extent <= high:
        raise UnitsError(f"{traj.source}: with units {traj.units_applied} the subject is "
                         f"{extent:.3g} m tall, expected {low:g}-{high:g} m; check --units")


def _seen_span(targets: RobotTargets) -> tuple[int, int]:
    """[start, stop) from the first to the last frame with any valid target; ``NoValidDataError``
    when there is none."""
    seen = np.flatnonzero(targets.valid.any(axis=1))
    if len(seen) == 0:
        raise NoValidDataError(f"{targets.metadata.get('source', '')}: no frame has a valid "
                               "target")
    return int(seen[0]), int(seen[-1]) + 1


MarkerSetChoice = str | os.PathLike | MarkerSet | MarkerSetOverride | None


def choose_markerset(traj: MarkerTrajectory, markerset: MarkerSetChoice
                     ) -> tuple[MarkerSet, str]:
    """The ``MarkerSet`` for ``traj`` and how it was chosen: given; a preset name; a TOML file
    (whole, or a ``base`` with changes); ``"topology"``, the mapping by structure; or
    (``None``) the preset that fits the names, else, for a clip with a hierarchy (BVH), the
    mapping by structure (a marker set of joint centres is mapped so only when asked: surface
    markers have no joint structure)."""
    if isinstance(markerset, MarkerSet):
        return markerset, "given"
    if markerset is None:
        try:
            return detect_markerset(traj), "preset matched by names"
        except MissingMarkersError as names_error:
            if "parents" not in traj.metadata:
                raise MissingMarkersError(f"{names_error}, or --markerset topology for joint "
                                          "centres") from None
            try:
                return _by_structure(traj)
            except MissingMarkersError as structure_error:
                raise MissingMarkersError(f"{names_error}; mapping by structure failed too: "
                                          f"{structure_error}") from None
    if str(markerset) == TOPOLOGY:
        return _by_structure(traj)
    if str(markerset) in PRESETS:
        return preset(str(markerset)), "preset given"
    if not isinstance(markerset, MarkerSetOverride):
        markerset = load_markerset(markerset, (*PRESETS, TOPOLOGY))
        if isinstance(markerset, MarkerSet):
            return markerset, "TOML file"
    base, how = choose_markerset(traj, markerset.base)
    return markerset.applied_to(base), f"TOML changes to {base.name} ({how})"


def _by_structure(traj: MarkerTrajectory) -> tuple[MarkerSet, str]:
    # SciPy's sparse graphs (0.3-0.4 s to import) serve only this mapping, not a preset's.
    from retarget.topology import map_skeleton

    mapping = map_skeleton(traj)
    return mapping.markerset(), f"mapped by structure ({mapping.tree})"


@dataclass
class Retargeting:
    """Everything one run produced. trajectory: the result (human-scale residuals); report:
    its quality; targets: the robot-scale targets solved for; robot_points: (T, K, 3) m,
    where the robot's target points ended up (for viewing)."""

    trajectory: JointTrajectory
    report: QualityReport
    targets: RobotTargets
    robot_points: np.ndarray


def solve_targets(targets: RobotTargets, options: IKOptions | None = None,
                  source: str = "") -> Retargeting:
    """Marker IK on robot-scale ``targets``; the trajectory carries human-scale residuals."""
    options = options or IKOptions()
    ik = MarkerIK(targets.frames, targets.offsets, targets.weights, options,
                  error_scale=targets.human_scale)
    started = time.perf_counter()
    solution = ik.solve(targets.positions, targets.valid, targets.rate, home_pose())
    seconds = time.perf_counter() - started
    residuals_human = solution.residuals * targets.human_scale
    legs = np.array([bool(ik.joints_above(k) & set(LEG_JOINTS)) for k in range(len(ik.frames))])
    report = assess(solution, residuals_human, ik.lower_body, targets.names, targets.rate,
                    source or targets.metadata.get("source", ""), targets.issues, legs)
    metadata = {
        "kind": "retargeted mocap",
        "source": report.source,
        "ik_options": options.to_dict(),
        "free_joints": list(solution.free_joints),
        "targets": {"names": list(targets.names), "frames": list(targets.frames),
                    "weights": targets.weights.tolist(),
                    "human_scale": targets.human_scale.tolist(),
                    "segment_scales": targets.segment_scales()},
        "scaling": targets.metadata,
        "stance": solution.stance.tolist(),
        "solve_seconds": seconds,
        "frames_per_second": len(solution.q) / seconds if seconds > 0 else None,
        "quality": report.to_dict(),
        "software": software_versions(),
    }
    trajectory = JointTrajectory(solution.joint_names, targets.rate, solution.q,
                                 solution.base_pose, targets.names, residuals_human, metadata)
    return Retargeting(trajectory, report, targets, solution.robot_points)


def retarget_file(path: str | os.PathLike, markerset: MarkerSetChoice = None,
                  units: str | None = None, up: str | None = None, start: float | None = None,
                  end: float | None = None, rate: float | None = None, *,
                  calibrate_feet: bool = True, accept_implausible: bool = False,
                  torso_landmark: str = "neck_base",
                  **ik_options) -> tuple[JointTrajectory, QualityReport]:
    """Retarget one C3D, TRC or BVH file to HOAP-2: (trajectory, quality report).

    See ``retarget_motion`` for the arguments; it also returns the targets, for viewing.
    """
    run = retarget_motion(path, markerset, units, up, start, end, rate,
                          calibrate_feet=calibrate_feet, accept_implausible=accept_implausible,
                          torso_landmark=torso_landmark, **ik_options)
    return run.trajectory, run.report


def retarget_motion(path: str | os.PathLike,
                    markerset: MarkerSetChoice = None,
                    units: str | None = None, up: str | None = None, start: float | None = None,
                    end: float | None = None, rate: float | None = None, *,
                    calibrate_feet: bool = True, accept_implausible: bool = False,
                    torso_landmark: str = "neck_base", **ik_options) -> Retargeting:
    """Retarget one C3D, TRC or BVH file to HOAP-2.

    markerset: a preset name (``retarget.presets.PRESETS``), ``"topology"`` (mapped by the
    skeleton's structure), a TOML marker-set file, a ``MarkerSet``, or None to pick the preset
    that fits the file's markers, else the mapping by structure (``choose_markerset``).
    units, up, start, end, rate: as ``read_motion``. calibrate_feet: fit the foot targets'
    heights and the floor height to the subject's stance phases first (``calibration``).
    accept_implausible: return a result the plausibility gate refuses (its verdict stays in the
    report and in the trajectory's metadata) instead of raising ``ImplausibleRetargetError``.
    torso_landmark: a skeleton's trunk mapping, ``"neck_base"`` or ``"chest"``
    (``retarget.markerset.TORSO_LANDMARKS``).
    ik_options: fields of ``IKOptions``.
    Raises a ``RetargetError`` subclass (message names the file and the problem) on bad input.
    """
    options = IKOptions.from_kwargs(**ik_options)
    traj = read_motion(path, units=units, up=up, start=start, end=end, rate=rate)
    _check_body_size(traj)
    chosen, how = choose_markerset(traj, markerset)
    chosen = with_torso_landmark(chosen, torso_landmark)
    mapping = chosen.mapping(traj)
    traj.issues.append(f"mapping: marker set {chosen.name}, {how}: " + "; ".join(
        f"{target} = {'+'.join(markers)}" for target, markers in mapping.items()))
    targets, foot_calibration = build_targets(traj, chosen, calibrate_feet,
                                              options.stance_thresholds)
    # A capture volume entered late or left early leaves nothing to retarget at the ends.
    seen = _seen_span(targets)
    if seen != (0, traj.n_frames):
        traj = traj.frames(*seen)
        traj.issues.append(f"frames {seen[0]}-{seen[1] - 1} of {targets.n_frames} kept: no "
                           "target is seen before or after them")
        targets, foot_calibration = build_targets(traj, chosen, calibrate_feet,
                                                  options.stance_thresholds)
    run = solve_targets(targets, options, source=str(Path(path)))
    run.trajectory.metadata["reader"] = {
        "units_in_file": traj.units_in_file, "units_applied": traj.units_applied,
        "axes_in_file": traj.axes_in_file, "axes_applied": traj.axes_applied,
        "start": start, "end": end, "rate": rate, "markerset": chosen.name,
        "frames_kept": list(seen),
    }
    run.trajectory.metadata["mapping"] = {"markerset": chosen.name, "chosen": how,
                                          "torso_landmark": torso_landmark,
                                          "targets": mapping}
    run.trajectory.metadata["foot_calibration"] = foot_calibration
    return _gate(run, accept_implausible)


def _gate(run: Retargeting, accept_implausible: bool) -> Retargeting:
    """``run`` when its report's verdict is plausible or ``accept_implausible``; else raise."""
    verdict = run.report.verdict
    run.trajectory.metadata["accept_implausible"] = accept_implausible
    if verdict.plausible or accept_implausible:
        return run
    raise ImplausibleRetargetError(
        f"{run.report.source}: refused as implausible, nothing written: "
        f"{'; '.join(verdict.reasons)}. To keep it anyway pass {OVERRIDE}", run.report)


def build_targets(traj: MarkerTrajectory, markerset: MarkerSet, calibrate_feet: bool = True,
                  thresholds: StanceThresholds | None = None) -> tuple[RobotTargets, dict]:
    """Robot-scale targets of ``traj``: waist point fitted (``calibrate_waist``), foot heights
    fitted, segments scaled, floor registered (the feet and floor only with
    ``calibrate_feet``); and the calibrations' report (per foot target, and ``"waist"``)."""
    markerset, waist = calibrate_waist(traj, markerset)
    if not calibrate_feet:
        return RobotTargets.from_markers(traj, markerset), {"waist": waist}
    markerset, report = calibrate_feet_of(traj, markerset, thresholds)
    targets, _ = register_floor(RobotTargets.from_markers(traj, markerset), thresholds)
    return targets, {**report, "waist": waist}
