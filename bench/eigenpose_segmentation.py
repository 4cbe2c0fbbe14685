"""CNLPCA segmentation (thesis Table 2.1, 2.2) of a walk, a sidestep and a walk joined end to end.

Clips: JointTrajectory files in order (walk, sidestep, walk), or the CMU clips 07_01 (walk),
06_09 (sidestep) and 07_02 (walk) retargeted now. The 20 walking joints are joined with no
blending, segmented, and the result checked: one boundary within ``--tolerance`` frames of each
join, and the two walk segments assigned to one pattern. The parameters default to the ones that
work on these short, irregular human clips (each holds only 2–3 cycles): a new network starts
from about one walking cycle (60 frames), 5 hidden nodes instead of the thesis's 3 (its 3-3-2-3-3
network cannot follow the irregular loop; the thesis says as much in §2.4). The unit tests use the
package defaults on synthetic 20-D loops. The outcome is sensitive to these parameters: ``--sweep``
runs a small grid around them and counts how many settings pass. Usage:
  python bench/eigenpose_segmentation.py [walk.npz sidestep.npz walk.npz] [--plot seg.png] [--sweep]
"""

import argparse
import dataclasses
import itertools
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _eigenpose_clips import SIDESTEP, WALK_1, WALK_2, load_clips

from eigenpose.segmentation import SegmentationParameters, concatenate, segment
from hoap2_description.joints import WALKING_JOINTS

DEMO = SegmentationParameters(n=10, alpha=0.5, initial_points=60, mse_floor=0.02,
                              merge_distance=0.3, hidden=5, max_iter=150)
SWEEP = {"initial_points": (40, 60), "hidden": (3, 4, 5), "mse_floor": (0.02, 0.04),
         "alpha": (0.2, 0.5)}


def check(result, joins: list[int], tolerance: int) -> tuple[bool, bool, list[int]]:
    """(a boundary within ``tolerance`` of each join and no other, walks merged and the sidestep
    apart, boundary errors in frames)."""
    errors = [min((abs(b - j) for b in result.boundaries), default=10**9) for j in joins]
    found = len(result.boundaries) == len(joins) and max(errors) <= tolerance
    first = next(s.pattern for s in result.segments if s.start < joins[0])
    last = next(s.pattern for s in reversed(result.segments) if s.stop > joins[1])
    middle = {s.pattern for s in result.segments if joins[0] <= s.start < joins[1]}
    return found, first == last and first not in middle, errors


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clips", nargs="*", help="walk, sidestep, walk JointTrajectory .npz files")
    parser.add_argument("--tolerance", type=int, default=10, help="frames")
    parser.add_argument("--plot", help="PNG of the segmentation")
    parser.add_argument("--sweep", action="store_true",
                        help="also run the parameter grid SWEEP and count the settings that pass")
    for name in ("n", "alpha", "initial_points", "mse_floor", "merge_distance", "hidden",
                 "max_iter", "seed"):
        value = getattr(DEMO, name)
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    parser.add_argument("--reduce", choices=("pca", "nlpca"), default=DEMO.reduce)
    args = parser.parse_args()
    clips = load_clips(args.clips, (WALK_1, SIDESTEP, WALK_2))
    if len(clips) != 3:
        parser.error("give three clips: walk, sidestep, walk")
    names = list(clips)
    data, joins = concatenate([c.select(WALKING_JOINTS) for c in clips.values()])
    rate = next(iter(clips.values())).rate
    parameters = SegmentationParameters(
        n=args.n, alpha=args.alpha, initial_points=args.initial_points, mse_floor=args.mse_floor,
        merge_distance=args.merge_distance, hidden=args.hidden, max_iter=args.max_iter,
        seed=args.seed, reduce=args.reduce)
    start = time.perf_counter()
    result = segment(data, parameters, progress=True)
    seconds = time.perf_counter() - start

    print(f"clips: {', '.join(names)}; {len(data)} frames at {rate:g} Hz; joins at {joins}")
    print(f"parameters: {parameters}")
    print(f"segmentation took {seconds:.1f} s; threshold D = {result.threshold:.3g}")
    print("segment  start  stop  pattern")
    for k, s in enumerate(result.segments):
        print(f"{k:7d}  {s.start:5d}  {s.stop:4d}  {s.pattern:7d}")
    found, merged, errors = check(result, joins, args.tolerance)
    print(f"boundary errors {errors} frames ({[round(e / rate, 3) for e in errors]} s), "
          f"tolerance {args.tolerance}: {'PASS' if found else 'FAIL'}")
    print(f"walks merged as one pattern, sidestep apart: {'PASS' if merged else 'FAIL'}")
    if args.plot:
        from eigenpose.plots import plot_segmentation

        print("plot ->", plot_segmentation(result, args.plot, joins))
    if args.sweep:
        passed = 0
        grid = list(itertools.product(*SWEEP.values()))
        for values in grid:
            setting = dataclasses.replace(parameters, **dict(zip(SWEEP, values, strict=True)))
            ok = check(segment(data, setting), joins, args.tolerance)
            passed += ok[0] and ok[1]
            print(f"sweep {dict(zip(SWEEP, values, strict=True))}: boundaries "
                  f"{'ok' if ok[0] else 'no'}, merge {'ok' if ok[1] else 'no'}, errors {ok[2]}")
        print(f"sweep: {passed} of {len(grid)} settings pass both checks")
    return 0 if found and merged else 1


if __name__ == "__main__":
    sys.exit(main())
