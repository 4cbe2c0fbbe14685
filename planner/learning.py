"""The learning loop (thesis §4.2 steps 3–7, §5.2): execute, record, retrain, re-plan, re-fit.

Each step executes one run (``planner.runner``) and checkpoints it (``planner.checkpoint``).

1. Start scale (§5.2): the initial cycle is executed at each of ``probe_scales`` (largest first,
   none above ``target_scale``) until one completes without a fall; that run is the first
   episode. ``start_scale`` skips the search. Under a bounded tempo a probe runs the cycle
   re-timed evenly into the bound (``probe_coords``).
2. Episode: the cycle part of the run's log (up to a fall, if any) becomes an ``Episode``; the
   predictor is refitted on every episode so far; the ``MotionGenerator`` plans one cycle from
   the last recorded history; the subspace's curve g is refitted to the plan (§4.2: "the
   constraint function is adapted for every learning iteration"). The plan is the next run.
3. Scale schedule: ``episodes_per_scale`` episodes at each scale of ``scale_ladder`` above the
   start scale up to ``target_scale`` (thesis: 0.3, 0.5, 0.7 then 0.8, with 5, 5, 5, 10).
   Moving up scales the last plan and the refitted subspace by the ratio of the scales. If the
   last episode at a scale fell, the schedule stops there: the motion is not ready for more.
4. A final run executes the last plan: the learned motion, as measured.

A run that falls in the blend from home into the cycle (before the cycle begins) recorded
nothing of the cycle: repeating it would fall again. The loop doubles the blend's duration
(``LearningState.blend_factor``) and runs the same cycle again, recording the run as kind
"blend_fall" with what it changed (``change``) and a log line. If it still falls with a blend
``MAX_BLEND_SLOWDOWN`` times ``transition_duration``, the scale is given up: the schedule ends
at the scale below, whose last plan the final run executes (with the configured blend again);
at the start scale there is nothing below, and the loop stops with a ``LearningError``. Probes
that fall (anywhere) are followed by the next lower probe scale, as before.

5. Baselines (issue 14 item 2): after the final run, at the learned run's scale, the loop
   executes, with no learning, (a) the unoptimised cycle ("unoptimised"), (b) that cycle
   re-timed evenly to the learned plan's duration (``planner.tempo.retime_coords``,
   "learned_duration") and (c) the same at each of ``BASELINE_DURATIONS`` durations spread over
   the tempo bound at that scale (``planner.tempo.even_durations``; with tempo "free", from
   ``FREE_TEMPO_SPREAD`` below the shorter to as much above the longer of the source's and the
   learned cycle's durations), of which ``planner.tempo.best_even_retiming`` keeps the least
   measured Γ ("best_even"; a run that fell counts as Γ = ∞). A duration already run is not
   run twice. They are runs of kind "baseline" (``report.BASELINE_KIND``), checkpointed like
   the others, never episodes and never candidates for the learned plan;
   ``report()["baselines"]`` names them.

Tempo (``LearningConfig.tempo``): a bounded tempo ("natural", "source", "feasible") sets each
plan step's phase advance within ``TempoBound.phase_step_bounds`` of the bound at the scale
the plan is made at, narrowed by ε_φ and the minimum phase step where those are tighter. This
per-step box is used rather than a bound on the cycle's total duration because it holds the
whole cycle within the bound with the generator's greedy step-by-step search as it is (a
total-duration bound would need the search to budget the steps left) and also keeps each step's
speed within it. Every run's summary has its ``peak_joint_speed`` against the URDF limit.

``LearningLoop.run`` resumes from the last committed run; the simulation, the fits and the
optimiser are seeded, so a resumed run gives the same results as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import logging
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from eigenpose.subspace import ActionSubspace
from hoap2_description.angles import wrap_angle
from hoap2_description.fileio import software_versions
from hoap2_description.sensors import SensorLog
from hoap2_description.walk import STEPPING_TOUCHDOWNS
from planner.balance import ContactSchedule
from planner.checkpoint import CheckpointStore, LearningState, digest, job_identity
from planner.config import PHASE_STEP_RULES, LearningConfig
from planner.cycle_parameters import CycleParameterisation
from planner.cycle_predictor import CyclePredictor, RolloutCyclePredictor
from planner.cycle_search import CycleSearch
from planner.episode import Episode
from planner.exceptions import JobStopped, LearningError, PredictionDivergedError, TempoError
from planner.generator import MotionGenerator
from planner.objective import HeadingChangeCost
from planner.physics_predictor import PhysicsPredictor, runner_decoder, runner_entry_decoder
from planner.plan import Plan
from planner.predictor import Predictor
from planner.report import BASELINE_KIND, CYCLE_RUNS, budget, gamma
from planner.runner import RobotFactory, Runner, cycle_episode, explored_coords, scale_coords
from planner.search import BruteForce
from planner.tempo import (
    TempoBound,
    best_even_retiming,
    commanded_cycle,
    even_durations,
    even_feasible_duration,
    peak_joint_speed,
    retime_coords,
    toppra_feasible_duration,
)
from planner.travel import TravelCost, commanded_travel

log = logging.getLogger(__name__)

MAX_BLEND_SLOWDOWN = 4.0
"""The blend from home is slowed (doubled) after each run that falls in it, up to this many
times ``LearningConfig.transition_duration``; a fall in a blend that slow gives the scale up."""
BASELINE_DURATIONS = 5
"""Durations (command periods per cycle) the "best_even" baseline tries, spread over the bound."""
FREE_TEMPO_SPREAD = 0.1
"""With tempo "free", the "best_even" baseline's durations span from this share below the
shorter to this share above the longer of the source's and the learned cycle's durations."""


class LearningLoop:
    """subspace: the ``ActionSubspace`` of the motion at scale 1.
    initial_coords: (L, n) coordinates of its cycle, one per command period (e.g.
        ``subspace.coords`` sampled at the command rate), executed first.
    out_dir: checkpoint directory (created; ``CheckpointStore``).  config: ``LearningConfig``.
    command_period: s per command, the period ``initial_coords`` are sampled at.
    robot_factory: a fresh robot at home for each run (default: ``config.robot``'s).
    source: a description of the motion, for the report; its "sha256" (the motion's content
    hash, ``planner.pipeline.load_motion``) keys the checkpoint, else the hash of
    ``initial_coords``.  contacts: the motion's ``ContactSchedule``
    (``planner.pipeline.motion_contacts``), used by the balance filter when ``config.contacts``
    is "motion"; None: judged from heights.
    robot: the robot's name in the checkpoint's identity (None: ``config.robot``, the spec
    "sim" or "sim-gap:SEED", with ``config``'s kp, kv and friction).
    started: ``time.perf_counter()`` when this invocation of the job began (default: now), for
    its wall time.
    """

    def __init__(self, subspace: ActionSubspace, initial_coords: np.ndarray,
                 out_dir: str | Path, config: LearningConfig | None = None, *,
                 command_period: float = 0.01, robot_factory: RobotFactory | None = None,
                 source: dict[str, Any] | None = None,
                 contacts: ContactSchedule | None = None, robot: str | None = None,
                 started: float | None = None) -> None:
        self.subspace = subspace
        self.source_subspace = subspace
        self.initial_coords = np.asarray(initial_coords, dtype=float)
        if self.initial_coords.ndim != 2 or self.initial_coords.shape[1] != subspace.dim:
            raise LearningError(f"initial_coords has shape {self.initial_coords.shape}, "
                                f"expected (L, {subspace.dim})")
        self.out_dir = Path(out_dir)
        self.store = CheckpointStore(self.out_dir)
        self.config = config or LearningConfig()
        self.command_period = float(command_period)
        self.source = dict(source or {})
        self.joint_names = tuple(subspace.model.joint_names)
        steps = np.diff(np.unwrap(self.initial_coords[:, 0]))
        typical = PHASE_STEP_RULES[self.config.epsilon_phase_rule](np.abs(steps))
        self.epsilon_phase = float(self.config.epsilon_phase or min(
            self.config.epsilon_phase_factor * typical, 2 * np.pi - 1e-6))
        self.min_phase_step = self.config.min_phase_step_factor * 2 * np.pi / len(
            self.initial_coords)
        if not 0 <= self.min_phase_step < self.epsilon_phase:
            raise LearningError(f"the minimum phase step {self.min_phase_step:.4f} rad is not "
                                f"below ε_φ = {self.epsilon_phase:.4f} rad: lower "
                                "min_phase_step_factor")
        mean_step = 2 * np.pi / len(self.initial_coords)
        factor = self.config.max_phase_change_factor
        self.max_phase_change = None if factor is None else factor * mean_step
        self.objective = self.config.make_objective()
        self.runner = Runner(self.config, self.command_period, robot_factory, contacts)
        self.order = self.config.make_predictor().order
        self.episodes: list[Episode] = []
        self.episode_cycles: list[int] = []  # commands per cycle of each of ``episodes``
        self.state = LearningState()
        self.current_coords = self.initial_coords
        self.predictor: Predictor | None = None
        self.plan: Plan | None = None
        self.identity = job_identity(
            self.source.get("sha256") or digest(self.initial_coords),
            {"name": robot or self.config.robot, "kp": self.config.kp, "kv": self.config.kv,
             "friction": self.config.friction},
            subspace.dim, subspace.method)
        self.started = time.perf_counter() if started is None else started
        self._tempo_bounds: dict[float, TempoBound] = {}
        self._commanded_cycles: dict[float, tuple[np.ndarray, tuple[str, ...]]] = {}

    # ---------------------------------------------------------------- public API
    def run(self, progress: bool = True, max_runs: int | None = None) -> LearningState:
        """Learn until the schedule is done (or ``max_runs`` more runs), resuming from the
        checkpoint in ``out_dir`` if there is one. Returns the state (``runs`` = report rows)."""
        self._resume()
        bar = tqdm(total=self._expected_runs(), initial=len(self.state.runs), unit="run",
                   desc="learning", disable=not progress)
        done = 0
        try:
            while not self.complete and (max_runs is None or done < max_runs):
                self._step()
                done += 1
                bar.total = max(self._expected_runs(), len(self.state.runs))
                bar.update(1)
                last = self.state.runs[-1]
                bar.set_postfix_str(f"{last['kind']} scale {last['scale']:.2f} gyro "
                                    + "/".join(f"{v:.3f}" for v in last["gyro_rms"])
                                    + (" FELL" if last["fell"] else ""))
        finally:
            bar.close()
            # its decoding workers stop now, not when the interpreter exits: Python 3.11's
            # process pools can then race their own shutdown (EBADF after a Ctrl-C)
            if isinstance(self.predictor, PhysicsPredictor):
                self.predictor.close()
        return self.state

    @property
    def complete(self) -> bool:
        """The final run and every baseline run are done."""
        return self.state.finished and self._next_baseline() is None

    def report(self) -> dict[str, Any]:
        """The report so far: configuration, source, start scale, one row per run and the
        baselines (``baselines``)."""
        episodes = [r for r in self.state.runs if r["kind"] == "episode"]
        return {
            "source": self.source, "config": self.config.to_dict(), "identity": self.identity,
            "epsilon_phase": self.epsilon_phase, "min_phase_step": self.min_phase_step,
            "max_phase_change": self.max_phase_change,
            "joint_names": list(self.joint_names),
            "dim": self.subspace.dim, "method": self.subspace.method,
            "command_period": self.command_period,
            "start_scale": episodes[0]["scale"] if episodes else None,
            "schedule": [list(s) for s in self.state.schedule],
            "finished": self.state.finished, "learned_run": self.learned_run(),
            "wall_time_s": self.wall_time(), "invocations": len(self.state.invocation_wall_s),
            "runs": self.state.runs, "baselines": self.baselines(),
            "budget": budget(self.state.runs, self.wall_time()),
            "software_versions": software_versions(),
        }

    def learned_run(self) -> int | None:
        """Index (into ``state.runs``) of the run that executed the learned plan, by
        ``config.learned_plan``; None until the final run. "best": of the runs that executed,
        unperturbed, a plan made at their scale, did not fall, and took at least
        ``min_step_fraction`` of the first episode's touch-downs (of a walk's
        ``STEPPING_TOUCHDOWNS`` a cycle at most), those that step
        (``hoap2_description.walk.is_stepping``) if any do, at the highest scale among them,
        the one of least measured Γ; the last run if none qualifies. Falls, touch-downs and
        stepping are as the robot reported them (``run_summary``'s ``*_detected``), never the
        simulator's truth."""
        runs = self.state.runs
        if not self.state.finished:
            return None
        last = next(k for k in reversed(range(len(runs))) if runs[k]["kind"] == "final")
        if self.config.learned_plan == "last":
            return last
        first = next(r for r in runs if r["kind"] == "episode")
        # a walk cycle has two touch-downs: the first episode's beyond them are contact
        # chatter, which a plan that steps cleanly is not held to
        min_steps = self.config.min_step_fraction * min(
            reported_steps(first), STEPPING_TOUCHDOWNS * self.config.cycles_per_episode)
        qualified = [k for k in range(1, last + 1)
                     if runs[k]["kind"] in CYCLE_RUNS
                     and (made := runs[k]["plan_from"]) is not None
                     and runs[made]["scale"] == runs[k]["scale"]
                     and not runs[k]["fell_detected"] and not runs[k].get("explored")
                     and reported_steps(runs[k]) >= min_steps
                     and runs[k].get("measured_cost") is not None]
        pool = [k for k in qualified if reported_stepping(runs[k])] or qualified
        if not pool:
            return last
        scale = max(runs[k]["scale"] for k in pool)
        return min((k for k in pool if runs[k]["scale"] == scale),
                   key=lambda k: runs[k]["measured_cost"])

    def probe_coords(self, scale: float) -> np.ndarray:
        """(L, n) the cycle a probe at ``scale`` runs (the first episode is the probe that
        stands): the initial cycle at ``scale``, under a bounded tempo re-timed evenly to the
        bound's middle (``cycle_durations``' nominal) where it lies outside the bound; under
        "free", as it is. A mocap cycle at its source tempo can ask twice the servos' speed
        limit: CMU 07_01's at 0.8 asks 1.9× and fell on ``sim`` and five of six ``sim-gap``
        robots, and re-timed evenly anywhere in the bound it stood on all seven
        (docs/experiments/2026-12-18-steady-context.md)."""
        coords = scale_coords(self.initial_coords, scale)
        if self.config.tempo == "free" or self.tempo_bound(scale).contains(
                len(coords) * self.command_period):
            return coords
        return retime_coords(coords, self.cycle_durations(scale)[1])

    def tempo_bound(self, scale: float) -> TempoBound:
        """The ``TempoBound`` of ``config.tempo`` at ``scale``: the source cycle's duration and
        the feasible one (``toppra_feasible_duration`` of the initial cycle at ``scale`` as the
        runner commands it, ``commanded_cycle``, under ``config.acceleration_limit``; where
        TOPP-RA finds none, a ``LearningError``, or for "free" the even feasible duration)."""
        key = round(float(scale), 12)
        if key not in self._tempo_bounds:
            cycle, names = self.source_commanded_cycle(scale)
            try:
                feasible = toppra_feasible_duration(cycle, names, self.config.acceleration_limit)
            except TempoError as error:
                if self.config.tempo != "free":
                    raise LearningError(f"tempo {self.config.tempo!r} at scale {scale:.2f}: "
                                        f"{error}; try --tempo source or free") from None
                # free bounds nothing: the even duration is recorded instead
                feasible = even_feasible_duration(cycle, names, self.config.acceleration_limit)
            self._tempo_bounds[key] = TempoBound.of(
                self.config.tempo, len(self.initial_coords) * self.command_period,
                feasible.duration)
        return self._tempo_bounds[key]

    def source_commanded_cycle(self, scale: float) -> tuple[np.ndarray, tuple[str, ...]]:
        """``commanded_cycle`` of the source cycle at ``scale``, computed once per scale (with
        the balance filter on, a solve over the cycle): the tempo bound and the travel cost
        both read it."""
        key = round(float(scale), 12)
        if key not in self._commanded_cycles:
            self._commanded_cycles[key] = commanded_cycle(
                self.runner, self.source_subspace.scaled(scale),
                scale_coords(self.initial_coords, scale))
        return self._commanded_cycles[key]

    def baseline_durations(self) -> list[int] | None:
        """Command periods per cycle the "best_even" baseline tries (``BASELINE_DURATIONS``
        over the tempo bound at the learned run's scale; for "free" see ``FREE_TEMPO_SPREAD``);
        None before the final run."""
        learned = self.learned_run()
        if learned is None:
            return None
        run = self.state.runs[learned]
        bound = self.tempo_bound(run["scale"])
        if bound.max_duration is None:
            shortest, longest = sorted((len(self.initial_coords), run["cycle_steps"]))
            bound = dataclasses.replace(
                bound, min_duration=(1 - FREE_TEMPO_SPREAD) * shortest * self.command_period,
                max_duration=(1 + FREE_TEMPO_SPREAD) * longest * self.command_period)
        return even_durations(bound, self.command_period, BASELINE_DURATIONS)

    def baselines(self) -> dict[str, Any] | None:
        """The baseline runs of the learned run (see the module docstring): its scale and
        duration, the tempo bound there, the durations tried and the run index of each of
        ``report.BASELINES`` (None until run); None before the final run."""
        learned = self.learned_run()
        if learned is None:
            return None
        runs, source_steps = self.state.runs, len(self.initial_coords)
        scale, steps = runs[learned]["scale"], runs[learned]["cycle_steps"]
        done = {r["cycle_steps"]: k for k, r in enumerate(runs) if r["kind"] == BASELINE_KIND}
        durations = self.baseline_durations()
        roles = {"unoptimised": done.get(source_steps),
                 "learned_duration": done.get(steps), "best_even": None}
        if all(d in done for d in durations):
            best = best_even_retiming(lambda d: gamma(runs[done[d]]), self.tempo_bound(scale),
                                      self.command_period, durations=durations)
            roles["best_even"] = done[best.steps]
        return {"learned_run": learned, "scale": scale, "learned_steps": steps,
                "source_steps": source_steps,
                "tempo": self.tempo_bound(scale).to_dict(), "durations": durations,
                "runs": sorted(done.values()), **roles}

    def _next_baseline(self) -> tuple[str, int] | None:
        """(role, command periods per cycle) of the next baseline run to execute; None when
        all are done (or before the final run)."""
        learned = self.learned_run()
        if learned is None:
            return None
        done = {r["cycle_steps"] for r in self.state.runs if r["kind"] == BASELINE_KIND}
        wanted = [("unoptimised", len(self.initial_coords)),
                  ("learned_duration", self.state.runs[learned]["cycle_steps"]),
                  *(("even", d) for d in self.baseline_durations())]
        return next(((role, d) for role, d in wanted if d not in done), None)

    def _baseline_step(self) -> None:
        """Execute the next baseline run (``_next_baseline``) at the learned run's scale, with
        its blend, unperturbed, and commit it."""
        role, steps = self._next_baseline()
        learned = self.state.runs[self.learned_run()]
        scale = learned["scale"]
        coords = scale_coords(self.initial_coords, scale)
        if role != "unoptimised":
            coords = retime_coords(coords, steps)
        subspace = self.source_subspace.scaled(scale)
        summary, sensor_log, _, _ = self._execute(coords, scale, subspace, explore=False,
                                                  blend=learned["blend_s"])
        summary.update(kind=BASELINE_KIND, baseline=role, plan_from=None)
        self._commit(summary, sensor_log, coords, executed=subspace)

    def wall_time(self) -> float:
        """s of wall time of the whole job: every invocation's, this one's until now."""
        earlier = self.state.invocation_wall_s[:-1]
        return sum(earlier) + time.perf_counter() - self.started

    def save_wall_time(self) -> None:
        """Record this invocation's wall time until now in the checkpoint (``commit`` does at
        every run; call it after the outputs are written)."""
        if self.state.invocation_wall_s:
            self._record_wall_time()
            self.store.save_state(self.state, self.config.to_dict(), self.source,
                                  self.identity)

    def learned_plan(self) -> tuple[Plan, ActionSubspace] | None:
        """The learned ``Plan`` (``learned_run``'s) and the subspace it was executed in; None
        until the final run or if no plan was made."""
        run = self.learned_run()
        made = None if run is None else self.state.runs[run]["plan_from"]
        if made is None:
            return None
        return self.store.plan(made), self._plan_subspace(made)

    def _plan_subspace(self, index: int) -> ActionSubspace:
        """The subspace of the plan run ``index`` made, at the scale it was made at: the saved
        one, refitted to the plan, and scaled up with it if the schedule moved up then."""
        subspace = self.store.subspace(index)
        return subspace if subspace.scale == 1.0 else subspace.scaled(1.0 / subspace.scale)

    # ---------------------------------------------------------------- one run
    def _wait_for_operator(self) -> None:
        """On a robot whose factory has an operator to ask (``confirm``: a bridge robot,
        ``planner.runner.BridgeRobots``), before every run but the job's first: say what runs
        next and wait while the robot is reset; ``JobStopped`` if the operator stops (the
        checkpoint is kept: the same command resumes). Simulated robots never wait."""
        confirm = getattr(self.runner.robot_factory, "confirm", None)
        runs, state = self.state.runs, self.state
        if confirm is None or not runs:
            return
        if state.finished:
            role, steps = self._next_baseline()
            kind, scale = f"baseline {role}", runs[self.learned_run()]["scale"]
        elif state.stage < 0:
            kind = "probe"
            scale = self.config.probes()[sum(r["kind"] == "probe" for r in runs)]
            steps = len(self.probe_coords(scale))
        else:
            scale, _ = state.schedule[min(state.stage, len(state.schedule) - 1)]
            kind = "final" if state.stage >= len(state.schedule) else "episode"
            steps = len(self.current_coords)
        last = runs[-1]
        before = (f"run {last['run']} ({last['kind']}) "
                  + (f"fell at {last['fall_time_detected']:.2f} s" if last["fell_detected"]
                     else "did not fall") + (f"; {last['change']}" if last.get("change") else ""))
        if not confirm(f"next: run {len(runs)}, {kind} at scale {scale:.2f}, {steps} commands "
                       f"per cycle; {before}"):
            raise JobStopped(f"stopped by the operator before run {len(runs)}; the checkpoint "
                             f"in {self.out_dir} is kept and the same command resumes")

    def _step(self) -> None:
        self._wait_for_operator()
        state, config = self.state, self.config
        if state.finished:
            self._baseline_step()
            return
        index = len(state.runs)
        if state.stage < 0:
            probes = config.probes()
            tried = sum(r["kind"] == "probe" for r in state.runs)
            scale = probes[tried]
            coords = self.probe_coords(scale)
            probed = self.subspace.scaled(scale)
            summary, sensor_log, episode, explored = self._execute(coords, scale, probed)
            searching = config.start_scale is None
            if searching and summary["fell_detected"] and tried + 1 < len(probes):
                summary["kind"] = "probe"
                self._commit(summary, sensor_log, coords, executed=probed,
                             explored=explored)
                return
            if self._blend_fall(summary, sensor_log, coords, probed, explored):
                return
            if searching and summary["fell_detected"]:
                raise LearningError(
                    f"the motion falls at every probe scale {probes}: try smaller scales "
                    "(probe_scales)")
            state.schedule = config.schedule(scale)
            state.stage, state.episodes_done = 0, 0
            summary["kind"] = "episode"
            self.subspace = probed
        else:
            scale, _ = state.schedule[min(state.stage, len(state.schedule) - 1)]
            coords = self.current_coords
            final = state.stage >= len(state.schedule)
            summary, sensor_log, episode, explored = self._execute(coords, scale,
                                                                   explore=not final)
            if self._blend_fall(summary, sensor_log, coords, None, explored):
                return
            summary["kind"] = "final" if final else "episode"
        if summary["kind"] == "final":
            state.finished = True
            self._commit(summary, sensor_log, coords)
            return
        self._learn(index, summary, sensor_log, coords, episode, explored)

    def _blend_fall(self, summary: dict[str, Any], sensor_log: SensorLog, coords: np.ndarray,
                    executed: ActionSubspace | None, explored: np.ndarray | None) -> bool:
        """If the run fell in the blend into its cycle: commit it as a "blend_fall", change what
        runs next (a blend twice as slow, or, past ``MAX_BLEND_SLOWDOWN``, the scale below:
        ``_give_up_scale``) and return True."""
        if not summary["fell_before_cycle_detected"]:
            return False
        state = self.state
        before = self.config.transition_duration * state.blend_factor
        fell = f"fell in the blend into the cycle at {summary['fall_time_detected']:.2f} s"
        summary["kind"] = "blend_fall"
        if state.blend_factor * 2 <= MAX_BLEND_SLOWDOWN:
            state.blend_factor *= 2
            after = self.config.transition_duration * state.blend_factor
            summary["change"] = (f"{fell}: the blend from home slowed from {before:.1f} s to "
                                 f"{after:.1f} s, the same cycle runs again")
        else:
            summary["change"] = f"{fell} even with a {before:.1f} s blend: " + (
                self._give_up_scale(summary))
        log.warning("run %d %s", summary["run"], summary["change"])
        self._commit(summary, sensor_log, coords, executed=executed, explored=explored)
        return True

    def _give_up_scale(self, summary: dict[str, Any]) -> str:
        """End the schedule below the scale of ``summary``'s run (whose cycle cannot be entered):
        the final run executes the last plan made at the scale below, in the subspace it was
        made in, with the configured blend. Returns what changed; ``LearningError`` if no
        episode was learned below (the start scale)."""
        state, scale = self.state, summary["scale"]
        below = [k for k, r in enumerate(state.runs) if r["kind"] == "episode"
                 and r["scale"] < scale]
        if not below:
            raise LearningError(
                f"run {summary['run']} fell in the blend into the cycle at scale {scale:.2f} "
                f"(at {summary['fall_time_detected']:.2f} s) even with a "
                f"{self.config.transition_duration * state.blend_factor:.1f} s blend "
                f"({MAX_BLEND_SLOWDOWN:g}× transition_duration), and no scale below was "
                "learned at: the cycle's first posture does not stand there; try a lower "
                "--start-scale")
        last = below[-1]
        lower = state.runs[last]["scale"]
        state.schedule = [s for s in state.schedule if s[0] <= lower]
        state.stage, state.episodes_done = len(state.schedule), 0
        state.plan_from, state.blend_factor = last, 1.0
        self.plan = self.store.plan(last)
        self.current_coords = self.plan.coords
        self.subspace = self._plan_subspace(last)
        return (f"scale {scale:.2f} given up: the final run executes run {last}'s plan at scale "
                f"{lower:.2f}, with the {self.config.transition_duration:.1f} s blend")

    def _learn(self, index: int, summary: dict[str, Any], sensor_log: SensorLog,
               coords: np.ndarray, episode: Episode | None,
               explored: np.ndarray | None) -> None:
        state, config = self.state, self.config
        if episode is not None:
            self.episodes.append(episode)
            self.episode_cycles.append(len(coords))
        if not self.episodes:
            raise LearningError(f"run {index} recorded no cycle before falling: nothing to "
                                "learn from")
        scale, episodes = state.schedule[state.stage]
        min_phase_step, epsilon_phase, max_steps = self._phase_step_box(scale)
        started = time.perf_counter()
        predictor = (self._fit_physics(sensor_log, episode, summary)
                     if config.predictor == "physics"
                     else config.make_predictor().fit(self.episodes))
        # Identification is a budget part of its own: the fit is the rest.
        summary["fit_s"] = (time.perf_counter() - started
                            - summary.get("identification_s", 0.0))
        summary["training_rows"] = predictor.fit_info.get("n_rows")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                plan = (self._cycle_plan(predictor, scale, index, coords,
                                         summary["measured_cost"]) if config.search != "greedy"
                        else self._greedy_plan(predictor, index, min_phase_step,
                                               epsilon_phase, max_steps))
            except PredictionDivergedError as error:
                plan = None
                summary["change"] = f"no plan: {error}; the next run repeats this run's cycle"
                log.warning("run %d: %s", index, summary["change"])
        summary["warnings"] = [str(w.message) for w in caught]
        if plan is not None and plan.metadata.get("untrusted"):
            summary["change"] = (f"not planned: {plan.metadata['untrusted']}; the next run "
                                 "explores a cycle drawn around the last plan's")
            log.warning("run %d: %s", index, summary["change"])
        if plan is None:
            planned, subspace = coords, self.subspace
        else:
            timings = plan.metadata["timings"]
            summary.update(planning_s=timings["planning_s"], plan_steps=plan.n_steps,
                           plan_completed=plan.metadata["completed"],
                           search=plan.metadata["search"],
                           model_rollouts=plan.metadata["model_rollouts"],
                           model_steps=plan.metadata["model_steps"],
                           predicted_cost=float(plan.predicted_cost.mean()),
                           plan_out_of_range=int(np.count_nonzero(plan.out_of_range)))
            planned, subspace = plan.coords, self.subspace.refit(plan.coords)
        state.episodes_done += 1
        next_coords = planned
        if state.episodes_done >= episodes:
            if summary["fell_detected"] and state.stage + 1 < len(state.schedule):
                log.warning("the last episode at scale %.2f fell: not scaling up", scale)
                state.schedule = state.schedule[: state.stage + 1]
            state.stage += 1
            state.episodes_done = 0
            if state.stage < len(state.schedule):
                factor = state.schedule[state.stage][0] / scale
                subspace = subspace.scaled(factor)
                next_coords = scale_coords(planned, factor)
        executed = self.subspace
        if plan is not None:
            state.plan_from, self.plan = index, plan
        self._use_predictor(predictor)
        self.subspace, self.current_coords = subspace, next_coords
        self._commit(summary, sensor_log, coords, predictor, plan, executed, explored)

    def _use_predictor(self, predictor: Predictor | PhysicsPredictor | None) -> None:
        """Plan with ``predictor`` from now on; a physics predictor it replaces stops its
        decoding workers."""
        if isinstance(self.predictor, PhysicsPredictor) and self.predictor is not predictor:
            self.predictor.close()
        self.predictor = predictor

    def _fit_physics(self, sensor_log: SensorLog, episode: Episode | None,
                     summary: dict[str, Any]) -> PhysicsPredictor:
        """``predictor`` "physics": identified and fitted on the latest ``physics_runs``
        episode runs (this one included), decoding cycles as the runner runs them in the
        current subspace; its identification's wall time is the summary's
        ``identification_s``."""
        runs = [(self.store.log(k), self.store.episode(k, self.order, self.config.sensors))
                for k, r in enumerate(self.state.runs) if r["kind"] == "episode"]
        runs = [run for run in [*runs, (sensor_log, episode)] if run[1] is not None]
        predictor = self.config.make_predictor(self.command_period).fit(
            runs[-self.config.physics_runs:], runner_decoder(self.runner, self.subspace),
            runner_entry_decoder(self.runner, self.subspace))
        summary["identification_s"] = predictor.fit_info["identification_s"]
        summary["identified"] = predictor.model.parameters.to_dict()
        return predictor

    def _greedy_plan(self, predictor: Predictor, index: int, min_phase_step: float,
                     epsilon_phase: float, max_steps: int) -> Plan:
        """``search`` "greedy": the thesis's step-by-step ``MotionGenerator`` plan of one cycle
        from the last episode's history, in the phase-step box of ``_phase_step_box``."""
        config, history, order = self.config, self.episodes[-1], self.order
        generator = MotionGenerator(
            predictor, self.subspace, epsilon_phase=epsilon_phase, mode=config.mode,
            epsilon_offsets=config.epsilon_offsets, objective=self.objective,
            optimiser=BruteForce() if config.optimiser == "brute_force" else None,
            joint_names=self.joint_names, seed=config.seed + index,
            min_phase_step=min_phase_step, out_of_range_cost=config.out_of_range_cost,
            max_phase_change=self.max_phase_change)
        # a_{t-1} led to s_t (Episode's alignment): the actions before the last state.
        last = len(history) - 1
        previous_step = (float(wrap_angle(history.actions[last - 1, 0]
                                          - history.actions[last - 2, 0]))
                         if last >= 2 else None)
        plan = generator.plan_cycle(history.states[-order:],
                                    history.actions[len(history) - order:last],
                                    self.command_period, max_steps=max_steps, episode=index,
                                    previous_step=previous_step)
        plan.metadata.update(search="greedy", model_rollouts=0,
                             model_steps=plan.metadata["timings"]["candidates_evaluated"])
        return plan

    def _cycle_plan(self, predictor: Predictor, scale: float, index: int, coords: np.ndarray,
                    measured_cost: float | None) -> Plan:
        """``search`` "cma" or "cem": the whole-cycle search (``CycleSearch``) over the source
        cycle at ``scale`` (``CycleParameterisation``, durations ``cycle_durations``), on
        rollouts of the predictor from the last episode's ``steady_contexts``
        (``cycle_rollout_starts`` of them), warm-started from the last plan's parameters where
        it was made so too, once the model's rollouts of the cycle just run (``coords``) agree
        with its ``measured_cost`` (``CycleSearch.plan``'s ``reference``)."""
        config = self.config
        fewest, nominal, most = self.cycle_durations(scale)
        parameters = CycleParameterisation(
            scale_coords(self.initial_coords, scale), fewest, nominal, most,
            rate_knots=config.cycle_rate_knots,
            offset_knots=config.cycle_offset_knots if config.mode == "full" else 0,
            offset_bounds=config.cycle_offset_bound)
        # a predictor of whole cycles is used as it is; a step predictor through its rollouts
        cycles = (predictor if isinstance(predictor, CyclePredictor)
                  else RolloutCyclePredictor(predictor))
        search = CycleSearch(cycles, parameters, self.objective,
                             self.subspace.to_joints, self.joint_names, method=config.search,
                             population=config.cycle_population,
                             generations=config.cycle_generations,
                             rollout_cycles=config.cycle_rollout_cycles,
                             out_of_range_cost=config.out_of_range_cost,
                             heading=(HeadingChangeCost(config.heading_weight)
                                      if config.heading_weight > 0 else None),
                             travel=(TravelCost(config.travel_weight,
                                                self.commanded_travel(scale))
                                     if config.travel_weight > 0 else None),
                             entry_factor=config.cycle_entry_factor, seed=config.seed + index)
        start = None
        if self.state.plan_from is not None:
            previous = self.store.plan(self.state.plan_from).metadata
            vector = previous.get("parameters", {}).get("vector")
            if previous.get("search") == config.search and len(vector) == parameters.dim:
                start = np.array(vector)
        reference = None if measured_cost is None else (coords, measured_cost)
        # the physics predictor continues only the runs it was fitted on, the latest few
        recorded = list(zip(self.episodes, self.episode_cycles, strict=True))
        contexts = steady_contexts(recorded[-config.physics_runs:], config.cycle_rollout_starts)
        return search.plan(contexts, self.command_period,
                           start=start, episode=index, reference=reference)

    def commanded_travel(self, scale: float) -> np.ndarray:
        """(2,) m per cycle, forward and left: what the source cycle at ``scale``, as the
        runner commands it (``source_commanded_cycle``), travels with its support sole planted
        (``planner.travel.commanded_travel``)."""
        return commanded_travel(*self.source_commanded_cycle(scale))

    def cycle_durations(self, scale: float) -> tuple[int, int, int]:
        """(fewest, nominal, most) command periods per cycle of a whole-cycle plan at ``scale``:
        under a bounded tempo, the bound's (``TempoBound.command_periods``) and its middle;
        under "free", those the greedy search's phase-step box allows (2π / ε_φ up to
        2π / the minimum phase step) and the source cycle's."""
        source = len(self.initial_coords)
        if self.config.tempo == "free":
            fewest = int(np.ceil(2 * np.pi / self.epsilon_phase - 1e-9))
            most = (int(np.floor(2 * np.pi / self.min_phase_step + 1e-9))
                    if self.min_phase_step > 0 else 4 * source)
            nominal = source
        else:
            bound = self.tempo_bound(scale)
            fewest, most = bound.command_periods(self.command_period)
            nominal = round((bound.min_duration + bound.max_duration) / 2 / self.command_period)
        fewest = max(fewest, 4)
        most = max(most, fewest)
        return fewest, int(np.clip(nominal, fewest, most)), most

    def _phase_step_box(self, scale: float) -> tuple[float, float, int]:
        """(min_phase_step, epsilon_phase, max_steps) of a plan made at ``scale``: the loop's
        own, or, under a bounded tempo, the bound's (``TempoBound.phase_step_bounds``) narrowed
        by the loop's where those are tighter (where they leave nothing, the bound's alone), and
        at most the bound's most command periods (one more for the step that ends the cycle)."""
        if self.config.tempo == "free":
            return self.min_phase_step, self.epsilon_phase, 4 * len(self.initial_coords)
        bound = self.tempo_bound(scale)
        low, high = bound.phase_step_bounds(self.command_period)
        _, most = bound.command_periods(self.command_period)
        narrowed = max(low, self.min_phase_step), min(high, self.epsilon_phase)
        if narrowed[0] < narrowed[1]:
            low, high = narrowed
        return low, high, most + 1

    def _execute(self, coords: np.ndarray, scale: float, subspace: ActionSubspace | None = None,
                 explore: bool = True, blend: float | None = None
                 ) -> tuple[dict[str, Any], SensorLog, Episode | None, np.ndarray | None]:
        """Run ``coords`` (L, n); with ``config.exploration`` (and ``explore``), perturbed by
        ``explored_coords`` (seeded by the run), returned as the 4th element (else None). The
        3rd is the run's ``cycle_episode`` (the executed coordinates paired with the readings),
        also the source of its ``measured_cost``. ``blend``: s of the blend from home (default:
        the state's).  The summary's ``peak_joint_speed`` is the commanded targets' against the
        URDF limits (``planner.tempo.PeakSpeed.to_dict``)."""
        config = self.config
        subspace = subspace or self.subspace
        explored = None
        if explore and config.exploration > 0 and config.cycles_per_episode >= 3:
            explored = explored_coords(
                coords, config.cycles_per_episode, config.exploration,
                config.exploration_smoothing / self.command_period,
                np.random.default_rng([config.seed, len(self.state.runs)]))
        if blend is None:
            blend = config.transition_duration * self.state.blend_factor
        targets = self.runner.coords_targets(subspace, coords, explored, blend)
        run = self.runner.run(targets, {"scale": scale}, index=len(self.state.runs))
        episode = cycle_episode(run.log, coords if explored is None else explored,
                                targets.cycle_start, self.order, config.sensors)
        summary = {"run": len(self.state.runs), "scale": float(scale),
                   "plan_from": self.state.plan_from,
                   "cycle_steps": len(coords), "cycle_duration": len(coords) * self.command_period,
                   "execute_s": run.execute_s, "explored": explored is not None,
                   "blend_s": blend,
                   "measured_cost": None if episode is None
                   else float(self.objective(episode.states).mean()),
                   "peak_joint_speed": peak_joint_speed(targets.targets,
                                                        self.command_period).to_dict(),
                   **run.summary}
        log.info("run %d scale %.2f: gyro %s, %s", summary["run"], scale,
                 np.round(summary["gyro_rms"], 3), "fell" if summary["fell"] else "no fall")
        return summary, run.log, episode, explored

    # ---------------------------------------------------------------- checkpoints
    def _commit(self, summary: dict[str, Any], sensor_log: SensorLog,
                coords: np.ndarray, predictor: Predictor | None = None,
                plan: Plan | None = None, executed: ActionSubspace | None = None,
                explored: np.ndarray | None = None) -> None:
        """Checkpoint a run; ``executed``: the subspace it ran in (default: the
        current); ``explored``: its perturbed coordinates, all cycles (``explored_coords``), if
        any."""
        self.state.runs.append(summary)
        self._record_wall_time()
        self.store.commit(self.state, self.config.to_dict(), self.source, self.identity,
                          self.report(),
                          sensor_log=sensor_log, coords=coords,
                          q=(executed or self.subspace).to_joints(coords),
                          subspace=self.subspace, next_coords=self.current_coords,
                          plan=plan, predictor=predictor, explored=explored)

    def _record_wall_time(self) -> None:
        self.state.invocation_wall_s[-1] = time.perf_counter() - self.started

    def _resume(self) -> None:
        if self.state.invocation_wall_s:  # this invocation has started (or resumed) already
            return
        saved = self.store.load_state(self.config.to_dict(), self.identity)
        if saved is None:
            self.state.invocation_wall_s.append(0.0)
            return
        self.state = saved
        self.state.invocation_wall_s.append(0.0)
        for index, summary in enumerate(self.state.runs):
            if summary["kind"] == "probe":
                continue
            episode = self.store.episode(index, self.order, self.config.sensors)
            if episode is not None and summary["kind"] == "episode":
                self.episodes.append(episode)
                self.episode_cycles.append(summary["cycle_steps"])
        # baseline runs change nothing the loop continues from
        last = next(k for k in reversed(range(len(self.state.runs)))
                    if self.state.runs[k]["kind"] != BASELINE_KIND)
        self.subspace = self.store.subspace(last)
        self.current_coords = self.store.next_coords(last)
        if self.store.has_plan(last):
            self.plan = self.store.plan(last)
            if self.config.predictor != "physics":  # refitted on the runs at the next episode
                self.predictor = self.store.predictor(last)
        log.info("resumed from %s after %d runs", self.store.state_path, len(self.state.runs))

    def _expected_runs(self) -> int:
        schedule = self.state.schedule or self.config.schedule(self.config.probes()[0])
        probes = sum(r["kind"] == "probe" for r in self.state.runs)
        return probes + sum(e for _, e in schedule) + 1 + 2 + BASELINE_DURATIONS


def steady_contexts(recorded: Sequence[tuple[Episode, int]], count: int = 1) -> list[Episode]:
    """Up to ``count`` beginnings of the ``recorded`` episodes ((episode, commands per cycle),
    oldest first), each ending where a whole cycle ends, latest first: the latest episode up
    to the end of its last whole cycle but one (of its first where it recorded fewer than
    two), then one cycle shorter each, then the episodes before it likewise. An episode that
    recorded no whole cycle (it fell in its first) is skipped; if none recorded one, the
    latest as it is. These are where the robot is on its cycle, for rollouts that continue
    the cycle. A run's end is not: the balance filter's centre-of-mass path comes to rest over
    the run's last half second (its zero-moment-point reference ends there), so the last cycle
    is commanded up to 0.4 rad off the others, and a model rollout of the cycle from the run's
    end fell where the robot walked on (Γ 19.9 predicted against 1.66 measured; from the end
    of the cycle before, 1.90: docs/experiments/2026-12-18-steady-context.md). A fall ends the
    episode, so the cycle before it is the last the robot walked whole; and from a fall in the
    first cycle every candidate falls in the model: a search from there ranks falls
    (docs/experiments/2026-12-18-multi-start-and-offsets.md)."""
    contexts = []
    for episode, cycle_length in reversed(recorded):
        cycles = (len(episode) + 1) // cycle_length
        if cycles == 0:
            continue
        contexts += [Episode(episode.states[:k * cycle_length],
                             episode.actions[:k * cycle_length], episode.state_names)
                     for k in range(max(cycles - 1, 1), 0, -1)]
        if len(contexts) >= count:
            break
    return contexts[:count] or [recorded[-1][0]]


def reported_steps(run: dict[str, Any]) -> int:
    """A run summary's touch-downs as the robot reported them (``run_summary``); a summary
    saved before they were told apart from the truth's has only ``steps``."""
    return run.get("steps_detected", run["steps"])


def reported_stepping(run: dict[str, Any]) -> bool:
    """Whether a run stepped as the robot reported it (``reported_steps``'s fallback too)."""
    return bool(run.get("stepping_detected", run.get("stepping")))
