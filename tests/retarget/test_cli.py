"""The ``retarget`` command: real files in, archives out; bad files give one line and rc != 0;
implausible results are refused with rc 3 unless accepted; the three output formats."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hoap2_description import JointTrajectory
from hoap2_description.motionlib import MotionLibrary
from retarget.batch import HANG_VARIABLE
from retarget.cli import EXIT_IMPLAUSIBLE, main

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
            "bvh channel": (channel, "Wrotation"),
            "no preset markers": (renamed, "presets are vicon_pig, opensim_gait"),
            "all gaps": (gaps, "gap")}


def test_file_to_archive_and_csv(mocap, tmp_path, capsys):
    out = tmp_path / "walk.npz"
    assert main([str(mocap / TRC), "-o", str(out), "--csv"]) == 0
    trajectory = JointTrajectory.load(out)
    assert trajectory.q.shape[1] == 25 and trajectory.metadata["quality"]
    header = out.with_suffix(".csv").read_text().split("\n")[0].split(",")
    assert header[:8] == ["time", "root_x", "root_y", "root_z", "root_qx", "root_qy", "root_qz",
                          "root_qw"] and len(header) == 8 + 25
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
    assert sorted(p.name for p in out.iterdir()) == ["manifest.jsonl",
                                                     "opensim_walking2_markers.npz", "walk.npz"]
    assert "broken.c3d" in first.stderr and "retarget" in first.stderr  # tqdm bar + error
    assert "FAILED" in first.stdout and "walk.bvh" in first.stdout  # the summary table
    before = (out / "walk.npz").stat().st_mtime_ns
    second = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert second.returncode == 1 and second.stdout.count("(done before)") == 2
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


def _error_line(capsys) -> str:
    error = capsys.readouterr().err.strip()
    assert "\n" not in error, error
    return error


@pytest.mark.parametrize("count", ["0", "-2"])
def test_workers_below_one_are_refused(mocap, tmp_path, capsys, count):
    with pytest.raises(SystemExit) as info:
        main([str(mocap), "-o", str(tmp_path / "out"), "--workers", count])
    assert info.value.code == 2
    assert f"argument --workers: {int(count)} processes; expected 1 or more" in (
        capsys.readouterr().err)
    assert not (tmp_path / "out").exists()


def test_an_unknown_unit_is_refused_listing_the_units(mocap, tmp_path, capsys):
    assert main([str(mocap / TRC), "--units", "furlong", "-o", str(tmp_path / "x.npz")]) == 1
    error = _error_line(capsys)
    assert f"{TRC}: units (--units) is 'furlong', expected one of m, cm, mm, dm, in, cmu" in error
    assert "units=" not in error


def test_an_unknown_markerset_lists_the_presets(mocap, tmp_path, capsys):
    assert main([str(mocap / TRC), "--markerset", "vicon", "-o", str(tmp_path / "x.npz")]) == 1
    error = _error_line(capsys)
    assert ("--markerset vicon: neither a preset nor a file; presets are vicon_pig, "
            "opensim_gait, cmu_bvh, joint_named, iclone_cc; or topology") in error


def test_a_missing_pelvis_marker_is_named_beside_the_one_found(mocap, tmp_path, capsys):
    lines = (mocap / TRC).read_text().split("\n")
    path = tmp_path / "no_rhjc.trc"  # neither the right hip centre nor the right ASIS
    names = lines[3].replace("\tRHJC", "\tRHJX").replace("\tRASI", "\tRASX")
    path.write_text("\n".join([*lines[:3], names, *lines[4:]]))
    assert main([str(path), "--markerset", "opensim_gait", "-o", str(tmp_path / "x.npz")]) == 1
    error = _error_line(capsys)
    assert "the clip has LHJC, LASI, LPSI, RPSI but not RHJC, RASI" in error
    assert "none of them" not in error


@pytest.mark.parametrize("option", ["--start", "--end"])
def test_a_time_window_given_by_one_bound_names_only_that_bound(mocap, tmp_path, capsys,
                                                                option):
    value = "100" if option == "--start" else "-1"
    assert main([str(mocap / TRC), option, value, "-o", str(tmp_path / "x.npz")]) == 1
    error = _error_line(capsys)
    assert "None" not in error and f"{option}) {value} s" in error
    assert "the last frame" in error if option == "--start" else "the first frame" in error


@pytest.mark.parametrize("under", ["afile", "afile/deeper"])
def test_an_output_under_a_regular_file_says_so(mocap, tmp_path, capsys, under):
    (tmp_path / "afile").write_text("a regular file\n")
    out = tmp_path / under / "x.npz"
    assert main([str(mocap / TRC), "-o", str(out)]) == 1
    error = _error_line(capsys)
    assert f"{out}: cannot write it: {tmp_path / 'afile'} is a file, not a directory" in error
    assert "File exists" not in error
    folder = tmp_path / under
    assert main([str(mocap), "-o", str(folder)]) == 1
    assert f"{folder}: cannot write into it: {tmp_path / 'afile'} is a file" in (
        _error_line(capsys))


def test_a_permission_error_names_the_output_not_the_temporary_file(mocap, capsys):
    out = Path("/sys/x.npz")  # not writable, even by root
    assert main([str(mocap / TRC), "-o", str(out)]) == 1
    error = _error_line(capsys)
    assert f"{out}" in error and "ermission denied" in error and ".tmp" not in error
    assert not out.exists()


@pytest.mark.parametrize(("output_format", "name"), [("csv", "walk.csv"),
                                                     ("motionlib", "walk.motionlib.npz")])
def test_format_writes_csv_or_a_motion_library(mocap, tmp_path, output_format, name):
    out = tmp_path / name
    assert main([str(mocap / TRC), "-o", str(out), "--format", output_format]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    if output_format == "csv":
        trajectory = JointTrajectory.from_csv(out)
    else:
        trajectory = MotionLibrary.load(out).to_trajectory()
    assert trajectory.q.shape[1] == 25 and trajectory.base_pose is not None


def test_default_output_names_follow_the_format(mocap, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([str(mocap / TRC), "--format", "motionlib", "--csv"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "opensim_walking2_markers.motionlib.csv", "opensim_walking2_markers.motionlib.npz"]


def test_an_output_suffix_that_does_not_fit_the_format_is_an_error(mocap, tmp_path, capsys):
    assert main([str(mocap / TRC), "-o", str(tmp_path / "w.npz"), "--format", "csv"]) == 1
    assert "--format csv writes a file ending in .csv" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_an_implausible_file_is_refused_with_exit_3_and_nothing_written(upside_down_c3d,
                                                                        tmp_path, capsys):
    out = tmp_path / "flip.npz"
    assert main([str(upside_down_c3d), "-o", str(out), "--csv"]) == EXIT_IMPLAUSIBLE == 3
    printed = capsys.readouterr()
    error = printed.err.strip().split("\n")
    assert len(error) == 1 and str(upside_down_c3d) in error[0]
    assert "pelvis is" in error[0] and "--accept-implausible" in error[0]
    assert "verdict: implausible" in printed.out  # the report shows what the gate saw
    assert not any(tmp_path.iterdir())


def test_accept_implausible_writes_with_the_verdict(upside_down_c3d, tmp_path, capsys):
    out = tmp_path / "flip.npz"
    assert main([str(upside_down_c3d), "-o", str(out), "--accept-implausible"]) == 0
    assert "(implausible, kept by --accept-implausible)" in capsys.readouterr().out
    metadata = JointTrajectory.load(out).metadata
    assert metadata["accept_implausible"] is True
    assert metadata["quality"]["verdict"]["plausible"] is False
    assert "pelvis is" in metadata["quality"]["verdict"]["reasons"][0]


def test_a_batch_counts_implausible_apart_from_failed(mocap, upside_down_c3d, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(mocap / TRC, folder / TRC)
    shutil.copy(upside_down_c3d, folder / "upside_down.c3d")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "retarget.cli", str(folder), "-o", str(out),
               "--workers", "2"]
    refused = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 3, refused.stderr
    assert sorted(p.name for p in out.glob("*.npz")) == ["opensim_walking2_markers.npz"]
    assert "IMPLAUSIBLE, not written" in refused.stdout and "upside_down.c3d" in refused.stderr
    (folder / "broken.c3d").write_text("not a c3d")
    failed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert failed.returncode == 1  # a failure outranks an implausible file
    assert "FAILED" in failed.stdout and "IMPLAUSIBLE" in failed.stdout
    (folder / "broken.c3d").unlink()
    accepted = subprocess.run([*command, "--accept-implausible"], capture_output=True,
                              text=True, timeout=300)
    assert accepted.returncode == 0, accepted.stderr
    assert "upside_down.npz (implausible, kept)" in accepted.stdout
    assert sorted(p.name for p in out.glob("*.npz")) == ["opensim_walking2_markers.npz",
                                                         "upside_down.npz"]


@pytest.mark.parametrize(("flags", "message"), [
    (["--engine", "dask"], "argument --engine: invalid choice: 'dask'"),
    (["--address", "10.0.0.1:6379"], "--address joins a Ray cluster: it needs --engine ray"),
    (["--timeout", "0"], "argument --timeout: 0 s; expected more than 0"),
    (["--timeout", "soon"], "argument --timeout: 'soon' is not a number of seconds"),
])
def test_bad_batch_flags_are_usage_errors(mocap, tmp_path, capsys, flags, message):
    with pytest.raises(SystemExit) as exit_info:
        main([str(mocap), "-o", str(tmp_path / "out"), *flags])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_engine_flags_take_a_directory(mocap, tmp_path, capsys):
    assert main([str(mocap / TRC), "-o", str(tmp_path / "a.npz"), "--engine", "ray"]) == 1
    assert "--engine and --address take a directory INPUT" in capsys.readouterr().err
    assert not (tmp_path / "a.npz").exists()


def test_a_ray_cluster_that_cannot_be_reached_is_named(mocap, tmp_path, capsys):
    rc = main([str(mocap), "-o", str(tmp_path / "out"), "--engine", "ray",
               "--address", "127.0.0.1:1"])
    assert rc == 1
    error = capsys.readouterr().err
    assert "--engine ray: cannot start the Ray cluster at 127.0.0.1:1: nothing answers" in error


def test_timeout_fails_a_hanging_file_and_the_others_finish(mocap, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(mocap / TRC, folder / TRC)
    shutil.copy(mocap / TRC, folder / "hangs.trc")
    out = tmp_path / "out"
    env = {**os.environ, HANG_VARIABLE: "hangs.trc"}
    result = subprocess.run([sys.executable, "-m", "retarget.cli", str(folder), "-o", str(out),
                             "--workers", "2", "--timeout", "20"], env=env,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 1
    assert f"{folder / 'hangs.trc'}: ran " in result.stderr and "timeout of 20 s" in result.stderr
    assert sorted(p.name for p in out.glob("*.npz")) == ["opensim_walking2_markers.npz"]


def test_one_file_loads_only_what_its_run_needs(mocap, tmp_path):
    output = tmp_path / "walk.npz"
    script = ("import contextlib, io, sys\nfrom retarget.cli import main\n"
              "with contextlib.redirect_stdout(io.StringIO()):\n"
              f"    status = main([{str(mocap / 'cmu_07_01_walk_iclone.bvh')!r}, '-o', "
              f"{str(output)!r}])\n"
              "print(status, ' '.join(sorted(sys.modules)))")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            check=True)
    status, *loaded = result.stdout.split()
    assert status == "0" and output.is_file()
    unused = {"scipy", "retarget.batch", "retarget.topology", "retarget.c3d", "retarget.trc",
              "hoap2_description.engine", "multiprocessing", "tqdm", "ray", "meshcat", "placo"}
    assert {"pinocchio", "retarget.bvh"} <= set(loaded) and not set(loaded) & unused, \
        sorted(set(loaded) & unused)


def test_help_loads_none_of_the_heavy_libraries():
    script = ("import sys\nfrom retarget.cli import main\ntry:\n    main(['--help'])\n"
              "except SystemExit:\n    pass\n"
              "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            check=True)
    loaded = set(result.stdout.split("\n")[-2].split())
    heavy = {"numpy", "scipy", "placo", "pinocchio", "ezc3d", "meshcat", "mujoco", "tqdm"}
    assert "argparse" in loaded and not loaded & heavy, sorted(loaded & heavy)
