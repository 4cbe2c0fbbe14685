"""The learning loop on the real simulation, with a small gentle motion (``sway_motion``)."""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import shutil

import numpy as np
import pytest

from eigenpose.subspace import ActionSubspace
from hoap2_description.joints import index_of
from hoap2_description.poses import home_pose
from hoap2_description.sensors import SensorLog
from hoap2_description.walk import STEPPING_TOUCHDOWNS
from planner.config import LearningConfig
from planner.episode import Episode
from planner.exceptions import LearningError
from planner.learning import LearningLoop, steady_contexts
from planner.pipeline import prepare_motion
from planner.plan import Plan
from planner.report import format_report, gamma
from planner.runner import scale_coords
from planner.tempo import peak_joint_speed, retime_coords

# The loop's mechanics as the thesis runs it (no balance filter: the targets are the motion's).
SHORT = {"cycles_per_episode": 2, "hold_duration": 0.1, "transition_duration": 0.3,
         "settle": 0.1, "episodes_per_scale": 2, "scale_ladder": (), "seed": 1,
         "balance": False, "predictor": "rbf", "search": "greedy"}
"""The loop's mechanics on the step predictor and the greedy search, which are quick; the
tests of the whole-cycle search and the physics predictor choose those."""
TIMING_FIELDS = ("execute_s", "fit_s", "planning_s", "identification_s")


@pytest.fixture(scope="module")
def gentle(sway_motion):
    return prepare_motion(sway_motion(0.5))


def _loop(setup, out_dir, **settings) -> LearningLoop:
    config = LearningConfig(**{**SHORT, "start_scale": 1.0, **settings})
    return LearningLoop(setup.subspace, setup.initial_coords, out_dir, config,
                        source=setup.source)


def _without_timings(runs):
    return [{k: v for k, v in run.items() if k not in TIMING_FIELDS} for run in runs]


def test_loop_learns_two_episodes_and_checkpoints_each_run(gentle, tmp_path):
    loop = _loop(gentle, tmp_path)
    state = loop.run(progress=False)
    assert [r["kind"] for r in state.runs][:3] == ["episode", "episode", "final"]
    assert state.finished and all(not r["fell"] for r in state.runs[:3])
    for index in range(2):
        run = loop.store.run_dir(index)
        assert {p.name for p in run.iterdir()} >= {"log.npz", "executed.npz", "plan.npz",
                                                   "predictor.npz", "subspace.npz",
                                                   "report.json"}
        assert json.loads((run / "report.json").read_text())["runs"][-1]["run"] == index
    plan = Plan.load(loop.store.run_dir(1) / "plan.npz")
    assert plan.metadata["completed"] and plan.metadata["episode"] == 1
    # The subspace's curve is refitted to the plan: g passes near the planned coordinates.
    refitted = ActionSubspace.load(loop.store.run_dir(1) / "subspace.npz")
    np.testing.assert_allclose(refitted.coords, plan.coords)
    # The second episode executes the first plan.
    executed = np.load(loop.store.run_dir(1) / "executed.npz")
    first_plan = Plan.load(loop.store.run_dir(0) / "plan.npz")
    assert np.shape(executed["coords"]) == first_plan.coords.shape
    assert state.runs[1]["cycle_steps"] == first_plan.n_steps


def test_learned_plan_is_the_run_at_the_last_scale_with_the_least_measured_cost(gentle,
                                                                                 tmp_path):
    loop = _loop(gentle, tmp_path, episodes_per_scale=3)
    runs = loop.run(progress=False, max_runs=4).runs  # up to the final run, no baselines
    assert [r["kind"] for r in runs] == ["episode"] * 3 + ["final"]
    # measured Γ: the objective's mean over the run's cycle part
    log = SensorLog.load(loop.store.run_dir(2) / "log.npz")
    cycle = log.gyro[int(log.metadata["cycle_start"]):-1]
    assert runs[2]["measured_cost"] == pytest.approx(loop.objective(cycle).mean(), rel=1e-9)
    # run 0 executed no plan: runs 1–3 (the final) are the candidates (the gentle sway's
    # touch-downs are scuffs: set them equal and stepping, the stepping rules are tested below)
    assert [r["plan_from"] for r in runs] == [None, 0, 1, 2]
    walk = STEPPING_TOUCHDOWNS * loop.config.cycles_per_episode
    for run in runs:
        run.update(steps_detected=walk, stepping_detected=True)
    costs = {k: runs[k]["measured_cost"] for k in (1, 2, 3)}
    best = min(costs, key=costs.get)
    assert loop.learned_run() == best == loop.report()["learned_run"]
    # the touch-downs are the robot's as it reported them, not the simulator's truth
    runs[best].update(steps=0, stepping=False)
    assert loop.learned_run() == best
    plan, subspace = loop.learned_plan()
    executed = np.load(loop.store.run_dir(best) / "executed.npz")
    np.testing.assert_array_equal(executed["coords"], plan.coords)
    np.testing.assert_allclose(executed["q"], subspace.to_joints(plan.coords))
    # a run that fell (as the robot reported it: the loop decides by that) is never the learned one
    runs[best]["fell_detected"] = True
    assert loop.learned_run() == min(set(costs) - {best}, key=costs.get)
    runs[best]["fell_detected"] = False  # nor one that stopped stepping (half the first's steps)
    runs[best]["steps_detected"] = walk // 2 - 1
    assert loop.learned_run() == min(set(costs) - {best}, key=costs.get)
    # a first episode that chattered (more than a walk's two touch-downs a cycle) asks half
    # of two a cycle: a plan that steps cleanly is not held to its chatter
    assert runs[0]["kind"] == "episode"
    runs[0]["steps_detected"] = 5 * walk
    runs[best]["steps_detected"] = walk
    assert loop.learned_run() == best
    runs[best]["steps_detected"] = walk // 2 - 1
    assert loop.learned_run() == min(set(costs) - {best}, key=costs.get)
    runs[0]["steps_detected"] = walk
    loop.config = dataclasses.replace(loop.config, min_step_fraction=0.0)
    assert loop.learned_run() == best
    runs[best]["steps_detected"] = walk
    runs[best]["stepping_detected"] = False  # a run that steps is preferred to one that does not
    assert loop.learned_run() == min(set(costs) - {best}, key=costs.get)
    for run in runs:
        run["stepping_detected"] = False  # when none steps, the least Γ among those that stand
    assert loop.learned_run() == best
    # scaled up to where every plan fell: the best of the scale below
    runs[3].update(scale=2 * runs[3]["scale"], fell_detected=True)
    assert loop.learned_run() == min(set(costs) - {3}, key=costs.get)
    runs[1]["fell_detected"] = runs[2]["fell_detected"] = True  # nothing stood: the last plan
    assert loop.learned_run() == 3
    loop.config = dataclasses.replace(loop.config, learned_plan="last")
    assert loop.learned_run() == 3


@pytest.mark.parametrize("balance", [False, True])
def test_interrupted_run_resumes_with_identical_results(gentle, tmp_path, balance):
    whole = _loop(gentle, tmp_path / "whole", balance=balance)
    whole.run(progress=False)
    first = _loop(gentle, tmp_path / "parts", balance=balance)
    first.run(progress=False, max_runs=1)
    # A half-written run directory (killed while saving) is ignored and redone.
    (tmp_path / "parts" / "runs" / "001.partial").mkdir()
    resumed = _loop(gentle, tmp_path / "parts", balance=balance)
    state = resumed.run(progress=False)
    # compared as JSON text: a run with no steps has a NaN speed, and NaN != NaN
    assert (json.dumps(_without_timings(state.runs))
            == json.dumps(_without_timings(whole.state.runs)))
    np.testing.assert_array_equal(resumed.plan.coords, whole.plan.coords)
    assert len(resumed.episodes) == len(whole.episodes) == 2


def test_start_scale_search_scales_down_until_the_motion_stands(sway_motion, tmp_path):
    setup = prepare_motion(sway_motion(1.0))
    config = LearningConfig(**{**SHORT, "episodes_per_scale": 1,
                               "probe_scales": (1.0, 0.2)})
    loop = LearningLoop(setup.subspace, setup.initial_coords, tmp_path, config)
    state = loop.run(progress=False)
    assert [(r["kind"], r["scale"], r["fell"]) for r in state.runs[:2]] == [
        ("probe", 1.0, True), ("episode", 0.2, False)]
    assert loop.report()["start_scale"] == 0.2
    np.testing.assert_allclose(
        np.load(loop.store.run_dir(1) / "executed.npz")["coords"],
        scale_coords(setup.initial_coords, 0.2))
    shutil.rmtree(tmp_path)
    with pytest.raises(LearningError, match="every probe scale"):
        LearningLoop(setup.subspace, setup.initial_coords, tmp_path,
                     LearningConfig(**{**SHORT, "probe_scales": (1.0,)})).run(progress=False)


def test_balanced_runs_command_the_filtered_targets_and_learn_the_planned_coords(
        sway_motion, tmp_path):
    setup = prepare_motion(sway_motion(1.0))
    loop = _loop(setup, tmp_path, balance=True, episodes_per_scale=1)
    state = loop.run(progress=False)
    assert state.finished and not state.runs[0]["fell"]  # raw, this motion falls (above)
    logged = SensorLog.load(loop.store.run_dir(0) / "log.npz")
    start = int(logged.metadata["cycle_start"])
    executed = np.load(loop.store.run_dir(0) / "executed.npz")
    columns = index_of(list(setup.subspace.model.joint_names))
    commanded = logged.q_cmd[start:start + len(executed["q"]), columns]
    assert 0.005 < np.max(np.abs(commanded - executed["q"])) < 0.5  # corrected, not replaced
    np.testing.assert_allclose(executed["coords"], setup.initial_coords)
    assert loop.report()["config"]["balance"] is True


def test_probes_run_the_motion_scaled_about_its_centre(sway_motion, tmp_path):
    setup = prepare_motion(sway_motion(1.0), centre="home")
    config = LearningConfig(**{**SHORT, "episodes_per_scale": 1, "probe_scales": (1.0, 0.2)})
    loop = LearningLoop(setup.subspace, setup.initial_coords, tmp_path, config)
    loop.run(progress=False, max_runs=2)
    home = home_pose()[index_of(list(setup.subspace.model.joint_names))]
    full = setup.subspace.to_joints(setup.initial_coords)
    for run, scale in ((0, 1.0), (1, 0.2)):
        executed = np.load(loop.store.run_dir(run) / "executed.npz")["q"]
        np.testing.assert_allclose(executed, home + scale * (full - home), atol=1e-9)
        logged = SensorLog.load(loop.store.run_dir(run) / "log.npz")
        start = int(logged.metadata["cycle_start"])
        columns = index_of(list(setup.subspace.model.joint_names))
        np.testing.assert_allclose(logged.q_cmd[start:start + len(executed), columns],
                                   executed, atol=1e-9)


def test_epsilon_phase_rules_and_the_pressure_term(gentle, tmp_path):
    steps = np.abs(np.diff(np.unwrap(gentle.initial_coords[:, 0])))
    for rule, typical in (("max", np.max(steps)), ("median", np.median(steps))):
        loop = _loop(gentle, tmp_path / rule, epsilon_phase_rule=rule)
        assert loop.epsilon_phase == pytest.approx(2.0 * typical)
    loop = _loop(gentle, tmp_path / "pressure", pressure_weight=2500.0, episodes_per_scale=1)
    loop.run(progress=False, max_runs=1)
    episode, order = loop.episodes[0], loop.order
    assert episode.states.shape[1] == 11
    prediction = loop.predictor.predict(episode.states[-order:],
                                        episode.actions[len(episode) - order + 1:],
                                        episode.actions[-1:], warn=False)
    assert prediction.shape == (1, 11)
    assert "CenterOfPressureObjective" in json.dumps(loop.plan.metadata["objective"])


def test_loop_learns_from_the_explored_cycles_and_resumes_them(gentle, tmp_path):
    settings = {"exploration": 0.05, "cycles_per_episode": 3, "episodes_per_scale": 1}
    loop = _loop(gentle, tmp_path, **settings)
    state = loop.run(progress=False)
    episode_run, final_run = (np.load(loop.store.run_dir(k) / "executed.npz") for k in (0, 1))
    assert "explored" not in final_run  # the learned motion is measured unperturbed
    explored, cycle = episode_run["explored"], episode_run["coords"]
    assert explored.shape == (3 * len(cycle), cycle.shape[1])
    assert np.abs(explored[len(cycle):2 * len(cycle), 1:]
                  - cycle[:, 1:]).max() > 0.01
    # the episode learned from is the executed, perturbed coordinates (a_{t-1} led to s_t)
    np.testing.assert_array_equal(loop.episodes[0].actions,
                                  explored[1:len(loop.episodes[0]) + 1])
    np.testing.assert_array_equal(loop.store.executed_coords(0), explored)
    resumed = _loop(gentle, tmp_path, **settings)
    resumed._resume()
    np.testing.assert_array_equal(resumed.episodes[0].actions, loop.episodes[0].actions)
    assert state.runs[0]["cycle_steps"] == len(cycle)


def _leaning_motion(sway_motion, lean: float):
    """``sway_motion(0.3)`` crouched forward by ``lean`` rad at the hips (twice at the knees,
    0.3 × at the ankles): at 0.6 the robot cannot stand in its first posture and topples in
    any blend of 0.6 s or more (a shorter one, after the cycle has begun)."""
    from hoap2_description.trajectory import JointTrajectory

    motion = sway_motion(0.3)
    q = motion.q.copy()
    for side in ("left", "right"):
        hip, knee, ankle = index_of([f"{side}_hip_pitch", f"{side}_knee",
                                     f"{side}_ankle_pitch"])
        q[:, hip] -= lean
        q[:, knee] += 2 * lean
        q[:, ankle] -= 0.3 * lean
    return JointTrajectory(motion.joint_names, motion.rate, q)


def test_a_fall_in_the_blend_slows_the_next_blend_then_gives_the_scale_up(sway_motion,
                                                                          tmp_path):
    """Scaled about home, the crouch stands at 0.2; at full scale it topples in any blend: the
    loop slows the blend twice, then ends the schedule at the scale below, whose last plan the
    final run executes."""
    from planner.learning import MAX_BLEND_SLOWDOWN

    setup = prepare_motion(_leaning_motion(sway_motion, 0.6), centre="home")
    settings = {"transition_duration": 0.6, "episodes_per_scale": 1, "start_scale": 0.2,
                "scale_ladder": (0.2, 1.0)}
    loop = _loop(setup, tmp_path, **settings)
    runs = loop.run(progress=False).runs
    assert MAX_BLEND_SLOWDOWN == 4.0
    assert [(r["kind"], r["scale"], r["blend_s"], r["fell_before_cycle"]) for r in runs
            if r["kind"] != "baseline"] == [
        ("episode", 0.2, 0.6, False), ("blend_fall", 1.0, 0.6, True),
        ("blend_fall", 1.0, 1.2, True), ("blend_fall", 1.0, 2.4, True),
        ("final", 0.2, 0.6, False)]
    assert "slowed from 0.6 s to 1.2 s, the same cycle runs again" in runs[1]["change"]
    assert "slowed from 1.2 s to 2.4 s" in runs[2]["change"]
    assert "even with a 2.4 s blend: scale 1.00 given up: the final run executes run 0's plan " \
           "at scale 0.20" in runs[3]["change"]
    # the same cycle each time, slower into it
    logs = [loop.store.log(k) for k in (1, 2)]
    assert logs[1].metadata["cycle_start"] - logs[0].metadata["cycle_start"] == 60
    np.testing.assert_array_equal(loop.store.executed(1)["coords"],
                                  loop.store.executed(2)["coords"])
    # the final run executes run 0's plan in the subspace it was made in, and is the learned one
    assert runs[4]["plan_from"] == 0 and loop.learned_run() == 4
    plan, subspace = loop.learned_plan()
    np.testing.assert_array_equal(loop.store.executed(4)["coords"], plan.coords)
    np.testing.assert_allclose(loop.store.executed(4)["q"], subspace.to_joints(plan.coords),
                               atol=1e-9)
    assert loop.report()["schedule"] == [[0.2, 1]]
    # interrupted after each of the blend falls, the job resumes to the same runs
    parts = tmp_path / "parts"
    for runs_now in (2, 1, 1):  # stopped after runs 1, 2 and 3
        _loop(setup, parts, **settings).run(progress=False, max_runs=runs_now)
    resumed = _loop(setup, parts, **settings).run(progress=False).runs
    assert json.dumps(_without_timings(resumed)) == json.dumps(_without_timings(runs))


def test_a_fall_in_the_blend_at_the_start_scale_past_the_limit_stops_the_job(sway_motion,
                                                                              tmp_path):
    setup = prepare_motion(_leaning_motion(sway_motion, 0.6))
    loop = _loop(setup, tmp_path, transition_duration=0.6, episodes_per_scale=1)
    with pytest.raises(LearningError, match=r"even with a 2\.4 s blend .* no scale below"):
        loop.run(progress=False)
    assert [r["kind"] for r in loop.store.runs()] == ["blend_fall"] * 2
    resumed = _loop(setup, tmp_path, transition_duration=0.6, episodes_per_scale=1)
    resumed._resume()
    assert resumed.state.blend_factor == 4.0  # a resumed job keeps the slower blend


def test_baselines_run_after_the_final_run_at_its_scale_and_resume_midway(gentle, tmp_path):
    whole = _loop(gentle, tmp_path / "whole", tempo="free")
    runs = whole.run(progress=False).runs
    kinds = [r["kind"] for r in runs]
    final = kinds.index("final")
    assert kinds[:final + 1] == ["episode", "episode", "final"]
    assert set(kinds[final + 1:]) == {"baseline"} and whole.complete
    assert len(whole.episodes) == 2  # the baselines are not episodes
    section = whole.report()["baselines"]
    learned = runs[section["learned_run"]]
    assert section["runs"] == list(range(final + 1, len(runs)))
    assert all(runs[k]["scale"] == learned["scale"] and runs[k]["plan_from"] is None
               and not runs[k]["explored"] for k in section["runs"])
    source = scale_coords(gentle.initial_coords, learned["scale"])
    unoptimised = whole.store.executed(section["unoptimised"])["coords"]
    np.testing.assert_array_equal(unoptimised, source)
    np.testing.assert_allclose(whole.store.executed(section["learned_duration"])["coords"],
                               retime_coords(source, learned["cycle_steps"]))
    # tempo "free": the even re-timings span 0.9 × the shorter to 1.1 × the longer duration
    shortest, longest = sorted((len(source), learned["cycle_steps"]))
    durations = section["durations"]
    assert durations[0] == round(0.9 * shortest) and durations[-1] == round(1.1 * longest)
    tried = {runs[k]["cycle_steps"]: gamma(runs[k]) for k in section["runs"]
             if runs[k]["cycle_steps"] in durations}
    assert sorted(tried) == durations  # each duration run once
    assert runs[section["best_even"]]["cycle_steps"] == min(tried, key=tried.get)
    # resumed between two baseline runs: the same runs as the uninterrupted job
    parts = _loop(gentle, tmp_path / "parts", tempo="free")
    parts.run(progress=False, max_runs=final + 3)
    assert parts.state.finished and not parts.complete
    resumed = _loop(gentle, tmp_path / "parts", tempo="free")
    assert (json.dumps(_without_timings(resumed.run(progress=False).runs))
            == json.dumps(_without_timings(runs)))
    assert resumed.report()["baselines"] == section
    # never a candidate for the learned plan, however low its Γ
    for k in section["runs"]:
        runs[k].update(measured_cost=0.0, steps=100, stepping=True)
    assert whole.learned_run() == section["learned_run"]


@pytest.mark.parametrize("tempo", ["source", "feasible"])
def test_a_bounded_tempo_keeps_every_plan_within_the_bound(gentle, tmp_path, tempo):
    loop = _loop(gentle, tmp_path, tempo=tempo)
    runs = loop.run(progress=False).runs
    bound = loop.tempo_bound(1.0)
    fewest, most = bound.command_periods(loop.command_period)
    assert bound.mode == tempo and bound.source_duration == pytest.approx(1.0)
    plans = [loop.store.plan(k) for k, r in enumerate(runs) if loop.store.has_plan(k)]
    assert len(plans) == 2
    # the cycle ends within the step that would pass 2π: up to one command short of fewest
    assert all(fewest - 1 <= p.n_steps <= most for p in plans), [p.n_steps for p in plans]
    durations = loop.report()["baselines"]["durations"]
    assert fewest <= min(durations) and max(durations) <= most
    # free (the thesis): the same job's plans leave the source's bound
    if tempo == "source":
        free = _loop(gentle, tmp_path / "free", tempo="free")
        free.run(progress=False)
        assert max(free.store.plan(k).n_steps for k in (0, 1)) > most


def test_every_run_reports_its_peak_joint_speed_against_the_limit(gentle, tmp_path):
    loop = _loop(gentle, tmp_path, episodes_per_scale=1)
    runs = loop.run(progress=False).runs
    assert {r["kind"] for r in runs} == {"episode", "final", "baseline"}
    for index, run in enumerate(runs):
        log = loop.store.log(index)
        peak = peak_joint_speed(log.q_cmd, loop.command_period, log.joint_names)
        assert run["peak_joint_speed"] == peak.to_dict()
        assert run["peak_joint_speed"]["worst_limit"] > 0
        assert 0 < run["peak_joint_speed"]["worst_ratio"] < 1  # the gentle sway is slow


@pytest.mark.parametrize(("search", "tempo"), [("cma", "free"), ("cma", "source"),
                                               ("cem", "source"), ("greedy", "free")])
def test_the_search_plans_and_counts_robot_episodes_apart_from_model_rollouts(
        gentle, tmp_path, search, tempo):
    settings = {"search": search, "tempo": tempo, "cycle_population": 6,
                "cycle_generations": 3, "heading_weight": 100.0}
    loop = _loop(gentle, tmp_path, **settings)
    runs = loop.run(progress=False).runs
    plans = [loop.store.plan(k) for k in (0, 1)]
    assert all(p.metadata["search"] == search for p in plans)
    for run, plan in zip(runs, plans, strict=False):
        assert run["search"] == search and run["plan_steps"] == plan.n_steps
        assert run["model_rollouts"] == plan.metadata["model_rollouts"]
        assert run["model_steps"] == plan.metadata["model_steps"] > 0
    if search != "greedy":
        fewest, nominal, most = loop.cycle_durations(1.0)
        assert all(fewest <= p.n_steps <= most for p in plans)
        if tempo == "source":
            assert (fewest, nominal, most) == (90, 100, 110)
        # each plan is searched from the last one (or the unoptimised cycle), or, where the
        # model does not reproduce the run just done, explores a drawn cycle instead
        for run, plan in zip(runs, plans, strict=False):
            meta = plan.metadata
            if meta.get("untrusted"):
                assert meta["model_rollouts"] == 1 and "explores" in run["change"]
            else:
                assert meta["model_rollouts"] in (1 + 6 * 3, 2 + 6 * 3)
                assert meta["best_predicted_cost"] <= meta["zero_predicted_cost"]
                # the configured heading cost, given apart from Γ
                assert meta["heading"]["weight"] == loop.config.heading_weight == 100.0
                assert meta["heading_cost"] == pytest.approx(100.0 * (
                    meta["predicted_heading_change"] - meta["zero_predicted_heading_change"])**2)
        # executed as planned: the second episode runs the first plan's coordinates
        np.testing.assert_allclose(loop.store.executed(1)["coords"], plans[0].coords)
    else:
        assert all(r.get("model_rollouts") in (None, 0) for r in runs)
    report = loop.report()
    budget = report["budget"]
    baselines = [r for r in runs if r["kind"] == "baseline"]
    assert budget["robot_episodes"] == len(runs) - len(baselines) == 3
    assert budget["baseline_runs"] == len(baselines) > 0
    assert budget["model_rollouts"] == sum(r.get("model_rollouts") or 0 for r in runs)
    assert (budget["model_rollouts"] > 0) == (search != "greedy")
    wall = budget["wall_s"]
    assert wall["robot"] == pytest.approx(sum(r["execute_s"] for r in runs[:3]))
    assert wall["baselines"] == pytest.approx(sum(r["execute_s"] for r in baselines))
    assert wall["optimisation"] == pytest.approx(sum(p.metadata["timings"]["planning_s"]
                                                     for p in plans))
    assert wall["identification"] == 0 and wall["total"] >= wall["robot"] + wall["baselines"]
    assert f"budget: 3 robot episodes (+{len(baselines)} baseline runs)" in format_report(
        report)


def test_a_physics_cycle_search_job_resumes_with_identical_results(gentle, tmp_path):
    settings = {"predictor": "physics", "search": "cma", "cycle_population": 4,
                "cycle_generations": 2, "episodes_per_scale": 3}
    loop = _loop(gentle, tmp_path / "whole", **settings)
    whole = loop.run(progress=False).runs
    # a trusted plan's entry from rest is predicted (the gentle sway does not fall there)
    plans = [loop.store.plan(k).metadata for k in (0, 1)]
    assert any(p["entry_checked"] for p in plans)
    assert all(p["entry_falls_predicted"] == 0 for p in plans if p["entry_checked"])
    # every predictor's decoding workers have stopped (DecodePool forks 2 on this machine)
    assert loop.predictor.decode_pool.parallel and multiprocessing.active_children() == []
    _loop(gentle, tmp_path / "parts", **settings).run(progress=False, max_runs=2)
    resumed = _loop(gentle, tmp_path / "parts", **settings).run(progress=False).runs
    assert (json.dumps(_without_timings(resumed)) == json.dumps(_without_timings(whole)))


def _episode(rows: int, seed: int = 0) -> Episode:
    rng = np.random.default_rng(seed)
    return Episode(rng.normal(size=(rows, 11)), rng.normal(size=(rows, 3)),
                   tuple(f"s{k}" for k in range(11)))


@pytest.mark.parametrize(("rows", "kept"), [(8 * 10 - 1, [70, 60, 50]), (45, [30, 20, 10]),
                                            (25, [10]), (15, [10]), (9, [9]), (5, [5])])
def test_the_steady_contexts_end_at_the_last_whole_cycles_but_one(rows, kept):
    """Three contexts asked of a run of 8 cycles of 10 rows (its episode drops the last
    reading): they end at the ends of its seventh, sixth and fifth cycles. One that fell in
    its fifth cycle: at the ends of its third, second and first. One that fell in its third or
    second, or with its first cycle's last reading dropped: its first alone. One that
    recorded no whole cycle: as it is."""
    episode = _episode(rows)
    contexts = steady_contexts([(episode, 10)], 3)
    assert [len(c) for c in contexts] == kept
    for context, rows_kept in zip(contexts, kept, strict=True):
        assert context.state_names == episode.state_names
        np.testing.assert_array_equal(context.states, episode.states[:rows_kept])
        np.testing.assert_array_equal(context.actions, episode.actions[:rows_kept])
    assert [len(c) for c in steady_contexts([(episode, 10)])] == kept[:1]


def test_steady_contexts_go_back_to_earlier_episodes_past_a_fall_in_the_first_cycle():
    """The latest episode fell in its first cycle (7 rows of 10): the contexts are the one
    before's (3 cycles of 12 rows: at the ends of its second and first), then the one before
    that's."""
    older, before, fallen = _episode(4 * 8 - 1, 1), _episode(3 * 12 - 1, 2), _episode(7, 3)
    contexts = steady_contexts([(older, 8), (before, 12), (fallen, 10)], 3)
    assert [len(c) for c in contexts] == [24, 12, 24]
    np.testing.assert_array_equal(contexts[0].states, before.states[:24])
    np.testing.assert_array_equal(contexts[2].states, older.states[:24])


@pytest.mark.parametrize("tempo", ["feasible", "free"])
def test_a_probe_runs_the_cycle_re_timed_into_a_bounded_tempo(gentle, tmp_path, tempo):
    """The gentle sway's 100 commands are far slower than its feasible duration: a probe
    under the "feasible" bound runs it re-timed evenly to the bound's middle, one under "free"
    as it is."""
    loop = _loop(gentle, tmp_path, tempo=tempo)
    loop.run(progress=False, max_runs=1)
    executed = loop.store.executed(0)["coords"]
    if tempo == "free":
        np.testing.assert_array_equal(executed, gentle.initial_coords)
        return
    fewest, nominal, most = loop.cycle_durations(1.0)
    assert fewest <= nominal <= most < len(gentle.initial_coords)
    assert len(executed) == nominal
    np.testing.assert_allclose(executed, retime_coords(gentle.initial_coords, nominal))
    assert loop.state.runs[0]["kind"] == "episode"
