"""``CycleParameterisation``: a whole motion cycle described by a few numbers, for the
whole-cycle search (``planner.cycle_search``).

The cycle is a re-timed and reshaped copy of a base cycle (the source cycle at the scale being
learned at), (L0, n) embedding coordinates [φ, r, h…] one per command period. A parameter
vector x, every entry in [−1, 1] (``bounds``), has three parts:

- **the duration**, x[0]: the number of command periods L of the cycle, from ``fewest`` (x = −1)
  through ``nominal`` (x = 0) to ``most`` (x = 1), geometrically in between and rounded. The
  bounds are those of the tempo (``planner.tempo.TempoBound.command_periods``), so a duration
  outside the tempo bound cannot be expressed: the variable is bounded, not penalised.
- **the phase-rate profile**, the next ``rate_knots`` entries: u(s), a periodic cubic spline of
  the base cycle's normalised time s ∈ [0, 1) through the knots (k / K, RATE_AMPLITUDE · x_k).
  The cycle passes base time s at the rate exp(u(s)) relative to the base's own rate, scaled so
  that one base cycle takes L command periods. So φ(t) runs once from the base's first phase
  around 2π, monotone, and u = 0 is an even re-timing (exactly ``planner.tempo.retime_coords``).
- **the offset profiles** δr(φ), δh(φ), ``offset_knots`` entries each (none when 0): periodic
  cubic splines of φ through (2π k / K, ε · x_k), added to r and to the first h of the re-timed
  cycle. ε are ``offset_bounds`` (eigenpose units).

The shape followed is the base cycle's own (its rows as a periodic path, ``tempo.periodic_path``)
rather than the subspace's fitted curve g: g misses the rows of the reference gait by up to 0.13
in r, and the zero vector at the nominal duration is then the base cycle itself, row for row.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from planner.exceptions import SearchSpaceError
from planner.tempo import periodic_path

TWO_PI = 2 * np.pi
RATE_AMPLITUDE = float(np.log(2.0))
"""u at a knot of x = ±1: the cycle runs there at 2× or ½× the base's rate (relative to its
mean, which the duration sets)."""
WARP_GRID = 1024
"""Points of base time s ∈ [0, 1] over which the phase-rate profile is integrated."""
MIN_KNOTS = 3
"""The fewest knots of a periodic profile (a periodic cubic spline through fewer is flat)."""
MAX_OFFSET_COLUMNS = 2
"""Offsets are profiled for r and the first h only (δr, δh); higher h follow the base cycle."""


@functools.cache
def _profile_basis(knots: int, period: float) -> CubicSpline:
    """The periodic cubic splines through each unit vector of ``knots`` values at period · k /
    knots: a spline is linear in its knot values, so every profile is this basis times them
    (built once instead of once per candidate)."""
    unit = np.eye(knots)
    return CubicSpline(period * np.arange(knots + 1) / knots, np.vstack([unit, unit[:1]]),
                       bc_type="periodic")


def periodic_profile(values: np.ndarray, period: float) -> Callable[[np.ndarray], np.ndarray]:
    """The periodic cubic spline through (period · k / K, values[k]), k = 0 … K − 1, closed:
    (N,) points → (N,) values."""
    values = np.asarray(values, dtype=float)
    basis = _profile_basis(len(values), float(period))
    return lambda points: basis(np.mod(points, period)) @ values


@dataclass(frozen=True, eq=False)
class CycleParameterisation:
    """base: (L0, n) coordinates [φ rad, r, h…] of the base cycle, one per command period, φ
    advancing once around (unwrapped, the last row less than 2π past the first; it may step
    back at some rows, as a mocap cycle's does).
    fewest / nominal / most: command periods of the cycle at x[0] = −1 / 0 / 1
    (1 ≤ fewest ≤ nominal ≤ most; fewest ≥ 4).
    rate_knots: knots of the phase-rate profile (≥ 3, or 0 for an even tempo).
    offset_knots: knots of each offset profile (≥ 3, or 0 for none).
    offset_bounds: ε of δr, δh (eigenpose units), one per offset column (n − 1 of them, at most
    ``MAX_OFFSET_COLUMNS``); a scalar applies to each.
    """

    base: np.ndarray
    fewest: int
    nominal: int
    most: int
    rate_knots: int = 4
    offset_knots: int = 0
    offset_bounds: Any = 0.5
    _path: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        base = np.array(self.base, dtype=float)
        if base.ndim != 2 or base.shape[1] < 2 or len(base) < 4 or not np.all(np.isfinite(base)):
            raise SearchSpaceError(f"the base cycle has shape {base.shape}, expected finite "
                                   "(L0 ≥ 4, n ≥ 2) coordinates [φ, r, h…]")
        phase = np.unwrap(base[:, 0])
        # a mocap cycle's phase steps back by a few mrad at some rows (CMU 07_01): the path is
        # followed in the base's time s, so only the cycle's whole advance has to be once around
        if not 0 < phase[-1] - phase[0] < TWO_PI:
            raise SearchSpaceError("the base cycle's phase does not advance once around: "
                                   f"its rows advance {phase[-1] - phase[0]:.3f} rad from the "
                                   "first to the last, expected between 0 and 2π")
        if not 4 <= self.fewest <= self.nominal <= self.most:
            raise SearchSpaceError(f"durations fewest {self.fewest}, nominal {self.nominal}, "
                                   f"most {self.most}: expected 4 ≤ fewest ≤ nominal ≤ most "
                                   "command periods")
        for name in ("rate_knots", "offset_knots"):
            knots = getattr(self, name)
            if not (knots == 0 or knots >= MIN_KNOTS):
                raise SearchSpaceError(f"{name} is {knots}, expected 0 or ≥ {MIN_KNOTS}")
        columns = min(base.shape[1] - 1, MAX_OFFSET_COLUMNS)
        bounds = np.broadcast_to(np.asarray(self.offset_bounds, dtype=float), (columns,)).copy()
        if not np.all(bounds >= 0):
            raise SearchSpaceError(f"offset_bounds {bounds}, expected ≥ 0")
        # the path of ``retime_coords``: φ less its ramp of 2π per cycle, periodic in s
        deramped = base.copy()
        deramped[:, 0] = phase - TWO_PI * np.arange(len(base)) / len(base)
        object.__setattr__(self, "base", base)
        object.__setattr__(self, "offset_bounds", tuple(bounds.tolist()))
        object.__setattr__(self, "_path", periodic_path(deramped))

    # ---------------------------------------------------------------- the vector
    @property
    def n_coords(self) -> int:
        return self.base.shape[1]

    @property
    def dim(self) -> int:
        """Length of a parameter vector."""
        return 1 + self.rate_knots + self.offset_knots * len(self.offset_bounds)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(dim,) lower and upper bounds of every entry: −1 and 1."""
        return -np.ones(self.dim), np.ones(self.dim)

    def zero(self) -> np.ndarray:
        """(dim,) the unoptimised cycle: the base at the nominal duration, even, unshifted."""
        return np.zeros(self.dim)

    def _split(self, x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dim,) or not np.all(np.isfinite(x)):
            raise SearchSpaceError(f"parameter vector has shape {x.shape}, expected finite "
                                   f"({self.dim},)")
        x = np.clip(x, -1.0, 1.0)
        rate = x[1:1 + self.rate_knots]
        offsets = x[1 + self.rate_knots:].reshape(len(self.offset_bounds), self.offset_knots)
        return float(x[0]), rate, offsets

    def steps(self, x: np.ndarray) -> int:
        """L, command periods of the cycle of ``x``."""
        duration, _, _ = self._split(x)
        end = self.most if duration >= 0 else self.fewest
        steps = self.nominal * (end / self.nominal) ** abs(duration)
        return int(np.clip(round(steps), self.fewest, self.most))

    def base_times(self, x: np.ndarray) -> np.ndarray:
        """(L,) s_j ∈ [0, 1), the base cycle's normalised time at each command of the cycle of
        ``x`` (j / L for an even tempo)."""
        _, rate, _ = self._split(x)
        steps = self.steps(x)
        times = np.arange(steps) / steps
        if not self.rate_knots or not np.any(rate):
            return times
        s = np.linspace(0.0, 1.0, WARP_GRID + 1)
        # dτ/ds ∝ exp(−u(s)): a higher rate spends less of the cycle's time there
        density = np.exp(-RATE_AMPLITUDE * periodic_profile(rate, 1.0)(s))
        tau = np.concatenate([[0.0], np.cumsum((density[1:] + density[:-1]) / 2)])
        return np.interp(times, tau / tau[-1], s)

    def coords(self, x: np.ndarray) -> np.ndarray:
        """(L, n) the cycle's coordinates [φ in [0, 2π), r, h…] of parameter vector ``x``, one
        row per command period, in the form of ``Plan.coords``."""
        _, _, offsets = self._split(x)
        s = self.base_times(x)
        coords = self._path(s)
        coords[:, 0] = np.mod(coords[:, 0] + TWO_PI * s, TWO_PI)
        for column, (values, bound) in enumerate(zip(offsets, self.offset_bounds,
                                                     strict=True), start=1):
            if self.offset_knots and bound > 0:
                coords[:, column] += bound * periodic_profile(values, TWO_PI)(coords[:, 0])
        return coords

    def describe(self, x: np.ndarray | None = None) -> dict[str, Any]:
        """The parameterisation's settings, and for ``x`` its vector and cycle length, for a
        plan's metadata."""
        out: dict[str, Any] = {
            "base_steps": len(self.base), "fewest": self.fewest, "nominal": self.nominal,
            "most": self.most, "rate_knots": self.rate_knots,
            "rate_amplitude": RATE_AMPLITUDE, "offset_knots": self.offset_knots,
            "offset_bounds": list(self.offset_bounds), "dim": self.dim}
        if x is not None:
            out.update(vector=np.clip(np.asarray(x, dtype=float), -1, 1).tolist(),
                       steps=self.steps(x))
        return out
