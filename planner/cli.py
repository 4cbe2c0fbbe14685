"""``hoap2-learn``: teach the simulated HOAP-2 a periodic motion (the toolkit's main job).

    hoap2-learn                                   # the reference gait, into ./learn-out
    hoap2-learn walk.bvh --out walk-out           # a mocap file (retargeted first)
    hoap2-learn walk.npz --dims 20 --predictor narx --mode phase --start-scale 0.5
    hoap2-learn --out learn-out                   # again: resumes from its last checkpoint

Writes into --out: plan.npz (the learned cycle), learned_trajectory.npz, report.json, gyro.png,
eigenposes.png, replay.html, and runs/NNN/ checkpoints. Ctrl-C stops after saving what is
done; the same command resumes. Exit status: 0 when the learned motion did not fall, 2 when it
fell, 1 on bad input or an error, 130 when interrupted.
"""

from __future__ import annotations

import os

# The predictors' matrices are small: OpenBLAS threads only contend for the cores of a shared
# machine (see planner/README.md, "Speed"). Set before numpy is first imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import logging
import sys
from collections.abc import Sequence

from hoap2_description.exceptions import Hoap2Error
from planner.learning import (
    CONTACT_SOURCES,
    EPSILON_PHASE_RULES,
    LEARNED_PLAN_RULES,
    PREDICTOR_INPUTS,
    LearningConfig,
)
from planner.pipeline import MOCAP_LEARNING, REFERENCE_GAIT, is_mocap, learn
from planner.report import format_report, learned


def _scales(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers, "
                                         "e.g. 0.3,0.5,0.7,0.8") from None


def _parser() -> argparse.ArgumentParser:
    d = LearningConfig()
    parser = argparse.ArgumentParser(prog="hoap2-learn", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="\n".join(__doc__.split("\n")[2:]))
    parser.add_argument("motion", nargs="?", default=REFERENCE_GAIT,
                        help="mocap file (C3D/TRC/BVH), JointTrajectory .npz, or "
                             f"'{REFERENCE_GAIT}' (default)")
    parser.add_argument("--out", default="learn-out", help="output / checkpoint directory")
    parser.add_argument("--dims", type=int, default=3, help="eigenpose components (3 … 20)")
    parser.add_argument("--embedding", choices=("rbf", "spline"), default=None,
                        help="g(φ) model (default: rbf for 3-D, spline above)")
    parser.add_argument("--mode", choices=("phase", "full"), default=d.mode,
                        help="phase: 1-D motion-phase optimisation; full: φ and every offset")
    parser.add_argument("--predictor", choices=("rbf", "narx"), default=d.predictor)
    parser.add_argument("--predictor-inputs", choices=PREDICTOR_INPUTS,
                        default=d.predictor_inputs,
                        help="how the predictor sees (φ, r): 'points' (r cos φ, r sin φ) and "
                             "their steps, 'polar' (cos φ, sin φ, r) as the thesis "
                             "(default %(default)s)")
    parser.add_argument("--optimiser", choices=("fast", "brute_force"), default=d.optimiser)
    parser.add_argument("--episodes", type=int, default=d.episodes_per_scale,
                        help="learning episodes per scale")
    parser.add_argument("--final-episodes", type=int, default=None,
                        help="episodes at the last scale (default: --episodes)")
    parser.add_argument("--cycles", type=int, default=d.cycles_per_episode,
                        help="cycles executed per episode")
    parser.add_argument("--target-scale", type=float, default=d.target_scale)
    parser.add_argument("--start-scale", type=float, default=None,
                        help="skip the search for a start scale that does not fall")
    parser.add_argument("--scales", type=_scales, default=d.scale_ladder,
                        help="scale ladder, comma-separated; '' learns at the start scale "
                             "only (default %(default)s)")
    parser.add_argument("--epsilon-phase-factor", type=float, default=d.epsilon_phase_factor)
    parser.add_argument("--epsilon-phase-rule", choices=EPSILON_PHASE_RULES, default=None,
                        help="ε_φ = factor × the initial cycle's max (thesis) or median phase "
                             "step (default: median for a mocap file, else max)")
    parser.add_argument("--pressure-weight", type=float, default=None,
                        help="weight (per m²) of the feet's centre-of-pressure term in the "
                             "objective; 0: gyro only, as the thesis (default: "
                             f"{MOCAP_LEARNING['pressure_weight']:g} for a mocap file, else 0)")
    parser.add_argument("--out-of-range-cost", type=float, default=None,
                        help="the planner's cost per predictor input outside its training "
                             "range (trust region; 0: none, as the thesis; default: "
                             f"{MOCAP_LEARNING['out_of_range_cost']:g} for a mocap file, else 0)")
    parser.add_argument("--min-phase-step-factor", type=float,
                        default=d.min_phase_step_factor)
    parser.add_argument("--epsilon-offsets", type=float, default=d.epsilon_offsets)
    parser.add_argument("--balance", choices=("on", "off"), default="on" if d.balance else "off",
                        help="pass every run through the balance filter (planner.balance); "
                             "off: the motion as scaled and planned, as the thesis "
                             "(default %(default)s)")
    parser.add_argument("--max-phase-change-factor", type=float, default=None,
                        help="bound on the change of a plan's phase step from one step to "
                             "the next, as a fraction of the cycle's mean step (default: none)")
    parser.add_argument("--contacts", choices=CONTACT_SOURCES, default=d.contacts,
                        help="which soles the balance filter takes to be on the floor: "
                             "'heights' (their heights), 'motion' (the source's own stance; "
                             "planner/README.md, 'Contacts') (default %(default)s)")
    parser.add_argument("--min-clearance", type=float, default=None,
                        help="m, least mid-swing height of a swinging sole in the balance "
                             "filter (default: the motion's own)")
    parser.add_argument("--learned-plan", choices=LEARNED_PLAN_RULES, default=d.learned_plan,
                        help="the plan given as the learned one: 'best', the lowest measured "
                             "objective of the runs that did not fall, at the highest "
                             "scale where a plan stood; "
                             "'last', the last plan, as the thesis (default %(default)s)")
    parser.add_argument("--min-step-fraction", type=float, default=d.min_step_fraction,
                        help="'best' takes only runs with at least this fraction of the first "
                             "episode's touch-downs (0: any) (default %(default)s)")
    parser.add_argument("--seed", type=int, default=d.seed)
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--no-replay", action="store_true", help="skip the meshcat HTML")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def config_from_args(args: argparse.Namespace) -> LearningConfig:
    """The ``LearningConfig`` of the command line: the defaults are ``LearningConfig``'s (the
    thesis's), with ``MOCAP_LEARNING`` for a mocap file; every flag given overrides them."""
    defaults = {**LearningConfig().to_dict(), **(MOCAP_LEARNING if is_mocap(args.motion) else {})}
    chosen = {name: defaults[name] if getattr(args, name) is None else getattr(args, name)
              for name in MOCAP_LEARNING}
    return LearningConfig(
        mode=args.mode, predictor=args.predictor, predictor_inputs=args.predictor_inputs,
        optimiser=args.optimiser,
        episodes_per_scale=args.episodes, final_episodes=args.final_episodes,
        cycles_per_episode=args.cycles, target_scale=args.target_scale,
        start_scale=args.start_scale, scale_ladder=args.scales,
        epsilon_phase_factor=args.epsilon_phase_factor,
        min_phase_step_factor=args.min_phase_step_factor,
        epsilon_offsets=args.epsilon_offsets, seed=args.seed,
        max_phase_change_factor=args.max_phase_change_factor,
        balance=args.balance == "on", learned_plan=args.learned_plan,
        min_step_fraction=args.min_step_fraction, contacts=args.contacts,
        balance_options={} if args.min_clearance is None else {
            "min_clearance": args.min_clearance}, **chosen)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="hoap2-learn: %(message)s")
    try:
        config = config_from_args(args)
        result = learn(None if args.motion == REFERENCE_GAIT else args.motion, args.out,
                       config, dim=args.dims, method=args.embedding, plots=not args.no_plots,
                       replay=not args.no_replay, progress=not args.quiet)
    except (Hoap2Error, ValueError, OSError) as exc:
        print(f"hoap2-learn: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"hoap2-learn: interrupted; the same command resumes from {args.out}",
              file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(result.report, indent=1, default=str))
    else:
        print(format_report(result.report))
        for name, path in result.files.items():
            print(f"{name:<20}{path}")
    final = learned(result.report)
    return 2 if final is None or final["fell"] else 0


if __name__ == "__main__":
    sys.exit(main())
