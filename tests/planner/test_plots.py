"""The learning figures are written as PNG files from a real (short) run."""

from __future__ import annotations

import pytest

from planner.config import LearningConfig
from planner.learning import LearningLoop
from planner.pipeline import prepare_motion
from planner.plots import (
    baseline_runs,
    gyro_comparison_figure,
    plot_gyro_comparison,
    plot_plans_in_eigenpose_space,
)

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def learned_loop(sway_motion, tmp_path_factory):
    """A finished short job, its baselines included."""
    setup = prepare_motion(sway_motion(0.5))
    config = LearningConfig(cycles_per_episode=1, hold_duration=0.1, transition_duration=0.2,
                            settle=0.1, episodes_per_scale=1, scale_ladder=(), start_scale=1.0)
    loop = LearningLoop(setup.subspace, setup.initial_coords, tmp_path_factory.mktemp("run"),
                        config)
    loop.run(progress=False)
    return loop


def test_gyro_and_eigenpose_figures(learned_loop, tmp_path):
    loop, report = learned_loop, learned_loop.report()
    first, last = (loop.store.log(i) for i in (0, 1))
    logs = [loop.store.log(k) for k in baseline_runs(report)]
    gyro = plot_gyro_comparison(first, last, report, tmp_path / "gyro.png", logs)
    plans = plot_plans_in_eigenpose_space(loop.store, report, tmp_path / "plans.png")
    for path in (gyro, plans):
        assert path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000


def test_the_gyro_figure_has_a_legend_entry_for_every_run_drawn(learned_loop):
    import matplotlib.pyplot as plt

    loop, report = learned_loop, learned_loop.report()
    drawn = baseline_runs(report)
    section = report["baselines"]
    assert drawn[0] == section["unoptimised"] and set(drawn) == {
        section[role] for role in ("unoptimised", "learned_duration", "best_even")}
    figure = gyro_comparison_figure(loop.store.log(0), loop.store.log(1), report,
                                    [loop.store.log(k) for k in drawn])
    for ax in figure.axes:
        labels = [text.get_text() for text in ax.get_legend().get_texts()]
        assert len(labels) == len(ax.get_lines()) == 2 + len(drawn)
        assert labels[0].startswith("initial") and labels[1].startswith("learned, run 1")
        for label, k in zip(labels[2:], drawn, strict=True):
            assert label.startswith("baseline ") and f"run {k} (" in label
        assert any("unoptimised" in label for label in labels[2:])
        assert any("best even re-timing" in label for label in labels[2:])
    plt.close(figure)
