"""``hoap2-learn``: teach the simulated HOAP-2 a periodic motion (the toolkit's main job).

    hoap2-learn                                   # the reference gait, into ./learn-out
    hoap2-learn walk.bvh --out walk-out           # a mocap file (retargeted first)
    hoap2-learn walk.npz --dims 20 --predictor narx --mode phase --start-scale 0.5
    hoap2-learn --out learn-out                   # again: resumes from its last checkpoint
    hoap2-learn --robot bridge 127.0.0.1:15000    # the robot behind hoap2-bridge: Enter between
                                                  # runs, Ctrl-C and falls stop its servos
    hoap2-learn --search cma --tempo natural      # whole-cycle search within the tempo bound
    hoap2-learn --method thesis --balance off     # the thesis's way, as of 2026-12-17

Writes into --out: plan.npz (the learned cycle), learned_trajectory.npz, report.json, gyro.png,
eigenposes.png, replay.html, report.html (all of it on one page, the replay embedded), and
runs/NNN/ checkpoints. Ctrl-C during start-up (importing, loading or retargeting the motion)
stops at once, with nothing written; during learning, with
the runs done kept: the same command resumes. A checkpoint of another job (another motion,
robot, --dims, --embedding or settings) is refused: use another --out, or --restart to start
over.
Exit status: 0 when the learned motion stepped without falling, 4 when it fell, 5 when it stood
but did not step, 1 on bad input or an error, 2 on a usage error, 130 when interrupted (or
stopped with q at the operator's prompt).
"""

from __future__ import annotations

import os

# The predictors' matrices are small: OpenBLAS threads only contend for the cores of a shared
# machine (docs/experiments/2026-12-13-learning-loop-settings.md). Set before numpy is first
# imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import logging
import signal
import sys
import threading
import types
import typing
from collections.abc import Sequence
from dataclasses import fields
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from planner.config import LearningConfig

# The toolkit is imported inside main, under its start-up SIGINT handler: loading it takes
# seconds (MuJoCo, Pinocchio, placo).
INTERRUPTED = 130
"""``hoap2_description.exitcodes.ExitCode.INTERRUPTED``, here before that can be imported."""

FLAG_NAMES = {"episodes_per_scale": "--episodes", "cycles_per_episode": "--cycles",
              "scale_ladder": "--scales"}
"""Flags not spelled as their field (every other field ``f`` is ``--f`` with dashes)."""
NOT_FLAGS = {
    "predictor_options": "a dict of the predictor class's keyword arguments",
    "balance_options": "a dict of BalanceOptions; --min-clearance sets its min_clearance",
}
"""``LearningConfig`` fields with no flag of their own, and why."""


def _numbers(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers, "
                                         "e.g. 0.3,0.5,0.7,0.8") from None


def _add_setting(group: argparse._ArgumentGroup, name: str) -> None:
    """The flag of ``LearningConfig`` field ``name``, typed from the field's type, with its
    help and its default named there; its value is None unless given (``config_from_args``
    decides the rest)."""
    from planner.config import LearningConfig
    from planner.pipeline import MOCAP_LEARNING

    hint = LearningConfig.types()[name]
    default = getattr(LearningConfig(), name)
    options: dict[str, Any] = {"dest": name, "default": None}
    if isinstance(hint, types.UnionType):  # X | None: None is the field's own default
        hint = next(a for a in typing.get_args(hint) if a is not type(None))
    if name in LearningConfig.choices():
        options["choices"] = LearningConfig.choices()[name]
    elif hint is bool:
        options["choices"] = ("on", "off")
        default = "on" if default else "off"
    elif typing.get_origin(hint) is tuple:
        options.update(type=_numbers, metavar="X,Y,…")
    else:
        options["type"] = hint
    text = LearningConfig.help(name)
    if name in MOCAP_LEARNING:
        text += (f" (default: {MOCAP_LEARNING[name]!r} for a mocap file, else "
                 f"{getattr(LearningConfig(), name)!r})")
    else:
        text += f" (default {default})"
    flag = FLAG_NAMES.get(name, "--" + name.replace("_", "-"))
    if "choices" not in options and "metavar" not in options:
        options["metavar"] = flag[2:].upper().replace("-", "_")
    group.add_argument(flag, help=text.replace("%", "%%"), **options)


def _parser() -> argparse.ArgumentParser:
    from planner.config import LearningConfig
    from planner.methods import METHODS
    from planner.pipeline import REFERENCE_GAIT
    from planner.runner import PACINGS

    parser = argparse.ArgumentParser(prog="hoap2-learn", description=__doc__.split("\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="\n".join(__doc__.split("\n")[2:]))
    parser.add_argument("motion", nargs="?", default=REFERENCE_GAIT,
                        help="mocap file (C3D/TRC/BVH), JointTrajectory .npz, or "
                             f"'{REFERENCE_GAIT}' (default)")
    parser.add_argument("--out", default="learn-out", help="output / checkpoint directory")
    parser.add_argument("--restart", action="store_true",
                        help="remove the checkpoint and outputs in --out and start over "
                             "(default: resume the same job, refuse another's)")
    parser.add_argument("--dims", type=int, default=3, help="eigenpose components (3 … 20)")
    parser.add_argument("--embedding", choices=("rbf", "spline"), default=None,
                        help="g(φ) model (default: rbf for 3-D, spline above)")
    settings = parser.add_argument_group("learning settings (LearningConfig, SI units)")
    settings.add_argument("--method", choices=tuple(METHODS), default=None,
                          help="a named preset of these settings (planner.methods), applied "
                               "before a mocap file's own settings and the flags given: "
                               "\"thesis\", the thesis's way as of 2026-12-17 (TD-RBF/NARX "
                               "predictors, greedy search, free tempo, the balance filter on), "
                               "which repeats that day's figures when the defaults change")
    for f in fields(LearningConfig):
        if f.name not in NOT_FLAGS:
            _add_setting(settings, f.name)
    settings.add_argument("--min-clearance", type=float, default=None,
                          help="m, least mid-swing height of a swinging sole in the balance "
                               "filter (balance_options; default: the motion's own)")
    bridge = parser.add_argument_group("a robot behind a bridge (--robot bridge HOST:PORT)")
    bridge.add_argument("--pacing", choices=PACINGS, default="realtime",
                        help='"realtime" (default): one command per period on the wall clock, '
                             'for the physical robot; "lockstep": the next command as soon as '
                             "the bridge has simulated the last, only for hoap2-bridge "
                             "--emulated")
    bridge.add_argument("--no-confirm", action="store_true",
                        help="do not wait for the operator before each run after the first "
                             "(unattended, for an emulated bridge with --reset-on-connect)")
    out = parser.add_argument_group("output")
    out.add_argument("--no-plots", action="store_true")
    out.add_argument("--no-replay", action="store_true", help="skip the meshcat HTML")
    out.add_argument("--json", action="store_true", help="print the report as JSON")
    out.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def config_from_args(args: argparse.Namespace) -> LearningConfig:
    """The ``LearningConfig`` of the command line: ``LearningConfig``'s defaults, then the
    ``--method`` preset (``planner.methods.METHODS``), then ``MOCAP_LEARNING`` for a mocap
    file; every flag given overrides them."""
    from planner.config import LearningConfig
    from planner.methods import METHODS
    from planner.pipeline import MOCAP_LEARNING, is_mocap

    chosen = {**LearningConfig().to_dict(), **METHODS.get(args.method, {}),
              **(MOCAP_LEARNING if is_mocap(args.motion) else {})}
    given = {f.name: getattr(args, f.name) for f in fields(LearningConfig)
             if f.name not in NOT_FLAGS and getattr(args, f.name) is not None}
    if "balance" in given:
        given["balance"] = given["balance"] == "on"
    chosen.update(given)
    if args.min_clearance is not None:
        chosen["balance_options"] = {**chosen["balance_options"],
                                     "min_clearance": args.min_clearance}
    return LearningConfig.from_dict(chosen)


def main(argv: Sequence[str] | None = None) -> int:
    in_main_thread = threading.current_thread() is threading.main_thread()
    default = signal.signal(signal.SIGINT, _stop_at_start_up) if in_main_thread else None
    try:
        return _learn(argv, lambda: in_main_thread and signal.signal(signal.SIGINT, default))
    except KeyboardInterrupt as interrupt:  # its text: the emergency stop of a bridge robot
        print(f"hoap2-learn: interrupted{': ' if interrupt.args else ''}{interrupt}; the same "
              "command resumes from the last checkpoint", file=sys.stderr)
        return INTERRUPTED
    finally:
        if in_main_thread:
            signal.signal(signal.SIGINT, default)


def _stop_at_start_up(signum: int, frame: object) -> None:
    """Ctrl-C before the learning loop starts: nothing has been written, so stop at once, with
    one line. (Raised as KeyboardInterrupt it could surface inside an extension module's
    import as an ImportError, with a traceback.)"""
    os.write(2, b"hoap2-learn: interrupted during start-up; nothing was written\n")
    os._exit(INTERRUPTED)


def _learn(argv: Sequence[str] | None, end_start_up) -> int:
    """The command, after ``main``'s start-up handler; ``end_start_up()`` restores Ctrl-C's
    KeyboardInterrupt when the learning loop starts."""
    from hoap2_description.exceptions import Hoap2Error
    from hoap2_description.exitcodes import ExitCode
    from planner.exceptions import JobStopped
    from planner.pipeline import REFERENCE_GAIT, learn
    from planner.report import exit_status, format_report
    from planner.runner import BridgeOptions, bridge_spec_as_one

    args = _parser().parse_args(bridge_spec_as_one(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(level=logging.WARNING, format="hoap2-learn: %(message)s")
    try:
        config = config_from_args(args)
        result = learn(None if args.motion == REFERENCE_GAIT else args.motion, args.out,
                       config, dim=args.dims, method=args.embedding, plots=not args.no_plots,
                       replay=not args.no_replay, progress=not args.quiet,
                       restart=args.restart, on_start=end_start_up,
                       bridge=BridgeOptions(args.pacing, confirm=not args.no_confirm))
    except JobStopped as stopped:
        print(f"hoap2-learn: {stopped}", file=sys.stderr)
        return ExitCode.INTERRUPTED
    except (Hoap2Error, ValueError, OSError) as exc:
        print(f"hoap2-learn: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    if args.json:
        print(json.dumps(result.report, indent=1, default=str))
    else:
        print(format_report(result.report))
        for name, path in result.files.items():
            print(f"{name:<20}{path}")
    return exit_status(result.report)


if __name__ == "__main__":
    sys.exit(main())
