"""PNG figures after the thesis (matplotlib, Agg backend): accuracy accumulation (Fig 3.4/6.2),
the eigenpose loop with robot poses (Fig 3.5), the embedding (Fig 3.6), scaling (Fig 3.8) and a
segmentation. Every function writes ``path`` atomically and returns it."""

from __future__ import annotations

import io
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from eigenpose.model import EigenposeModel
from eigenpose.segmentation import Segmentation
from eigenpose.stickfigure import bones, full_pose
from eigenpose.subspace import ActionSubspace
from hoap2_description.fileio import atomic_write_bytes

LOOP_SAMPLES = 400


def _save(figure, path: str | os.PathLike) -> Path:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(figure)
    return atomic_write_bytes(path, buffer.getvalue())


def _axes3d(figure, position, title: str, labels=("PC 1", "PC 2", "PC 3")):
    axes = figure.add_subplot(position, projection="3d")
    axes.set_title(title)
    axes.set_xlabel(labels[0])
    axes.set_ylabel(labels[1])
    axes.set_zlabel(labels[2])
    return axes


def plot_accuracy(curves: dict[str, tuple[EigenposeModel, np.ndarray | None]],
                  path: str | os.PathLike) -> Path:
    """Accuracy (%) and joint RMS error (deg) against components, one line per label.
    curves: label → (model, joint angles (N, m) rad for the RMS error, or None)."""
    figure, (share, error) = plt.subplots(1, 2, figsize=(11, 4))
    for label, (model, theta) in curves.items():
        components = np.arange(1, model.m + 1)
        share.plot(components, 100 * model.accuracy(), "o-", label=label)
        if theta is not None:
            error.plot(components, np.degrees(model.rms_error(theta)), "o-", label=label)
    share.set(xlabel="principal components", ylabel="accuracy (explained variance) %",
              title="Accuracy accumulation", ylim=(0, 101))
    error.set(xlabel="principal components", ylabel="joint RMS error, deg",
              title="Reconstruction error")
    for axes in (share, error):
        axes.grid(True)
        axes.legend()
    return _save(figure, path)


def _stick(axes, q25, title: str) -> None:
    for (a, b) in bones(q25):
        axes.plot([a[0], b[0]], [a[2], b[2]], "k-", lw=1.5)
    axes.set_title(title, fontsize=9)
    axes.set_aspect("equal")
    axes.set_xlim(-0.15, 0.2)
    axes.set_ylim(-0.25, 0.3)
    axes.axis("off")


def plot_loop(model: EigenposeModel, theta: np.ndarray, path: str | os.PathLike,
              poses: int = 6, cycle: tuple[int, int] | None = None) -> Path:
    """Fig 3.5: the clip's eigenposes in the first three components, ``poses`` numbered frames
    drawn as stick figures (side view, x forward, z up) from the model's inverse mapping.
    theta: (N, m) joint angles, rad. cycle: [start, stop) frames to highlight."""
    x = model.to_eigenposes(theta, 3)
    chosen = np.linspace(*(cycle or (0, len(x))), poses, endpoint=False).astype(int)
    figure = plt.figure(figsize=(3 + 1.6 * poses, 6))
    grid = figure.add_gridspec(2, poses, height_ratios=(3, 1.3))
    axes = _axes3d(figure, grid[0, :], "Eigenposes of the clip (first three components)")
    axes.plot(*x.T, ".", color="tab:blue", ms=3)
    if cycle is not None:
        axes.plot(*x[cycle[0]:cycle[1]].T, "-", color="tab:red", lw=1.5, label="cycle")
        axes.legend()
    for number, frame in enumerate(chosen, start=1):
        axes.text(*x[frame], str(number), color="k", fontsize=11, weight="bold")
    reconstructed = full_pose(model.to_joints(x[chosen]), model.joint_names)
    for number, (frame, q25) in enumerate(zip(chosen, reconstructed, strict=True), start=1):
        _stick(figure.add_subplot(grid[1, number - 1]), q25, f"{number}: frame {frame}")
    return _save(figure, path)


def plot_embedding(subspace: ActionSubspace, path: str | os.PathLike) -> Path:
    """Fig 3.6: training points (blue) and the learned curve g (red) in the first three eigenpose
    components with the cylindrical frame's axes, and r, h₁ … against φ."""
    phi = np.linspace(0, 2 * np.pi, LOOP_SAMPLES)
    curve = subspace.to_points(subspace.loop(phi))
    points = subspace.to_points(subspace.coords)
    figure = plt.figure(figsize=(12, 5))
    axes = _axes3d(figure, 121, f"Action subspace ({subspace.method}, n = {subspace.dim})")
    axes.plot(*points[:, :3].T, ".", color="tab:blue", label="training points")
    axes.plot(*curve[:, :3].T, "-", color="tab:red", label="g(φ)")
    length = 0.5 * np.max(np.linalg.norm(points - subspace.frame.origin, axis=1))
    for column, name in zip(range(3), ("x_θ", "y_θ", "h₁"), strict=True):
        tip = subspace.frame.origin[:3] + length * subspace.frame.basis[:3, column]
        axes.plot(*np.column_stack([subspace.frame.origin[:3], tip]), "k-")
        axes.text(*tip, name)
    axes.legend()
    profile = figure.add_subplot(122)
    labels = ["r"] + [f"h{k}" for k in range(1, subspace.dim - 1)]
    values = subspace.g(phi)
    for k in range(min(4, subspace.dim - 1)):
        line, = profile.plot(phi, values[:, k], label=labels[k])
        profile.plot(subspace.coords[:, 0], subspace.scale * subspace.coords[:, k + 1], ".",
                     color=line.get_color())
    profile.set(xlabel="φ, rad", ylabel="coordinate", title="[r, h…] = g(φ)")
    profile.grid(True)
    profile.legend()
    return _save(figure, path)


def plot_scales(subspace: ActionSubspace, path: str | os.PathLike,
                scales: tuple[float, ...] = (0.3, 0.5, 1.0, 2.0)) -> Path:
    """Fig 3.8: the learned loop scaled by each f about the frame's origin (first three
    components)."""
    phi = np.linspace(0, 2 * np.pi, LOOP_SAMPLES)
    figure = plt.figure(figsize=(7, 6))
    axes = _axes3d(figure, 111, "Action subspace scaling")
    for f in scales:
        curve = subspace.scaled(f).to_points(subspace.loop(phi))
        axes.plot(*curve[:, :3].T, "-", label=f"f = {f:g}")
    axes.plot(*subspace.frame.origin[:3], "k+", ms=12, label="origin")
    axes.legend()
    return _save(figure, path)


def plot_segmentation(result: Segmentation, path: str | os.PathLike,
                      joins: list[int] | None = None) -> Path:
    """Features coloured by pattern (after merging and reallocation) with each pattern's network
    curve, and a timeline of the final segments; ``joins``: known boundaries to mark."""
    figure = plt.figure(figsize=(12, 5))
    axes = _axes3d(figure, 121, "Segments in feature space", ("f1", "f2", "f3"))
    colours = plt.get_cmap("tab10")
    for s in result.segments:
        axes.plot(*result.features[s.start:s.stop].T, ".", ms=3, color=colours(s.pattern % 10))
    for k, network in enumerate(result.networks):
        axes.plot(*network.curve().T, "-", color=colours(k % 10), lw=2)
    timeline = figure.add_subplot(122)
    for s in result.segments:
        timeline.barh(0, s.stop - s.start, left=s.start, color=colours(s.pattern % 10),
                      edgecolor="k")
    for frame in joins or []:
        timeline.axvline(frame, color="r", ls="--")
    timeline.set(xlabel="frame", yticks=[], title="patterns over time (red: known joins)")
    return _save(figure, path)
