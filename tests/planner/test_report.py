"""The learning report's table and the initial-vs-learned comparison."""

from __future__ import annotations

import pytest

from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import software_versions_line
from planner.report import (
    UNKNOWN,
    baseline_verdicts,
    budget,
    comparison,
    exit_status,
    format_report,
    format_table,
    format_verdicts,
    gamma,
    outcome,
    run_row,
    summary_lines,
)


def _run(index, kind, scale, gyro, fell=False):
    return {"run": index, "kind": kind, "scale": scale, "gyro_rms": gyro, "fell": fell,
            "fall_time": 1.5 if fell else None, "distance": 0.25, "steps": 12,
            "yaw_drift_deg": -3.0, "planning_s": 0.5 if kind == "episode" else None,
            "fit_s": 0.1 if kind == "episode" else None, "stepping": True,
            "lifted_share": 0.4, "touchdowns_per_cycle": 2.1, "cycle_steps": 100}


REPORT = {"source": {"kind": "reference-gait"}, "dim": 3, "method": "rbf",
          "config": {"mode": "phase", "predictor": "rbf"}, "start_scale": 0.5,
          "runs": [_run(0, "probe", 1.0, [1.0, 1.0, 1.0], fell=True),
                   _run(1, "episode", 0.5, [0.4, 0.2, 0.6]),
                   _run(2, "episode", 0.5, [0.3, 0.2, 0.4]),
                   _run(3, "final", 0.5, [0.1, 0.1, 0.2])]}


def test_table_aligns_columns():
    text = format_table([["1", "long value"], ["22", "x"]], ("a", "b"))
    lines = text.splitlines()
    assert len({len(line) for line in lines}) == 1
    assert lines[2].endswith("long value") and lines[3].startswith("22")
    assert format_table([["1", "x"]], ("aa", "b"), align="<").splitlines()[2] == "1   x"


def test_report_has_one_row_per_run_and_the_comparison():
    text = format_report(REPORT)
    # source, header and rule, runs, summary, budget
    assert len(text.splitlines()) == 1 + 2 + 4 + 2 + 1
    assert text.splitlines()[-2] == ("stepping: yes (a sole lifted 40% of the time, 2.1 "
                                     "touch-downs per cycle; stepping needs 10% and 2)")
    assert "1.5s" in text  # the probe's fall time
    assert "initial 0.400 / 0.200 / 0.600 (scale 0.50) → learned 0.100 / 0.100 / 0.200" in text
    summary = comparison(REPORT)
    assert summary["gyro_ratio"] == pytest.approx([4.0, 2.0, 3.0])
    assert summary["first_at_final_scale"]["run"] == 1


def test_no_comparison_before_the_final_run():
    assert comparison({**REPORT, "runs": REPORT["runs"][:3]}) is None
    assert "learned" not in format_report({**REPORT, "runs": REPORT["runs"][:3]})


def test_the_exit_status_is_that_of_the_learned_run():
    assert exit_status(REPORT) == ExitCode.SUCCESS
    final = REPORT["runs"][3]
    assert exit_status({**REPORT, "runs": [*REPORT["runs"][:3], {**final, "stepping": False}]}
                       ) == ExitCode.DID_NOT_STEP
    assert exit_status({**REPORT, "runs": [*REPORT["runs"][:3], {**final, "fell": True}]}
                       ) == ExitCode.FELL
    assert exit_status({**REPORT, "runs": REPORT["runs"][:3]}) == ExitCode.FELL  # none yet


def test_report_ends_with_the_versions_the_runs_were_made_with():
    versions = {"hoap2-eigenpose": "0.1.0", "numpy": "2.3.5", "mujoco": "4.1.0"}
    text = format_report({**REPORT, "software_versions": versions})
    assert text.splitlines()[-1] == software_versions_line(versions)


def test_what_a_fall_in_the_blend_changed_is_reported_and_not_compared():
    fell = {**_run(2, "blend_fall", 0.5, [2.0, 2.0, 2.0], fell=True),
            "change": "fell in the blend into the cycle at 1.50 s: the blend from home slowed "
                      "from 1.0 s to 2.0 s, the same cycle runs again"}
    report = {**REPORT, "runs": [*REPORT["runs"][:2], fell, *REPORT["runs"][2:]],
              "wall_time_s": 12.0, "invocations": 2}
    text = format_report(report)
    assert "run 2 fell in the blend into the cycle at 1.50 s: the blend from home slowed" in text
    assert comparison(report)["first_at_final_scale"]["run"] == 1  # not the blend fall
    assert text.splitlines()[-1] == "wall time 12.0 s over 2 invocations"


def _with_baselines(learned_cost, costs, fell=(False, False, False), learned_fell=False):
    """REPORT with its final run of Γ ``learned_cost`` and three baseline runs (4–6) of Γ
    ``costs`` as unoptimised, learned-duration and best even re-timing."""
    final = {**REPORT["runs"][3], "measured_cost": learned_cost, "fell": learned_fell,
             "fall_time": 2.0 if learned_fell else None, "cycle_steps": 150}
    baselines = [{**_run(4 + k, "baseline", 0.5, [0.2, 0.2, 0.2], fell=f),
                  "baseline": role, "measured_cost": cost, "cycle_steps": steps}
                 for k, (role, cost, f, steps) in enumerate(zip(
                     ("unoptimised", "learned_duration", "even"), costs, fell,
                     (100, 150, 180), strict=True))]
    return {**REPORT, "runs": [*REPORT["runs"][:3], final, *baselines], "learned_run": 3,
            "baselines": {"unoptimised": 4, "learned_duration": 5, "best_even": 6}}


def test_the_learned_run_beats_the_baselines_of_higher_measured_gamma():
    report = _with_baselines(0.1, [0.4, 0.2, 0.125])
    verdicts = baseline_verdicts(report)
    assert [(v["baseline"], v["beaten"]) for v in verdicts] == [
        ("unoptimised", True), ("learned_duration", True), ("best_even", True)]
    assert [v["gamma_ratio"] for v in verdicts] == pytest.approx([0.25, 0.5, 0.8])
    line = format_verdicts(report)
    assert line.startswith("baselines at scale 0.50: learned run 3 (150 cmds, Γ 0.100) beats "
                           "unoptimised (run 4, 100 cmds, Γ ratio 0.25); ")
    assert "does not beat" not in line and line in format_report(report).splitlines()
    assert "baseline unoptimised" in format_report(report)  # the baselines are table rows


def test_a_learned_run_that_beats_only_some_baselines_names_the_others():
    line = format_verdicts(_with_baselines(0.1, [0.4, 0.08, 0.05]))
    assert "beats unoptimised (run 4, 100 cmds, Γ ratio 0.25); does not beat re-timed to " in line
    assert "best even re-timing (run 6, 180 cmds, Γ ratio 2.00)" in line


def test_a_learned_run_of_higher_gamma_than_every_baseline_beats_none():
    report = _with_baselines(0.5, [0.4, 0.2, 0.1])
    assert not any(v["beaten"] for v in baseline_verdicts(report))
    assert "learned run 3 (150 cmds, Γ 0.500) beats none: unoptimised" in format_verdicts(report)


def test_a_baseline_that_falls_is_beaten_by_a_learned_run_that_stands_not_by_one_that_falls():
    report = _with_baselines(0.5, [0.4, 0.2, 0.1], fell=(False, True, True))
    assert [v["beaten"] for v in baseline_verdicts(report)] == [False, True, True]
    assert [v["gamma_ratio"] for v in baseline_verdicts(report)][1:] == [None, None]
    assert "re-timed to the learned duration (run 5, 150 cmds, fell)" in format_verdicts(report)
    fallen = _with_baselines(0.05, [0.4, 0.2, 0.1], fell=(False, True, True), learned_fell=True)
    assert gamma(fallen["runs"][3]) == float("inf")
    assert not any(v["beaten"] for v in baseline_verdicts(fallen))
    assert "beats none" in format_verdicts(fallen)


def test_no_verdict_without_baselines_or_before_they_ran():
    assert format_verdicts(REPORT) is None and baseline_verdicts(REPORT) == []
    partial = _with_baselines(0.1, [0.4, 0.2, 0.125])
    partial["baselines"] = {**partial["baselines"], "best_even": None}
    assert [v["baseline"] for v in baseline_verdicts(partial)] == ["unoptimised",
                                                                   "learned_duration"]


def test_the_outcome_is_the_learned_runs_success_fall_or_standing_still():
    assert outcome(REPORT) == "success"
    assert outcome(_with_baselines(0.1, [0.4, 0.2, 0.1], learned_fell=True)) == "fell"
    still = {**REPORT, "runs": [*REPORT["runs"][:3], {**REPORT["runs"][3], "stepping": False}]}
    assert outcome(still) == "did not step"
    assert outcome({**REPORT, "runs": REPORT["runs"][:3]}) == "unfinished"


def test_the_printed_report_is_its_rows_and_its_summary_lines():
    report = _with_baselines(0.1, [0.4, 0.2, 0.125])
    lines = format_report(report).splitlines()
    assert lines[-len(summary_lines(report)):] == summary_lines(report)
    assert lines[3].split() == run_row(report["runs"][0])


def test_figures_a_robot_cannot_measure_are_shown_as_unknown_and_its_stops_are_listed():
    """A robot behind a bridge that reports no trunk pose: distance and yaw are None (unknown,
    ``run_summary``), never 0.000 m; an emergency stop after a fall is named under the table."""
    runs = [{**r, "distance": None, "yaw_drift_deg": None} for r in REPORT["runs"]]
    runs[0]["emergency_stop"] = {"reason": "fall", "time": 1.5}
    text = format_report({**REPORT, "runs": runs})
    rows = text.splitlines()[3:7]
    assert all(row.count(UNKNOWN) == 2 for row in rows) and "0.000" not in text
    assert "unknown m, 12 steps (distance and yaw unknown: the robot reports no trunk pose)" \
        in text
    assert "run 0 emergency stop (fall) at 1.50 s" in text.splitlines()


def test_the_budget_counts_robot_episodes_apart_from_baselines_and_model_rollouts():
    runs = [{**run, "execute_s": 2.0} for run in REPORT["runs"]]
    runs[1].update(model_rollouts=50, model_steps=5000, identification_s=1.5)
    runs[2].update(model_rollouts=0, model_steps=700)
    runs.append({**_run(4, "identification", 0.5, [0.1, 0.1, 0.1]), "execute_s": 3.0})
    runs.append({**_run(5, "baseline", 0.5, [0.2, 0.2, 0.2]), "baseline": "unoptimised",
                 "execute_s": 4.0})
    cost = budget(runs, 30.0)
    # the probe, both episodes, the final run and the identification run; not the baseline
    assert cost["robot_episodes"] == 5 and cost["baseline_runs"] == 1
    assert (cost["model_rollouts"], cost["model_steps"]) == (50, 5700)
    assert cost["wall_s"] == {"robot": 11.0, "identification": 1.5, "optimisation": 1.0,
                              "model_fit": pytest.approx(0.2), "baselines": 4.0,
                              "total": 30.0}
    line = format_report({**REPORT, "runs": runs}).splitlines()[-1]
    assert line.startswith("budget: 5 robot episodes (+1 baseline runs), 50 model rollouts, "
                           "5700 model steps; wall: robot 11.0 s, identification 1.5 s, "
                           "optimisation 1.0 s, model fit 0.2 s, baselines 4.0 s")
