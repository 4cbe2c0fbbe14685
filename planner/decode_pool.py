"""``DecodePool``: the candidate cycles of one search generation decoded on worker processes.

The physics predictor decodes every candidate cycle into joint targets (``runner_decoder``:
the balance filter, one whole-body solve per frame) before it rolls them forward in one batched
``mujoco.rollout``. The decoding holds the interpreter (placo), so threads do not share it;
forked workers do, each with its own copy of the decoder and its solver (inherited at the fork,
not pickled: a placo solver cannot be). A new decoder (the predictor fitted again) forks new
workers. Each candidate is decoded as the calling process would decode it: the same results,
in order. Workers ignore Ctrl-C, which the calling process handles (the learning loop's
resume), and exit when it is gone. Where ``fork`` is not available, with one worker, or in a
daemonic process (a worker of a process pool, e.g. a ``hoap2-sweep --engine pool`` cell, which
may not have children and whose siblings hold the other cores), the candidates are decoded in
the calling process.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

_worker_decode: Callable[[np.ndarray], np.ndarray] | None = None
"""A worker's decoder, set when the worker is forked."""


PARENT_CHECK_S = 1.0
"""s between a worker's checks that the process that forked it is alive: a worker holds the
pool's pipes open itself, so it would not see its parent die (killed, no clean shutdown)."""


def _install(decode: Callable[[np.ndarray], np.ndarray], parent: int) -> None:
    global _worker_decode
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker_decode = decode

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_CHECK_S)
        os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _decode(coords: np.ndarray) -> np.ndarray:
    return _worker_decode(coords)


class DecodePool:
    """Decodes candidates on ``workers`` forked processes (default: the CPUs available to this
    one)."""

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or len(os.sched_getaffinity(0)))
        self._executor: ProcessPoolExecutor | None = None
        self._decode: Callable[[np.ndarray], np.ndarray] | None = None

    @property
    def parallel(self) -> bool:
        return (self.workers > 1 and "fork" in multiprocessing.get_all_start_methods()
                and not multiprocessing.current_process().daemon)

    def map(self, decode: Callable[[np.ndarray], np.ndarray],
            cycles: Sequence[np.ndarray]) -> list[np.ndarray]:
        """``decode`` of each of ``cycles``, in order."""
        if not self.parallel or len(cycles) < 2:
            return [decode(c) for c in cycles]
        if decode is not self._decode:
            self.close()
            self._executor = ProcessPoolExecutor(
                self.workers, multiprocessing.get_context("fork"), _install,
                (decode, os.getpid()))
            self._decode = decode
        chunk = math.ceil(len(cycles) / self.workers)
        return list(self._executor.map(_decode, cycles, chunksize=chunk))

    def close(self) -> None:
        """Stop the workers (a later ``map`` forks new ones)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
        self._executor, self._decode = None, None
