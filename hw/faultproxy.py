"""A UDP proxy that damages traffic on purpose: loss, delay, jitter, duplicates, garbage.

Put it between ``Hoap2Robot`` and the bridge (``Hoap2Robot(*proxy.address)``) to see how the link
copes with a bad network, in tests or against the real robot. Each direction has its own
``Faults``; every datagram's fate is counted, so a test can account for each one.
"""

from __future__ import annotations

import heapq
import select
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from hw.background import BackgroundLoop
from hw.protocol import SOCKET_BUFFER

DIRECTIONS = ("to_server", "to_client")
COUNTERS = ("received", "dropped", "duplicated", "garbage", "sent", "send_errors")


@dataclass(frozen=True)
class Faults:
    """What happens to the datagrams of one direction (probabilities per datagram).

    loss: dropped.   duplicate: sent twice (the copy with its own delay).
    delay: s added to every datagram.   jitter: s, uniform extra delay in [0, jitter] (reorders).
    garbage: an extra datagram of damaged bytes is sent as well (random bytes, a truncated or
        bit-flipped copy of the real one, or an oversized blob).
    """

    loss: float = 0.0
    duplicate: float = 0.0
    delay: float = 0.0
    jitter: float = 0.0
    garbage: float = 0.0


class FaultProxy(BackgroundLoop):
    """Forwards datagrams between one client and ``server`` (host, port), with ``Faults``.

    The client is whoever last sent to ``address``. Seeded: the same traffic gets the same faults.
    """

    def __init__(self, server: tuple[str, int], to_server: Faults = Faults(),
                 to_client: Faults = Faults(), seed: int = 0, host: str = "127.0.0.1"):
        super().__init__()
        self.server = server
        self.faults = {"to_server": to_server, "to_client": to_client}
        self.counters = {d: dict.fromkeys(COUNTERS, 0) for d in DIRECTIONS}
        self._rng = np.random.default_rng(seed)
        self._client_side, self._server_side = (self._socket(host), self._socket(host))
        self._client = None
        self._queue: list = []  # (due, order, direction, bytes)
        self._order = 0
        self._lock = threading.Lock()

    @staticmethod
    def _socket(host: str) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, SOCKET_BUFFER)
        sock.bind((host, 0))
        return sock

    @property
    def address(self) -> tuple[str, int]:
        """Where the client should send."""
        return self._client_side.getsockname()

    def set_faults(self, direction: str, faults: Faults) -> None:
        """Change one direction's faults while running (e.g. ``Faults(loss=1)`` cuts it)."""
        with self._lock:
            self.faults[direction] = faults

    thread_name = "hw-faultproxy"

    def _release(self) -> None:
        self._client_side.close()
        self._server_side.close()

    def _loop(self) -> None:
        sockets = [self._client_side, self._server_side]
        while not self._stop.is_set():
            timeout = 0.005
            if self._queue:
                timeout = min(timeout, max(0.0, self._queue[0][0] - time.monotonic()))
            readable, _, _ = select.select(sockets, [], [], timeout)
            for sock in readable:
                self._receive(sock)
            self._send_due()

    def _receive(self, sock: socket.socket) -> None:
        try:
            data, source = sock.recvfrom(65536)
        except OSError:
            return
        if sock is self._client_side:
            self._client = source
            direction = "to_server"
        else:
            direction = "to_client"
        counts = self.counters[direction]
        counts["received"] += 1
        with self._lock:
            faults = self.faults[direction]
        rng = self._rng
        if rng.random() < faults.garbage:
            counts["garbage"] += 1
            self._schedule(direction, self._damaged(data), faults)
        if rng.random() < faults.loss:
            counts["dropped"] += 1
            return
        self._schedule(direction, data, faults)
        if rng.random() < faults.duplicate:
            counts["duplicated"] += 1
            self._schedule(direction, data, faults)

    def _damaged(self, data: bytes) -> bytes:
        rng = self._rng
        kind = rng.integers(4)
        if kind == 0:
            return rng.bytes(int(rng.integers(1, 600)))
        if kind == 1:
            return data[: int(rng.integers(0, len(data)))]
        if kind == 2:
            flipped = bytearray(data)
            flipped[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
            return bytes(flipped)
        return rng.bytes(int(rng.integers(1100, 9000)))

    def _schedule(self, direction: str, data: bytes, faults: Faults) -> None:
        due = time.monotonic() + faults.delay + self._rng.uniform(0.0, faults.jitter)
        self._order += 1
        heapq.heappush(self._queue, (due, self._order, direction, data))

    def _send_due(self) -> None:
        now = time.monotonic()
        while self._queue and self._queue[0][0] <= now:
            _, _, direction, data = heapq.heappop(self._queue)
            if direction == "to_server":
                sock, target = self._server_side, self.server
            else:
                sock, target = self._client_side, self._client
            try:
                if target is None:  # nobody to deliver to yet
                    raise OSError("no client yet")
                sock.sendto(data, target)
                self.counters[direction]["sent"] += 1
            except OSError:
                self.counters[direction]["send_errors"] += 1
