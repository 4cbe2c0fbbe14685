"""Learning sweeps: the spec, its cells and errors, a sweep on a real local Ray, its aggregate,
and a killed sweep resumed."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hoap2_description.exitcodes import ExitCode
from planner.checkpoint import STATE_FILE
from planner.config import LearningConfig
from planner.exceptions import SweepSpecError
from planner.pipeline import MOCAP_LEARNING, REFERENCE_GAIT, load_motion
from planner.sweep import COLUMNS, REFERENCE_GAIT_FILE, expected_cost, load_spec, run_sweep
from planner.sweep_cli import main

REPO = Path(__file__).resolve().parents[2]
WALK = REPO / ".." / "shared" / "data" / "mocap" / "cmu_07_01_walk_iclone.bvh"
SHORT = """
[settings]
cycles_per_episode = 2
hold_duration = 0.1
transition_duration = 0.3
settle = 0.1
episodes_per_scale = 1
scale_ladder = []
start_scale = 1.0
"""
"""Settings of one learning episode and the final run, at scale 1 (seconds per cell)."""
STEP_SEARCH = """predictor = "rbf"
search = "greedy"
"""
"""More [settings]: the step predictor and the greedy search, quicker than the defaults."""


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_a_grid_is_the_product_of_its_axes_with_the_settings_layered(tmp_path):
    spec = load_spec(write(tmp_path / "grid.toml", f"""
[sweep]
name = "g"
[settings]
episodes_per_scale = 2
[motions.ref]
source = "{REFERENCE_GAIT}"
[motions.walk]
source = "{WALK}"
dims = 4
embedding = "spline"
retarget = {{ balance_weight = 5.0 }}
settings = {{ target_scale = 0.8, episodes_per_scale = 4 }}
[variants.points]
[variants.polar]
predictor_inputs = "polar"
scale_ladder = [0.5, 0.8]
[grid]
seeds = [0, 3]
robots = ["sim", "sim-gap:{{seed}}"]
"""))
    assert spec.name == "g" and len(spec.cells) == 2 * 2 * 2 * 2
    ids = [c.id for c in spec.cells]
    assert ids[:4] == ["ref_points_sim_seed0", "ref_points_sim_seed3",
                       "ref_points_sim-gap-0_seed0", "ref_points_sim-gap-3_seed3"]
    cell = next(c for c in spec.cells if c.id == "walk_polar_sim-gap-3_seed3")
    # the robot tied to the seed; settings: defaults < mocap < [settings] < motion < variant
    assert (cell.config.robot, cell.config.seed) == ("sim-gap:3", 3)
    assert cell.config.epsilon_phase_rule == MOCAP_LEARNING["epsilon_phase_rule"]
    assert cell.config.episodes_per_scale == 4 and cell.config.target_scale == 0.8
    assert cell.config.predictor_inputs == "polar" and cell.config.scale_ladder == (0.5, 0.8)
    assert cell.motion.source == os.path.abspath(WALK) and cell.motion.dims == 4
    assert cell.job()["retarget"] == {"balance_weight": 5.0}
    reference = spec.cells[0]
    assert reference.config == LearningConfig(episodes_per_scale=2)  # no mocap settings


def test_listed_cells_and_relative_motion_files(tmp_path):
    (tmp_path / "data").mkdir()
    os.symlink(WALK.resolve(), tmp_path / "data" / "walk.bvh")
    spec = load_spec(write(tmp_path / "list.toml", """
[motions.walk]
source = "data/walk.bvh"
[[cells]]
motion = "walk"
seed = 2
robot = "sim-gap:7"
settings = { pressure_weight = 0.0 }
[[cells]]
name = "mine"
motion = "walk"
"""))
    first, second = spec.cells
    assert first.id == "walk_default_sim-gap-7_seed2" and first.config.pressure_weight == 0.0
    assert second.id == "mine" and second.config.robot == "sim" and second.config.seed == 0
    assert first.motion.source == str(tmp_path / "data" / "walk.bvh")


MOTION = f'[motions.ref]\nsource = "{REFERENCE_GAIT}"\n'


def test_recorded_motions_are_expected_to_take_longest_the_longer_file_first(tmp_path):
    sidestep = WALK.parent / "cmu_06_09_sideways_iclone.bvh"
    spec = load_spec(write(tmp_path / "cost.toml", MOTION + f"""
[motions.walk]
source = "{WALK}"
[motions.sidestep]
source = "{sidestep}"
[grid]
motions = ["ref", "walk", "sidestep"]
"""))
    by_cost = sorted(spec.cells, key=expected_cost, reverse=True)
    longer = max((WALK, sidestep), key=lambda p: p.stat().st_size)
    assert [c.motion.name for c in by_cost][2] == "ref"
    assert by_cost[0].motion.source == str(longer.resolve())


@pytest.mark.parametrize("text, key, expected", [
    ("[grid]\nseeds = [0]\n", "motions", "at least one"),
    (MOTION, "grid", r"no cell"),
    (MOTION + "[settings]\nepisodes = 3\n[grid]\n", "settings.episodes",
     r"unknown setting; expected one of LearningConfig's fields: acceleration_limit, balance"),
    (MOTION + "[settings]\nepisodes_per_scale = 2.5\n[grid]\n",
     "settings.episodes_per_scale", r"2.5 \(a number\), expected an integer"),
    (MOTION + "[settings]\nmode = \"sideways\"\n[grid]\n", "settings.mode",
     r"expected one of 'phase', 'full'"),
    (MOTION + "[settings]\nobjective_weights = [1, 2]\n[grid]\n",
     "settings.objective_weights", "has 2 values, expected 3 numbers"),
    (MOTION + "[settings]\nbalance = \"on\"\n[grid]\n", "settings.balance",
     "expected true or false"),
    (MOTION + "[settings]\nseed = 3\n[grid]\n", "settings.seed", "set by the cell's seed"),
    (MOTION + "[grid]\nseeds = [0, \"1\"]\n", r"grid.seeds\[1\]", "expected an integer"),
    (MOTION + "[grid]\nmotions = [\"walk\"]\n", "grid.motions",
     "'walk' is not defined; expected one of ref"),
    (MOTION + "[grid]\nrobots = [\"real\"]\n", "grid", "cell ref_default_real_seed0: .*robot"),
    (MOTION + "[grid]\n[[cells]]\nmotion = \"ref\"\n", r"cells\[0\]",
     "cell 'ref_default_sim_seed0' is also grid"),
    (MOTION + "[grid]\nspeed = 2\n", "grid", "unknown key.*speed; expected some of motions"),
    ("[motions.walk]\nsource = \"nope.bvh\"\n[grid]\n", "motions.walk.source",
     "nope.bvh: no such file"),
    (f"[motions.walk]\nsource = \"{WALK}\"\nretarget = {{ stiffness = 1 }}\n[grid]\n",
     "motions.walk.retarget", "unknown key.*stiffness; expected some of markerset"),
    (MOTION.replace("[motions.ref]", "[motions.ref]\ndims = 0") + "[grid]\n",
     "motions.ref.dims", "expected 1 … 25"),
    ("[motions\n", "not valid TOML", ""),
])
def test_a_bad_spec_is_refused_naming_the_file_the_key_and_what_was_expected(
        tmp_path, text, key, expected):
    path = write(tmp_path / "bad.toml", text)
    with pytest.raises(SweepSpecError, match=rf"bad\.toml: {key}.*{expected}"):
        load_spec(path)


def test_the_cli_refuses_a_bad_spec_with_exit_1_and_writes_nothing(tmp_path, capsys):
    path = write(tmp_path / "bad.toml", MOTION + "[settings]\nepisodes = 3\n[grid]\n")
    assert main([str(path), "--out", str(tmp_path / "out")]) == ExitCode.ERROR
    assert "bad.toml: settings.episodes: unknown setting" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_cli_refuses_an_out_that_is_a_file_and_bad_usage(tmp_path, capsys):
    spec = write(tmp_path / "ok.toml", MOTION + "[grid]\n")
    (tmp_path / "file").write_text("")
    assert main([str(spec), "--out", str(tmp_path / "file")]) == ExitCode.ERROR
    assert "is a file" in capsys.readouterr().err
    for argv in (["--workers", "0"], ["--engine", "pool", "--address", "h:1"]):
        with pytest.raises(SystemExit) as exit_:
            main([str(spec), *argv])
        assert exit_.value.code == ExitCode.USAGE


def test_a_sweep_on_ray_writes_each_cell_and_the_aggregate(tmp_path, capsys):
    """Two reference-gait cells (the nominal robot and a perturbed one tied to the seed) and
    one whose motion cannot be read, on a local Ray with 2 CPUs."""
    (tmp_path / "broken.npz").write_bytes(b"not an archive")
    spec = write(tmp_path / "sweep.toml", SHORT + MOTION + """
[motions.broken]
source = "broken.npz"
[grid]
motions = ["ref"]
robots = ["sim", "sim-gap:{seed}"]
[[cells]]
motion = "broken"
""")
    out = tmp_path / "out"
    code = main([str(spec), "--out", str(out), "--engine", "ray", "--workers", "2", "--quiet"])
    printed = capsys.readouterr().out
    assert code == ExitCode.ERROR  # a cell failed; the others ran
    rows = {r["cell"]: r for r in csv.DictReader((out / "sweep.csv").open())}
    assert list(rows) == ["ref_default_sim_seed0", "ref_default_sim-gap-0_seed0",
                          "broken_default_sim_seed0"]
    assert list(next(iter(rows.values()))) == list(COLUMNS)
    broken = rows.pop("broken_default_sim_seed0")
    assert broken["status"] == "failed" and "broken.npz" in broken["message"]
    for name, row in rows.items():
        report = json.loads((out / "cells" / name / "report.json").read_text())
        assert row["status"] == "ok" and row["report"] == f"cells/{name}/report.json"
        assert report["config"]["robot"] == row["robot"] and report["config"]["seed"] == 0
        # success is hoap2-learn's exit status: the learned run stepped without falling
        final = report["runs"][report["learned_run"]]
        assert row["success"] == str(not final["fell"] and final["stepping"])
        assert row["exit_status"] == ("0" if row["success"] == "True" else row["exit_status"])
        assert float(row["gyro_y"]) == pytest.approx(final["gyro_rms"][1])
        assert float(row["wall_s"]) == pytest.approx(report["wall_time_s"])
        assert int(row["episodes"]) == sum(r["kind"] != "baseline" for r in report["runs"])
        assert row["gamma_ratio_unoptimised"] and row["baselines_beaten"].endswith("of 3")
        assert name in printed
    assert (out / "cells" / "ref_default_sim-gap-0_seed0" / "robot_gap.json").exists()
    document = json.loads((out / "sweep.json").read_text())
    assert document["run"]["engine"] == "ray" and "numpy" in document["software_versions"]
    assert "sim-gap:{seed}" in document["spec"]["text"]
    page = (out / "sweep.html").read_text()
    assert '<a href="cells/ref_default_sim_seed0/report.json">' in page
    assert '<a href="cells/broken_default_sim_seed0/">' in page
    # a rerun skips the finished cells and retries the failed one
    again = run_sweep(load_spec(spec), out)
    assert again.skipped == ["ref_default_sim_seed0", "ref_default_sim-gap-0_seed0"]
    assert again.errored == ["broken_default_sim_seed0"]


def _wait_for(predicate, process: subprocess.Popen, timeout_s: float = 240.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "the sweep did not get there in time"
        time.sleep(0.2)


def test_a_killed_sweep_resumes_without_rerunning_its_finished_cells(tmp_path):
    # the second cell learns 6 episodes: it is still learning when the driver is killed
    spec = write(tmp_path / "sweep.toml", SHORT + STEP_SEARCH + MOTION + """
[[cells]]
motion = "ref"
[[cells]]
motion = "ref"
seed = 1
settings = { episodes_per_scale = 6 }
""")
    out = tmp_path / "out"
    first, second = (out / "cells" / f"ref_default_sim_seed{s}" for s in (0, 1))
    driver = subprocess.Popen(
        [sys.executable, "-m", "planner.sweep_cli", str(spec), "--out", str(out), "--engine",
         "ray", "--workers", "1", "--quiet"], cwd=REPO, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)})
    try:  # the first cell finished, the second's first run committed to its checkpoint
        _wait_for(lambda: (first / "cell.json").exists() and (second / STATE_FILE).exists(),
                  driver)
        driver.send_signal(signal.SIGTERM)
        assert driver.wait(60) == ExitCode.INTERRUPTED
    finally:
        driver.kill()
        driver.communicate()
    finished = (first / "cell.json").read_bytes()
    assert not (second / "cell.json").exists()
    # a gait generated here first: placo's next one differs in its last digits, and the
    # resumed cell must learn the sweep's own (OUT/reference-gait.npz) to match its checkpoint
    load_motion(None)
    outcome = run_sweep(load_spec(spec), out)
    assert (out / REFERENCE_GAIT_FILE).is_file()
    assert outcome.skipped == [first.name] and not outcome.errored
    assert (first / "cell.json").read_bytes() == finished  # not rerun
    assert json.loads((first / "report.json").read_text())["invocations"] == 1
    resumed = json.loads((second / "report.json").read_text())
    assert resumed["invocations"] == 2 and resumed["finished"]
    assert [r["status"] for r in outcome.rows] == ["ok", "ok"]


@pytest.mark.parametrize("name, cells", [("quick.toml", 4), ("seeds.toml", 14)])
def test_the_example_specs_parse(name, cells):
    spec = load_spec(REPO / "examples" / "sweeps" / name)
    assert len(spec.cells) == cells
