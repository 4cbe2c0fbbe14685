"""The batch engine on real worker processes and a real local Ray (2 CPUs, one session for the
module). The tasks are functions of the standard library, importable by every worker: math.sqrt
returns or raises, os._exit kills its worker, time.sleep hangs, os.getenv reads the worker's
environment."""

from __future__ import annotations

import functools
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import psutil
import pytest

from hoap2_description.engine import (
    ENGINE_NAMES,
    TaskResult,
    make_engine,
    task_threads,
    thread_environment,
)
from hoap2_description.exceptions import EngineError

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 3.0


@pytest.fixture(scope="module")
def ray_engine():
    with make_engine("ray", workers=2) as engine:
        yield engine


@pytest.fixture(scope="module")
def pool_engine():
    with make_engine("pool", workers=2) as engine:
        yield engine


@pytest.fixture(params=["pool", "ray"])
def parallel_engine(request, pool_engine, ray_engine):
    return {"pool": pool_engine, "ray": ray_engine}[request.param]


def _by_key(results) -> dict[str, TaskResult]:
    results = list(results)
    assert len({r.key for r in results}) == len(results)
    return {r.key: r for r in results}


def test_ok_and_raise_in_every_engine(pool_engine, ray_engine):
    with make_engine("serial", workers=1) as serial:
        for engine in (serial, pool_engine, ray_engine):
            results = _by_key(engine.run(math.sqrt, [("four", 4.0), ("minus", -1.0)]))
            assert results["four"] == TaskResult("four", 2.0, "ok", "", results["four"].seconds)
            assert results["minus"].status == "failed"
            assert results["minus"].value is None
            assert results["minus"].message == "ValueError: math domain error"


def test_same_results_from_every_engine(pool_engine, ray_engine):
    tasks = [(f"t{i}", float(i) - 3.0) for i in range(12)]  # three of them fail
    with make_engine("serial", workers=1) as serial:
        outcomes = [sorted((r.key, r.value, r.status, r.message)
                           for r in engine.run(math.sqrt, tasks))
                    for engine in (serial, pool_engine, ray_engine)]
    assert outcomes[0] == outcomes[1] == outcomes[2]
    assert sum(status == "failed" for _, _, status, _ in outcomes[0]) == 3


def test_a_dead_worker_fails_its_task_only(parallel_engine):
    results = _by_key(parallel_engine.run(os._exit, [("dies", 7)]))
    assert results["dies"].status == "failed"
    assert "worker process died" in results["dies"].message
    after = _by_key(parallel_engine.run(math.sqrt, [(str(i), float(i)) for i in range(4)]))
    assert [after[str(i)].value for i in range(4)] == [0.0, 1.0, math.sqrt(2.0), math.sqrt(3.0)]


def test_a_hang_is_killed_at_its_timeout_and_the_others_finish(parallel_engine):
    started = time.perf_counter()
    tasks = [("hangs", 3600.0), *((f"quick{i}", 0.1) for i in range(4))]
    results = _by_key(parallel_engine.run(time.sleep, tasks, timeout_s=TIMEOUT_S))
    elapsed = time.perf_counter() - started
    assert results["hangs"].status == "timeout"
    assert results["hangs"].value is None
    assert "past the timeout of 3 s" in results["hangs"].message
    assert TIMEOUT_S <= results["hangs"].seconds < TIMEOUT_S + 5.0
    assert elapsed < TIMEOUT_S + 15.0
    assert all(results[f"quick{i}"].status == "ok" for i in range(4))
    assert _by_key(parallel_engine.run(math.sqrt, [("after", 9.0)]))["after"].value == 3.0


def test_serial_reports_a_timeout_after_the_task():
    with make_engine("serial", workers=1) as serial:
        (result,) = serial.run(time.sleep, [("slow", 0.3)], timeout_s=0.1)
    assert result.status == "timeout" and result.value is None
    assert "not enforced" in result.message and result.seconds >= 0.3


def test_tasks_are_drawn_lazily(parallel_engine):
    drawn = []

    def tasks():
        for i in range(40):
            drawn.append(i)
            yield str(i), 0.05

    results = parallel_engine.run(time.sleep, tasks())
    next(results)
    assert len(drawn) <= 2 * parallel_engine.workers + 1
    assert len(list(results)) == 39 and len(drawn) == 40


def test_threads_are_capped_in_the_workers(ray_engine):
    with make_engine("pool", workers=1, threads_per_task=2) as pool:
        (pool_result,) = pool.run(os.getenv, [("omp", "OMP_NUM_THREADS")])
    assert pool_result.value == "2"
    names = ["OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "HOAP2_TASK_THREADS"]
    ray_results = _by_key(ray_engine.run(os.getenv, [(n, n) for n in names]))
    assert {n: r.value for n, r in ray_results.items()} == dict.fromkeys(names, "1")
    assert thread_environment(3)["HOAP2_TASK_THREADS"] == "3"


def test_task_threads_reads_the_cap(monkeypatch):
    monkeypatch.setenv("HOAP2_TASK_THREADS", "2")
    assert task_threads() == 2
    monkeypatch.delenv("HOAP2_TASK_THREADS")
    assert task_threads() == (os.cpu_count() or 1)


def test_embedded_ray_workers_are_not_niced(ray_engine):
    (result,) = ray_engine.run(os.nice, [("niceness", 0)])
    assert result.value == os.nice(0)


def test_ray_startup_is_reported_apart(ray_engine):
    assert ray_engine.name == "ray" and ray_engine.startup_s > 0.1


def test_the_warm_up_runs_in_every_worker_at_once_within_the_startup():
    nap_s = 1.0
    with make_engine("pool", workers=2, warm_up=functools.partial(time.sleep, nap_s)) as pool:
        assert nap_s <= pool.warm_up_s < 1.8 * nap_s  # both workers napped side by side
        assert pool.startup_s >= pool.warm_up_s
        (result,) = pool.run(math.sqrt, [("nine", 9.0)])
        assert result.value == 3.0
    with make_engine("serial", workers=1, warm_up=functools.partial(time.sleep, nap_s)) as one:
        assert nap_s <= one.warm_up_s < 1.8 * nap_s


def test_a_failing_warm_up_is_named_and_stops_the_workers():
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    with pytest.raises(EngineError, match=r"warm-up .*sqrt.*ValueError: math domain error"):
        with make_engine("pool", workers=2, warm_up=functools.partial(math.sqrt, -1.0)):
            pass
    left = [p for p in psutil.Process().children(recursive=True) if p.pid not in before]
    assert not [p for p in left if p.status() != psutil.STATUS_ZOMBIE]


@pytest.mark.parametrize(("name", "options", "field"), [
    ("dask", {"workers": 2}, "engine 'dask'"),
    ("pool", {"workers": 0}, "workers 0"),
    ("pool", {"workers": 2, "threads_per_task": 0}, "threads_per_task 0"),
    ("pool", {"workers": 2, "address": "10.0.0.1:6379"}, "address 10.0.0.1:6379"),
])
def test_bad_settings_are_named(name, options, field):
    with pytest.raises(EngineError, match=field):
        make_engine(name, **options)
    assert set(ENGINE_NAMES) == {"serial", "pool", "ray"}


def test_a_cluster_that_does_not_answer_is_named_at_once():
    started = time.perf_counter()
    with pytest.raises(EngineError, match=r"cannot start the Ray cluster at 127\.0\.0\.1:1: "
                                          r"nothing answers there"):
        make_engine("ray", workers=2, address="127.0.0.1:1").__enter__()
    assert time.perf_counter() - started < 10.0


DRIVER = textwrap.dedent("""
    import math, sys, time
    from hoap2_description.engine import make_engine
    if __name__ == "__main__":
        sleep_s = float(sys.argv[1])
        try:
            with make_engine("ray", workers=2) as engine:
                for result in engine.run(math.sqrt, [("first", 1.0)]):
                    print("ready", flush=True)
                for result in engine.run(time.sleep, [("a", sleep_s), ("b", sleep_s)]):
                    pass
        except KeyboardInterrupt:
            sys.exit(130)
""")
RAY_PROCESS_NAMES = ("ray", "raylet", "gcs_server")


def _ray_descendants(pid: int) -> list[psutil.Process]:
    children = psutil.Process(pid).children(recursive=True)
    found = []
    for child in children:
        try:
            text = " ".join([child.name(), *child.cmdline()])
        except psutil.NoSuchProcess:
            continue
        if any(name in text for name in RAY_PROCESS_NAMES):
            found.append(child)
    return found


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM, None])
def test_killing_the_driver_leaves_no_ray_process(signum, tmp_path):
    """SIGKILL or SIGTERM mid-batch, or (None) a batch that ends: no Ray process outlives it."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    sleep_s = "3600" if signum else "3"
    driver = subprocess.Popen([sys.executable, "-c", DRIVER, sleep_s], cwd=tmp_path, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert driver.stdout.readline().strip() == "ready"
        time.sleep(1.0)  # both sleeping tasks on their workers
        ray_processes = _ray_descendants(driver.pid)
        names = " ".join(p.name() for p in ray_processes)
        assert "raylet" in names and "gcs_server" in names
        if signum is not None:
            driver.send_signal(signum)
        assert driver.wait(60) == (-signum if signum == signal.SIGKILL else 130 if signum
                                   else 0)
        _, alive = psutil.wait_procs(ray_processes, timeout=30)
        assert not alive, [f"{p.pid} {p.name()}" for p in alive]
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait()
