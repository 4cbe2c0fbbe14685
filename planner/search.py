"""The per-step search box of the motion generator (thesis eq 4.9–4.13) and the optimisers that
search it.

A candidate is u = [φ_s, δ_1 … δ_{d−1}]: the phase (unwrapped, rad) and offsets from the learned
curve, so that the action is [φ_s, g(φ_s) + δ] (eq 4.10–4.11 with [r_a, h_a] = g(φ_s), eq 4.13).
φ_{t−1} < φ_s ≤ φ_{t−1} + ε_φ (eq 4.9); |δ_i| ≤ ε_i. In phase mode (eq 4.14) d = 1.

Optimisers minimise a batched cost (K, d) → (K,) over a box and report how many candidates
they evaluated:
- ``BruteForce``: the thesis's uniform sampling, here a uniform grid (the reference).
- ``ZoomSearch``: batched grid refinement (a batched bracketing search in 1-D).
- ``CrossEntropy``: any d; a coarse grid seeds a cross-entropy search (Gaussian sampling
  around the elite candidates, shrinking).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from planner.exceptions import SearchSpaceError

Cost = Callable[[np.ndarray], np.ndarray]
"""(K, d) candidates → (K,) costs."""

@dataclass(frozen=True)
class SearchBox:
    """phase_after: φ_{t−1}, rad (excluded).  phase_span: ε_φ, rad.
    offset_bounds: (d−1,) ε of each offset (r, h1, …), ≥ 0."""

    phase_after: float
    phase_span: float
    offset_bounds: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not 0 < self.phase_span < 2 * np.pi:
            raise SearchSpaceError(f"ε_φ is {self.phase_span}, expected 0 < ε_φ < 2π (eq 4.12)")
        if any(not e >= 0 for e in self.offset_bounds):
            raise SearchSpaceError(f"offset bounds {self.offset_bounds}, expected all ≥ 0")

    @property
    def dim(self) -> int:
        return 1 + len(self.offset_bounds)

    def from_unit(self, unit: np.ndarray) -> np.ndarray:
        """(K, d) points of the unit cube → candidates. The phase coordinate maps (0, 1] onto
        (φ_{t−1}, φ_{t−1} + ε_φ]; callers keep it above 0, so φ strictly increases."""
        unit = np.atleast_2d(unit)
        phase = self.phase_after + self.phase_span * unit[:, :1]
        offsets = (2 * unit[:, 1:] - 1) * np.asarray(self.offset_bounds)
        return np.hstack([phase, offsets])


class Result(NamedTuple):
    """candidate: (d,) the best u.  cost: its cost.  evaluations: candidates evaluated."""

    candidate: np.ndarray
    cost: float
    evaluations: int


class Optimiser:
    """Base class: ``minimise(cost, box, rng) -> Result``."""

    name = ""

    def minimise(self, cost: Cost, box: SearchBox, rng: np.random.Generator) -> Result:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, **vars(self)}


def _grid(box: SearchBox, n_phase: int, n_offset: int) -> np.ndarray:
    """Unit-cube grid: phase i/n_phase (i = 1 … n_phase), offsets evenly over [0, 1]."""
    axes = [np.arange(1, n_phase + 1) / n_phase]
    axes += [np.linspace(0, 1, n_offset) if n_offset > 1 else np.array([0.5])] * (box.dim - 1)
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, box.dim)


class BruteForce(Optimiser):
    """Uniform grid of ``n_phase`` phases × ``n_offset`` values per offset (thesis §4.3)."""

    name = "brute_force"

    def __init__(self, n_phase: int = 64, n_offset: int = 11) -> None:
        if n_phase < 1 or n_offset < 1:
            raise SearchSpaceError(f"grid {n_phase} × {n_offset}: expected positive sizes")
        self.n_phase, self.n_offset = int(n_phase), int(n_offset)

    def minimise(self, cost: Cost, box: SearchBox, rng: np.random.Generator) -> Result:
        del rng
        unit = _grid(box, self.n_phase, self.n_offset)
        values = cost(box.from_unit(unit))
        best = int(np.argmin(values))
        return Result(box.from_unit(unit[best])[0], float(values[best]), len(unit))


class ZoomSearch(Optimiser):
    """Batched grid refinement: a grid of ``n_points`` per axis over the box, then ``rounds − 1``
    rounds of grids over the cells (± one grid spacing) around the ``beam`` best points of the
    previous round. In 1-D with beam 1 it is a batched bracketing search: each round narrows the
    bracket by n_points / 2 at the cost of one call to the predictor. A beam above 1 keeps
    several basins alive, which matters for the rugged landscapes of learned models in 3-D.
    Returns the best candidate of any round."""

    name = "zoom"

    def __init__(self, n_points: int = 24, rounds: int = 3, beam: int = 1) -> None:
        if n_points < 3 or rounds < 1 or beam < 1:
            raise SearchSpaceError(f"n_points {n_points}, rounds {rounds}, beam {beam}: expected "
                                   "n_points ≥ 3, rounds ≥ 1 and beam ≥ 1")
        self.n_points, self.rounds, self.beam = int(n_points), int(rounds), int(beam)

    def minimise(self, cost: Cost, box: SearchBox, rng: np.random.Generator) -> Result:
        del rng
        fractions = np.linspace(0, 1, self.n_points)
        cells = [(np.zeros(box.dim), np.ones(box.dim))]
        best_unit, best_cost, evaluations = None, np.inf, 0
        for round_index in range(self.rounds):
            grids = []
            for low, high in cells:
                axes = [lo + (hi - lo) * fractions for lo, hi in zip(low, high, strict=True)]
                if round_index == 0:  # the open end φ_{t−1} is not a candidate
                    axes[0] = np.arange(1, self.n_points + 1) / self.n_points
                grids.append(np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, box.dim))
            unit = np.vstack(grids)
            unit[:, 0] = np.maximum(unit[:, 0], 1e-9)
            values = cost(box.from_unit(unit))
            evaluations += len(unit)
            order = np.argsort(values)
            if best_unit is None or values[order[0]] < best_cost:
                best_unit, best_cost = unit[order[0]], float(values[order[0]])
            spacing = (cells[0][1] - cells[0][0]) / (self.n_points - 1)
            centres = unit[order[: self.beam]]
            cells = [(np.maximum(c - spacing, 0.0), np.minimum(c + spacing, 1.0)) for c in centres]
        return Result(box.from_unit(best_unit)[0], best_cost, evaluations)


class CrossEntropy(Optimiser):
    """A ``n_coarse``^d grid seeds the elite; then ``iterations`` rounds sample ``population``
    candidates from a Gaussian fitted to the ``elite`` best so far (unit-cube coordinates,
    clipped to the box), with the spread floored at ``min_spread``."""

    name = "cross_entropy"

    def __init__(self, population: int = 96, elite: int = 16, iterations: int = 6,
                 n_coarse: int = 7, min_spread: float = 0.01) -> None:
        if not 1 <= elite <= population or iterations < 0 or n_coarse < 2:
            raise SearchSpaceError(f"population {population}, elite {elite}, iterations "
                                   f"{iterations}, n_coarse {n_coarse}: expected 1 ≤ elite ≤ "
                                   "population, iterations ≥ 0, n_coarse ≥ 2")
        self.population, self.elite, self.iterations = int(population), int(elite), int(
            iterations)
        self.n_coarse, self.min_spread = int(n_coarse), float(min_spread)

    def minimise(self, cost: Cost, box: SearchBox, rng: np.random.Generator) -> Result:
        unit = _grid(box, self.n_coarse, self.n_coarse)
        values = cost(box.from_unit(unit))
        evaluations = len(unit)
        for _ in range(self.iterations):
            order = np.argsort(values)[: self.elite]
            unit, values = unit[order], values[order]
            mean = unit.mean(axis=0)
            spread = np.maximum(unit.std(axis=0), self.min_spread)
            samples = rng.normal(mean, spread, size=(self.population, box.dim))
            samples[:, 0] = np.clip(samples[:, 0], 1e-9, 1.0)
            samples[:, 1:] = np.clip(samples[:, 1:], 0.0, 1.0)
            unit = np.vstack([unit, samples])
            values = np.concatenate([values, cost(box.from_unit(samples))])
            evaluations += len(samples)
        best = int(np.argmin(values))
        return Result(box.from_unit(unit[best])[0], float(values[best]), evaluations)
