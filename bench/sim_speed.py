"""Real-time factor of the simulated HOAP-2 (1 kHz physics, 10 ms commands, one core).

Cases: standing at the home pose, and a sinusoidal weight shift (hip/ankle roll sway, 2 s
period; targets change every command period). Each runs through ``Simulation.step`` (the
Python command layer), and, as peers on the same model and the same controls, through a raw
loop (ctrl set from the recorded array, then ``sim.simulation.advance``: the same batched
``mj_step`` calls with sensors evaluated once a period) and ``mujoco.rollout`` on one thread (in C,
but evaluating and returning the sensors at every physics step). The peers must end in the very
same state (checked). Figures: median of --repeats runs, wall-clock and process (CPU) time.

    python bench/sim_speed.py [--seconds 20] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco
import numpy as np
from mujoco import rollout

from hoap2_description.fileio import software_versions_line
from hoap2_description.joints import index_of
from hoap2_description.poses import home_pose
from sim.simulation import Simulation, advance


def weight_shift(periods: int, command_period: float) -> np.ndarray:
    """(periods, 25) targets: pelvis swaying ±0.15 rad in roll over the feet, 2 s period."""
    t = np.arange(periods) * command_period
    roll = 0.15 * np.sin(2 * np.pi * t / 2.0)
    targets = np.tile(home_pose(), (periods, 1))
    hips = index_of(["left_hip_roll", "right_hip_roll"])
    ankles = index_of(["left_ankle_roll", "right_ankle_roll"])
    targets[:, hips] -= roll[:, None]
    targets[:, ankles] += roll[:, None]
    return targets


def timed(function) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    function()
    return time.perf_counter() - wall, time.process_time() - cpu


def measure(targets: np.ndarray, simulation: Simulation) -> dict[str, tuple[float, float]]:
    """{case: (wall s, cpu s)} for the command layer and its two peers over ``targets``."""
    model, data = simulation.model, simulation.data
    n = simulation.steps_per_command

    def command_layer():
        simulation.reset()
        for q in targets:
            simulation.step(q)

    # Record the controls the command layer sent, and its final state, for the peers.
    simulation.reset()
    start = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, start, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    controls = []
    for q in targets:
        simulation.step(q)
        controls.append(data.ctrl.copy())
    controls = np.array(controls)
    final_qpos = data.qpos.copy()

    def raw_loop():
        mujoco.mj_resetData(model, data)  # zero solver warm start, as after Simulation.reset
        mujoco.mj_setState(model, data, start, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        for ctrl in controls:
            data.ctrl[:] = ctrl
            advance(model, data, n)

    per_step = np.repeat(controls, n, axis=0)[None]
    rollout_data = mujoco.MjData(model)
    result = {}

    def with_rollout():
        result["state"], _ = rollout.rollout(model, rollout_data, start[None], per_step,
                                             control_spec=mujoco.mjtState.mjSTATE_CTRL,
                                             initial_warmstart=np.zeros((1, model.nv)))

    times = {"Simulation.step": timed(command_layer), "raw mj_step loop": timed(raw_loop),
             "mujoco.rollout": timed(with_rollout)}
    raw_final = data.qpos.copy()
    rollout_final = result["state"][0, -1, 1:1 + model.nq]  # a state is time, qpos, ...
    if not (np.array_equal(raw_final, final_qpos) and np.array_equal(rollout_final, final_qpos)):
        raise RuntimeError("a peer did not reproduce the command layer's final state")
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated s per run")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    core = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {core})
    simulation = Simulation()
    periods = round(args.seconds / simulation.command_period)
    cases = {"standing": np.tile(home_pose(), (periods, 1)),
             "weight shift": weight_shift(periods, simulation.command_period)}
    print(f"mujoco {mujoco.__version__}, physics {1 / simulation.physics_dt:.0f} Hz, commands "
          f"every {simulation.command_period * 1000:.0f} ms, {args.seconds:g} s simulated, "
          f"pinned to core {core}, median of {args.repeats}")
    print(f"{'case':<14}{'runner':<18}{'physics steps/s':>16}{'× real time':>13}"
          f"{'× (cpu time)':>14}")
    for case, targets in cases.items():
        runs = [measure(targets, simulation) for _ in range(args.repeats)]
        for runner in runs[0]:
            wall = np.median([r[runner][0] for r in runs])
            cpu = np.median([r[runner][1] for r in runs])
            steps = periods * simulation.steps_per_command
            print(f"{case:<14}{runner:<18}{steps / wall:>16,.0f}{args.seconds / wall:>12.1f}×"
                  f"{args.seconds / cpu:>13.1f}×")


if __name__ == "__main__":
    main()
