"""MAVLink 2 signing against the running processes on 127.0.0.1: a signed ground station
flies, an unsigned or wrongly keyed sender changes nothing and is reported, a replayed
frame is refused; asr-mission and MAVProxy sign with the same passphrase; the vehicle
link is signed end to end with asr-sitl."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from asr_autopilot.gcs.groundstation import MODES
from asr_autopilot.gcs.mission_client import MissionClient
from asr_autopilot.gcs.mission_files import read_mission, write_mission
from asr_autopilot.io.links import free_udp_port
from asr_autopilot.io.mission_store import MissionStore
from asr_autopilot.io.signing import SigningKey, load_key, secret_from_passphrase
from tests.harness.missions import mavproxy, px4_style, same
from tests.harness.signing import PASSPHRASE, framer, param_set
from tests.harness.stack import Stack, key_file, running_stack

TRK_PATH = "TRK_PATH"


def _spoof(stack: Stack, frames: bytes) -> None:
    """``frames`` to the autopilot from the ground station's own address.

    The autopilot's udpout GCS socket is connected to the ground station, so only
    datagrams from its address arrive; on a shared network anyone can forge that source
    address, and only the signature tells the real ground station from them. Here the
    ground station's socket itself carries the forger's bytes.
    """
    stack.gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
    stack.gcs.link.send_raw(frames)


def _refusal_texts(stack: Stack, since: int) -> list[str]:
    return [t for t in stack.gcs.heard.texts()[since:] if "refused" in t]


def test_unsigned_and_wrongly_keyed_messages_change_nothing_and_are_reported(
    tmp_path: Path,
) -> None:
    key = key_file(tmp_path / "keys")
    with running_stack(tmp_path, ["--duration", "300"], gcs_key=key) as stack:
        gcs = stack.gcs
        gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)  # its address known
        assert gcs.param_set(TRK_PATH, 1) == 1  # the signed ground station is obeyed
        # An intruder forging the ground station's address: arm, TRACK, a parameter, a
        # mission upload and the thrusters, unsigned, then a parameter signed with a
        # wrong key, all in one datagram (so one report).
        intruder = framer(None)
        wrong = framer(_key(tmp_path, "not-the-passphrase").secret)
        texts = len(gcs.heard.texts())
        frames = [
            intruder.command_long_encode(1, 1, 400, 0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
            intruder.set_mode_encode(1, 1, MODES["track"]),
            intruder.param_set_encode(1, 1, TRK_PATH.encode(), 3.0, 9),
            intruder.mission_count_encode(1, 1, 1, 0),
            intruder.rc_channels_override_encode(1, 1, *([1900] * 8)),
        ]
        unsigned = b"".join(bytes(m.pack(intruder)) for m in frames)
        forged = bytes(wrong.param_set_encode(1, 1, TRK_PATH.encode(), 2.0, 9).pack(wrong))
        _spoof(stack, unsigned + forged)
        gcs.until(lambda: len(_refusal_texts(stack, texts)) >= 2, 15.0, what="the report")
        reported = _refusal_texts(stack, texts)
        assert reported[0] == "gcs: refused 6 unsigned/bad-signed", reported
        assert reported[1] == "refused: RC 1, command 2, mission 1, parameter 2"
        assert gcs.param_get(TRK_PATH) == 1
        assert gcs.heartbeat_state() == (False, MODES["standby"])
        assert MissionClient(gcs.link, system_id=255, target_system=1).download() == []
        servo = gcs.wait_for("SERVO_OUTPUT_RAW", 5.0)
        assert all(int(servo.fields[f"servo{i}_raw"]) == 1500 for i in range(1, 5))


def _key(tmp_path: Path, passphrase: str) -> SigningKey:
    return load_key(key_file(tmp_path / "other", passphrase, name=f"{passphrase}-file"))


def test_a_replayed_parameter_set_is_refused(tmp_path: Path) -> None:
    key = key_file(tmp_path / "keys")
    with running_stack(tmp_path, ["--duration", "300"], gcs_key=key) as stack:
        gcs = stack.gcs
        # A validly signed PARAM_SET, as a ground station sent it and someone recorded it.
        frame = param_set(framer(secret_from_passphrase(PASSPHRASE), link_id=7), 2.0)
        _spoof(stack, frame)
        gcs.wait_for("PARAM_VALUE", 10.0, lambda m: m.fields["param_value"] == 2.0, since=0)
        assert gcs.param_set(TRK_PATH, 0) == 0
        texts = len(gcs.heard.texts())
        _spoof(stack, frame)  # played back: the same bytes, the same timestamp
        gcs.until(lambda: len(_refusal_texts(stack, texts)) >= 2, 15.0, what="the report")
        assert _refusal_texts(stack, texts) == [
            "gcs: refused 1 unsigned/bad-signed",
            "refused: parameter 1",
        ]
        assert gcs.param_get(TRK_PATH) == 0


def test_asr_mission_signs_with_its_key_file_and_without_it_is_not_heard(
    tmp_path: Path,
) -> None:
    key = key_file(tmp_path / "keys")
    port = free_udp_port()
    plan = tmp_path / "two.waypoints"
    write_mission(plan, px4_style())
    cli = [
        sys.executable,
        "-m",
        "asr_autopilot.cli.mission",
        "--connect",
        f"udpin:127.0.0.1:{port}",
    ]
    with running_stack(
        tmp_path, ["--duration", "300"], ["--gcs", f"udpout:127.0.0.1:{port}"], gcs_key=key
    ):
        unsigned = subprocess.run(
            [*cli, "--timeout", "0.5", "--retries", "2", "upload", str(plan)],
            check=False,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert unsigned.returncode == 1, unsigned.stderr
        assert MissionStore(tmp_path / "mission.json").load() == []
        signed = subprocess.run(
            [*cli, "--key-file", str(key), "upload", str(plan)],
            check=False,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert signed.returncode == 0, signed.stderr
        assert "uploaded 2 items" in signed.stdout
        back = tmp_path / "back.waypoints"
        down = subprocess.run(
            [*cli, "--key-file", str(key), "download", str(back)],
            check=False,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert down.returncode == 0, down.stderr
    assert same(read_mission(back).items, px4_style())
    assert same(MissionStore(tmp_path / "mission.json").load(), px4_style())


def test_asr_mission_refuses_a_key_file_others_can_read(tmp_path: Path) -> None:
    key = key_file(tmp_path)
    key.chmod(0o644)
    run = subprocess.run(
        [sys.executable, "-m", "asr_autopilot.cli.mission", "--key-file", str(key), "clear"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 2
    assert str(key) in run.stderr and "0644" in run.stderr and PASSPHRASE not in run.stderr


def test_mavproxy_with_the_same_passphrase_uploads_a_mission(tmp_path: Path) -> None:
    key = key_file(tmp_path / "keys")
    mp_port = free_udp_port()
    plan = tmp_path / "two.waypoints"
    write_mission(plan, px4_style())
    with (
        running_stack(
            tmp_path, ["--duration", "300"], ["--gcs", f"udpout:127.0.0.1:{mp_port}"], gcs_key=key
        ),
        mavproxy(tmp_path, mp_port, "wp,cmdlong,param,signing") as console,
    ):
        console.say(f"signing key {PASSPHRASE}", "Setup signing key", 10.0)
        console.say(f"wp load {plan}", "Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
    assert same(MissionStore(tmp_path / "mission.json").load(), px4_style())


def test_a_signed_vehicle_link_flies_and_an_unsigned_board_is_not_believed(
    tmp_path: Path,
) -> None:
    key = key_file(tmp_path / "keys")
    # The autopilot wants signatures from the board, the board has no key: every sensor
    # message is refused, so the start-up failsafe never clears and nothing arms.
    with running_stack(
        tmp_path / "unsigned-board",
        ["--duration", "300"],
        ["--vehicle-key-file", str(key)],
    ) as stack:
        gcs = stack.gcs
        gcs.until(
            lambda: "vehicle: refused" in " ".join(gcs.heard.texts()), 20.0, what="the report"
        )
        assert gcs.arm(5.0) != 0
    # Both ends keyed: it arms and flies TRACK.
    with running_stack(
        tmp_path / "signed", ["--duration", "25"], vehicle_key=key, gcs_key=key
    ) as stack:
        stack.engage("line-y3")
        stack.gcs.until(
            lambda: stack.gcs.heartbeat_state() == (True, MODES["track"]), 10.0, what="TRACK"
        )
        stack.wait_sitl()
        texts = stack.gcs.heard.texts()
        assert not any("unsigned/bad-signed" in t for t in texts), texts
        assert not any("sig=" in t and not t.endswith("sig=0") for t in texts), texts
