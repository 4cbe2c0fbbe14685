"""CNLPCA segmentation (thesis Table 2.1, 2.2 + reallocation) of a walk, a sidestep and a walk
joined end to end, with the package's default parameters.

Clips: JointTrajectory files in order (walk, sidestep, walk), or the CMU clips 07_01 (walk),
06_09 (sidestep) and 07_02 (walk) retargeted now. The 20 walking joints are joined with no
blending, segmented, and the result checked: one boundary within ``--tolerance`` frames of each
join and no other, and the two walk segments assigned to one pattern, the sidestep to another.
The same is checked on the clips in the other order (second walk first) and on the unit tests'
synthetic sequence (20-D loops A, B, A). ``--sweep`` changes one parameter at a time around the
defaults (``SWEEP``) and counts how many settings pass all three sequences. Usage:
  python bench/eigenpose_segmentation.py [walk.npz sidestep.npz walk.npz] [--plot seg.png] [--sweep]
"""

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "eigenpose"))
from _eigenpose_clips import SIDESTEP, WALK_1, WALK_2, load_clips
from test_segmentation import synthetic_sequence

from eigenpose.segmentation import MERGE_METRICS, SegmentationParameters, concatenate, segment
from hoap2_description.fileio import software_versions_line
from hoap2_description.joints import WALKING_JOINTS

SWEEP = {"n": (5, 20), "alpha": (0.1, 0.3), "initial_points": (30, 60),
         "mse_floor": (0.0025, 0.01), "merge_distance": (0.35, 0.7), "switch_frames": (15.0, 60.0),
         "hidden": (4, 6), "max_iter": (300,), "seed": (1, 2)}


def check(result, joins: list[int], tolerance: int) -> tuple[bool, bool, list[int]]:
    """(a boundary within ``tolerance`` of each join and no other, walks merged and the sidestep
    apart, boundary errors in frames)."""
    errors = [min((abs(b - j) for b in result.boundaries), default=10**9) for j in joins]
    found = len(result.boundaries) == len(joins) and max(errors) <= tolerance
    first = next(s.pattern for s in result.segments if s.start < joins[0])
    last = next(s.pattern for s in reversed(result.segments) if s.stop > joins[1])
    middle = {s.pattern for s in result.segments if joins[0] <= s.start < joins[1]}
    return found, first == last and first not in middle, errors


def report(name: str, result, joins: list[int], rate: float, tolerance: int) -> bool:
    found, merged, errors = check(result, joins, tolerance)
    print(f"{name}: {len(result.features)} frames, joins at {joins}, "
          f"threshold D = {result.threshold:.3g}")
    print(f"  Table 2.1 segments: {[(s.start, s.stop) for s in result.raw_segments]}")
    print("  segment  start  stop  pattern")
    for k, s in enumerate(result.segments):
        print(f"  {k:7d}  {s.start:5d}  {s.stop:4d}  {s.pattern:7d}")
    print(f"  boundary errors {errors} frames ({[round(e / rate, 3) for e in errors]} s), "
          f"tolerance {tolerance}: {'PASS' if found else 'FAIL'}")
    print(f"  walks merged as one pattern, sidestep apart: {'PASS' if merged else 'FAIL'}")
    return found and merged


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clips", nargs="*", help="walk, sidestep, walk JointTrajectory .npz files")
    parser.add_argument("--tolerance", type=int, default=10, help="frames")
    parser.add_argument("--plot", help="PNG of the segmentation")
    parser.add_argument("--sweep", action="store_true",
                        help="also change each parameter in SWEEP and count the settings that pass")
    defaults = SegmentationParameters()
    for name in ("n", "alpha", "initial_points", "mse_floor", "merge_distance", "switch_frames",
                 "rounds", "hidden", "max_iter", "seed"):
        value = getattr(defaults, name)
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    parser.add_argument("--merge-metric", choices=MERGE_METRICS, default=defaults.merge_metric)
    parser.add_argument("--reduce", choices=("pca", "nlpca"), default=defaults.reduce)
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    clips = load_clips(args.clips, (WALK_1, SIDESTEP, WALK_2))
    if len(clips) != 3:
        parser.error("give three clips: walk, sidestep, walk")
    names = list(clips)
    walk_1, side, walk_2 = (c.select(WALKING_JOINTS) for c in clips.values())
    rate = next(iter(clips.values())).rate
    sequences = {f"{names[0]} + {names[1]} + {names[2]}": concatenate([walk_1, side, walk_2]),
                 f"{names[2]} + {names[1]} + {names[0]}": concatenate([walk_2, side, walk_1]),
                 "synthetic A + B + A": synthetic_sequence()}
    parameters = SegmentationParameters(**{
        name: getattr(args, name) for name in ("n", "alpha", "initial_points", "mse_floor",
                                               "merge_distance", "switch_frames", "rounds",
                                               "hidden", "max_iter", "seed", "merge_metric",
                                               "reduce")})
    print(f"parameters: {parameters}")
    passed = []
    for name, (data, joins) in sequences.items():
        start = time.perf_counter()
        result = segment(data, parameters)
        print(f"[{time.perf_counter() - start:.1f} s] ", end="")
        passed.append(report(name, result, joins, rate, args.tolerance))
        if args.plot and len(passed) == 1:
            from eigenpose.plots import plot_segmentation

            print("  plot ->", plot_segmentation(result, args.plot, joins))
    print(f"default parameters pass {sum(passed)} of {len(passed)} sequences")
    if args.sweep:
        settings = [(name, value) for name, values in SWEEP.items() for value in values]
        count = 0
        for name, value in settings:
            setting = dataclasses.replace(parameters, **{name: value})
            marks = []
            for data, joins in sequences.values():
                found, merged, errors = check(segment(data, setting), joins, args.tolerance)
                marks.append(f"{'PASS' if found and merged else 'fail'} {errors}")
            count += all(m.startswith("PASS") for m in marks)
            print(f"sweep {name}={value}: " + "; ".join(marks), flush=True)
        print(f"sweep: {count} of {len(settings)} one-parameter changes pass all "
              f"{len(sequences)} sequences")
    return 0 if all(passed) else 1


if __name__ == "__main__":
    sys.exit(main())
