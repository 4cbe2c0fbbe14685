"""The learning figures are written as PNG files from a real (short) run."""

from __future__ import annotations

from planner.config import LearningConfig
from planner.learning import LearningLoop
from planner.pipeline import prepare_motion
from planner.plots import plot_gyro_comparison, plot_plans_in_eigenpose_space

PNG = b"\x89PNG\r\n\x1a\n"


def test_gyro_and_eigenpose_figures(sway_motion, tmp_path):
    setup = prepare_motion(sway_motion(0.5))
    config = LearningConfig(cycles_per_episode=1, hold_duration=0.1, transition_duration=0.2,
                            settle=0.1, episodes_per_scale=1, scale_ladder=(), start_scale=1.0)
    loop = LearningLoop(setup.subspace, setup.initial_coords, tmp_path / "run", config)
    loop.run(progress=False)
    report = loop.report()
    first, last = (loop.store.log(i) for i in (0, 1))
    gyro = plot_gyro_comparison(first, last, report, tmp_path / "gyro.png")
    plans = plot_plans_in_eigenpose_space(loop.store, report, tmp_path / "plans.png")
    for path in (gyro, plans):
        assert path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000
