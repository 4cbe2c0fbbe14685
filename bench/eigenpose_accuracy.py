"""Accuracy accumulation on real clips against the thesis (Fig 3.4, Fig 6.2).

For each clip (JointTrajectory files, or the CMU walk and sidestep retargeted now), fit the
eigenpose model on the 20 walking joints and print: accuracy (explained variance of the normalised
data) and joint RMS error at 3 components, and the components needed for 98 % and 100 %; for the
whole clip and for its automatically extracted cycle. The thesis reports 88 % at 3 components for
a hand-coded HOAP-2 walk (100 % at 8) and 81.38 % for a human sidestep (> 98 % above 10, 100 % at
20). Usage: python bench/eigenpose_accuracy.py [clip.npz ...] [--plot accuracy.png]
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _eigenpose_clips import SIDESTEP, WALK_1, WALK_2, load_clips

from eigenpose.cycle import extract_cycle
from eigenpose.model import EigenposeModel
from hoap2_description.fileio import software_versions_line
from hoap2_description.joints import WALKING_JOINTS

THESIS = {"walk": "88 % (hand-coded HOAP-2 walk; 100 % at 8)",
          "side": "81.38 % (human sidestep; >98 % above 10, 100 % at 20)"}


def components_for(accuracy: np.ndarray, share: float) -> int:
    return int(np.argmax(accuracy >= share - 1e-12)) + 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clips", nargs="*", help="JointTrajectory .npz files")
    parser.add_argument("--plot", help="write the accumulation curves to this PNG")
    args = parser.parse_args()
    print(software_versions_line(), flush=True)
    clips = load_clips(args.clips, (WALK_1, SIDESTEP, WALK_2))
    print(f"{'clip':28s} {'part':>14s} {'frames':>6s} {'acc@3 %':>8s} {'RMS@3 deg':>9s} "
          f"{'l(98%)':>6s} {'l(100%)':>7s}  thesis at 3")
    curves = {}
    for name, trajectory in clips.items():
        cycle = extract_cycle(trajectory)
        parts = {"whole clip": trajectory,
                 f"cycle {cycle.start}:{cycle.stop}": cycle.to_trajectory()}
        for part, clip in parts.items():
            model = EigenposeModel.fit(clip, WALKING_JOINTS)
            accuracy = model.accuracy()
            rms = np.degrees(model.rms_error(clip))
            thesis = next((text for key, text in THESIS.items() if key in name), "")
            print(f"{name:28s} {part:>14s} {clip.n_frames:6d} {100 * accuracy[2]:8.2f} "
                  f"{rms[2]:9.2f} {components_for(accuracy, 0.98):6d} "
                  f"{components_for(accuracy, 1.0):7d}  {thesis}")
            if part == "whole clip":
                curves[name] = (model, clip)
    print("accuracy = Σ_{i≤l} λ_i / Σ λ_i of the normalised data; RMS over all frames and the 20 "
          "joints after the round trip through l = 3 components")
    if args.plot:
        from eigenpose.plots import plot_accuracy

        print("plot ->", plot_accuracy(curves, args.plot))


if __name__ == "__main__":
    main()
