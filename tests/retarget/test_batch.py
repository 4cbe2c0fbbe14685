"""Batches of real recordings on real engines (worker processes, a local Ray of 2 CPUs): the
manifest's content, resuming, a corrupt file, a file that hangs, a driver killed mid-batch."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hoap2_description import JointTrajectory
from hoap2_description.engine import make_engine
from retarget.batch import (
    HANG_VARIABLE,
    MANIFEST_NAME,
    QUALITY_FIGURES,
    Manifest,
    ManifestRecord,
    exit_status,
    motion_files,
    plan_batch,
    read_manifest,
    run_batch,
    summary_table,
)

ROOT = Path(__file__).resolve().parents[2]
TRC = "opensim_walking2_markers.trc"
WALK = "cmu_07_01_walk_iclone.bvh"
OPTIONS = {"markerset": None, "units": None, "up": None, "start": None, "end": None,
           "rate": None, "accept_implausible": False}


@pytest.fixture(scope="module")
def ray_engine():
    with make_engine("ray", workers=2) as engine:
        yield engine


@pytest.fixture
def inputs(mocap, tmp_path) -> Path:
    """Two real recordings and a corrupt C3D."""
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(mocap / TRC, folder / TRC)
    shutil.copy(mocap / WALK, folder / "walk.bvh")
    (folder / "broken.c3d").write_bytes((mocap / "vicon_pig_fullbody_walk.c3d").read_bytes()
                                        [:5000])
    return folder


def _lines(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / MANIFEST_NAME).read_text().splitlines()]


def _batch(inputs: Path, out: Path, engine, **plan_options) -> list[ManifestRecord]:
    plan = plan_batch(motion_files(inputs), out, OPTIONS, **plan_options)
    return run_batch(plan, engine, timeout_s=300, progress=False)


def test_the_manifest_has_a_line_per_file_with_hash_status_and_figures(inputs, tmp_path):
    out = tmp_path / "out"
    with make_engine("pool", workers=2) as pool:
        records = _batch(inputs, out, pool)
    lines = {line["name"]: line for line in _lines(out)}
    assert sorted(lines) == ["broken.c3d", TRC, "walk.bvh"]
    assert [r.name for r in records] == ["broken.c3d", TRC, "walk.bvh"]
    for name, line in lines.items():
        assert line["sha256"] == hashlib.sha256((inputs / name).read_bytes()).hexdigest()
        assert line["path"] == str(inputs / name) and line["engine"] == "pool"
        assert line["settings"]["format"] == "npz" and len(line["settings_digest"]) == 64
    broken = lines["broken.c3d"]
    assert broken["status"] == "failed" and broken["output"] is None
    assert str(inputs / "broken.c3d") in broken["message"] and "\n" not in broken["message"]
    walk = lines["walk.bvh"]
    assert walk["status"] == "ok" and walk["message"] == "" and walk["output"] == "walk.npz"
    assert walk["frames"] == 157 and walk["seconds"] > 0
    assert set(QUALITY_FIGURES) <= set(walk["quality"])
    assert 5.0 < walk["quality"]["lower_body_rms_mm"] < 60.0
    assert walk["versions"]["numpy"] == np.__version__
    trajectory = JointTrajectory.load(out / "walk.npz")
    assert len(trajectory.q) == 157 and np.isfinite(trajectory.q).all()
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST_NAME, "opensim_walking2_markers.npz",
                                                     "walk.npz"]  # no temporary file left
    assert exit_status(records) == 1
    assert "1 failed" in summary_table(records)


def test_a_rerun_skips_what_is_done_and_redoes_what_changed(inputs, tmp_path):
    out = tmp_path / "out"
    with make_engine("serial", workers=1) as serial:
        _batch(inputs, out, serial)
        written = (out / "walk.npz").stat().st_mtime_ns
        plan = plan_batch(motion_files(inputs), out, OPTIONS)
        assert [p.source.name for p in plan.pending] == ["broken.c3d"]  # failed: tried again
        assert {r.name for r in plan.resumed} == {TRC, "walk.bvh"}
        (out / "opensim_walking2_markers.npz").unlink()  # an output gone: redone
        shutil.copy(inputs / "walk.bvh", inputs / "walk2.bvh")  # a new file
        records = _batch(inputs, out, serial)
        assert (out / "walk.npz").stat().st_mtime_ns == written
        assert {r.name for r in records if not r.resumed} == {"broken.c3d", TRC, "walk2.bvh"}
        changed = plan_batch(motion_files(inputs), out, {**OPTIONS, "end": 0.5})
        assert len(changed.pending) == 4 and not changed.resumed  # other settings
        forced = plan_batch(motion_files(inputs), out, OPTIONS, force=True)
        assert len(forced.pending) == 4
    assert len(_lines(out)) == 6


def test_same_manifest_from_ray_and_pool(inputs, tmp_path, ray_engine):
    with make_engine("pool", workers=2) as pool:
        _batch(inputs, tmp_path / "pool", pool)
    _batch(inputs, tmp_path / "ray", ray_engine)
    varying = {"seconds", "engine"}

    def lines(folder):
        return sorted(({k: v for k, v in line.items() if k not in varying}
                       for line in _lines(folder)), key=lambda line: line["name"])

    assert lines(tmp_path / "pool") == lines(tmp_path / "ray")
    assert {line["engine"] for line in _lines(tmp_path / "ray")} == {"ray"}
    for name in ("walk.npz", "opensim_walking2_markers.npz"):
        pool_q = JointTrajectory.load(tmp_path / "pool" / name).q
        assert np.array_equal(pool_q, JointTrajectory.load(tmp_path / "ray" / name).q)


def test_a_file_that_hangs_times_out_and_the_others_finish(inputs, tmp_path, monkeypatch):
    monkeypatch.setenv(HANG_VARIABLE, "walk.bvh")  # read by the pool's workers, spawned below
    (inputs / "broken.c3d").unlink()
    shutil.copy(inputs / TRC, inputs / "second.trc")
    plan = plan_batch(motion_files(inputs), tmp_path / "out", OPTIONS)
    started = time.perf_counter()
    with make_engine("pool", workers=2) as pool:
        records = {r.name: r for r in run_batch(plan, pool, timeout_s=20.0, progress=False)}
    assert time.perf_counter() - started < 120.0
    assert records["walk.bvh"].status == "failed"
    assert "past the timeout of 20 s" in records["walk.bvh"].message
    assert records[TRC].status == records["second.trc"].status == "ok"


def test_lines_cut_by_a_kill_are_ignored_and_the_next_starts_on_its_own(tmp_path):
    record = ManifestRecord("a.trc", "a.trc", "0" * 64, "1" * 64, "ok", "", "a.npz", 3, 0.5)
    path = tmp_path / MANIFEST_NAME
    path.write_text(record.to_json() + "\n" + record.to_json()[:40])
    assert list(read_manifest(path)) == [("a.trc", "0" * 64, "1" * 64)]
    with Manifest(path) as manifest:
        manifest.append(ManifestRecord("b.trc", "b.trc", "2" * 64, "1" * 64, "failed", "bad",
                                       None, 0, 0.1))
    assert [key[0] for key in read_manifest(path)] == ["a.trc", "b.trc"]


@pytest.mark.parametrize("engine", ["pool", "ray"])
def test_a_killed_driver_resumes_with_only_the_rest(mocap, tmp_path, engine):
    folder = tmp_path / "in"
    folder.mkdir()
    for i in range(6):
        shutil.copy(mocap / TRC, folder / f"clip{i}.trc")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "retarget.cli", str(folder), "-o", str(out),
               "--workers", "1", "--engine", engine]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    driver = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    manifest = out / MANIFEST_NAME
    deadline = time.monotonic() + 240
    while not (manifest.exists() and manifest.read_text().count("\n") >= 1):
        assert driver.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    first = [line["name"] for line in _lines(out)]
    assert 1 <= len(first) < 6
    rerun = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    names = [line["name"] for line in _lines(out)]
    assert sorted(names) == [f"clip{i}.trc" for i in range(6)]  # each done exactly once
    assert names[:len(first)] == first
    assert rerun.stdout.count("(done before)") == len(first)
    assert sorted(p.name for p in out.glob("*.npz")) == [f"clip{i}.npz" for i in range(6)]


def test_the_largest_files_go_first_so_the_batch_does_not_end_on_a_long_one(inputs, tmp_path):
    out = tmp_path / "out"
    with make_engine("serial", workers=1) as serial:
        _batch(inputs, out, serial)
    sizes = [(inputs / line["name"]).stat().st_size for line in _lines(out)]
    assert sizes == sorted(sizes, reverse=True) and sizes[0] > sizes[-1]


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_batch_joins_a_ray_cluster_whose_workers_run_elsewhere(inputs, tmp_path):
    """A head started by ``ray start`` in another directory, joined with ``--address``; the
    batch names its folder relative to the driver's directory, which the cluster's workers do
    not share."""
    (inputs / "broken.c3d").unlink()
    head_dir, port = tmp_path / "head", _free_port()
    head_dir.mkdir()
    head = subprocess.Popen(
        [str(Path(sys.executable).with_name("ray")), "start", "--head", f"--port={port}",
         "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats", "--block"],
        cwd=head_dir, start_new_session=True, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while subprocess.run([sys.executable, "-c", f"import socket; socket.create_connection("
                              f"('127.0.0.1', {port}), 1).close()"],
                             capture_output=True).returncode != 0:
            assert head.poll() is None and time.monotonic() < deadline, "the head did not start"
            time.sleep(0.5)
        command = [sys.executable, "-m", "retarget.cli", inputs.name, "--engine", "ray",
                   "--workers", "2"]
        options = dict(cwd=inputs.parent, capture_output=True, text=True, timeout=600,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
        result = subprocess.run([*command, "-o", "out", "--address", f"127.0.0.1:{port}"],
                                **options)
        # without --address, a Ray of its own, not the cluster running beside it
        embedded = subprocess.run([*command, "-o", "embedded"], **options)
    finally:
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()
    for run, out in ((result, "out"), (embedded, "embedded")):
        assert run.returncode == 0, run.stderr[-2000:]
        lines = _lines(inputs.parent / out)
        assert sorted(line["status"] for line in lines) == ["ok", "ok"]
        assert {line["engine"] for line in lines} == {"ray"}
