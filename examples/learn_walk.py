"""Teach the simulated HOAP-2 a walk with the planner's Python API — a script to adapt.

    python examples/learn_walk.py                      # the reference gait
    python examples/learn_walk.py walk.bvh out-dir     # your mocap file (or a .npz trajectory)

What to change for your own motion is marked "ADAPT". Running it again with the same output
directory resumes from the last checkpoint.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only contend

import sys

from planner.config import LearningConfig
from planner.pipeline import learn_setup, load_motion, prepare_motion
from planner.report import format_report, learned


def main(source: str | None = None, out_dir: str = "learn-walk-out") -> int:
    # 1. The motion: None = the reference gait; a .npz JointTrajectory; or a mocap file,
    #    which is retargeted to HOAP-2 first (retarget.retarget_file).
    trajectory, description = load_motion(source or None)

    # 2. Steps 1–2 of the thesis's §4.2: one cycle, its eigenposes, the action subspace.
    #    ADAPT: dim (3 for the thesis's walks, up to 20 as in its sidestep, Ch. 6) and the
    #    embedding ("rbf" or "spline"; default rbf for 3-D, spline above).
    setup = prepare_motion(trajectory, dim=3, description=description)
    print(f"cycle of {setup.source['cycle_period']:.2f} s, {setup.source['dim']}-D eigenposes "
          f"recover {100 * setup.source['accuracy']:.1f} % of it")

    # 3. The learning settings. ADAPT: the optimisation (mode "phase" = 1-D motion phase,
    #    "full" = φ and every offset), the predictor ("rbf" or "narx") and how it sees (φ, r)
    #    (predictor_inputs "points", or "polar" as the thesis), the scale schedule
    #    (the thesis's mocap walk: ladder 0.3/0.5/0.7/0.8, 5/5/5/10 episodes, target 0.8), and
    #    balance (every run through planner.balance.BalanceFilter; False runs the eigenposes
    #    as they are, as the thesis did).
    config = LearningConfig(mode="full", predictor="rbf", episodes_per_scale=3,
                            target_scale=1.0, scale_ladder=(0.3, 0.5, 0.7, 0.8, 1.0),
                            cycles_per_episode=8, balance=True, seed=0)

    # 4. Learn. ``learn_setup`` also writes the plan, report, plots and a meshcat replay;
    #    for the loop alone use LearningLoop(setup.subspace, setup.initial_coords, out_dir,
    #    config).run() — and pass robot_factory= to learn on another hw.Robot.
    result = learn_setup(setup, out_dir, config)
    print(format_report(result.report))
    for name, path in result.files.items():
        print(f"{name:<20}{path}")

    # 5. Use the result: the learned cycle as joint targets, or the loop's state.
    if result.plan is not None:
        cycle = result.plan.to_joint_trajectory()
        print(f"learned cycle: {cycle.n_frames} commands of {1 / cycle.rate:.3f} s")
    final = learned(result.report)
    return 0 if final is not None and not final["fell"] else 2


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
