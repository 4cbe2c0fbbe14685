"""Speed of the eigenpose stage on one core, each against a peer in the same run.

A synthetic 10,000-frame, 25-joint periodic clip (100 Hz, 0.9 s period, noise; three joints still)
is fitted (ours vs a bare numpy.linalg.svd PCA of the same normalised data), cut into its cycle,
and embedded (3-D periodic RBF and 20-D periodic spline, on one cycle and on all 10,000 frames);
then g is evaluated at 10⁶ phases (ours vs scipy's CubicSpline called directly, vs np.interp).
Target: under 1 s each. Usage: python bench/eigenpose_speed.py [--repeat 5]
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core: set before numpy loads BLAS
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import time

import numpy as np
from scipy.interpolate import CubicSpline

from eigenpose.cycle import extract_cycle
from eigenpose.model import EigenposeModel
from eigenpose.subspace import ActionSubspace
from hoap2_description.fileio import software_versions_line
from hoap2_description.joints import JOINT_NAMES

FRAMES, RATE, PERIOD = 10_000, 100.0, 0.9
PHASES = 1_000_000


def clip(seed: int = 0) -> np.ndarray:
    """(FRAMES, 25) joint angles, rad."""
    rng = np.random.default_rng(seed)
    phase = 2 * np.pi * np.arange(FRAMES) / (RATE * PERIOD)
    joints = len(JOINT_NAMES)
    theta = (rng.uniform(0.1, 0.4, joints) * np.sin(phase[:, None] + rng.uniform(0, 6, joints))
             + rng.uniform(0, 0.06, joints) * np.sin(2 * phase[:, None] + rng.uniform(0, 6, joints))
             + 0.003 * rng.normal(size=(FRAMES, joints)))
    theta[:, 20:23] = 0.1
    return theta


def best_of(repeat: int, action):
    """(fastest wall time of ``repeat`` runs, s; the last result)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        result = action()
        times.append(time.perf_counter() - start)
    return min(times), result


def svd_pca(theta: np.ndarray):
    std = theta.std(axis=0)
    moving = std > 1e-9
    q = (theta[:, moving] - theta[:, moving].mean(axis=0)) / std[moving]
    _, s, vt = np.linalg.svd(q, full_matrices=False)
    return s**2 / (len(q) - 1), vt.T


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    theta = clip()
    rows = []

    def row(what, seconds, peer=None, peer_seconds=None):
        rows.append((what, seconds, peer, peer_seconds))

    t, model = best_of(args.repeat, lambda: EigenposeModel.fit(theta, JOINT_NAMES))
    t_peer, (values, _) = best_of(args.repeat, lambda: svd_pca(theta))
    assert np.allclose(values, model.eigenvalues[: len(values)], rtol=1e-8)
    row("fit EigenposeModel (10,000 × 25)", t, "numpy.linalg.svd PCA", t_peer)

    t, cycle = best_of(args.repeat, lambda: extract_cycle(theta, RATE))
    row(f"extract_cycle (period {cycle.period:.4f} s, true {PERIOD} s)", t)
    t, _ = best_of(args.repeat, lambda: extract_cycle(theta, RATE, method="average"))
    row(f"extract_cycle, average of {len(cycle.bounds)} cycles", t)

    one_cycle = model.to_eigenposes(cycle.q, 20)
    every_frame = model.to_eigenposes(theta, 20)
    subspaces = {}
    for label, points, dim, method in (("one cycle", one_cycle, 3, "rbf"),
                                       ("one cycle", one_cycle, 20, "spline"),
                                       ("all 10,000 frames", every_frame, 3, "rbf"),
                                       ("all 10,000 frames", every_frame, 20, "spline")):
        t, subspaces[(label, dim)] = best_of(args.repeat, lambda p=points, d=dim, m=method:
                                             ActionSubspace.fit(model, p[:, :d], m))
        row(f"ActionSubspace.fit {dim}-D {method}, {label}", t)

    phi = np.random.default_rng(1).uniform(0, 2 * np.pi, PHASES)
    for dim in (3, 20):
        subspace = subspaces[("one cycle", dim)]
        t, _ = best_of(args.repeat, lambda s=subspace: s.g(phi))
        # Peer: scipy's periodic CubicSpline through the same training points, called directly.
        order = np.argsort(subspace.coords[:, 0])
        knots = np.append(subspace.coords[order, 0], subspace.coords[order[0], 0] + 2 * np.pi)
        values = np.vstack([subspace.coords[order, 1:], subspace.coords[order[:1], 1:]])
        spline = CubicSpline(knots, values, bc_type="periodic", axis=0)
        wrapped = np.mod(phi - knots[0], 2 * np.pi) + knots[0]
        peer_time, _ = best_of(args.repeat, lambda s=spline, w=wrapped: s(w))
        peer = "scipy CubicSpline, called directly"
        row(f"g at 10⁶ phases, {dim}-D {subspace.method}", t, peer, peer_time)

    print(f"eigenpose speed, one core, best of {args.repeat}; target < 1 s each")
    print(f"{'operation':58s} {'ours s':>9s}   {'peer':36s} {'peer s':>8s}")
    for what, seconds, peer, peer_seconds in rows:
        peer_text = f"{peer:36s} {peer_seconds:8.4f}" if peer else ""
        flag = "" if seconds < 1 else "  OVER TARGET"
        print(f"{what:58s} {seconds:9.4f}   {peer_text}{flag}")


if __name__ == "__main__":
    main()
