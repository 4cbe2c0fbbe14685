import warnings

import numpy as np
import pytest

from planner.episode import Episode
from planner.exceptions import (
    IncompleteCycleWarning,
    OutOfRangeWarning,
    PredictionDivergedError,
    SearchSpaceError,
    ShapeError,
)
from planner.generator import MotionGenerator
from planner.objective import GyroObjective
from planner.rbf import TimeDelayRBF
from planner.search import BruteForce, CrossEntropy, ZoomSearch

EPSILON_PHASE = 0.15
TWO_PI = 2 * np.pi


def plan(predictor, curve, history, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the plans below must stay in range and complete
        generator = MotionGenerator(predictor, curve, epsilon_phase=EPSILON_PHASE, **options)
        return generator, generator.plan_cycle(*history, command_period=0.01, episode=3)


def true_phase_optimum(curve, synthetic) -> float:
    """The per-step phase increment minimising Γ of the true system on the curve (dense grid)."""
    rng = np.random.default_rng(0)
    gamma = GyroObjective()
    steps = np.linspace(0.001, EPSILON_PHASE, 3001)
    costs = []
    for step in steps:
        phi = np.array([1.0, 1.0 + step, 1.0 + 2 * step])
        states = synthetic.bowl_gyro(np.column_stack([phi, curve.g(phi)]), curve, rng)
        costs.append(gamma(states[2:])[0])
    return float(steps[int(np.argmin(costs))])


@pytest.mark.parametrize("optimiser", [BruteForce(), ZoomSearch()])
def test_phase_mode_finds_the_known_best_speed(bowl_rbf, curve, history, optimiser, synthetic):
    best = true_phase_optimum(curve, synthetic)
    _, result = plan(bowl_rbf, curve, history, optimiser=optimiser)
    steps = np.diff(np.concatenate([[0.0], result.phase]))
    np.testing.assert_allclose(np.median(steps), best, atol=0.003)
    assert TWO_PI / (best + 0.003) - 1 <= result.n_steps <= TWO_PI / (best - 0.003)
    # phase mode stays on the learned curve (eq 4.14: ε_r = ε_h = 0)
    np.testing.assert_allclose(result.coords[:, 1:], curve.g(result.coords[:, 0]), atol=1e-12)


@pytest.mark.parametrize("optimiser", [BruteForce(n_phase=16, n_offset=13), CrossEntropy()])
def test_full_mode_finds_the_known_best_offsets(bowl_rbf, curve, history, optimiser,
                                               synthetic):
    _, result = plan(bowl_rbf, curve, history, mode="full", epsilon_offsets=0.3,
                     optimiser=optimiser)
    offsets = result.coords[:, 1:] - curve.g(result.coords[:, 0])
    np.testing.assert_allclose(np.median(offsets, axis=0), synthetic.best_offsets, atol=0.03)
    steps = np.diff(np.concatenate([[0.0], result.phase]))
    np.testing.assert_allclose(np.median(steps), synthetic.best_step, atol=0.01)
    # the true system confirms: almost no "gyro" where the unoptimised curve has plenty
    rng = np.random.default_rng(0)
    planned = synthetic.bowl_gyro(np.vstack([history[1], result.coords]), curve, rng)
    on_curve = np.column_stack([result.coords[:, 0], curve.g(result.coords[:, 0])])
    unoptimised = synthetic.bowl_gyro(np.vstack([history[1], on_curve]), curve, rng)
    gamma = GyroObjective()
    assert gamma(planned[2:]).mean() < 0.05 * gamma(unoptimised[2:]).mean()


def test_phase_strictly_increases_within_the_box_and_completes_one_cycle(bowl_rbf, curve,
                                                                         history):
    _, result = plan(bowl_rbf, curve, history, mode="full", epsilon_offsets=0.3)
    steps = np.diff(np.concatenate([[0.0], result.phase]))
    assert np.all(steps > 0) and np.all(steps <= EPSILON_PHASE + 1e-12)
    assert result.phase[-1] < TWO_PI <= result.phase[-1] + EPSILON_PHASE
    assert np.all((result.coords[:, 0] >= 0) & (result.coords[:, 0] < TWO_PI))
    np.testing.assert_allclose(result.coords[:, 0], np.mod(result.phase, TWO_PI))
    offsets = result.coords[:, 1:] - curve.g(result.coords[:, 0])
    assert np.all(np.abs(offsets) <= 0.3 + 1e-12)
    assert result.metadata["completed"]


def test_min_phase_step_keeps_the_phase_moving(bowl_rbf, curve, history):
    _, result = plan(bowl_rbf, curve, history, min_phase_step=0.1)
    steps = np.diff(np.concatenate([[0.0], result.phase]))
    assert np.all(steps > 0.1) and np.all(steps <= EPSILON_PHASE + 1e-12)
    assert result.metadata["min_phase_step"] == 0.1
    with pytest.raises(SearchSpaceError, match="min_phase_step"):
        MotionGenerator(bowl_rbf, curve, epsilon_phase=0.1, min_phase_step=0.1)


def test_max_phase_change_makes_the_speed_change_gradually(bowl_rbf, curve, history, synthetic):
    best = true_phase_optimum(curve, synthetic)
    generator = MotionGenerator(bowl_rbf, curve, epsilon_phase=EPSILON_PHASE,
                                max_phase_change=0.004)
    result = generator.plan_cycle(*history, command_period=0.01, previous_step=0.01)
    steps = np.diff(np.concatenate([[result.metadata["start_phase"]], result.phase]))
    assert abs(steps[0] - 0.01) <= 0.004 + 1e-12
    assert np.all(np.abs(np.diff(steps)) <= 0.004 + 1e-12)
    assert abs(np.median(steps) - best) < 0.01  # it still gets to the best speed
    assert result.metadata["max_phase_change"] == 0.004
    assert result.metadata["previous_step"] == 0.01
    assert np.all(np.isfinite(generator.resolve(result, ZoomSearch())))
    _, free = plan(bowl_rbf, curve, history)  # without it the first step jumps to the best
    assert abs(free.phase[0] - free.metadata["start_phase"] - best) < 0.01 < best - 0.014
    with pytest.raises(SearchSpaceError, match="max_phase_change"):
        MotionGenerator(bowl_rbf, curve, epsilon_phase=0.1, max_phase_change=0.0)


def test_out_of_range_cost_keeps_the_plan_inside_the_training_data(curve, history, synthetic):
    # recorded offsets reach 0.04 only: the system's best offsets (0.1, −0.05) lie outside them
    rng = np.random.default_rng(5)
    episodes = []
    for _ in range(3):
        actions = synthetic.random_actions(rng, 800, curve, max_offset=0.04, smooth=False)
        episodes.append(Episode(synthetic.bowl_gyro(actions, curve, rng, noise=0.001), actions))
    narrow = TimeDelayRBF(max_kernels=300, seed=0).fit(episodes)

    def planned(cost):
        generator = MotionGenerator(narrow, curve, epsilon_phase=EPSILON_PHASE, mode="full",
                                    epsilon_offsets=0.3, out_of_range_cost=cost)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OutOfRangeWarning)
            return generator.plan_cycle(*history, command_period=0.01)

    free, bounded = planned(0.0), planned(10.0)
    assert np.count_nonzero(free.out_of_range) > 0.5 * free.n_steps
    assert np.count_nonzero(bounded.out_of_range) < 0.1 * bounded.n_steps
    assert bounded.metadata["out_of_range_cost"] == 10.0
    # the recorded cost is Γ of the prediction, without the penalty
    np.testing.assert_allclose(bounded.predicted_cost,
                               GyroObjective()(bounded.predicted_states), rtol=1e-12)
    with pytest.raises(SearchSpaceError, match="out_of_range_cost"):
        MotionGenerator(narrow, curve, epsilon_phase=0.1, out_of_range_cost=-1.0)


@pytest.mark.parametrize(("mode", "fast", "reference"), [
    ("phase", ZoomSearch(), BruteForce(n_phase=64)),
    ("full", CrossEntropy(), BruteForce(n_phase=16, n_offset=11)),
])
def test_fast_optimiser_reaches_at_least_the_brute_force_objective(bowl_rbf, curve, history,
                                                                   mode, fast, reference):
    generator, result = plan(bowl_rbf, curve, history, mode=mode, epsilon_offsets=0.3,
                             optimiser=reference)
    # the reference re-solving its own plan's steps reproduces the plan's costs
    np.testing.assert_allclose(generator.resolve(result, reference), result.predicted_cost,
                               rtol=1e-9)
    assert generator.resolve(result, fast).sum() <= result.predicted_cost.sum() * (1 + 1e-6)


class HyperCurve:
    """A 5-D closed curve: [φ, r, h1, h2, h3] driving 4 joints."""

    joint_names = ("right_hip_pitch", "right_knee", "left_hip_pitch", "left_knee")

    def g(self, phi):
        phi = np.asarray(phi, dtype=float)
        return np.column_stack([1 + 0.3 * np.cos(2 * phi), 0.2 * np.sin(phi),
                                0.1 * np.cos(3 * phi), 0.05 * np.sin(2 * phi)])

    def to_joints(self, coords):
        return np.tanh(coords[:, 1:5] * np.cos(coords[:, :1]))


def test_phase_mode_works_on_hyperdimensional_embeddings(curve, synthetic):
    hyper = HyperCurve()
    rng = np.random.default_rng(5)
    episodes = []
    for _ in range(3):
        actions = synthetic.random_actions(rng, 1200, curve)
        coords = np.column_stack([actions[:, 0], hyper.g(actions[:, 0])])
        episodes.append(Episode(synthetic.bowl_gyro(actions, curve, rng), coords))
    phase_only = TimeDelayRBF(max_kernels=200, action_columns=(0,)).fit(episodes)  # eq 6.11
    history = np.zeros((2, 3)), np.column_stack([[0.0], hyper.g(np.zeros(1))])
    _, result = plan(phase_only, hyper, history)
    assert result.coords.shape[1] == 5 and result.q.shape == (result.n_steps, 4)
    np.testing.assert_allclose(result.coords[:, 1:], hyper.g(result.coords[:, 0]), atol=1e-12)
    steps = np.diff(np.concatenate([[0.0], result.phase]))
    np.testing.assert_allclose(np.median(steps), synthetic.best_step, atol=0.006)


def test_metadata_records_how_the_plan_was_made(bowl_rbf, curve, history):
    _, result = plan(bowl_rbf, curve, history, mode="full", epsilon_offsets=(0.3, 0.2), seed=9)
    meta = result.metadata
    assert meta["mode"] == "full" and meta["search_dims"] == 3
    assert meta["optimiser"]["name"] == "cross_entropy"
    assert meta["epsilon_phase"] == EPSILON_PHASE and meta["epsilon_offsets"] == [0.3, 0.2]
    assert meta["objective"]["weights"] == [1.0, 1.0, 2.0]
    assert meta["predictor"]["kind"] == "TimeDelayRBF"
    assert (meta["seed"], meta["scale"], meta["episode"]) == (9, 1.0, 3)
    assert meta["timings"]["planning_s"] > 0 and meta["timings"]["candidates_evaluated"] > 0
    assert "numpy" in meta["software_versions"]


def test_out_of_range_history_and_short_step_limits_are_reported(bowl_rbf, curve, history):
    generator = MotionGenerator(bowl_rbf, curve, epsilon_phase=EPSILON_PHASE)
    with pytest.warns(OutOfRangeWarning, match="planned actions"):
        result = generator.plan_cycle(np.full((2, 3), 50.0), history[1], 0.01, max_steps=5)
    assert result.out_of_range[0] > 0
    with pytest.warns(IncompleteCycleWarning, match="after 5 steps"):
        result = generator.plan_cycle(*history, 0.01, max_steps=5)
    assert result.n_steps == 5 and not result.metadata["completed"]


def test_inconsistent_settings_are_rejected(bowl_rbf, curve):
    with pytest.raises(SearchSpaceError, match="mode"):
        MotionGenerator(bowl_rbf, curve, epsilon_phase=0.1, mode="3d")
    with pytest.raises(SearchSpaceError, match="ε_φ"):
        MotionGenerator(bowl_rbf, curve, epsilon_phase=7.0)
    with pytest.raises(ShapeError, match="coordinates"):
        MotionGenerator(bowl_rbf, HyperCurve(), epsilon_phase=0.1)


@pytest.mark.parametrize("optimiser", [BruteForce(), ZoomSearch(), CrossEntropy()])
def test_a_diverged_rollout_is_refused_with_a_typed_error(bowl_episodes, curve, history,
                                                          optimiser):
    # Kernel weights past float range: every prediction, and so every candidate's cost, is
    # inf or NaN, as when a predictor's rollout over a cycle has blown up.
    diverged = TimeDelayRBF(max_kernels=600, seed=3).fit(bowl_episodes)
    diverged.weights = diverged.weights * 1e308
    generator = MotionGenerator(diverged, curve, epsilon_phase=EPSILON_PHASE,
                                optimiser=optimiser)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the overflow itself
        with pytest.raises(PredictionDivergedError, match="diverged at step 0"):
            generator.plan_cycle(*history, command_period=0.01)


def test_a_diverged_candidate_never_wins_over_a_finite_one(bowl_rbf, curve, history):
    generator = MotionGenerator(bowl_rbf, curve, epsilon_phase=EPSILON_PHASE)
    cost = generator.step_cost(*history)
    candidates = np.array([[0.05], [0.10]])
    finite = cost(candidates)
    assert np.all(np.isfinite(finite))
    poisoned = generator.step_cost(history[0] * np.array([np.nan]), history[1])(candidates)
    assert np.all(poisoned == np.inf)
