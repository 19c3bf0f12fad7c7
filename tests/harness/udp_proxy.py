"""A UDP relay on 127.0.0.1 for tests that drops, delays, duplicates, reorders, corrupts
and cuts datagrams, each direction on its own seeded random stream.

    with UdpProxy(upstream_port=gcs_port, faults=Faults(drop=0.3)) as proxy:
        # point the sender at proxy.port instead of gcs_port

The side that sends first to :attr:`UdpProxy.port` is the "near" peer (its address is
learnt from that datagram); every datagram from it goes on to 127.0.0.1:upstream_port,
and every answer from there comes back to it. A thread relays; :meth:`UdpProxy.close`
stops it. Counters say what was done to how many datagrams.
"""

from __future__ import annotations

import heapq
import random
import select
import socket
import threading
import time
from dataclasses import dataclass, field
from types import TracebackType

from asr_autopilot.io.intake import split_frames

LOCALHOST = "127.0.0.1"


@dataclass
class Faults:
    """What happens to each datagram of one direction (probabilities 0..1, times in s)."""

    drop: float = 0.0
    duplicate: float = 0.0
    corrupt: float = 0.0
    """Flip one random byte (never the first: the frame's magic byte stays)."""
    delay_s: float = 0.0
    jitter_s: float = 0.0
    """Uniform extra delay in [0, jitter_s]: datagrams overtake one another (reorder)."""
    strip_ids: frozenset[int] = frozenset()
    """MAVLink message ids whose frames are cut out of every datagram (the rest goes on):
    a link that loses one kind of message, e.g. a board that never gets the overrides.
    May be changed while the relay runs."""


@dataclass
class Counters:
    passed: int = 0
    dropped: int = 0
    duplicated: int = 0
    corrupted: int = 0
    cut: int = 0
    stripped: int = 0
    """Frames cut out by ``strip_ids``."""


@dataclass(order=True)
class _Pending:
    due_s: float
    order: int
    data: bytes = field(compare=False)
    upstream: bool = field(compare=False)


class UdpProxy:
    """Relay between a near peer and 127.0.0.1:upstream_port, with faults both ways."""

    def __init__(
        self,
        upstream_port: int,
        faults: Faults | None = None,
        back_faults: Faults | None = None,
        seed: int = 0,
    ) -> None:
        self.upstream = (LOCALHOST, upstream_port)
        self.faults = faults or Faults()
        """Faults on datagrams from the near peer to upstream."""
        self.back_faults = back_faults or self.faults
        """Faults on datagrams from upstream back to the near peer."""
        self.counters = {True: Counters(), False: Counters()}
        """By direction: True = towards upstream."""
        self._rng = {True: random.Random(seed), False: random.Random(seed + 1)}
        self._near_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._near_sock.bind((LOCALHOST, 0))
        self._far_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._far_sock.bind((LOCALHOST, 0))
        for sock in (self._near_sock, self._far_sock):
            # Room for bursts: a datagram the kernel drops here is a fault not injected.
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.port: int = self._near_sock.getsockname()[1]
        self._near: tuple[str, int] | None = None
        self._cut_until_s = 0.0
        self._pending: list[_Pending] = []
        self._order = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="udp-proxy", daemon=True)
        self._thread.start()

    def cut(self, duration_s: float) -> None:
        """Drop everything, both ways, for the next ``duration_s`` seconds."""
        with self._lock:
            self._cut_until_s = time.monotonic() + duration_s

    def inject(self, data: bytes, upstream: bool) -> None:
        """Send ``data`` from the relay's own socket, past the faults: towards upstream
        (which takes it for the near peer's) or back to the near peer, once known."""
        sock, addr = (self._far_sock, self.upstream) if upstream else (self._near_sock, self._near)
        if addr is not None:
            sock.sendto(data, addr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._near_sock.close()
        self._far_sock.close()

    def __enter__(self) -> UdpProxy:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ----------------------------------------------------------------- relay
    def _run(self) -> None:
        socks = [self._near_sock, self._far_sock]
        while not self._stop.is_set():
            now = time.monotonic()
            wait = 0.05
            if self._pending:
                wait = max(0.0, min(wait, self._pending[0].due_s - now))
            readable, _, _ = select.select(socks, [], [], wait)
            for sock in readable:
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if sock is self._near_sock:
                    self._near = addr
                    self._admit(data, upstream=True)
                else:
                    self._admit(data, upstream=False)
            self._release(time.monotonic())

    def _admit(self, data: bytes, upstream: bool) -> None:
        faults = self.faults if upstream else self.back_faults
        counters = self.counters[upstream]
        rng = self._rng[upstream]
        now = time.monotonic()
        with self._lock:
            cut = now < self._cut_until_s
        if cut:
            counters.cut += 1
            return
        if rng.random() < faults.drop:
            counters.dropped += 1
            return
        if faults.strip_ids:
            data = self._strip(data, faults.strip_ids, counters)
            if not data:
                return
        copies = 1
        if rng.random() < faults.duplicate:
            copies = 2
            counters.duplicated += 1
        if len(data) > 1 and rng.random() < faults.corrupt:
            i = rng.randrange(1, len(data))
            data = data[:i] + bytes([data[i] ^ (1 + rng.randrange(255))]) + data[i + 1 :]
            counters.corrupted += 1
        for _ in range(copies):
            delay = faults.delay_s + rng.uniform(0.0, faults.jitter_s)
            self._order += 1
            heapq.heappush(self._pending, _Pending(now + delay, self._order, data, upstream))
        counters.passed += 1

    @staticmethod
    def _strip(data: bytes, ids: frozenset[int], counters: Counters) -> bytes:
        """``data`` without its frames of message ``ids`` (unchanged if it is not whole
        frames)."""
        frames = split_frames(data)
        if frames is None:
            return data
        kept = [f.data for f in frames if f.msg_id not in ids]
        counters.stripped += len(frames) - len(kept)
        return b"".join(kept)

    def _release(self, now_s: float) -> None:
        while self._pending and self._pending[0].due_s <= now_s:
            item = heapq.heappop(self._pending)
            try:
                if item.upstream:
                    self._far_sock.sendto(item.data, self.upstream)
                elif self._near is not None:
                    self._near_sock.sendto(item.data, self._near)
            except OSError:
                pass  # the peer is gone: like a network that loses it
