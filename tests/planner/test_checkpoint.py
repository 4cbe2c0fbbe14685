"""The checkpoint store: the on-disk layout, reading runs back, refusing foreign checkpoints."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.checkpoint import CYCLE_KIND, RUNS_DIR, STATE_FILE, CheckpointStore, LearningState
from planner.config import LearningConfig
from planner.exceptions import LearningError
from planner.learning import LearningLoop
from planner.pipeline import prepare_motion

SHORT = {"cycles_per_episode": 2, "hold_duration": 0.1, "transition_duration": 0.3,
         "settle": 0.1, "episodes_per_scale": 2, "scale_ladder": (), "seed": 1,
         "balance": False, "start_scale": 1.0}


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
                          "source"}
    assert saved["config"] == loop.config.to_dict()


def test_the_store_reads_a_run_back_as_it_was_written(gentle, tmp_path):
    loop = _loop(gentle, tmp_path)
    loop.run(progress=False, max_runs=1)
    store = CheckpointStore(tmp_path)
    assert store.runs() == json.loads(json.dumps(loop.state.runs))
    assert CheckpointStore(tmp_path / "none").runs() == []
    state = store.load_state(loop.config.to_dict())
    assert isinstance(state, LearningState) and state.schedule == loop.state.schedule
    assert CheckpointStore(tmp_path / "none").load_state(loop.config.to_dict()) is None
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
