"""The fault-injecting UDP relay the link tests use (tests/harness/udp_proxy.py)."""

from __future__ import annotations

import select
import socket
import time

from tests.harness.udp_proxy import LOCALHOST, Faults, UdpProxy


def _pair() -> tuple[socket.socket, socket.socket]:
    far = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    far.bind((LOCALHOST, 0))
    near = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    near.bind((LOCALHOST, 0))
    return near, far


def _ready(sock: socket.socket) -> list[bytes]:
    """What has arrived on a non-blocking socket."""
    out = []
    while True:
        try:
            out.append(sock.recv(65535))
        except BlockingIOError:
            return out


def _drain(sock: socket.socket, quiet_s: float = 0.3) -> list[bytes]:
    """Everything that arrives until nothing has for ``quiet_s``."""
    sock.settimeout(quiet_s)
    out = []
    while True:
        try:
            out.append(sock.recv(65535))
        except TimeoutError:
            return out


def test_it_relays_both_ways_and_drops_the_share_it_is_told_to() -> None:
    near, far = _pair()
    with UdpProxy(far.getsockname()[1], Faults(drop=0.3), seed=3) as proxy:
        got: list[bytes] = []
        far.setblocking(False)
        for i in range(400):
            near.sendto(b"x%03d" % i, (LOCALHOST, proxy.port))
            c = proxy.counters[True]
            deadline = time.monotonic() + 5.0
            while c.passed + c.dropped < i + 1 and time.monotonic() < deadline:
                select.select([far], [], [], 0.001)  # wait for the relay to take it
                got += _ready(far)
        got += _drain(far)
        c = proxy.counters[True]
        assert len(got) == c.passed and c.passed + c.dropped == 400
        assert 80 < c.dropped < 160  # 30 % of 400, give or take
        assert len(set(got)) == len(got)  # nothing duplicated
    with UdpProxy(far.getsockname()[1]) as proxy:
        # answers come back to whoever sent to the proxy
        near.sendto(b"ping", (LOCALHOST, proxy.port))
        far.settimeout(2.0)
        data, relay = far.recvfrom(100)
        far.sendto(b"pong", relay)
        near.settimeout(2.0)
        assert (data, near.recv(100)) == (b"ping", b"pong")
    near.close()
    far.close()


def test_duplicates_delays_reorders_corrupts_and_cuts() -> None:
    near, far = _pair()
    faults = Faults(duplicate=1.0, corrupt=1.0, delay_s=0.2, jitter_s=0.05)
    with UdpProxy(far.getsockname()[1], faults, seed=1) as proxy:
        sent = time.monotonic()
        near.sendto(b"\xfdabcdef", (LOCALHOST, proxy.port))
        far.settimeout(2.0)
        first = far.recv(100)
        assert time.monotonic() - sent >= 0.2  # held back
        second = far.recv(100)
        assert first == second and first != b"\xfdabcdef" and first[0] == 0xFD
        proxy.faults = Faults()
        proxy.cut(0.5)
        near.sendto(b"during the cut", (LOCALHOST, proxy.port))
        deadline = time.monotonic() + 5.0
        while proxy.counters[True].cut == 0 and time.monotonic() < deadline:
            select.select([far], [], [], 0.001)  # wait for the relay to take it
        assert proxy.counters[True].cut == 1 and _drain(far, 0.2) == []
    near.close()
    far.close()
