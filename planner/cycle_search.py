"""``CycleSearch``: whole-cycle optimisation (issue 14 item 5) — CMA-ES (``cma``) or the
cross-entropy method (``CrossEntropy``) over the few parameters of a cycle
(``planner.cycle_parameters.CycleParameterisation``), each candidate judged by a model rollout
over the whole cycle (``planner.cycle_predictor.CyclePredictor``).

A candidate's cost is the objective Γ (``planner.objective``: the gyro term, plus the centre-
of-pressure term when it is on) averaged over the predicted states of ``rollout_cycles``
repetitions of its cycle, the measure the loop applies to a run (``measured_cost``), plus
``out_of_range_cost`` per predictor input outside its training range, averaged likewise, where
the predictor reports it (``RangeReportingCyclePredictor``), plus, with a ``heading`` cost, its
weight × the squared difference between the candidate's predicted heading change per cycle and
the zero vector's (``HeadingChangeCost``: the mean yaw rate over the rollout × the cycle's
duration), so that a cycle that turns the robot more than the unoptimised one costs more than Γ
alone says, plus, with a ``travel`` cost and a predictor that predicts the robot's travel
(``TravelReportingCyclePredictor``), the ``TravelCost`` of the candidate's predicted travel in
the rollout's last cycle (``steady_travel``) against the zero vector's predicted Γ, so that a
cycle calmed by no longer walking costs what it gives up. Given several contexts (recorded
walks cut at the ends of a few cycles), a candidate is rolled out from each and its cost is the
mean over them: a walk near its stability limit, replayed open loop, falls in the model from
some recorded states and not from others, and a plan judged from one start is fitted to that
start. The tempo bound is in the parameterisation: its duration variable cannot leave the bound
(bounded, not penalised).

Every run enters its cycle from rest, through a blend into the cycle's first posture, and the
steady rollouts never see that step. With ``entry_factor`` and a predictor that predicts it
(``EntryCyclePredictor``), the plan's first cycle entered from rest is predicted too; a plan
whose entry is predicted at more than ``entry_factor`` × its steady cost is taken to fall
there, and the next best of the search's leaders (the start, the zero vector and each
generation's best) whose entry is not is planned instead.

Either method runs ``generations`` generations of ``population`` candidates from a start vector
(the zero vector, the unoptimised cycle, or a warm start) with step size ``SIGMA0``; the start
and the zero vector are evaluated too, so the plan is never predicted worse than either.
Sampling draws from a generator seeded with ``seed`` (numpy's global state is left alone).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from hoap2_description.fileio import software_versions
from planner.cycle_parameters import CycleParameterisation
from planner.cycle_predictor import (
    CyclePredictor,
    EntryCyclePredictor,
    MultiContextCyclePredictor,
    RangeReportingCyclePredictor,
    TravelReportingCyclePredictor,
)
from planner.episode import Episode
from planner.exceptions import PredictionDivergedError, SearchSpaceError
from planner.objective import HeadingChangeCost, Objective
from planner.plan import Plan
from planner.travel import TravelCost, steady_travel

SIGMA0 = 0.3
"""The initial step size (CMA-ES's σ, the cross-entropy method's standard deviation per
parameter) in the parameters' units (each bounded to [−1, 1])."""
SEARCH_METHODS = ("cma", "cem")
"""``CycleSearch``'s methods: CMA-ES (the ``cma`` package) and the cross-entropy method."""
ELITE_FRACTION = 0.25
"""The share of a generation's candidates (at least 2) whose mean and spread the cross-entropy
method's next sampling distribution takes."""
CEM_SMOOTHING = 0.7
"""The weight of the elites in the cross-entropy method's update (the rest is the previous
distribution's): a full step collapses the spread of a small population within a few
generations, before the duration and the profiles are both found."""
CEM_MIN_SIGMA = 0.02
"""The cross-entropy method's least standard deviation per parameter: its spread cannot
collapse to nothing, so a generation always samples around the mean."""
DIVERGED_COST = 1e12
"""The cost CMA-ES is told for a candidate whose predicted Γ is not finite (it ranks last)."""
TRUST_FACTOR = 10.0
"""A model whose rollout of the cycle just run predicts a Γ more than this many times the
measured one (or under 1 / this) is not trusted to rank cycles: after one episode the TD-RBF's
closed-loop rollout of the reference gait grows to Γ ≈ 1e5 within a cycle whose measured Γ is
0.08, and repeating that cycle does not mend it (Γ 1e43 after two), while one other cycle does
(docs/experiments/2026-12-17-whole-cycle-search.md). The plan is then an exploratory cycle:
the start vector moved by a seeded draw of N(0, SIGMA0²) per parameter, clipped to the bounds."""


class CycleSearch:
    """predictor: a ``CyclePredictor``.  parameters: the ``CycleParameterisation`` searched.
    objective: Γ of (K, S) states.  to_joints: (L, n) coordinates → (L, m) joint angles, rad
    (the subspace the plan is executed in); joint_names: its m names.
    method: one of ``SEARCH_METHODS``, "cma" (CMA-ES) or "cem" (the cross-entropy method).
    population / generations: candidates per generation and the number of generations (≥ 2
    and ≥ 1; CMA-ES's λ).
    rollout_cycles: repetitions of a candidate cycle each rollout predicts (≥ 1).
    out_of_range_cost: cost per predictor input outside its training range, ≥ 0.
    heading: the ``HeadingChangeCost`` added to each candidate's cost, or None.
    travel: the ``TravelCost`` added to each candidate's cost, or None (also None in effect
    for a predictor that does not predict travel).
    entry_factor: > 0, the plan's entry from rest is checked where the predictor predicts it
    (module docstring; ``planner.cycle_predictor.ENTRY_FACTOR``); None: not checked.
    seed: seeds the sampling.
    """

    def __init__(self, predictor: CyclePredictor, parameters: CycleParameterisation,
                 objective: Objective, to_joints: Callable[[np.ndarray], np.ndarray],
                 joint_names: Sequence[str], *, method: str = "cma", population: int = 12,
                 generations: int = 20,
                 rollout_cycles: int = 2, out_of_range_cost: float = 0.0,
                 heading: HeadingChangeCost | None = None, travel: TravelCost | None = None,
                 entry_factor: float | None = None, seed: int = 0) -> None:
        if not isinstance(predictor, CyclePredictor):
            raise SearchSpaceError(f"{type(predictor).__name__} is not a CyclePredictor "
                                   "(it has no predict_cycles)")
        if method not in SEARCH_METHODS:
            raise SearchSpaceError(f"search method {method!r}, expected one of "
                                   f"{SEARCH_METHODS}")
        if population < 2 or generations < 1 or rollout_cycles < 1:
            raise SearchSpaceError(f"population {population}, generations {generations}, "
                                   f"rollout_cycles {rollout_cycles}: expected population ≥ 2, "
                                   "generations ≥ 1 and rollout_cycles ≥ 1")
        if not out_of_range_cost >= 0:
            raise SearchSpaceError(f"out_of_range_cost is {out_of_range_cost}, expected ≥ 0")
        if entry_factor is not None and not entry_factor > 0:
            raise SearchSpaceError(f"entry_factor is {entry_factor}, expected > 0 or None")
        self.predictor, self.parameters, self.objective = predictor, parameters, objective
        self.method = method
        self.to_joints, self.joint_names = to_joints, tuple(joint_names)
        self.population, self.generations = int(population), int(generations)
        self.rollout_cycles = int(rollout_cycles)
        self.out_of_range_cost = float(out_of_range_cost)
        self.heading, self.travel = heading, travel
        self.entry_factor = None if entry_factor is None else float(entry_factor)
        self.seed = int(seed)

    def costs(self, contexts: Episode | Sequence[Episode], vectors: Sequence[np.ndarray],
              command_period: float, reference_heading: float = 0.0,
              reference_cost: float = math.nan) -> tuple[np.ndarray, Predicted, int]:
        """(K,) predicted costs of the cycles of K parameter vectors, continued from each of
        ``contexts`` (one episode or several) and averaged over them: Γ, the out-of-range cost,
        the ``heading`` cost against ``reference_heading`` (rad) and the ``travel`` cost
        against ``reference_cost`` (none where it is not finite); non-finite where a rollout
        diverged; their predictions (``Predicted``: Γ, heading change and travel per cycle,
        averaged likewise, the cycle's commands ``command_period`` s apart); and the model
        steps (one-step predictions) the rollouts took."""
        predicted, steps = self._predict(as_contexts(contexts), vectors, command_period)
        return self._total(predicted, reference_heading, reference_cost), predicted, steps

    def _total(self, predicted: Predicted, reference_heading: float,
               reference_cost: float) -> np.ndarray:
        return (predicted.values + self._turning(predicted.headings, reference_heading)
                + self._shortfall(predicted.travels, reference_cost))

    def _turning(self, headings: np.ndarray, reference: float) -> np.ndarray:
        # no reference (the zero vector's rollout diverged): Γ alone ranks the candidates
        if self.heading is None or not np.isfinite(reference):
            return np.zeros(len(headings))
        with np.errstate(all="ignore"):
            return self.heading(headings, reference)

    def _shortfall(self, travels: np.ndarray | None,
                   reference_cost: float) -> np.ndarray | float:
        # no predicted travel, or no reference Γ (the zero vector's rollout diverged): no cost
        if self.travel is None or travels is None or not np.isfinite(reference_cost):
            return 0.0
        with np.errstate(all="ignore"):
            return self.travel(travels, reference_cost)

    def _predict(self, contexts: list[Episode], vectors: Sequence[np.ndarray],
                 command_period: float) -> tuple[Predicted, int]:
        """``costs``'s predictions and model steps."""
        coords = [self.parameters.coords(x) for x in vectors]
        cycles = [np.tile(c, (self.rollout_cycles, 1)) for c in coords]
        heading = self.heading or HeadingChangeCost(0.0)
        values, headings, travels = [], [], []
        for states, outside, paths in self._rollouts(contexts, cycles):
            with np.errstate(all="ignore"):
                headings.append([heading.heading_change(s, len(c) * command_period)
                                 for s, c in zip(states, coords, strict=True)])
                values.append([float(np.mean(self.objective(s))) + o
                               for s, o in zip(states, outside, strict=True)])
            if paths is not None:
                travels.append([steady_travel(p, len(c)) for p, c in zip(paths, coords,
                                                                          strict=True)])
        predicted = Predicted(np.mean(values, axis=0), np.mean(headings, axis=0),
                              np.mean(travels, axis=0) if travels else None)
        return predicted, len(contexts) * sum(len(c) for c in cycles)

    def _rollouts(self, contexts: list[Episode], cycles: list[np.ndarray]
                  ) -> list[tuple[list[np.ndarray], list[float], list[np.ndarray] | None]]:
        """For each context, the predicted states of ``cycles``, their out-of-range costs and,
        where the predictor predicts it, their (L_k, 2) trunk paths, m (else None)."""
        predictor = self.predictor
        if isinstance(predictor, RangeReportingCyclePredictor):
            return [([r.states for r in rollouts],
                     [self.out_of_range_cost * r.out_of_range.mean() for r in rollouts], None)
                    for rollouts in (predictor.rollout_cycles(c, cycles) for c in contexts)]
        if isinstance(predictor, TravelReportingCyclePredictor):
            return [(states, [0.0] * len(cycles), paths)
                    for states, paths in predictor.predict_cycles_travelled(contexts, cycles)]
        predicted = (predictor.predict_cycles_from(contexts, cycles)
                     if isinstance(predictor, MultiContextCyclePredictor)
                     else [predictor.predict_cycles(c, cycles) for c in contexts])
        return [(states, [0.0] * len(cycles), None) for states in predicted]

    def plan(self, context: Episode | Sequence[Episode], command_period: float, *,
             start: np.ndarray | None = None, episode: int | None = None,
             reference: tuple[np.ndarray, float] | None = None) -> Plan:
        """The cycle of least predicted cost (``costs``) found from ``start`` (default: the
        zero vector), as a ``Plan`` continuing ``context``: an episode, or several, the one
        the plan continues first, each candidate then judged by its mean cost over rollouts
        from all of them. ``reference``: the (L, n) coordinates of the cycle just run and its
        measured Γ, to check the model against first (its mean over the contexts:
        ``TRUST_FACTOR``; failed, the plan is an exploratory cycle and its metadata's
        ``untrusted`` says why). The heading cost's reference is the zero vector's predicted
        heading change, the travel cost's its predicted Γ (neither where its rollout diverged:
        Γ alone). Raises
        ``PredictionDivergedError`` when no candidate has a finite predicted Γ."""
        started = time.perf_counter()
        contexts = as_contexts(context)
        zero = self.parameters.zero()
        x0 = zero if start is None else np.clip(np.asarray(start, dtype=float), -1, 1)
        if x0.shape != zero.shape:
            raise SearchSpaceError(f"start vector has shape {x0.shape}, expected {zero.shape}")
        rng = np.random.default_rng(self.seed)
        untrusted = None if reference is None else self._distrust(contexts, *reference)
        if untrusted is not None:
            drawn = np.clip(x0 + SIGMA0 * rng.standard_normal(len(x0)), -1, 1)
            return self._plan(contexts[0], drawn, command_period, {
                "model_rollouts": 1, "generations": 0,
                "model_steps": len(contexts) * self.rollout_cycles * len(reference[0]),
                "best_predicted_cost": None, "untrusted": untrusted, "episode": episode,
                "contexts": len(contexts), "entry_checked": False,
                "planning_s": time.perf_counter() - started})
        strategy = self._strategy(x0, rng)
        firsts = [x0, zero] if np.any(x0 != zero) else [x0]
        first, steps = self._predict(contexts, firsts, command_period)
        reference_heading, reference_cost = float(first.headings[-1]), float(first.values[-1])
        first_costs = self._total(first, reference_heading, reference_cost)
        leaders = [_leader(firsts[k], first_costs[k], first, k) for k in range(len(firsts))]
        best = min(leaders, key=lambda leader: _rankable(leader.cost))
        rollouts, generations = len(firsts), 0
        while generations < self.generations and not strategy.stop():
            candidates = [np.asarray(c) for c in strategy.ask()]
            values, predicted, taken = self.costs(contexts, candidates, command_period,
                                                  reference_heading, reference_cost)
            rollouts, steps = rollouts + len(candidates), steps + taken
            generations += 1
            strategy.tell(candidates, [_rankable(v) for v in values])
            k = int(np.argmin([_rankable(v) for v in values]))
            leaders.append(_leader(np.clip(candidates[k], -1, 1), values[k], predicted, k))
            if _rankable(values[k]) < _rankable(best.cost):
                best = leaders[-1]
        if not np.isfinite(best.cost):
            raise PredictionDivergedError(
                f"the predictor's rollouts diverged for all {rollouts} candidate cycles: no "
                "candidate has a finite predicted Γ")
        entry: dict[str, Any] = {"entry_checked": False}
        if self.entry_factor is not None and isinstance(self.predictor, EntryCyclePredictor):
            best, entry = self._entered(contexts[0], leaders)
        travel_cost = self._shortfall(None if best.travel is None else best.travel[None],
                                      reference_cost)
        return self._plan(contexts[0], best.x, command_period, {
            "model_rollouts": rollouts, "generations": generations,
            "model_steps": steps, "best_predicted_cost": float(best.cost),
            "start_predicted_cost": float(first_costs[0]),
            "zero_predicted_cost": float(first_costs[-1]),
            "predicted_heading_change": float(best.heading),
            "zero_predicted_heading_change": reference_heading, "contexts": len(contexts),
            "heading_cost": float(self._turning(np.array([best.heading]),
                                                reference_heading)[0]),
            "predicted_travel_m_per_cycle": (None if best.travel is None
                                             else best.travel.tolist()),
            "zero_predicted_travel_m_per_cycle": (None if first.travels is None
                                                  else first.travels[-1].tolist()),
            "travel_cost": float(np.ravel(travel_cost)[0]),
            "episode": episode, **entry,
            "planning_s": time.perf_counter() - started})

    def _entered(self, context: Episode, leaders: list[Leader]
                 ) -> tuple[Leader, dict[str, Any]]:
        """Of ``leaders``, the one of least cost whose entry from rest is not predicted to fall
        (``entry_factor``), or, if every one's is, the least cost's; and what was predicted.
        The best is tried alone first: most plans enter their cycle without a fall, and an
        entry costs about two steady decodes."""
        ranked = sorted((leader for leader in leaders if np.isfinite(leader.cost)),
                        key=lambda leader: leader.cost)
        predicted: list[float] = []
        for batch in (ranked[:1], ranked[1:]):
            if not batch:
                continue
            entries = self.predictor.predict_entries(
                context, [self.parameters.coords(leader.x) for leader in batch])
            for leader, states in zip(batch, entries, strict=True):
                with np.errstate(all="ignore"):
                    cost = float(np.mean(self.objective(states)))
                predicted.append(cost if np.isfinite(cost) else math.inf)
                if predicted[-1] <= self.entry_factor * leader.cost:
                    return leader, {"entry_checked": True, "entry_predicted_cost": cost,
                                    "entries_predicted": len(predicted),
                                    "entry_falls_predicted": len(predicted) - 1}
        return ranked[0], {"entry_checked": True, "entry_predicted_cost": predicted[0],
                           "entries_predicted": len(predicted),
                           "entry_falls_predicted": len(predicted)}

    def _strategy(self, x0: np.ndarray, rng: np.random.Generator) -> Any:
        """The method's sampler from ``x0``, drawing from ``rng``: ``ask()`` a generation's
        candidates, ``tell(candidates, costs)``, ``stop()``."""
        lower, upper = self.parameters.bounds
        if self.method == "cem":
            return CrossEntropy(x0, SIGMA0, lower, upper, self.population, rng)
        import cma

        return cma.CMAEvolutionStrategy(x0, SIGMA0, {
            "popsize": self.population, "maxiter": self.generations,
            "bounds": [lower.tolist(), upper.tolist()], "seed": np.nan,
            "randn": lambda *shape: rng.standard_normal(shape), "verbose": -9, "verb_log": 0,
            "verb_disp": 0, "tolfun": 0.0, "tolx": 0.0})

    def _distrust(self, contexts: list[Episode], coords: np.ndarray,
                  measured: float) -> str | None:
        """Why the model cannot rank cycles (its rollouts of ``coords``, the cycle just run,
        from ``contexts``, their mean Γ against that run's ``measured`` Γ: ``TRUST_FACTOR``),
        or None when it can."""
        with np.errstate(all="ignore"):
            gamma = float(np.mean([
                np.mean(self.objective(states[0])) for states, _, _ in
                self._rollouts(contexts, [np.tile(coords, (self.rollout_cycles, 1))])]))
        if np.isfinite(gamma) and measured / TRUST_FACTOR <= gamma <= TRUST_FACTOR * measured:
            return None
        return (f"the model's rollout of the cycle just run predicts Γ {gamma:.3g} against the "
                f"measured {measured:.3g} (beyond {TRUST_FACTOR:g}× either way)")

    def _plan(self, context: Episode, x: np.ndarray, command_period: float,
              found: dict[str, Any]) -> Plan:
        coords = self.parameters.coords(x)
        if isinstance(self.predictor, RangeReportingCyclePredictor):
            rollout = self.predictor.rollout_cycles(context, [coords])[0]
            states, outside = rollout.states, rollout.out_of_range
        else:
            states = self.predictor.predict_cycles(context, [coords])[0]
            outside = np.zeros(len(coords), dtype=int)
        # a diverged rollout (an exploratory plan's may be) is recorded clipped
        states = np.clip(np.nan_to_num(states, nan=DIVERGED_COST, posinf=DIVERGED_COST,
                                       neginf=-DIVERGED_COST), -DIVERGED_COST, DIVERGED_COST)
        history = getattr(self.predictor, "history", None)
        initial_states, initial_actions = (history(context) if history is not None else
                                           (context.states[-1:], context.actions[:0]))
        return Plan(
            coords=coords, phase=coords[0, 0] + np.concatenate(
                [[0.0], np.cumsum(np.mod(np.diff(coords[:, 0]), 2 * np.pi))]),
            joint_names=self.joint_names,
            q=np.asarray(self.to_joints(coords), dtype=float).reshape(len(coords), -1),
            command_period=command_period, predicted_states=states,
            predicted_cost=self.objective(states), out_of_range=outside,
            initial_states=initial_states, initial_actions=initial_actions,
            metadata=self._metadata(x, found))

    def _metadata(self, x: np.ndarray, found: dict[str, Any]) -> dict[str, Any]:
        return {
            "search": self.method, "parameters": self.parameters.describe(x),
            "population": self.population, "max_generations": self.generations,
            "rollout_cycles": self.rollout_cycles, "sigma0": SIGMA0,
            **({"elite_fraction": ELITE_FRACTION, "smoothing": CEM_SMOOTHING,
                "min_sigma": CEM_MIN_SIGMA} if self.method == "cem" else {}),
            "out_of_range_cost": self.out_of_range_cost, "entry_factor": self.entry_factor,
            "objective": self.objective.describe(),
            "heading": None if self.heading is None else self.heading.describe(),
            "travel": None if self.travel is None else self.travel.describe(),
            "predictor": (self.predictor.describe() if hasattr(self.predictor, "describe")
                          else {"kind": type(self.predictor).__name__}),
            "seed": self.seed, "episode": found.pop("episode"), "completed": True,
            "start_phase": float(self.parameters.base[0, 0]),
            "timings": {"planning_s": found.pop("planning_s"),
                        "candidates_evaluated": found["model_rollouts"]},
            **found, "software_versions": software_versions(),
        }


@dataclass(frozen=True)
class Predicted:
    """What the model predicts of K candidate cycles, averaged over the contexts.

    values: (K,) Γ plus the out-of-range cost.  headings: (K,) heading change per cycle, rad.
    travels: (K, 2) travel in the rollout's last cycle, m, forward and left; None where the
    predictor does not predict travel."""

    values: np.ndarray
    headings: np.ndarray
    travels: np.ndarray | None


class Leader(NamedTuple):
    """A candidate the search keeps: its vector, its predicted cost (``CycleSearch.costs``),
    heading change per cycle (rad) and travel per cycle ((2,) m, or None)."""

    x: np.ndarray
    cost: float
    heading: float
    travel: np.ndarray | None


def _leader(x: np.ndarray, cost: float, predicted: Predicted, k: int) -> Leader:
    travel = None if predicted.travels is None else predicted.travels[k]
    return Leader(x, float(cost), float(predicted.headings[k]), travel)


def as_contexts(context: Episode | Sequence[Episode]) -> list[Episode]:
    """One context or several as a non-empty list, the one a plan continues first."""
    contexts = [context] if isinstance(context, Episode) else list(context)
    if not contexts:
        raise SearchSpaceError("no context to continue: expected an episode or several")
    return contexts


def _rankable(cost: float) -> float:
    return float(cost) if np.isfinite(cost) else DIVERGED_COST


class CrossEntropy:
    """The cross-entropy method on a box: each generation draws ``population`` candidates from
    N(mean, diag(σ²)), clipped to [``lower``, ``upper``]; the ``ELITE_FRACTION`` of least cost
    (at least 2) move the mean and σ towards their own mean and standard deviation by
    ``CEM_SMOOTHING``, σ no less than ``CEM_MIN_SIGMA``. It starts at ``x0`` with σ ``sigma0``
    on every parameter and draws from ``rng``. The same ask / tell / stop as
    ``cma.CMAEvolutionStrategy``."""

    def __init__(self, x0: np.ndarray, sigma0: float, lower: np.ndarray, upper: np.ndarray,
                 population: int, rng: np.random.Generator) -> None:
        self.mean = np.array(x0, dtype=float)
        self.sigma = np.full(len(self.mean), float(sigma0))
        self.lower, self.upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        self.population, self.rng = int(population), rng
        self.elites = max(2, math.ceil(ELITE_FRACTION * self.population))

    def ask(self) -> list[np.ndarray]:
        """(population,) candidate vectors of the current distribution, inside the box."""
        drawn = self.mean + self.sigma * self.rng.standard_normal((self.population,
                                                                   len(self.mean)))
        return list(np.clip(drawn, self.lower, self.upper))

    def tell(self, candidates: Sequence[np.ndarray], costs: Sequence[float]) -> None:
        """Moves the distribution towards the elites of ``candidates`` by ``costs``."""
        order = np.argsort(np.asarray(costs, dtype=float), kind="stable")[:self.elites]
        elites = np.asarray(candidates, dtype=float)[order]
        self.mean = (1 - CEM_SMOOTHING) * self.mean + CEM_SMOOTHING * elites.mean(axis=0)
        self.sigma = np.maximum((1 - CEM_SMOOTHING) * self.sigma
                                + CEM_SMOOTHING * elites.std(axis=0), CEM_MIN_SIGMA)

    def stop(self) -> bool:
        """Never before the generations run out (CycleSearch counts them)."""
        return False
