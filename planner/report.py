"""The learning report as a table: one row per run (scale, commands per cycle, gyro RMS per
axis, fall, distance, steps, yaw, peak joint speed against its limit, planning time), what the
loop changed after a fall in the blend, the unoptimised-vs-learned comparison, whether the
learned motion steps, the verdict against the baselines (``baseline_verdicts``) and what the
learning cost (``budget``: robot episodes, model rollouts, the wall-time split)."""

from __future__ import annotations

import math
from typing import Any

from hoap2_description.exitcodes import ExitCode
from hoap2_description.fileio import software_versions_line
from hoap2_description.walk import STEPPING_LIFTED_SHARE, STEPPING_TOUCHDOWNS

CYCLE_RUNS = ("episode", "final")
"""The kinds of run (``planner.learning``) that measure the motion: a learning episode and the
final run. The others are "probe" (the start scale's search) and "blend_fall" (a run that fell
in the blend into its cycle, repeated with a slower blend) and ``BASELINE_KIND``."""
BASELINE_KIND = "baseline"
"""The kind of a baseline run: executed after the final run with no learning, never an episode
nor a candidate for the learned plan (``planner.learning``)."""
BASELINES = ("unoptimised", "learned_duration", "best_even")
"""The baselines of a report's ``baselines`` section, each the index of a baseline run: the
unoptimised cycle at the learned run's scale, that cycle re-timed evenly to the learned plan's
duration, and the best even re-timing within the tempo bound."""
BASELINE_NAMES = {"unoptimised": "unoptimised", "learned_duration": "re-timed to the learned "
                  "duration", "best_even": "best even re-timing"}

UNKNOWN = "unknown"
"""How a figure the robot cannot measure (``run_summary``'s None: distance and yaw without a
trunk pose, on a robot behind a bridge) is shown."""

COLUMNS = ("run", "kind", "scale", "cmds", "gyro x", "gyro y", "gyro z", "Γ", "fell", "dist m",
           "steps", "yaw °", "peak v/lim", "plan s", "fit s")


def run_row(run: dict[str, Any]) -> list[str]:
    """A run's cells of the report's table (``COLUMNS``)."""
    fell = "no" if not run["fell"] else f"{run['fall_time']:.1f}s"
    timing = [f"{run[k]:.2f}" if run.get(k) is not None else "-" for k in ("planning_s", "fit_s")]
    kind = run["kind"] if run["kind"] != BASELINE_KIND else f"baseline {run['baseline']}"
    peak = run.get("peak_joint_speed")
    cost = run.get("measured_cost")
    return [str(run["run"]), kind, f"{run['scale']:.2f}", str(run.get("cycle_steps", "-")),
            *(f"{v:.3f}" for v in run["gyro_rms"]), "-" if cost is None else f"{cost:.3f}",
            fell, _figure(run["distance"], ".3f"), str(run["steps"]),
            _figure(run["yaw_drift_deg"], "+.1f"),
            "-" if peak is None else f"{peak['worst_ratio']:.2f}", *timing]


def _figure(value: float | None, spec: str) -> str:
    return UNKNOWN if value is None else format(value, spec)


def format_table(rows: list[list[str]], header: tuple[str, ...] | list[str],
                 align: str = ">") -> str:
    """Plain-text table; ``align`` ">" right-aligns the cells, "<" left-aligns them."""
    widths = [max(len(str(c)) for c in column) for column in zip(header, *rows, strict=True)]

    def line(cells) -> str:
        return "  ".join(f"{c!s:{align}{w}}" for c, w in zip(cells, widths, strict=True))

    return "\n".join([line(header), line("-" * w for w in widths), *map(line, rows)])


def learned(report: dict[str, Any]) -> dict[str, Any] | None:
    """The run that executed the learned plan (``report["learned_run"]``; older reports: the
    final run). None before the final run."""
    runs = report["runs"]
    final = [r for r in runs if r["kind"] == "final"]
    if not final:
        return None
    index = report.get("learned_run")
    return final[-1] if index is None else runs[index]


def exit_status(report: dict[str, Any]) -> ExitCode:
    """``hoap2-learn``'s verdict on a report, its ``outcome``: SUCCESS when the learned run
    stepped without falling, FELL when it fell (or there is none yet), DID_NOT_STEP when it
    stood without stepping."""
    return OUTCOME_EXIT_STATUS[outcome(report)]


def gamma(run: dict[str, Any]) -> float:
    """A run's measured Γ (``measured_cost``) for comparisons: ∞ for a run that fell or
    recorded no cycle."""
    cost = run.get("measured_cost")
    return math.inf if run["fell"] or cost is None else float(cost)


def baseline_verdicts(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Per baseline of ``report["baselines"]`` that has run (``BASELINES`` order): its run,
    whether the learned run (``learned``, at the same scale) beats it — it did not fall, and
    the baseline fell or has a higher measured Γ — and ``gamma_ratio``, learned Γ / baseline
    Γ (None when either fell). Empty without baselines."""
    section, last = report.get("baselines"), learned(report)
    if not section or last is None:
        return []
    verdicts = []
    for role in BASELINES:
        if section.get(role) is None:
            continue
        baseline = report["runs"][section[role]]
        ours, theirs = gamma(last), gamma(baseline)
        verdicts.append({
            "baseline": role, "run": section[role], "cycle_steps": baseline["cycle_steps"],
            "fell": baseline["fell"],
            "beaten": not last["fell"] and (baseline["fell"] or ours < theirs),
            "gamma_ratio": ours / theirs if math.isfinite(ours) and 0 < theirs < math.inf
            else None})
    return verdicts


def format_verdicts(report: dict[str, Any]) -> str | None:
    """The summary line against the baselines: which the learned run beats, by what ratio of Γ,
    or that it beats none; None without baselines."""
    verdicts, last = baseline_verdicts(report), learned(report)
    if not verdicts:
        return None

    def name(v: dict[str, Any]) -> str:
        ratio = "fell" if v["fell"] else (
            "learned fell" if v["gamma_ratio"] is None else f"Γ ratio {v['gamma_ratio']:.2f}")
        return (f"{BASELINE_NAMES[v['baseline']]} (run {v['run']}, {v['cycle_steps']} cmds, "
                f"{ratio})")

    beaten = [name(v) for v in verdicts if v["beaten"]]
    kept = [name(v) for v in verdicts if not v["beaten"]]
    head = (f"baselines at scale {last['scale']:.2f}: learned run {last['run']} "
            f"({last['cycle_steps']} cmds, Γ {gamma(last):.3f}) ")
    if not beaten:
        return head + "beats none: " + "; ".join(kept)
    return head + "beats " + "; ".join(beaten) + (
        f"; does not beat {'; '.join(kept)}" if kept else "")




def outcome(report: dict[str, Any]) -> str:
    """The job's outcome by its learned run (``learned``): "success" when it stepped without
    falling, "fell", "did not step", or "unfinished" before the final run."""
    last = learned(report)
    if last is None:
        return "unfinished"
    if last["fell"]:
        return "fell"
    return "success" if last.get("stepping") else "did not step"


OUTCOME_EXIT_STATUS = {"success": ExitCode.SUCCESS, "fell": ExitCode.FELL,
                       "unfinished": ExitCode.FELL, "did not step": ExitCode.DID_NOT_STEP}
"""``outcome`` → the exit status of ``hoap2-learn`` (``exit_status``)."""


def budget(runs: list[dict[str, Any]], wall_time_s: float | None = None) -> dict[str, Any]:
    """What the learning cost: ``robot_episodes``, every run on the robot the learning uses
    (probes, episodes, blend falls, the final run, identification runs), apart from
    ``baseline_runs``; ``model_rollouts`` (whole-cycle predictions of the cycle search) and
    ``model_steps`` (one-step predictions, of either search); and the wall time, s, split into
    ``robot`` (the learning's runs), ``identification`` (model identification, where a
    predictor does it), ``optimisation`` (planning), ``model_fit`` (predictor fits) and
    ``baselines`` (the baseline runs), beside the job's ``total``."""
    learning = [r for r in runs if r["kind"] != BASELINE_KIND]
    baselines = [r for r in runs if r["kind"] == BASELINE_KIND]

    def total(rows: list[dict[str, Any]], key: str) -> float:
        return float(sum(r.get(key) or 0.0 for r in rows))

    return {"robot_episodes": len(learning), "baseline_runs": len(baselines),
            "model_rollouts": int(total(runs, "model_rollouts")),
            "model_steps": int(total(runs, "model_steps")),
            "wall_s": {"robot": total(learning, "execute_s"),
                       "identification": total(runs, "identification_s"),
                       "optimisation": total(runs, "planning_s"),
                       "model_fit": total(runs, "fit_s"),
                       "baselines": total(baselines, "execute_s"), "total": wall_time_s}}


def format_budget(report: dict[str, Any]) -> str:
    """One line of ``budget``: the robot's and the model's counts and the wall-time split."""
    cost = budget(report["runs"], report.get("wall_time_s"))
    wall = cost["wall_s"]
    split = ", ".join(f"{name.replace('_', ' ')} {wall[name]:.1f} s" for name in (
        "robot", "identification", "optimisation", "model_fit", "baselines"))
    return (f"budget: {cost['robot_episodes']} robot episodes (+{cost['baseline_runs']} "
            f"baseline runs), {cost['model_rollouts']} model rollouts, {cost['model_steps']} "
            f"model steps; wall: {split}")


def comparison(report: dict[str, Any]) -> dict[str, Any] | None:
    """The first episode (the unoptimised motion at the start scale) against the learned run
    (``learned``, at the highest scale where a plan stood). None before the final run."""
    runs = [r for r in report["runs"] if r["kind"] in CYCLE_RUNS]
    last = learned(report)
    if last is None:
        return None
    first = runs[0]
    same_scale = [r for r in runs if abs(r["scale"] - last["scale"]) < 1e-9]
    return {"initial": first, "final": last, "first_at_final_scale": same_scale[0],
            "gyro_ratio": [a / b if b > 0 else float("inf")
                           for a, b in zip(first["gyro_rms"], last["gyro_rms"], strict=True)]}


def format_report(report: dict[str, Any]) -> str:
    """The per-run table, a summary line and the versions the runs were made with."""
    source = report.get("source", {})
    lines = [f"source: {source.get('path', source.get('kind', '?'))}, {report['dim']}-D "
             f"eigenposes ({report['method']}), mode {report['config']['mode']}, predictor "
             f"{report['config']['predictor']}, start scale {report['start_scale']}"]
    lines.append(format_table([run_row(r) for r in report["runs"]], COLUMNS))
    return "\n".join([*lines, *summary_lines(report)])


def summary_lines(report: dict[str, Any]) -> list[str]:
    """The lines under the table: what the loop changed after a fall in the blend, the
    emergency stops, the initial-vs-learned comparison, stepping, the verdict against the
    baselines, the wall time and the versions the runs were made with."""
    lines = [f"run {r['run']} {r['change']}" for r in report["runs"] if r.get("change")]
    lines += [f"run {r['run']} emergency stop ({stop['reason']}) at {stop['time']:.2f} s"
              for r in report["runs"] if (stop := r.get("emergency_stop"))]
    summary = comparison(report)
    if summary is not None:
        first, last = summary["initial"], summary["final"]
        lines.append("gyro RMS x/y/z: initial " + " / ".join(f"{v:.3f}" for v in
                                                           first["gyro_rms"])
                     + f" (scale {first['scale']:.2f}) → learned "
                     + " / ".join(f"{v:.3f}" for v in last["gyro_rms"])
                     + f" (scale {last['scale']:.2f}); learned run {last['run']} "
                     + f"({last['kind']}) " + ("fell" if last["fell"] else "did not fall")
                     + f", {_figure(last['distance'], '.3f')} m, {last['steps']} steps"
                     + (" (distance and yaw unknown: the robot reports no trunk pose)"
                        if last["distance"] is None else ""))
        lines.append(f"stepping: {'yes' if last.get('stepping') else 'no'} (a sole lifted "
                     f"{last.get('lifted_share', float('nan')):.0%} of the time, "
                     f"{last.get('touchdowns_per_cycle', float('nan')):.1f} touch-downs per "
                     f"cycle; stepping needs {STEPPING_LIFTED_SHARE:.0%} and "
                     f"{STEPPING_TOUCHDOWNS})")
    verdict = format_verdicts(report)
    if verdict is not None:
        lines.append(verdict)
    lines.append(format_budget(report))
    if "wall_time_s" in report:
        invocations = report.get("invocations", 1)
        lines.append(f"wall time {report['wall_time_s']:.1f} s"
                     + (f" over {invocations} invocations" if invocations > 1 else ""))
    if "software_versions" in report:
        lines.append(software_versions_line(report["software_versions"]))
    return lines
