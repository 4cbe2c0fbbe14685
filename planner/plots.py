"""Figures of a learning run: the gyro of the unoptimised and the learned motion (thesis Fig
4.6 / 4.9) and the executed cycles in eigenpose space (Fig 4.8 / 5.3 / 6.7)."""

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


def _save(figure, path: str | os.PathLike) -> Path:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    plt.close(figure)
    return atomic_write_bytes(path, buffer.getvalue())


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


def plot_gyro_comparison(initial: SensorLog, final: SensorLog, report: dict[str, Any],
                         path: str | os.PathLike,
                         baselines: Sequence[SensorLog] = ()) -> Path:
    """``gyro_comparison_figure`` saved as a PNG at ``path``."""
    return _save(gyro_comparison_figure(initial, final, report, baselines), path)


def gyro_comparison_figure(initial: SensorLog, final: SensorLog, report: dict[str, Any],
                           baselines: Sequence[SensorLog] = ()):
    """Three panels (gyro x, y, z, rad/s) of the cycle part of the initial and the learned run
    and of ``baselines`` (the logs of ``baseline_runs(report)``, in that order), RMS in the
    legend: one entry for every run drawn. Returns the matplotlib figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in report["runs"] if r["kind"] in CYCLE_RUNS]
    shown = learned(report) or runs[-1]
    labels = [f"initial (scale {runs[0]['scale']:.2f})",
              f"learned, run {shown['run']} (scale {shown['scale']:.2f})",
              *(_baseline_label(report, k) for k in baseline_runs(report)[:len(baselines)])]
    figure, axes = plt.subplots(3, 1, figsize=(8, 7 + len(baselines)), sharex=True)
    for label, sensor_log in zip(labels, (initial, final, *baselines), strict=True):
        time, gyro = _cycle_part(sensor_log)
        rms = np.sqrt(np.mean(gyro**2, axis=0))
        for axis, ax in enumerate(axes):
            ax.plot(time, gyro[:, axis], lw=0.9, alpha=0.8,
                    label=f"{label}, RMS {rms[axis]:.3f}")
    for axis, ax in zip("xyz", axes, strict=True):
        ax.set_ylabel(f"gyro {axis} (rad/s)")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time since the cycle started (s)")
    figure.suptitle("Torso gyro before and after learning"
                    + (", and the baselines" if baselines else ""))
    figure.tight_layout()
    return figure


def plot_plans_in_eigenpose_space(store: CheckpointStore, report: dict[str, Any],
                                  path: str | os.PathLike) -> Path:
    """The executed cycle of every episode of the runs in ``store`` as a curve through its first
    three eigenpose components (the initial one dashed, the learned run's bold)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in report["runs"] if r["kind"] in CYCLE_RUNS]
    subspace = store.subspace(runs[0]["run"])
    figure = plt.figure(figsize=(7, 6))
    ax = figure.add_subplot(projection="3d")
    shown = learned(report) or runs[-1]
    colours = plt.cm.viridis(np.linspace(0, 1, len(runs)))
    for colour, run in zip(colours, runs, strict=True):
        points = subspace.to_points(store.executed(run["run"])["coords"])[:, :3]
        first, last = run is runs[0], run["run"] == shown["run"]
        ax.plot(*points.T, color="k" if first else colour, lw=2.2 if last else 0.9,
                ls="--" if first else "-",
                label=f"{run['kind']} {run['run']} (scale {run['scale']:.2f})"
                if first or last else None)
    ax.set_xlabel("eigenpose 1")
    ax.set_ylabel("eigenpose 2")
    ax.set_zlabel("eigenpose 3")
    ax.legend(fontsize=8)
    ax.set_title("Executed cycles in eigenpose space")
    figure.tight_layout()
    return _save(figure, path)
