"""MAVLink 2 signing: the key file's checks, and what a signed endpoint takes and refuses,
over real UDP sockets on 127.0.0.1 (signed, unsigned, wrong key, replayed, forged ahead,
stale, MAVLink 1), and the refusal reports."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from MAVProxy.modules.mavproxy_signing import SigningModule
from pymavlink.dialects.v10 import ardupilotmega as mavlink1
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asr_autopilot.io.links import free_udp_port
from asr_autopilot.io.mavlink_io import Incoming, MavlinkEndpoint
from asr_autopilot.io.signing import (
    SigningKey,
    SigningKeyError,
    category,
    load_key,
    secret_from_passphrase,
    signing_timestamp,
)
from asr_autopilot.node.refusals import RefusalReporter
from tests.harness.signing import PASSPHRASE, framer, param_set
from tests.harness.stack import key_file

MINUTE_TICKS = 60 * 100_000


# ------------------------------------------------------------------ the key file
def test_the_secret_is_the_one_mavproxy_makes_of_the_passphrase(tmp_path: Path) -> None:
    key = load_key(key_file(tmp_path, PASSPHRASE))
    assert key.secret == SigningModule.passphrase_to_key(None, PASSPHRASE)
    assert len(key.secret) == 32
    assert PASSPHRASE not in repr(key) and repr(key.secret) not in repr(key)


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o660, 0o602])
def test_a_key_file_others_can_read_or_write_is_refused(tmp_path: Path, mode: int) -> None:
    path = key_file(tmp_path, PASSPHRASE)
    path.chmod(mode)
    with pytest.raises(SigningKeyError) as err:
        load_key(path)
    text = str(err.value)
    assert str(path) in text and f"{mode:04o}" in text and "chmod 600" in text
    assert PASSPHRASE not in text


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (b"", "empty"),
        (b"\n\n", "empty"),
        (b"first\nsecond\n", "more than one line"),
        ("pässphrase\n".encode(), "ASCII"),
        (b"two words\n", "spaces"),
        (b"tab\there\n", "spaces"),
        (b"x" * 2000, "bytes"),
    ],
)
def test_a_malformed_key_file_is_refused_naming_the_problem(
    tmp_path: Path, content: bytes, problem: str
) -> None:
    path = tmp_path / "key"
    path.write_bytes(content)
    path.chmod(0o600)
    with pytest.raises(SigningKeyError) as err:
        load_key(path)
    assert str(path) in str(err.value) and problem in str(err.value)
    assert "second" not in str(err.value) and "words" not in str(err.value)


def test_a_missing_file_a_directory_and_a_symlink_are_refused(tmp_path: Path) -> None:
    with pytest.raises(SigningKeyError, match="not found"):
        load_key(tmp_path / "nothing")
    folder = tmp_path / "dir"
    folder.mkdir(mode=0o700)
    with pytest.raises(SigningKeyError, match="regular file"):
        load_key(folder)
    link = tmp_path / "link"
    link.symlink_to(key_file(tmp_path, PASSPHRASE))
    with pytest.raises(SigningKeyError, match="cannot open"):
        load_key(link)


def test_a_trailing_newline_and_spaces_around_the_passphrase_do_not_change_the_key(
    tmp_path: Path,
) -> None:
    path = tmp_path / "key"
    path.write_bytes(f"  {PASSPHRASE}  \r\n\n".encode())
    path.chmod(0o400)
    assert load_key(path).secret == secret_from_passphrase(PASSPHRASE)


def test_the_signing_clock_counts_10_us_ticks_since_2015() -> None:
    assert signing_timestamp(1420070400.0) == 0
    assert signing_timestamp(1420070401.5) == 150_000
    assert signing_timestamp(0.0) == 0  # never negative


def test_refused_messages_are_sorted_into_what_they_would_have_done() -> None:
    assert category("COMMAND_LONG") == "command" and category("SET_MODE") == "command"
    assert category("MISSION_COUNT") == "mission" and category("MISSION_ITEM_INT") == "mission"
    assert category("PARAM_SET") == "parameter" and category("PARAM_REQUEST_LIST") == "parameter"
    assert category("RC_CHANNELS_OVERRIDE") == "RC" and category("MANUAL_CONTROL") == "RC"
    assert category("HEARTBEAT") == "other"


# ------------------------------------------------------------------ on the wire
class Pair:
    """A signed udpin receiver and a raw socket sending datagrams to it."""

    def __init__(self, key: SigningKey) -> None:
        self.port = free_udp_port()
        self.receiver = MavlinkEndpoint(
            f"udpin:127.0.0.1:{self.port}", 1, 1, autoreconnect=False, signing=key
        )
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.got: list[Incoming] = []

    def send(self, frame: bytes) -> None:
        self.sock.sendto(frame, ("127.0.0.1", self.port))

    def until(self, condition: Callable[[], bool], timeout_s: float = 5.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < deadline, "condition not met in time"
            self.receiver.wait(0.05)
            self.got.extend(self.receiver.receive())

    def close(self) -> None:
        self.sock.close()
        self.receiver.close()


def arm(mav: mavlink2.MAVLink) -> bytes:
    msg = mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    return bytes(msg.pack(mav))


@pytest.fixture
def pair(tmp_path: Path) -> Iterator[Pair]:
    p = Pair(load_key(key_file(tmp_path, PASSPHRASE)))
    yield p
    p.close()


def test_signed_messages_pass_and_unsigned_ones_are_refused_and_counted(pair: Pair) -> None:
    signed = framer(secret_from_passphrase(PASSPHRASE))
    pair.send(arm(signed))
    pair.until(lambda: len(pair.got) == 1)
    assert pair.got[0].type == "COMMAND_LONG"
    unsigned = framer(None)
    pair.send(arm(unsigned))
    pair.send(param_set(unsigned, 2.0))
    rc = unsigned.rc_channels_override_encode(1, 1, *([1900] * 8))
    pair.send(bytes(rc.pack(unsigned)))
    pair.until(lambda: pair.receiver.stats.unsigned == 3)
    stats = pair.receiver.stats
    assert stats.refused == {"COMMAND_LONG": 1, "PARAM_SET": 1, "RC_CHANNELS_OVERRIDE": 1}
    assert stats.bad_signature == 0 and stats.bad_data == 0
    assert len(pair.got) == 1  # no handler saw them
    assert pair.receiver.peer is not None  # the signed sender is the peer


def test_a_wrong_key_is_refused_as_a_bad_signature(pair: Pair) -> None:
    wrong = framer(secret_from_passphrase("not-the-passphrase"))
    pair.send(param_set(wrong, 1.0))
    pair.until(lambda: pair.receiver.stats.bad_signature == 1)
    assert pair.got == [] and pair.receiver.stats.refused == {"PARAM_SET": 1}
    assert pair.receiver.peer is None  # a refused sender never becomes the peer


def test_a_replayed_frame_is_refused(pair: Pair) -> None:
    signed = framer(secret_from_passphrase(PASSPHRASE))
    frame = param_set(signed, 1.0)
    pair.send(frame)
    pair.until(lambda: len(pair.got) == 1)
    pair.send(frame)  # the same bytes again: its timestamp is not newer than the stream's
    pair.until(lambda: pair.receiver.stats.bad_signature == 1)
    newer = param_set(signed, 2.0)
    pair.send(newer)
    pair.until(lambda: len(pair.got) == 2)
    assert pair.got[1].fields["param_value"] == 2.0


def test_a_forged_frame_from_the_future_does_not_lock_the_real_sender_out(pair: Pair) -> None:
    secret = secret_from_passphrase(PASSPHRASE)
    now = signing_timestamp()
    pair.send(arm(framer(secret, now)))
    pair.until(lambda: len(pair.got) == 1)
    # An attacker copies the header of the stream (same link id, system, component), puts
    # a timestamp an hour ahead and cannot make the signature: refused...
    forged = bytearray(arm(framer(secret, now + 60 * MINUTE_TICKS)))
    forged[-1] ^= 0xFF
    pair.send(bytes(forged))
    pair.until(lambda: pair.receiver.stats.bad_signature == 1)
    # ...and the real sender, a second later, is still heard (pymavlink alone would take
    # the forged timestamp as the stream's and refuse it for the next hour).
    pair.send(arm(framer(secret, now + 100_000)))
    pair.until(lambda: len(pair.got) == 2)


def test_a_new_stream_more_than_a_minute_behind_our_clock_is_refused(pair: Pair) -> None:
    secret = secret_from_passphrase(PASSPHRASE)
    pair.send(arm(framer(secret, signing_timestamp() - 2 * MINUTE_TICKS, link_id=9)))
    pair.until(lambda: pair.receiver.stats.bad_signature == 1)
    pair.send(arm(framer(secret, signing_timestamp() - MINUTE_TICKS // 2, link_id=10)))
    pair.until(lambda: len(pair.got) == 1)


def test_mavlink_1_frames_cannot_be_signed_and_are_refused(pair: Pair) -> None:
    mav = mavlink1.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    pair.send(bytes(msg.pack(mav)))
    pair.until(lambda: pair.receiver.stats.unsigned == 1)
    assert pair.got == [] and pair.receiver.stats.refused == {"COMMAND_LONG": 1}


def test_a_signed_endpoint_signs_what_it_sends_and_two_of_them_talk(tmp_path: Path) -> None:
    key = load_key(key_file(tmp_path, PASSPHRASE))
    port = free_udp_port()
    server = MavlinkEndpoint(f"udpin:127.0.0.1:{port}", 1, 1, autoreconnect=False, signing=key)
    client = MavlinkEndpoint(f"udpout:127.0.0.1:{port}", 255, 190, autoreconnect=False, signing=key)
    try:
        got: list[Incoming] = []
        deadline = time.monotonic() + 5.0
        while not got:
            assert time.monotonic() < deadline
            client.send(
                "heartbeat", type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=0
            )
            server.wait(0.05)
            got.extend(server.receive())
        assert got[0].type == "HEARTBEAT" and got[0].src_system == 255
        assert got[0]._msg.get_signed()
        server.send(
            "param_value",
            param_id=b"X",
            param_value=1.0,
            param_type=9,
            param_count=1,
            param_index=0,
        )
        answers: list[Incoming] = []
        deadline = time.monotonic() + 5.0
        while not answers:
            assert time.monotonic() < deadline
            client.wait(0.05)
            answers.extend(client.receive())
        assert answers[0].type == "PARAM_VALUE" and answers[0]._msg.get_signed()
    finally:
        for end in (server, client):
            end.close()


# ------------------------------------------------------------------ the reports
def test_refusals_are_reported_once_per_period_with_what_they_were(pair: Pair) -> None:
    unsigned = framer(None)
    for _ in range(3):
        pair.send(arm(unsigned))
    pair.send(param_set(unsigned, 1.0))
    pair.until(lambda: pair.receiver.stats.unsigned == 4)
    reporter = RefusalReporter(period_s=5.0)
    report = reporter.check("gcs", pair.receiver.stats, now_s=100.0)
    assert report is not None
    assert (report.unsigned, report.bad_signature) == (4, 0)
    assert report.by_category == {"command": 3, "parameter": 1}
    assert report.status_texts() == [
        "gcs: refused 4 unsigned/bad-signed",
        "refused: command 3, parameter 1",
    ]
    assert all(len(t) <= 50 for t in report.status_texts())
    assert "COMMAND_LONG x3" in report.log_line() and "PARAM_SET x1" in report.log_line()
    assert reporter.check("gcs", pair.receiver.stats, now_s=101.0) is None  # nothing new
    pair.send(arm(unsigned))
    pair.until(lambda: pair.receiver.stats.unsigned == 5)
    assert reporter.check("gcs", pair.receiver.stats, now_s=102.0) is None  # not yet due
    later = reporter.check("gcs", pair.receiver.stats, now_s=105.0)
    assert later is not None and later.unsigned == 1 and later.by_type == {"COMMAND_LONG": 1}


def test_the_key_file_is_the_only_way_in() -> None:
    """No command line option takes the passphrase itself (it would show in ps)."""
    from asr_autopilot.cli import autopilot, mission  # noqa: PLC0415
    from sitl import cli as sitl_cli  # noqa: PLC0415

    for parser in (autopilot._parser(), mission._parser(), sitl_cli._parser()):
        options = [o for a in parser._actions for o in a.option_strings]
        assert not any("passphrase" in o or o.endswith("-key") for o in options), options
        assert any(o.endswith("key-file") for o in options)
