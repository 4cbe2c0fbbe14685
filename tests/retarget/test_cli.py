"""The ``retarget`` command: real files in, archives out; bad files give one line and rc != 0."""

from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

from hoap2_description import JointTrajectory
from retarget.cli import main

TRC = "opensim_walking2_markers.trc"


def _bad_inputs(mocap, folder):
    """name -> (path, what the error line must say)."""
    truncated = folder / "truncated.c3d"
    truncated.write_bytes((mocap / "vicon_pig_fullbody_walk.c3d").read_bytes()[:20000])
    text = folder / "text.c3d"
    text.write_text("hello, not a C3D file\n")
    channel = folder / "channel.bvh"
    channel.write_text((mocap / "cmu_07_01_walk_iclone.bvh").read_text()
                       .replace("Xrotation", "Wrotation", 1))
    lines = (mocap / TRC).read_text().split("\n")
    header = lines[3].split("\t")
    renamed = folder / "renamed.trc"
    names = [f"M{i}" if name.strip() else name for i, name in enumerate(header[2:])]
    renamed.write_text("\n".join([*lines[:3], "\t".join([*header[:2], *names]), *lines[4:]]))
    blank = ["\t".join([*row.split("\t")[:2], *[""] * (len(row.split("\t")) - 2)])
             for row in lines[6:]]
    gaps = folder / "gaps.trc"
    gaps.write_text("\n".join([*lines[:6], *blank]))
    return {"truncated": (truncated, "truncated"), "not a c3d": (text, "not a C3D"),
            "bvh channel": (channel, "Wrotation"), "no preset markers": (renamed, "preset"),
            "all gaps": (gaps, "gap")}


def test_file_to_archive_and_csv(mocap, tmp_path, capsys):
    out = tmp_path / "walk.npz"
    assert main([str(mocap / TRC), "-o", str(out), "--csv"]) == 0
    trajectory = JointTrajectory.load(out)
    assert trajectory.q.shape[1] == 25 and trajectory.metadata["quality"]
    header = out.with_suffix(".csv").read_text().split("\n")[0].split(",")
    assert header[0] == "time" and len(header) == 26
    printed = capsys.readouterr().out
    assert "lower body" in printed and "stance-foot sliding" in printed


@pytest.mark.parametrize("case", ["truncated", "not a c3d", "bvh channel",
                                  "no preset markers", "all gaps"])
def test_bad_input_is_one_line_nonzero_and_leaves_nothing(mocap, tmp_path, capsys, case):
    path, says = _bad_inputs(mocap, tmp_path)[case]
    out = tmp_path / "out" / "result.npz"
    assert main([str(path), "-o", str(out)]) != 0
    error = capsys.readouterr().err.strip().split("\n")
    assert len(error) == 1 and str(path) in error[0] and says in error[0], error
    assert not out.parent.exists() or not any(out.parent.iterdir())


@pytest.mark.parametrize("units", ["m", "furlong"])
def test_wrong_units_are_an_error(mocap, tmp_path, capsys, units):
    out = tmp_path / "result.npz"
    assert main([str(mocap / TRC), "--units", units, "-o", str(out)]) != 0
    error = capsys.readouterr().err.strip()
    assert "\n" not in error and TRC in error and "units" in error
    assert not out.exists()


def test_a_markerset_the_clip_lacks_is_an_error(mocap, tmp_path, capsys):
    assert main([str(mocap / TRC), "--markerset", "cmu_bvh", "-o",
                 str(tmp_path / "x.npz")]) != 0
    assert "cmu_bvh" in capsys.readouterr().err


def test_directory_with_a_pool_survives_bad_files_and_resumes(mocap, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(mocap / TRC, folder / TRC)
    shutil.copy(mocap / "cmu_07_01_walk_iclone.bvh", folder / "walk.bvh")
    (folder / "broken.c3d").write_text("not a c3d")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "retarget.cli", str(folder), "-o", str(out),
               "--workers", "2"]
    first = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert first.returncode == 1
    assert sorted(p.name for p in out.iterdir()) == ["opensim_walking2_markers.npz", "walk.npz"]
    assert "broken.c3d" in first.stderr and "retarget" in first.stderr  # tqdm bar + error
    assert "FAILED" in first.stdout and "walk.bvh" in first.stdout  # the summary table
    before = (out / "walk.npz").stat().st_mtime_ns
    second = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert second.returncode == 1 and "kept (exists)" in second.stdout
    assert (out / "walk.npz").stat().st_mtime_ns == before
    assert np.isfinite(JointTrajectory.load(out / "walk.npz").q).all()


def test_html_replay_is_written(mocap, tmp_path):
    html = tmp_path / "replay.html"
    assert main([str(mocap / TRC), "-o", str(tmp_path / "w.npz"), "--html", str(html)]) == 0
    text = html.read_text()
    assert text.lstrip().startswith("<!DOCTYPE html>") and "base64," in text


def test_view_serves_the_replay_from_a_meshcat_server(mocap, tmp_path):
    viewed = subprocess.run([sys.executable, "-m", "retarget.cli", str(mocap / TRC), "-o",
                             str(tmp_path / "w.npz"), "--view"], stdin=subprocess.DEVNULL,
                            capture_output=True, text=True, timeout=300)
    assert viewed.returncode == 0, viewed.stderr
    assert "meshcat viewer: http://127.0.0.1:" in viewed.stdout  # closed stdin ends the wait
