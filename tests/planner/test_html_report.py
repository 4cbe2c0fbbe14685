"""report.html from a real (short) job, opened in a real headless Chromium (selenium): the runs'
table, the baselines, a legend entry for every run drawn, the embedded replay, nothing fetched."""

from __future__ import annotations

import json
import re
import shutil
import time
from pathlib import Path

import pytest

from planner.checkpoint import CheckpointStore
from planner.exceptions import LearningError
from planner.html_report import PAGE_NAME, report_page, write_report_page
from planner.plots import EIGENPOSE_PANEL, GYRO_PANELS, figure_svg, gyro_figure_of
from planner.report import BASELINE_NAMES, BASELINES, COLUMNS

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
needs_chromium = pytest.mark.skipif(not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()),
                                    reason="chromium or chromedriver is not installed")

PANELS_JS = """
const panels = {};
for (const element of document.querySelectorAll('g[id]')) {
  const match = element.id.match(/^(.*)-(run|line)-(\\d+)$/);
  if (match) {
    panels[match[1]] ??= {drawn: [], legend: []};
    panels[match[1]].drawn.push(match[2] === 'run' ? Number(match[3]) : null);
  }
}
for (const panel in panels) {
  const legend = document.getElementById(panel + '-legend');
  panels[panel].legend = legend ? [...legend.querySelectorAll('text')].map(t => t.textContent)
                                : [];
}
return panels;
"""
"""Per plot panel of the page (``planner.plots``' SVG ids): the runs drawn (``null`` for a line
that is no run) and the texts of its legend."""


def legend_gaps(panels: dict[str, dict]) -> dict[str, str]:
    """The panels of ``PANELS_JS``'s answer where a line drawn has no legend entry naming its
    run ("run K"), or the legend names a run not drawn: panel → what is wrong."""
    gaps = {}
    for panel, found in panels.items():
        named = sorted(int(m[1]) for text in found["legend"]
                       if (m := re.search(r"\brun (\d+)\b", text)))
        drawn = found["drawn"]
        if None in drawn:
            gaps[panel] = f"{drawn.count(None)} line(s) drawn that are no run"
        elif sorted(drawn) != named:
            gaps[panel] = f"runs drawn {sorted(drawn)}, legend entries for runs {named}"
    return gaps


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu",
                     "--disable-background-networking", "--window-size=1280,1024"):
        options.add_argument(argument)
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def page(short_job, tmp_path_factory):
    """The job's page, opened from a copy of its folder (moved: nothing may point back)."""
    moved = tmp_path_factory.mktemp("moved") / "job"
    shutil.copytree(short_job.out_dir, moved)
    return moved / PAGE_NAME


def _wait_for(driver, script: str, timeout: float = 30.0):
    deadline = time.monotonic() + timeout
    while not (answer := driver.execute_script(script)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return answer


def test_every_job_writes_its_page_and_lists_it(short_job):
    assert short_job.files["report_html"] == short_job.out_dir / PAGE_NAME
    report = json.loads((short_job.out_dir / "report.json").read_text())
    assert report["files"]["report_html"] == str(short_job.out_dir / PAGE_NAME)
    text = (short_job.out_dir / PAGE_NAME).read_text()
    assert text.startswith("<!DOCTYPE html>") and text.count("<svg") == 2


@needs_chromium
def test_the_page_in_chromium_has_the_table_the_baselines_the_legends_and_the_replay(
        short_job, page, browser):
    from selenium.webdriver.common.by import By

    report = short_job.report
    browser.get(page.as_uri())
    header = [th.text for th in browser.find_elements(By.CSS_SELECTOR, "#runs thead th")]
    assert header == ["role", *COLUMNS]
    rows = browser.find_elements(By.CSS_SELECTOR, "#runs tbody tr")
    assert [int(r.get_attribute("data-run")) for r in rows] == list(range(len(report["runs"])))
    learned = [r for r in rows if r.get_attribute("data-role") == "learned"]
    assert [int(r.get_attribute("data-run")) for r in learned] == [report["learned_run"]]
    assert learned[0].find_elements(By.TAG_NAME, "td")[0].text == "learned"
    baseline_rows = {int(r.get_attribute("data-run")) for r in rows
                     if r.get_attribute("data-role") == "baseline"}
    assert baseline_rows == set(report["baselines"]["runs"])
    peak = learned[0].find_elements(By.TAG_NAME, "td")[1 + COLUMNS.index("peak v/lim")].text
    assert re.fullmatch(r"\d\.\d\d \d\.\d\d / 5\.0 rad/s, \w+", peak), peak

    section = browser.find_element(By.ID, "baselines")
    named = section.find_elements(By.CSS_SELECTOR, "#baseline-table tbody tr")
    assert [r.get_attribute("data-baseline") for r in named] == list(BASELINES)
    assert [r.find_element(By.TAG_NAME, "td").text for r in named] == [
        BASELINE_NAMES[role] for role in BASELINES]
    assert section.find_element(By.ID, "verdict").text.startswith(
        f"baselines at scale 1.00: learned run {report['learned_run']}")
    assert browser.find_element(By.ID, "outcome").get_attribute("data-outcome") in (
        "success", "fell", "did not step")

    panels = browser.execute_script(PANELS_JS)
    assert set(panels) == {*GYRO_PANELS, EIGENPOSE_PANEL}
    assert legend_gaps(panels) == {}
    baselines = report["baselines"]
    gyro_runs = {0, report["learned_run"], *(baselines[role] for role in BASELINES)}
    assert all(set(panels[panel]["drawn"]) == gyro_runs for panel in GYRO_PANELS)
    assert set(panels[EIGENPOSE_PANEL]["drawn"]) == {0, report["learned_run"],
                                                     baselines["unoptimised"]}

    # offline: no resource fetched, in the page or in the replay
    assert browser.execute_script("return performance.getEntriesByType('resource').length") == 0
    browser.switch_to.frame(browser.find_element(By.ID, "replay-frame"))
    try:
        robot_parts = _wait_for(browser, """
            const canvas = document.querySelector('canvas');
            if (typeof viewer === 'undefined' || !canvas || canvas.width === 0) return 0;
            return Object.keys(viewer.scene_tree.find(['meshcat', 'robot']).children).length;""")
        assert robot_parts > 10  # the robot's links are in the replay's scene
        assert browser.execute_script(
            "return performance.getEntriesByType('resource').length") == 0
    finally:
        browser.switch_to.default_content()


@needs_chromium
def test_a_run_drawn_without_a_legend_entry_is_caught(short_job, browser, tmp_path):
    figure = gyro_figure_of(CheckpointStore(short_job.out_dir), short_job.report)
    x, y, z = figure.axes
    x.plot([0.0, 1.0], [0.0, -0.05])                    # a line that names no run
    y.get_legend().texts[0].set_text("initial")         # run 0 drawn, its entry names no run
    z.plot([0.0, 1.0], [0.0, 0.05], gid="gyro-z-run-99")  # a run drawn without an entry
    broken = tmp_path / "broken.html"
    broken.write_text(f"<!DOCTYPE html><html><body>{figure_svg(figure)}</body></html>")
    browser.get(broken.as_uri())
    gaps = legend_gaps(browser.execute_script(PANELS_JS))
    assert set(gaps) == {"gyro-x", "gyro-y", "gyro-z"}
    assert gaps["gyro-x"] == "1 line(s) drawn that are no run"
    runs = sorted({0, short_job.report["learned_run"],
                   *(short_job.report["baselines"][role] for role in BASELINES)})
    assert gaps["gyro-y"] == f"runs drawn {runs}, legend entries for runs {runs[1:]}"
    assert gaps["gyro-z"] == f"runs drawn {[*runs, 99]}, legend entries for runs {runs}"


def test_the_page_is_rebuilt_from_the_folder_alone_and_the_same(short_job, page):
    before = page.read_bytes()
    page.unlink()
    assert write_report_page(page.parent) == page
    assert page.read_bytes() == before  # from report.json, as hoap2-sweep and hoap2-play call it


def test_without_plots_or_replay_the_page_has_neither(short_job):
    report = {**short_job.report, "files": {}}
    text = report_page(report, short_job.out_dir)
    assert "<svg" not in text and "<iframe" not in text and 'id="runs"' in text


def test_a_folder_without_a_report_is_refused_and_nothing_is_written(tmp_path):
    with pytest.raises(LearningError, match=r"report\.json: no such file"):
        write_report_page(tmp_path)
    (tmp_path / "report.json").write_text(json.dumps({"config": {}, "source": {}}))
    with pytest.raises(LearningError, match=r"report\.json: field 'runs' is missing"):
        write_report_page(tmp_path)
    (tmp_path / "report.json").write_text("{")
    with pytest.raises(LearningError, match="not a readable JSON report"):
        write_report_page(tmp_path)
    assert not (tmp_path / PAGE_NAME).exists()


def test_a_resumed_job_writes_its_page_again(short_job, sway_motion, tmp_path):
    from planner.config import LearningConfig
    from planner.pipeline import learn_setup, prepare_motion

    shutil.copytree(short_job.out_dir, tmp_path, dirs_exist_ok=True)
    (tmp_path / PAGE_NAME).unlink()
    learn_setup(prepare_motion(sway_motion(0.5)), tmp_path,
                LearningConfig.from_dict(short_job.report["config"]), plots=False,
                replay=False, progress=False)
    text = (tmp_path / PAGE_NAME).read_text()
    assert "over 2 invocation(s)" in text and 'data-role="learned"' in text


def test_the_page_of_an_unfinished_job_says_so(short_job):
    report = {**short_job.report, "runs": short_job.report["runs"][:1], "learned_run": None,
              "baselines": None, "finished": False, "files": {}}
    text = report_page(report, short_job.out_dir)
    assert 'data-outcome="unfinished"' in text and "none yet" in text
    assert "No baselines" in text and text.count("<tr data-run=") == 1


def test_figures_drawn_with_the_pngs_are_used_instead_of_drawn_again(short_job):
    figures = {"gyro": '<svg id="given-gyro"></svg>', "eigenposes": '<svg id="given-plans"></svg>'}
    text = report_page(short_job.report, short_job.out_dir, figures)
    assert 'id="given-gyro"' in text and 'id="given-plans"' in text and text.count("<svg") == 2
