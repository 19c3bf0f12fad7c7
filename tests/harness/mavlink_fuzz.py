"""Hostile MAVLink for the fuzz tests: field values, whole frames, and broken frames.

Values are drawn from what the wire can carry for each field's type (a float field is a
float32: NaN with any payload, +-inf, +-FLT_MAX, denormals, -0.0; an integer field any
value of its width, its bounds most often), messages are packed by pymavlink into real
MAVLink 2 (or 1) frames and decoded back the way the links decode them, and frames are
broken the ways a bad radio, a bad cable or a hostile sender breaks them.

``ASR_FUZZ_EXAMPLES`` scales every budget here (``tools/scripts/fuzz.py`` sets it for the
longer run); ``ASR_FUZZ_SEED`` seeds the wire fuzzer's frames.
"""

from __future__ import annotations

import math
import os
import random
import struct
from collections.abc import Callable, Mapping, Sequence
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as dialect

from asr_autopilot.io.mavlink_io import Incoming

FLT_MAX = 3.4028234663852886e38
FLOAT_SPECIALS: tuple[float, ...] = (
    math.nan,
    math.inf,
    -math.inf,
    FLT_MAX,
    -FLT_MAX,
    1e30,
    -1e30,
    1e7,
    65535.0,
    2.0**31,
    -(2.0**31),
    -1.0,
    -0.0,
    0.0,
    0.5,
    1.0,
    1e-45,
)
"""Float32 values that break arithmetic, comparisons and conversions."""

_INT_RANGES = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}


def budget(default: int) -> int:
    """``default`` examples, times ``ASR_FUZZ_EXAMPLES`` / 100 when that is set.

    The CI budgets are written for 100; ``ASR_FUZZ_EXAMPLES=5000`` runs 50 times more.
    """
    scale = os.environ.get("ASR_FUZZ_EXAMPLES")
    if not scale:
        return default
    return max(1, round(default * int(scale) / 100))


def message_class(name: str) -> Any:
    """pymavlink's class of message ``name`` (e.g. ``"COMMAND_LONG"``)."""
    return getattr(dialect, f"MAVLink_{name.lower()}_message")


def _float32(bits: int) -> float:
    out: float = struct.unpack("<f", struct.pack("<I", bits))[0]
    return out


def hostile_floats() -> st.SearchStrategy[float]:
    """Any float32 the wire can carry, the nasty ones most often."""
    return st.one_of(
        st.sampled_from(FLOAT_SPECIALS),
        st.integers(0, 2**32 - 1).map(_float32),  # every bit pattern: NaN payloads too
        st.floats(-1e4, 1e4, width=32),
    )


def hostile_ints(kind: str) -> st.SearchStrategy[int]:
    """Any value of integer type ``kind`` (``"uint16_t"``), its bounds most often."""
    lo, hi = _INT_RANGES[kind]
    edges = sorted({lo, lo + 1, -1 if lo < 0 else 0, 0, 1, hi - 1, hi})
    return st.one_of(st.sampled_from(edges), st.integers(lo, hi))


def _field_strategy(kind: str, length: int) -> st.SearchStrategy[Any]:
    if kind == "char":
        return st.binary(max_size=length)
    if kind == "float":
        one: st.SearchStrategy[Any] = hostile_floats()
    elif kind == "double":
        one = st.one_of(st.sampled_from(FLOAT_SPECIALS), st.floats())
    else:
        one = hostile_ints(kind)
    if length:
        return st.lists(one, min_size=length, max_size=length)
    return one


def hostile_fields(
    name: str, **fixed: st.SearchStrategy[Any] | Any
) -> st.SearchStrategy[dict[str, Any]]:
    """Fields of message ``name``, each hostile unless ``fixed`` gives its strategy or value."""
    cls = message_class(name)
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    out: dict[str, st.SearchStrategy[Any]] = {}
    for field, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        if field in fixed:
            value = fixed[field]
            out[field] = value if isinstance(value, st.SearchStrategy) else st.just(value)
        else:
            out[field] = _field_strategy(kind, lengths[field])
    return st.fixed_dictionaries(out)


def targets(ours: int) -> st.SearchStrategy[int]:
    """A target system or component: ours or broadcast mostly, sometimes another."""
    return st.one_of(st.sampled_from((ours, ours, 0)), hostile_ints("uint8_t"))


def pack(
    name: str,
    fields: Mapping[str, Any],
    src_system: int = 1,
    src_component: int = 1,
    *,
    mavlink1: bool = False,
    seq: int = 0,
) -> bytes:
    """One frame of message ``name`` as pymavlink puts it on the wire."""
    mav = dialect.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.seq = seq
    msg = message_class(name)(**fields)
    data: bytes = msg.pack(mav, force_mavlink1=mavlink1)
    return data


def decode(data: bytes) -> list[Incoming]:
    """The messages a link decodes from ``data`` (undecodable frames left out)."""
    parser = dialect.MAVLink(None)
    parser.robust_parsing = True
    msgs = parser.parse_buffer(data) or []
    return [Incoming(m) for m in msgs if m.get_type() != "BAD_DATA"]


def wire(
    name: str, fields: Mapping[str, Any], src_system: int = 1, src_component: int = 1
) -> list[Incoming]:
    """Message ``name`` encoded to bytes and decoded back: what the handler is given."""
    return decode(pack(name, fields, src_system, src_component))


# ------------------------------------------------------------------ broken frames
def flip_bits(rng: random.Random, frame: bytes) -> bytes:
    """1-3 bits flipped anywhere, the magic byte included."""
    out = bytearray(frame)
    for _ in range(rng.randint(1, 3)):
        i = rng.randrange(len(out))
        out[i] ^= 1 << rng.randrange(8)
    return bytes(out)


def truncate(rng: random.Random, frame: bytes) -> bytes:
    """The frame cut short (at least the magic byte kept)."""
    return frame[: rng.randrange(1, len(frame))]


def wrong_length(rng: random.Random, frame: bytes) -> bytes:
    """The payload length byte changed (the CRC then fails, or the frame runs on)."""
    out = bytearray(frame)
    out[1] = (out[1] + rng.randint(1, 255)) % 256
    return bytes(out)


def wrong_crc(rng: random.Random, frame: bytes) -> bytes:
    """The checksum replaced."""
    out = bytearray(frame)
    crc = int.from_bytes(out[-2:], "little")
    out[-2:] = ((crc + rng.randrange(1, 65536)) % 65536).to_bytes(2, "little")  # unsigned
    return bytes(out)


def unknown_id(rng: random.Random, frame: bytes) -> bytes:
    """A MAVLink 2 frame with a message id no dialect defines (CRC left as it was)."""
    out = bytearray(frame)
    if out[0] == 0xFD:
        out[7:10] = rng.randrange(20000, 2**24).to_bytes(3, "little")
    else:
        out[5] = rng.choice((13, 14, 15, 16, 17, 18, 19, 71, 72, 255))
    return bytes(out)


def random_bytes(rng: random.Random, _frame: bytes) -> bytes:
    """Noise, sometimes starting with a magic byte."""
    body = rng.randbytes(rng.randint(0, 300))
    return rng.choice((b"", b"\xfd", b"\xfe")) + body


MUTATIONS: tuple[Callable[[random.Random, bytes], bytes], ...] = (
    flip_bits,
    truncate,
    wrong_length,
    wrong_crc,
    unknown_id,
    random_bytes,
)
"""Ways to break one valid frame."""


def broken_datagram(rng: random.Random, frames: Sequence[bytes]) -> bytes:
    """A datagram of 1-4 broken frames, joined (a mutation may span two frames)."""
    parts = [rng.choice(MUTATIONS)(rng, rng.choice(frames)) for _ in range(rng.randint(1, 4))]
    return b"".join(parts)
