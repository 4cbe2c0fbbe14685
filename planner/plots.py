"""Figures of a learning run: the gyro of the unoptimised and the learned motion (thesis Fig
4.6 / 4.9) and the executed cycles in eigenpose space (Fig 4.8 / 5.3 / 6.7), as PNG files or as
inline SVG for the job's page (``planner.html_report``).

Every run a figure draws is a line with a legend entry naming it ("run K"), and every line of
an axes has an SVG id: ``<panel>-run-<K>`` for a run, where ``<panel>`` is the axes' gid
(``GYRO_PANELS``, ``EIGENPOSE_PANEL``), and ``<panel>-line-<i>`` for any other line, so that a
page can be checked for runs drawn without a legend entry (``<panel>-legend``)."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hoap2_description.fileio import atomic_write_bytes
from hoap2_description.sensors import SensorLog
from planner.checkpoint import CheckpointStore
from planner.report import BASELINE_NAMES, BASELINES, CYCLE_RUNS, learned

GYRO_PANELS = ("gyro-x", "gyro-y", "gyro-z")
"""The SVG ids of the gyro figure's axes (x, y, z)."""
EIGENPOSE_PANEL = "eigenposes"
"""The SVG id of the eigenpose figure's axes."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(figure, path: str | os.PathLike) -> tuple[Path, str]:
    """``figure`` saved as a PNG at ``path`` (atomically), and as ``figure_svg``'s inline SVG
    for the report page: the figure is drawn once for both. Closes the figure."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    return atomic_write_bytes(path, buffer.getvalue()), figure_svg(figure)


def figure_svg(figure) -> str:
    """``figure`` as an inline ``<svg>`` element (no XML prologue), its texts as SVG text (not
    paths, so that a browser's DOM has the legend entries), every line of a gid'd axes given an
    id (see the module docstring); closes the figure."""
    plt = _pyplot()
    for ax in figure.axes:
        panel = ax.get_gid()
        for i, line in enumerate(ax.get_lines()):
            if panel is not None and line.get_gid() is None:
                line.set_gid(f"{panel}-line-{i}")
    buffer = io.StringIO()
    # a salt of its own per figure: the clip-path ids of two figures in one page stay distinct
    salt = next((ax.get_gid() for ax in figure.axes if ax.get_gid()), "figure")
    with plt.rc_context({"svg.fonttype": "none", "svg.hashsalt": salt}):
        figure.savefig(buffer, format="svg", bbox_inches="tight", metadata={"Date": None})
    plt.close(figure)
    text = buffer.getvalue()
    return text[text.index("<svg"):]


def _draw_run(ax, run: int, *data, label: str, **style) -> None:
    """One run as a line of ``ax`` (gid'd, see the module docstring) with its legend label."""
    ax.plot(*data, label=label, gid=f"{ax.get_gid()}-run-{run}", **style)


def _legend(ax, **options) -> None:
    ax.legend(**options).set_gid(f"{ax.get_gid()}-legend")


def _cycle_part(sensor_log: SensorLog) -> tuple[np.ndarray, np.ndarray]:
    start = int(sensor_log.metadata.get("cycle_start", 0))
    time = sensor_log.time[start:] - sensor_log.time[start]
    return time, sensor_log.gyro[start:]


def baseline_runs(report: dict[str, Any]) -> list[int]:
    """The distinct runs of ``report["baselines"]`` (``report.BASELINES`` order)."""
    section = report.get("baselines") or {}
    runs = [section.get(role) for role in BASELINES]
    return list(dict.fromkeys(k for k in runs if k is not None))


def _baseline_label(report: dict[str, Any], index: int) -> str:
    section, run = report["baselines"], report["runs"][index]
    roles = ", ".join(BASELINE_NAMES[role] for role in BASELINES if section.get(role) == index)
    return f"baseline {roles}, run {index} ({run['cycle_steps']} cmds)"


def shown_runs(report: dict[str, Any]) -> tuple[int, int]:
    """The runs the gyro figure compares: the first learning episode (the unoptimised motion at
    the start scale) and the learned run (``learned``; before the final run: the last
    episode)."""
    runs = [r for r in report["runs"] if r["kind"] in CYCLE_RUNS]
    return runs[0]["run"], (learned(report) or runs[-1])["run"]


def gyro_comparison_figure(initial: SensorLog, final: SensorLog, report: dict[str, Any],
                           baselines: Sequence[SensorLog] = ()):
    """Three panels (gyro x, y, z, rad/s; axes gids ``GYRO_PANELS``) of the cycle part of the
    initial and the learned run (``shown_runs``) and of ``baselines`` (the logs of
    ``baseline_runs(report)``, in that order), RMS in the legend: one entry for every run
    drawn. Returns the matplotlib figure."""
    plt = _pyplot()
    first, shown = (report["runs"][k] for k in shown_runs(report))
    drawn = baseline_runs(report)[:len(baselines)]
    labels = [f"initial, run {first['run']} (scale {first['scale']:.2f})",
              f"learned, run {shown['run']} (scale {shown['scale']:.2f})",
              *(_baseline_label(report, k) for k in drawn)]
    figure, axes = plt.subplots(3, 1, figsize=(8, 7 + len(baselines)), sharex=True)
    for ax, panel in zip(axes, GYRO_PANELS, strict=True):
        ax.set_gid(panel)
    for run, label, sensor_log in zip((first["run"], shown["run"], *drawn), labels,
                                      (initial, final, *baselines), strict=True):
        time, gyro = _cycle_part(sensor_log)
        rms = np.sqrt(np.mean(gyro**2, axis=0))
        for axis, ax in enumerate(axes):
            _draw_run(ax, run, time, gyro[:, axis], lw=0.9, alpha=0.8,
                      label=f"{label}, RMS {rms[axis]:.3f}")
    for axis, ax in zip("xyz", axes, strict=True):
        ax.set_ylabel(f"gyro {axis} (rad/s)")
        _legend(ax, loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time since the cycle started (s)")
    figure.suptitle("Torso gyro before and after learning"
                    + (", and the baselines" if baselines else ""))
    figure.tight_layout()
    return figure


def gyro_figure_of(store: CheckpointStore, report: dict[str, Any]):
    """``gyro_comparison_figure`` of the runs of ``store`` that ``report`` describes: its
    ``shown_runs`` and its baselines."""
    initial, final = (store.log(k) for k in shown_runs(report))
    return gyro_comparison_figure(initial, final, report,
                                  [store.log(k) for k in baseline_runs(report)])


def eigenpose_figure(store: CheckpointStore, report: dict[str, Any]):
    """The executed cycle of every episode and final run in ``store`` as a curve through its
    first three eigenpose components (axes gid ``EIGENPOSE_PANEL``; the initial one dashed, the
    learned run's bold), and the unoptimised baseline's (dotted grey; the re-timed baselines
    follow its path at other speeds), each with a legend entry. Returns the matplotlib
    figure."""
    plt = _pyplot()
    runs = [r for r in report["runs"] if r["kind"] in CYCLE_RUNS]
    subspace = store.subspace(runs[0]["run"])
    shown = shown_runs(report)[1]
    unoptimised = (report.get("baselines") or {}).get("unoptimised")
    drawn = [*runs, *([] if unoptimised is None else [report["runs"][unoptimised]])]
    figure = plt.figure(figsize=(8 + 2 * (len(drawn) // 25), 6))
    ax = figure.add_subplot(projection="3d")
    ax.set_gid(EIGENPOSE_PANEL)
    colours = plt.cm.viridis(np.linspace(0, 1, len(runs)))
    for k, run in enumerate(drawn):
        points = subspace.to_points(store.executed(run["run"])["coords"])[:, :3]
        first, last = run is runs[0], run["run"] == shown
        if k == len(runs):  # the unoptimised baseline, drawn last
            style, label = {"color": "0.5", "lw": 1.4, "ls": ":"}, _baseline_label(
                report, run["run"]) + "; the re-timed baselines follow its path"
        else:
            style = {"color": "k" if first else colours[k], "lw": 2.2 if last else 0.9,
                     "ls": "--" if first else "-"}
            label = (("initial, " if first else "learned, " if last else "")
                     + f"{run['kind']}, run {run['run']} (scale {run['scale']:.2f})")
        _draw_run(ax, run["run"], *points.T, label=label, **style)
    ax.set_xlabel("eigenpose 1")
    ax.set_ylabel("eigenpose 2")
    ax.set_zlabel("eigenpose 3")
    _legend(ax, fontsize=7, loc="upper left", bbox_to_anchor=(1.08, 1.0),
            ncol=1 + len(drawn) // 25)
    ax.set_title("Executed cycles in eigenpose space")
    return figure
