"""Where the physics predictor's closed-loop gyro error comes from, against the simulator's truth
(for diagnosis only: nothing here reaches a predictor).

The runs of ``bench/predictor.py`` (``--robot``, default ``sim-gap:0``) are recorded, then each
run's commands are replayed on the same robot (the physics is deterministic; the sensor noise
does not touch it), keeping its full MuJoCo state after every period. Every cycle of the next
episodes (runs 2 on) is predicted from its start with the recorded commands, one rollout, under:

- the model: the robot's own (its perturbed 1 ms model), the nominal 1 ms or coarse one, the
  nominal with the centre-of-mass offset identified from the stance, or the robot's own but
  for one group of its perturbations;
- the start state: the simulator's, or the estimate from the robot's report, or that estimate
  with parts of it (trunk tilt, rates, height; joints; servo setpoints) taken from the truth.

Figures: closed-loop RMS error over the cycle / the gyro's RMS per axis (x y z), and for the
kept predictor the pitch-rate error's share in double support, single support and the 50 ms
after a touch-down, beside their shares of the time; the state estimate's errors at the cycles'
starts.

Run: ``OPENBLAS_NUM_THREADS=1 python bench/predictor_diagnosis.py [--robot sim-gap:SEED]``
(about 5 minutes on 2 cores).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core per thread; set before numpy loads

import argparse  # noqa: E402
import dataclasses  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

import planner.physics_model as physics_model  # noqa: E402
from bench.predictor import cycle_contexts, record  # noqa: E402
from hoap2_description.fileio import software_versions_line  # noqa: E402
from planner.identification import centre_of_mass_offset  # noqa: E402
from planner.physics_model import STATE, PhysicsModel, PhysicsParameters  # noqa: E402
from sim.model import DEFAULT_GAINS, FRICTION, build_model  # noqa: E402

TOUCH_DOWN_ROWS = 5
"""Rows after a sole's share of the load rises through ``SUPPORT_SHARE`` counted as touch-down."""


def true_states(runs, runner) -> None:
    """Each run's (T, nstate) full physics state after every period, replayed on a fresh robot
    from the runner's factory (settled as the run's was)."""
    factory = runner.robot_factory
    for index, run in enumerate(runs):
        factory.episodes = index
        factory(None)
        simulation = factory.last_robot.simulation
        states = []
        for command in run.log.q_cmd:
            simulation.step(command)
            state = np.empty(mujoco.mj_stateSize(simulation.model, STATE))
            mujoco.mj_getState(simulation.model, simulation.data, state, STATE)
            states.append(state)
        run.true_states = np.array(states)
        replayed = simulation.read()
        if not np.allclose(replayed.q, run.log.q[-1], atol=1e-9):
            raise RuntimeError(f"run {index}'s replay differs from its log")


class Case:
    """A model to roll (``PhysicsModel`` with a compiled model put in its place, when given)."""

    def __init__(self, delay: int, coarse: bool = False, model: mujoco.MjModel | None = None,
                 **parameters) -> None:
        self.physics = PhysicsModel(coarse=coarse, parameters=PhysicsParameters(
            delay_periods=delay, **parameters))
        if model is not None:
            self.physics.model = model
            self.physics._rollout_data = [mujoco.MjData(model)
                                          for _ in self.physics._rollout_data]


def truth_parts(physics: PhysicsModel, run, row: int, estimate, parts: tuple[str, ...]):
    """``estimate`` with ``parts`` replaced by the simulator's state at ``row`` (heading 0)."""
    nq, nv = physics.nominal.nq, physics.nominal.nv
    state = run.true_states[row]
    qpos, qvel = state[1:1 + nq], state[1 + nq:1 + nq + nv]
    act = state[1 + nq + nv:1 + nq + nv + physics.nominal.na]
    heading = Rotation.from_euler("z", -Rotation.from_quat(qpos[3:7], scalar_first=True)
                                  .as_euler("ZYX")[0])
    q, v, a = estimate.qpos.copy(), estimate.qvel.copy(), estimate.act.copy()
    if "trunk" in parts:
        q[2] = qpos[2]
        q[3:7] = (heading * Rotation.from_quat(qpos[3:7], scalar_first=True)).as_quat(
            scalar_first=True)
        v[0:3], v[3:6] = heading.apply(qvel[0:3]), qvel[3:6]
    if "tilt" in parts:
        q[3:7] = (heading * Rotation.from_quat(qpos[3:7], scalar_first=True)).as_quat(
            scalar_first=True)
    if "joints" in parts:
        q[7:], v[6:] = qpos[7:], qvel[6:]
    if "setpoints" in parts:
        a = act
    return dataclasses.replace(estimate, qpos=q, qvel=v, act=a)


def cycle_errors(case: Case, runs, parts: tuple[str, ...] | None):
    """Per-axis closed-loop error / gyro RMS over the runs' cycles from ``parts`` of the truth
    (None: the simulator's whole state), and the (rows, 3) errors with each row's phase."""
    physics = case.physics
    errors, signals, rows = [], [], []
    for run in runs:
        for _, begin, length in cycle_contexts(run):
            estimate = physics.estimate_state(run.log, begin - 1)
            state = truth_parts(physics, run, begin - 1, estimate,
                                ("trunk", "joints", "setpoints") if parts is None else parts)
            commands = run.log.q_cmd[begin:begin + length]
            ctrl, _ = physics.setpoint_ramp(physics.delayed(state.pending, commands), state.act)
            gyro, _ = physics.rollout(physics.initial_state(state)[None], ctrl[None])
            predicted = gyro[0] + physics.gyro_bias(run.log)
            measured = run.log.gyro[begin:begin + length]
            errors.append(np.sqrt(np.mean((predicted - measured) ** 2, axis=0)))
            signals.append(np.sqrt(np.mean(measured**2, axis=0)))
            rows.append((predicted - measured, phases(run.log.foot_force_totals[
                begin:begin + length])))
    return np.mean(errors, axis=0) / np.mean(signals, axis=0), rows


def phases(totals: np.ndarray) -> np.ndarray:
    """(L,) 0 double support, 1 single support, 2 touch-down, from (L, 2) sole force totals."""
    share = totals / np.maximum(totals.sum(axis=1, keepdims=True), 1e-9)
    on = share >= physics_model.SUPPORT_SHARE
    landed = np.zeros(len(totals), dtype=bool)
    for side in range(2):
        for row in np.flatnonzero(on[1:, side] & ~on[:-1, side]) + 1:
            landed[row:row + TOUCH_DOWN_ROWS] = True
    return np.where(landed, 2, np.where(on.all(axis=1), 0, 1))


def estimate_errors(runs) -> np.ndarray:
    """(2, 4) mean and RMS of the estimate's roll, pitch error (°), height error (mm) and
    pitch-rate error (rad/s) at the cycles' starts."""
    physics = PhysicsModel()
    rows = []
    for run in runs:
        for _, begin, _ in cycle_contexts(run):
            estimate = physics.estimate_state(run.log, begin - 1)
            truth = truth_parts(physics, run, begin - 1, estimate, ("trunk",))
            tilt = (Rotation.from_quat(estimate.qpos[3:7], scalar_first=True)
                    * Rotation.from_quat(truth.qpos[3:7], scalar_first=True).inv()).as_rotvec()
            rows.append([*np.degrees(tilt[:2]), 1000 * (estimate.qpos[2] - truth.qpos[2]),
                         estimate.qvel[4] - truth.qvel[4]])
    rows = np.array(rows)
    return np.array([rows.mean(axis=0), np.sqrt(np.mean(rows**2, axis=0))])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", default="sim-gap:0", help="sim-gap:SEED")
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    runs, runner = record(args.robot, [0.6, 0.8, 0.9], [1.0, 0.9, 1.25], 4)
    gap = runner.robot_factory.gap
    true_states(runs, runner)
    test, delay = runs[2:], gap.delay_periods
    offset = centre_of_mass_offset(PhysicsModel(), [run.log for run in runs[:2]])
    print(f"centre-of-mass offset from the stance of runs 0-1: {1000 * offset[0]:.2f}, "
          f"{1000 * offset[1]:.2f} mm")
    nominal_gap = gap.nominal()
    own = {  # the robot's own perturbations, or all but one group, into the nominal model
        "the robot's own": gap,
        "nominal + its servo kp, kv": dataclasses.replace(
            nominal_gap, stiffness_scale=gap.stiffness_scale, damping_scale=gap.damping_scale),
        "nominal + its friction": dataclasses.replace(nominal_gap,
                                                      friction_scale=gap.friction_scale),
        "nominal + its link masses": dataclasses.replace(nominal_gap,
                                                         mass_scale=gap.mass_scale),
        "nominal + its link centres of mass": dataclasses.replace(
            nominal_gap, com_offset=gap.com_offset),
        "its own but the link centres of mass and masses": dataclasses.replace(
            gap, com_offset=nominal_gap.com_offset, mass_scale=nominal_gap.mass_scale),
    }
    com = {"com_offset_x": float(offset[0]), "com_offset_y": float(offset[1])}
    cases = [(f"1 ms, {name}", Case(delay, model=build_model(DEFAULT_GAINS, 0.001, FRICTION,
                                                              perturbed)))
             for name, perturbed in own.items()]
    cases += [("1 ms, nominal", Case(delay)), ("coarse, nominal", Case(delay, coarse=True)),
              ("1 ms, nominal + identified centre of mass", Case(delay, **com)),
              ("coarse, nominal + identified centre of mass", Case(delay, coarse=True, **com))]
    print(f"\n{args.robot}: closed-loop error / gyro RMS x y z over {len(test)} next runs' "
          "cycles, recorded commands, one rollout (the robot's delay)")
    print(f"{'model':52s} {'true state':>16s} {'estimated':>16s}")
    for name, case in cases:
        true, _ = cycle_errors(case, test, None)
        estimated, _ = cycle_errors(case, test, ())
        print(f"{name:52s} {fmt(true):>16s} {fmt(estimated):>16s}", flush=True)
    robot = cases[0][1]
    print("\n1 ms, the robot's own model, from the estimate with parts of the truth:")
    for parts in (("tilt",), ("trunk",), ("joints",), ("setpoints",),
                  ("trunk", "joints", "setpoints")):
        print(f"  + true {'+'.join(parts):42s} {fmt(cycle_errors(robot, test, parts)[0])}",
              flush=True)
    print("\nthe state estimate at the cycles' starts: mean and RMS of roll °, pitch °, height "
          "mm, pitch rate rad/s; the coarse model + centre of mass from it")
    kept_depth = physics_model.PAD_DEPTH_BY_FRICTION
    for label, depth in (("with the pads' depth", kept_depth),
                         ("the pads on the floor", kept_depth * [1.0, 0.0, 0.0])):
        physics_model.PAD_DEPTH_BY_FRICTION = depth
        mean, rms = estimate_errors(test)
        print(f"  {label:22s} mean {fmt(mean)}   RMS {fmt(rms)}   closed-loop "
              f"{fmt(cycle_errors(cases[-1][1], test, ())[0])}", flush=True)
    physics_model.PAD_DEPTH_BY_FRICTION = kept_depth
    kept, rows = cycle_errors(cases[-1][1], test, ())
    squared = np.zeros(3)
    counts = np.zeros(3)
    for error, phase in rows:
        for k in range(3):
            squared[k] += np.sum(error[phase == k, 1] ** 2)
            counts[k] += np.sum(phase == k)
    print(f"\npitch-rate error of the coarse model + centre of mass (estimated; {fmt(kept)}) "
          "by phase, double / single / touch-down: share of the squared "
          f"error {fmt(squared / squared.sum())}, of the time {fmt(counts / counts.sum())}")


def fmt(values) -> str:
    return " ".join(f"{v:.2f}" for v in values)


if __name__ == "__main__":
    main()
