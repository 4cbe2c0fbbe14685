"""The physics predictor on runs of the real runner: its whole-cycle predictions against what
the robot reported (and a wrong model's), its decoder, its residual, in the learning loop."""

from __future__ import annotations

import numpy as np
import pytest

from hoap2_description.walk import slice_log
from planner.config import LearningConfig
from planner.exceptions import InvalidEpisodeError, LearningError, NotFittedError
from planner.physics_model import PhysicsModel, PhysicsParameters
from planner.physics_predictor import PhysicsPredictor, runner_decoder, runner_entry_decoder

CYCLES = 4  # the runs' cycles (the conftest's reference_gait_runs)


@pytest.fixture(scope="module")
def nominal(reference_gait_runs):
    return reference_gait_runs("sim", (0.6, 0.8))


def closed_loop_errors(predictor: PhysicsPredictor, run, cycles: int = CYCLES):
    """(cycles, 3) RMS gyro error of each recorded cycle predicted from its start (through
    ``predict_cycles`` from the episode so far), and (cycles, 3) the gyro's own RMS."""
    start, length = run.log.metadata["cycle_start"], run.log.metadata["cycle_length"]
    errors, signals = [], []
    for cycle in range(1, cycles):
        context_rows = cycle * length  # the context ends one row before the cycle's start
        context = type(run.episode)(run.episode.states[:context_rows],
                                    run.episode.actions[:context_rows],
                                    run.episode.state_names)
        predicted = predictor.predict_cycles(context, [run.coords])[0]
        begin = start + context_rows
        measured = run.log.gyro[begin:begin + length]
        errors.append(np.sqrt(np.mean((predicted - measured) ** 2, axis=0)))
        signals.append(np.sqrt(np.mean(measured**2, axis=0)))
    return np.array(errors), np.array(signals)


def fitted(runs, runner, parameters: PhysicsParameters | None = None) -> PhysicsPredictor:
    predictor = PhysicsPredictor(PhysicsModel(parameters=parameters), identify=False)
    return predictor.fit([(r.log, r.episode) for r in runs],
                         runner_decoder(runner, runs[-1].subspace))


def test_predict_cycles_predicts_the_recorded_gyro_and_a_wrong_model_does_not(nominal):
    run = nominal.runs[1]
    right = closed_loop_errors(fitted(nominal.runs, nominal.runner), run)
    wrong = closed_loop_errors(fitted(nominal.runs, nominal.runner, PhysicsParameters(
        friction=0.4, stiffness_scale=0.4, damping_scale=0.4, delay_periods=2)), run)
    bound = 0.5 * right[1].mean(axis=0)
    assert np.all(right[0].mean(axis=0) < bound)
    assert np.any(wrong[0].mean(axis=0) > bound)
    assert wrong[0].mean() > 1.5 * right[0].mean()


def test_decoder_gives_the_runners_targets(nominal):
    run = nominal.runs[1]
    decoded = runner_decoder(nominal.runner, run.subspace)(run.coords)
    start = run.log.metadata["cycle_start"]
    assert np.allclose(decoded, run.log.q_cmd[start:start + len(run.coords)])


def test_entries_predict_the_recorded_first_cycle_entered_from_rest(nominal):
    """``predict_entries``: the run's hold, blend and first cycle (``runner_entry_decoder``,
    the runner's commands) rolled out from rest predict the first cycle's gyro as the
    cycles' predictions do theirs; without ``decode_entry`` it cannot."""
    run = nominal.runs[1]
    start, length = run.log.metadata["cycle_start"], run.log.metadata["cycle_length"]
    entry = runner_entry_decoder(nominal.runner, run.subspace)(run.coords)
    np.testing.assert_array_equal(entry, run.log.q_cmd[:start + length])
    predictor = PhysicsPredictor(PhysicsModel(), identify=False).fit(
        [(r.log, r.episode) for r in nominal.runs],
        runner_decoder(nominal.runner, run.subspace), runner_entry_decoder(nominal.runner,
                                                                           run.subspace))
    predicted = predictor.predict_entries(run.episode, [run.coords, run.coords[::2].copy()])
    width = run.episode.states.shape[1]  # the context's columns
    assert [p.shape for p in predicted] == [(length, width), (len(run.coords[::2]), width)]
    measured = run.log.gyro[start:start + length]
    error = np.sqrt(np.mean((predicted[0][:, :3] - measured) ** 2, axis=0))
    assert np.all(error < 0.5 * np.sqrt(np.mean(measured**2, axis=0)))
    with pytest.raises(NotFittedError, match="decode_entry"):
        fitted(nominal.runs, nominal.runner).predict_entries(run.episode, [run.coords])


def test_predictions_from_several_contexts_decode_each_candidate_once(nominal):
    """``predict_cycles_from`` gives, for each context, what ``predict_cycles`` gives from it,
    and decodes the candidates once for all of them."""
    run = nominal.runs[1]
    predictor = fitted(nominal.runs, nominal.runner)
    length = run.log.metadata["cycle_length"]
    contexts = [type(run.episode)(run.episode.states[:k * length],
                                  run.episode.actions[:k * length], run.episode.state_names)
                for k in (2, 1)]
    candidates = [run.coords, run.coords[::-1].copy()]
    pool, decoded = predictor.decode_pool.map, []
    predictor.decode_pool.map = lambda decode, cycles: decoded.append(len(cycles)) or pool(
        decode, cycles)
    together = predictor.predict_cycles_from(contexts, candidates)
    assert decoded == [2]
    for context, predicted in zip(contexts, together, strict=True):
        for one, alone in zip(predicted, predictor.predict_cycles(context, candidates),
                              strict=True):
            np.testing.assert_array_equal(one, alone)
    # the two starts are not the same state: their predictions differ
    assert not np.allclose(together[0][0], together[1][0])


def test_the_travel_predicted_over_a_cycle_is_the_trunks_on_the_robot(nominal):
    """``predict_cycles_travelled``: its readings are ``predict_cycles``'s, and the trunk's
    travel the model predicts over each recorded cycle, from its start, is the simulator's
    (the truth's trunk pose, in the heading at the cycle's start); the cycle run backwards is
    predicted to travel backwards."""
    from scipy.spatial.transform import Rotation

    run = nominal.runs[1]
    predictor = fitted(nominal.runs, nominal.runner)
    start, length = run.log.metadata["cycle_start"], run.log.metadata["cycle_length"]
    predicted, measured = [], []
    for cycle in range(1, CYCLES):
        rows = cycle * length
        context = type(run.episode)(run.episode.states[:rows], run.episode.actions[:rows],
                                    run.episode.state_names)
        (readings, paths), = predictor.predict_cycles_travelled(
            [context], [run.coords, run.coords[::-1].copy()])
        assert [p.shape for p in paths] == [(length, 2)] * 2
        travel = np.array([p[-1] for p in paths])
        np.testing.assert_array_equal(readings[0],
                                      predictor.predict_cycles(context, [run.coords])[0])
        pose = run.truth.base_pose[start + rows - 1], run.truth.base_pose[start + rows - 1 + length]
        heading = Rotation.from_quat(pose[0][3:]).as_euler("ZYX")[0]
        moved = Rotation.from_euler("z", -heading).apply(
            np.append(pose[1][:2] - pose[0][:2], 0.0))[:2]
        predicted.append(travel)
        measured.append(moved)
    predicted, measured = np.array(predicted), np.array(measured)
    # 1.3–3.2 cm forward a cycle, each predicted within 1.6 cm, 0.6 cm on average (the coarse
    # model's first cycle after the blend travels half the robot's)
    assert np.all(measured[:, 0] > 0.01) and np.all(predicted[:, 0, 0] > 0.005)
    assert np.abs(predicted[:, 0] - measured).max() < 0.02
    assert np.abs(predicted[:, 0] - measured).mean() < 0.008
    assert np.all(predicted[:, 1, 0] < 0)


def test_residual_is_fitted_on_the_models_errors(nominal):
    from planner.rbf import TimeDelayRBF

    predictor = PhysicsPredictor(PhysicsModel(), TimeDelayRBF(2, radius_column=1),
                                 identify=False)
    predictor.fit([(r.log, r.episode) for r in nominal.runs],
                  runner_decoder(nominal.runner, nominal.runs[-1].subspace))
    assert predictor.residual.is_fitted and predictor.order == 2
    errors, signals = closed_loop_errors(predictor, nominal.runs[1], cycles=2)
    assert np.all(np.isfinite(errors)) and np.all(errors < signals)
    # the residual's rollout is bounded by the largest error it was fitted on
    run = nominal.runs[1]
    length = run.log.metadata["cycle_length"]
    context = type(run.episode)(run.episode.states[:length], run.episode.actions[:length],
                                run.episode.state_names)
    alone = PhysicsPredictor(predictor.model, identify=False)
    alone.fit([(r.log, r.episode) for r in nominal.runs], predictor.decode)
    bound = predictor.residual_bound
    assert np.all(bound > 0.01) and np.all(bound < 5.0)
    difference = (predictor.predict_cycles(context, [run.coords])[0]
                  - alone.predict_cycles(context, [run.coords])[0])[:, :3]
    assert np.any(np.abs(difference) > 1e-6) and np.all(np.abs(difference) <= bound + 1e-12)


def test_unknown_contexts_and_bad_settings_are_refused(nominal, tmp_path):
    predictor = PhysicsPredictor(identify=False)
    with pytest.raises(NotFittedError):
        predictor.predict_cycles(nominal.runs[0].episode, [nominal.runs[0].coords])
    fitted_one = fitted(nominal.runs[:1], nominal.runner)
    with pytest.raises(InvalidEpisodeError, match="not the end of a run"):
        fitted_one.predict_cycles(nominal.runs[1].episode, [nominal.runs[1].coords])
    stripped = slice_log(nominal.runs[0].log, 0, len(nominal.runs[0].log))
    stripped.metadata = {}
    with pytest.raises(InvalidEpisodeError, match="cycle_start"):
        PhysicsPredictor(identify=False).fit([(stripped, nominal.runs[0].episode)],
                                             lambda c: c)
    with pytest.raises(LearningError, match='needs search "cma"'):
        LearningConfig(search="greedy")  # the default predictor is "physics"
    with pytest.raises(LearningError, match="identification_options"):
        LearningConfig(predictor="physics", search="cma", identification_options={"x": 1})
    assert isinstance(LearningConfig(predictor="physics", search="cma").make_predictor(),
                      PhysicsPredictor)
    assert fitted_one.save(tmp_path / "p.npz").exists()


def test_the_learning_loop_identifies_and_plans_with_the_physics_predictor(tmp_path):
    from planner.pipeline import learn
    from planner.report import budget

    config = LearningConfig(
        robot="sim-gap:0", predictor="physics", search="cma", balance=False, start_scale=0.6,
        target_scale=0.6, episodes_per_scale=1, cycles_per_episode=3, cycle_population=4,
        cycle_generations=2, identification_options={"samples": 4, "rounds": 1,
                                                     "max_windows": 4, "delays": [1]})
    result = learn(None, tmp_path, config, max_runs=2, plots=False, replay=False,
                   progress=False)
    episode, final = result.report["runs"]
    assert episode["identification_s"] > 0
    assert episode["identified"]["delay_periods"] == 1
    assert episode["search"] == "cma" and episode["model_rollouts"] > 0
    assert final["kind"] == "final" and not final["fell"]
    assert budget(result.report["runs"])["wall_s"]["identification"] == pytest.approx(
        episode["identification_s"])
    # the fit's time is apart from the identification's, so the budget's parts add up
    assert 0 <= episode["fit_s"] < episode["identification_s"]
