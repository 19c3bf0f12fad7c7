"""Links that outlive their connection: a serial cable unplugged and replugged, a TCP peer
restarted, without the autopilot process restarting.

A :class:`Link` owns one :class:`~asr_autopilot.io.mavlink_io.MavlinkEndpoint` at a time.
When the endpoint fails (an OSError reading or writing) the link closes it and is *down*;
:meth:`Link.poll` reopens it, at most once per ``retry_s``. Nothing here raises once the
link is open: the node keeps running and judges the link by :attr:`Link.up` and
:attr:`Link.last_heard_s`.

What "down" can mean depends on the transport:

* serial and ``tcp:``: the port or connection failed; reopened by :meth:`Link.poll`.
* ``udpout:``: UDP is connectionless, so the socket never fails when the peer goes away:
  the link stays up and only silence shows it. The caller judges liveness from
  :attr:`Link.last_heard_s`. The socket is connected to the peer: datagrams from any
  other address are dropped by the kernel.
* ``udpin:`` (and ``udp:``, which pymavlink opens as ``udpin:``): likewise up while the
  socket is open; it keeps the endpoint's one-peer rule (the first address that speaks
  MAVLink, replaced only after it has been silent). Its port is bound exclusively: a
  second process cannot bind it too (it fails with "port already in use").
* ``tcpin:``: up while it listens; it serves one client at a time (a client that
  leaves, or whose connection fails, frees the place for the next; see
  :class:`~asr_autopilot.io.mavlink_io.MavlinkEndpoint`). Sends while no client is
  connected are dropped.
* ``udpbcast:``: sends to a broadcast address until a peer answers with MAVLink, then to
  that peer only (the socket is connected to it); up while the socket is open.
"""

from __future__ import annotations

import errno
import os
import re
import socket
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from types import TracebackType
from typing import Any

from asr_autopilot.errors import AsrError
from asr_autopilot.io.intake import Intake
from asr_autopilot.io.mavlink_io import Incoming, LinkStats, MavlinkEndpoint, wait_readable
from asr_autopilot.io.signing import SigningKey

#: Baud rate of a serial link whose url gives none.
DEFAULT_BAUD = 115200

_NETWORK = ("udpin", "udpout", "tcp", "tcpin", "udpbcast")
#: Network kinds that listen (port 0: one of the system's choice), as opposed to send.
_LISTENING = ("udpin", "tcpin")
#: pymavlink's other names for a kind: it opens ``udp:`` as ``udpin:`` (mavlink_connection
#: passes input=True).
_ALIASES = {"udp": "udpin"}
_SCHEME = re.compile(r"([A-Za-z][A-Za-z0-9+.-]*):")
_DIGITS = re.compile(r"[0-9]+")


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 nobody is bound to right now (for local processes and
    tests; another process may still take it before it is used)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LinkOpenError(AsrError, OSError):
    """A link cannot be opened; the message is one line naming the link and the problem."""


def _fail(url: str, problem: str) -> LinkOpenError:
    return LinkOpenError(f"{url}: {problem}")


def parse_url(url: str) -> str:
    """Check a link address and return it in the form pymavlink is given.

    ``udpin:HOST:PORT`` (listen; ``udp:HOST:PORT`` is the same, and comes back as
    ``udpin:``), ``udpout:HOST:PORT`` (send to), ``udpbcast:HOST:PORT`` (broadcast to
    HOST, e.g. ``192.168.2.255``, until a peer answers), ``tcp:HOST:PORT`` (connect to),
    ``tcpin:HOST:PORT`` (listen for one TCP client), or a serial device
    ``DEVICE[,BAUD]`` (``/dev/ttyUSB0,921600``; baud 115200 if not given), which comes
    back with its baud rate: ``/dev/ttyUSB0,115200``. Any host is allowed (a ground
    station on the LAN), IPv4 or a name. Raises :class:`LinkOpenError` naming the
    problem.
    """
    text = url.strip()
    if not text:
        raise _fail(repr(url), "empty link address")
    scheme = _SCHEME.match(text)
    if scheme is None:
        return _parse_serial(text)
    given_kind = scheme.group(1).lower()
    kind = _ALIASES.get(given_kind, given_kind)
    if kind not in _NETWORK:
        raise _fail(
            text,
            f"unknown link type {kind!r} (want udpin:, udp:, udpout:, udpbcast:, tcp:, "
            "tcpin: or a serial device)",
        )
    host, colon, port_text = text[scheme.end() :].rpartition(":")
    if not colon:
        raise _fail(text, f"missing port number (want {given_kind}:HOST:PORT)")
    if not host:
        raise _fail(text, f"missing host (want {given_kind}:HOST:PORT)")
    if ":" in host or any(c.isspace() for c in host):
        raise _fail(text, f"bad host {host!r} (IPv6 addresses are not supported)")
    if not _DIGITS.fullmatch(port_text):
        raise _fail(text, f"port {port_text!r} is not a number")
    port = int(port_text)
    lowest = 0 if kind in _LISTENING else 1  # HOST:0 listens on a port of the system's choice
    if not lowest <= port <= 65535:
        raise _fail(text, f"port {port} is out of range {lowest}..65535")
    return f"{kind}:{host}:{port}"


def _parse_serial(text: str) -> str:
    device, comma, baud_text = text.partition(",")
    device = device.strip()
    baud_text = baud_text.strip()
    if not device:
        raise _fail(text, "missing serial device (want DEVICE[,BAUD])")
    if not comma:
        return f"{device},{DEFAULT_BAUD}"
    if not _DIGITS.fullmatch(baud_text):
        raise _fail(text, f"baud rate {baud_text!r} is not an integer")
    baud = int(baud_text)
    if baud <= 0:
        raise _fail(text, "baud rate must be positive")
    return f"{device},{baud}"


def _one_line(text: str) -> str:
    return " ".join(text.split())


class Link:
    """One MAVLink link by address, reopened when its connection fails.

    Opens at once (:class:`LinkOpenError` if it cannot); from then on no method raises.
    ``url`` is the normalised address (see :func:`parse_url`); messages name the link as
    ``"<name> link <address as given>"``. With ``signing`` the link signs what it sends
    and refuses what is not validly signed (see :mod:`asr_autopilot.io.signing`).
    """

    def __init__(
        self,
        url: str,
        system_id: int,
        component_id: int,
        *,
        name: str,
        retry_s: float = 1.0,
        signing: SigningKey | None = None,
        flood_guard: bool = False,
    ) -> None:
        """``flood_guard``: what arrives goes through an :class:`~.intake.Intake` (the
        ground station's link: a flood there must not starve the control loop)."""
        self.name = name
        self.signing = signing
        self.flood_guard = flood_guard
        self._given = url.strip()
        try:
            self.url = parse_url(url)
        except LinkOpenError as err:
            raise LinkOpenError(f"{name} link {err}") from None
        self.system_id = system_id
        self.component_id = component_id
        self.retry_s = retry_s
        self.reconnects = 0
        """Times the link was re-established after going down."""
        self.last_heard_s: float | None = None
        """``time.monotonic()`` when the last valid message arrived; None before the first."""
        self.last_error: str | None = None
        """Why the link last went down or last failed to reopen (one line), or None."""
        self._closed_stats = LinkStats()
        self._closed = False
        self._last_attempt_s = time.monotonic()
        self._endpoint: MavlinkEndpoint | None = self._open()

    # -- opening -------------------------------------------------------------------

    def _open(self) -> MavlinkEndpoint:
        """A new endpoint, or LinkOpenError with a one-line reason."""
        target = self.url
        kind = target.split(":", 1)[0] if _SCHEME.match(target) else "serial"
        try:
            if kind == "serial":
                device, baud = target.rsplit(",", 1)
                if ":" in device:  # pymavlink would take it for host:port (by-path names)
                    device = os.path.realpath(device)
                    if ":" in device:
                        raise self._error("serial device names with ':' are not supported")
                target = f"{device},{baud}"
            else:
                host, port = target.split(":")[1:]
                if kind in ("udpout", "udpbcast"):  # pymavlink would silently drop every send
                    socket.getaddrinfo(host, int(port), socket.AF_INET, socket.SOCK_DGRAM)
            return MavlinkEndpoint(
                target,
                self.system_id,
                self.component_id,
                autoreconnect=False,
                signing=self.signing,
                intake=Intake() if self.flood_guard else None,
            )
        except LinkOpenError:
            raise
        except Exception as err:  # OSError, or pymavlink's ValueError for what it cannot parse
            raise self._error(_open_problem(kind, self.url, err)) from None

    def _error(self, problem: str) -> LinkOpenError:
        return LinkOpenError(_one_line(f"{self.name} link {self._given}: {problem}"))

    def poll(self, now_s: float | None = None) -> bool:
        """If down and ``retry_s`` has passed since the last attempt, try to reopen.

        True if it reopened (``reconnects`` counts it). ``now_s`` is ``time.monotonic()``
        by default. Never raises; a failed attempt is described in ``last_error``. Does
        nothing after :meth:`close`.
        """
        if self._endpoint is not None or self._closed:
            return False
        now = time.monotonic() if now_s is None else now_s
        if now - self._last_attempt_s < self.retry_s:
            return False
        self._last_attempt_s = now
        try:
            self._endpoint = self._open()
        except LinkOpenError as err:
            self.last_error = str(err)
            return False
        self.reconnects += 1
        return True

    def _drop(self, endpoint: MavlinkEndpoint, err: BaseException) -> None:
        """Close a failed endpoint (if it is still the current one): the link is down."""
        if endpoint is not self._endpoint:
            return
        reason = getattr(err, "strerror", None) or str(err)
        self.last_error = _one_line(f"{self.name} link {self._given}: lost: {reason}")
        self._retire(endpoint)

    def _retire(self, endpoint: MavlinkEndpoint, drain_s: float = 0.0) -> None:
        self._endpoint = None
        self._closed_stats.add(endpoint.stats)
        with suppress(OSError):  # a dead port may fail to close; it is given up anyway
            endpoint.close(drain_s)

    # -- state ---------------------------------------------------------------------

    @property
    def up(self) -> bool:
        """A connection is open now (for UDP: the socket; see the module docstring)."""
        return self._endpoint is not None

    @property
    def stats(self) -> LinkStats:
        """What arrived, summed over every connection the link has had (a snapshot)."""
        total = LinkStats()
        total.add(self._closed_stats)
        if self._endpoint is not None:
            total.add(self._endpoint.stats)
        return total

    @property
    def peer(self) -> tuple[str, int] | None:
        """udpin: the address of the one peer heard (None before, or while down)."""
        return None if self._endpoint is None else self._endpoint.peer

    @property
    def backlog(self) -> int:
        """Messages its flood guard holds, still to be decoded (0 without one)."""
        intake = None if self._endpoint is None else self._endpoint.intake
        return 0 if intake is None else intake.waiting

    def fileno(self) -> int | None:
        """Descriptor to wait on for incoming data; None while down."""
        endpoint = self._endpoint
        if endpoint is None:
            return None
        try:
            return endpoint.fileno()
        except (OSError, ValueError) as err:
            self._drop(endpoint, err)
            return None

    # -- I/O -----------------------------------------------------------------------

    def receive(self) -> list[Incoming]:
        """Every valid message that has arrived; never blocks, never raises.

        A failing port (OSError) closes the connection and leaves the link down.
        """
        endpoint = self._endpoint
        if endpoint is None:
            return []
        try:
            got = endpoint.receive()
        except OSError as err:
            self._drop(endpoint, err)
            return []
        if got:
            self.last_heard_s = time.monotonic()
        return got

    def send(self, name: str, **fields: Any) -> None:
        """Send message ``name`` with its fields; dropped while down; never raises."""
        endpoint = self._endpoint
        if endpoint is None:
            return
        try:
            endpoint.send(name, **fields)
        except OSError as err:
            self._drop(endpoint, err)

    def send_raw(self, data: bytes) -> None:
        """Write bytes as they are (tests and fuzzing: frames pymavlink would not make)."""
        endpoint = self._endpoint
        if endpoint is None:
            return
        try:
            endpoint.send_raw(data)
        except OSError as err:
            self._drop(endpoint, err)

    @contextmanager
    def batch(self) -> Iterator[None]:
        """Send what is sent inside the block as one write (see MavlinkEndpoint.batch).

        Harmless while down: the sends are dropped.
        """
        endpoint = self._endpoint
        if endpoint is None:
            yield
            return
        endpoint.begin_batch()
        try:
            yield
        finally:
            try:
                endpoint.end_batch()
            except OSError as err:
                self._drop(endpoint, err)

    def close(self, drain_s: float = 0.0) -> None:
        """Close the connection for good: :meth:`poll` no longer reopens it.

        With ``drain_s`` > 0 what was sent is delivered first (TCP: up to ``drain_s``
        for the peer to read it and close; serial: flushed; see
        :meth:`MavlinkEndpoint.close`).
        """
        self._closed = True
        if self._endpoint is not None:
            self._retire(self._endpoint, drain_s)

    def __enter__(self) -> Link:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _open_problem(kind: str, url: str, err: BaseException) -> str:
    """One line on why a link did not open."""
    if isinstance(err, socket.gaierror):
        host = url.split(":")[1]
        return f"cannot resolve host {host!r}"
    code = getattr(err, "errno", None)
    reason = os.strerror(code) if isinstance(code, int) and code > 0 else str(err)
    if kind == "serial":
        return f"cannot open serial port: {reason}"
    if code == errno.EADDRINUSE:
        return "port already in use"
    if code == errno.EADDRNOTAVAIL:
        return "address not available on this machine"
    if code == errno.ECONNREFUSED:
        return "connection refused"
    return f"cannot open: {reason}"


def wait_any(links: Sequence[Link], timeout_s: float, spin_s: float = 0.0) -> list[Link]:
    """Block until one of the up links is readable or ``timeout_s`` passes.

    Returns the readable links, in the order given. With ``spin_s`` > 0 it first polls
    without sleeping for up to that long (see :func:`.mavlink_io.wait_readable`). With
    no link up it just waits ``timeout_s`` (for :meth:`Link.poll` to be called again)
    and returns [].
    """
    by_fd: dict[int, Link] = {}
    for link in links:
        fd = link.fileno()
        if fd is not None:
            by_fd.setdefault(fd, link)
    timeout_s = max(0.0, timeout_s)
    if not by_fd:
        time.sleep(timeout_s)
        return []
    ready = set(wait_readable(list(by_fd), timeout_s, spin_s))
    return [link for link in links if link.fileno() in ready]
