"""``eigenpose`` command line: fit | cycle | embed | segment | plot, over JointTrajectory files.

Errors print one line, ``eigenpose: error: <file>: <problem>``, and exit with status 1;
argparse's own usage errors exit 2, Ctrl-C 130 (``hoap2_description.exitcodes.ExitCode``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from eigenpose.cycle import extract_cycle
from eigenpose.model import EigenposeModel
from eigenpose.segmentation import (
    MERGE_METRICS,
    SegmentationParameters,
    concatenate,
    segment,
)
from eigenpose.subspace import ActionSubspace
from hoap2_description.exceptions import Hoap2Error
from hoap2_description.exitcodes import ExitCode
from hoap2_description.joints import JOINT_NAMES, WALKING_JOINTS
from hoap2_description.trajectory import JointTrajectory


class CommandError(Exception):
    """A failure already phrased as '<file>: <problem>'."""


def _about(path, action):
    """Run ``action()``; turn the toolkit's and the OS's errors into a CommandError naming
    ``path``."""
    try:
        return action()
    except (Hoap2Error, OSError) as exc:
        text = str(exc) if not isinstance(exc, OSError) else (exc.strerror or str(exc))
        raise CommandError(text if text.startswith(str(path)) else f"{path}: {text}") from None


def _trajectory(path: str) -> JointTrajectory:
    return _about(path, lambda: JointTrajectory.load(path))


def _joints(spec: str | None, trajectory: JointTrajectory) -> tuple[str, ...]:
    if spec is None:
        walking = all(n in trajectory.joint_names for n in WALKING_JOINTS)
        return WALKING_JOINTS if walking else tuple(trajectory.joint_names)
    named = {"walking": WALKING_JOINTS, "all": JOINT_NAMES}
    return named.get(spec, tuple(n.strip() for n in spec.split(",") if n.strip()))


def _frames(spec: str | None) -> tuple[int, int] | None:
    if spec is None:
        return None
    try:
        start, stop = (int(v) for v in spec.split(":"))
    except ValueError:
        raise CommandError(f"--frames: '{spec}' is not START:STOP") from None
    return start, stop


def _model(args, trajectory: JointTrajectory) -> EigenposeModel:
    if getattr(args, "model", None):
        return _about(args.model, lambda: EigenposeModel.load(args.model))
    return _about(args.trajectory, lambda: EigenposeModel.fit(
        trajectory, _joints(args.joints, trajectory)))


def _print_accuracy(model: EigenposeModel, trajectory: JointTrajectory, rows: int) -> None:
    print("components  accuracy %  joint RMS error deg")
    for row in model.accuracy_table(trajectory)[:rows]:
        print(f"{row['components']:10d}  {row['accuracy_percent']:10.2f}  "
              f"{row['rms_error_deg']:19.3f}")


def _fit(args) -> None:
    trajectory = _trajectory(args.trajectory)
    model = _model(args, trajectory)
    model.metadata["source"] = str(args.trajectory)
    _about(args.output, lambda: model.save(args.output))
    print(f"model of {model.m} joints from {model.n_frames} frames -> {args.output}")
    _print_accuracy(model, trajectory, args.rows)


def _cycle(args, trajectory: JointTrajectory):
    return _about(args.trajectory, lambda: extract_cycle(
        trajectory, frame_range=_frames(args.frames), method=args.cycle_method))


def _print_cycle(cycle) -> None:
    print(f"cycle frames [{cycle.start}, {cycle.stop}) period {cycle.period:.3f} s "
          f"({cycle.method}; {len(cycle.bounds)} whole cycles in the clip)")


def _cycle_command(args) -> None:
    _print_cycle(_cycle(args, _trajectory(args.trajectory)))


def _embed(args) -> None:
    trajectory = _trajectory(args.trajectory)
    model = _model(args, trajectory)
    cycle = _cycle(args, trajectory)
    _print_cycle(cycle)
    subspace = _about(args.trajectory, lambda: ActionSubspace.from_joint_cycle(
        model, cycle.to_trajectory(), args.components, args.method))
    _about(args.output, lambda: subspace.save(args.output))
    print(f"{subspace.dim}-D action subspace ({subspace.method}, {len(subspace.coords)} points) "
          f"-> {args.output}")


SEGMENTATION_NUMBERS = ("n", "alpha", "initial_points", "mse_floor", "merge_distance",
                        "switch_frames", "rounds", "hidden", "max_iter", "seed")
"""``SegmentationParameters`` fields the ``segment`` command takes as --options."""


def _segment(args) -> None:
    trajectories = [_trajectory(p) for p in args.trajectories]
    names = _joints(args.joints, trajectories[0])
    clips = [_about(p, lambda t=t: t.select(names))
             for p, t in zip(args.trajectories, trajectories, strict=True)]
    joined = " + ".join(args.trajectories)
    data, joins = _about(joined, lambda: concatenate(clips))
    parameters = _about("options", lambda: SegmentationParameters(
        threshold=args.threshold, reduce=args.reduce, merge_metric=args.merge_metric,
        **{name: getattr(args, name) for name in SEGMENTATION_NUMBERS}))
    result = _about(joined, lambda: segment(data, parameters, progress=True))
    print(f"{len(data)} frames, joins at {joins}; threshold D = {result.threshold:.3g}")
    print("segment  start  stop  pattern")
    for k, s in enumerate(result.segments):
        print(f"{k:7d}  {s.start:5d}  {s.stop:4d}  {s.pattern:7d}")
    if args.output:
        _about(args.output, lambda: result.save(args.output))
    if args.plot:
        from eigenpose.plots import plot_segmentation

        _about(args.plot, lambda: plot_segmentation(result, args.plot, joins))


def _plot(args) -> None:
    from eigenpose import plots

    if args.figure == "accuracy":
        curves = {}
        for path in args.inputs:
            trajectory = _trajectory(path)
            names = _joints(args.joints, trajectory)
            curves[Path(path).stem] = (
                _about(path, lambda t=trajectory, n=names: EigenposeModel.fit(t, n)),
                trajectory)
        _about(args.output, lambda: plots.plot_accuracy(curves, args.output))
    elif args.figure == "loop":
        trajectory = _trajectory(args.inputs[0])
        args.trajectory, args.model = args.inputs[0], None
        model = _model(args, trajectory)
        cycle = _cycle(args, trajectory)
        _about(args.output, lambda: plots.plot_loop(model, trajectory, args.output,
                                                    cycle=(cycle.start, cycle.stop)))
    else:
        subspace = _about(args.inputs[0], lambda: ActionSubspace.load(args.inputs[0]))
        if args.figure == "embedding":
            _about(args.output, lambda: plots.plot_embedding(subspace, args.output))
        else:
            _about(args.output, lambda: plots.plot_scales(subspace, args.output,
                                                          tuple(args.scales)))
    print(f"{args.figure} plot -> {args.output}")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="eigenpose", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    joints_help = "'walking' (default when present), 'all', or comma-separated joint names"

    fit = commands.add_parser("fit", help="fit an eigenpose model; print accuracy accumulation")
    fit.add_argument("trajectory")
    fit.add_argument("-o", "--output", required=True, help="model file (.npz)")
    fit.add_argument("--joints", help=joints_help)
    fit.add_argument("--rows", type=int, default=25, help="accuracy rows to print")
    fit.set_defaults(run=_fit)

    def add_cycle_options(sub):
        sub.add_argument("--frames", help="manual cycle START:STOP (frames, stop exclusive)")
        sub.add_argument("--cycle-method", choices=("best", "average"), default="best")

    cycle = commands.add_parser("cycle", help="find one representative cycle")
    cycle.add_argument("trajectory")
    add_cycle_options(cycle)
    cycle.set_defaults(run=_cycle_command)

    embed = commands.add_parser("embed", help="build an action subspace from one cycle")
    embed.add_argument("trajectory")
    embed.add_argument("-o", "--output", required=True, help="subspace file (.npz)")
    embed.add_argument("--model", help="eigenpose model file (default: fit on the trajectory)")
    embed.add_argument("--joints", help=joints_help)
    embed.add_argument("-n", "--components", type=int, default=3)
    embed.add_argument("--method", choices=("rbf", "spline"),
                       help="g(φ): default rbf for 3 components, spline beyond (as the thesis)")
    add_cycle_options(embed)
    embed.set_defaults(run=_embed)

    seg = commands.add_parser("segment", help="CNLPCA segmentation of joined trajectories")
    seg.add_argument("trajectories", nargs="+")
    seg.add_argument("--joints", help=joints_help)
    defaults = SegmentationParameters()
    for name in SEGMENTATION_NUMBERS:
        value = getattr(defaults, name)
        seg.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    seg.add_argument("--threshold", type=float, help="D_ij merge threshold (default: derived)")
    seg.add_argument("--reduce", choices=("pca", "nlpca"), default=defaults.reduce)
    seg.add_argument("--merge-metric", choices=MERGE_METRICS, default=defaults.merge_metric,
                     help="Table 2.2's distance: points to the other network (default) or "
                          "curve to curve")
    seg.add_argument("-o", "--output", help="segmentation file (.npz)")
    seg.add_argument("--plot", help="PNG of the segmentation")
    seg.set_defaults(run=_segment)

    plot = commands.add_parser("plot", help="figures: accuracy | loop | embedding | scales")
    plot.add_argument("figure", choices=("accuracy", "loop", "embedding", "scales"))
    plot.add_argument("inputs", nargs="+",
                      help="trajectories (accuracy, loop) or a subspace file (embedding, scales)")
    plot.add_argument("-o", "--output", required=True, help="PNG file")
    plot.add_argument("--joints", help=joints_help)
    plot.add_argument("--scales", type=float, nargs="+", default=[0.3, 0.5, 1.0, 2.0])
    add_cycle_options(plot)
    plot.set_defaults(run=_plot)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        args.run(args)
    except (CommandError, Hoap2Error) as exc:
        print(f"eigenpose: error: {exc}", file=sys.stderr)
        return ExitCode.ERROR
    except KeyboardInterrupt:
        print("eigenpose: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED
    return ExitCode.SUCCESS


if __name__ == "__main__":
    sys.exit(main())
