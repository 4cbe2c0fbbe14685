"""A loop that runs in a daemon thread until stopped: the bridge server and the fault proxy."""

from __future__ import annotations

import threading
from typing import Self


class BackgroundLoop:
    """Subclasses implement ``_loop`` (return once ``_stop`` is set) and ``_release`` (close
    sockets); ``start``/``stop`` and the context manager run it in a thread of ``thread_name``."""

    thread_name = "hw-loop"

    def __init__(self) -> None:
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _loop(self) -> None:
        raise NotImplementedError

    def _release(self) -> None:
        raise NotImplementedError

    def start(self) -> Self:
        """Run the loop in a background thread."""
        self._thread = threading.Thread(target=self._loop, name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the loop, wait for it, and release its resources."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self._release()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(self, *exc_info) -> None:
        self.stop()
