"""The main job: loading a motion, preparing its cycle, and the whole pipeline's outputs."""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path

import numpy as np
import pytest

from eigenpose.subspace import ActionSubspace
from hoap2_description.fileio import software_versions
from hoap2_description.joints import WALKING_JOINTS, index_of
from hoap2_description.poses import home_pose
from hoap2_description.trajectory import JointTrajectory
from planner.config import LearningConfig
from planner.exceptions import LearningError
from planner.pipeline import (
    close_cycle,
    double_support_row,
    learn,
    learn_setup,
    load_motion,
    prepare_motion,
)
from planner.plan import Plan

MOCAP = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "mocap"
"""The real recordings (../shared/data/mocap)."""

SHORT = LearningConfig(cycles_per_episode=2, hold_duration=0.1, transition_duration=0.3,
                       settle=0.1, episodes_per_scale=1, scale_ladder=(), start_scale=1.0)


def test_prepare_motion_resamples_one_cycle_and_starts_nearest_home(sway_motion):
    # 60 Hz source, 1.2 s period: the cycle becomes 120 commands of 10 ms.
    motion = sway_motion(0.5, period=1.2, rate=60.0)
    setup = prepare_motion(motion, dim=4)
    assert setup.cycle_q.shape == (120, len(WALKING_JOINTS))
    assert setup.initial_coords.shape == (120, 4)
    assert setup.subspace.dim == 4 and setup.subspace.method == "spline"
    assert setup.source["cycle_period"] == pytest.approx(1.2, abs=0.02)
    home = home_pose()[index_of(list(WALKING_JOINTS))]
    distances = np.linalg.norm(setup.cycle_q - home, axis=1)
    assert distances[0] == pytest.approx(distances.min())
    # The coordinates reproduce the cycle through the subspace's components.
    model = setup.subspace.model
    np.testing.assert_allclose(setup.subspace.to_points(setup.initial_coords),
                               model.to_eigenposes(setup.cycle_q, 4), atol=1e-9)


def test_load_motion_reads_a_saved_trajectory_and_names_a_missing_file(sway_motion,
                                                                         tmp_path):
    path = sway_motion(0.5).save(tmp_path / "sway.npz")
    trajectory, description = load_motion(path)
    assert isinstance(trajectory, JointTrajectory) and description["kind"] == "trajectory"
    with pytest.raises(LearningError, match=r"nope\.bvh"):
        load_motion(tmp_path / "nope.bvh")
    with pytest.raises(LearningError, match="no such motion file"):
        load_motion(tmp_path)


def test_the_reference_gaits_identity_is_its_parameters_so_a_job_resumes_in_one_process():
    """placo's gait repeats only to ~1e-12 rad between calls in one process; the checkpoint's
    motion hash must not see that, or the same job is refused as another's."""
    hashes = {load_motion(None)[1]["sha256"] for _ in range(3)}
    assert len(hashes) == 1


def test_learn_writes_plan_report_plots_and_replay(sway_motion, tmp_path):
    path = sway_motion(0.5).save(tmp_path / "sway.npz")
    result = learn(path, tmp_path / "out", SHORT, progress=False)
    out = tmp_path / "out"
    for name in ("plan.npz", "subspace.npz", "learned_trajectory.npz", "report.json",
                 "gyro.png", "eigenposes.png", "replay.html"):
        assert (out / name).stat().st_size > 0, name
    report = json.loads((out / "report.json").read_text())
    assert [r["kind"] for r in report["runs"]][:2] == ["episode", "final"]
    assert {r["kind"] for r in report["runs"][2:]} == {"baseline"}  # planner.learning
    assert report["source"]["path"] == str(path)
    assert report["software_versions"] == software_versions()
    assert len(report["runs"][0]["gyro_rms"]) == 3
    np.testing.assert_array_equal(Plan.load(out / "plan.npz").coords, result.plan.coords)
    assert ActionSubspace.load(out / "subspace.npz").dim == 3
    learned = JointTrajectory.load(out / "learned_trajectory.npz")
    np.testing.assert_array_equal(learned.q, result.final_log.q_cmd)
    html = (out / "replay.html").read_text()
    assert "<html" in html.lower() and "animation" in html.lower()


def test_learn_setup_without_outputs_stops_early_and_resumes(sway_motion, tmp_path):
    setup = prepare_motion(sway_motion(0.5))
    partial = learn_setup(setup, tmp_path, SHORT, plots=False, replay=False, progress=False,
                          max_runs=1)
    assert not partial.report["finished"] and len(partial.report["runs"]) == 1
    done = learn_setup(setup, tmp_path, SHORT, plots=False, replay=False, progress=False)
    assert done.report["finished"] and done.report["runs"][1]["kind"] == "final"
    assert not (tmp_path / "gyro.png").exists()


def test_prepare_motion_scales_a_mocap_motion_about_home_from_double_support(sway_motion):
    motion = sway_motion(0.5)
    thesis = prepare_motion(motion, dim=3)
    assert thesis.subspace.centre is None and thesis.source["scaling_centre"] == "origin"
    assert prepare_motion(motion, dim=3, description={"kind": "mocap"}
                          ).source["cycle_start"] == "nearest_home"
    setup = prepare_motion(motion, dim=3, description={"kind": "mocap"},
                           start="double_support")
    assert setup.source["scaling_centre"] == "home"
    assert setup.source["cycle_start"] == "double_support"
    home = home_pose()[index_of(list(WALKING_JOINTS))]
    tiny = setup.subspace.scaled(1e-9)
    np.testing.assert_allclose(tiny.to_joints(tiny.loop(np.linspace(0, 6, 7))),
                               np.tile(home, (7, 1)), atol=1e-7)
    # The sway's double support: both knees straight (home), i.e. where neither bend is on.
    first = setup.cycle_q[0]
    knees = index_of(["left_knee", "right_knee"])
    walking = list(WALKING_JOINTS)
    np.testing.assert_allclose(first[[walking.index("left_knee"), walking.index("right_knee")]],
                               home_pose()[knees], atol=0.02)
    assert double_support_row(setup.cycle_q, tuple(walking)) == 0
    centred = prepare_motion(motion, dim=3, centre="double_support", start="nearest_home")
    np.testing.assert_allclose(centred.subspace.centre,
                               centred.cycle_q[double_support_row(centred.cycle_q,
                                                                  tuple(walking))])
    with pytest.raises(LearningError, match="scaling centre"):
        prepare_motion(motion, centre="mean")
    with pytest.raises(LearningError, match="cycle start"):
        prepare_motion(motion, start="middle")


def test_close_cycle_spreads_the_drift_so_the_cycle_repeats_without_a_jump():
    t = np.arange(41) / 40
    samples = np.column_stack([np.sin(2 * np.pi * t) + 0.8 * t, np.cos(2 * np.pi * t)])
    cycle = close_cycle(samples)
    assert cycle.shape == (40, 2)
    np.testing.assert_allclose(cycle[0], samples[0])
    repeated = np.vstack([cycle, cycle])
    steps = np.abs(np.diff(repeated, axis=0))
    assert steps.max() < 0.2  # the seam step is like any other (it was 0.8 + 0.16)
    np.testing.assert_allclose(cycle[:, 1], samples[:-1, 1], atol=1e-12)  # no drift, no change


def test_a_mocap_cycle_has_no_jump_where_it_repeats():
    """The CMU walk's cycle ends 1.6 rad (left arm yaw) away from where it starts; closed, its
    seam is no bigger than its other steps."""
    walk = MOCAP / "cmu_07_01_walk_iclone.bvh"
    trajectory, description = load_motion(walk)
    setup = prepare_motion(trajectory, 3, description=description)
    steps = np.abs(np.diff(np.vstack([setup.cycle_q, setup.cycle_q[:1]]), axis=0)).max(axis=1)
    assert steps[-1] <= 1.5 * np.percentile(steps[:-1], 99)


def test_the_sidesteps_contacts_make_the_filtered_cycle_step_the_humans_way():
    """The retargeted sidestep moves to +y. Judged by sole heights in the trunk's frame, its
    splayed, rolled soles give the wrong support and the filtered cycle goes nowhere; with
    the mocap's own stance it steps to +y, in the human's stance order."""
    from planner.balance import BalanceFilter
    from planner.runner import run_targets

    sidestep = MOCAP / "cmu_06_09_sideways_iclone.bvh"
    trajectory, description = load_motion(sidestep)
    setup = prepare_motion(trajectory, 20, "spline", description=description)
    assert trajectory.base_pose[-1, 1] - trajectory.base_pose[0, 1] > 0.5  # the human's way
    contacts = setup.contacts.contacts
    assert contacts.shape == (len(setup.cycle_q), 2)
    # one sole at a time carries the robot for most of the cycle: right, then left
    single = [("L" if c[0] else "R") for c in contacts if c.sum() == 1]
    assert len(single) > len(contacts) / 2
    # one run each, around the cycle (it starts nearest home, in a single support)
    assert sum(a != b for a, b in itertools.pairwise(single + single[:1])) == 2
    filter_ = BalanceFilter()
    moved = {}
    for name, cycle_contacts in (("heights", None), ("motion", contacts)):
        targets = run_targets(setup.subspace.model.joint_names, setup.cycle_q, 4, 0.01, 0.1,
                              0.3)
        full = None if cycle_contacts is None else np.vstack([
            np.ones((40, 2), dtype=bool), np.tile(cycle_contacts, (4, 1))])
        soles = filter_(targets.targets, 100.0, full).soles
        moved[name] = soles[-1, :, 1, 3].mean() - soles[0, :, 1, 3].mean()
    assert moved["motion"] > 0.3 and abs(moved["heights"]) < 0.1, moved


def test_a_human_walk_started_nearest_home_walks_on_a_perturbed_robot():
    """CMU 07_02 at scale 1.0, re-timed evenly from the source's 109 commands to 211 (its
    natural tempo bound's middle), on ``sim-gap:0``: started nearest home, where the swing
    sole passes the stance one, the blend from home keeps its soles side by side, and it
    walks. Before (a mocap cycle started in its split double support, the soles planted
    where the blend slid them apart) it fell at 1.1 s
    (docs/experiments/2026-12-18-cycle-start-and-stance.md)."""
    from planner.pipeline import MOCAP_LEARNING
    from planner.runner import Runner

    walk = MOCAP / "cmu_07_02_walk_iclone.bvh"
    trajectory, description = load_motion(walk)
    setup = prepare_motion(trajectory, 3, description=description)
    assert setup.source["cycle_start"] == "nearest_home"
    runner = Runner(LearningConfig(**MOCAP_LEARNING, robot="sim-gap:0"), setup.command_period)
    subspace = setup.subspace
    summary = runner.run(runner.coords_targets(
        subspace, subspace.stretched_loop(setup.initial_coords[:, 0], 211))).summary
    assert not summary["fell"] and summary["stepping"]
    assert summary["distance"] > 0.5


def test_a_resumed_jobs_wall_time_is_every_invocations(sway_motion, tmp_path):
    setup = prepare_motion(sway_motion(0.5))
    partial = learn_setup(setup, tmp_path, SHORT, plots=False, replay=False, progress=False,
                          max_runs=1, started=time.perf_counter() - 100.0)  # a slow start-up
    assert partial.report["wall_time_s"] > 100.0
    done = learn_setup(setup, tmp_path, SHORT, plots=False, replay=False, progress=False)
    saved = json.loads((tmp_path / "state.json").read_text())["invocation_wall_s"]
    assert len(saved) == 2 and saved[0] > 100.0 and 0 < saved[1] < 100.0
    assert done.report["invocations"] == 2
    assert done.report["wall_time_s"] == pytest.approx(sum(saved), abs=0.5)
    assert done.wall_time == done.report["wall_time_s"] > partial.report["wall_time_s"]


def test_restart_removes_the_old_checkpoint_and_outputs(sway_motion, tmp_path):
    setup = prepare_motion(sway_motion(0.5))
    learn_setup(setup, tmp_path, SHORT, plots=False, replay=False, progress=False)
    (tmp_path / "gyro.png").write_bytes(b"an old plot")
    again = learn_setup(setup, tmp_path, SHORT, plots=False, replay=False, progress=False,
                        restart=True)
    assert again.report["invocations"] == 1 and again.report["runs"][1]["kind"] == "final"
    assert not (tmp_path / "gyro.png").exists()
