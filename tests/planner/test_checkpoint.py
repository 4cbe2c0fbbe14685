"""The checkpoint store: the on-disk layout, reading runs back, refusing other jobs'
checkpoints, starting over, and the output directory's checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.checkpoint import (
    CYCLE_KIND,
    IDENTITY_FIELDS,
    RUNS_DIR,
    STATE_FILE,
    CheckpointStore,
    LearningState,
    check_output_directory,
    digest,
)
from planner.config import LearningConfig
from planner.exceptions import LearningError
from planner.learning import LearningLoop
from planner.pipeline import prepare_motion

SHORT = {"cycles_per_episode": 2, "hold_duration": 0.1, "transition_duration": 0.3,
         "settle": 0.1, "episodes_per_scale": 2, "scale_ladder": (), "seed": 1,
         "balance": False, "start_scale": 1.0, "predictor": "rbf", "search": "greedy"}


@pytest.fixture(scope="module")
def gentle(sway_motion):
    return prepare_motion(sway_motion(0.5))


def _loop(setup, out_dir, **settings) -> LearningLoop:
    return LearningLoop(setup.subspace, setup.initial_coords, out_dir,
                        LearningConfig(**{**SHORT, **settings}), source=setup.source)


def test_the_layout_is_state_json_and_one_directory_per_run(gentle, tmp_path):
    # existing --out directories must resume: these names are the checkpoint format
    assert (STATE_FILE, RUNS_DIR, CYCLE_KIND) == ("state.json", "runs", "ExecutedCycle")
    loop = _loop(gentle, tmp_path)
    loop.run(progress=False, max_runs=1)
    store = CheckpointStore(tmp_path)
    assert store.state_path == tmp_path / "state.json"
    assert store.run_dir(0) == tmp_path / "runs" / "000"
    assert {p.name for p in store.run_dir(0).iterdir()} == {
        "log.npz", "executed.npz", "plan.npz", "predictor.npz", "subspace.npz", "next.npz",
        "report.json"}
    saved = json.loads(store.state_path.read_text())
    assert set(saved) == {"runs", "stage", "episodes_done", "schedule", "finished", "config",
                          "source", "identity", "blend_factor", "plan_from",
                          "invocation_wall_s"}
    assert saved["config"] == loop.config.to_dict()
    assert set(saved["identity"]) == set(IDENTITY_FIELDS)
    assert saved["identity"]["robot"] == {"name": "sim", "kp": 300.0, "kv": 3.0,
                                          "friction": 1.0}
    assert (saved["identity"]["dims"], saved["identity"]["embedding"]) == (3, "rbf")
    assert saved["identity"]["motion"] == digest(gentle.initial_coords)


def test_the_store_reads_a_run_back_as_it_was_written(gentle, tmp_path):
    loop = _loop(gentle, tmp_path)
    loop.run(progress=False, max_runs=1)
    store = CheckpointStore(tmp_path)
    assert store.runs() == json.loads(json.dumps(loop.state.runs))
    assert CheckpointStore(tmp_path / "none").runs() == []
    state = store.load_state(loop.config.to_dict(), loop.identity)
    assert isinstance(state, LearningState) and state.schedule == loop.state.schedule
    assert CheckpointStore(tmp_path / "none").load_state(loop.config.to_dict(),
                                                         loop.identity) is None
    np.testing.assert_array_equal(store.executed(0)["coords"], gentle.initial_coords)
    np.testing.assert_array_equal(store.executed_coords(0), gentle.initial_coords)
    episode = store.episode(0, loop.order, loop.config.sensors)
    np.testing.assert_array_equal(episode.states, loop.episodes[0].states)
    np.testing.assert_array_equal(episode.actions, loop.episodes[0].actions)
    np.testing.assert_array_equal(store.log(0).gyro, loop.store.log(0).gyro)
    np.testing.assert_array_equal(store.next_coords(0), loop.current_coords)
    np.testing.assert_array_equal(store.plan(0).coords, loop.plan.coords)
    np.testing.assert_allclose(store.subspace(0).coords, loop.subspace.coords)
    assert store.has_plan(0) and store.predictor(0).order == loop.order


def test_resume_refuses_a_checkpoint_made_with_other_settings(gentle, tmp_path):
    _loop(gentle, tmp_path).run(progress=False, max_runs=1)
    with pytest.raises(LearningError, match="different settings"):
        _loop(gentle, tmp_path, seed=2).run(progress=False)
    (tmp_path / STATE_FILE).write_text("{not json")
    with pytest.raises(LearningError, match=STATE_FILE):
        _loop(gentle, tmp_path).run(progress=False)


def test_resume_refuses_another_motion_robot_or_eigenposes_naming_what_differs(
        gentle, sway_motion, tmp_path):
    _loop(gentle, tmp_path).run(progress=False, max_runs=1)
    other = prepare_motion(sway_motion(0.4))
    with pytest.raises(LearningError, match=r"another job.*motion: \"[0-9a-f]{12}…\" in the "
                                            r"checkpoint.*--restart"):
        _loop(other, tmp_path).run(progress=False)
    with pytest.raises(LearningError, match="dims: 3 in the checkpoint, 4 now"):
        _loop(prepare_motion(sway_motion(0.5), dim=4), tmp_path).run(progress=False)
    with pytest.raises(LearningError, match='embedding: "rbf" in the checkpoint, "spline" now'):
        _loop(prepare_motion(sway_motion(0.5), method="spline"), tmp_path).run(progress=False)
    with pytest.raises(LearningError, match=r"robot\.kp: 300\.0 in the checkpoint, 200\.0 now"):
        _loop(gentle, tmp_path, kp=200.0).run(progress=False)
    with pytest.raises(LearningError, match=r"robot\.name"):
        LearningLoop(gentle.subspace, gentle.initial_coords, tmp_path,
                     LearningConfig(**SHORT), robot="bridge").run(progress=False)
    # the source's content hash, when the pipeline gives one, is the motion's identity
    with pytest.raises(LearningError, match="motion"):
        LearningLoop(gentle.subspace, gentle.initial_coords, tmp_path,
                     LearningConfig(**SHORT), source={"sha256": "0" * 64}).run(progress=False)
    resumed = _loop(gentle, tmp_path).run(progress=False, max_runs=2).runs  # the same job
    assert [r["kind"] for r in resumed] == ["episode", "episode", "final"]


def test_a_setting_added_since_the_checkpoint_takes_its_default_and_the_job_resumes(
        gentle, tmp_path):
    _loop(gentle, tmp_path).run(progress=False, max_runs=1)
    saved = json.loads((tmp_path / STATE_FILE).read_text())
    # as written before LearningConfig had them: a job then ran the greedy search
    del saved["config"]["robot"], saved["config"]["search"]
    (tmp_path / STATE_FILE).write_text(json.dumps(saved))
    runs = _loop(gentle, tmp_path).run(progress=False).runs
    assert [r["kind"] for r in runs if r["kind"] != "baseline"] == ["episode", "episode", "final"]
    saved = json.loads((tmp_path / STATE_FILE).read_text())
    saved["config"]["seed"] += 1  # a setting that differs is still refused
    (tmp_path / STATE_FILE).write_text(json.dumps(saved))
    with pytest.raises(LearningError, match="different settings"):
        _loop(gentle, tmp_path).run(progress=False)
    # a whole-cycle search job (today's default) is not what a checkpoint without "search" ran
    cycle_search = {"search": "cma", "cycle_population": 2, "cycle_generations": 1}
    _loop(gentle, tmp_path / "cma", **cycle_search).run(progress=False, max_runs=1)
    saved = json.loads((tmp_path / "cma" / STATE_FILE).read_text())
    del saved["config"]["search"]
    (tmp_path / "cma" / STATE_FILE).write_text(json.dumps(saved))
    with pytest.raises(LearningError, match='search: "greedy" in the checkpoint, "cma" now'):
        _loop(gentle, tmp_path / "cma", **cycle_search).run(progress=False)
    # nor is the balance filter's low-lift rule what one without its share ran
    _loop(gentle, tmp_path / "lift").run(progress=False, max_runs=1)
    saved = json.loads((tmp_path / "lift" / STATE_FILE).read_text())
    assert saved["config"]["balance_options"] == {"low_lift_share": 0.5}
    saved["config"]["balance_options"] = {}
    (tmp_path / "lift" / STATE_FILE).write_text(json.dumps(saved))
    with pytest.raises(LearningError,
                       match=r"balance_options\.low_lift_share: 0\.0 in the checkpoint, 0\.5 now"):
        _loop(gentle, tmp_path / "lift").run(progress=False)
    _loop(gentle, tmp_path / "lift", balance_options={"low_lift_share": 0.0}).run(
        progress=False, max_runs=2)


def test_a_checkpoint_without_an_identity_is_refused_and_clear_starts_over(gentle, tmp_path):
    """Checkpoints written before identities were recorded cannot tell which motion they are
    of: the same settings with another motion is exactly what they used to resume."""
    _loop(gentle, tmp_path).run(progress=False, max_runs=1)
    saved = json.loads((tmp_path / STATE_FILE).read_text())
    del saved["identity"], saved["blend_factor"], saved["plan_from"], saved["invocation_wall_s"]
    (tmp_path / STATE_FILE).write_text(json.dumps(saved))
    with pytest.raises(LearningError, match="written before checkpoints recorded the motion"):
        _loop(gentle, tmp_path).run(progress=False)
    CheckpointStore(tmp_path).clear()
    assert not (tmp_path / STATE_FILE).exists() and not (tmp_path / RUNS_DIR).exists()
    assert [r["run"] for r in _loop(gentle, tmp_path).run(progress=False, max_runs=3).runs] == [
        0, 1, 2]


def test_the_output_directory_must_be_a_writable_directory(tmp_path):
    assert check_output_directory(tmp_path / "new" / "out") == tmp_path / "new" / "out"
    assert not (tmp_path / "new").exists()  # checked, not created
    (tmp_path / "file").write_text("x")
    with pytest.raises(LearningError, match=r"file is a file: expected a directory"):
        check_output_directory(tmp_path / "file")
    with pytest.raises(LearningError, match=r"out is inside .*file, a file"):
        check_output_directory(tmp_path / "file" / "out")
    with pytest.raises(LearningError, match="cannot write in /sys"):  # unwritable, even by root
        check_output_directory("/sys/hoap2-out")
