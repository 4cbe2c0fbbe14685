"""Benchmark of the learning loop against the thesis (Ch. 4, §5.2, Ch. 6, §7.7).

    python bench/learning.py [--out DIR] [--case NAME ...] [--seeds 0,1,2,3,4,5]
                             [--engine serial|pool|ray] [--workers N]

Cases (``--case``, repeatable; default all; thesis figures printed beside ours). Each learns on
the nominal robot (``sim``); its seed loop is a sweep spec (``planner.sweep``, written into
the case's directory) of the same settings on the perturbed robots ``sim-gap:s`` with learning
seed s, s in ``--seeds``, run on ``--engine``; a goal over seeds holds on ≥ 5 of 6 of them
(``SEEDS_TO_MEET``). Cases 1–4 reproduce the thesis, with its free tempo, greedy search and
TD-RBF / NARX (``THESIS_WAY``); the goals of issue 14 (cases 6–9) run at ``hoap2-learn``'s
defaults:
1. ``reference-phase``: reference gait, 3-D eigenposes, 1-D motion-phase optimisation,
   3 episodes: vertical (yaw, our z) gyro RMS of the learned motion below the unoptimised
   one's (thesis 0.4509 → 0.3221); the seeds.
2. ``reference-full``: reference gait, 3-D optimisation (φ, r, h), 5 episodes, phase floor
   0.25, phase-step change ≤ 0.1 of the mean step: every axis ≥ 3× lower than the unoptimised
   motion at the same scale, still walking forward and stepping (thesis ≈ 6–9×); the seeds,
   and the same with the thesis's polar predictor inputs.
3. ``walk``: human walk (CMU 07_01, retargeted): the unoptimised motion at full scale and at
   0.8, as retargeted and through the balance filter; then the thesis's schedule (start scale
   found automatically, 0.3/0.5/0.7/0.8, 5/5/5/10 episodes; 1-D optimisation in the trust
   region, gyro and foot-pressure objective; every run balanced): ≥ 10 steps and ≥ 0.3 m
   without falling at scale ≥ 0.8.
4. ``sidestep``: the thesis's human sidestep (CMU 06_09, Ch. 6): 20-D eigenposes, spline
   embedding, NARX, 1-D optimisation, every run balanced with the mocap's own contacts
   (``SIDESTEP_LEARNING``), scale 0.5, 5 episodes, free tempo: ≥ 0.1 m sideways the human's
   way, no fall, max |yaw| < 15°, where the unoptimised motion turns or falls; the seeds.
5. ``timing``: planning time of one cycle on one core, fast optimisers and the thesis's
   brute force (thesis: 1-D about 3 min, 3-D 20–30 min), on the runs of cases 1–2 (learned
   first if absent); case 3 reports its wall time.
6. ``walk-07-02``: human walk CMU 07_02 (not tuned on), 3-D eigenposes, ``hoap2-learn``'s
   defaults for a mocap file (``WALK_DEFAULTS``, the settings of 07_01): no fall at scale
   ≥ 0.8, ≥ 0.3 m, stepping; on the nominal robot and on ≥ 5 of 6 seeds.
7. ``reference-goal``: issue 14's reference gait, 3-D eigenposes at scale 0.8 without the
   balance filter (as the thesis executed it), ``hoap2-learn``'s defaults otherwise
   (``REFERENCE_GOAL``): gyro RMS ≥ 2× lower than the unoptimised cycle's (the report's
   "unoptimised" baseline) on every axis, no fall, ≥ 0.3 m forward, stepping; on the nominal
   robot and on ≥ 5 of 6 seeds, with each run's gyro reduction and Γ ratios to the three
   baselines.
8. ``walk-goal``: issue 14's human walk, CMU 07_01, at ``hoap2-learn``'s defaults for a mocap
   file (``WALK_DEFAULTS``): scale 1.0, no fall, ≥ 0.5 m in ≥ 10 steps; cycle ≤ 1.1 × the
   feasible duration at that scale; Γ ≤ 0.7 × the best even re-timing's within the bound, or
   every even re-timing falls while the learned run stands; ≤ 25 robot episodes; ≤ 15 min
   wall per seed, split into robot, identification and optimisation; on the nominal robot and
   on ≥ 5 of 6 seeds.
9. ``sidestep-goal``: issue 14's sidestep, CMU 06_09 with 20 eigenposes, at the defaults for a
   mocap file with the sidestep's stance (``SIDESTEP_STANCE``), up to scale 0.8
   (``SIDESTEP_GOAL``): scale ≥ 0.8,
   ≥ 0.2 m sideways the human's way, max |yaw| < 15°, Γ below the unoptimised balanced run
   (the report's "unoptimised" baseline), no fall; on the nominal robot and on ≥ 5 of 6
   seeds.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core, as the thesis's figures

import argparse
import dataclasses
import json
import math
import shutil
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from hoap2_description.fileio import software_versions_line
from planner.accuracy import prediction_accuracy
from planner.checkpoint import CheckpointStore
from planner.config import LearningConfig
from planner.exceptions import LearningError
from planner.generator import MotionGenerator, default_optimiser
from planner.methods import METHODS
from planner.pipeline import (
    MOCAP_LEARNING,
    REFERENCE_GAIT,
    learn_setup,
    load_motion,
    prepare_motion,
)
from planner.report import (
    CYCLE_RUNS,
    baseline_verdicts,
    budget,
    format_report,
    format_table,
    format_verdicts,
    learned,
)
from planner.runner import Runner, scale_coords
from planner.search import BruteForce
from planner.sweep import Motion, format_sweep, run_sweep, write_grid_spec

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "mocap"
WALK = DATA / "cmu_07_01_walk_iclone.bvh"
WALK_07_02 = DATA / "cmu_07_02_walk_iclone.bvh"
SIDESTEP = DATA / "cmu_06_09_sideways_iclone.bvh"
THESIS_WAY = {name: METHODS["thesis"][name] for name in (
    "tempo", "search", "predictor", "objective_weights")}
"""The thesis's unbounded ("free") tempo, greedy step-by-step search, TD-RBF predictor and λ
(``--method thesis``), which the cases that reproduce the thesis keep (case 4 with NARX)."""
# The first plan is made from one episode: without a trust region it leaves the predictor's
# training range (most of its steps) and the next run can fall
# (docs/experiments/2026-12-13-human-walk.md).
# Cases 1–2 run the eigenposes as the thesis did, without the balance filter.
REFERENCE = dict(scale_ladder=(), episodes_per_scale=3, out_of_range_cost=1.0, balance=False,
                 **THESIS_WAY)
REFERENCE_MOTION = Motion("reference", REFERENCE_GAIT, 3)
WALK_MOTION = Motion("walk", str(WALK), 3)
SIDESTEP_MOTION = Motion("sidestep", str(SIDESTEP), 20, "spline")
WALK_07_02_MOTION = Motion("walk-07-02", str(WALK_07_02), 3)
GAP_ROBOT = "sim-gap:{seed}"
"""The seed sweeps' robot: seed s learns on ``sim-gap:s`` (issue 14, "What must be shown")."""
rows: list[list[str]] = []
seed_sweep = {"seeds": [0, 1, 2, 3, 4, 5], "engine": "serial", "workers": 1}
"""The seed sweeps' seeds and engine (``main`` sets them from the command line)."""
SEEDS_TO_MEET = 5 / 6
"""The share of the seeds on which a goal over seeds must hold (issue 14: ≥ 5 of 6)."""


def record(case: str, measure: str, ours: str, thesis: str, passed: bool | None) -> None:
    verdict = "-" if passed is None else ("PASS" if passed else "FAIL")
    rows.append([case, measure, ours, thesis, verdict])


def gyro(values) -> str:
    return " / ".join(f"{v:.3f}" for v in values)


def run_case(name: str, setup, config: LearningConfig, out: Path):
    print(f"\n=== case {name}", flush=True)
    result = learn_setup(setup, out / name, config, progress=False, replay=False)
    print(format_report(result.report), flush=True)
    runs = [r for r in result.report["runs"] if r["kind"] in CYCLE_RUNS]
    return result, runs[0], learned(result.report)


def unoptimised(setup, scale: float, config: LearningConfig) -> dict:
    """The motion's initial cycle at ``scale`` executed once (no learning)."""
    return executed(setup, setup.subspace.scaled(scale),
                    scale_coords(setup.initial_coords, scale), config)


def executed(setup, subspace, coords: np.ndarray, config: LearningConfig) -> dict:
    """(L, n) cycle ``coords`` in ``subspace`` run as the learning loop runs them (the motion's
    command period and contacts), once (no learning): the run's summary."""
    runner = Runner(config, setup.command_period, contacts=setup.contacts)
    return runner.run(runner.coords_targets(subspace, coords)).summary


def slowed(setup, scale: float, steps: int, config: LearningConfig,
           offsets: tuple[float, float] = (0.0, 0.0)) -> dict:
    """The unoptimised cycle at ``scale`` on its curve g, moved by constant ``offsets`` (δr, δh)
    and its phase stretched uniformly over ``steps`` commands: what slowing down (and a
    constant shift in the subspace) alone do."""
    subspace = setup.subspace.scaled(scale)
    coords = subspace.stretched_loop(setup.initial_coords[:, 0], steps)
    coords[:, 1:1 + len(offsets)] += offsets
    return executed(setup, subspace, coords, config)


def components(setup, keep: list[int], config: LearningConfig) -> str:
    """The reference cycle through the eigenpose components ``keep`` (0-based), executed."""
    model = setup.subspace.model
    points = model.to_eigenposes(setup.cycle_q)
    points[:, [k for k in range(model.m) if k not in keep]] = 0.0
    runner = Runner(config, setup.command_period)
    run = runner.run(runner.joint_targets(model.joint_names, model.to_joints(points))).summary
    return (f"PCs {'+'.join(str(k + 1) for k in keep)}: "
            + (f"falls {run['fall_time']:.1f} s" if run["fell"] else f"{run['distance']:.2f} m")
            + f", yaw {run['yaw_drift_deg']:+.0f}°")


def predictor_accuracy(out: Path, config: LearningConfig) -> list[str]:
    """Per episode k ≥ 2: the predictor fitted on episodes 1 … k−1 (as the loop fits it)
    against episode k (the plan it made), one-step RMS / "next = current" RMS per axis."""
    store = CheckpointStore(out)
    episodes = [store.episode(index, config.make_predictor().order, config.sensors)
                for index, run in enumerate(store.runs()) if run["kind"] in CYCLE_RUNS]
    first = episodes[0]
    split = int(0.75 * len(first))
    same = prediction_accuracy(config.make_predictor().fit(
        [(first.states[:split], first.actions[:split])]),
        [(first.states[split:], first.actions[split:])])
    lines = [f"same run (last 2 of 8 cycles) {ratios(same)}"]
    for k in range(1, len(episodes)):
        table = prediction_accuracy(config.make_predictor().fit(episodes[:k]), [episodes[k]])
        fitted = f"episodes 1–{k}" if k > 1 else "episode 1"
        lines.append(f"{fitted} → {k + 1}: {ratios(table)}")
    return lines


def ratios(table) -> str:
    return "/".join(f"{r:.2f}" for r in table.ratio[:3])


def case_reference(out: Path, config: LearningConfig, name: str):
    trajectory, description = load_motion(None)
    setup = prepare_motion(trajectory, 3, description=description)
    _, first, final = run_case(name, setup, config, out)
    return setup, first, final


CASE1 = LearningConfig(mode="phase", **REFERENCE)


def calmer_yaw(first: dict, final: dict) -> bool:
    """Case 1's goal: the learned run's vertical gyro RMS below the unoptimised run's, no
    fall."""
    return final["gyro_rms"][2] < first["gyro_rms"][2] and not final["fell"]


def case1(out: Path) -> None:
    _, first, final = case_reference(out, CASE1, "1-phase")
    ok = calmer_yaw(first, final)
    record("1 ref gait 1-D", f"vertical (z) gyro RMS, scale {final['scale']:.2f}",
           f"{first['gyro_rms'][2]:.3f} → {final['gyro_rms'][2]:.3f}"
           + (" FELL" if final["fell"] else ""), "0.4509 → 0.3221", ok)
    record("1 ref gait 1-D", "gyro RMS x/y/z initial → learned",
           f"{gyro(first['gyro_rms'])} → {gyro(final['gyro_rms'])}", "-", None)
    record("1 ref gait 1-D", "distance / steps / yaw, learned",
           f"{final['distance']:.3f} m / {final['steps']} / {final['yaw_drift_deg']:+.0f}°",
           "faster gait", None)
    record("1 ref gait 1-D", f"the same, {seeds_text()}: seeds meeting the goal",
           seeds_meeting(calmer_yaw, "1-phase", REFERENCE_MOTION, CASE1, out), "-", None)


# Case 2's phase floor lets a plan run 4× slower than the cycle (the default, 0.5, 2×): the
# gyro is ≥ 3× lower on every axis only about 3× slower (the rows without learning below). The
# bound on the phase step's change keeps the greedy plans from jerking between slow and fast.
CASE2 = LearningConfig(mode="full", **{**REFERENCE, **dict(
    min_phase_step_factor=0.25, episodes_per_scale=5, max_phase_change_factor=0.1)})


def reduces_3x(first: dict, final: dict) -> bool:
    """Case 2's goal: every axis's gyro RMS ≥ 3× below the unoptimised run's, no fall, still
    walking forward: forward, and stepping (half the unoptimised run's touch-downs or more)."""
    ratio = np.array(first["gyro_rms"]) / np.array(final["gyro_rms"])
    return bool(np.all(ratio >= 3) and not final["fell"] and final["distance"] > 0
                and final["steps"] >= 0.5 * first["steps"])


def reduction(first: dict, run: dict) -> str:
    """``run``'s gyro RMS reduction per axis from ``first``'s, and how it walked."""
    return (" / ".join(f"{r:.1f}×" for r in np.array(first["gyro_rms"]) / run["gyro_rms"])
            + f", {run['distance']:.3f} m, {run['steps']} steps, {run['single_support']:.0%} "
            "on one sole" + (" FELL" if run["fell"] else ""))


def case2(out: Path) -> None:
    config = CASE2
    setup, first, final = case_reference(out, config, "2-full")
    ok = reduces_3x(first, final)
    record("2 ref gait 3-D", f"gyro RMS x/y/z, scale {final['scale']:.2f}",
           f"{gyro(first['gyro_rms'])} → {gyro(final['gyro_rms'])}"
           + (" FELL" if final["fell"] else ""),
           "0.324/0.451/0.380 → 0.052/0.050/0.053", None)
    record("2 ref gait 3-D", "cycle steps initial → learned",
           f"{first['cycle_steps']} → {final['cycle_steps']}", "slower gait", None)
    slow = slowed(setup, final["scale"], final["cycle_steps"], config)
    record("2 ref gait 3-D", f"unoptimised slowed to {final['cycle_steps']} steps (no learning)",
           f"{gyro(slow['gyro_rms'])}: {reduction(first, slow)}", "-", None)
    for line in predictor_accuracy(out / "2-full", config):
        record("2 ref gait 3-D", "predictor RMS / next=current, x/y/z", line, "good (Fig 4.2)",
               None)
    # No predictor: the curve moved to the edge of the box (smaller r, higher h) and slowed
    # uniformly — the thesis's "larger step, slower" gait lies in the subspace at 3× slower.
    epsilon = config.epsilon_offsets
    for factor in (2, 3, 4):
        run = slowed(setup, final["scale"], factor * first["cycle_steps"], config,
                     (-epsilon, epsilon))
        record("2 ref gait 3-D", f"δr −{epsilon}, δh +{epsilon}, {factor}× slower, no learning",
               reduction(first, run), "-", None)
    for keep in ([0, 1, 2], [0, 1, 2, 4], [0, 1, 2, 3, 4]):
        record("2 ref gait 3-D", "unoptimised, scale 1.0", components(setup, keep, config),
               "3 PCs walk", None)
    # how it walks too: slow, shrunk cycles keep both soles loaded most of the time
    record("2 ref gait 3-D", "unoptimised: steps, time on one sole",
           f"{first['steps']} steps, {first['single_support']:.0%} on one sole", "-", None)
    record("2 ref gait 3-D", "reduction per axis (≥ 3×), forward, stepping",
           reduction(first, final), "6.2× / 9.0× / 7.1×", ok)
    record("2 ref gait 3-D", f"the same, {seeds_text()}: seeds meeting the goal",
           seeds_meeting(reduces_3x, "2-full", REFERENCE_MOTION, config, out), "-", None)
    # the thesis's inputs: (cos φ, sin φ, r) and per-coordinate steps instead of the points
    polar = dataclasses.replace(config, predictor_inputs="polar")
    _, polar_first, polar_final = run_case("2-full-polar", setup, polar, out)
    polar_seeds = seeds_meeting(reduces_3x, "2-full-polar", REFERENCE_MOTION, polar, out)
    record("2 ref gait 3-D", "the same, predictor on polar (φ, r) inputs (the thesis's)",
           f"{reduction(polar_first, polar_final)}; {seeds_text()} meeting the goal: "
           f"{polar_seeds}", "-", None)


def case3(out: Path) -> None:
    started = time.perf_counter()
    trajectory, description = load_motion(WALK)
    setup = prepare_motion(trajectory, 3, description=description)
    # 1-D motion-phase optimisation inside the trust region, every run through the balance
    # filter (without it the larger scales fall in the first step;
    # docs/experiments/2026-12-13-balance-filter.md).
    # Two schedules: the thesis's (start scale found by the probes, then the ladder
    # 0.3/0.5/0.7/0.8, 5/5/5/10 episodes), and 10 episodes at 0.8 from the start.
    thesis = LearningConfig(mode="phase", target_scale=0.8, scale_ladder=(0.3, 0.5, 0.7, 0.8),
                            probe_scales=(0.8, 0.7, 0.5, 0.3, 0.2, 0.1),
                            episodes_per_scale=5, final_episodes=10, balance=True,
                            **MOCAP_LEARNING, **THESIS_WAY)
    at_target = dataclasses.replace(thesis, start_scale=0.8, episodes_per_scale=10)
    raw = dataclasses.replace(thesis, balance=False)
    for scale in (1.0, 0.8):
        record("3 human walk", f"unoptimised at scale {scale:.1f}, as retargeted",
               describe_walk(unoptimised(setup, scale, raw)), "unstable", None)
        record("3 human walk", f"unoptimised at scale {scale:.1f}, balance filter",
               describe_walk(unoptimised(setup, scale, thesis)), "-", None)
    slow = slowed(setup, 0.8, round(1.5 * len(setup.initial_coords)), thesis)
    record("3 human walk", "unoptimised at 0.8, balanced, 1.5× slower (no learning)",
           describe_walk(slow), "-", None)
    for name, config, schedule in (("3-walk", thesis, "thesis's schedule"),
                                   ("3-walk-0.8", at_target, "10 episodes at 0.8")):
        try:
            result, first, final = run_case(name, setup, config, out)
        except LearningError as exc:
            record("3 human walk", f"learning, {schedule}", f"stopped: {exc}",
                   "0.3→0.8 in 25 episodes", False)
            continue
        runs = CheckpointStore(out / name).runs()
        episodes = sum(r["kind"] == "episode" for r in runs)
        ok = walks(final) and episodes <= 25
        record("3 human walk", f"{schedule}: start {first['scale']:.2f}, gyro x/y/z",
               f"{gyro(first['gyro_rms'])} → {gyro(final['gyro_rms'])}; "
               f"{sum(r['fell'] for r in runs if r['kind'] == 'episode')} of {episodes} "
               "episodes fell", "-", None)
        record("3 human walk", f"{schedule}: learned, scale {final['scale']:.2f}, "
               f"{episodes} episodes",
               f"run {final['run']} ({final['kind']}): "
               + ("FELL, " if final["fell"] else "no fall, ")
               + f"{final['steps']} steps, {final['distance']:.3f} m, yaw "
               f"{final['yaw_drift_deg']:+.0f}° (max {final['max_yaw_deg']:.0f}°)",
               "walks at 0.8", ok)
        record("5 timing", f"wall time of case 3's learning run, {schedule}",
               f"{result.report['wall_time_s']:.0f} s ({len(runs)} runs)", "-", None)
    record("3 human walk", f"thesis's schedule, {seeds_text()}: seeds meeting the goal",
           seeds_meeting(lambda _, run: walks(run), "3-walk", WALK_MOTION, thesis, out),
           "-", None)
    record("5 timing", "wall time of case 3 in all (2 learning runs, 5 unoptimised, the "
           "seed sweep)",
           f"{time.perf_counter() - started:.0f} s", "-", None)


def seeds_text() -> str:
    seeds = seed_sweep["seeds"]
    return (f"seeds {seeds[0]}–{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1))
            and len(seeds) > 1 else f"seed{'s' * (len(seeds) > 1)} "
            f"{', '.join(map(str, seeds))}") + " on sim-gap"


def seed_misses(misses, name: str, motion: Motion, config: LearningConfig,
                out: Path) -> dict[int, list[str]]:
    """Learns ``motion`` with ``config`` on ``sim-gap:s`` with seed s, for each seed of the
    seed sweep: a sweep spec ``out/<name>-seeds.toml`` run into ``out/<name>-seeds``. Returns
    seed → what its job missed of the goal, ``misses(report)`` (empty: met); a cell that
    failed misses it by its status."""
    spec = write_grid_spec(out / f"{name}-seeds.toml", f"{name}-seeds", motion, config,
                           seed_sweep["seeds"], [GAP_ROBOT], plots=False)
    print(f"\n=== sweep {spec.path} ({len(spec.cells)} cells, {seed_sweep['engine']})",
          flush=True)
    outcome = run_sweep(spec, out / f"{name}-seeds", engine=seed_sweep["engine"],
                        workers=seed_sweep["workers"])
    print(format_sweep(outcome.rows), flush=True)
    found = {}
    for row, cell in zip(outcome.rows, spec.cells, strict=True):
        found[cell.seed] = ([f"cell {row['status']}"] if row["status"] != "ok" else misses(
            json.loads((outcome.files["json"].parent / row["report"]).read_text())))
    return found


def first_run(report: dict) -> dict:
    """The report's first cycle run: the unoptimised motion at the start scale."""
    return next(r for r in report["runs"] if r["kind"] in CYCLE_RUNS)


def seeds_meeting(goal, name: str, motion: Motion, config: LearningConfig, out: Path) -> str:
    """``seed_misses`` of ``goal`` ((first run's summary, learned run's summary) → bool) as
    "k of n [seeds meeting it]"."""
    found = seed_misses(
        lambda report: [] if goal(first_run(report), learned(report)) else ["missed"],
        name, motion, config, out)
    passed = [seed for seed, missed in found.items() if not missed]
    return f"{len(passed)} of {len(found)} {passed}"


def record_seeds(case: str, misses, name: str, motion: Motion, config: LearningConfig,
                 out: Path) -> None:
    """The verdict row of a goal over seeds: ``seed_misses`` met on ≥ ``SEEDS_TO_MEET`` of the
    seeds, with what each other seed missed."""
    found = seed_misses(misses, name, motion, config, out)
    passed = [seed for seed, missed in found.items() if not missed]
    needed = math.ceil(SEEDS_TO_MEET * len(found) - 1e-9)
    record(case, f"{seeds_text()}: seeds meeting the goal (≥ {needed} of {len(found)})",
           f"{len(passed)} of {len(found)} {passed}" + "".join(
               f"; {seed}: {', '.join(missed)}" for seed, missed in found.items() if missed),
           "-", len(passed) >= needed)


def goal_row(case: str, measure: str, report: dict, missed: list[str]) -> None:
    """The verdict row of a goal on the nominal robot: the learned run, what it missed."""
    record(case, measure, describe_learned(learned(report))
           + (f"; missed: {', '.join(missed)}" if missed else ""), "-", not missed)


def describe_learned(run: dict) -> str:
    return (f"run {run['run']} ({run['kind']}) at {run['scale']:.2f}: "
            + (f"FELL at {run['fall_time']:.1f} s, " if run["fell"] else "no fall, ")
            + f"{run['distance']:+.3f} m forward, {run['lateral_drift']:+.3f} m sideways, "
            f"{run['steps']} steps" + ("" if run.get("stepping") else " (not stepping)")
            + f", max yaw {run['max_yaw_deg']:.0f}°, {run['cycle_steps']} cmds")


def walks(run: dict) -> bool:
    """Case 3's goal: ≥ 10 steps and ≥ 0.3 m forward without falling, at scale ≥ 0.8."""
    return (not run["fell"] and run["steps"] >= 10 and run["distance"] >= 0.3
            and run["scale"] >= 0.8 - 1e-9)


def describe_walk(run: dict) -> str:
    return (("fell at " f"{run['fall_time']:.1f} s" if run["fell"] else "no fall")
            + f", {run['distance']:+.3f} m, {run['steps']} steps, yaw "
            f"{run['yaw_drift_deg']:+.0f}°")


# The sidestep's soles are splayed and rolled: judged by their heights in the trunk's frame its
# filtered cycle goes nowhere (docs/experiments/2026-12-13-sidestep.md). With the mocap's own
# stance and a 10 mm floor under the swing sole it steps the human's way; the thesis's greedy
# search also needs the phase step's change bounded.
SIDESTEP_STANCE = dict(contacts="motion", balance_options={"min_clearance": 0.01})
"""The sidestep's own settings, which issue 14's "one set of settings" does not allow: on CMU
07_01 both make the walk worse (docs/experiments/2026-12-17-sidestep-tempo.md)."""
SIDESTEP_LEARNING = dict(SIDESTEP_STANCE, max_phase_change_factor=0.05)
SIDESTEP_GOAL = LearningConfig(target_scale=0.8, **MOCAP_LEARNING, **SIDESTEP_STANCE)
"""Issue 14's sidestep: ``hoap2-learn``'s defaults (the physics predictor, the whole-cycle
search, the natural tempo, the probes and the scale ladder up to the target, 3 episodes a
scale) with the sidestep's stance, up to scale 0.8."""
SIDESTEP_MIN_SIDEWAYS = 0.2
"""m the learned sidestep must travel the human's way (issue 14)."""
MAX_YAW_DEG = 15.0
"""° of |yaw| a sidestep may turn at most (thesis Ch. 6, issue 14)."""


def sidestep_travel(trajectory) -> float:
    """m the retargeted trunk travels sideways (+: to its left), the human's way."""
    return float(trajectory.base_pose[-1, 1] - trajectory.base_pose[0, 1])


def describe_sidestep(run: dict) -> str:
    return ((f"run {run['run']} ({run['kind']}): " if "kind" in run else "")
            + ("FELL at " f"{run['fall_time']:.1f} s, " if run["fell"] else "no fall, ")
            + f"sideways {run['lateral_drift']:+.3f} m, yaw {run['yaw_drift_deg']:+.0f}° "
            f"(max {run['max_yaw_deg']:.0f}°)")


def case4(out: Path) -> None:
    trajectory, description = load_motion(SIDESTEP)
    setup = prepare_motion(trajectory, 20, "spline", description=description)
    config = LearningConfig(mode="phase", start_scale=0.5, target_scale=0.5,
                            scale_ladder=(), episodes_per_scale=5, balance=True,
                            **MOCAP_LEARNING, **SIDESTEP_LEARNING,
                            **{**THESIS_WAY, "predictor": "narx"})
    heights = dataclasses.replace(config, contacts="heights", balance_options={},
                                  max_phase_change_factor=None)
    raw = unoptimised(setup, 0.5, dataclasses.replace(heights, balance=False))
    # the human's side: the retargeted trunk's sideways travel (+0.80 m, to its left)
    travel = sidestep_travel(trajectory)

    def sidesteps(run):
        return (not run["fell"] and np.sign(travel) * run["lateral_drift"] >= 0.1
                and run["max_yaw_deg"] < MAX_YAW_DEG)

    record("4 sidestep", "human (retargeted trunk), 2.5 s", f"sideways {travel:+.3f} m", "-",
           None)
    record("4 sidestep", "unoptimised, scale 0.5, as retargeted", describe_sidestep(raw),
           "turns", None)
    record("4 sidestep", "unoptimised, balanced, contacts by heights",
           describe_sidestep(unoptimised(setup, 0.5, heights)), "-", None)
    _, _, by_heights = run_case("4-sidestep-heights", setup, heights, out)
    record("4 sidestep", "learned, contacts by heights (bench's earlier setting)",
           describe_sidestep(by_heights), "-", None)
    record("4 sidestep", f"the same, {seeds_text()}: seeds meeting the goal",
           seeds_meeting(lambda _, run: sidesteps(run), "4-sidestep-heights", SIDESTEP_MOTION,
                         heights, out),
           "-", None)
    _, first, final = run_case("4-sidestep", setup, config, out)
    record("4 sidestep", "unoptimised, balanced, the mocap's contacts (SIDESTEP_LEARNING)",
           describe_sidestep(first), "-", None)
    # "the unoptimised motion": the eigenposes executed as the thesis did, without the filter
    ok = sidesteps(final) and not sidesteps(raw)
    record("4 sidestep", "learned, 5 episodes (≥ 0.1 m the human's way, max yaw < 15°)",
           describe_sidestep(final), "no turn", ok)
    record("4 sidestep", f"the same, {seeds_text()}: seeds meeting the goal",
           seeds_meeting(lambda _, run: sidesteps(run), "4-sidestep", SIDESTEP_MOTION, config,
                         out),
           "-", None)


def case_sidestep_goal(out: Path) -> None:
    trajectory, description = load_motion(SIDESTEP)
    setup = prepare_motion(trajectory, 20, "spline", description=description)
    travel = sidestep_travel(trajectory)

    def misses(report):
        """What the learned run misses of issue 14's sidestep goal."""
        run = learned(report)
        unoptimised = next(v for v in baseline_verdicts(report)
                           if v["baseline"] == "unoptimised")
        return [miss for miss, met in (
            ("fell", not run["fell"]),
            (f"scale {run['scale']:.2f}", run["scale"] >= SIDESTEP_GOAL.target_scale - 1e-9),
            (f"{run['lateral_drift']:+.3f} m sideways",
             np.sign(travel) * run["lateral_drift"] >= SIDESTEP_MIN_SIDEWAYS),
            (f"max yaw {run['max_yaw_deg']:.0f}°", run["max_yaw_deg"] < MAX_YAW_DEG),
            ("Γ not below the unoptimised run's", unoptimised["beaten"])) if not met]

    case = "9 sidestep, issue 14"
    result, first, _ = run_case("9-sidestep-goal", setup, SIDESTEP_GOAL, out)
    record(case, "unoptimised, balanced, the mocap's contacts, at the start scale",
           describe_sidestep(first), "-", None)
    record(case, "learned, sim", describe_sidestep(learned(result.report)), "-", None)
    record(case, "baselines", format_verdicts(result.report) or "none", "-", None)
    goal_row(case, f"learned, sim (scale ≥ 0.8, ≥ {SIDESTEP_MIN_SIDEWAYS} m the human's way, "
             f"max yaw < {MAX_YAW_DEG:.0f}°, Γ below the unoptimised run, no fall)",
             result.report, misses(result.report))
    record_seeds(case, misses, "9-sidestep-goal", SIDESTEP_MOTION, SIDESTEP_GOAL, out)


WALK_DEFAULTS = LearningConfig(**MOCAP_LEARNING)
"""``hoap2-learn FILE``'s settings for a mocap file (the defaults and ``MOCAP_LEARNING``): the
human walks' one set of settings (issue 14), those of CMU 07_01, not tuned on 07_02."""
UNSEEN_WALK_SCALE, UNSEEN_WALK_DISTANCE = 0.8, 0.3
"""The least scale and the metres forward of the learned 07_02 walk (issue 14)."""


def unseen_walk_misses(report: dict) -> list[str]:
    """What the learned run misses of issue 14's 07_02 goal: no fall at scale ≥ 0.8,
    ≥ 0.3 m, stepping."""
    run = learned(report)
    return [miss for miss, met in (
        ("fell", not run["fell"]),
        (f"scale {run['scale']:.2f}", run["scale"] >= UNSEEN_WALK_SCALE - 1e-9),
        (f"{run['distance']:+.3f} m", run["distance"] >= UNSEEN_WALK_DISTANCE),
        ("not stepping", bool(run.get("stepping")))) if not met]


def case6(out: Path) -> None:
    trajectory, description = load_motion(WALK_07_02)
    setup = prepare_motion(trajectory, 3, description=description)
    case = "6 walk 07_02"
    for scale in (1.0, UNSEEN_WALK_SCALE):
        record(case, f"unoptimised at scale {scale:.1f}, balance filter",
               describe_walk(unoptimised(setup, scale, WALK_DEFAULTS)), "-", None)
    result, first, _ = run_case("6-walk-07-02", setup, WALK_DEFAULTS, out)
    record(case, f"first episode, scale {first['scale']:.2f}", describe_walk(first), "-",
           None)
    record(case, "baselines", format_verdicts(result.report) or "none", "-", None)
    goal_row(case, f"learned, sim (no fall at scale ≥ {UNSEEN_WALK_SCALE}, "
             f"≥ {UNSEEN_WALK_DISTANCE} m, stepping)", result.report,
             unseen_walk_misses(result.report))
    record_seeds(case, unseen_walk_misses, "6-walk-07-02", WALK_07_02_MOTION, WALK_DEFAULTS,
                 out)


REFERENCE_GOAL = LearningConfig(balance=False, start_scale=0.8, target_scale=0.8)
"""Issue 14's reference gait: the defaults (the natural tempo) without the balance filter, at
scale 0.8 from the start."""
REFERENCE_GOAL_REDUCTION, REFERENCE_GOAL_DISTANCE = 2.0, 0.3
"""The least gyro reduction on every axis (unoptimised / learned RMS) and the metres forward of
the learned reference gait (issue 14)."""


def unoptimised_run(report: dict) -> dict:
    """The report's "unoptimised" baseline run (the first cycle run where it has none)."""
    index = (report.get("baselines") or {}).get("unoptimised")
    return first_run(report) if index is None else report["runs"][index]


def gyro_reduction(report: dict) -> np.ndarray:
    """(3,) the unoptimised cycle's gyro RMS over the learned run's, per axis x/y/z."""
    return np.array(unoptimised_run(report)["gyro_rms"]) / np.array(learned(report)["gyro_rms"])


def reference_goal_misses(report: dict) -> list[str]:
    """What the learned run misses of issue 14's reference-gait goal: gyro RMS ≥ 2× lower than
    the unoptimised cycle's on every axis, no fall, ≥ 0.3 m forward, stepping."""
    run, reduction = learned(report), gyro_reduction(report)
    low = [f"{axis} ÷{r:.2f}" for axis, r in zip("xyz", reduction, strict=True)
           if not r >= REFERENCE_GOAL_REDUCTION]
    return [miss for miss, met in (
        ("fell", not run["fell"]),
        (f"gyro reduction below {REFERENCE_GOAL_REDUCTION:g}× ({', '.join(low)})", not low),
        (f"{run['distance']:+.3f} m", run["distance"] >= REFERENCE_GOAL_DISTANCE),
        ("not stepping", bool(run.get("stepping")))) if not met]


def reference_goal_figures(report: dict) -> str:
    """The learned run's gyro reduction per axis, walk, Γ ratios to the baselines and budget,
    in one line."""
    run, cost = learned(report), budget(report["runs"], report.get("wall_time_s"))
    ratios = ", ".join(
        f"{v['baseline']} " + ("fell" if v["fell"] else "-" if v["gamma_ratio"] is None
                               else f"{v['gamma_ratio']:.2f}")
        for v in baseline_verdicts(report))
    return (f"gyro ÷ {'/'.join(f'{r:.2f}' for r in gyro_reduction(report))}, "
            + (f"FELL at {run['fall_time']:.1f} s, " if run["fell"] else "")
            + f"{run['distance']:+.3f} m, {run['steps']} steps"
            + ("" if run.get("stepping") else " (not stepping)")
            + f", {run['cycle_steps']} cmds; Γ ratios {ratios or 'none'}; "
            f"{cost['robot_episodes']} robot episodes, {cost['model_rollouts']} model rollouts, "
            f"{cost['wall_s']['total'] or 0:.0f} s")


def case_reference_goal(out: Path) -> None:
    trajectory, description = load_motion(None)
    setup = prepare_motion(trajectory, 3, description=description)
    case = "7 ref gait, issue 14"
    result, _, _ = run_case("7-reference-goal", setup, REFERENCE_GOAL, out)
    base = unoptimised_run(result.report)
    record(case, "unoptimised at 0.8, no filter: gyro x/y/z", f"{gyro(base['gyro_rms'])}, "
           + describe_walk(base), "-", None)
    record(case, "learned, sim: gyro x/y/z", gyro(learned(result.report)["gyro_rms"]), "-",
           None)
    record(case, "learned, sim", reference_goal_figures(result.report), "-", None)
    record(case, "baselines", format_verdicts(result.report) or "none", "-", None)
    goal_row(case, f"learned, sim (gyro ≥ {REFERENCE_GOAL_REDUCTION:g}× lower on every axis, "
             f"no fall, ≥ {REFERENCE_GOAL_DISTANCE} m, stepping)", result.report,
             reference_goal_misses(result.report))
    figures: dict[int, str] = {}

    def misses(report: dict) -> list[str]:
        figures[report["config"]["seed"]] = reference_goal_figures(report)
        return reference_goal_misses(report)

    record_seeds(case, misses, "7-reference-goal", REFERENCE_MOTION, REFERENCE_GOAL, out)
    for seed, line in sorted(figures.items()):
        record(case, f"seed {seed} on sim-gap", line, "-", None)


WALK_GOAL_SCALE, WALK_GOAL_DISTANCE, WALK_GOAL_STEPS = 1.0, 0.5, 10
"""The learned 07_01 walk's scale, metres forward and steps (issue 14)."""
WALK_GOAL_TEMPO, WALK_GOAL_GAMMA = 1.1, 0.7
"""Its cycle at most this many times the feasible duration at its scale, and its Γ at most
this share of the best even re-timing's (issue 14)."""
WALK_GOAL_EPISODES, WALK_GOAL_WALL_S = 25, 15 * 60.0
"""At most this many robot episodes and seconds of wall time per seed (issue 14)."""


def walk_goal_misses(report: dict) -> list[str]:
    """What the learned run misses of issue 14's CMU 07_01 goal (``WALK_GOAL_*``): scale 1.0,
    no fall, ≥ 0.5 m in ≥ 10 steps; cycle ≤ 1.1 × the feasible duration; Γ ≤ 0.7 × the best
    even re-timing's, or every even re-timing fell while it stood; ≤ 25 robot episodes;
    ≤ 15 min wall."""
    run = learned(report)
    section = report.get("baselines") or {}
    feasible = (section.get("tempo") or {}).get("feasible_duration")
    best = next((v for v in baseline_verdicts(report) if v["baseline"] == "best_even"), None)
    # the re-timing to the learned duration is one of the even re-timings in the bound
    evens = [report["runs"][i] for i in section.get("runs", [])
             if report["runs"][i].get("baseline") in ("even", "learned_duration")]
    calmer = best is not None and (
        (best["gamma_ratio"] is not None and best["gamma_ratio"] <= WALK_GOAL_GAMMA)
        or (not run["fell"] and bool(evens) and all(r["fell"] for r in evens)))
    budget = report["budget"]
    return [miss for miss, met in (
        (f"scale {run['scale']:.2f}", run["scale"] >= WALK_GOAL_SCALE - 1e-9),
        ("fell", not run["fell"]),
        (f"{run['distance']:+.3f} m", run["distance"] >= WALK_GOAL_DISTANCE),
        (f"{run['steps']} steps", run["steps"] >= WALK_GOAL_STEPS),
        (f"cycle {run['cycle_duration']:.2f} s against feasible "
         f"{feasible if feasible is None else round(feasible, 2)} s",
         feasible is not None and run["cycle_duration"] <= WALK_GOAL_TEMPO * feasible + 1e-9),
        ("Γ ratio to the best even re-timing "
         + ("none" if best is None or best["gamma_ratio"] is None
            else f"{best['gamma_ratio']:.2f}"), calmer),
        (f"{budget['robot_episodes']} robot episodes",
         budget["robot_episodes"] <= WALK_GOAL_EPISODES),
        (f"wall {budget['wall_s']['total']:.0f} s",
         budget["wall_s"]["total"] <= WALK_GOAL_WALL_S)) if not met]


def wall_split(report: dict) -> str:
    """The budget's robot episodes and wall time split (robot / identification /
    optimisation / the rest)."""
    budget, wall = report["budget"], report["budget"]["wall_s"]
    rest = wall["total"] - wall["robot"] - wall["identification"] - wall["optimisation"]
    return (f"{budget['robot_episodes']} robot episodes (+{budget['baseline_runs']} baseline "
            f"runs), {budget['model_rollouts']} model rollouts; wall robot {wall['robot']:.0f}"
            f" / identification {wall['identification']:.0f} / optimisation "
            f"{wall['optimisation']:.0f} / rest {rest:.0f} of {wall['total']:.0f} s")


def where_it_fell(run: dict, log, hold_duration: float) -> str:
    """Where a run fell: the cycle it was in and the share of that cycle gone (or the blend),
    and the soles loaded a tenth of a second before (the fall itself unloads them): L, R, LR or
    none, a quarter of the robot's standing weight on a sole counting as loaded."""
    forces = log.foot_forces.reshape(len(log.time), 2, 4).sum(axis=2)  # (T, 2) L, R, N
    weight = float(np.median(forces[: max(len(forces) // 20, 1)].sum(axis=1)))
    row = int(np.searchsorted(log.time, run["fall_time"]))
    before = forces[max(row - 10, 0)]
    soles = "".join(side for side, f in zip("LR", before, strict=True)
                    if f > 0.25 * weight) or "none"
    since = run["fall_time"] - hold_duration - run["blend_s"]
    where = ("in the blend" if since < 0 else
             f"cycle {int(since // run['cycle_duration']) + 1} at "
             f"{since % run['cycle_duration'] / run['cycle_duration']:.0%}")
    return f"fell at {run['fall_time']:.1f} s, {where}, on {soles}"


def falls_at(report: dict, store: CheckpointStore, scale: float) -> list[str]:
    """Per run at ``scale`` (probes and baselines too): whether it stood, else
    ``where_it_fell``, and its commanded peak joint speed against the limit."""
    lines = []
    for index, run in enumerate(report["runs"]):
        if abs(run["scale"] - scale) > 1e-9:
            continue
        kind = run["kind"] + (f" {run['baseline']}" if run.get("baseline") else "")
        peak = run["peak_joint_speed"]
        outcome = ("stood" if not run["fell"] else
                   where_it_fell(run, store.log(index), report["config"]["hold_duration"]))
        lines.append(f"run {index} ({kind}, {run['cycle_steps']} cmds): {outcome}; peak "
                     f"{peak['worst_ratio']:.2f}× the limit ({peak['worst_joint']})")
    return lines


WALK_GOAL_SLOWER = (1.0, 1.25, 1.5, 2.0)
"""Multiples of the tempo bound's slowest cycle at the goal's scale that ``slower_than_bound``
re-times the unoptimised cycle to: does slowing beyond the bound make it stand?"""


def slower_than_bound(setup, out: Path) -> list[str]:
    """The unoptimised 07_01 cycle at the goal's scale re-timed evenly to ``WALK_GOAL_SLOWER``
    times the bound's slowest cycle, each run once on ``sim``: how it ends, its peak joint
    speed."""
    from planner.learning import LearningLoop
    from planner.tempo import peak_joint_speed, retime_coords

    loop = LearningLoop(setup.subspace, setup.initial_coords, out / "slower", WALK_DEFAULTS,
                        command_period=setup.command_period, source=setup.source,
                        contacts=setup.contacts)
    fewest, _, most = loop.cycle_durations(WALK_GOAL_SCALE)
    bound = loop.tempo_bound(WALK_GOAL_SCALE)
    subspace = setup.subspace.scaled(WALK_GOAL_SCALE)
    coords = scale_coords(setup.initial_coords, WALK_GOAL_SCALE)
    lines = [f"bound {fewest}–{most} cmds (feasible {bound.feasible_duration:.2f} s, source "
             f"{bound.source_duration:.2f} s)"]
    for factor in WALK_GOAL_SLOWER:
        steps = round(factor * most)
        run = loop.runner.run(loop.runner.coords_targets(subspace, retime_coords(coords, steps)))
        summary = {**run.summary, "cycle_duration": steps * setup.command_period,
                   "blend_s": WALK_DEFAULTS.transition_duration}
        peak = peak_joint_speed(run.targets.targets, setup.command_period)
        outcome = ("stood, " f"{summary['distance']:+.3f} m, {summary['steps']} steps"
                   if not summary["fell"] else
                   where_it_fell(summary, run.log, WALK_DEFAULTS.hold_duration))
        lines.append(f"{steps} cmds ({factor}× the slowest): {outcome}; peak "
                     f"{peak.worst_ratio:.2f}× the limit ({peak.worst_joint})")
    return lines


def case_walk_goal(out: Path) -> None:
    trajectory, description = load_motion(WALK)
    setup = prepare_motion(trajectory, 3, description=description)
    case = "8 walk 07_01 goal"
    result, first, _ = run_case("8-walk-goal", setup, WALK_DEFAULTS, out)
    report = result.report
    record(case, f"first episode, scale {first['scale']:.2f}", describe_walk(first), "-", None)
    record(case, "baselines", format_verdicts(report) or "none", "-", None)
    run = learned(report)
    peak = run.get("peak_joint_speed") or {}
    record(case, "learned: cycle, peak joint speed",
           f"{run['cycle_duration']:.2f} s (feasible "
           f"{report['baselines']['tempo']['feasible_duration']:.2f} s), peak "
           f"{peak.get('worst_ratio', float('nan')):.2f}× the limit ({peak.get('worst_joint')})"
           if report.get("baselines") else f"{run['cycle_duration']:.2f} s", "-", None)
    record(case, "budget (≤ 25 robot episodes, ≤ 15 min wall)", wall_split(report), "-", None)
    for line in falls_at(report, CheckpointStore(out / "8-walk-goal"), WALK_GOAL_SCALE):
        record(case, f"runs at {WALK_GOAL_SCALE}", line, "-", None)
    for line in slower_than_bound(setup, out):
        record(case, f"unoptimised at {WALK_GOAL_SCALE}, re-timed evenly", line, "-", None)
    goal_row(case, f"learned, sim (scale {WALK_GOAL_SCALE}, no fall, ≥ {WALK_GOAL_DISTANCE} m "
             f"in ≥ {WALK_GOAL_STEPS} steps, cycle ≤ {WALK_GOAL_TEMPO} × feasible, Γ ≤ "
             f"{WALK_GOAL_GAMMA} × best even, ≤ {WALK_GOAL_EPISODES} episodes, ≤ 15 min)",
             report, walk_goal_misses(report))
    record_seeds(case, walk_goal_misses, "8-walk-goal", WALK_MOTION, WALK_DEFAULTS, out)


def case5(out: Path) -> None:
    setup = None
    for case, name, config, limit, thesis in (
            ("reference-phase", "1-phase", CASE1, 1.0, "≈ 180 s"),
            ("reference-full", "2-full", CASE2, 10.0, "1200–1800 s")):
        mode = config.mode
        store = CheckpointStore(out.parent / case / name)
        if not store.runs():  # case 1 or 2 has not run: learn its run here
            if setup is None:
                trajectory, description = load_motion(None)
                setup = prepare_motion(trajectory, 3, description=description)
            run_case(name, setup, config, out.parent / case)
        runs = store.runs()
        times = [r["planning_s"] for r in runs if r.get("planning_s") is not None]
        record("5 timing", f"plan one cycle, {mode}, fast optimiser (max of {len(times)})",
               f"{max(times):.2f} s", thesis, max(times) <= limit)
        last = max(i for i, r in enumerate(runs) if r.get("planning_s") is not None)
        predictor, plan = store.predictor(last), store.plan(last)
        subspace = store.subspace(last - 1 if last > 0 else last)
        generator = MotionGenerator(
            predictor, subspace, epsilon_phase=plan.metadata["epsilon_phase"], mode=mode,
            epsilon_offsets=plan.metadata["epsilon_offsets"] or 0.0,
            optimiser=BruteForce(), joint_names=plan.joint_names,
            min_phase_step=plan.metadata["min_phase_step"],
            out_of_range_cost=plan.metadata.get("out_of_range_cost", 0.0))
        started = time.perf_counter()
        generator.plan_cycle(plan.initial_states, plan.initial_actions, plan.command_period,
                             max_steps=4 * plan.n_steps)
        record("5 timing", f"plan one cycle, {mode}, brute force grid",
               f"{time.perf_counter() - started:.2f} s", thesis, None)
        # the optimisers on the same sub-problems: each step's history and box of the plan
        fast = generator.resolve(plan, default_optimiser(mode)).mean()
        brute = generator.resolve(plan, BruteForce()).mean()
        record("5 timing", f"{mode}: mean cost on the last plan's steps, fast / brute force",
               f"{fast:.4f} / {brute:.4f}", "-", None)


CASES = {"reference-phase": case1, "reference-full": case2, "walk": case3,
         "sidestep": case4, "timing": case5, "walk-07-02": case6,
         "reference-goal": case_reference_goal, "walk-goal": case_walk_goal,
         "sidestep-goal": case_sidestep_goal}


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated integers") from None
    if not seeds:
        raise argparse.ArgumentTypeError("expected at least one seed")
    return seeds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="/tmp/hoap2-bench-learning",
                        help="output directory; each case's OUT/NAME is emptied first")
    parser.add_argument("--case", action="append", choices=tuple(CASES), dest="cases",
                        help="a case to run (repeatable; default: every case, in order)")
    parser.add_argument("--seeds", type=_seeds, default=seed_sweep["seeds"],
                        help="the seed sweeps' seeds, each on sim-gap:SEED (default 0,…,5)")
    parser.add_argument("--engine", choices=("serial", "pool", "ray"), default="serial",
                        help="where the seed sweeps' cells run (default serial)")
    parser.add_argument("--workers", type=int, default=2,
                        help="cells at once with --engine pool or ray (default 2)")
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    seed_sweep.update(seeds=args.seeds, engine=args.engine, workers=args.workers)
    out = Path(args.out)
    started = time.perf_counter()
    for case in args.cases or CASES:
        shutil.rmtree(out / case, ignore_errors=True)
        (out / case).mkdir(parents=True)
        try:
            CASES[case](out / case)
        except Exception as exc:  # a failing case is a result: report it, run the others
            traceback.print_exc()
            record(case, "error", f"{type(exc).__name__}: {exc}"[:90], "-", False)
    print("\n" + format_table(rows, ("case", "measure", "ours", "thesis", "verdict"),
                                   align="<"))
    print(f"\nbench/learning.py: {time.perf_counter() - started:.0f} s in all; outputs in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
