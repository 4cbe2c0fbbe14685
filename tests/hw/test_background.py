import threading

import pytest

from hw.background import BackgroundLoop


class Counter(BackgroundLoop):
    """Counts turns of its loop until stopped; records that it released its resources."""

    thread_name = "test-counter"

    def __init__(self):
        super().__init__()
        self.turns = 0
        self.released = 0
        self.running = threading.Event()

    def _loop(self):
        while not self._stop.is_set():
            self.turns += 1
            self.running.set()
            self._stop.wait(0.001)

    def _release(self):
        self.released += 1


def _threads(name):
    return [t for t in threading.enumerate() if t.name == name]


def test_start_runs_the_loop_in_a_named_daemon_thread_until_stop():
    loop = Counter()
    assert loop.start() is loop
    assert loop.running.wait(2.0)
    (thread,) = _threads("test-counter")
    assert thread.daemon
    loop.stop()
    assert not thread.is_alive() and loop.released == 1
    turns = loop.turns
    assert turns > 0
    thread.join(0.01)
    assert loop.turns == turns  # nothing runs after stop


def test_the_context_manager_stops_and_releases_even_on_error():
    with pytest.raises(RuntimeError, match="boom"), Counter() as loop:
        assert loop.running.wait(2.0)
        raise RuntimeError("boom")
    assert loop.released == 1 and not _threads("test-counter")


def test_stop_without_start_still_releases():
    loop = Counter()
    loop.stop()
    assert loop.released == 1 and loop.turns == 0


def test_the_base_class_has_no_loop_of_its_own():
    with pytest.raises(NotImplementedError):
        BackgroundLoop()._loop()
