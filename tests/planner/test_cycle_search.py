"""CMA-ES and the cross-entropy method over a cycle's parameters find the cycle of least
predicted Γ."""

import numpy as np
import pytest

from planner.cycle_parameters import CycleParameterisation
from planner.cycle_predictor import RolloutCyclePredictor
from planner.cycle_search import CEM_MIN_SIGMA, CrossEntropy, CycleSearch
from planner.episode import Episode
from planner.exceptions import PredictionDivergedError, SearchSpaceError
from planner.objective import GyroObjective, HeadingChangeCost
from planner.travel import TravelCost

TWO_PI = 2 * np.pi


class KnownMinimum:
    """A CyclePredictor whose "gyro" is zero only for a cycle of ``best_steps`` commands at an
    even tempo, ``shift`` above the base in r: (steps − best) / best, the phase step's spread,
    and r's offset from base r + shift."""

    def __init__(self, base_r, best_steps: int, shift: float) -> None:
        self.base_r, self.best_steps, self.shift = base_r, best_steps, shift
        self.calls = 0

    def predict_cycles(self, context, cycles):
        self.calls += 1
        out = []
        for cycle in cycles:
            steps = np.mod(np.diff(cycle[:, 0], append=cycle[0, 0]), TWO_PI)
            spread = (steps - TWO_PI / len(cycle)) * len(cycle)
            offset = cycle[:, 1] - self.base_r(cycle[:, 0]) - self.shift
            out.append(np.column_stack([np.full(len(cycle), (len(cycle) - self.best_steps)
                                                / self.best_steps), spread, offset]))
        return out


def _even_cycle(curve, steps: int) -> np.ndarray:
    phi = TWO_PI * np.arange(steps) / steps
    return np.column_stack([phi, curve.g(phi)])


def test_the_search_finds_a_known_minimum(curve):
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 60, 100, rate_knots=4, offset_knots=4,
                                       offset_bounds=0.5)
    predictor = KnownMinimum(lambda phi: curve.g(phi)[:, 0], 75, 0.1)
    search = CycleSearch(predictor, parameters, GyroObjective(), curve.to_joints,
                         curve.joint_names, population=12, generations=100, rollout_cycles=1,
                         seed=3)
    context = Episode(np.zeros((5, 3)), base[:5])
    plan = search.plan(context, 0.01, episode=4)
    assert abs(plan.n_steps - 75) <= 1
    np.testing.assert_allclose(plan.coords[:, 1] - curve.g(plan.coords[:, 0])[:, 0], 0.1,
                               atol=0.02)
    meta = plan.metadata
    assert meta["best_predicted_cost"] < 1e-3 < meta["zero_predicted_cost"]
    assert meta["model_rollouts"] == 1 + 12 * meta["generations"] and meta["generations"] == 100
    assert meta["model_steps"] > meta["model_rollouts"] * 40
    assert meta["episode"] == 4 and meta["timings"]["planning_s"] > 0
    assert meta["parameters"]["steps"] == plan.n_steps
    np.testing.assert_allclose(plan.q, curve.to_joints(plan.coords))
    assert np.all(np.diff(plan.phase) > 0)
    # seeded: the same search again finds the same plan
    again = CycleSearch(predictor, parameters, GyroObjective(), curve.to_joints,
                        curve.joint_names, population=12, generations=100, rollout_cycles=1,
                        seed=3).plan(context, 0.01)
    np.testing.assert_array_equal(again.coords, plan.coords)


def test_the_search_on_a_learned_model_finds_its_best_step_and_offsets(curve, bowl_rbf,
                                                                       synthetic):
    """``bowl_gyro`` is calm at a phase step of ``best_step`` ≈ 2π / 90 with the action
    ``best_offsets`` off the curve: the search on the fitted RBF's rollouts, continued from two
    recorded cycles of the base (as the loop continues from its last episode), finds both."""
    base = _even_cycle(curve, 70)
    recorded = np.vstack([base, base])
    context = Episode(synthetic.bowl_gyro(recorded, curve, np.random.default_rng(5)), recorded)
    parameters = CycleParameterisation(base, 50, 70, 110, rate_knots=0, offset_knots=3,
                                       offset_bounds=0.3)
    search = CycleSearch(RolloutCyclePredictor(bowl_rbf), parameters, GyroObjective(),
                         curve.to_joints, curve.joint_names, population=10, generations=25,
                         rollout_cycles=1, seed=1)
    plan = search.plan(context, 0.01)
    assert abs(plan.n_steps - TWO_PI / synthetic.best_step) <= 8
    offsets = plan.coords[:, 1:] - curve.g(plan.coords[:, 0])
    np.testing.assert_allclose(np.median(offsets, axis=0), synthetic.best_offsets, atol=0.05)
    assert plan.metadata["best_predicted_cost"] < 0.2 * plan.metadata["zero_predicted_cost"]
    # the plan's predicted states are its own rollout from the context
    direct = bowl_rbf.rollout(*RolloutCyclePredictor(bowl_rbf).history(context), plan.coords,
                              warn=False)
    np.testing.assert_allclose(plan.predicted_states, direct.states, atol=1e-6)


def test_a_warm_start_is_kept_when_nothing_beats_it(curve):
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 60, 100, rate_knots=4)
    predictor = KnownMinimum(lambda phi: curve.g(phi)[:, 0], 100, 0.0)
    search = CycleSearch(predictor, parameters, GyroObjective(), curve.to_joints,
                         curve.joint_names, population=4, generations=1, rollout_cycles=1)
    start = np.array([1.0, 0, 0, 0, 0])
    plan = search.plan(Episode(np.zeros((3, 3)), base[:3]), 0.01, start=start)
    assert plan.n_steps == 100 and plan.metadata["start_predicted_cost"] == pytest.approx(0)
    assert plan.metadata["model_rollouts"] == 2 + 4  # the start, the zero vector, one generation


def test_diverged_rollouts_and_bad_settings_raise(curve):
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 60, 100)

    class Diverging:
        def predict_cycles(self, context, cycles):
            return [np.full((len(c), 3), np.nan) for c in cycles]

    search = CycleSearch(Diverging(), parameters, GyroObjective(), curve.to_joints,
                         curve.joint_names, population=4, generations=2)
    with pytest.raises(PredictionDivergedError, match="diverged for all 9 candidate cycles"):
        search.plan(Episode(np.zeros((3, 3)), base[:3]), 0.01)
    with pytest.raises(SearchSpaceError, match="population 1"):
        CycleSearch(Diverging(), parameters, GyroObjective(), curve.to_joints,
                    curve.joint_names, population=1)
    with pytest.raises(SearchSpaceError, match="search method 'nelder-mead', expected one of"):
        CycleSearch(Diverging(), parameters, GyroObjective(), curve.to_joints,
                    curve.joint_names, method="nelder-mead")
    with pytest.raises(SearchSpaceError, match="not a CyclePredictor"):
        CycleSearch(object(), parameters, GyroObjective(), curve.to_joints, curve.joint_names)


def test_a_model_that_does_not_reproduce_the_cycle_just_run_explores_instead(curve):
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 60, 100, rate_knots=4)
    predictor = KnownMinimum(lambda phi: curve.g(phi)[:, 0], 75, 0.0)
    search = CycleSearch(predictor, parameters, GyroObjective(), curve.to_joints,
                         curve.joint_names, population=4, generations=1, rollout_cycles=1,
                         seed=2)
    context = Episode(np.zeros((3, 3)), base[:3])
    predicted = (60 - 75) ** 2 / 75 ** 2  # KnownMinimum's Γ of the base: its duration term
    trusted = search.plan(context, 0.01, reference=(base, 3 * predicted))
    assert "untrusted" not in trusted.metadata and trusted.metadata["model_rollouts"] == 1 + 4
    for measured in (predicted / 11, 11 * predicted):
        explored = search.plan(context, 0.01, reference=(base, measured))
        meta = explored.metadata
        assert "cannot" not in meta["untrusted"] and f"{measured:.3g}" in meta["untrusted"]
        assert meta["model_rollouts"] == 1 and meta["generations"] == 0
        # a seeded draw around the start (here the zero vector): a cycle other than the base
        vector = np.array(meta["parameters"]["vector"])
        assert 0 < np.abs(vector).max() <= 1 and not np.allclose(explored.coords[:5], base[:5])
        np.testing.assert_array_equal(
            vector, search.plan(context, 0.01, reference=(base, measured)).metadata[
                "parameters"]["vector"])


class ContextMinimum(KnownMinimum):
    """``KnownMinimum`` whose best duration is 60 commands plus the context's rows: the same
    candidates cost differently from different starts."""

    def __init__(self, base_r) -> None:
        super().__init__(base_r, 0, 0.0)

    def predict_cycles(self, context, cycles):
        self.best_steps = 60 + len(context)
        return super().predict_cycles(context, cycles)


def test_a_candidate_is_judged_by_its_mean_cost_over_the_contexts(curve):
    """From a context of 10 rows the best cycle has 70 commands, from one of 30, 90: judged
    from both, the least mean cost is near 80 (the mean of two parabolas), and the plan
    continues the first context."""
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 80, 120, rate_knots=0)
    search = CycleSearch(ContextMinimum(lambda phi: curve.g(phi)[:, 0]), parameters,
                         GyroObjective(), curve.to_joints, curve.joint_names, population=8,
                         generations=30, rollout_cycles=1, seed=0)
    near, far = (Episode(np.full((rows, 3), float(rows)), np.tile(base[:1], (rows, 1)))
                 for rows in (10, 30))
    alone = search.plan(near, 0.01)
    both = search.plan([near, far], 0.01)
    assert abs(alone.n_steps - 70) <= 1 and abs(both.n_steps - 80) <= 2
    assert alone.metadata["contexts"] == 1 and both.metadata["contexts"] == 2
    assert both.metadata["model_steps"] > 2 * both.metadata["model_rollouts"] * 40
    np.testing.assert_array_equal(both.initial_states, near.states[-1:])
    with pytest.raises(SearchSpaceError, match="no context"):
        search.plan([], 0.01)


class FallsWhenEnteredFast(KnownMinimum):
    """An ``EntryCyclePredictor``: steady cycles cost 1 + the ``KnownMinimum``'s squares (least
    at ``best_steps`` commands), and entering one from rest costs 1 where it has at least
    ``safe_steps`` commands and 25 (a fall) where it has fewer (all of them: ``safe_steps``
    None)."""

    def __init__(self, base_r, best_steps: int, safe_steps: int | None) -> None:
        super().__init__(base_r, best_steps, 0.0)
        self.safe_steps = safe_steps
        self.entries = 0

    def predict_cycles(self, context, cycles):
        return [np.column_stack([np.sqrt(1 + p[:, 0] ** 2), p[:, 1:]])
                for p in super().predict_cycles(context, cycles)]

    def predict_entries(self, context, cycles):
        self.entries += len(cycles)
        return [np.tile([1.0 if self.safe_steps is not None and len(c) >= self.safe_steps
                         else 5.0, 0.0, 0.0], (len(c), 1)) for c in cycles]


def test_a_plan_predicted_to_fall_on_entering_its_cycle_gives_way_to_a_leader_that_does_not(
        curve):
    """The steady best has 60 commands, but entered from rest a cycle under 75 falls: with
    the entry checked the plan is the best of the search's leaders that does not (the zero
    vector has the nominal 80), each entry predicted once; where every entry falls, the
    steady best is kept and said to fall."""
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 80, 120, rate_knots=0)
    context = Episode(np.zeros((5, 3)), np.tile(base[:1], (5, 1)))

    def plan(safe_steps, entry_factor):
        model = FallsWhenEnteredFast(lambda phi: curve.g(phi)[:, 0], 60, safe_steps)
        search = CycleSearch(model, parameters, GyroObjective(), curve.to_joints,
                             curve.joint_names, population=8, generations=15,
                             rollout_cycles=1, entry_factor=entry_factor, seed=0)
        return search.plan(context, 0.01), model

    unchecked, model = plan(75, None)
    assert abs(unchecked.n_steps - 60) <= 1 and model.entries == 0
    assert unchecked.metadata["entry_checked"] is False
    checked, model = plan(75, 4.0)
    meta = checked.metadata
    assert 75 <= checked.n_steps <= 80 and meta["entry_checked"] is True
    assert meta["entry_predicted_cost"] == pytest.approx(1.0)
    # the leaders: the zero vector (the start) and the best of each of 15 generations
    assert meta["entry_falls_predicted"] >= 1 and model.entries == 1 + 15
    assert meta["entries_predicted"] == meta["entry_falls_predicted"] + 1
    falls, model = plan(None, 4.0)
    assert falls.n_steps == unchecked.n_steps and model.entries == 1 + 15
    assert falls.metadata["entry_falls_predicted"] == falls.metadata["entries_predicted"] == 16
    with pytest.raises(SearchSpaceError, match="entry_factor is 0"):
        CycleSearch(model, parameters, GyroObjective(), curve.to_joints, curve.joint_names,
                    entry_factor=0.0)


def _minimise(x0, cost, *, population=16, generations=60, seed=0):
    """CrossEntropy on [−1, 1]^d from ``x0``: every candidate it asked for, and its mean."""
    dim = len(x0)
    method = CrossEntropy(np.asarray(x0, dtype=float), 0.3, -np.ones(dim), np.ones(dim),
                          population, np.random.default_rng(seed))
    asked = []
    for _ in range(generations):
        candidates = method.ask()
        asked.extend(candidates)
        method.tell(candidates, [cost(c) for c in candidates])
    return np.array(asked), method.mean


def test_the_cross_entropy_method_finds_a_bounded_minimum_within_the_box_repeatably():
    # a shifted, tilted bowl whose minimum lies outside the box in its last coordinate: the
    # box's minimum is at that coordinate's bound
    centre = np.array([0.4, -0.6, 0.1, 1.5])
    tilt = np.diag([1.0, 4.0, 0.5, 1.0])

    def cost(x):
        return float((x - centre) @ tilt @ (x - centre))

    asked, mean = _minimise(np.zeros(4), cost)
    np.testing.assert_allclose(mean, [0.4, -0.6, 0.1, 1.0], atol=0.03)
    assert asked.shape == (16 * 60, 4)
    assert np.all(asked >= -1) and np.all(asked <= 1) and np.any(asked[:, 3] == 1.0)
    again_asked, again_mean = _minimise(np.zeros(4), cost)
    np.testing.assert_array_equal(again_asked, asked)
    np.testing.assert_array_equal(again_mean, mean)
    other_asked, _ = _minimise(np.zeros(4), cost, seed=1)
    assert not np.array_equal(other_asked, asked)


def test_the_cross_entropy_method_keeps_sampling_once_converged():
    asked, mean = _minimise(np.full(3, 0.5), lambda x: float(np.sum(x ** 2)), generations=200)
    np.testing.assert_allclose(mean, 0.0, atol=0.02)
    spread = asked[-16:].std(axis=0)
    assert np.all(spread > 0.2 * CEM_MIN_SIGMA) and np.all(spread < 5 * CEM_MIN_SIGMA)


def test_the_cycle_search_by_the_cross_entropy_method_finds_a_known_minimum(curve):
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 60, 100, rate_knots=4, offset_knots=4,
                                       offset_bounds=0.5)
    predictor = KnownMinimum(lambda phi: curve.g(phi)[:, 0], 75, 0.1)

    def search(seed):
        return CycleSearch(predictor, parameters, GyroObjective(), curve.to_joints,
                           curve.joint_names, method="cem", population=12, generations=100,
                           rollout_cycles=1, seed=seed)

    context = Episode(np.zeros((5, 3)), base[:5])
    plan = search(3).plan(context, 0.01)
    assert abs(plan.n_steps - 75) <= 1
    np.testing.assert_allclose(plan.coords[:, 1] - curve.g(plan.coords[:, 0])[:, 0], 0.1,
                               atol=0.03)
    meta = plan.metadata
    assert meta["search"] == "cem" and meta["elite_fraction"] == pytest.approx(0.25)
    assert meta["best_predicted_cost"] < 1e-3 < meta["zero_predicted_cost"]
    assert meta["model_rollouts"] == 1 + 12 * 100 and meta["generations"] == 100
    np.testing.assert_array_equal(search(3).plan(context, 0.01).coords, plan.coords)


class TurnsWhenSlow:
    """A CyclePredictor whose Γ is least at ``calm_steps`` commands, where the robot also
    turns: a steady yaw rate of 0.05 rad/s × (steps − 60) / 40, none at the nominal 60."""

    def __init__(self, calm_steps: int) -> None:
        self.calm_steps = calm_steps

    @staticmethod
    def yaw_rate(steps: int) -> float:
        return 0.05 * (steps - 60) / 40

    def predict_cycles(self, context, cycles):
        return [np.column_stack([np.full(len(c), (len(c) - self.calm_steps) / self.calm_steps),
                                 np.zeros(len(c)), np.full(len(c), self.yaw_rate(len(c)))])
                for c in cycles]


def test_a_heading_cost_keeps_the_search_from_a_cycle_that_turns(curve):
    """Γ alone picks the turning cycle of 75 commands; weighted by 10⁴ per rad², the heading
    change against the zero vector's (60 commands, no turn) costs more than Γ gains there, and
    the plan stays near 60 commands. The metadata gives the term apart from Γ."""
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 60, 100, rate_knots=0)
    context = Episode(np.zeros((5, 3)), base[:5])
    plans = {}
    for weight in (None, 1e4):
        heading = None if weight is None else HeadingChangeCost(weight)
        plans[weight] = CycleSearch(TurnsWhenSlow(75), parameters, GyroObjective(),
                                    curve.to_joints, curve.joint_names, population=8,
                                    generations=30, rollout_cycles=1, heading=heading,
                                    seed=2).plan(context, 0.01)
    unweighted, weighted = plans[None], plans[1e4]
    assert unweighted.n_steps >= 72
    assert 60 <= weighted.n_steps <= 63
    meta = weighted.metadata
    steps = weighted.n_steps
    turn = TurnsWhenSlow.yaw_rate(steps) * steps * 0.01
    assert meta["predicted_heading_change"] == pytest.approx(turn)
    assert meta["zero_predicted_heading_change"] == pytest.approx(0.0)
    assert meta["heading_cost"] == pytest.approx(1e4 * turn**2)
    gamma = float(np.mean(GyroObjective()(weighted.predicted_states)))
    assert meta["best_predicted_cost"] == pytest.approx(gamma + meta["heading_cost"])
    assert meta["heading"] == {"kind": "HeadingChangeCost", "weight": 1e4, "column": 2}
    assert unweighted.metadata["heading"] is None
    assert unweighted.metadata["heading_cost"] == 0.0
    assert unweighted.metadata["predicted_heading_change"] > 0.01


class DivergesAtNominal(TurnsWhenSlow):
    """``TurnsWhenSlow`` whose rollout of the 60-command cycle (the zero vector's) diverges."""

    def predict_cycles(self, context, cycles):
        return [np.full_like(s, np.nan) if len(s) == 60 else s
                for s in super().predict_cycles(context, cycles)]


def test_without_the_zero_vectors_heading_the_search_ranks_by_gamma_alone(curve):
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 60, 100, rate_knots=0)
    plan = CycleSearch(DivergesAtNominal(75), parameters, GyroObjective(), curve.to_joints,
                       curve.joint_names, population=8, generations=30, rollout_cycles=1,
                       heading=HeadingChangeCost(1e4), seed=2).plan(
        Episode(np.zeros((5, 3)), base[:5]), 0.01)
    assert plan.n_steps >= 72
    assert np.isnan(plan.metadata["zero_predicted_heading_change"])
    assert plan.metadata["heading_cost"] == 0.0


class StandsWhenSlow:
    """A ``TravelReportingCyclePredictor`` whose Γ is least at ``calm_steps`` commands a
    cycle, where the robot also travels least: 0.05 m per cycle at the nominal 60 commands,
    falling to 0 at ``calm_steps``; the same from every context. Each candidate arrives tiled
    over ``repeats`` cycles."""

    def __init__(self, calm_steps: int, repeats: int) -> None:
        self.calm_steps, self.repeats = calm_steps, repeats

    def travel(self, steps: int) -> float:
        return 0.05 * max(0.0, (self.calm_steps - steps) / (self.calm_steps - 60))

    def predict_cycles(self, context, cycles):
        return [np.column_stack([np.full(len(c), (len(c) / self.repeats - self.calm_steps)
                                         / self.calm_steps), np.zeros((len(c), 2))])
                for c in cycles]

    def predict_cycles_from(self, contexts, cycles):
        return [self.predict_cycles(c, cycles) for c in contexts]

    def predict_cycles_travelled(self, contexts, cycles):
        # a steady walk: the trunk moves on evenly, command by command
        paths = [np.outer(np.arange(1, len(c) + 1), [self.travel(len(c) / self.repeats)
                                                      * self.repeats / len(c), 0.0])
                 for c in cycles]
        return [(self.predict_cycles(c, cycles), paths) for c in contexts]


def test_a_travel_cost_keeps_the_search_from_a_cycle_that_stands(curve):
    """Γ alone picks the cycle of 75 commands, where the robot stands; with the travel cost
    against a commanded 0.05 m per cycle, the shortfall costs more than Γ gains there and the
    plan stays near 60 commands, where it travels what it commands. The metadata gives the
    term, the predicted travel and the zero vector's apart from Γ."""
    base = _even_cycle(curve, 60)
    parameters = CycleParameterisation(base, 40, 60, 100, rate_knots=0)
    context = Episode(np.zeros((5, 3)), base[:5])
    predictor = StandsWhenSlow(75, repeats=2)
    plans = {}
    for weight in (None, 50.0):
        travel = None if weight is None else TravelCost(weight, np.array([0.05, 0.0]))
        plans[weight] = CycleSearch(predictor, parameters, GyroObjective(), curve.to_joints,
                                    curve.joint_names, population=8, generations=30,
                                    rollout_cycles=2, travel=travel, seed=2).plan(context, 0.01)
    alone, kept = plans[None], plans[50.0]
    assert alone.n_steps >= 72
    assert kept.n_steps <= 64
    meta = kept.metadata
    travelled = predictor.travel(kept.n_steps)
    assert meta["predicted_travel_m_per_cycle"] == pytest.approx([travelled, 0.0])
    assert meta["zero_predicted_travel_m_per_cycle"] == pytest.approx([0.05, 0.0])
    zero_gamma = GyroObjective()(np.array([[(60 - 75) / 75, 0.0, 0.0]]))[0]
    shortfall = 1 - travelled / 0.05
    assert meta["travel_cost"] == pytest.approx(50.0 * zero_gamma * shortfall**2)
    gamma = GyroObjective()(np.array([[(kept.n_steps - 75) / 75, 0.0, 0.0]]))[0]
    assert meta["best_predicted_cost"] == pytest.approx(gamma + meta["travel_cost"])
    assert meta["travel"]["kind"] == "TravelCost"
    assert alone.metadata["travel"] is None and alone.metadata["travel_cost"] == 0.0
