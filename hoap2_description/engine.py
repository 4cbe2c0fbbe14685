"""The batch engine: one way to run many independent tasks, in-process, in a process pool or on Ray.

    with make_engine("ray", workers=2) as engine:
        for result in engine.run(retarget_file, [(name, path), ...], timeout_s=600):
            ...  # TaskResult, in completion order

``retarget DIR`` and ``hoap2-sweep`` both run on it. Every engine gives the same results:

- a task that returns is ``"ok"`` with its value; a task that raises, or whose worker process
  dies, is ``"failed"`` with a one-line message; a task that runs past ``timeout_s`` is
  ``"timeout"``: its worker is killed (``pool``, ``ray``) and the other tasks go on;
- results arrive in completion order, and tasks are drawn from the iterable lazily, at most
  ``2 × workers`` in flight, so a long task list never sits whole in the driver's memory;
- Ctrl-C (and SIGTERM while an engine is open) stops every worker and raises
  ``KeyboardInterrupt`` from ``run``; leaving the ``with`` block stops the workers (Ray: shut
  down, no process left behind).

``fn`` must be a module-level function (it is pickled by name) and its task payloads and return
values picklable. ``threads_per_task`` caps each worker's BLAS and OpenMP threads
(``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``, ``MKL_NUM_THREADS``, set in the worker's
environment before it starts, for Ray through ``runtime_env`` env_vars) and publishes the cap as
``HOAP2_TASK_THREADS``, which code that threads MuJoCo itself (``mujoco.rollout``'s ``nthread``)
reads through ``task_threads()``. The ``serial`` engine runs in the driver's process and leaves
its threads as they are.

``warm_up`` (a module-level function of no arguments) runs once in each worker as the engine
starts, all workers at once, and counts in ``startup_s`` (``warm_up_s`` apart): what every
task needs first (imports, Ray's worker processes with their environment) is then ready
before the first task, so that the tasks' own times leave it out.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import select
import signal
import subprocess
import sys
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import wait as wait_for_ready
from pathlib import Path
from typing import Any, Literal

from hoap2_description.exceptions import EngineError

EngineName = Literal["serial", "pool", "ray"]
ENGINE_NAMES: tuple[EngineName, ...] = ("serial", "pool", "ray")
TaskStatus = Literal["ok", "failed", "timeout"]

THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""The environment variables that cap the BLAS and OpenMP threads of a worker."""
TASK_THREADS_VARIABLE = "HOAP2_TASK_THREADS"
"""The per-task thread cap, for code that sets MuJoCo's thread count itself (``task_threads``)."""
IN_FLIGHT_PER_WORKER = 2
"""Tasks submitted per worker before the first result is taken: one running, one queued."""
KILL_GRACE_S = 5.0
"""How long a killed or stopped worker process is waited for before it is left to the OS."""
REAPER_POLL_S = 0.5
"""How often the Ray engine's reaper records the processes the driver has started."""


@dataclass(frozen=True)
class TaskResult:
    """One task's outcome, as the engine saw it."""

    key: str
    """The caller's key of the task."""
    value: Any
    """``fn``'s return value when ``status == "ok"``, else None."""
    status: TaskStatus
    message: str
    """One line: the error, or the timeout; "" when ok."""
    seconds: float
    """The task's wall time, s (the worker's own measure when it returned)."""


def task_threads() -> int:
    """The threads one task may use (``HOAP2_TASK_THREADS``, set by the engine in its workers);
    the machine's CPU count outside an engine's worker."""
    text = os.environ.get(TASK_THREADS_VARIABLE, "")
    return int(text) if text.isdigit() and int(text) > 0 else (os.cpu_count() or 1)


def thread_environment(threads_per_task: int) -> dict[str, str]:
    """The environment variables that cap a worker at ``threads_per_task`` threads."""
    value = str(threads_per_task)
    return {**dict.fromkeys(THREAD_VARIABLES, value), TASK_THREADS_VARIABLE: value}


def one_line(exc: BaseException) -> str:
    """An exception as one line: its type and its message with the whitespace collapsed."""
    message = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {message}" if message else type(exc).__name__


def _timeout_message(timeout_s: float, seconds: float) -> str:
    return f"ran {seconds:.1f} s, past the timeout of {timeout_s:g} s"


class Engine(ABC):
    """A context manager: ``__enter__`` starts the workers, ``__exit__`` stops them."""

    name: EngineName
    startup_s: float = 0.0
    """Time taken to start the workers in ``__enter__``, s (Ray: ``ray.init``), the warm-up
    included."""
    warm_up_s: float = 0.0
    """Of ``startup_s``, the time the workers took to run ``warm_up``, s."""

    def __init__(self, workers: int, threads_per_task: int = 1,
                 warm_up: Callable[[], object] | None = None):
        self.workers = workers
        self.threads_per_task = threads_per_task
        self.warm_up = warm_up
        self._previous_sigterm: Any = None

    def __enter__(self) -> Engine:
        started = time.perf_counter()
        self._start()
        self._stop_on_sigterm()  # after the start: ray.init installs a SIGTERM handler of its own
        try:
            if self.warm_up is not None:
                warm_started = time.perf_counter()
                self._run_warm_up()
                self.warm_up_s = time.perf_counter() - warm_started
        except BaseException:
            self.__exit__(None, None, None)
            raise
        self.startup_s = time.perf_counter() - started
        return self

    def _run_warm_up(self) -> None:
        """``warm_up()`` once in each worker, all at once, so that each worker runs one (a
        worker runs one task at a time, and the warm-ups outlast their dispatch)."""
        tasks = [(f"warm-up {i}", self.warm_up) for i in range(self.workers)]
        for result in self.run(_call, tasks):
            if result.status != "ok":
                name = getattr(self.warm_up, "__qualname__", None) or repr(self.warm_up)
                raise EngineError(f"a worker's warm-up ({name}) failed: {result.message}")

    def __exit__(self, *exc_info) -> None:
        try:
            self._stop()
        finally:
            self._restore_sigterm()

    @abstractmethod
    def _start(self) -> None: ...

    @abstractmethod
    def _stop(self) -> None: ...

    @abstractmethod
    def run(self, fn: Callable[[Any], Any], tasks: Iterable[tuple[str, Any]], *,
            timeout_s: float | None = None) -> Iterator[TaskResult]:
        """Run ``fn(payload)`` for each ``(key, payload)`` of ``tasks``; yield each task's
        ``TaskResult`` as it completes. A task's failure never raises from here."""

    def _stop_on_sigterm(self) -> None:
        """While the engine is open, SIGTERM stops the batch as Ctrl-C does, so that
        ``__exit__`` runs and stops the workers (Python's default would exit at once)."""
        with contextlib.suppress(ValueError):  # not the main thread: leave signals alone
            self._previous_sigterm = signal.signal(signal.SIGTERM, _raise_interrupt)

    def _restore_sigterm(self) -> None:
        if self._previous_sigterm is not None:
            signal.signal(signal.SIGTERM, self._previous_sigterm)
            self._previous_sigterm = None


def _call(fn: Callable[[], object]) -> object:
    return fn()


def _raise_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


class SerialEngine(Engine):
    """The tasks one after the other in the driver's process; a timeout is reported after the
    task returns, not enforced."""

    name: EngineName = "serial"

    def _start(self) -> None:
        pass

    def _stop(self) -> None:
        pass

    def run(self, fn, tasks, *, timeout_s=None):
        for key, payload in tasks:
            started = time.perf_counter()
            try:
                value, status, message = fn(payload), "ok", ""
            except Exception as exc:
                value, status, message = None, "failed", one_line(exc)
            seconds = time.perf_counter() - started
            if timeout_s is not None and seconds > timeout_s:
                value, status = None, "timeout"
                message = _timeout_message(timeout_s, seconds) + " (serial: not enforced)"
            yield TaskResult(key, value, status, message, seconds)


def _pool_worker(connection) -> None:
    """A pool worker's loop: receive ``(fn, payload)``, send back ``(status, value, message,
    seconds)``; ``None`` or a closed pipe ends it. Ctrl-C is the driver's to handle.

    Each worker leads its own session, as Ray's workers do: Linux's autogroup scheduler gives
    every session an equal share of the CPUs, so workers left in the driver's session would
    share one session's share on a loaded machine instead of one each."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.setsid()
    _die_with_parent()
    while True:
        try:
            message = connection.recv()
        except EOFError:
            return
        if message is None:
            return
        fn, payload = message
        started = time.perf_counter()
        try:
            reply = ("ok", fn(payload), "")
        except Exception as exc:
            reply = ("failed", None, one_line(exc))
        seconds = time.perf_counter() - started
        try:
            connection.send((*reply, seconds))
        except Exception as exc:  # a return value that cannot be pickled
            connection.send(("failed", None, f"cannot return the result: {one_line(exc)}",
                             seconds))


PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Linux: be killed when the thread that started this process ends, so that a worker
    running (or hanging in) a task never outlives a driver killed by SIGKILL."""
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the driver died before the request took effect
        os._exit(1)


@dataclass(eq=False)  # a worker is itself: compared by identity
class _PoolWorker:
    process: Any
    connection: Any
    key: str | None = None
    started: float = 0.0


class PoolEngine(Engine):
    """A pool of worker processes that the driver can kill: one task at a time per worker, a
    worker past its task's deadline is killed and replaced. Workers are spawned (not forked),
    so a driver that runs Ray, or other threads, is safe to fork from. On Linux a worker is
    killed when the thread that opened the engine ends (``PR_SET_PDEATHSIG``): open and use
    an engine from one thread."""

    name: EngineName = "pool"

    def __init__(self, workers: int, threads_per_task: int = 1,
                 warm_up: Callable[[], object] | None = None):
        super().__init__(workers, threads_per_task, warm_up)
        self._context = multiprocessing.get_context("spawn")
        self._pool: list[_PoolWorker] = []

    def _start(self) -> None:
        self._pool = [self._spawn() for _ in range(self.workers)]

    def _spawn(self) -> _PoolWorker:
        driver_end, worker_end = self._context.Pipe()
        process = self._context.Process(target=_pool_worker, args=(worker_end,), daemon=True,
                                        name="hoap2-engine-pool")
        with _environment(thread_environment(self.threads_per_task)):  # inherited at spawn
            process.start()
        worker_end.close()
        return _PoolWorker(process, driver_end)

    def _stop(self) -> None:
        for worker in self._pool:
            with contextlib.suppress(OSError):
                worker.connection.send(None)
        deadline = time.monotonic() + KILL_GRACE_S
        for worker in self._pool:
            worker.process.join(max(0.0, deadline - time.monotonic()))
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(KILL_GRACE_S)
            worker.connection.close()
        self._pool = []

    def _replace(self, worker: _PoolWorker) -> None:
        """Kill ``worker`` (if it still runs) and put a fresh one in its place."""
        worker.process.kill()
        worker.process.join(KILL_GRACE_S)
        worker.connection.close()
        self._pool[self._pool.index(worker)] = self._spawn()

    def run(self, fn, tasks, *, timeout_s=None):
        pending = iter(tasks)
        exhausted = False
        busy: list[_PoolWorker] = []
        try:
            while True:
                while not exhausted and len(busy) < len(self._pool):
                    try:
                        key, payload = next(pending)
                    except StopIteration:
                        exhausted = True
                        break
                    worker = next(w for w in self._pool if w not in busy)
                    try:
                        worker.connection.send((fn, payload))
                    except Exception as exc:  # a payload or fn that cannot be pickled
                        yield TaskResult(key, None, "failed",
                                         f"cannot send the task: {one_line(exc)}", 0.0)
                        continue
                    worker.key, worker.started = key, time.perf_counter()
                    busy.append(worker)
                if not busy:
                    return
                wait_s = None
                if timeout_s is not None:
                    first_deadline = min(w.started for w in busy) + timeout_s
                    wait_s = max(0.0, first_deadline - time.perf_counter())
                ready = set(wait_for_ready(
                    [w.connection for w in busy] + [w.process.sentinel for w in busy], wait_s))
                now = time.perf_counter()
                for worker in list(busy):
                    result = self._result(worker, ready, now, timeout_s)
                    if result is not None:
                        busy.remove(worker)
                        yield result
        except BaseException:  # Ctrl-C, or the caller stopped iterating: abandon the tasks
            for worker in busy:
                self._replace(worker)
            raise

    def _result(self, worker: _PoolWorker, ready: set, now: float,
                timeout_s: float | None) -> TaskResult | None:
        """``worker``'s task's result if it has one (replacing a dead or late worker)."""
        seconds = now - worker.started
        if worker.connection in ready:
            try:
                status, value, message, seconds = worker.connection.recv()
                return TaskResult(worker.key, value, status, message, seconds)
            except (EOFError, OSError):  # it died while sending
                pass
        elif worker.process.sentinel not in ready:
            if timeout_s is None or seconds < timeout_s:
                return None
            self._replace(worker)
            return TaskResult(worker.key, None, "timeout", _timeout_message(timeout_s, seconds)
                              + "; its worker was killed", seconds)
        worker.process.join(KILL_GRACE_S)
        message = f"its worker process died ({_exit_description(worker.process.exitcode)})"
        self._replace(worker)
        return TaskResult(worker.key, None, "failed", message, seconds)


def _exit_description(exitcode: int | None) -> str:
    if exitcode is None:
        return "exit status unknown"
    if exitcode < 0:
        return f"killed by {signal.Signals(-exitcode).name}"
    return f"exit code {exitcode}"


@contextlib.contextmanager
def _environment(variables: dict[str, str]) -> Iterator[None]:
    """``os.environ`` with ``variables`` set, for a child process to inherit; restored after."""
    previous = {name: os.environ.get(name) for name in variables}
    os.environ.update(variables)
    try:
        yield
    finally:
        for name, value in previous.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _ray_call(fn: Callable[[Any], Any], payload: Any) -> tuple[Any, float]:
    """A task on a Ray worker: ``fn(payload)`` and its wall time, s."""
    started = time.perf_counter()
    value = fn(payload)
    return value, time.perf_counter() - started


class RayEngine(Engine):
    """Tasks on Ray: by default an embedded local Ray of ``workers × threads_per_task`` CPUs,
    started in-process; with ``address``, the cluster there (``ray start --head`` / ``ray start
    --address``). Each task reserves ``threads_per_task`` CPUs.

    An embedded Ray runs beside a reaper process, which records every process the driver starts
    and, when the driver ends (however: even SIGKILL, which Ray's own agents outlive), kills those
    still running (Linux: it reads ``/proc``).

    A task's deadline counts from when a CPU is free for it: the first ``workers`` tasks from
    their submission, each later one from the result that freed its CPU (Ray runs tasks of the
    same shape in the order they were submitted). A task past it is force-cancelled, which kills
    its worker process; Ray starts another. Tasks are not retried: a worker that dies fails its
    task."""

    name: EngineName = "ray"

    def __init__(self, workers: int, address: str | None = None, threads_per_task: int = 1,
                 warm_up: Callable[[], object] | None = None):
        super().__init__(workers, threads_per_task, warm_up)
        self.address = address
        self._remote: Any = None
        self._started_ray = False
        self._reaper: subprocess.Popen | None = None

    def _start(self) -> None:
        import ray

        options: dict[str, Any] = {
            "runtime_env": {"env_vars": thread_environment(self.threads_per_task)},
            "logging_level": "warning", "log_to_driver": True, "configure_logging": True,
        }
        if self.address is None:
            # A task reserves its threads as CPUs, so that ``workers`` tasks run at once. Ray
            # nices its workers (15) by default: they would then yield their cores to every
            # other process (the driver, Ray's own daemons, anything else running), whereas
            # the batch is the job; Ray's job manager runs its drivers' workers at 0 too.
            # address "local": a new instance even where a cluster started by `ray start` runs
            # (ray.init would join that one, through RAY_ADDRESS or Ray's session file).
            options.update(address="local", num_cpus=self.workers * self.threads_per_task,
                           include_dashboard=False, _system_config={"worker_niceness": 0})
            self._reaper = _start_reaper()
        else:
            _check_reachable(self.address)
            options["address"] = self.address
        try:
            ray.init(**options)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            self._stop_reaper()
            where = f"the Ray cluster at {self.address}" if self.address else "a local Ray"
            raise EngineError(f"cannot start {where}: {one_line(exc)}") from exc
        self._started_ray = True
        self._remote = ray.remote(num_cpus=self.threads_per_task, max_retries=0)(_ray_call)

    def _stop(self) -> None:
        try:
            if self._started_ray:
                import ray

                ray.shutdown()
                self._started_ray = False
        finally:
            self._stop_reaper()

    def _stop_reaper(self) -> None:
        """Close the reaper's pipe: it kills what Ray left running, and exits."""
        if self._reaper is not None:
            self._reaper.stdin.close()
            try:
                self._reaper.wait(KILL_GRACE_S + REAPER_POLL_S)
            except subprocess.TimeoutExpired:
                self._reaper.kill()
            self._reaper = None

    def run(self, fn, tasks, *, timeout_s=None):
        import ray

        pending = iter(tasks)
        exhausted = False
        in_flight: dict[Any, list] = {}  # ref -> [key, deadline clock's start or None]
        fn_ref = ray.put(fn)
        try:
            while True:
                while not exhausted and len(in_flight) < IN_FLIGHT_PER_WORKER * self.workers:
                    try:
                        key, payload = next(pending)
                    except StopIteration:
                        exhausted = True
                        break
                    running = sum(start is not None for _, start in in_flight.values())
                    clock = time.perf_counter() if running < self.workers else None
                    in_flight[self._remote.remote(fn_ref, payload)] = [key, clock]
                if not in_flight:
                    return
                wait_s = None
                started = [start for _, start in in_flight.values() if start is not None]
                if timeout_s is not None and started:
                    wait_s = max(0.0, min(started) + timeout_s - time.perf_counter())
                ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=wait_s)
                for ref in ready:
                    key, clock = in_flight.pop(ref)
                    self._start_next_clock(in_flight)
                    yield self._result(ray, ref, key, clock)
                if timeout_s is None:
                    continue
                now = time.perf_counter()
                for ref, (key, clock) in list(in_flight.items()):
                    if clock is not None and now - clock >= timeout_s:
                        ray.cancel(ref, force=True)
                        del in_flight[ref]
                        self._start_next_clock(in_flight)
                        yield TaskResult(key, None, "timeout", _timeout_message(
                            timeout_s, now - clock) + "; its worker was killed", now - clock)
        except BaseException:  # Ctrl-C, or the caller stopped iterating: abandon the tasks
            for ref in in_flight:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            raise

    @staticmethod
    def _start_next_clock(in_flight: dict[Any, list]) -> None:
        """A CPU was freed: the oldest queued task starts on it now."""
        for entry in in_flight.values():
            if entry[1] is None:
                entry[1] = time.perf_counter()
                return

    @staticmethod
    def _result(ray, ref, key: str, clock: float | None) -> TaskResult:
        elapsed = time.perf_counter() - (clock or time.perf_counter())
        try:
            value, seconds = ray.get(ref)
        except ray.exceptions.RayTaskError as exc:  # the task raised: report its own error
            cause = exc.cause if isinstance(exc.cause, BaseException) else exc
            return TaskResult(key, None, "failed", one_line(cause), elapsed)
        except ray.exceptions.WorkerCrashedError:
            return TaskResult(key, None, "failed", "its worker process died", elapsed)
        except ray.exceptions.RayError as exc:
            return TaskResult(key, None, "failed", one_line(exc), elapsed)
        return TaskResult(key, value, "ok", "", seconds)


CONNECT_TIMEOUT_S = 5.0
"""How long a cluster's address is tried before it is reported unreachable (``ray.init``
itself retries for minutes)."""


def _check_reachable(address: str) -> None:
    """``EngineError`` unless something listens at ``address`` (HOST:PORT; other forms, such
    as ``auto`` or ``ray://...``, are left to Ray)."""
    import socket

    host, _, port = address.rpartition(":")
    if not host or not port.isdigit() or "/" in address:
        return
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise EngineError(f"cannot start the Ray cluster at {address}: nothing answers there "
                          f"({exc.strerror or type(exc).__name__}); start its head with "
                          "'ray start --head', or check the address") from None


def _start_reaper() -> subprocess.Popen:
    """A process that reaps this driver's Ray processes when its stdin closes (``reap``)."""
    package_root = str(Path(__file__).resolve().parents[1])
    code = (f"import sys; sys.path.insert(0, {package_root!r}); "
            f"from hoap2_description.engine import reap; reap({os.getpid()})")
    reaper = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, start_new_session=True)
    reaper.stdout.readline()  # its first record is taken: what runs now is not Ray's
    return reaper


def reap(driver_pid: int) -> None:
    """The reaper's loop: every ``REAPER_POLL_S``, record the processes descending from
    ``driver_pid`` that were not there at the start; once stdin closes (the driver stopped
    its engine, or died), terminate those still running, then kill them after a grace period.
    A process is recognised by its pid and its start time, so a reused pid is never killed."""
    before = _descendants(driver_pid)
    print("ready", flush=True)
    seen: dict[int, int] = {}
    while True:
        seen.update((pid, start) for pid, start in _descendants(driver_pid).items()
                    if pid != os.getpid() and before.get(pid) != start)
        if select.select([sys.stdin], [], [], REAPER_POLL_S)[0] and not sys.stdin.readline():
            break
    for signum in (signal.SIGTERM, signal.SIGKILL):
        alive = {pid: start for pid, start in seen.items() if _start_time(pid) == start}
        for pid in alive:
            with contextlib.suppress(OSError):
                os.kill(pid, signum)
        deadline = time.monotonic() + KILL_GRACE_S / 2
        while alive and time.monotonic() < deadline:
            time.sleep(0.1)
            alive = {pid: start for pid, start in alive.items() if _start_time(pid) == start}
        seen = alive


def _start_time(pid: int) -> int | None:
    """The start time of process ``pid`` (clock ticks since boot; None if it is gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[19])


def _descendants(root: int) -> dict[int, int]:
    """Every process below ``root`` in the process tree: pid -> start time (empty without
    ``/proc``)."""
    children: dict[int, list[int]] = {}
    starts: dict[int, int] = {}
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        pid = int(entry.name)
        children.setdefault(int(fields[1]), []).append(pid)
        starts[pid] = int(fields[19])
    found, stack = {}, list(children.get(root, []))
    while stack:
        pid = stack.pop()
        found[pid] = starts[pid]
        stack.extend(children.get(pid, []))
    return found


def make_engine(name: EngineName, *, workers: int, address: str | None = None,
                threads_per_task: int = 1,
                warm_up: Callable[[], object] | None = None) -> Engine:
    """The engine ``name`` with ``workers`` parallel tasks (``serial`` runs one at a time);
    ``address`` (Ray only) joins a Ray cluster; ``threads_per_task`` caps each task's threads;
    ``warm_up``, a module-level function, runs once in each worker when the engine starts
    (counted in ``startup_s``), so that what every task needs first (imports, a worker
    process of Ray's) is ready before the first task's clock starts. A warm-up that fails
    raises ``EngineError``."""
    if name not in ENGINE_NAMES:
        raise EngineError(f"engine '{name}': expected one of {', '.join(ENGINE_NAMES)}")
    if not isinstance(workers, int) or workers < 1:
        raise EngineError(f"workers {workers!r}: expected a whole number, 1 or more")
    if not isinstance(threads_per_task, int) or threads_per_task < 1:
        raise EngineError(f"threads_per_task {threads_per_task!r}: expected a whole number, "
                          "1 or more")
    if address is not None and name != "ray":
        raise EngineError(f"address {address}: only the ray engine joins a cluster")
    if name == "serial":
        return SerialEngine(1, threads_per_task, warm_up)
    if name == "pool":
        return PoolEngine(workers, threads_per_task, warm_up)
    return RayEngine(workers, address, threads_per_task, warm_up)
