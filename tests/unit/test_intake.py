"""The GCS link's flood guard (asr_autopilot.io.intake): frames cut by their headers,
repeats coalesced, heartbeats past the queue, a decoding budget on the wall clock, the
queue's bound, and a signed link's unsigned frames refused undecoded."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

from asr_autopilot.io.intake import Intake, frame_key, split_frames


class Clock:
    def __init__(self) -> None:
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def _mav(secret: bytes | None = None, system: int = 255) -> mavlink2.MAVLink:
    mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=190)
    if secret is not None:
        mav.signing.secret_key = secret
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 1
        mav.signing.timestamp = 1000
    return mav


def _pack(mav: mavlink2.MAVLink, msg: mavlink2.MAVLink_message) -> bytes:
    """``msg`` framed as ``mav.send`` frames it: numbered, and the number moved on."""
    data = bytes(msg.pack(mav))
    mav.seq = (mav.seq + 1) % 256
    return data


def _list(mav: mavlink2.MAVLink) -> bytes:
    return _pack(mav, mav.param_request_list_encode(1, 1))


def _read(mav: mavlink2.MAVLink, index: int) -> bytes:
    return _pack(mav, mav.param_request_read_encode(1, 1, b"", index))


def _heartbeat(mav: mavlink2.MAVLink) -> bytes:
    return _pack(mav, mav.heartbeat_encode(6, 8, 0, 0, 4, 3))


def test_split_frames_cuts_whole_v1_v2_and_signed_frames_and_refuses_anything_else() -> None:
    mav, signed = _mav(), _mav(b"k" * 32)
    v1 = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    v1.WIRE_PROTOCOL_VERSION = "1.0"
    v1_frame = bytes(
        mavlink2.MAVLink_param_request_list_message(1, 1).pack(v1, force_mavlink1=True)
    )
    parts = [_list(mav), _heartbeat(signed), v1_frame]
    frames = split_frames(b"".join(parts))
    assert frames is not None
    assert [f.data for f in frames] == parts
    assert [f.msg_id for f in frames] == [21, 0, 21]
    assert [f.signed for f in frames] == [False, True, False]
    whole = b"".join(parts)
    assert split_frames(whole[:-1]) is None  # the last frame cut short
    assert split_frames(b"\x00" + whole) is None  # not a start byte
    assert split_frames(b"") is None


def test_a_repeat_of_the_newest_waiting_message_of_its_kind_coalesces_and_nothing_else() -> None:
    clock, mav = Clock(), _mav()
    intake = Intake(clock=clock)
    first, again = _list(mav), _list(mav)
    assert first != again  # the sequence number (and so the CRC) differ
    intake.offer(first + again)
    assert intake.stats.coalesced == 1
    # A, B, A (think ARM, DISARM, ARM): the second A is no repeat of the newest, all stay.
    a, b, a2 = _read(mav, 3), _read(mav, 4), _read(mav, 3)
    intake.offer(a + b + a2)
    assert intake.stats.coalesced == 1
    assert [f.data for f in intake.take()] == [first, a, b, a2]  # in arrival order
    intake.offer(again)  # once taken, the same request waits again
    assert intake.waiting == 1


def test_heartbeats_cost_no_token_keep_their_place_and_are_not_shed_for_a_full_queue() -> None:
    clock, mav = Clock(), _mav()
    intake = Intake(messages_per_s=1000.0, burst=4, queue_frames=8, clock=clock)
    intake.offer(b"".join(_read(mav, i) for i in range(4)))
    assert len(intake.take()) == 4  # the bucket's depth: spent
    intake.offer(_heartbeat(mav))
    assert [f.msg_id for f in intake.take()] == [0]  # with no token left
    reads = [_read(mav, i) for i in range(10, 18)]
    intake.offer(b"".join(reads))  # the queue is full
    beat = _heartbeat(_mav(system=254))
    intake.offer(beat + _read(mav, 99))
    assert intake.stats.shed == 1  # the request behind it, not the heartbeat
    clock.now_s += 0.004  # 4 tokens
    assert [f.data for f in intake.take()] == reads[:4]
    clock.now_s += 0.004
    assert [f.data for f in intake.take()] == [*reads[4:], beat]  # its place, then free
    clock.now_s += 1.0  # never more than the depth
    intake.offer(b"".join(_read(mav, i) for i in range(20, 30)))
    assert len(intake.take()) == 4


def test_a_full_queue_sheds_what_arrives_and_counts_it() -> None:
    clock, mav = Clock(), _mav()
    intake = Intake(burst=2, queue_frames=3, clock=clock)
    intake.offer(b"".join(_read(mav, i) for i in range(5)))
    assert intake.waiting == 3 and intake.stats.shed == 2


def test_a_datagram_that_is_not_whole_frames_waits_whole_weighed_by_its_length() -> None:
    clock = Clock()
    intake = Intake(messages_per_s=1.0, burst=4, clock=clock)
    garbage = b"\x01" * 1400
    intake.offer(garbage)
    intake.offer(_read(_mav(), 1))
    taken = intake.take()
    assert taken[0].data == garbage and taken[0].msg_id is None
    assert len(taken) == 1  # 1400 bytes spent the 4 tokens: the frame waits


def test_a_signed_link_refuses_unsigned_frames_undecoded_and_never_coalesces_signed_ones() -> None:
    refused: list[int] = []
    intake = Intake(clock=Clock(), refuse_unsigned=refused.append)
    real, forger = _mav(b"k" * 32), _mav(b"x" * 32)
    intake.offer(_list(_mav()) + _heartbeat(_mav()))
    assert refused == [21, 0] and intake.waiting == 0
    # A forged copy of a signed request first, then the real one: both wait (a forger
    # must not be able to make the real request look like a repeat).
    intake.offer(_list(forger) + _list(real) + _list(real))
    assert intake.waiting == 3 and intake.stats.coalesced == 0


def test_the_written_out_key_is_frame_key() -> None:
    intake = Intake(clock=Clock())
    for mav in (_mav(), _mav(b"k" * 32)):
        data = _read(mav, 7)
        intake.offer(data)
        frames = split_frames(data)
        assert frames is not None
        assert frames[0].key == frame_key(data, 0, len(data))
        assert intake.take()[-1].key == frames[0].key
