"""Marker sets: which human landmark drives which robot point.

A ``MarkerSet`` lists ``Target``s. Robot side: a robot frame, an offset in that frame (m, robot
scale), a weight, and a parent target (the chain used for scaling, see ``retarget.scaling``).
Human side: a ``Landmark`` expression with optional alternatives, the first whose markers the
clip has being used. Standard targets (``STANDARD_TARGETS``: joint centres, toe, heel, pelvis,
waist, torso, head) carry their robot side; a user TOML file (schema in retarget/README.md) names
them or defines its own, and may start from a preset or the structural mapping (``base``) and
change only some targets (``MarkerSetOverride``).
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from retarget.exceptions import MarkerSetError, MissingMarkersError
from retarget.markers import MarkerTrajectory


@dataclass(frozen=True)
class MarkerMean:
    """An affine combination of markers: sum(w_i p_i) with sum(w_i) = 1 (a plain mean by
    default). An affine combination of markers on one rigid segment is a fixed point on it."""

    markers: tuple[str, ...]
    weights: tuple[float, ...] = ()

    def needs(self) -> tuple[str, ...]:
        return self.markers

    def evaluate(self, traj: MarkerTrajectory) -> tuple[np.ndarray, np.ndarray]:
        """(T, 3) positions, m, and (T,) validity (all markers valid)."""
        weights = np.array(self.weights or [1.0] * len(self.markers)) / (
            sum(self.weights) if self.weights else len(self.markers))
        columns = [traj.index(m) for m in self.markers]
        points = np.einsum("k,tkc->tc", weights, traj.positions[:, columns])
        return points, traj.valid[:, columns].all(axis=1)


@dataclass(frozen=True)
class HipCentre:
    """Hip joint centre from the four pelvis markers (Bell et al. 1990 regression): from the
    mid-ASIS point, 19 % of the inter-ASIS width back, 36 % lateral, 30 % down, in the pelvis
    frame (y from right to left ASIS, x forward from mid-PSIS, z up). side: left | right | mid."""

    side: str
    asis: tuple[str, str]
    psis: tuple[str, str]
    RATIOS = (-0.19, 0.36, -0.30)

    def needs(self) -> tuple[str, ...]:
        return (*self.asis, *self.psis)

    def evaluate(self, traj: MarkerTrajectory) -> tuple[np.ndarray, np.ndarray]:
        lasi, rasi, lpsi, rpsi = (traj.marker(m) for m in self.needs())
        mid_asis = (lasi[0] + rasi[0]) / 2
        across = lasi[0] - rasi[0]
        width = np.linalg.norm(across, axis=1, keepdims=True)
        y = across / width
        back = mid_asis - (lpsi[0] + rpsi[0]) / 2
        z = np.cross(back, y)
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        x = np.cross(y, z)
        lateral = {"left": 1.0, "right": -1.0, "mid": 0.0}[self.side]
        a, b, c = self.RATIOS
        point = mid_asis + width * (a * x + lateral * b * y + c * z)
        return point, lasi[1] & rasi[1] & lpsi[1] & rpsi[1]


Landmark = MarkerMean | HipCentre


@dataclass(frozen=True)
class StandardTarget:
    """The robot side of a standard target. offset: (3,) m in ``frame``."""

    frame: str
    offset: tuple[float, float, float]
    parent: str | None
    segment: str


def _sided() -> dict[str, StandardTarget]:
    targets = {}
    for side in ("left", "right"):
        targets |= {
            f"{side}_hip": StandardTarget(f"{side}_thigh", (0, 0, 0), "pelvis", "hip"),
            f"{side}_knee": StandardTarget(f"{side}_shank", (0, 0, 0), f"{side}_hip", "thigh"),
            f"{side}_ankle": StandardTarget(f"{side}_foot_link", (0, 0, 0), f"{side}_knee",
                                            "shank"),
            # The sole is 0.094 m long, centred on the foot frame: the forefoot marker sits
            # over the metatarsal heads (~3/4 of the way forward), the heel marker at the back.
            f"{side}_toe": StandardTarget(f"{side}_foot", (0.035, 0, 0), f"{side}_ankle",
                                          "foot"),
            f"{side}_heel": StandardTarget(f"{side}_foot", (-0.047, 0, 0), f"{side}_ankle",
                                           "foot"),
            f"{side}_shoulder": StandardTarget(f"{side}_upper_arm", (0, 0, 0), "torso",
                                               "shoulder"),
            f"{side}_elbow": StandardTarget(f"{side}_forearm", (0, 0, 0), f"{side}_shoulder",
                                            "upper_arm"),
            f"{side}_wrist": StandardTarget(f"{side}_hand_link", (0, 0, 0), f"{side}_elbow",
                                            "forearm"),
        }
    return targets


WAIST_JOINT_IN_TRUNK = (0.034, 0.0, 0.055)
"""m: the origin of HOAP-2's waist_pitch joint in the trunk frame (hoap2.urdf)."""
NECK_BASE_FRAME = "head_base"
"""The robot frame at the base of the neck, on the torso link, level with the shoulders' top:
where a skeleton's neck joint sits (the skeleton presets' torso target)."""

STANDARD_TARGETS: dict[str, StandardTarget] = {
    "pelvis": StandardTarget("trunk", (0, 0, 0), None, "pelvis"),
    # A skeleton's lowest spine joint is the human counterpart of the robot's waist joint; on the
    # trunk link, it fixes the pelvis's pitch, which the hip targets (on the hip axis) leave free.
    "waist": StandardTarget("trunk", WAIST_JOINT_IN_TRUNK, "pelvis", "lumbar"),
    "torso": StandardTarget("imu", (0, 0, 0), "pelvis", "trunk"),
    "head": StandardTarget("head", (0, 0, 0), "torso", "neck"),
    **_sided(),
}
"""Joint centres and end points every preset maps, with their robot frame (hoap2.urdf link
names: each joint's child link has its origin on the joint), offset, scaling parent, segment."""


@dataclass(frozen=True)
class Target:
    """One robot point driven by one human landmark.

    name: target name. frame: robot frame. offset: (3,) m, robot scale, in ``frame``.
    weight: relative IK weight. landmarks: expressions tried in order (first one whose markers
    the clip has). parent: target this one hangs from for scaling (None: the root). segment:
    the body segment from the parent to this target, for reporting scale factors.
    """

    name: str
    frame: str
    offset: tuple[float, float, float]
    weight: float
    landmarks: tuple[Landmark, ...]
    parent: str | None
    segment: str

    def landmark_for(self, names: tuple[str, ...]) -> Landmark | None:
        present = set(names)
        return next((lm for lm in self.landmarks if set(lm.needs()) <= present), None)


@dataclass(frozen=True)
class MarkerSet:
    """A named list of targets; ``pelvis`` is the root every chain hangs from."""

    name: str
    description: str
    targets: tuple[Target, ...]

    def __post_init__(self) -> None:
        names = [t.name for t in self.targets]
        if "pelvis" not in names:
            raise MarkerSetError(f"marker set '{self.name}': needs a 'pelvis' target (the root)")
        for target in self.targets:
            if target.parent is not None and target.parent not in names:
                raise MarkerSetError(f"marker set '{self.name}': target '{target.name}' has "
                                     f"unknown parent '{target.parent}'")

    def resolve(self, traj: MarkerTrajectory) -> tuple[list[tuple[Target, Landmark]],
                                                         list[str]]:
        """The targets this clip can drive, each with its landmark, in parent-first order, plus
        issue lines for those left out. Raises ``MissingMarkersError`` without the pelvis."""
        chosen: dict[str, Landmark] = {}
        issues = []
        for target in self.targets:
            landmark = target.landmark_for(traj.names)
            parent_ok = target.parent is None or target.parent in chosen
            if landmark is not None and parent_ok:
                chosen[target.name] = landmark
                continue
            if target.name == "pelvis":
                wanted = " or ".join("+".join(lm.needs()) for lm in target.landmarks)
                needed = list(dict.fromkeys(n for lm in target.landmarks for n in lm.needs()))
                found = [n for n in needed if n in traj.names]
                missing = [n for n in needed if n not in traj.names]
                raise MissingMarkersError(
                    f"{traj.source}: marker set '{self.name}' needs {wanted} for its "
                    f"'pelvis' target; the clip has {', '.join(found) or 'none of them'}"
                    f"{' but not ' + ', '.join(missing) if found else ''}")
            reason = (f"parent '{target.parent}' is left out" if landmark is not None else
                      "missing " + " or ".join("+".join(lm.needs()) for lm in target.landmarks))
            issues.append(f"target {target.name}: left out ({reason})")
        return [(t, chosen[t.name]) for t in self.targets if t.name in chosen], issues

    def mapping(self, traj: MarkerTrajectory) -> dict[str, list[str]]:
        """Target -> the markers its landmark reads in ``traj`` (the targets it can drive)."""
        return {t.name: list(lm.needs()) for t, lm in self.resolve(traj)[0]}

    def coverage(self, names: tuple[str, ...]) -> float:
        """Share of targets whose markers ``names`` hold (0 when the pelvis is missing)."""
        found = [t.landmark_for(names) is not None for t in self.targets]
        pelvis = next(t for t in self.targets if t.name == "pelvis")
        return 0.0 if pelvis.landmark_for(names) is None else sum(found) / len(found)


@dataclass(frozen=True)
class MarkerSetOverride:
    """A marker set given as changes to another: ``base`` (a preset name or ``"topology"``, the
    mapping by structure) with ``targets`` replacing or adding to the base's targets by name,
    and the base's targets named in ``removed`` left out. Resolved against a clip by
    ``retarget.pipeline.choose_markerset``."""

    name: str
    description: str
    base: str
    targets: tuple[Target, ...]
    removed: tuple[str, ...] = ()

    def applied_to(self, base: MarkerSet) -> MarkerSet:
        """``base`` with this override's targets in place of (or beside) its own."""
        replacing = {t.name: t for t in self.targets}
        kept = [replacing.pop(t.name, t) for t in base.targets if t.name not in self.removed]
        targets = _parent_first(kept + list(replacing.values()), self.name)
        return MarkerSet(self.name, self.description or base.description, tuple(targets))


TORSO_LANDMARKS = ("neck_base", "chest")
"""Where a skeleton's neck joint drives the robot (``with_torso_landmark``): ``neck_base``
(default), the torso target on the neck base with the ``waist`` target fitting the pelvis's
pitch; ``chest``, the torso target on the chest (``imu``) and no ``waist`` target, the mapping
``planner.pipeline.ROBOT_RETARGET_OPTIONS`` keeps (retarget/README.md, "Waist pitch")."""


def with_torso_landmark(markerset: MarkerSet, torso_landmark: str) -> MarkerSet:
    """``markerset`` with a skeleton's torso target (on ``NECK_BASE_FRAME``) mapped as
    ``torso_landmark`` names (``TORSO_LANDMARKS``); other marker sets are returned unchanged."""
    if torso_landmark not in TORSO_LANDMARKS:
        raise MarkerSetError(f"torso_landmark '{torso_landmark}': expected one of "
                             f"{', '.join(TORSO_LANDMARKS)}")
    on_neck_base = any(t.name == "torso" and t.frame == NECK_BASE_FRAME
                       for t in markerset.targets)
    if torso_landmark == "neck_base" or not on_neck_base:
        return markerset
    chest = STANDARD_TARGETS["torso"].frame
    return replace(markerset, targets=tuple(
        replace(t, frame=chest) if t.name == "torso" else t
        for t in markerset.targets if t.name != "waist"))


def make_target(name: str, landmarks: list[Landmark], weight: float = 1.0,
                where: str = "") -> Target:
    """A standard target (robot side from ``STANDARD_TARGETS``) driven by ``landmarks``."""
    if name not in STANDARD_TARGETS:
        raise MarkerSetError(f"{where}unknown target '{name}'; standard targets are "
                             f"{', '.join(STANDARD_TARGETS)} (or give frame, offset, parent)")
    spec = STANDARD_TARGETS[name]
    return Target(name, spec.frame, tuple(float(v) for v in spec.offset), weight,
                  tuple(landmarks), spec.parent, spec.segment)


TOP_LEVEL_KEYS = ("name", "description", "base", "remove", "targets")
TOPOLOGY = "topology"
"""``base`` value for the mapping by structure (``retarget.topology``)."""


def load_markerset(path: str | os.PathLike, bases: tuple[str, ...] = ()
                   ) -> MarkerSet | MarkerSetOverride:
    """Read a user marker set from TOML (schema in retarget/README.md). bases: the names a
    ``base`` key may take (the presets and ``"topology"``); a file with ``base`` gives a
    ``MarkerSetOverride``."""
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeError) as exc:
        raise MarkerSetError(f"{path}: not valid TOML ({exc})") from None
    unknown = set(document) - set(TOP_LEVEL_KEYS)
    if unknown:
        raise MarkerSetError(f"{path}: unknown top-level key(s) {', '.join(sorted(unknown))}; "
                             f"allowed: {', '.join(TOP_LEVEL_KEYS)}")
    base = document.get("base")
    if base is not None and base not in bases:
        raise MarkerSetError(f"{path}: base is {base!r}, expected one of {', '.join(bases)}")
    removed = document.get("remove", [])
    if not (isinstance(removed, list) and all(isinstance(r, str) for r in removed)):
        raise MarkerSetError(f"{path}: remove is {removed!r}, expected a list of target names")
    if removed and base is None:
        raise MarkerSetError(f"{path}: remove needs a base to remove targets from")
    entries = document.get("targets", {} if base is not None else None)
    if not isinstance(entries, dict) or not (entries or base is not None):
        raise MarkerSetError(f"{path}: missing table [targets.<name>]")
    if base is None and "pelvis" not in entries:
        raise MarkerSetError(f"{path}: needs a 'pelvis' target (the root every chain hangs "
                             "from)")
    targets = [_target_from_toml(name, entry, path) for name, entry in entries.items()]
    name, description = str(document.get("name", path.stem)), str(document.get("description", ""))
    if base is not None:
        return MarkerSetOverride(name, description, base, tuple(targets), tuple(removed))
    return MarkerSet(name, description, tuple(_parent_first(targets, path)))


TARGET_KEYS = {"human", "alternatives", "weight", "frame", "offset", "parent", "segment"}


def _target_from_toml(name: str, entry: object, path: Path) -> Target:
    where = f"{path}: target '{name}': "
    if not isinstance(entry, dict):
        raise MarkerSetError(f"{where}expected a table")
    unknown = set(entry) - TARGET_KEYS
    if unknown:
        raise MarkerSetError(f"{where}unknown key(s) {', '.join(sorted(unknown))}; allowed: "
                             f"{', '.join(sorted(TARGET_KEYS))}")
    if "human" not in entry:
        raise MarkerSetError(f"{where}missing key 'human' (the landmark expression)")
    landmarks = [_landmark(entry["human"], where)]
    landmarks += [_landmark(e, where) for e in entry.get("alternatives", [])]
    weight = entry.get("weight", 1.0)
    if not isinstance(weight, int | float) or weight <= 0:
        raise MarkerSetError(f"{where}weight is {weight!r}, expected a number > 0")
    if name in STANDARD_TARGETS and not {"frame", "offset", "parent"} & set(entry):
        return make_target(name, landmarks, float(weight), where)
    for key in ("frame", "offset", "parent"):
        if key not in entry:
            raise MarkerSetError(f"{where}missing key '{key}' (needed for a non-standard "
                                 "target)")
    offset = entry["offset"]
    if not (isinstance(offset, list) and len(offset) == 3
            and all(isinstance(v, int | float) for v in offset)):
        raise MarkerSetError(f"{where}offset is {offset!r}, expected [x, y, z] in metres")
    parent = entry["parent"] or None
    return Target(name, str(entry["frame"]), tuple(float(v) for v in offset), float(weight),
                  tuple(landmarks), parent, str(entry.get("segment", name)))


def _landmark(expr: object, where: str) -> Landmark:
    if isinstance(expr, str):
        return MarkerMean((expr,))
    if isinstance(expr, list) and expr and all(isinstance(m, str) for m in expr):
        return MarkerMean(tuple(expr))
    if isinstance(expr, dict) and "hip_centre" in expr:
        side = expr["hip_centre"]
        asis, psis = expr.get("asis"), expr.get("psis")
        if side not in ("left", "right", "mid") or not (
                isinstance(asis, list) and len(asis) == 2 and isinstance(psis, list)
                and len(psis) == 2):
            raise MarkerSetError(f"{where}hip_centre needs side left|right|mid, asis = [L, R] "
                                 "and psis = [L, R]")
        return HipCentre(side, tuple(asis), tuple(psis))
    if isinstance(expr, dict) and expr and all(
            isinstance(k, str) and isinstance(v, int | float) for k, v in expr.items()):
        if abs(sum(expr.values()) - 1.0) > 1e-6:
            raise MarkerSetError(f"{where}weights {expr} sum to {sum(expr.values()):g}, "
                                 "expected 1 (an affine combination)")
        return MarkerMean(tuple(expr), tuple(float(v) for v in expr.values()))
    raise MarkerSetError(f"{where}landmark {expr!r} is not a marker name, a list of names, "
                         "a {name = weight} table or a hip_centre table")


def _parent_first(targets: list[Target], where: str | Path) -> list[Target]:
    """Targets ordered so that each comes after its parent."""
    placed: list[Target] = []
    pending = list(targets)
    while pending:
        ready = [t for t in pending if t.parent is None or t.parent in {p.name for p in placed}]
        if not ready:
            raise MarkerSetError(f"{where}: target(s) {', '.join(t.name for t in pending)}: "
                                 "parents form a cycle or are missing")
        placed += ready
        pending = [t for t in pending if t not in ready]
    return placed
