"""The physics predictor (issue 14 item 4) against the thesis's predictors, over the *next*
episodes, and its model's speed and accuracy against the robot's own simulation.

Runs: the reference gait (3 eigenposes, no balance filter, as the reference-gait case runs it)
on ``--robot`` (default ``sim-gap:0``) with the real runner, ``--cycles`` cycles each, at
scales × even re-timings (``--scales``, ``--retimings``: the cycle's commands × factor). The
first ``--train`` runs are the episodes so far: every predictor is fitted on them (the physics
predictor identifies its parameters on them); the others are the next episodes, each predicted
from its own context.

Figures (on the next episodes' recorded cycles, each run up to a fall):
- closed-loop: each cycle from its start (the context: the run so far) predicted whole; the
  RMS error per gyro axis over the cycle, averaged over cycles, against the gyro's own RMS
  (goal ≤ 0.5× on every axis);
- one-step: each row predicted from the row before, RMS per axis, against "next = current";
- Spearman's ρ between the predicted and the measured Γ (the objective's mean over a cycle)
  over every cycle of every run (goal ≥ 0.8).
Beside the physics predictor (alone and with a TD-RBF residual) the thesis's TD-RBF and NARX,
through ``RolloutCyclePredictor`` (the whole-cycle search's adapter).

Cost: wall ms per candidate cycle of one ``predict_cycles`` call of 16 (the whole-cycle
search's inner loop).

Speed: physics steps/s of the predictor's coarse model (5 ms) and of the robot's 1 ms model
through ``mujoco.rollout``, one thread and batched on every core, against ``Simulation.step``
(the peer, in the same run, on the same commands); and their gyro against each other's over the
recorded cycles (coarse − fine, against the gyro's RMS).

Run: ``OPENBLAS_NUM_THREADS=1 python bench/predictor.py`` (about 5–10 minutes on 2 cores).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core per thread; set before numpy loads

import argparse  # noqa: E402
import time  # noqa: E402
from types import SimpleNamespace  # noqa: E402

import numpy as np  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402

from hoap2_description.fileio import software_versions_line  # noqa: E402
from hoap2_description.poses import home_pose  # noqa: E402
from planner.config import LearningConfig  # noqa: E402
from planner.cycle_predictor import RolloutCyclePredictor  # noqa: E402
from planner.episode import Episode  # noqa: E402
from planner.identification import IdentificationOptions  # noqa: E402
from planner.physics_model import PhysicsModel, centre_of_mass_in_trunk  # noqa: E402
from planner.physics_predictor import (  # noqa: E402
    ENSEMBLE_TILT,
    PhysicsPredictor,
    runner_decoder,
)
from planner.pipeline import load_motion, prepare_motion  # noqa: E402
from planner.runner import Runner, cycle_episode, scale_coords  # noqa: E402
from planner.tempo import retime_coords  # noqa: E402
from sim.model import FRICTION, build_model  # noqa: E402
from sim.simulation import Simulation  # noqa: E402

ORDER = 2
CANDIDATES = 16
"""Candidates per batch of the cost figure: the whole-cycle search predicts a generation in one
call."""


def record(robot: str, scales, retimings, cycles: int) -> tuple[list[SimpleNamespace], Runner]:
    config = LearningConfig(robot=robot, balance=False, cycles_per_episode=cycles)
    runner = Runner(config, 0.01)
    trajectory, description = load_motion(None)
    setup = prepare_motion(trajectory, 3, None, 0.01, description)
    runs = []
    for scale in scales:
        for factor in retimings:
            coords = scale_coords(setup.initial_coords, scale)
            if factor != 1.0:
                coords = retime_coords(coords, round(len(coords) * factor))
            subspace = setup.subspace.scaled(scale)
            targets = runner.coords_targets(subspace, coords)
            run = runner.run(targets, {"scale": scale}, index=len(runs))
            episode = cycle_episode(run.log, np.tile(coords, (cycles, 1)), targets.cycle_start,
                                    ORDER)
            runs.append(SimpleNamespace(log=run.log, episode=episode, coords=coords,
                                        subspace=subspace, scale=scale, factor=factor,
                                        fell=run.summary["fell"]))
            print(f"  run {len(runs) - 1}: scale {scale:.1f} × {factor:.2f} "
                  f"({len(coords)} commands), gyro RMS "
                  + "/".join(f"{v:.3f}" for v in run.summary["gyro_rms"])
                  + (" FELL" if run.summary["fell"] else ""), flush=True)
    return runs, runner


def cycle_contexts(run):
    """(context, begin row in the log, cycle length) of each whole recorded cycle but the
    first (whose context would be the blend alone)."""
    start, length = run.log.metadata["cycle_start"], run.log.metadata["cycle_length"]
    e = run.episode
    for k in range(1, len(e) // length + 1):
        rows = k * length
        if rows + length > len(e) + 1:
            break
        yield Episode(e.states[:rows], e.actions[:rows], e.state_names), start + rows, length


def closed_loop(predict, runs, objective):
    """Mean per-axis (error RMS, gyro RMS) over every cycle, and (predicted, measured) Γ per
    cycle."""
    errors, signals, gammas = [], [], []
    for run in runs:
        for context, begin, length in cycle_contexts(run):
            predicted = predict(context, run)[:, :3]
            measured = run.log.gyro[begin:begin + length]
            errors.append(np.sqrt(np.mean((predicted - measured) ** 2, axis=0)))
            signals.append(np.sqrt(np.mean(measured**2, axis=0)))
            gammas.append((float(objective(predicted).mean()),
                           float(objective(measured).mean())))
    return np.mean(errors, axis=0), np.mean(signals, axis=0), np.array(gammas)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scales", type=float, nargs="+", default=[0.6, 0.8, 0.9])
    parser.add_argument("--retimings", type=float, nargs="+", default=[1.0, 0.9, 1.25])
    parser.add_argument("--cycles", type=int, default=4)
    parser.add_argument("--train", type=int, default=2)
    parser.add_argument("--samples", type=int, default=16, help="identification samples")
    parser.add_argument("--robot", default="sim-gap:0",
                        help="the robot recorded on: sim or sim-gap:SEED (default sim-gap:0)")
    parser.add_argument("--ensemble-tilt", type=float, default=np.degrees(ENSEMBLE_TILT),
                        help="degrees: the physics predictor's ensemble tilt (0: one rollout "
                             "per candidate; default the predictor's)")
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    print(f"recording on {args.robot} (reference gait, no balance filter, {args.cycles} "
          "cycles):")
    runs, runner = record(args.robot, args.scales, args.retimings, args.cycles)
    train, test = runs[:args.train], runs[args.train:]
    config = LearningConfig()
    objective = config.make_objective()

    physics = {}
    for name, residual in (("physics", None), ("physics + TD-RBF residual",
                                               config.step_predictor("rbf"))):
        predictor = PhysicsPredictor(PhysicsModel(), residual,
                                     IdentificationOptions(samples=args.samples),
                                     ensemble_tilt=np.radians(args.ensemble_tilt))
        if name != "physics":  # the same identified model, the residual on top
            predictor.model.set_parameters(physics["physics"].model.parameters)
            predictor.identify = False
        started = time.perf_counter()
        predictor.fit([(r.log, r.episode) for r in train],
                      runner_decoder(runner, train[-1].subspace))
        for run in test:
            predictor.add_run(run.log, run.episode)
        physics[name] = predictor
        print(f"{name}: fitted in {time.perf_counter() - started:.1f} s; parameters "
              + ", ".join(f"{k} {v:.4g}" for k, v in predictor.model.parameters.to_dict()
                          .items()), flush=True)
    truth = runner.robot_factory.gap
    if truth is not None:  # the evaluator's: never given to a predictor
        offset = robot_centre_of_mass_offset(truth, runs[0].log)
        print(f"  {args.robot}'s own: friction {FRICTION * truth.friction_scale:.3f}, "
              f"stiffness_scale {truth.stiffness_scale:.3f}, damping_scale "
              f"{truth.damping_scale:.3f}, masses × U(0.9, 1.1) per link, delay_periods "
              f"{truth.delay_periods}, com_offset_x {offset[0]:.4f}, com_offset_y "
              f"{offset[1]:.4f}")

    def physics_cycle(predictor):
        def predict(context, run):
            predictor.decode = runner_decoder(runner, run.subspace)  # the run's scale
            return predictor.predict_cycles(context, [run.coords])[0]
        return predict

    step_models = {}
    for kind in ("rbf", "narx"):
        model = config.step_predictor(kind)
        step_models[f"thesis {kind.upper() if kind == 'narx' else 'TD-RBF'}"] = model.fit(
            [r.episode for r in train])

    rows = []
    for name, predictor in physics.items():
        rows.append((name, physics_cycle(predictor), predictor))
    for name, model in step_models.items():
        adapter = RolloutCyclePredictor(model)
        rows.append((name, lambda context, run, a=adapter: a.predict_cycles(
            context, [run.coords])[0], model))

    print(f"\nnext episodes: {len(test)} runs ({sum(r.fell for r in test)} fell), cycles "
          "predicted from their start")
    print(f"{'predictor':28s} {'closed-loop err / gyro RMS x y z':>34s} "
          f"{'one-step RMS / next=current x y z':>36s} {'Spearman ρ(Γ)':>14s} {'s':>6s}")
    for name, predict, model in rows:
        started = time.perf_counter()
        error, signal, gammas = closed_loop(predict, test, objective)
        one = one_step(model, test)
        rho = spearmanr(gammas[:, 0], gammas[:, 1]).statistic
        print(f"{name:28s} {fmt(error / signal):>34s} {fmt(one):>36s} {rho:14.2f} "
              f"{time.perf_counter() - started:6.1f}", flush=True)

    cost_per_candidate(physics["physics"], runner, test[0])
    speed(runs[0].log)
    coarse_against_fine(test)


def robot_centre_of_mass_offset(gap, log) -> np.ndarray:
    """(2,) m: where the perturbed robot's centre of mass lies off the nominal model's, in the
    trunk's frame, at ``log``'s first posture (the evaluator's truth, for comparison)."""
    return (centre_of_mass_in_trunk(build_model(gap=gap), log.q[0])
            - centre_of_mass_in_trunk(build_model(), log.q[0]))[:2]


def cost_per_candidate(predictor: PhysicsPredictor, runner, run) -> None:
    """Wall s per candidate cycle of one ``predict_cycles`` call of ``CANDIDATES`` (the whole-
    cycle search's inner loop), from the run's second cycle."""
    context, _, _ = next(cycle_contexts(run))
    predictor.decode = runner_decoder(runner, run.subspace)
    candidates = [run.coords] * CANDIDATES
    predictor.predict_cycles(context, candidates[:1])  # the log's attitudes, computed once
    started = time.perf_counter()
    predictor.predict_cycles(context, candidates)
    wall = time.perf_counter() - started
    print(f"\ncost: predict_cycles of {CANDIDATES} candidates of {len(run.coords)} commands, "
          f"{predictor.model.threads} threads, {1 + 4 * (predictor.ensemble_tilt > 0)} "
          f"rollouts each: {wall / CANDIDATES * 1000:.1f} ms per candidate (wall)")


def one_step(model, runs) -> np.ndarray:
    """Per-axis one-step RMS over the runs' cycle rows, against "next = current"."""
    errors, naive = [], []
    for run in runs:
        start = run.log.metadata["cycle_start"]
        e = run.episode
        if isinstance(model, PhysicsPredictor):
            rows = np.arange(start + ORDER, start + len(e))
            predicted = model.one_step(run.log, rows)
            measured = run.log.gyro[rows]
            previous = run.log.gyro[rows - 1]
        else:
            predicted = model.one_step(e).states[:, :3]
            measured = e.states[ORDER:, :3]
            previous = e.states[ORDER - 1:-1, :3]
        errors.append((predicted - measured) ** 2)
        naive.append((previous - measured) ** 2)
    return np.sqrt(np.mean(np.vstack(errors), axis=0) / np.mean(np.vstack(naive), axis=0))


def speed(log) -> None:
    """Physics steps/s of each model on ``log``'s commands, one core (and batched)."""
    commands = log.q_cmd
    simulation = Simulation()
    simulation.reset(home_pose(), settle=0.5)
    started = time.process_time()
    for q in commands:
        simulation.step(q)
    peer = len(commands) * simulation.steps_per_command / (time.process_time() - started)
    print(f"\nspeed on run 0's {len(commands)} commands (CPU time; physics steps/s, and "
          "simulated s per s)")
    print(f"  Simulation.step (1 ms, the robot's; peer): {peer:9.0f} steps/s, "
          f"{peer * simulation.physics_dt:6.1f}× real time")
    for coarse in (True, False):
        model = PhysicsModel(coarse=coarse, threads=1)
        state = model.estimate_state(log, 0)
        ctrl, _ = model.setpoint_ramp(model.delayed(state.pending, commands), state.act)
        initial = model.initial_state(state)
        for batch in (1, 8):
            started = time.perf_counter()
            cpu = time.process_time()
            model.rollout(np.repeat(initial[None], batch, axis=0), np.repeat(ctrl[None], batch,
                                                                              axis=0))
            cpu = time.process_time() - cpu
            wall = time.perf_counter() - started
            steps = batch * len(commands) * model.steps_per_command
            print(f"  {'coarse 5 ms' if coarse else 'fine 1 ms':12s} rollout × {batch}, 1 thread:"
                  f" {steps / cpu:9.0f} steps/s, {steps * model.physics_dt / cpu:6.1f}× real "
                  f"time (wall {wall:.2f} s)")
    model = PhysicsModel(coarse=True)
    started = time.perf_counter()
    model.rollout(np.repeat(initial[None], 16, axis=0), np.repeat(ctrl[None], 16, axis=0))
    wall = time.perf_counter() - started
    print(f"  coarse rollout × 16 on {model.threads} threads: "
          f"{16 * len(commands) * model.physics_dt * model.steps_per_command / wall:6.1f}× "
          "real time (wall)")


def coarse_against_fine(runs) -> None:
    coarse, fine = PhysicsModel(coarse=True), PhysicsModel(coarse=False)
    differences, errors, signals = [], [], []
    for run in runs:
        for _, begin, length in cycle_contexts(run):
            commands = run.log.q_cmd[begin:begin + length]
            c = coarse.replay(run.log, begin - 1, commands)[0][0]
            f = fine.replay(run.log, begin - 1, commands)[0][0]
            measured = run.log.gyro[begin:begin + length]
            differences.append(np.sqrt(np.mean((c - f) ** 2, axis=0)))
            errors.append(np.sqrt(np.mean((f - measured) ** 2, axis=0)))
            signals.append(np.sqrt(np.mean(measured**2, axis=0)))
    signal = np.mean(signals, axis=0)
    print("\ncoarse vs fine model (nominal parameters), each cycle of the next episodes "
          "replayed from its start:")
    print(f"  gyro RMS coarse − fine / gyro RMS x y z: {fmt(np.mean(differences, 0) / signal)}"
          f"   (fine − robot: {fmt(np.mean(errors, 0) / signal)})")


def fmt(values) -> str:
    return " ".join(f"{v:.2f}" for v in values)


if __name__ == "__main__":
    main()
