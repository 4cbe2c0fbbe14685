"""``LearningConfig``: the settings of a learning run, their validation and their choices.

Each setting is documented once, in its field's ``help`` (``LearningConfig.help``); the class
docstring and ``hoap2-learn --help`` are made from it. Each string-valued choice is one
``Literal`` alias (``LearningConfig.choices``): validation, the command line and the saved
JSON (plain strings, ``to_dict``) all take the allowed values from it.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import typing
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from planner.balance import BalanceFilter, BalanceOptions
from planner.cycle_predictor import ENTRY_FACTOR
from planner.exceptions import LearningError
from planner.narx import NARX
from planner.objective import (
    AXES_ALIKE_GYRO_WEIGHTS,
    CenterOfPressureObjective,
    GyroObjective,
    Objective,
)
from planner.predictor import Predictor
from planner.rbf import TimeDelayRBF

if typing.TYPE_CHECKING:
    from planner.physics_predictor import PhysicsPredictor

Mode = Literal["phase", "full"]
PredictorKind = Literal["rbf", "narx", "physics"]
PhysicsResidual = Literal["none", "rbf", "narx"]
PredictorInputs = Literal["points", "polar"]
EpsilonPhaseRule = Literal["max", "median"]
Optimiser = Literal["fast", "brute_force"]
ContactSource = Literal["heights", "motion"]
LearnedPlanRule = Literal["best", "last"]
TempoMode = Literal["natural", "source", "feasible", "free"]
"""``planner.tempo.TEMPO_MODES`` (that module imports this one, so the alias is spelled here)."""
SearchKind = Literal["greedy", "cma", "cem"]

PHASE_STEP_RULES: dict[EpsilonPhaseRule, Callable[[np.ndarray], Any]] = {
    "max": np.max, "median": np.median}
"""How ``epsilon_phase_rule`` reduces the initial cycle's absolute phase steps to one."""
BEFORE_THEY_EXISTED: dict[str, Any] = {"tempo": "free", "search": "greedy",
                                       "cycle_rollout_starts": 1, "cycle_entry_factor": None,
                                       "travel_weight": 0.0, "cycle_offset_bound": 0.5}
"""Settings whose default is not how the loop ran before they existed: a saved configuration
that lacks one was written then, with the tempo unbounded, the greedy search, the whole-cycle
search's rollouts from one start, no check of a plan's entry from rest, no travel cost and
the offset profiles bounded by the greedy search's ε (0.5 by default then)."""
BALANCE_OPTIONS_BEFORE_THEY_EXISTED: dict[str, Any] = {"low_lift_share": 0.0}
"""``BalanceOptions`` likewise: a saved ``balance_options`` that lacks one ran the filter
without it. A configuration records each of them in its ``balance_options`` (the filter's
default unless given), so that a saved one that lacks it was written before it existed."""


@dataclass(frozen=True)
class LearningConfig:
    """Parameters of a learning run (SI units, rad). Recorded in every checkpoint."""

    mode: Mode = field(default="full", metadata={"help": (
        '"phase": the 1-D motion-phase optimisation (eq 4.14); "full": φ and every offset, '
        "the thesis's 3-D optimisation for 3-D eigenposes (with --search cma, the offset "
        "profiles δr(φ), δh(φ) beside the phase-rate profile: CMU 07_01 at 1.0 on 6 of 6 "
        "sim-gap seeds against 3 of 6 in \"phase\", docs/experiments/2026-12-18-low-lifts.md).")})
    predictor: PredictorKind = field(default="physics", metadata={"help": (
        '"rbf": the time-delay RBF network (Ch. 4); "narx": the NARX network (Ch. 6), which '
        'sees φ only (eq 6.11); "physics": the HOAP-2\'s own MuJoCo model, its parameters '
        "identified from the runs, with a learned residual (planner.physics_predictor); it "
        'predicts whole cycles only, so it needs search "cma".')})
    predictor_options: dict[str, Any] = field(default_factory=dict, metadata={"help": (
        "keyword arguments of the predictor's class.")})
    predictor_inputs: PredictorInputs = field(default="points", metadata={"help": (
        '"points": (φ, r) as the point (r cos φ, r sin φ) and its step '
        "(Predictor(radius_column=1)), so that shrinking the loop and slowing it are the same "
        'input, a shorter step; "polar": the thesis\'s (cos φ, sin φ, r) and per-coordinate '
        "steps. A φ-only model is the same either way.")})
    epsilon_phase: float | None = field(default=None, metadata={"help": (
        "ε_φ, rad, the bound on a plan's phase step; None: epsilon_phase_factor × the initial "
        "cycle's typical phase step by epsilon_phase_rule.")})
    epsilon_phase_factor: float = field(default=2.0, metadata={"help": (
        "ε_φ as a multiple of the initial cycle's typical phase step (when epsilon_phase is "
        "None).")})
    epsilon_phase_rule: EpsilonPhaseRule = field(default="max", metadata={"help": (
        'the initial cycle\'s typical phase step: "max", its largest (§5.2: ε_φ above the '
        'motion\'s largest phase step), or "median", robust to a few large steps, which let '
        'the "max" plans of a mocap cycle run it several times too fast (docs/experiments/'
        "2026-12-13-learning-loop-settings.md).")})
    min_phase_step_factor: float = field(default=0.5, metadata={"help": (
        "the phase advances at least this fraction of the initial cycle's mean step (2π / L) "
        "per step, so that a plan completes its cycle in at most L / factor steps: Γ alone "
        "would be least for a motion that stops.")})
    max_phase_change_factor: float | None = field(default=None, metadata={"help": (
        "consecutive phase steps of a plan differ by at most this fraction of the initial "
        "cycle's mean step (MotionGenerator(max_phase_change=…)); None (the thesis): "
        "unbounded, and greedy plans switch between the slowest and the fastest step the box "
        "allows.")})
    epsilon_offsets: float = field(default=0.5, metadata={"help": (
        'ε of r, h… in "full" mode, eigenpose units: the greedy search\'s bound on each '
        "step's offsets (thesis: 0.5).")})
    out_of_range_cost: float = field(default=0.0, metadata={"help": (
        "the planner's cost per predictor input outside the training range, a trust region "
        "(MotionGenerator(out_of_range_cost=…)); 0: the thesis's unbounded search.")})
    objective_weights: tuple[float, float, float] = field(
        default=AXES_ALIKE_GYRO_WEIGHTS, metadata={"help": (
            "λ of Γ for gyro x, y, z (default: planner.objective.AXES_ALIKE_GYRO_WEIGHTS, "
            "the axes alike on a walk's unoptimised cycle; the thesis's: 1, 1, 2).")})
    pressure_weight: float = field(default=0.0, metadata={"help": (
        "per m², the weight of the feet's centre-of-pressure term added to Γ "
        "(CenterOfPressureObjective, the thesis's §7.8 proposal); > 0 puts the 8 foot forces "
        "in the predictor's state. 0: the gyro alone, as the thesis. 2500 makes a 2 cm CoP "
        "offset count as much as 1 rad/s of gyro.")})
    optimiser: Optimiser = field(default="fast", metadata={"help": (
        '"fast": golden section / cross-entropy; "brute_force": the thesis\'s grid.')})
    cycles_per_episode: int = field(default=8, metadata={"help": "cycles executed per run."})
    hold_duration: float = field(default=0.5, metadata={"help": (
        "s a run holds the home pose before the blend into the cycle (through the balance "
        "filter, after leaning into the filter's held pose for as long: "
        "planner.runner.run_targets).")})
    transition_duration: float = field(default=1.0, metadata={"help": (
        "s of a run's minimum-jerk blend from home into the cycle's first posture.")})
    settle: float = field(default=0.5, metadata={"help": (
        "s the robot settles at home before the clock starts.")})
    target_scale: float = field(default=1.0, metadata={
        "help": "no scale above it is probed or learned at."})
    scale_ladder: tuple[float, ...] = field(default=(0.3, 0.5, 0.7, 0.8, 1.0), metadata={"help": (
        "the scales learned at after the start scale (those above it, up to target_scale).")})
    probe_scales: tuple[float, ...] = field(default=(1.0, 0.8, 0.7, 0.5, 0.3, 0.2, 0.1), metadata={
        "help": "the scales tried, largest first, when searching the start scale."})
    episodes_per_scale: int = field(default=3, metadata={
        "help": "learning episodes at each scale."})
    final_episodes: int | None = field(default=None, metadata={"help": (
        "learning episodes at the last scale (None: episodes_per_scale).")})
    start_scale: float | None = field(default=None, metadata={"help": (
        "skip the search and start at this scale, even if the motion falls there (the "
        "episodes learn from what was recorded before the fall); None: search probe_scales "
        "for one where it does not fall.")})
    seed: int = field(default=0, metadata={
        "help": "seeds the predictor fits, the optimiser and the simulation."})
    robot: str = field(default="sim", metadata={"help": (
        'the robot the runs execute on: "sim", the nominal simulated HOAP-2 (the planner\'s '
        'own model); "sim-gap:SEED", a perturbed HOAP-2 drawn from SEED (sim.robots, the '
        "physical robot's stand-in: the loop sees only what it reports); \"bridge HOST:PORT\", "
        "the physical HOAP-2 or the emulated one behind hoap2-bridge at that address "
        "(planner.runner.BridgeRobots: the operator confirms each run after the first, Ctrl-C "
        "and a fall are emergency stops).")})
    kp: float = field(default=300.0, metadata={
        "help": "the simulated robot's servo stiffness, N·m/rad."})
    kv: float = field(default=3.0, metadata={
        "help": "the simulated robot's servo damping, N·m·s/rad."})
    friction: float = field(default=1.0, metadata={
        "help": "the simulated floor's friction coefficient."})
    exploration: float = field(default=0.0, metadata={"help": (
        "std, eigenpose units, of smooth seeded perturbations added to r, h… of every "
        "executed cycle but the first and the last of each episode (explored_coords), so that "
        "the predictor sees the offsets varied for a given state; 0: the cycle is repeated "
        "unchanged, as the thesis.")})
    exploration_smoothing: float = field(default=0.1, metadata={"help": (
        "s, the std of the Gaussian low-pass applied to the exploration's perturbations.")})
    balance: bool = field(default=True, metadata={"help": (
        "run every run's joint targets through planner.balance.BalanceFilter (feet planted, "
        "the CoM on a pendulum path over the support, the heading smoothed) with "
        "balance_options, beyond the thesis; off (the thesis): the motion as scaled and "
        "planned. The episodes' actions stay the planned coordinates: the filter is part of "
        "the plant the predictor learns.")})
    balance_options: dict[str, Any] = field(default_factory=dict, metadata={"help": (
        "BalanceOptions fields of the balance filter.")})
    contacts: ContactSource = field(default="heights", metadata={"help": (
        'which soles the balance filter takes to be on the floor: "heights", judged from the '
        'soles\' heights in the trunk\'s frame (BalanceFilter); "motion", the source motion\'s '
        "own stance at each command's phase (the loop's ContactSchedule), where the source has "
        'one. "motion" makes the filtered cycles step as the human did, but in the simulation '
        "some motions then fall and others need a swing floor (balance_options "
        "min_clearance), so it is not the default "
        "(docs/experiments/2026-12-13-balance-filter.md).")})
    learned_plan: LearnedPlanRule = field(default="best", metadata={"help": (
        '"last" (the thesis): the last plan, which the final run executes. "best": of the runs '
        "that executed, unperturbed, a plan made at their scale (the final run is one) and did "
        "not fall, those at the highest such scale (the last one unless every plan there "
        "fell), and of them the one whose measured Γ (measured_cost: the objective's mean over "
        "the run's cycles) is least; the last plan if none qualifies. The learned plans need "
        "not converge, so the last one may fall (docs/experiments/2026-12-13-human-walk.md).")})
    min_step_fraction: float = field(default=0.5, metadata={"help": (
        'a "best" candidate must also take at least this fraction of the touch-downs of the '
        "first episode (the unoptimised motion), counting two a cycle at most: a plan that "
        "calms the gyro by sliding its soles instead of stepping has given up the motion, "
        "while the first episode's touch-downs beyond a walk's two a cycle are contact "
        "chatter (CMU 07_01's first episode on sim-gap:3 took 45 in 8 cycles, and plans at "
        "1.0 walking 1.6 m in 16 were passed over). 0: any run.")})
    tempo: TempoMode = field(default="natural", metadata={"help": (
        "the bound on a plan's cycle duration (planner.tempo.TempoBound) at each scale: "
        '"natural" (the default), ±10 % of the larger of the source cycle\'s duration and the '
        "feasible one (TOPP-RA's shortest within the URDF speed limits and acceleration_limit, "
        'of the commanded cycle at that scale), so that learning cannot gain by slowing down; '
        '"source" / "feasible", ±10 % of that one alone; "free" (the thesis, --method thesis): '
        "unbounded. A bound sets every plan step's phase advance within [2π / most, 2π / "
        "fewest] commands (TempoBound.phase_step_bounds) and bounds the baselines' even "
        "re-timings.")})
    acceleration_limit: float = field(default=50.0, metadata={"help": (
        "rad/s², every joint's acceleration bound of the feasible duration (the URDF has "
        "none; planner.tempo.DEFAULT_ACCELERATION_LIMIT).")})
    search: SearchKind = field(default="cma", metadata={"help": (
        '"greedy": the thesis\'s step-by-step search (MotionGenerator; optimiser chooses '
        'inside it); "cma": whole-cycle optimisation (planner.cycle_search), CMA-ES over a '
        "cycle's duration within the tempo bound, its phase-rate profile and, in \"full\" mode, "
        "offset profiles of r and h, each candidate judged by the predictor's rollout over the "
        'whole cycle; "cem": the same search by the cross-entropy method '
        "(planner.cycle_search.CrossEntropy, elite fraction ELITE_FRACTION).")})
    cycle_population: int = field(default=12, metadata={"help": (
        "candidates per CMA-ES generation (--search cma), ≥ 2.")})
    cycle_generations: int = field(default=40, metadata={"help": (
        "CMA-ES generations per plan (--search cma): with cycle_population, the model "
        "rollouts a plan costs (12 × 40 take tens of seconds).")})
    cycle_rate_knots: int = field(default=4, metadata={"help": (
        "knots of the cycle's periodic phase-rate profile (--search cma); 0: an even tempo, "
        "the duration alone.")})
    cycle_offset_knots: int = field(default=8, metadata={"help": (
        'knots of each periodic offset profile δr(φ), δh(φ) (--search cma, "full" mode; '
        "bounded by cycle_offset_bound); 0: none.")})
    cycle_offset_bound: float = field(default=2.0, metadata={"help": (
        '--search cma / cem, "full" mode: the bound of the offset profiles δr(φ), δh(φ), '
        "eigenpose units (the reference gait's cycle has r 1.5–3.3 at scale 0.8; its cycles "
        "that meet issue 14's goal need offsets up to 2, docs/experiments/2026-12-18-travel.md)."
        )})
    cycle_rollout_cycles: int = field(default=2, metadata={"help": (
        "repetitions of a candidate cycle each model rollout predicts (--search cma); Γ is "
        "their mean, as a run's measured Γ is over its cycles.")})
    cycle_rollout_starts: int = field(default=3, metadata={"help": (
        "--search cma / cem: the cycle starts each candidate is rolled out from "
        "(planner.learning.steady_contexts: the ends of the last episode's last whole cycle but "
        "one and of those before it, then of the episodes before it), its predicted cost the "
        "mean over them. Near its stability "
        "limit a walk replayed in the model falls from some recorded states and not from "
        "others (CMU 07_01 at 1.0 on sim-gap:4: from 3 of 8), and a plan judged from one is "
        "fitted to that one (docs/experiments/2026-12-18-multi-start-and-offsets.md).")})
    cycle_entry_factor: float | None = field(default=ENTRY_FACTOR, metadata={"help": (
        "--search cma / cem with the physics predictor: a plan whose first cycle, entered from "
        "rest through the blend, is predicted at more than this many times its steady cost is "
        "taken to fall there, and the next best of the search's leaders whose entry is not is "
        "planned instead (planner.cycle_predictor.ENTRY_FACTOR); None: not checked.")})
    heading_weight: float = field(default=0.0, metadata={"help": (
        "--search cma / cem: the weight (Γ units per rad²) of the squared difference between a "
        "candidate cycle's predicted heading change per cycle (mean z gyro × the cycle's "
        "duration) and the unoptimised cycle's, added to its predicted Γ "
        "(planner.objective.HeadingChangeCost), so that the search does not buy Γ with a slow "
        "turn on the stance sole; 0 (the default): off, since at 100 CMU 07_01 on sim loses "
        "its walk (docs/experiments/2026-12-17-sidestep-yaw.md). The plan's metadata gives it "
        "apart (heading_cost, predicted_heading_change).")})
    travel_weight: float = field(default=0.5, metadata={"help": (
        "--search cma / cem with the physics predictor: the weight of the travel cost "
        "(planner.travel.TravelCost), weight × the unoptimised cycle's predicted Γ × (1 − the "
        "candidate's predicted travel per cycle / what the source cycle's commands travel)², "
        "added to its predicted Γ, so that the search does not calm the walk by shortening "
        "its steps; 0: off. The plan's metadata gives it apart (travel_cost, "
        "predicted_travel_m_per_cycle).")})
    physics_residual: PhysicsResidual = field(default="none", metadata={"help": (
        'predictor "physics": the learned residual on the model\'s gyro error, "rbf" (TD-RBF) '
        'or "narx" (both as predictor_options / predictor_inputs configure them); "none": the '
        "physics alone.")})
    physics_coarse: bool = field(default=True, metadata={"help": (
        'predictor "physics": the fast model (5 ms timestep, pad contacts only, 20 solver '
        "iterations, planner.physics_model) instead of the robot's own 1 ms one.")})
    physics_runs: int = field(default=3, metadata={"help": (
        'predictor "physics": the latest episode runs identification and the residual learn '
        "from.")})
    identification_options: dict[str, Any] = field(default_factory=dict, metadata={"help": (
        'predictor "physics": IdentificationOptions fields (planner.identification: window, '
        "max_windows, delays, samples, rounds, shrink, force_scale, seed).")})

    def __post_init__(self) -> None:
        for name, allowed in self.choices().items():
            if getattr(self, name) not in allowed:
                raise LearningError(f"LearningConfig.{name} is {getattr(self, name)!r}, "
                                    f"expected one of {allowed}")
        for name in ("cycles_per_episode", "episodes_per_scale", "cycle_population",
                     "cycle_generations", "cycle_rollout_cycles", "cycle_rollout_starts"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise LearningError(f"LearningConfig.{name} is {getattr(self, name)!r}, "
                                    "expected an int >= 1")
        for name in ("cycle_rate_knots", "cycle_offset_knots"):
            if not (isinstance(getattr(self, name), int) and (getattr(self, name) == 0
                                                              or getattr(self, name) >= 3)):
                raise LearningError(f"LearningConfig.{name} is {getattr(self, name)!r}, "
                                    "expected 0 or an int >= 3")
        if self.cycle_entry_factor is not None and not self.cycle_entry_factor > 0:
            raise LearningError(f"LearningConfig.cycle_entry_factor is "
                                f"{self.cycle_entry_factor!r}, expected > 0 or None")
        for name in ("heading_weight", "travel_weight", "cycle_offset_bound"):
            if not getattr(self, name) >= 0:
                raise LearningError(f"LearningConfig.{name} is {getattr(self, name)!r}, "
                                    "expected >= 0")
        if self.cycle_population < 2:
            raise LearningError(f"LearningConfig.cycle_population is {self.cycle_population}, "
                                "expected >= 2")
        if self.final_episodes is not None and not self.final_episodes >= 1:
            raise LearningError(f"LearningConfig.final_episodes is {self.final_episodes!r}, "
                                "expected >= 1 or None")
        scales = (self.target_scale, *self.scale_ladder, *self.probe_scales,
                  *(() if self.start_scale is None else (self.start_scale,)))
        if not all(np.isfinite(s) and s > 0 for s in scales):
            raise LearningError(f"LearningConfig scales {scales}: expected positive numbers")
        if self.start_scale is None and not any(s <= self.target_scale
                                                for s in self.probe_scales):
            raise LearningError(f"no probe scale in {self.probe_scales} is at or below the "
                                f"target scale {self.target_scale}")
        if self.start_scale is not None and self.start_scale > self.target_scale:
            raise LearningError(f"start_scale {self.start_scale} is above target_scale "
                                f"{self.target_scale}")
        if not (np.isfinite(self.acceleration_limit) and self.acceleration_limit > 0):
            raise LearningError(f"LearningConfig.acceleration_limit is "
                                f"{self.acceleration_limit}, expected > 0 rad/s²")
        for name in ("hold_duration", "transition_duration", "settle", "exploration",
                     "exploration_smoothing", "min_step_fraction"):
            if not getattr(self, name) >= 0:
                raise LearningError(f"LearningConfig.{name} is {getattr(self, name)}, "
                                    "expected >= 0")

        if self.max_phase_change_factor is not None and not self.max_phase_change_factor > 0:
            raise LearningError(f"LearningConfig.max_phase_change_factor is "
                                f"{self.max_phase_change_factor}, expected > 0 or None")
        known = {f.name for f in dataclasses.fields(BalanceOptions)}
        unknown = sorted(set(self.balance_options) - known)
        if unknown:
            raise LearningError(f"LearningConfig.balance_options has unknown settings "
                                f"{unknown}; expected some of {sorted(known)}")
        options = BalanceOptions(**self.balance_options)  # validates now, not at a run
        object.__setattr__(self, "balance_options", {
            **{name: getattr(options, name) for name in BALANCE_OPTIONS_BEFORE_THEY_EXISTED},
            **self.balance_options})
        if self.predictor == "physics" and self.search == "greedy":
            raise LearningError('LearningConfig.predictor "physics" predicts whole cycles: it '
                                'needs search "cma" (--search cma) or "cem"; the greedy search '
                                "asks a step Predictor (--predictor rbf or narx)")
        if not (isinstance(self.physics_runs, int) and self.physics_runs >= 1):
            raise LearningError(f"LearningConfig.physics_runs is {self.physics_runs!r}, "
                                "expected an int >= 1")
        from planner.identification import IdentificationOptions

        known = {f.name for f in dataclasses.fields(IdentificationOptions)}
        unknown = sorted(set(self.identification_options) - known)
        if unknown:
            raise LearningError(f"LearningConfig.identification_options has unknown settings "
                                f"{unknown}; expected some of {sorted(known)}")
        if self.robot != "sim":
            self._check_robot()

    def _check_robot(self) -> None:
        """``LearningError`` naming ``robot`` and what was expected unless it is a spec of
        ``planner.runner.ROBOT_SPECS``."""
        from planner.runner import ROBOT_SPECS, bridge_address
        from sim.exceptions import SimulationParameterError
        from sim.robots import parse_robot_spec

        try:
            if bridge_address(self.robot) is None:
                parse_robot_spec(self.robot)
        except SimulationParameterError:
            raise LearningError(f"LearningConfig.robot: robot '{self.robot}': expected one of "
                                f"{', '.join(ROBOT_SPECS)} (SEED an integer >= 0)") from None
        except LearningError as error:
            raise LearningError(f"LearningConfig.robot: {error}") from None

    @classmethod
    @functools.cache
    def types(cls) -> dict[str, Any]:
        """Each field's type (its annotation resolved)."""
        return typing.get_type_hints(cls)

    @classmethod
    @functools.cache
    def choices(cls) -> dict[str, tuple[str, ...]]:
        """The allowed values of each string-choice field (its ``Literal`` type)."""
        return {name: typing.get_args(hint) for name, hint in cls.types().items()
                if typing.get_origin(hint) is Literal}

    @classmethod
    def help(cls, name: str) -> str:
        """The documentation of field ``name``."""
        return cls.__dataclass_fields__[name].metadata["help"]

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self)))

    @classmethod
    def saved_defaults(cls) -> dict[str, Any]:
        """What a saved configuration meant by each setting it lacks: the default, or the
        value of ``BEFORE_THEY_EXISTED``."""
        return {**cls().to_dict(), **BEFORE_THEY_EXISTED}

    @classmethod
    def completed(cls, saved: dict[str, Any]) -> dict[str, Any]:
        """A saved configuration with the settings it lacks as ``saved_defaults`` gives them,
        and the ``balance_options`` it lacks as ``BALANCE_OPTIONS_BEFORE_THEY_EXISTED`` does
        (its unknown or invalid settings left as they are)."""
        completed = {**{k: v for k, v in cls.saved_defaults().items() if k not in saved},
                     **saved}
        options = saved.get("balance_options", {})
        if isinstance(options, dict):
            completed["balance_options"] = {**BALANCE_OPTIONS_BEFORE_THEY_EXISTED, **options}
        return completed

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> LearningConfig:
        known = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - set(known))
        if unknown:
            raise LearningError(f"unknown learning settings {unknown}; expected some of "
                                f"{sorted(known)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})

    def schedule(self, start: float) -> list[tuple[float, int]]:
        """(scale, episodes): ``start``, then the ladder's scales above it up to
        ``target_scale`` (an empty ladder learns at the start scale only)."""
        scales = [start, *sorted(s for s in set(self.scale_ladder)
                                  if start < s <= self.target_scale + 1e-12)]
        last = self.final_episodes or self.episodes_per_scale
        return [(s, last if i == len(scales) - 1 else self.episodes_per_scale)
                for i, s in enumerate(scales)]

    def probes(self) -> list[float]:
        """Scales to try for the start, largest first."""
        if self.start_scale is not None:
            return [self.start_scale]
        return sorted({s for s in self.probe_scales if s <= self.target_scale + 1e-12},
                      reverse=True)

    @property
    def sensors(self) -> tuple[str, ...]:
        """The sensors of a learning episode's state (gyro first)."""
        return ("gyro", "foot_forces") if self.pressure_weight > 0 else ("gyro",)

    def make_objective(self) -> Objective:
        """Γ: the gyro term (eq 4.6), plus the foot-pressure term if ``pressure_weight``."""
        gyro = GyroObjective(self.objective_weights)
        if self.pressure_weight <= 0:
            return gyro
        return gyro + self.pressure_weight * CenterOfPressureObjective(range(3, 11))

    def make_balance_filter(self) -> BalanceFilter | None:
        """The run's ``BalanceFilter`` if ``balance``, else None."""
        return BalanceFilter(BalanceOptions(**self.balance_options)) if self.balance else None

    def make_predictor(self, command_period: float = 0.01) -> Predictor | PhysicsPredictor:
        """The unfitted predictor: a step ``Predictor`` (TD-RBF, NARX), or, for "physics", a
        ``PhysicsPredictor`` for this robot's gains, commanded every ``command_period`` s."""
        if self.predictor == "physics":
            from planner.identification import IdentificationOptions
            from planner.physics_predictor import PhysicsPredictor

            residual = (None if self.physics_residual == "none"
                        else self.step_predictor(self.physics_residual))
            return PhysicsPredictor.for_gains(
                self.kp, self.kv, command_period, coarse=self.physics_coarse,
                residual=residual,
                identification=IdentificationOptions(**self.identification_options))
        return self.step_predictor(self.predictor)

    def step_predictor(self, kind: str) -> Predictor:
        """The unfitted step ``Predictor`` of ``kind`` ("rbf" or "narx") with this config's
        inputs and options."""
        # the coordinates are [φ, r, h…] (eigenpose.cylindrical), so r is column 1
        chosen = {"seed": self.seed,
                  "radius_column": 1 if self.predictor_inputs == "points" else None,
                  **self.predictor_options}
        if kind == "narx":
            return NARX(**{"action_columns": (0,), **chosen})
        return TimeDelayRBF(**chosen)


LearningConfig.__doc__ += "\n\n" + "\n".join(
    f"{f.name}: {f.metadata['help']}" for f in dataclasses.fields(LearningConfig))
