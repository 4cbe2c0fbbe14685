"""Units and axes: bring a reader's raw points into metres, z up, x forward.

Rules (see retarget/README.md):
- Units: the file's declared unit (C3D POINT:UNITS, TRC Units) unless the caller passes
  ``units``, which overrides it (reported). With neither (BVH, a C3D with an empty or missing
  POINT:UNITS) the unit is inferred from the body's size: the one of m, cm, mm, cmu (a BVH) or
  mm (a C3D) that makes the subject 0.5-2.5 m tall; else ``UnitsError`` lists the choices.
- Up axis: ``up`` if given ("x", "+y", "-z", ...); else what the file says (C3D POINT:Y_SCREEN);
  else detected as the axis of the largest median extent over the frames (a standing or walking
  body is taller than it is wide or deep; a single mid-stride frame may not be), signed so that
  head landmarks lie above foot ones; without head landmarks (a lower-body set), so that foot
  landmarks lie below the others; without either, so that the floor contact is at the low end
  (the lowest point of a frame is a stance foot, which rests; the highest one moves).
- Heading: rotate about z so that the subject faces +x. The facing direction is the
  horizontal normal of the mean left-minus-right vector of left/right marker pairs; without
  pairs it is the direction of travel (if the clip moves more than 0.5 m); else the file's.
  Only pairs whose width stays constant (one rigid segment) count. A heading within 5 degrees
  of a multiple of 90 degrees is snapped to it (lab walkways are laid along an axis; the
  residual few degrees are the subject's, not the lab's).
"""

from __future__ import annotations

import re
import warnings

import numpy as np

from retarget.exceptions import UnitsError

CMU_UNIT = 0.0254 / 0.45
"""Metres per unit of CMU's ASF/AMC skeletons (1/0.45 inch): a body is 20-30 units tall."""

UNIT_FACTORS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "dm": 0.1, "in": 0.0254, "cmu": CMU_UNIT}
"""Length unit -> metres per unit."""

INFERABLE_UNITS = ("m", "cm", "mm", "cmu")
"""The units a file without a declared unit may be in, tried in this order (their plausible
body heights do not overlap)."""

UNITS_OPTION = "units (--units)"
"""How messages name the caller's unit: the argument of the API and the option of the CLI."""

_UNIT_SPELLINGS = {"millimeters": "mm", "millimetres": "mm", "centimeters": "cm",
                   "centimetres": "cm", "meters": "m", "metres": "m", "inches": "in"}

PLAUSIBLE_HEIGHT = (0.5, 2.5)  # m: a subject's vertical extent, child to tall adult
SNAP_DEGREES = 5.0
RIGID_SPREAD = 0.03  # width std / mean of a left/right pair on one rigid segment
MIN_TRAVEL = 0.5  # m: below this a clip's displacement says nothing about heading

_HEAD = re.compile(r"head|hd|c7", re.IGNORECASE)
_FOOT = re.compile(r"toe|hee|heel|ank|foot|mt\d|cal|mal", re.IGNORECASE)
_SIDE_PATTERNS = (("Left", "Right"), ("left", "right"), ("_L_", "_R_"), ("L_", "R_"),
                  ("l_", "r_"))


def unit_choices() -> str:
    """The named units, for messages and help texts."""
    return ", ".join(UNIT_FACTORS) + " (cmu: CMU's ASF unit, 1/0.45 in = 0.05644 m)"


def unit_factor(unit: str, source: str, field: str) -> float:
    """Metres per ``unit``; raises ``UnitsError`` naming ``source``, ``field`` and the choices."""
    key = unit.strip().lower()
    key = _UNIT_SPELLINGS.get(key, key)
    if key not in UNIT_FACTORS:
        hint = "" if field == UNITS_OPTION else f"; give the unit with {UNITS_OPTION}"
        raise UnitsError(f"{source}: {field} is '{unit}', expected one of {unit_choices()}"
                         f"{hint}")
    return UNIT_FACTORS[key]


def choose_units(declared: str, requested: str | None, raw: np.ndarray, source: str,
                 field: str, issues: list[str],
                 inferable: tuple[str, ...] = INFERABLE_UNITS) -> tuple[float, str]:
    """(metres per file unit, description) by the module's unit rule. raw: (T, M, 3);
    inferable: the units tried when the file declares none (a C3D: mm only)."""
    if requested is not None:
        factor = unit_factor(requested, source, UNITS_OPTION)
        if declared and declared.strip().lower() != requested.strip().lower():
            issues.append(f"units: file declares '{declared}' in {field}, overridden by the "
                          f"caller to '{requested}'")
        return factor, f"{requested} (given by the caller)"
    if declared:
        return unit_factor(declared, source, field), f"{declared} ({field})"
    extent = body_extent(raw)
    low, high = PLAUSIBLE_HEIGHT
    for unit in inferable:
        if low <= extent * UNIT_FACTORS[unit] <= high:
            metres = extent * UNIT_FACTORS[unit]
            issues.append(f"units: none declared in {field}; inferred '{unit}' from a body "
                          f"extent of {extent:.4g} file units ({metres:.2f} m)")
            return UNIT_FACTORS[unit], f"{unit} (inferred from body size)"
    raise UnitsError(f"{source}: no length unit declared in {field}, and a body extent of "
                     f"{extent:.4g} file units is not {low:g}-{high:g} m in "
                     f"{' or '.join(inferable)}; give the unit with {UNITS_OPTION}, one of "
                     f"{unit_choices()}")


def body_extent(points: np.ndarray) -> float:
    """Largest axis extent of the mid-clip frame with the most valid points. points: (T, M, 3)."""
    frame = _reference_frame(points)
    finite = points[frame][np.all(np.isfinite(points[frame]), axis=1)]
    return float(np.max(np.ptp(finite, axis=0))) if len(finite) else 0.0


def parse_up(up: str, source: str) -> tuple[int, int]:
    """("x" | "+y" | "-z" ...) -> (axis index, sign)."""
    text = up.strip().lower()
    sign = -1 if text.startswith("-") else 1
    axis = text.lstrip("+-")
    if axis not in ("x", "y", "z"):
        raise UnitsError(f"{source}: up axis '{up}', expected x, y or z with an optional sign")
    return "xyz".index(axis), sign


def detect_up(names: tuple[str, ...], points: np.ndarray) -> tuple[int, int]:
    """(axis, sign) of 'up' in the file, from the body's shape (see module rules)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # frames or points with no sample
        extents = np.nanmax(points, axis=1) - np.nanmin(points, axis=1)
        axis = int(np.argmax(np.nanmedian(extents, axis=0)))
        level = np.nanmedian(points[..., axis], axis=0)  # (M,) each point's median height
    seen = np.isfinite(level)
    heads = [i for i, n in enumerate(names) if _HEAD.search(n) and seen[i]]
    feet = [i for i, n in enumerate(names) if _FOOT.search(n) and seen[i]]
    others = [i for i in np.flatnonzero(seen) if i not in feet]
    if heads and feet:
        return axis, 1 if level[heads].mean() > level[feet].mean() else -1
    if feet and others:
        return axis, 1 if level[others].mean() > level[feet].mean() else -1
    return axis, _floor_side(points, axis)


def _floor_side(points: np.ndarray, axis: int) -> int:
    """+1 when the floor is at the low end of ``axis``, -1 at the high end: the point at the
    floor end of a frame is a foot in stance, slower than the one at the other end."""
    coordinate = np.where(np.isfinite(points[..., axis]), points[..., axis], np.nan)
    usable = np.flatnonzero(np.isfinite(coordinate).any(axis=1))
    if len(usable) < 3:
        return 1
    speeds = {}
    for end, pick in (("low", np.nanargmin), ("high", np.nanargmax)):
        chosen = pick(coordinate[usable], axis=1)
        moved = np.linalg.norm(points[usable[1:], chosen[:-1]] - points[usable[:-1], chosen[:-1]],
                               axis=1)
        speeds[end] = np.nanmedian(moved)
    return 1 if not speeds["low"] > speeds["high"] else -1


def up_to_z(axis: int, sign: int) -> np.ndarray:
    """(3, 3) proper rotation taking the file's up axis to +z (cyclic permutation of axes)."""
    rotation = np.zeros((3, 3))
    rotation[2, axis] = sign
    rotation[0, (axis + 1) % 3] = sign
    rotation[1, (axis + 2) % 3] = 1.0
    return rotation


def left_right_pairs(names: tuple[str, ...]) -> list[tuple[int, int]]:
    """(left index, right index) of names that differ only by a left/right token."""
    index = {n: i for i, n in enumerate(names)}
    pairs = []
    for name, i in index.items():
        candidates = [name.replace(a, b, 1) for a, b in _SIDE_PATTERNS if a in name]
        if name.startswith("L") and len(name) > 1 and name[1].isupper():
            candidates.append("R" + name[1:])
        for other in candidates:
            if other != name and other in index:
                pairs.append((i, index[other]))
                break
    return pairs


def heading(names: tuple[str, ...], positions: np.ndarray) -> tuple[float | None, str]:
    """Facing direction (rad about z, from +x) and how it was found. positions: (T, M, 3), z up."""
    pairs = left_right_pairs(names)
    angles, spreads = [], []
    for a, b in pairs:
        left = positions[:, a, :2] - positions[:, b, :2]
        width = np.linalg.norm(left, axis=1)
        if np.isfinite(width).sum() >= 2 and np.nanmean(width) > 0:
            angles.append(np.nanmedian(np.arctan2(-left[:, 0], left[:, 1])))
            spreads.append(np.nanstd(width) / np.nanmean(width))
    if angles:
        # Pairs on one rigid segment (pelvis, shoulders, head) keep their width; limb pairs
        # swing fore and aft with the gait and would tilt the estimate.
        spreads = np.array(spreads)
        rigid = spreads <= max(RIGID_SPREAD, np.quantile(spreads, 0.25))
        facing = float(np.median(np.array(angles)[rigid]))
        return facing, f"from {int(rigid.sum())} rigid left/right pairs"
    centre = np.nanmean(positions[:, :, :2], axis=1)
    seen = np.flatnonzero(np.all(np.isfinite(centre), axis=1))
    if len(seen) >= 2:
        travel = centre[seen[-1]] - centre[seen[0]]
        if np.linalg.norm(travel) > MIN_TRAVEL:
            return float(np.arctan2(travel[1], travel[0])), "from the direction of travel"
    return None, "not detectable; kept the file's"


def yaw(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` rad about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def snapped(angle: float) -> float:
    """``angle`` snapped to the nearest multiple of 90 degrees when within SNAP_DEGREES of it."""
    quarter = np.pi / 2
    nearest = round(angle / quarter) * quarter
    return nearest if abs(angle - nearest) <= np.radians(SNAP_DEGREES) else angle


def _reference_frame(points: np.ndarray) -> int:
    """Index of the frame nearest mid-clip among those with the most valid points."""
    count = np.all(np.isfinite(points), axis=2).sum(axis=1)
    best = np.flatnonzero(count == count.max())
    return int(best[np.argmin(np.abs(best - len(points) // 2))])
