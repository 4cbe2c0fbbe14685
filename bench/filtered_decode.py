"""Speed of the physics predictor's decoding with the balance filter on: what each candidate
cycle of the whole-cycle search (``--predictor physics --search cma``) costs before its
rollout, in one process and on the predictor's ``DecodePool`` of two workers.

Each candidate (the cycle parameters of ``LearningLoop._cycle_plan``, drawn uniformly in their
box with seed 0) is decoded by ``planner.physics_predictor.runner_decoder``: the run of its
cycle three times after the hold and the blend, through the balance filter, of which the middle
cycle is kept. Peer, in the same run: the same run filtered whole (every frame solved, as the
decoder did before ``run_targets``'s ``balanced_cycle``, and as the robot's runs are), its middle
cycle kept, in one process. Printed per motion: the candidates' cycle lengths, CPU and wall
seconds per candidate in one process, the wall seconds per candidate on the pool (the
predictor's path: a generation's candidates at once), the speed-ups, and the largest joint
difference from the peer.

Motions: the reference gait (``LearningConfig()``'s defaults) and CMU 07_01 (``hoap2-learn``'s
defaults for a mocap file, ``MOCAP_LEARNING``), both at scale 1.0 with the natural tempo.

Run: ``OPENBLAS_NUM_THREADS=1 python bench/filtered_decode.py [--candidates 12]`` (on an idle
machine: the pool's figure needs two free cores).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core; set before numpy loads

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from hoap2_description.fileio import software_versions_line  # noqa: E402
from planner.config import LearningConfig  # noqa: E402
from planner.cycle_parameters import CycleParameterisation  # noqa: E402
from planner.decode_pool import DecodePool  # noqa: E402
from planner.learning import LearningLoop  # noqa: E402
from planner.physics_predictor import runner_decoder  # noqa: E402
from planner.pipeline import MOCAP_LEARNING, load_motion, prepare_motion  # noqa: E402
from planner.runner import scale_coords  # noqa: E402

WALK = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap" / \
    "cmu_07_01_walk_iclone.bvh"
SCALE = 1.0


def whole_run_decoder(runner, subspace):
    """The peer: the decoder with every frame of the run solved."""
    names = tuple(subspace.model.joint_names)

    def decode(coords):
        targets = runner.joint_targets(names, subspace.to_joints(coords),
                                       runner.cycle_contacts(coords), n_cycles=3)
        start = targets.cycle_start + targets.cycle_length
        return targets.targets[start:start + targets.cycle_length]

    return decode


def timed(decode, candidates):
    """(outputs, CPU s per candidate, wall s per candidate)."""
    started, cpu = time.perf_counter(), time.process_time()
    out = [decode(c) for c in candidates]
    n = len(candidates)
    return out, (time.process_time() - cpu) / n, (time.perf_counter() - started) / n


def bench_motion(label, source, config, n_candidates, folder):
    trajectory, description = load_motion(source)
    setup = prepare_motion(trajectory, 3, description=description)
    loop = LearningLoop(setup.subspace, setup.initial_coords, Path(folder) / label, config,
                        command_period=setup.command_period, source=setup.source,
                        contacts=setup.contacts)
    fewest, nominal, most = loop.cycle_durations(SCALE)
    parameters = CycleParameterisation(scale_coords(setup.initial_coords, SCALE), fewest,
                                       nominal, most, rate_knots=config.cycle_rate_knots)
    low, high = parameters.bounds
    rng = np.random.default_rng(0)
    candidates = [parameters.coords(rng.uniform(low, high)) for _ in range(n_candidates)]
    subspace = setup.subspace.scaled(SCALE)
    peer, peer_cpu, peer_wall = timed(whole_run_decoder(loop.runner, subspace), candidates)
    decode = runner_decoder(loop.runner, subspace)
    ours, cpu, wall = timed(decode, candidates)
    pool = DecodePool(2)
    pool.map(decode, candidates[:2])  # the fork, once per fitted predictor
    started = time.perf_counter()
    pooled = pool.map(decode, candidates)
    pool_wall = (time.perf_counter() - started) / len(candidates)
    pool.close()
    difference = max(float(np.max(np.abs(a - b))) for a, b in zip(peer, ours, strict=True))
    difference = max(difference, *(float(np.max(np.abs(a - b)))
                                   for a, b in zip(peer, pooled, strict=True)))
    lengths = [len(c) for c in candidates]
    print(f"\n{label} at scale {SCALE}: {n_candidates} candidates of {min(lengths)}–"
          f"{max(lengths)} commands (bound {fewest}–{most})")
    print(f"  peer, the whole run solved: {peer_cpu:6.3f} s CPU ({peer_wall:6.3f} s wall) "
          "per candidate")
    print(f"  the kept cycle solved:      {cpu:6.3f} s CPU ({wall:6.3f} s wall) per candidate"
          f"  ({peer_cpu / cpu:.2f}× less CPU)")
    print(f"  the same on 2 workers:                       ({pool_wall:6.3f} s wall) per "
          f"candidate  ({peer_wall / pool_wall:.2f}× less wall than the peer)")
    print(f"  largest joint difference from the peer: {difference:.2e} rad")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=12,
                        help="candidate cycles per motion (one CMA-ES generation: 12)")
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    print(f"load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as folder:
        bench_motion("reference gait", None, LearningConfig(), args.candidates, folder)
        bench_motion("CMU 07_01", WALK, LearningConfig(**MOCAP_LEARNING), args.candidates,
                     folder)


if __name__ == "__main__":
    main()
