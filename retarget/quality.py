"""Quality report of a retargeting run: how well the robot followed, and what it could not do.

Marker errors are in human-scale millimetres, so that they compare with the usual gait-lab
figures (OpenSim's inverse-kinematics guidance: RMS under 2 cm and maximum under 4 cm on good
data). Foot sliding and floor penetration are at robot scale (they are the robot's own
behaviour). The report is a dataclass that prints as a table and converts to a JSON-ready dict,
which the pipeline stores in the trajectory's metadata.

``plausibility(report)`` is the gate every result passes: a ``Verdict`` that refuses a result no
robot should be given (no leg tracked, upside down, legs far from their targets, a leg joint
pinned at a limit). The thresholds are the named constants below.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from hoap2_description.configuration import LOWER_LIMITS, UPPER_LIMITS, VELOCITY_LIMITS
from hoap2_description.fileio import software_versions, software_versions_line
from hoap2_description.joints import JOINT_NAMES, LEG_JOINTS
from hoap2_description.poses import SIDES
from hoap2_description.support import runs
from retarget.ik import IKSolution

GOOD_RMS_MM = 20.0  # OpenSim IK guidance for good data, human scale
GOOD_MAX_MM = 40.0
LIMIT_CONTACT_TOLERANCE = np.radians(0.5)  # a joint this close to a limit is "on" it
SPEED_CONTACT_SHARE = 0.99  # a joint moving at 99 % of its speed limit is "on" it
KNEES = {"left": "left_knee", "right": "right_knee"}
PELVIS_TARGET = "pelvis"
ANKLE_TARGETS = ("left_ankle", "right_ankle")

# The gate. Good files give a lower-body RMS of 14-30 mm; an upside-down solve gave 443 mm.
MAX_PLAUSIBLE_LOWER_BODY_RMS_MM = 60.0
MAX_PLAUSIBLE_LEG_LIMIT_SHARE = 0.5  # share of the clip a leg joint may sit on a limit
MIN_PLAUSIBLE_PELVIS_OVER_ANKLES_M = 0.0  # the pelvis must be above the higher ankle
OVERRIDE = "--accept-implausible (accept_implausible=True in Python)"


@dataclass
class MarkerError:
    """Error of one target over the frames where it was seen, mm at human scale."""

    name: str
    rms_mm: float
    max_mm: float
    seen: float  # share of frames with a valid target
    lower_body: bool  # on the pelvis or the legs
    leg: bool = False  # moved by a leg joint


@dataclass
class QualityReport:
    """Figures of one run (see the module docstring for units and scales).

    markers: per-target errors. overall_*/lower_body_*: over all samples of all (lower-body)
    targets. joint_limit_contacts: joint -> share of the frames (0-1) on a position limit;
    speed_limit_contacts: joint -> share of the frame-to-frame steps (0-1) at the speed limit
    (joints that never touch one are left out). pelvis_over_ankles_m: median over frames of the
    robot's pelvis target point height above its higher ankle target point, m robot scale (NaN
    without both). stance_sliding_mm_s: per foot, the largest
    horizontal speed of its sole while locked in stance (robot scale). floor_penetration_mm:
    deepest sole corner below the floor (robot scale). jerk_rms / jerk_max: third derivative of
    the moving joints, rad/s³. swing_knee_deg: per foot, the peak knee flexion of each complete
    swing phase, degrees. issues: lines from reading, mapping and solving that a user should see.
    software_versions: what made the run (``hoap2_description.fileio.software_versions``).
    verdict: ``plausibility`` of these figures (set by ``assess``).
    """

    source: str
    frames: int
    rate: float
    markers: list[MarkerError]
    overall_rms_mm: float
    overall_max_mm: float
    lower_body_rms_mm: float
    lower_body_max_mm: float
    joint_limit_contacts: dict[str, float]
    speed_limit_contacts: dict[str, float]
    pelvis_over_ankles_m: float
    stance_share: dict[str, float]
    stance_sliding_mm_s: dict[str, float]
    floor_penetration_mm: float
    jerk_rms: float
    jerk_max: float
    swing_knee_deg: dict[str, list[float]]
    mean_iterations: float
    held_frames: int
    issues: list[str] = field(default_factory=list)
    software_versions: dict[str, str] = field(default_factory=software_versions)
    verdict: Verdict | None = None

    @property
    def max_sliding_mm_s(self) -> float:
        return max(self.stance_sliding_mm_s.values(), default=0.0)

    @property
    def good_fit(self) -> bool:
        """True when the lower body meets OpenSim's good-data figures."""
        return self.lower_body_rms_mm < GOOD_RMS_MM and self.lower_body_max_mm < GOOD_MAX_MM

    def to_dict(self) -> dict:
        figures = asdict(self)
        figures["verdict"] = None if self.verdict is None else self.verdict.to_dict()
        return figures

    def table(self) -> str:
        """A printable report."""
        lines = [f"Retargeting quality: {self.source}",
                 f"  {self.frames} frames at {self.rate:g} Hz; mean QP steps per frame "
                 f"{self.mean_iterations:.2f}; frames held (no target) {self.held_frames}",
                 "",
                 f"  {'target':<16}{'RMS mm':>9}{'max mm':>9}{'seen':>7}  (human scale)"]
        for marker in self.markers:
            body = "" if marker.lower_body else "  upper body"
            lines.append(f"  {marker.name:<16}{marker.rms_mm:9.1f}{marker.max_mm:9.1f}"
                         f"{marker.seen:7.0%}{body}")
        verdict = "meets" if self.good_fit else "misses"
        lines += [
            f"  {'lower body':<16}{self.lower_body_rms_mm:9.1f}{self.lower_body_max_mm:9.1f}"
            f"         {verdict} RMS < {GOOD_RMS_MM:g} / max < {GOOD_MAX_MM:g} mm",
            f"  {'all targets':<16}{self.overall_rms_mm:9.1f}{self.overall_max_mm:9.1f}",
            "",
            "  stance share (L/R)          "
            + " / ".join(f"{v:.0%}" for v in self.stance_share.values()),
            "  stance-foot sliding, max    "
            + " / ".join(f"{v:.1f}" for v in self.stance_sliding_mm_s.values())
            + " mm/s (robot scale)",
            f"  floor penetration, max      {self.floor_penetration_mm:.2f} mm (robot scale)",
            f"  joint jerk RMS / max        {self.jerk_rms:.3g} / {self.jerk_max:.3g} rad/s³",
        ]
        for side, peaks in self.swing_knee_deg.items():
            shown = ", ".join(f"{p:.0f}" for p in peaks) or "no complete swing"
            lines.append(f"  {side} knee peak in swing     {shown} deg")
        for title, contacts in (("joint-limit contacts", self.joint_limit_contacts),
                                ("speed-limit contacts", self.speed_limit_contacts)):
            shown = ", ".join(f"{name} {share:.1%}" for name, share in contacts.items())
            lines.append(f"  {title:<28}{shown or 'none'}" + (" of the frames" if shown else ""))
        lines += [f"  ! {issue}" for issue in self.issues]
        if self.verdict is not None:
            lines.append(f"  verdict: {self.verdict.summary()}")
        lines.append(f"  {software_versions_line(self.software_versions)}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()


@dataclass(frozen=True)
class Verdict:
    """Whether a result is fit to be written. reasons: one line per rule broken (empty when
    plausible)."""

    reasons: tuple[str, ...] = ()

    @property
    def plausible(self) -> bool:
        return not self.reasons

    def summary(self) -> str:
        return "plausible" if self.plausible else "implausible: " + "; ".join(self.reasons)

    def to_dict(self) -> dict[str, Any]:
        return {"plausible": self.plausible, "reasons": list(self.reasons)}


def plausibility(report: QualityReport) -> Verdict:
    """The gate's rules on ``report`` (thresholds: the ``MAX_PLAUSIBLE_*``/``MIN_PLAUSIBLE_*``
    constants)."""
    reasons = []
    legs = [m for m in report.markers if m.leg]
    if not any(m.seen > 0 for m in legs):
        tracked = ", ".join(m.name for m in report.markers if m.seen > 0) or "none"
        reasons.append(f"no leg target was tracked (tracked: {tracked}); check --markerset")
    if report.pelvis_over_ankles_m < MIN_PLAUSIBLE_PELVIS_OVER_ANKLES_M:
        reasons.append(f"the pelvis is {-report.pelvis_over_ankles_m * 1e3:.0f} mm below the "
                       "ankles (robot scale, median); check --up")
    if report.lower_body_rms_mm > MAX_PLAUSIBLE_LOWER_BODY_RMS_MM:
        reasons.append(f"lower-body RMS {report.lower_body_rms_mm:.1f} mm, above "
                       f"{MAX_PLAUSIBLE_LOWER_BODY_RMS_MM:g} mm")
    pinned = {name: share for name, share in report.joint_limit_contacts.items()
              if name in LEG_JOINTS and share > MAX_PLAUSIBLE_LEG_LIMIT_SHARE}
    if pinned:
        reasons.append("leg joint(s) at a limit for more than "
                       f"{MAX_PLAUSIBLE_LEG_LIMIT_SHARE:.0%} of the clip: "
                       + ", ".join(f"{name} {share:.1%}" for name, share in pinned.items()))
    return Verdict(tuple(reasons))


def assess(solution: IKSolution, residuals_human: np.ndarray, lower_body: np.ndarray,
           target_names: tuple[str, ...], rate: float, source: str,
           issues: Sequence[str] = (), legs: np.ndarray | None = None) -> QualityReport:
    """Build the report of one run from the IK's ``solution`` of T frames with K targets.

    residuals_human: (T, K) target errors, m at human scale, NaN where missing (the solution's
    robot-scale residuals times each target's human scale).
    lower_body: (K,) bool, targets on the pelvis or the legs (``MarkerIK.lower_body``).
    target_names: (K,) names of the targets. rate: frames per second, Hz. source: the clip's
    name. issues: lines from reading and mapping; one is added when frames were held.
    legs: (K,) bool, targets moved by a leg joint (default: the lower-body targets but the
    pelvis). The report's ``verdict`` is ``plausibility`` of its figures.
    """
    q, stance, held = solution.q, solution.stance, solution.held
    moving = np.array([name in solution.free_joints for name in solution.joint_names])
    issues = list(issues)
    if held.any():
        issues.append(f"{int(held.sum())} frame(s) without any valid target: "
                      "the previous pose is held")
    if legs is None:
        legs = np.array([low and name != PELVIS_TARGET
                         for low, name in zip(lower_body, target_names, strict=True)])
    markers = [MarkerError(name, *_rms_max_mm(residuals_human[:, k]),
                           float(np.mean(np.isfinite(residuals_human[:, k]))), bool(lower_body[k]),
                           bool(legs[k]))
               for k, name in enumerate(target_names)]
    overall = _rms_max_mm(residuals_human)
    lower = _rms_max_mm(residuals_human[:, np.asarray(lower_body, dtype=bool)])
    jerk_rms, jerk_max = _jerk(q[:, moving], rate)
    report = QualityReport(
        source=source, frames=len(q), rate=float(rate), markers=markers,
        overall_rms_mm=overall[0], overall_max_mm=overall[1],
        lower_body_rms_mm=lower[0], lower_body_max_mm=lower[1],
        joint_limit_contacts=_limit_contacts(q, moving),
        speed_limit_contacts=_speed_contacts(q, moving, rate),
        pelvis_over_ankles_m=_pelvis_over_ankles(solution.robot_points, target_names),
        stance_share={side: float(np.mean(stance[:, s])) for s, side in enumerate(SIDES)},
        stance_sliding_mm_s={side: _sliding(solution.sole_positions[:, s], stance[:, s], rate)
                             for s, side in enumerate(SIDES)},
        floor_penetration_mm=float(max(0.0, -np.min(solution.corner_heights)) * 1e3),
        jerk_rms=jerk_rms, jerk_max=jerk_max,
        swing_knee_deg={side: _swing_peaks(q[:, JOINT_NAMES.index(KNEES[side])], stance[:, s])
                        for s, side in enumerate(SIDES)},
        mean_iterations=float(np.mean(solution.iterations[~held])) if (~held).any() else 0.0,
        held_frames=int(np.sum(held)),
        issues=issues,
    )
    report.verdict = plausibility(report)
    return report


def _rms_max_mm(residuals: np.ndarray) -> tuple[float, float]:
    seen = residuals[np.isfinite(residuals)]
    if seen.size == 0:
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(seen**2)) * 1e3), float(np.max(seen) * 1e3)


def _limit_contacts(q: np.ndarray, moving: np.ndarray) -> dict[str, float]:
    on_limit = ((q - LOWER_LIMITS < LIMIT_CONTACT_TOLERANCE)
                | (UPPER_LIMITS - q < LIMIT_CONTACT_TOLERANCE))
    return _shares(on_limit, moving)


def _speed_contacts(q: np.ndarray, moving: np.ndarray, rate: float) -> dict[str, float]:
    if len(q) < 2:
        return {}
    speed = np.abs(np.diff(q, axis=0)) * rate
    return _shares(speed >= SPEED_CONTACT_SHARE * VELOCITY_LIMITS, moving)


def _shares(touching: np.ndarray, moving: np.ndarray) -> dict[str, float]:
    """joint -> share of the rows of (N, 25) ``touching`` where it is True, for the moving joints
    that touch at all."""
    shares = touching.mean(axis=0)
    return {name: float(share) for name, share, m in zip(JOINT_NAMES, shares, moving, strict=True)
            if m and share > 0}


def _pelvis_over_ankles(robot_points: np.ndarray, target_names: Sequence[str]) -> float:
    """Median over frames of the pelvis point's height above the higher ankle point, m; NaN
    when the clip has no pelvis or no ankle target."""
    names = list(target_names)
    ankles = [names.index(n) for n in ANKLE_TARGETS if n in names]
    if PELVIS_TARGET not in names or not ankles:
        return float("nan")
    heights = robot_points[:, names.index(PELVIS_TARGET), 2]
    return float(np.median(heights - robot_points[:, ankles, 2].max(axis=1)))


def _sliding(sole: np.ndarray, stance: np.ndarray, rate: float) -> float:
    """Largest horizontal sole speed between two consecutive stance frames, mm/s."""
    both = stance[1:] & stance[:-1]
    if not both.any():
        return 0.0
    speed = np.linalg.norm(np.diff(sole[:, :2], axis=0), axis=1) * rate
    return float(np.max(speed[both]) * 1e3)


def _jerk(q: np.ndarray, rate: float) -> tuple[float, float]:
    if len(q) < 4 or q.shape[1] == 0:
        return 0.0, 0.0
    jerk = np.diff(q, n=3, axis=0) * rate**3
    return float(np.sqrt(np.mean(jerk**2))), float(np.max(np.abs(jerk)))


def _swing_peaks(knee: np.ndarray, stance: np.ndarray) -> list[float]:
    """Peak knee flexion (deg) of every swing phase that starts and ends in stance."""
    return [float(np.degrees(np.max(knee[start:stop])))
            for start, stop, in_stance in runs(stance)
            if not in_stance and start > 0 and stop < len(stance)]
