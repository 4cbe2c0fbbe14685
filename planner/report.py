"""The learning report as a table: one row per run (scale, commands per cycle, gyro RMS per
axis, fall, distance, steps, yaw, peak joint speed against its limit, planning time), what the
loop changed after a fall in the blend, the unoptimised-vs-learned comparison, whether the
learned motion steps, and the verdict against the baselines (``baseline_verdicts``)."""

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

COLUMNS = ("run", "kind", "scale", "cmds", "gyro x", "gyro y", "gyro z", "Γ", "fell", "dist m",
           "steps", "yaw °", "peak v/lim", "plan s", "fit s")


def _row(run: dict[str, Any]) -> list[str]:
    fell = "no" if not run["fell"] else f"{run['fall_time']:.1f}s"
    timing = [f"{run[k]:.2f}" if run.get(k) is not None else "-" for k in ("planning_s", "fit_s")]
    kind = run["kind"] if run["kind"] != BASELINE_KIND else f"baseline {run['baseline']}"
    peak = run.get("peak_joint_speed")
    cost = run.get("measured_cost")
    return [str(run["run"]), kind, f"{run['scale']:.2f}", str(run.get("cycle_steps", "-")),
            *(f"{v:.3f}" for v in run["gyro_rms"]), "-" if cost is None else f"{cost:.3f}",
            fell, f"{run['distance']:.3f}", str(run["steps"]), f"{run['yaw_drift_deg']:+.1f}",
            "-" if peak is None else f"{peak['worst_ratio']:.2f}", *timing]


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
    """``hoap2-learn``'s verdict on a report: SUCCESS when the learned run (``learned``)
    stepped without falling, FELL when it fell (or there is none yet), DID_NOT_STEP when it
    stood without stepping."""
    final = learned(report)
    if final is None or final["fell"]:
        return ExitCode.FELL
    return ExitCode.SUCCESS if final.get("stepping") else ExitCode.DID_NOT_STEP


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
    lines.append(format_table([_row(r) for r in report["runs"]], COLUMNS))
    lines += [f"run {r['run']} {r['change']}" for r in report["runs"] if r.get("change")]
    summary = comparison(report)
    if summary is not None:
        first, last = summary["initial"], summary["final"]
        lines.append("gyro RMS x/y/z: initial " + " / ".join(f"{v:.3f}" for v in
                                                           first["gyro_rms"])
                     + f" (scale {first['scale']:.2f}) → learned "
                     + " / ".join(f"{v:.3f}" for v in last["gyro_rms"])
                     + f" (scale {last['scale']:.2f}); learned run {last['run']} "
                     + f"({last['kind']}) " + ("fell" if last["fell"] else "did not fall")
                     + f", {last['distance']:.3f} m, {last['steps']} steps")
        lines.append(f"stepping: {'yes' if last.get('stepping') else 'no'} (a sole lifted "
                     f"{last.get('lifted_share', float('nan')):.0%} of the time, "
                     f"{last.get('touchdowns_per_cycle', float('nan')):.1f} touch-downs per "
                     f"cycle; stepping needs {STEPPING_LIFTED_SHARE:.0%} and "
                     f"{STEPPING_TOUCHDOWNS})")
    verdict = format_verdicts(report)
    if verdict is not None:
        lines.append(verdict)
    if "wall_time_s" in report:
        invocations = report.get("invocations", 1)
        lines.append(f"wall time {report['wall_time_s']:.1f} s"
                     + (f" over {invocations} invocations" if invocations > 1 else ""))
    if "software_versions" in report:
        lines.append(software_versions_line(report["software_versions"]))
    return "\n".join(lines)
