"""Broken and hostile MAVLink over real UDP on 127.0.0.1, into the running processes.

asr-sitl (lockstep), asr-autopilot and a ground station run as in the end-to-end tests,
the vehicle link through a :class:`UdpProxy` that can inject datagrams both ways: to
the SITL from its peer's own address, and to the autopilot's vehicle socket. While the
autopilot flies TRACK, every link gets random bytes, mutated valid frames (bit flips,
truncation, a wrong length byte, a wrong CRC, unknown message ids, MAVLink 1 frames,
several frames in one datagram, a frame split over two) and valid frames with hostile
values that must change nothing (wrong targets and sources, NaN / inf / out-of-range
parameters and commands, stray mission items, garbage pulses).

Then: both processes are alive and answering, the SITL stayed in lockstep, the bad
frames were counted and reported (SYS_STATUS.errors_comm of the autopilot, the SITL's
"SITL drop" STATUSTEXT), every pulse the SITL applied lay in the PWM range, and the
parameters, the mission, the mode and the arming are what they were.

``ASR_FUZZ_EXAMPLES`` scales the datagram count; ``ASR_FUZZ_SEED`` picks the frames.
"""

from __future__ import annotations

import math
import os
import random
import re
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from asr_autopilot.io.links import free_udp_port
from asr_autopilot.io.mavlink_io import MavlinkEndpoint
from asr_autopilot.io.mission_store import MissionStore
from asr_autopilot.mavlink_numbers import MavFrame
from asr_autopilot.mission.items import MissionItem
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.param_table import make_store
from sitl.settings import load_sitl
from sitl.truth import read_truth
from tests.harness.mavlink_fuzz import broken_datagram as broken
from tests.harness.mavlink_fuzz import budget, pack
from tests.harness.stack import running_stack
from tests.harness.udp_proxy import Faults

PWM = load_sitl(config_dir() / "sitl.toml").vehicle.pwm
PARAM_NAMES = make_store(load_autopilot(config_dir() / "autopilot.toml"), None).names()
AP = 1
"""System id of the autopilot (to the GCS) and of the SITL (to the autopilot)."""
IGNORE = {f"chan{ch}_raw": (65535 if ch <= 8 else 0) for ch in range(1, 19)}
HOME = (39.96, 116.30)
TRACK, HOLD = 3, 1
FRAME_MAX = 280
"""Bytes of the longest MAVLink 2 frame (255 payload, header, CRC, signature)."""

Frames = list[bytes]


def _command(rng: random.Random, target: tuple[int, int], command: int, p: list[float]) -> bytes:
    fields = {
        "target_system": target[0],
        "target_component": target[1],
        "command": command,
        "confirmation": 0,
        **{f"param{i + 1}": p[i] for i in range(7)},
    }
    return pack("COMMAND_LONG", fields, 255, 190, mavlink1=rng.random() < 0.2)


def _special(rng: random.Random) -> float:
    return rng.choice((math.nan, math.inf, -math.inf, 3.4e38, -3.4e38))


def gcs_frames(rng: random.Random) -> Frames:
    """Frames a ground station might send that must change nothing: wrong targets, NaN."""
    out = []
    elsewhere = rng.choice(((2, 1), (1, 2), (255, 0), (AP, 190)))
    zeros = [0.0] * 7
    out.append(_command(rng, elsewhere, 400, zeros))  # disarm, for someone else
    out.append(_command(rng, elsewhere, 176, [1.0, 0.0, *zeros[2:]]))  # STANDBY, likewise
    out.append(_command(rng, (AP, 1), 400, [_special(rng), *zeros[1:]]))
    out.append(_command(rng, (AP, 1), 176, [1.0, _special(rng), *zeros[2:]]))
    out.append(_command(rng, (AP, 1), rng.randrange(1000, 65536), [_special(rng)] * 7))
    name = rng.choice(PARAM_NAMES).encode()
    to_us = {"target_system": AP, "target_component": 1}
    out.append(
        pack(
            "PARAM_SET",
            {**to_us, "param_id": name, "param_value": _special(rng), "param_type": 9},
            255,
            190,
        )
    )
    out.append(
        pack(
            "PARAM_SET",
            {
                "target_system": 2,
                "target_component": 1,
                "param_id": name,
                "param_value": 1.0,
                "param_type": 9,
            },
            255,
            190,
        )
    )
    out.append(
        pack(
            "PARAM_REQUEST_READ",
            {**to_us, "param_id": rng.randbytes(16), "param_index": -1},
            255,
            190,
        )
    )
    out.append(pack("SET_MODE", {"target_system": 2, "base_mode": 1, "custom_mode": 0}, 255, 190))
    elsewhere_m = {"target_system": 2, "target_component": 1, "mission_type": 0}
    out.append(pack("MISSION_COUNT", {**elsewhere_m, "count": 1}, 255, 190))
    out.append(pack("MISSION_CLEAR_ALL", elsewhere_m, 255, 190))
    out.append(
        pack(
            "MISSION_ITEM_INT",
            {
                **to_us,
                "seq": rng.randrange(5),
                "frame": 6,
                "command": 16,
                "current": 0,
                "autocontinue": 1,
                "param1": _special(rng),
                "param2": 0.0,
                "param3": 0.0,
                "param4": 0.0,
                "x": 0,
                "y": 0,
                "z": 0.0,
                "mission_type": 0,
            },
            255,
            190,
        )
    )
    return out


def vehicle_frames(rng: random.Random) -> Frames:
    """Frames the autopilot must ignore on its vehicle link: another board's sensors,
    messages no board sends, a board's garbage STATUSTEXT."""
    other = rng.choice((2, 3, 254))
    imu = {
        "time_boot_ms": rng.randrange(2**32),
        "xacc": 0,
        "yacc": 0,
        "zacc": 0,
        "xgyro": 0,
        "ygyro": 0,
        "zgyro": 32767,
        "xmag": 0,
        "ymag": 0,
        "zmag": 0,
        "temperature": 0,
    }
    att = {
        "time_boot_ms": rng.randrange(2**32),
        "roll": _special(rng),
        "pitch": 0.0,
        "yaw": _special(rng),
        "rollspeed": 0.0,
        "pitchspeed": 0.0,
        "yawspeed": 0.0,
    }
    return [
        pack("SCALED_IMU", imu, other, 1),
        pack("ATTITUDE", att, other, 1, mavlink1=True),
        pack("STATUSTEXT", {"severity": rng.randrange(256), "text": rng.randbytes(50)}, AP, 1),
        pack(
            "RC_CHANNELS_OVERRIDE",
            {"target_system": AP, "target_component": 0, **dict.fromkeys(IGNORE, 2000)},
            AP,
            1,
        ),
        pack(
            "PARAM_SET",
            {
                "target_system": AP,
                "target_component": 1,
                "param_id": b"MPC_NP",
                "param_value": 1.0,
                "param_type": 9,
            },
            AP,
            1,
        ),
    ]


def sitl_frames(rng: random.Random) -> Frames:
    """Frames the SITL must drop: overrides for another system or with garbage pulses,
    commands for another system, unknown commands, hostile parameters."""
    garbage = {k: rng.choice((1, 700, 2300, 5000, 65533)) for k in IGNORE}
    to_other = {"target_system": rng.choice((2, 3, 255)), "target_component": 0}
    to_it = {"target_system": AP, "target_component": 0}
    ack_me = {"confirmation": 0, **{f"param{i}": _special(rng) for i in range(1, 8)}}
    return [
        pack("RC_CHANNELS_OVERRIDE", {**to_other, **dict.fromkeys(IGNORE, 1900)}, 255, 191),
        pack("RC_CHANNELS_OVERRIDE", {**to_it, **garbage}, 255, 191),
        pack("COMMAND_LONG", {**to_other, "command": 511, **ack_me}, 255, 191),
        pack("COMMAND_LONG", {**to_it, "command": 511, **ack_me}, 255, 191, mavlink1=True),
        pack("COMMAND_LONG", {**to_it, "command": rng.randrange(1000, 65536), **ack_me}, 255, 191),
        pack(
            "PARAM_SET", {**to_it, "param_id": b"X", "param_value": 0.0, "param_type": 9}, 255, 191
        ),
        # An echo of a frame the SITL has not reached: it must not end or hide a frame.
        pack("TIMESYNC", {"tc1": 1, "ts1": rng.randrange(10**15, 2**63)}, 255, 191),
    ]


def datagrams(rng: random.Random, valid: Callable[[random.Random], Frames]) -> list[bytes]:
    """One burst: broken datagrams, hostile valid frames joined, a frame split in two."""
    corpus = valid(rng)
    out = [d for d in (broken(rng, corpus) for _ in range(3)) if d]
    out.append(b"".join(rng.sample(corpus, k=min(3, len(corpus)))))
    frame = rng.choice(corpus)
    cut = rng.randrange(1, len(frame))
    out += [frame[:cut], frame[cut:]]
    return out


def _mission() -> list[MissionItem]:
    return [
        MissionItem(
            seq=i,
            frame=int(MavFrame.GLOBAL_RELATIVE_ALT_INT),
            command=16,
            param4=math.nan,
            x=round(HOME[0] * 1e7) + 200 * i,
            y=round(HOME[1] * 1e7),
            z=-1.0,
        )
        for i in range(3)
    ]


def _sitl_drops(texts: list[str]) -> dict[str, int]:
    """The counts of the SITL's latest "SITL drop bad=.. src=.." report (empty: none)."""
    for text in reversed(texts):
        if text.startswith("SITL drop"):
            return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", text)}
    return {}


def test_garbage_and_hostile_frames_on_every_link_leave_the_stack_flying(
    tmp_path: Path,
) -> None:
    """Given the stack flying TRACK in lockstep with a mission stored, when every link
    gets broken and hostile datagrams, then nothing crashes, lockstep holds, the bad
    frames are counted, the pulses stay in range and nothing the frames asked changed."""
    seed = int(os.environ.get("ASR_FUZZ_SEED", "7"))
    rng = random.Random(seed)
    bursts = budget(60)
    mission_file = tmp_path / "mission.json"
    MissionStore(mission_file).save(_mission())
    stored = mission_file.read_bytes()
    # the vehicle link through a relay without faults, to inject datagrams both ways
    with running_stack(tmp_path, vehicle_faults=Faults()) as stack:
        proxy = stack.vehicle_proxy
        assert proxy is not None
        gcs = stack.gcs
        stack.engage("line-y3")
        gcs.until(lambda: gcs.heartbeat_state() == (True, TRACK), 10.0, what="armed in TRACK")
        params = gcs.param_list()
        status = gcs.wait_for("SYS_STATUS", 10.0)
        errors_before = int(status.fields["errors_comm"])
        texts_before = len(gcs.heard.texts())
        sent = {"gcs": 0, "vehicle": 0, "sitl": 0}
        for _ in range(bursts):
            for data in datagrams(rng, gcs_frames):
                gcs.link.send_raw(data)
                sent["gcs"] += 1
            for data in datagrams(rng, vehicle_frames):
                proxy.inject(data, upstream=False)
                sent["vehicle"] += 1
            for data in datagrams(rng, sitl_frames):
                proxy.inject(data, upstream=True)
                sent["sitl"] += 1
            gcs.spin(0.05)  # listen between bursts, as a ground station does
            assert stack.alive(), stack.stderr()
        broken_sent = bursts * 3 * 2  # 3 broken datagrams + the 2 halves of a split frame

        def counted() -> bool:
            last = gcs.heard.last("SYS_STATUS")
            return last is not None and int(last.fields["errors_comm"]) - errors_before >= (
                broken_sent
            )

        gcs.until(counted, 15.0, what=f"errors_comm up by {broken_sent}")
        gcs.until(
            lambda: _sitl_drops(gcs.heard.texts()).get("bad", 0) >= broken_sent // 2,
            15.0,
            what="the SITL's drop report",
        )
        drops = _sitl_drops(gcs.heard.texts())
        assert drops["tgt"] > 0 and drops["pwm"] > 0 and drops["cmd"] > 0, drops
        assert params == gcs.param_list()
        start = len(gcs.heard.of("MISSION_COUNT"))
        gcs.link.send("mission_request_list", target_system=AP, target_component=1, mission_type=0)
        count = gcs.wait_for("MISSION_COUNT", 5.0, since=start)
        assert int(count.fields["count"]) == len(_mission())
        assert gcs.heartbeat_state() in ((True, TRACK), (True, HOLD)), gcs.heartbeat_state()
        gcs.wait_for("HEARTBEAT", 5.0, lambda m: m.src_system == AP)
        assert stack.alive(), stack.stderr()

        def relocked() -> bool:
            texts = [t for t in gcs.heard.texts()[texts_before:] if t.startswith("SITL: lock")]
            return not texts or texts[-1] == "SITL: lockstep peer back, locked"

        # No broken frame swallowed a lockstep echo (see the test below), nor did a
        # forged echo hide one: the SITL never fell out of lockstep.
        gcs.until(relocked, 10.0, what="the SITL back in lockstep")
        unlocked = sum("free-running" in t for t in gcs.heard.texts()[texts_before:])
        assert unlocked == 0, gcs.heard.texts()[texts_before:]
        final = gcs.heard.last("SYS_STATUS")
        assert final is not None
        errors = int(final.fields["errors_comm"]) - errors_before
    assert mission_file.read_bytes() == stored
    truth = read_truth(stack.truth)
    pwm = np.column_stack([truth[k] for k in truth if str(k).startswith("pwm_")])
    assert np.all((pwm >= PWM.min_us) & (pwm <= PWM.max_us))
    assert np.any(pwm != PWM.neutral_us)  # it was flying
    t = np.asarray(truth["t_s"])
    assert np.all(np.diff(t) > 0.0)
    report: dict[str, Any] = {**sent, "errors_comm": errors, **drops, "unlocked": unlocked}
    print(f"wire fuzz (seed {seed}): {report}")


@pytest.mark.parametrize("kind", ["udpin", "udpout"])
def test_a_truncated_datagram_does_not_swallow_the_next_one(kind: str) -> None:
    """Given a link, when a datagram holds a frame cut short (a header claiming 50 bytes
    of payload, 2 sent) and the next two hold a TIMESYNC each, then both TIMESYNCs
    arrive: a datagram that begins with a start-of-frame byte begins a frame. Before
    mavlink_io dropped the cut frame, neither arrived, and a lockstep echo swallowed
    this way stalled the SITL for lockstep.wait_s."""
    cut = pack("STATUSTEXT", {"severity": 1, "text": b"x" * 50}, 255, 190)[:12]
    echo = pack("TIMESYNC", {"tc1": 5, "ts1": 123}, 255, 190)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        if kind == "udpin":
            port = free_udp_port()
            link = MavlinkEndpoint(f"udpin:127.0.0.1:{port}", 1, 1)
            dest = ("127.0.0.1", port)
        else:
            link = MavlinkEndpoint(f"udpout:127.0.0.1:{sock.getsockname()[1]}", 1, 1)
            link.send("timesync", tc1=0, ts1=1)
            dest = sock.recvfrom(1024)[1]
        try:
            for data in (cut, echo, echo):
                sock.sendto(data, dest)
            got: list[str] = []
            deadline = time.monotonic() + 1.0
            while got.count("TIMESYNC") < 2 and time.monotonic() < deadline:
                link.wait(0.05)
                got += [m.type for m in link.receive()]
            assert got.count("TIMESYNC") == 2, got
        finally:
            link.close()
