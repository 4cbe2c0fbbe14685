"""The job's page, ``report.html``: one self-contained, offline HTML file built from a job's
``report.json`` and its checkpoint store, with

- a header: the outcome (``report.outcome``), the motion, the robot, the settings and the
  software versions;
- the runs' table (``report.COLUMNS``, the learned and the baseline runs marked, each run's
  peak joint speed against its limit) and the summary lines under it;
- the baselines: each one's Γ against the learned run's, their ratio and the verdict;
- the gyro and eigenpose figures (``planner.plots``) as inline SVG, their texts as SVG text;
- the meshcat replay (``replay.html``) embedded in an ``<iframe srcdoc>``: the page is the
  whole record, it still works when copied alone or when its folder is moved, at the cost of
  holding the replay a second time (2.9 MB of the default job's 3.4 MB page).

Nothing is fetched from the network: no CDN, no external stylesheet or script.
"""

from __future__ import annotations

import json
import os
from html import escape
from pathlib import Path
from typing import Any

from hoap2_description.fileio import atomic_write_bytes
from planner.checkpoint import CheckpointStore
from planner.exceptions import LearningError
from planner.report import (
    BASELINE_KIND,
    BASELINE_NAMES,
    BASELINES,
    COLUMNS,
    baseline_verdicts,
    format_verdicts,
    gamma,
    learned,
    outcome,
    run_row,
    summary_lines,
)

PAGE_NAME = "report.html"
"""The page's name in a job's ``--out``."""
REPORT_NAME = "report.json"
REPLAY_NAME = "replay.html"

STYLE = """
body { font-family: sans-serif; margin: 1.5em; color: #222; max-width: 1400px; }
h1 { font-size: 1.4em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right; white-space: nowrap; }
th { background: #f0f0f0; } td.text, th.text { text-align: left; }
tr[data-role="learned"] { background: #e3f4e3; font-weight: bold; }
tr[data-role="baseline"] { background: #eef0fa; }
td.over-limit { color: #b00; font-weight: bold; }
.outcome { display: inline-block; padding: 2px 10px; border-radius: 4px; color: #fff; }
.outcome-success { background: #2a7d2a; } .outcome-fell { background: #b02020; }
.outcome-did-not-step { background: #b07000; } .outcome-unfinished { background: #666; }
details { margin: 0.5em 0; } small { color: #555; }
figure { margin: 1em 0; } figure svg { max-width: 100%; height: auto; }
iframe { width: 100%; height: 540px; border: 1px solid #ccc; }
"""


def write_report_page(out_dir: str | os.PathLike, report: dict[str, Any] | None = None,
                      figures: dict[str, str] | None = None) -> Path:
    """Write ``report.html`` into the job directory ``out_dir`` atomically (``report_page``)
    and return its path. ``report``: the job's report dict (default: ``out_dir``'s
    ``report.json``); ``figures``: as ``report_page``'s."""
    out = Path(out_dir)
    if report is None:
        report = read_report(out / REPORT_NAME)
    return atomic_write_bytes(out / PAGE_NAME,
                              report_page(report, out, figures).encode("utf-8"))


def read_report(path: str | os.PathLike) -> dict[str, Any]:
    """A job's ``report.json``; a ``LearningError`` naming the file when it is missing or is
    not a learning report."""
    path = Path(path)
    try:
        report = json.loads(path.read_text())
    except FileNotFoundError:
        raise LearningError(f"{path}: no such file (expected the report.json of a "
                            "hoap2-learn --out directory)") from None
    except (OSError, ValueError) as error:
        raise LearningError(f"{path}: not a readable JSON report ({error})") from None
    missing = [k for k in ("runs", "config", "source") if not isinstance(report, dict)
               or k not in report]
    if missing:
        raise LearningError(f"{path}: field {missing[0]!r} is missing (expected a hoap2-learn "
                            "report with 'runs', 'config' and 'source')")
    return report


def report_page(report: dict[str, Any], out_dir: str | os.PathLike,
                figures: dict[str, str] | None = None) -> str:
    """The page of the job in ``out_dir`` that ``report`` describes, as HTML text. Its figures
    when the report lists a gyro plot among its files: ``figures``' inline SVGs ("gyro",
    "eigenposes"; ``planner.plots.save_figure``'s, drawn with the PNGs), or else drawn from the
    job's checkpoint store; the replay is embedded when the report lists one."""
    out = Path(out_dir)
    files = report.get("files", {})
    sections = [_header(report), _runs_section(report), _baselines_section(report)]
    if "gyro_plot" in files:
        sections.append(_figures_section(figures or _draw_figures(report, CheckpointStore(out))))
    replay = out / REPLAY_NAME
    if "replay" in files and replay.is_file():
        sections.append(_replay_section(replay.read_text(encoding="utf-8")))
    title = f"hoap2-learn: {_motion(report)}"
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
            + "\n".join(sections) + "\n</body>\n</html>\n")


def _motion(report: dict[str, Any]) -> str:
    source = report["source"]
    return str(source.get("path", source.get("kind", "?")))


def _table(header: list[str], rows: list[tuple[dict[str, str], list[str]]], table_id: str,
           text_columns: int = 1) -> str:
    """An HTML table; each row is (its ``<tr>`` attributes, its cells as HTML); the first
    ``text_columns`` columns are left-aligned."""
    def cls(k: int) -> str:
        return ' class="text"' if k < text_columns else ""

    head = "".join(f"<th{cls(k)}>{escape(h)}</th>" for k, h in enumerate(header))
    body = []
    for attributes, cells in rows:
        attrs = "".join(f' {name}="{escape(value)}"' for name, value in attributes.items())
        tds = "".join(cell if cell.startswith("<td") else f"<td{cls(k)}>{cell}</td>"
                      for k, cell in enumerate(cells))
        body.append(f"<tr{attrs}>{tds}</tr>")
    return (f'<table id="{table_id}">\n<thead><tr>{head}</tr></thead>\n<tbody>\n'
            + "\n".join(body) + "\n</tbody>\n</table>")


def _key_values(values: dict[str, Any], table_id: str) -> str:
    return _table(["name", "value"], [({}, [escape(str(k)), f'<td class="text">'
                                        f'{escape(json.dumps(v, default=str))}</td>'])
                                      for k, v in values.items()], table_id)


def _header(report: dict[str, Any]) -> str:
    verdict = outcome(report)
    source, identity = report["source"], report.get("identity", {})
    robot = identity.get("robot", {"name": report["config"].get("robot")})
    last = learned(report)
    facts = {
        "motion": f"{_motion(report)} ({source.get('kind', '?')}, sha256 "
                  f"{str(identity.get('motion', source.get('sha256', '?')))[:12]})",
        "robot": ", ".join(f"{k} {v}" for k, v in robot.items()),
        "eigenposes": f"{report.get('dim')}-D ({report.get('method')}), mode "
                      f"{report['config'].get('mode')}, predictor "
                      f"{report['config'].get('predictor')}",
        "learned run": "none yet" if last is None else f"run {last['run']} ({last['kind']}, "
                                                       f"scale {last['scale']:.2f})",
        "runs": f"{len(report['runs'])}, start scale {report.get('start_scale')}",
        "wall time": "-" if "wall_time_s" not in report else
                     f"{report['wall_time_s']:.1f} s over {report.get('invocations', 1)} "
                     "invocation(s)",
    }
    rows = "\n".join(f"<tr><th class=\"text\">{escape(k)}</th><td class=\"text\">{escape(v)}"
                     "</td></tr>" for k, v in facts.items())
    return (f"<header>\n<h1>hoap2-learn: {escape(_motion(report))}</h1>\n"
            f'<p>outcome: <span id="outcome" data-outcome="{escape(verdict)}" class="outcome '
            f'outcome-{verdict.replace(" ", "-")}">{escape(verdict)}</span></p>\n'
            f'<table id="facts">\n{rows}\n</table>\n'
            f"<details><summary>settings (LearningConfig)</summary>\n"
            f"{_key_values(report['config'], 'settings')}\n</details>\n"
            f"<details><summary>software versions</summary>\n"
            f"{_key_values(report.get('software_versions', {}), 'versions')}\n</details>\n"
            "</header>")


def _roles(report: dict[str, Any], index: int) -> list[str]:
    section = report.get("baselines") or {}
    return [BASELINE_NAMES[role] for role in BASELINES if section.get(role) == index]


def _runs_section(report: dict[str, Any]) -> str:
    last = learned(report)
    peak_column = COLUMNS.index("peak v/lim")
    rows = []
    for run in report["runs"]:
        cells = [escape(c) for c in run_row(run)]
        if last is not None and run["run"] == last["run"]:
            attributes, role = {"data-role": "learned"}, "learned"
        elif run["kind"] == BASELINE_KIND:
            attributes = {"data-role": "baseline"}
            role = "baseline: " + (", ".join(_roles(report, run["run"]))
                                   or "an even re-timing tried")
        else:
            attributes, role = {"data-role": ""}, ""
        peak = run.get("peak_joint_speed")
        if peak is not None:
            over = ' class="over-limit"' if peak["worst_ratio"] > 1 else ""
            cells[peak_column] = (f"<td{over}>{cells[peak_column]} <small>"
                                  f"{peak['worst_speed']:.2f} / {peak['worst_limit']:.1f} rad/s, "
                                  f"{escape(peak['worst_joint'])}</small></td>")
        rows.append(({"data-run": str(run["run"]), **attributes}, [escape(role), *cells]))
    summary = "\n".join(f"<li>{escape(line)}</li>" for line in summary_lines(report))
    return ('<section id="runs-section">\n<h2>Runs</h2>\n'
            "<p>One row per run, as <code>hoap2-learn</code> prints them; peak v/lim: the "
            "run's peak commanded joint speed over its limit (above 1: beyond the servos).</p>\n"
            + _table(["role", *COLUMNS], rows, "runs", text_columns=3)
            + f'\n<ul id="summary">\n{summary}\n</ul>\n</section>')


def _baselines_section(report: dict[str, Any]) -> str:
    verdicts, last = baseline_verdicts(report), learned(report)
    head = '<section id="baselines">\n<h2>Baselines</h2>\n'
    if not verdicts:
        return head + "<p>No baselines: they run after the final run.</p>\n</section>"

    def number(value: float) -> str:
        return "fell" if value == float("inf") else f"{value:.3f}"

    rows = [({"data-baseline": v["baseline"], "data-beaten": str(v["beaten"]).lower()},
             [escape(BASELINE_NAMES[v["baseline"]]), str(v["run"]), str(v["cycle_steps"]),
              number(gamma(report["runs"][v["run"]])), number(gamma(last)),
              "-" if v["gamma_ratio"] is None else f"{v['gamma_ratio']:.2f}",
              "beaten" if v["beaten"] else "not beaten"]) for v in verdicts]
    tempo = (report.get("baselines") or {}).get("tempo")
    bound = "" if not tempo else (
        f"<p>Tempo bound ({escape(str(tempo.get('mode')))}): cycle duration "
        f"{tempo.get('min_duration', 0):.2f} s to "
        + ("unbounded" if tempo.get("max_duration") is None
           else f"{tempo['max_duration']:.2f} s")
        + f"; the source's {tempo.get('source_duration', float('nan')):.2f} s, the feasible "
        f"{tempo.get('feasible_duration', float('nan')):.2f} s.</p>\n")
    return (head + f"<p>At the learned run's scale ({last['scale']:.2f}); Γ is the configured "
            "objective measured on the recorded states, lower is better; ratio: learned Γ / "
            "baseline Γ.</p>\n" + bound
            + _table(["baseline", "run", "cmds", "Γ", "learned Γ", "ratio", "verdict"], rows,
                     "baseline-table")
            + f'\n<p id="verdict">{escape(format_verdicts(report) or "")}</p>\n</section>')


def _draw_figures(report: dict[str, Any], store: CheckpointStore) -> dict[str, str]:
    from planner.plots import eigenpose_figure, figure_svg, gyro_figure_of

    return {"gyro": figure_svg(gyro_figure_of(store, report)),
            "eigenposes": figure_svg(eigenpose_figure(store, report))}


def _figures_section(figures: dict[str, str]) -> str:
    gyro, plans = figures["gyro"], figures["eigenposes"]
    return ('<section id="plots">\n<h2>Plots</h2>\n'
            f'<figure id="gyro-figure">{gyro}<figcaption>Torso gyro over the cycle: the initial '
            "and the learned run, and the baselines (gyro.png).</figcaption></figure>\n"
            f'<figure id="eigenpose-figure">{plans}<figcaption>The executed cycles in '
            "eigenpose space (eigenposes.png).</figcaption></figure>\n</section>")


def _replay_section(replay_html: str) -> str:
    return ('<section id="replay">\n<h2>Replay</h2>\n<p>The learned run in meshcat (drag to '
            "turn, scroll to zoom; the animation controls are at the top right). The same "
            "replay is in replay.html.</p>\n"
            f'<iframe id="replay-frame" title="meshcat replay of the learned run" '
            f'srcdoc="{escape(replay_html, quote=True)}"></iframe>\n</section>')
