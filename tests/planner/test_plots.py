"""The learning figures, as PNG files and as inline SVG, from a real (short) job."""

from __future__ import annotations

import re

import pytest

from planner.checkpoint import CheckpointStore
from planner.plots import (
    EIGENPOSE_PANEL,
    GYRO_PANELS,
    baseline_runs,
    eigenpose_figure,
    figure_svg,
    gyro_figure_of,
    save_figure,
    shown_runs,
)

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def job(short_job):
    return CheckpointStore(short_job.out_dir), short_job.report


def test_each_figure_is_saved_as_a_png_and_an_inline_svg_of_the_same_drawing(job, tmp_path):
    store, report = job
    for figure, name in ((gyro_figure_of(store, report), "gyro"),
                         (eigenpose_figure(store, report), "plans")):
        lines = len(figure.axes[0].get_lines())
        path, svg = save_figure(figure, tmp_path / f"{name}.png")
        assert path == tmp_path / f"{name}.png"
        assert path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000
        assert svg.startswith("<svg") and svg.count("-run-") >= lines
    assert not list(tmp_path.glob(".*"))  # no temporary file left beside them


def _legend_labels(ax) -> list[str]:
    return [text.get_text() for text in ax.get_legend().get_texts()]


def test_the_gyro_figure_has_a_legend_entry_for_every_run_drawn(job):
    store, report = job
    drawn = baseline_runs(report)
    section = report["baselines"]
    assert drawn[0] == section["unoptimised"] and set(drawn) == {
        section[role] for role in ("unoptimised", "learned_duration", "best_even")}
    assert shown_runs(report) == (0, report["learned_run"])
    figure = gyro_figure_of(store, report)
    assert [ax.get_gid() for ax in figure.axes] == list(GYRO_PANELS)
    for ax in figure.axes:
        labels = _legend_labels(ax)
        assert len(labels) == len(ax.get_lines()) == 2 + len(drawn)
        assert labels[0].startswith("initial, run 0") and labels[1].startswith("learned, run 1")
        for label, k in zip(labels[2:], drawn, strict=True):
            assert label.startswith("baseline ") and f"run {k} (" in label
        assert any("unoptimised" in label for label in labels[2:])
        assert any("best even re-timing" in label for label in labels[2:])
    figure_svg(figure)  # closes it


def test_the_eigenpose_figure_has_a_legend_entry_for_every_run_drawn(job):
    store, report = job
    figure = eigenpose_figure(store, report)
    (ax,) = figure.axes
    labels = _legend_labels(ax)
    drawn = [line.get_gid() for line in ax.get_lines()]
    # the episode, the final (learned) run and the unoptimised baseline, each named
    assert drawn == [f"{EIGENPOSE_PANEL}-run-{k}" for k in (0, 1, report["baselines"][
        "unoptimised"])]
    assert [int(re.search(r"\brun (\d+)", label)[1]) for label in labels] == [
        int(gid.rsplit("-", 1)[1]) for gid in drawn]
    assert labels[0].startswith("initial, episode") and labels[1].startswith("learned, final")
    assert labels[2].startswith("baseline unoptimised")
    figure_svg(figure)


def test_the_svg_has_the_legend_as_text_and_an_id_for_every_line(job):
    store, report = job
    figure = gyro_figure_of(store, report)
    other = len(figure.axes[0].lines)
    figure.axes[0].plot([0, 1], [0, 0])  # a line drawn outside the run helper
    svg = figure_svg(figure)
    assert svg.startswith("<svg") and "<?xml" not in svg
    assert '<g id="gyro-x-legend">' in svg and ">initial, run 0 (scale 1.00), RMS" in svg
    for k in (0, 1, *baseline_runs(report)):
        assert all(f'<g id="{panel}-run-{k}">' in svg for panel in GYRO_PANELS)
    assert f'<g id="gyro-x-line-{other}">' in svg  # tagged, so that a page check can see it
