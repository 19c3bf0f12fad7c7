"""MAVLink endpoints: the one module of the project that touches pymavlink.

One :class:`MavlinkEndpoint` owns one pymavlink connection (and with it pymavlink's
module-level dialect state). Messages go out by name with keyword fields, optionally
batched into one write; messages come in as :class:`Incoming`, with undecodable bytes
counted, never raised; an :class:`OSError` (a serial device unplugged, a TCP peer
gone) is raised, for :mod:`asr_autopilot.io.links` to reopen the link. Both processes use
it: the SITL for its I/O-board link, the autopilot for its vehicle and ground-station
links.
"""

from __future__ import annotations

import errno
import math
import os
import select
import socket
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from typing import Any

from asr_autopilot.io.intake import Intake
from asr_autopilot.io.signing import SigningKey, signing_timestamp

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported: MAVLink 2 framing

from pymavlink import mavutil

#: Largest datagram read in one call (pymavlink's UDP_MAX_PACKET_LEN).
UDP_MAX_PACKET_LEN = 65535
#: Wall seconds between raising the signing clock to the wall clock (as MAVProxy does):
#: it counts one tick (10 us) per message sent, so an idle link falls behind.
SIGNING_CLOCK_PERIOD_S = 1.0
#: The first byte of a MAVLink 2 and of a MAVLink 1 frame.
_FRAME_STARTS = (b"\xfd", b"\xfe")
#: pymavlink's reason for a frame its signing check refused.
REFUSED_REASON = "Invalid signature"
#: Wall seconds a silent udpin peer keeps its place before another address may take it
#: (an autopilot restarted on a new source port).
PEER_TIMEOUT_S = 2.0
#: Datagrams one receive of a link with an :class:`~.intake.Intake` reads at most: the
#: rest wait in the kernel for the next (a loop that read until EAGAIN would never end
#: under a flood faster than it reads).
DATAGRAMS_PER_RECEIVE = 1024


@dataclass
class LinkStats:
    """What arrived on the link."""

    messages: int = 0
    bad_data: int = 0
    """Frames that failed to decode (bad CRC, truncated, unknown id, garbage bytes)."""
    foreign: int = 0
    """Datagrams from an address other than the peer's, dropped."""
    unsigned: int = 0
    """Signing on: messages refused for carrying no signature (MAVLink 1 frames too)."""
    bad_signature: int = 0
    """Signing on: messages refused for a wrong signature or a replayed or stale timestamp."""
    refused: dict[str, int] = field(default_factory=dict)
    """Signing on: the messages refused (unsigned or badly signed), by type."""
    coalesced: int = 0
    """With an intake: repeats of a message waiting to be decoded, dropped undecoded."""
    shed: int = 0
    """With an intake: frames dropped undecoded because its queue was full (a flood)."""

    def add(self, other: LinkStats) -> None:
        """Add ``other``'s counts to these."""
        self.messages += other.messages
        self.bad_data += other.bad_data
        self.foreign += other.foreign
        self.unsigned += other.unsigned
        self.bad_signature += other.bad_signature
        self.coalesced += other.coalesced
        self.shed += other.shed
        for kind, count in other.refused.items():
            self.refused[kind] = self.refused.get(kind, 0) + count


def wait_readable(fds: Sequence[int], timeout_s: float, spin_s: float = 0.0) -> list[int]:
    """The descriptors of ``fds`` readable within ``timeout_s`` (empty on timeout).

    With ``spin_s`` > 0 it first polls without sleeping for up to that long: in a
    lockstep exchange the answer comes within a millisecond, and a process that sleeps
    in select is woken ~0.3 ms late on a VM, twice per handshake. Between two polls it
    yields the CPU (``sched_yield``): a bare poll loop takes a core from the peer it
    waits for whenever both land on one core (the peer then waits a whole time slice,
    several ms), and on this kind of VM a busy loop on one vCPU slows Python on the
    other by ~40 %; yielding costs the poll loop next to nothing.
    """
    timeout_s = max(0.0, timeout_s)
    if spin_s > 0.0:
        end = time.monotonic() + min(spin_s, timeout_s)
        while time.monotonic() < end:
            readable: list[int] = select.select(fds, [], [], 0.0)[0]
            if readable:
                return readable
            os.sched_yield()
    ready: list[int] = select.select(fds, [], [], timeout_s)[0]
    return ready


class Incoming:
    """One decoded message: its type name, sender and (decoded on first use) fields."""

    __slots__ = ("_fields", "_msg", "src_component", "src_system", "type")

    def __init__(self, msg: Any) -> None:
        self._msg = msg
        self.type: str = msg.get_type()
        self.src_system: int = msg.get_srcSystem()
        self.src_component: int = msg.get_srcComponent()
        self._fields: dict[str, Any] | None = None

    @property
    def fields(self) -> dict[str, Any]:
        """The message's fields by name, decoded on first use.

        What pymavlink's ``to_dict`` gives (char arrays as ``str``, ``mavpackettype``
        included), built here without its method call per field: this runs for every
        message of every frame.
        """
        if self._fields is None:
            msg = self._msg
            fields: dict[str, Any] = {"mavpackettype": self.type}
            for name in msg.get_fieldnames():
                value = getattr(msg, name)
                if isinstance(value, bytes):  # as pymavlink's format_attr
                    value = value.decode(errors="backslashreplace").rstrip("\x00")
                fields[name] = value
            self._fields = fields
        return self._fields


@dataclass
class Inbox:
    """Messages kept, by type, in arrival order (a peer's record of what it heard)."""

    by_type: dict[str, list[Incoming]] = field(default_factory=dict)

    def add(self, msg: Incoming) -> None:
        self.by_type.setdefault(msg.type, []).append(msg)

    def of(self, kind: str) -> list[Incoming]:
        """Every message of ``kind`` (e.g. ``"STATUSTEXT"``) kept so far."""
        return self.by_type.get(kind, [])

    def last(self, kind: str) -> Incoming | None:
        """The latest message of ``kind``, if any."""
        got = self.by_type.get(kind)
        return got[-1] if got else None


class _Cork:
    """Collects the bytes pymavlink writes, to send them as one datagram."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.parts.append(bytes(buf))


class MavlinkEndpoint:
    """A pymavlink connection, e.g. ``udpin:127.0.0.1:14560``, speaking MAVLink 2."""

    def __init__(
        self,
        url: str,
        system_id: int,
        component_id: int,
        *,
        autoreconnect: bool = True,
        signing: SigningKey | None = None,
        intake: Intake | None = None,
    ) -> None:
        """Open ``url``; an OSError (or ValueError for a malformed url) if it cannot be.

        A udpin socket is bound exclusively (nobody else can bind its port while it is
        open, see :func:`_bind_exclusive`); a udpout socket is connected to its peer, so
        the kernel drops datagrams from any other address (see :func:`_connect`).

        ``autoreconnect=False`` is for a caller that reopens the link itself: pymavlink
        then neither reconnects nor prints, and makes one TCP connect attempt, not a
        sleeping retry loop; serial write errors and a TCP peer's close raise OSError
        instead of being printed and swallowed.

        With ``signing`` every message sent is signed and only validly signed, fresh
        messages are received (see :mod:`asr_autopilot.io.signing`); the others are
        counted in :attr:`stats` (``unsigned``, ``bad_signature``, ``refused``).

        With ``intake`` (a link a flood can reach: the ground station's) what arrives
        goes through it (:mod:`asr_autopilot.io.intake`): repeats coalesced, heartbeats
        first, the rest decoded at its bounded rate, queued or shed.
        """
        retries = {} if autoreconnect else {"retries": 0}
        self._conn: Any = mavutil.mavlink_connection(
            url,
            source_system=system_id,
            source_component=component_id,
            autoreconnect=autoreconnect,
            **retries,
        )
        if isinstance(self._conn, mavutil.mavudp):
            try:
                if self._conn.udp_server:
                    _bind_exclusive(self._conn)
                elif not self._conn.broadcast:
                    _connect(self._conn)
            except OSError:
                self._conn.close()
                raise
        self._writer: Any = self._conn
        """What framed bytes are written to (pymavlink's own write, by default)."""
        if not autoreconnect:
            if isinstance(self._conn, mavutil.mavserial):
                self._writer = self._conn.port  # pyserial: SerialException is an OSError
                self._conn.mav.file = self._writer
            elif isinstance(self._conn, mavutil.mavtcp):
                self._conn.handle_eof = _peer_closed  # instead of a print and a no-op
                self._conn.handle_disconnect = _peer_closed
        self._tcp_server = isinstance(self._conn, mavutil.mavtcpin)
        """tcpin: one client at a time, accepted and let go here (:meth:`_receive_client`)."""
        if self._tcp_server:
            # pymavlink's mavtcpin reads an end of stream as "no data", so a client that
            # left kept the socket readable for ever (a busy loop) and nobody else could
            # connect; its write keeps a dead client too. These replace both.
            self._conn.recv = self._client_recv
            self._conn.write = self._client_write
        self._error: OSError | None = None
        """Raised by the next receive: it ended one that had decoded messages."""
        self.url = url
        self.stats = LinkStats()
        self._cork: _Cork | None = None
        self.peer: tuple[str, int] | None = None
        """The address of the one peer: udpin's, once it has sent a valid message; the
        connected tcpin client's; the one that answered a udpbcast link's broadcast."""
        self._peer_heard = 0.0
        conn = self._conn
        self._udp_client = isinstance(conn, mavutil.mavudp) and not conn.udp_server
        """udpout and udpbcast: read by :meth:`_receive_udp_stream`."""
        self.signed = signing is not None
        self._next_clock_s = 0.0
        self._check_failed = False
        if signing is not None:
            self._enable_signing(signing)
        self._intake = intake
        if intake is not None and signing is not None:
            intake.refuse_unsigned = self._refuse_unsigned_id

    @property
    def intake(self) -> Intake | None:
        """The flood guard this link's messages go through, if any."""
        return self._intake

    def _enable_signing(self, key: SigningKey) -> None:
        """pymavlink's signing, with every refusal counted, and one flaw mended.

        pymavlink's ``check_signature`` records a frame's timestamp as its stream's
        latest *before* it compares the signature, so one forged frame with a timestamp
        far ahead would make the real sender's frames look replayed until its clock
        caught up: a denial of service by anyone who can send a datagram. Here the
        stream's timestamp is put back when the check fails.
        """
        conn = self._conn
        conn.setup_signing(
            key.secret,
            sign_outgoing=True,
            allow_unsigned_callback=self._refuse,
            initial_timestamp=signing_timestamp(),
        )
        mav = conn.mav
        check = mav.check_signature
        streams: dict[tuple[int, int, int], int] = mav.signing.stream_timestamps

        def checked(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
            stream = (msgbuf[-13], src_system, src_component)
            before = streams.get(stream)
            ok = bool(check(msgbuf, src_system, src_component))
            if not ok:
                if before is None:
                    streams.pop(stream, None)
                else:
                    streams[stream] = before
            self._check_failed = not ok
            return ok

        mav.check_signature = checked

    def _refuse(self, mav: Any, msg_id: int) -> bool:
        """pymavlink's ``allow_unsigned_callback``: called for every message without a
        valid signature; counts it by kind and type, and refuses it."""
        kind = mavutil.mavlink.mavlink_map.get(msg_id)
        name = kind.msgname if kind is not None else f"id {msg_id}"
        stats = self.stats
        if self._check_failed:
            stats.bad_signature += 1
        else:
            stats.unsigned += 1
        self._check_failed = False
        stats.refused[name] = stats.refused.get(name, 0) + 1
        return False

    def _refuse_unsigned_id(self, msg_id: int) -> None:
        """The intake's refusal of an unsigned frame, counted as the parser's would be."""
        self._check_failed = False
        self._refuse(self._conn.mav, msg_id)

    def _signing_clock(self) -> None:
        """Keep the signing clock no later than the wall clock (at most once a second)."""
        now = time.monotonic()
        if now < self._next_clock_s:
            return
        self._next_clock_s = now + SIGNING_CLOCK_PERIOD_S
        signing = self._conn.mav.signing
        signing.timestamp = max(signing.timestamp, signing_timestamp())

    def fileno(self) -> int:
        """Descriptor to wait on for incoming data."""
        return int(self._conn.fd) if self._conn.fd is not None else int(self._conn.port.fileno())

    @property
    def peer_known(self) -> bool:
        """Somebody has talked to us, so there is an address to send to (udpin), or a
        client is connected (tcpin)."""
        if getattr(self._conn, "udp_server", False):
            return self.peer is not None
        if self._tcp_server:
            return self._conn.port is not None
        return True

    def wait(self, timeout_s: float, spin_s: float = 0.0) -> bool:
        """Block until data is readable or ``timeout_s`` passes; True if readable
        (``spin_s``: see :func:`wait_readable`)."""
        return bool(wait_readable([self.fileno()], timeout_s, spin_s))

    def receive(self) -> list[Incoming]:
        """Every message that has arrived, decoded; never blocks.

        Raises OSError when the port or socket fails (device unplugged, peer gone); if
        messages were decoded before the failure they are returned first, and the error
        is raised by the next call.
        """
        err, self._error = self._error, None
        if err is not None:
            raise err
        if self.signed:
            self._signing_clock()
        out: list[Incoming] = []
        try:
            if getattr(self._conn, "udp_server", False):
                self._receive_datagrams(out)
            elif self._udp_client:
                self._receive_udp_stream(out)
            elif self._tcp_server:
                self._receive_client(out)
            else:
                self._receive_stream(out)
            if self._intake is not None:
                self._decode_intake(out)
        except OSError as failure:
            if not out:
                raise
            self._error = failure
        return out

    def _decode_intake(self, out: list[Incoming]) -> None:
        """Decode what the intake lets through now, and take up its counts."""
        intake = self._intake
        assert intake is not None
        mav = self._conn.mav
        for entry in intake.take():
            self._parse_datagram(mav, entry.data, out)
        stats = intake.stats
        self.stats.coalesced += stats.coalesced
        self.stats.shed += stats.shed
        stats.coalesced = stats.shed = 0

    def _parse_datagram(self, mav: Any, data: bytes, out: list[Incoming]) -> bool:
        """Parse one datagram's bytes as the continuation of the stream; True if it
        held a valid message."""
        self._start_datagram(mav, data)
        try:
            msgs = mav.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed frames
            self.stats.bad_data += 1
            msgs = []
        kept = [self._keep(m, out) for m in msgs]  # every frame counted, not just the first
        return any(kept)

    def _receive_stream(self, out: list[Incoming]) -> None:
        """Every message waiting (with an intake: at most its burst; the rest stay in
        the socket, and TCP's flow control holds the sender back; there is no queue to
        let heartbeats pass, so a flood on TCP delays them)."""
        cap = math.inf if self._intake is None else self._intake.burst
        while len(out) < cap:
            try:
                msg = self._conn.recv_msg()
            except OSError:
                raise
            except Exception:  # pymavlink raises on some malformed frames
                self.stats.bad_data += 1
                continue
            if msg is None:
                return
            self._keep(msg, out)

    def _receive_client(self, out: list[Incoming]) -> None:
        """tcpin: a client waiting is accepted if there is none; then its messages.

        One client at a time: others wait in the listen backlog until it leaves (end of
        stream or a failed connection, which free its place, and the link stays up).
        """
        conn = self._conn
        if conn.port is None:
            try:
                sock, addr = conn.listen.accept()
            except (BlockingIOError, InterruptedError, ConnectionAbortedError):
                return  # nobody waiting, or the one waiting gave up
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setblocking(False)
            conn.port = sock
            conn.fd = sock.fileno()
            self.peer = addr
            _reset_parser(conn.mav)  # nothing of the last client's half-read frame
        self._receive_stream(out)

    def _client_recv(self, n: int | None = None) -> bytes:
        """tcpin's ``recv`` for pymavlink's ``recv_msg``: what the client sent, b"" if
        nothing; an end of stream or a failure lets the client go."""
        conn = self._conn
        sock = conn.port
        if sock is None:
            return b""
        try:
            data: bytes = sock.recv(conn.mav.bytes_needed() if n is None else n)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            data = b""
        if not data:
            self._release_client()
        return data

    def _client_write(self, buf: bytes) -> None:
        """tcpin's ``write``: to the client, dropped while there is none (or while its
        socket is full, as pymavlink's TCP links do); a failure lets the client go."""
        sock = self._conn.port
        if sock is None:
            return
        try:
            sock.send(buf)
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            self._release_client()

    def _release_client(self) -> None:
        """tcpin: close the client's connection and listen for the next one."""
        conn = self._conn
        sock, conn.port = conn.port, None
        if sock is not None:
            with suppress(OSError):
                sock.close()
        conn.fd = conn.listen.fileno()
        self.peer = None

    def _receive_udp_stream(self, out: list[Incoming]) -> None:
        """udpout and udpbcast: every waiting datagram, parsed as the one stream
        pymavlink's ``recv_msg`` parses, without its per-message costs.

        ``recv_msg`` makes one ``recvfrom`` per message (each one more than the frame
        holds fails with EAGAIN, an exception) and keeps per-message bookkeeping
        (``post_message``) nothing here reads; the udpin path skips it too. Messages,
        their order and the bad-frame count are those ``recv_msg`` gives: the bytes go
        through the same parser, whose buffer carries a frame split across datagrams.

        udpbcast: the first address whose datagram holds a valid message is the peer;
        pymavlink's next write connects the socket to it (and then only it is heard).
        pymavlink's own ``recv`` took the sender of any datagram, garbage too.
        """
        conn = self._conn
        sock = conn.port
        intake = None if conn.broadcast else self._intake  # a peer first, for udpbcast
        for _ in range(DATAGRAMS_PER_RECEIVE if self._intake is not None else sys.maxsize):
            try:
                data, addr = sock.recvfrom(UDP_MAX_PACKET_LEN)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # ICMP port unreachable for an earlier send
                continue
            if conn.first_byte:
                conn.auto_mavlink_version(data)
            if intake is not None:
                intake.offer(data)
                continue
            mav = conn.mav
            self._start_datagram(mav, data)
            chunk: bytes = data
            valid = False
            while True:
                try:
                    msg = mav.parse_char(chunk)
                except Exception:  # pymavlink raises on some malformed frames
                    self.stats.bad_data += 1
                    chunk = b""
                    continue
                if msg is None:
                    break
                valid = self._keep(msg, out) or valid
                chunk = b""
            if valid and conn.broadcast and conn.last_address is None:
                conn.last_address = addr  # mavudp.write connects to it, broadcast ends
                self.peer = addr

    def _start_datagram(self, mav: Any, data: bytes) -> None:
        """Before a datagram is parsed: one that begins with a start-of-frame byte begins
        a frame, so a frame the parser still holds unfinished from the datagram before
        (one cut short: truncated, or garbage with a start byte in it) is dropped and
        counted. Without this its claimed length took the next datagrams' frames (a
        lockstep echo, a parameter request) for its rest. A datagram that begins with
        any other byte continues it: senders that split frames over datagrams (serial
        bridges) still work, unless a piece happens to begin with 0xFD or 0xFE.
        """
        if data[:1] in _FRAME_STARTS and len(mav.buf) > mav.buf_index:
            self.stats.bad_data += 1
            _reset_parser(mav)

    def _keep(self, msg: Any, out: list[Incoming]) -> bool:
        if msg.get_type() == "BAD_DATA":
            if msg.reason != REFUSED_REASON:  # refusals are counted by _refuse
                self.stats.bad_data += 1
            return False
        self.stats.messages += 1
        out.append(Incoming(msg))
        return True

    def _receive_datagrams(self, out: list[Incoming]) -> None:
        """udpin: read datagrams ourselves, so we know who sent each message.

        pymavlink's udpin sends to every address it ever heard from, garbage senders
        included. Here the first address that sends a valid message becomes the one
        peer; datagrams from anyone else are counted (``foreign``) and dropped, until
        the peer has been silent for PEER_TIMEOUT_S and a new address speaks MAVLink.
        """
        sock = self._conn.port
        intake = self._intake
        for _ in range(DATAGRAMS_PER_RECEIVE if intake is not None else sys.maxsize):
            try:
                data, addr = sock.recvfrom(UDP_MAX_PACKET_LEN)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # ICMP port unreachable for an earlier send
                continue
            now = time.monotonic()
            fresh = now - self._peer_heard < PEER_TIMEOUT_S
            if self.peer is not None and addr != self.peer and fresh:
                self.stats.foreign += 1
                continue
            if intake is not None and addr == self.peer:
                # The peer's well-framed datagrams keep it (garbage does not); what is
                # decoded is the intake's choice. Anyone else must first send a valid
                # message.
                if intake.offer(data):
                    self._peer_heard = now
                continue
            kept: list[Incoming] = []
            if not self._parse_datagram(self._conn.mav, data, kept):
                continue  # garbage makes nobody a peer, nor keeps one alive
            if addr != self.peer:  # the first peer, or a new one after silence
                self.peer = addr
                self._conn.clients = {addr}  # pymavlink's udpin writes to these
            self._peer_heard = now
            out.extend(kept)

    def send(self, name: str, **fields: Any) -> None:
        """Send message ``name`` (e.g. ``"scaled_imu"``) with its fields by keyword."""
        if not self.peer_known:
            return
        getattr(self._conn.mav, f"{name}_send")(**fields)

    def begin_batch(self) -> None:
        """From now on collect what is sent instead of writing it (see :meth:`batch`)."""
        if self._cork is None:
            self._cork = _Cork()
            self._conn.mav.file = self._cork

    def end_batch(self) -> None:
        """Write everything collected since :meth:`begin_batch` as one datagram."""
        cork, self._cork = self._cork, None
        if cork is None:
            return
        self._conn.mav.file = self._writer
        if cork.parts and self.peer_known:
            self._writer.write(b"".join(cork.parts))

    @contextmanager
    def batch(self) -> Iterator[None]:
        """Send everything sent inside the block as one write (one UDP datagram).

        pymavlink still frames, numbers and (when signing) signs every message; only
        the writes are joined. On loopback in a VM each datagram costs ~150 us of
        wake-ups, so this is where lockstep speed comes from.
        """
        self.begin_batch()
        try:
            yield
        finally:
            self.end_batch()

    def send_raw(self, data: bytes) -> None:
        """Write bytes as they are (tests and fuzzing: frames pymavlink would not make)."""
        self._writer.write(data)

    def close(self, drain_s: float = 0.0) -> None:
        """Release the socket or port; with ``drain_s`` > 0, first see what was sent out.

        A TCP socket closed with unread data in it is reset, not closed: the last
        messages (the neutral overrides of a stop) can then be thrown away by a board
        that sees the reset before it reads them. So the sending side is shut first
        (the peer gets what is queued, then end-of-stream), and what still arrives is
        read and dropped until the peer closes too or ``drain_s`` has passed. A serial
        port's output queue is let empty, for at most ``drain_s`` (a flush would wait
        for ever on a board that holds the line). A UDP datagram is out when
        ``send`` returns: nothing to wait for.
        """
        conn = self._conn
        try:
            if drain_s > 0.0 and isinstance(conn, mavutil.mavtcp | mavutil.mavtcpin):
                if conn.port is not None:
                    _drain_tcp(conn.port, drain_s)
            elif drain_s > 0.0 and isinstance(conn, mavutil.mavserial):
                _drain_serial(conn.port, drain_s)
        finally:
            conn.close()


def _bind_exclusive(conn: Any) -> None:
    """Rebind a pymavlink udpin socket without SO_REUSEADDR.

    pymavlink binds udpin sockets with SO_REUSEADDR, with which Linux lets any other
    socket that sets it too bind the same port and take a share of its datagrams (a
    second SITL, or a hijacker taking the autopilot's overrides). A socket bound without
    it cannot be shared: the other bind fails with EADDRINUSE, and so does this one if
    the port is held already.
    """
    old = conn.port
    address = old.getsockname()
    old.close()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(address)
    except OSError:
        sock.close()
        raise
    sock.set_inheritable(False)
    sock.setblocking(False)
    conn.port = sock
    conn.fd = sock.fileno()


def _connect(conn: Any) -> None:
    """Connect a pymavlink udpout socket to its destination.

    An unconnected socket takes datagrams from any address: anyone who finds its port
    could inject sensor messages into the autopilot (a fake GPS, attitude or TIMESYNC).
    Connected, the kernel delivers only the destination's. The name is resolved once,
    here, and pymavlink is told so.
    """
    host, port = conn.destination_addr
    ip = socket.gethostbyname(host)
    conn.port.connect((ip, port))
    conn.destination_addr = (ip, port)
    conn.resolved_destination_addr = ip


def _reset_parser(mav: Any) -> None:
    """Drop what pymavlink's parser holds of an unfinished frame."""
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavutil.mavlink.HEADER_LEN_V1 + 2
    mav.have_prefix_error = False


#: Wall time between two looks at a serial port's output queue while it drains, s.
SERIAL_DRAIN_POLL_S = 0.005


def _drain_serial(port: Any, drain_s: float) -> None:
    """Wait until pyserial's output queue is empty, or ``drain_s`` has passed."""
    deadline = time.monotonic() + drain_s
    while time.monotonic() < deadline:
        try:
            if not port.out_waiting:
                return
        except (OSError, AttributeError):  # SerialException is an OSError; no TIOCOUTQ
            return
        time.sleep(SERIAL_DRAIN_POLL_S)  # a device's queue has no event to wait on


def _drain_tcp(sock: socket.socket, drain_s: float) -> None:
    """Shut ``sock``'s sending side, then read until the peer's end of stream (or
    ``drain_s``), so that closing it resets nothing (see :meth:`MavlinkEndpoint.close`)."""
    deadline = time.monotonic() + drain_s
    try:
        sock.shutdown(socket.SHUT_WR)  # FIN once everything queued has gone
    except OSError:  # not connected: nothing to deliver
        return
    while (left := deadline - time.monotonic()) > 0.0:
        readable, _, _ = select.select([sock], [], [], left)
        if not readable:
            return
        try:
            if not sock.recv(65536):
                return  # the peer closed its side too
        except BlockingIOError:
            continue
        except OSError:
            return


def _peer_closed() -> None:
    """pymavlink's TCP end-of-stream hook, for a link that is reopened by its owner."""
    raise ConnectionResetError(errno.ECONNRESET, "connection closed by peer")
