"""Planning speed of one motion cycle: the thesis's brute-force search against the faster
optimisers, on one core, with a realistically sized predictor trained on a synthetic plant.

Peer: the thesis (§7.7) took about 3 minutes for a 1-D (motion-phase) cycle and 20–30 minutes
for a 3-D one with a 3,000-kernel RBF network and brute-force search.

The plant: a torso "gyro" driven by the velocity of the posture point of the action,
p(φ, r, h) = (r cos φ, r sin φ, h), through a damped first-order response, plus a cost for
leaving the curve; recorded actions move along a closed curve at 0.005–0.08 rad per 10 ms step
(the plans take about 150 steps a cycle).

Run: ``python bench/planner_speed.py [--kernels 3000] [--quick]``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core, as the target says; set before numpy loads

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

from hoap2_description.angles import wrap_angle  # noqa: E402
from hoap2_description.fileio import software_versions_line  # noqa: E402
from planner.accuracy import prediction_accuracy  # noqa: E402
from planner.episode import Episode  # noqa: E402
from planner.exceptions import OutOfRangeWarning  # noqa: E402
from planner.generator import MotionGenerator  # noqa: E402
from planner.narx import NARX  # noqa: E402
from planner.rbf import TimeDelayRBF  # noqa: E402
from planner.search import BruteForce, CrossEntropy, ZoomSearch  # noqa: E402

COMMAND_PERIOD = 0.01  # s
EPSILON_PHASE = 0.08   # rad: the largest step of the recorded motion
EPSILON_OFFSETS = 0.15


class Loop:
    """A closed curve with the ``ActionSubspace`` API: r = 1 + 0.25 cos 2φ, h = 0.3 sin φ."""

    joint_names = ("right_hip_pitch", "right_knee", "left_hip_pitch", "left_knee")
    scale = 1.0

    def g(self, phi):
        phi = np.asarray(phi, dtype=float)
        return np.column_stack([1 + 0.25 * np.cos(2 * phi), 0.3 * np.sin(phi)])

    def to_joints(self, coords):
        return 0.3 * np.tanh(point(coords) @ np.array([[1, 0, 0.5, -1], [0, 1, 0.5, 1],
                                                       [0.5, 0.5, 1, 0]]))


def point(coords):
    """(N, 3) coordinates → (N, 3) Cartesian posture point."""
    return np.column_stack([coords[:, 1] * np.cos(coords[:, 0]),
                            coords[:, 1] * np.sin(coords[:, 0]), coords[:, 2]])


def plant(coords, loop, rng):
    """(T, 3) gyro, rad/s, for (T, 3) coordinates (s_{t+1} follows a_t, a_{t−1}): a damped
    response to the posture point's velocity, to the phase speed's distance from a natural
    0.04 rad a step, and to leaving the curve (offsets (0.05, −0.04) are best)."""
    velocity = np.diff(point(coords), axis=0) / COMMAND_PERIOD  # (T−1, 3) units/s
    speed = wrap_angle(np.diff(coords[:, 0])) - 0.04
    off_curve = coords[1:, 1:] - loop.g(coords[1:, 0]) - np.array([0.05, -0.04])
    drive = np.column_stack([
        np.tanh(0.3 * velocity[:, 1]) * 0.5 + 8 * speed + 2 * off_curve[:, 0],
        np.tanh(0.2 * velocity[:, 0] * velocity[:, 2]) + 2 * off_curve[:, 1],
        np.tanh(0.5 * velocity[:, 2]) * coords[1:, 1] + 3 * off_curve[:, 0] * off_curve[:, 1]])
    gyro = np.zeros((len(coords), 3))
    for t in range(1, len(coords) - 1):
        gyro[t + 1] = 0.6 * gyro[t] + 0.4 * drive[t - 1] + 0.003 * rng.normal(size=3)
    return gyro


def episodes(loop, rng, count, n_steps):
    out = []
    for _ in range(count):
        phi = np.mod(np.cumsum(rng.uniform(0.005, 0.08, n_steps)), 2 * np.pi)
        offsets = rng.uniform(-EPSILON_OFFSETS, EPSILON_OFFSETS, (n_steps, 2))
        coords = np.column_stack([phi, loop.g(phi) + offsets])
        out.append(Episode(plant(coords, loop, rng), coords))
    return out


def run(generator, optimiser, history, label, reference=None):
    generator.optimiser = optimiser
    started, cpu = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():  # counted in the table instead
        warnings.simplefilter("ignore", OutOfRangeWarning)
        plan = generator.plan_cycle(*history, COMMAND_PERIOD)
    elapsed, cpu = time.perf_counter() - started, time.process_time() - cpu
    same = "" if reference is None else (
        f"  same steps as brute force: mean Γ {generator.resolve(reference, optimiser).mean():.5f}"
        f" vs {reference.predicted_cost.mean():.5f}")
    print(f"  {label:<28} {cpu:6.2f} s CPU ({elapsed:6.2f} s wall) {plan.n_steps:4d} steps "
          f"{plan.metadata['timings']['candidates_evaluated']:8d} candidates  "
          f"{np.count_nonzero(plan.out_of_range):3d} out of range  "
          f"mean Γ {plan.predicted_cost.mean():.5f}{same}")
    return plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kernels", type=int, default=3000, help="RBF kernels to seed")
    parser.add_argument("--quick", action="store_true", help="smaller data and predictor")
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    kernels = 500 if args.quick else args.kernels
    loop, rng = Loop(), np.random.default_rng(0)
    data = episodes(loop, rng, 5, kernels + 200 if args.quick else max(kernels + 200, 3000))
    train, held_out = data[:4], data[4:]

    print(f"data: {sum(len(e) for e in train)} training rows, {len(held_out[0])} held out")
    started = time.perf_counter()
    rbf = TimeDelayRBF(n_kernels=kernels, rows_per_kernel=1, seed=0).fit(train)
    print(f"RBF fit: {time.perf_counter() - started:.1f} s, {rbf.fit_info['n_kernels']} of "
          f"{kernels} kernels kept, ridge {rbf.fit_info['ridge']:g}")
    print(prediction_accuracy(rbf, held_out))
    started = time.perf_counter()
    narx = NARX(hidden=8, seed=0).fit(train)
    print(f"NARX fit: {time.perf_counter() - started:.1f} s")
    print(prediction_accuracy(narx, held_out))

    lead_in = np.column_stack([np.mod([-0.08, -0.04, 0.0, 0.04], 2 * np.pi),
                               loop.g(np.mod([-0.08, -0.04, 0.0, 0.04], 2 * np.pi))])
    history = plant(lead_in, loop, rng)[2:4], lead_in[2:3]
    print("\nthesis (peer): 1-D ≈ 180 s a cycle, 3-D ≈ 1,200–1,800 s (brute force, 3,000 kernels)")
    for name, predictor in (("RBF", rbf), ("NARX", narx)):
        print(f"\n1-D motion phase, {name} (target ≤ 1 s):")
        phase = MotionGenerator(predictor, loop, epsilon_phase=EPSILON_PHASE)
        reference = run(phase, BruteForce(n_phase=256), history, "brute force, 256 phases")
        run(phase, BruteForce(n_phase=64), history, "brute force, 64 phases", reference)
        run(phase, ZoomSearch(), history, "zoom, 3 × 24 phases", reference)
        print(f"\n3-D (φ, r, h), {name} (target ≤ 10 s):")
        full = MotionGenerator(predictor, loop, epsilon_phase=EPSILON_PHASE, mode="full",
                               epsilon_offsets=EPSILON_OFFSETS)
        reference = run(full, BruteForce(n_phase=16, n_offset=11), history,
                        "brute force, 16 × 11 × 11")
        run(full, CrossEntropy(), history, "cross-entropy, 343 + 6 × 96", reference)


if __name__ == "__main__":
    main()
