"""A bounded intake for a link a flood can reach: the ground station's.

Decoding a MAVLink message in pymavlink costs ~20 us of Python; a neighbour that sends
20k requests a second of each of six kinds (120k messages/s) would need more than two
cores to decode, let alone answer. So the GCS link does not decode everything that
arrives. Each datagram is first cut into frames by their headers alone (a few byte
reads per frame, no CRC), and then:

* a frame identical (but for its sequence number) to the newest one still waiting from
  the same sender with the same message id is *coalesced*: dropped and counted, the
  one waiting answers both (a repeated request; ARM, DISARM, ARM keeps all three);
* everything waits in one queue, in arrival order (a signed link refuses a frame older
  than the last one decoded from its sender, and a frame split across datagrams must
  be parsed in order), and is decoded at most ``messages_per_s`` a second (a token
  bucket of ``burst`` messages, on the wall clock); what finds the queue full is
  *shed*: dropped and counted;
* HEARTBEATs cost no token and are never shed for a full queue, so the ground station's
  heartbeat is seen under any load, at most the queue's length behind (2048 at 4000 a
  second: 0.5 s, where its failsafe waits 5 s);
* on a signed link an unsigned frame is refused here, as the signature check would
  refuse it, without being decoded (counted as ``unsigned`` by its message type).

A datagram that is not a whole number of well-formed frames (garbage, a frame cut
across datagrams) waits in the same queue whole, for the parser as before; it counts
against the budget by its length.

Cutting frames costs about a microsecond each, and the node waits on the GCS link at
most every ``GCS_POLL_S`` (see :mod:`asr_autopilot.node.gcs_side`), so a flood costs the
autopilot that much CPU, plus ``messages_per_s`` decodes and their answers.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from asr_autopilot.errors import UsageError
from asr_autopilot.mavlink_numbers import MessageId

#: MAVLink 2 and MAVLink 1 start-of-frame bytes.
STX_V2 = 0xFD
STX_V1 = 0xFE
#: Bytes around a MAVLink 2 payload: 10 of header, 2 of CRC; the signature's 13.
V2_OVERHEAD = 12
V2_SIGNATURE_LEN = 13
#: MAVLink 2 incompat_flags bit: the frame is signed.
V2_SIGNED = 0x01
#: Bytes around a MAVLink 1 payload: 6 of header, 2 of CRC.
V1_OVERHEAD = 8
#: Where each version keeps its sequence number (left out of the coalescing key).
V2_SEQ_INDEX = 4
V1_SEQ_INDEX = 2
#: The longest MAVLink frame (a signed MAVLink 2 frame of 255 bytes of payload).
MAX_FRAME_LEN = V2_OVERHEAD + 255 + V2_SIGNATURE_LEN
HEARTBEAT_ID = int(MessageId.HEARTBEAT)

#: Messages of the queue decoded per second at most (~80 ms of CPU a second), far
#: above what a ground station sends: a parameter upload of a few hundred PARAM_SETs
#: at once waits in the queue for a few tens of ms.
MESSAGES_PER_S = 4000.0
#: Messages that may be decoded at once after a quiet spell (the bucket's depth).
BURST = 64
#: Frames that may wait for their turn; a burst larger than this is shed.
QUEUE_FRAMES = 2048


@dataclass(frozen=True)
class Frame:
    """One frame cut from a datagram by its header, or (``msg_id`` None) a datagram
    that is not whole frames, for the parser as it is."""

    data: bytes
    msg_id: int | None
    signed: bool = False
    key: bytes = b""
    """What makes two frames the same message (see :func:`frame_key`)."""
    stream: bytes = b""
    """Its sender and message id (with the version byte): coalescing is within one."""

    @property
    def weight(self) -> int:
        """Its share of the decoding budget: 1 a frame, a raw datagram by its length."""
        return 1 if self.msg_id is not None else max(1, len(self.data) // MAX_FRAME_LEN)


def frame_key(data: bytes, i: int, n: int) -> bytes:
    """The key of the frame at ``data[i : i + n]``: its sender, id and payload (MAVLink
    2: from byte 5, past the flags and the sequence number, to the CRC; MAVLink 1: from
    byte 3), or, if it is signed, everything after the sequence number: a signature is
    never repeated, so no signed frame stands for another, and a forged copy of a
    signed request cannot take the real one's place."""
    if data[i] == STX_V2:
        end = i + n if data[i + 2] & V2_SIGNED else i + n - 2
        return data[i + V2_SEQ_INDEX + 1 : end]
    return data[i + V1_SEQ_INDEX + 1 : i + n - 2]


def frame_stream(data: bytes, i: int, key: bytes) -> bytes:
    """The sender and message id of the frame at ``data[i:]`` whose key is ``key``: the
    start byte, then system, component and id (5 bytes in MAVLink 2, 3 in MAVLink 1)."""
    return data[i : i + 1] + key[: 5 if data[i] == STX_V2 else 3]


def whole_frames(data: bytes) -> bool:
    """``data`` is exactly a sequence of whole frames, by their headers' lengths (each
    starting with a start byte and ending within ``data``); nothing else is checked:
    the CRC and the signature are the parser's job."""
    i, end = 0, len(data)
    while i < end:
        stx = data[i]
        if stx == STX_V2 and i + 10 <= end:
            i += V2_OVERHEAD + data[i + 1] + (V2_SIGNATURE_LEN if data[i + 2] & V2_SIGNED else 0)
        elif stx == STX_V1 and i + 6 <= end:
            i += V1_OVERHEAD + data[i + 1]
        else:
            return False
    return i == end and end > 0


def split_frames(data: bytes) -> list[Frame] | None:
    """``data`` cut into frames (see :func:`whole_frames`); None if it is not whole
    frames."""
    if not whole_frames(data):
        return None
    frames: list[Frame] = []
    i, end = 0, len(data)
    while i < end:
        if data[i] == STX_V2:
            signed = bool(data[i + 2] & V2_SIGNED)
            n = V2_OVERHEAD + data[i + 1] + (V2_SIGNATURE_LEN if signed else 0)
            msg_id = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
        else:
            n, signed, msg_id = V1_OVERHEAD + data[i + 1], False, data[i + 5]
        key = frame_key(data, i, n)
        frames.append(Frame(data[i : i + n], msg_id, signed, key, frame_stream(data, i, key)))
        i += n
    return frames


@dataclass
class IntakeStats:
    """What the intake kept from the parser."""

    coalesced: int = 0
    """Frames dropped as repeats of one waiting to be decoded."""
    shed: int = 0
    """Frames (or whole datagrams) dropped because the queue was full."""


class Intake:
    """The queue between a flooded socket and the parser (see the module docstring)."""

    def __init__(
        self,
        messages_per_s: float = MESSAGES_PER_S,
        burst: int = BURST,
        queue_frames: int = QUEUE_FRAMES,
        *,
        clock: Callable[[], float] = time.monotonic,
        refuse_unsigned: Callable[[int], None] | None = None,
    ) -> None:
        """``refuse_unsigned``: a signed link's counter of refused messages, called
        with the id of each unsigned frame, which is then dropped undecoded."""
        if not (messages_per_s > 0 and 1 <= burst <= queue_frames):
            raise UsageError("want messages_per_s > 0 and 1 <= burst <= queue_frames")
        self.messages_per_s = messages_per_s
        self.burst = burst
        self.queue_frames = queue_frames
        self.clock = clock
        self._tokens = float(burst)
        self._filled_s = clock()
        self.refuse_unsigned = refuse_unsigned
        self.stats = IntakeStats()
        self._queue: deque[Frame] = deque()
        self._newest: dict[bytes, bytes] = {}
        """Stream -> the key of its newest frame still waiting."""

    @property
    def waiting(self) -> int:
        """Entries in the queue now."""
        return len(self._queue)

    def offer(self, data: bytes) -> bool:
        """One datagram: its frames queued (or coalesced, shed, refused), or the whole
        datagram queued for the parser if it is not whole frames (then False).

        The loop is written out (no :class:`Frame` for a frame that is coalesced): at
        120k frames/s every microsecond here is 12 % of a core.
        """
        if not whole_frames(data):
            self._enqueue(Frame(data, None), heartbeat=False)
            return False
        refuse, stats, newest = self.refuse_unsigned, self.stats, self._newest
        i, end = 0, len(data)
        while i < end:
            if data[i] == STX_V2:  # frame_key and frame_stream, written out
                signed = bool(data[i + 2] & V2_SIGNED)
                n = V2_OVERHEAD + data[i + 1]
                if signed:
                    n += V2_SIGNATURE_LEN
                    key = data[i + 5 : i + n]
                else:
                    key = data[i + 5 : i + n - 2]
                msg_id = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
                stream = data[i : i + 1] + key[:5]
            else:
                n, signed, msg_id = V1_OVERHEAD + data[i + 1], False, data[i + 5]
                key = data[i + 3 : i + n - 2]
                stream = data[i : i + 1] + key[:3]
            if refuse is not None and not signed:
                refuse(msg_id)
            elif newest.get(stream) == key:
                stats.coalesced += 1
            else:
                frame = Frame(data[i : i + n], msg_id, signed, key, stream)
                if self._enqueue(frame, heartbeat=msg_id == HEARTBEAT_ID):
                    newest[stream] = key
            i += n
        return True

    def _enqueue(self, frame: Frame, heartbeat: bool) -> bool:
        """Queue ``frame``; False if it is shed (a full queue; heartbeats up to twice its
        length, so a flood of heartbeats from everywhere is bounded too)."""
        limit = 2 * self.queue_frames if heartbeat else self.queue_frames
        if len(self._queue) >= limit:
            self.stats.shed += 1
            return False
        self._queue.append(frame)
        return True

    def take(self) -> list[Frame]:
        """What to decode now, oldest first: queued entries as long as the bucket holds
        tokens (one a frame; a heartbeat costs none)."""
        now = self.clock()
        self._tokens = min(
            float(self.burst), self._tokens + (now - self._filled_s) * self.messages_per_s
        )
        self._filled_s = now
        out: list[Frame] = []
        queue, newest = self._queue, self._newest
        while queue:
            entry = queue[0]
            free = entry.msg_id == HEARTBEAT_ID
            if not free and self._tokens < 1.0:
                break
            queue.popleft()
            if entry.msg_id is not None and newest.get(entry.stream) == entry.key:
                del newest[entry.stream]  # nothing later of its stream waits
            if not free:
                self._tokens -= entry.weight
            out.append(entry)
        return out
