"""Decoding candidates on forked workers: the calling process's results, in order, with a
decoder that cannot be pickled; a new decoder forks new workers."""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from planner.decode_pool import DecodePool


def unpicklable_decoder(offset: float):
    """A decoder holding a lock (which cannot be pickled) that tells which process ran it."""
    lock = threading.Lock()

    def decode(coords: np.ndarray) -> np.ndarray:
        with lock:
            return np.column_stack([coords * 2 + offset, np.full(len(coords), os.getpid())])

    return decode


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork")
def test_candidates_are_decoded_on_the_workers_in_order():
    pool = DecodePool(2)
    cycles = [np.arange(k + 3, dtype=float) for k in range(5)]
    decode = unpicklable_decoder(1.0)
    out = pool.map(decode, cycles)
    for cycle, decoded in zip(cycles, out, strict=True):
        np.testing.assert_array_equal(decoded[:, 0], cycle * 2 + 1.0)
    workers = {int(d[0, 1]) for d in out}
    assert workers and os.getpid() not in workers
    again = pool.map(unpicklable_decoder(5.0), cycles)  # a new decoder: new workers
    np.testing.assert_array_equal(again[0][:, 0], cycles[0] * 2 + 5.0)
    assert not workers & {int(d[0, 1]) for d in again}
    pool.close()
    assert not multiprocessing.active_children()


def test_one_worker_or_one_candidate_decodes_in_this_process():
    cycles = [np.zeros(3), np.ones(4)]
    assert {int(d[0, 1]) for d in DecodePool(1).map(unpicklable_decoder(0.0), cycles)} == {
        os.getpid()}
    assert int(DecodePool(2).map(unpicklable_decoder(0.0), cycles[:1])[0][0, 1]) == os.getpid()


def _decode_in_a_pool_worker(_: int) -> tuple[int, set[int]]:
    out = DecodePool(2).map(unpicklable_decoder(0.0), [np.zeros(3), np.ones(4), np.ones(2)])
    return os.getpid(), {int(d[0, 1]) for d in out}


def test_a_pool_worker_decodes_in_its_own_process():
    """A process pool's workers are daemonic and may not fork children (a sweep's cells on
    ``--engine pool`` decode their candidates there)."""
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        worker, decoders = pool.map(_decode_in_a_pool_worker, [0])[0]
    assert decoders == {worker}


WORKERS_OF_A_KILLED_PARENT = """
import os, sys, numpy as np
from planner.decode_pool import DecodePool
pool = DecodePool(2)
out = pool.map(lambda c: np.full(1, os.getpid()), [np.zeros(1)] * 4)
print(*sorted({int(o[0]) for o in out}), flush=True)
sys.stdin.read()
"""


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods()
                    or not os.path.isdir("/proc"), reason="no fork or no /proc")
def test_workers_exit_when_their_parent_is_killed():
    parent = subprocess.Popen([sys.executable, "-c", WORKERS_OF_A_KILLED_PARENT],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    workers = [int(p) for p in parent.stdout.readline().split()]
    assert workers and parent.pid not in workers
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [w for w in alive if _running(w)]
    assert not alive


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie waits for its reaper: it has exited
        return stat.read().split(")")[-1].split()[0] != "Z"
