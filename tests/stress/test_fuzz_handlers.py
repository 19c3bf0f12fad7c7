"""Hostile MAVLink to every message handler of both processes, in process.

The autopilot's :class:`Node` runs on links whose receive is fed by the test and whose
send records, then really encodes through pymavlink (a value pymavlink cannot pack
fails the test), on a virtual clock; the SITL's :class:`SitlServer` likewise. Every
message is packed into a real MAVLink frame and decoded back, so values arrive as the
wire gives them (float32, NaN payloads, truncated strings). After every message:

* no exception escapes, and everything the process answers can be encoded;
* every RC_CHANNELS_OVERRIDE the autopilot sends and every pulse the SITL applies lies
  in the PWM map's range of ``config/vehicle.toml``, addressed to the board heard;
* the EKF's state and covariance and the depth estimate stay finite;
* parameters keep values in their declared ranges, and change only through a PARAM_SET
  addressed to the autopilot that carries the new value;
* the mission changes only when a transfer completed and was acknowledged ACCEPTED,
  and every stored item passes the mission checks and can be sent back;
* mode and arming change only through a valid command addressed to the autopilot (or
  a failsafe, which only ever switches to HOLD).

Budgets scale with ``ASR_FUZZ_EXAMPLES`` (see tests/harness/mavlink_fuzz.py, tools/scripts/fuzz.py).
"""

from __future__ import annotations

import dataclasses
import math
import socket
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from asr_autopilot.estimation.settings import HomeSettings
from asr_autopilot.io.links import Link
from asr_autopilot.io.mavlink_io import Incoming, MavlinkEndpoint
from asr_autopilot.mavlink_numbers import MavCmd, MavFrame, MissionCommand
from asr_autopilot.mission.items import MissionItem, check_mission, item_fields
from asr_autopilot.node.node import Node
from asr_autopilot.safety.supervisor import Mode
from asr_autopilot.settings.autopilot import AutopilotConfig, load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.param_table import make_store
from asr_autopilot.settings.params import ParamStore, as_float32
from sitl.server import SitlServer
from sitl.settings import load_profile, load_sitl
from tests.harness.mavlink_fuzz import (
    FLOAT_SPECIALS,
    budget,
    decode,
    hostile_fields,
    hostile_floats,
    hostile_ints,
    pack,
    targets,
    wire,
)

CONFIG = load_autopilot(config_dir() / "autopilot.toml")
PWM = CONFIG.controller.vehicle.pwm
CHANNELS = tuple(j.channel for j in CONFIG.controller.vehicle.thrusters)
HOME = (39.96, 116.30)
#: Home from the config, not from 50 fixes: a warm node in 1.5 s of vehicle time.
FAST_CONFIG = dataclasses.replace(
    CONFIG, home=HomeSettings(source="config", lat_deg=HOME[0], lon_deg=HOME[1])
)
T = CONFIG.controller.mpc.dt_s
BOARD = 1
"""System id of the (simulated) I/O board; the autopilot is system 1 to the GCS too."""
GCS = (255, 190)
AP = (CONFIG.links.gcs_system_id, CONFIG.links.gcs_component_id)
IGNORE = {ch: (65535 if ch <= 8 else 0) for ch in range(1, 19)}

FUZZ = settings(
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    database=None,
    derandomize=True,
    print_blob=True,
)
"""The fuzz tests' profile: no deadline (a rig warms up a node), no example database,
the same examples every run (seeded from each test; a failure prints the blob that
replays it); ``tools/scripts/fuzz.py`` runs them with bigger budgets."""


def fuzz(examples: int) -> settings:
    """:data:`FUZZ` with ``examples`` examples, scaled by ``ASR_FUZZ_EXAMPLES``."""
    return settings(FUZZ, max_examples=budget(examples))


# ====================================================================== the rigs
class Clock:
    """Virtual wall clock of a rig: the test advances it."""

    def __init__(self) -> None:
        self.now_s = 1000.0

    def __call__(self) -> float:
        return self.now_s


@contextmanager
def sink_port() -> Iterator[int]:
    """A bound 127.0.0.1 UDP port nobody reads: where the rigs' links really send."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        yield int(sock.getsockname()[1])


class FeedLink(Link):
    """A real link whose receive returns what the test fed it and whose sends are kept."""

    def __init__(self, port: int, system_id: int, component_id: int, name: str, clock: Clock):
        super().__init__(f"udpout:127.0.0.1:{port}", system_id, component_id, name=name)
        self.clock = clock
        self.inbox: list[Incoming] = []
        self.sent: list[tuple[str, dict[str, Any]]] = []

    def receive(self) -> list[Incoming]:
        got, self.inbox = self.inbox, []
        if got:
            self.last_heard_s = self.clock()
        return got

    def send(self, name: str, **fields: Any) -> None:
        self.sent.append((name, fields))
        super().send(name, **fields)  # pymavlink packs it: a value it cannot pack raises


def sensor_frame(t_s: float, k: int) -> list[Incoming]:
    """One control period of a board at home, level, still: what the SITL's lockstep
    frame holds, with its TIMESYNC request last."""
    ms = round(t_s * 1000)
    out = wire(
        "SCALED_IMU",
        {
            "time_boot_ms": ms,
            "xacc": 0,
            "yacc": 0,
            "zacc": -1000,
            "xgyro": 0,
            "ygyro": 0,
            "zgyro": 0,
            "xmag": 200,
            "ymag": 0,
            "zmag": 400,
            "temperature": 0,
        },
    )
    out += wire("ATTITUDE", {**_attitude(), "time_boot_ms": ms})
    if k % 2 == 0:
        out += wire("GPS_RAW_INT", clean_fix(t_s))
        out += wire(
            "SCALED_PRESSURE",
            {
                "time_boot_ms": ms,
                "press_abs": 1015.2,
                "press_diff": 0.0,
                "temperature": 2000,
                "temperature_press_diff": 0,
            },
        )
    if k % 10 == 0:
        out += wire("SYS_STATUS", clean_battery())
    return out


def clean_fix(t_s: float) -> dict[str, Any]:
    return {
        "time_usec": round(t_s * 1e6),
        "fix_type": 3,
        "lat": round(HOME[0] * 1e7),
        "lon": round(HOME[1] * 1e7),
        "alt": 0,
        "eph": 100,
        "epv": 100,
        "vel": 0,
        "cog": 0,
        "satellites_visible": 10,
        "alt_ellipsoid": 0,
        "h_acc": 20,
        "v_acc": 20,
        "vel_acc": 0,
        "hdg_acc": 0,
        "yaw": 0,
    }


def clean_battery() -> dict[str, Any]:
    return {
        "onboard_control_sensors_present": 0,
        "onboard_control_sensors_enabled": 0,
        "onboard_control_sensors_health": 0,
        "load": 100,
        "voltage_battery": 16000,
        "current_battery": 100,
        "battery_remaining": 90,
        "drop_rate_comm": 0,
        "errors_comm": 0,
        "errors_count1": 0,
        "errors_count2": 0,
        "errors_count3": 0,
        "errors_count4": 0,
    }


def timesync(t_s: float) -> list[Incoming]:
    return wire("TIMESYNC", {"tc1": 0, "ts1": round(t_s * 1e9)})


@dataclass
class Rig:
    """A Node on fed links, driven frame by frame like the SITL's lockstep."""

    node: Node
    vehicle: FeedLink
    gcs: FeedLink
    clock: Clock
    k: int = 0
    checked: dict[str, int] = field(default_factory=dict)
    overrides: int = 0

    @property
    def t_s(self) -> float:
        return self.k * T

    def frame(self, extra: Sequence[Incoming] = ()) -> None:
        """The next control period: sensors, ``extra`` (before the TIMESYNC), the step."""
        self.k += 1
        self.clock.now_s += T
        msgs = sensor_frame(self.t_s, self.k) + list(extra) + timesync(self.t_s)
        if self.k % 4 == 0:  # 5 Hz, as a board reports the pulses it applies
            msgs[:0] = self.servo_report()
        if self.k % 20 == 0:
            self.gcs.inbox += wire("HEARTBEAT", gcs_heartbeat(), *GCS)
        self.vehicle.inbox += msgs
        self.node.housekeeping(self.clock())
        self.node.drain()
        self.check()

    def servo_report(self) -> list[Incoming]:
        """SERVO_OUTPUT_RAW of a board that applies every override it gets (outputs n
        carry RC channel n, as ArduSub's RCINn passthrough)."""
        last: dict[str, Any] = next(
            (f for name, f in reversed(self.vehicle.sent) if name == "rc_channels_override"),
            {},
        )

        def pulse(channel: int) -> int:
            value = int(last.get(f"chan{channel}_raw", 0))
            return value if 0 < value < 65534 else 1500  # released or left: neutral

        fields = {f"servo{i}_raw": pulse(i) for i in range(1, 17)}
        return wire("SERVO_OUTPUT_RAW", {**fields, "time_usec": round(self.t_s * 1e6), "port": 0})

    def gcs_message(self, msg: Incoming) -> list[tuple[str, dict[str, Any]]]:
        """Hand ``msg`` to the GCS link; what the autopilot answered on it."""
        start = len(self.gcs.sent)
        self.gcs.inbox.append(msg)
        self.node.drain()
        self.check()
        return self.gcs.sent[start:]

    def command(self, command: int, *params: float) -> int:
        """A valid COMMAND_LONG from the GCS; the result of its COMMAND_ACK."""
        p = [*params, *([0.0] * (7 - len(params)))]
        fields = {
            "target_system": AP[0],
            "target_component": AP[1],
            "command": command,
            "confirmation": 0,
            **{f"param{i + 1}": p[i] for i in range(7)},
        }
        answers = self.gcs_message(wire("COMMAND_LONG", fields, *GCS)[0])
        acks = [f for n, f in answers if n == "command_ack" and f["command"] == command]
        return int(acks[-1]["result"])

    def fly(self) -> None:
        """Warm up, select TRACK and arm: the thrusters are working from here."""
        for _ in range(30):
            self.frame()
        assert self.command(176, 1.0, float(Mode.TRACK.custom_mode)) == 0
        assert self.command(400, 1.0) == 0, self.gcs.sent[-3:]
        for _ in range(5):
            self.frame()
        assert self.node.supervisor.armed and self.node.supervisor.mode is Mode.TRACK

    def check(self) -> None:
        """What must hold after anything the node was given."""
        for name, f in self.vehicle.sent[self.overrides :]:
            if name != "rc_channels_override":
                continue
            assert f["target_system"] == BOARD, f"override to system {f['target_system']}"
            for ch in range(1, 19):
                pulse = f[f"chan{ch}_raw"]
                if ch in CHANNELS:
                    assert PWM.min_us <= pulse <= PWM.max_us, f"chan{ch} = {pulse} us"
                else:
                    assert pulse == IGNORE[ch], f"chan{ch} = {pulse}: want ignore"
            self.checked["overrides"] = self.checked.get("overrides", 0) + 1
        self.overrides = len(self.vehicle.sent)
        ekf = self.node.nav.ekf
        assert np.all(np.isfinite(ekf.state)), ekf.state
        P = ekf.covariance
        assert np.all(np.isfinite(P)), P
        assert np.all(np.diag(P) >= 0.0), np.diag(P)
        assert math.isfinite(ekf.sway_m_s)
        depth = self.node.nav.depth
        assert math.isfinite(depth.depth_m) and math.isfinite(depth.depth_rate_m_s)
        assert np.all(np.isfinite(depth.covariance))
        check_params(self.node.params)
        check_mission_items(self.node.missions.server.items)


def gcs_heartbeat() -> dict[str, Any]:
    return {
        "type": 6,
        "autopilot": 8,
        "base_mode": 0,
        "custom_mode": 0,
        "system_status": 4,
        "mavlink_version": 3,
    }


@contextmanager
def rig(config: AutopilotConfig = FAST_CONFIG) -> Iterator[Rig]:
    """A fresh Node, its links on ports nobody reads, parameters and mission in memory."""
    clock = Clock()
    with sink_port() as vehicle_port, sink_port() as gcs_port:
        links = config.links
        vehicle = FeedLink(
            vehicle_port, links.vehicle_system_id, links.vehicle_component_id, "vehicle", clock
        )
        gcs = FeedLink(gcs_port, *AP, "gcs", clock)
        try:
            node = Node(config, vehicle, gcs, make_store(config, None), None, clock=clock)
            yield Rig(node, vehicle, gcs, clock)
        finally:
            vehicle.close()
            gcs.close()


def check_params(params: ParamStore) -> None:
    """Every parameter holds a value its spec allows."""
    for spec in params.specs:
        value = params.get(spec.name)
        assert math.isfinite(value), f"{spec.name} = {value}"
        assert spec.in_range(value), f"{spec.name} = {value} not in {spec.range_text}"
        if spec.kind != "float":
            assert value == int(value), f"{spec.name} = {value}"


def check_mission_items(items: Sequence[MissionItem]) -> None:
    """The stored mission passes the checks and every item can be sent back."""
    check_mission(list(items))
    for item in items:
        f = {"target_system": GCS[0], "target_component": GCS[1], **item_fields(item)}
        pack("MISSION_ITEM_INT", f)
        pack("MISSION_ITEM", {**f, "x": float(item.x), "y": float(item.y)})


# ============================================================ the vehicle link
def _now_or(hostile: st.SearchStrategy[int]) -> st.SearchStrategy[int | None]:
    """None (stamped with the current time when sent) or a hostile stamp."""
    return st.one_of(st.none(), st.none(), hostile)


VEHICLE_STAMPS = {
    "time_boot_ms": _now_or(hostile_ints("uint32_t")),
    "time_usec": _now_or(hostile_ints("uint64_t")),
}
VEHICLE_MESSAGES = {
    "SCALED_IMU": {"time_boot_ms": VEHICLE_STAMPS["time_boot_ms"]},
    "ATTITUDE": {"time_boot_ms": VEHICLE_STAMPS["time_boot_ms"]},
    "GPS_RAW_INT": {
        "time_usec": VEHICLE_STAMPS["time_usec"],
        "fix_type": st.one_of(st.just(3), hostile_ints("uint8_t")),
    },
    "SCALED_PRESSURE": {"time_boot_ms": VEHICLE_STAMPS["time_boot_ms"]},
    "SYS_STATUS": {},
    "STATUSTEXT": {},
    "TIMESYNC": {
        "tc1": st.one_of(st.just(0), hostile_ints("int64_t")),
        "ts1": st.one_of(st.none(), hostile_ints("int64_t")),
    },
    "HEARTBEAT": {},
    "SYSTEM_TIME": {"time_boot_ms": VEHICLE_STAMPS["time_boot_ms"]},
    "COMMAND_ACK": {},
    "SIM_STATE": {},
    "PARAM_SET": {},  # a GCS message on the vehicle link: ignored
    "RC_CHANNELS_OVERRIDE": {},
}
"""Every message the vehicle side handles (or must ignore), and fields kept plausible."""


@dataclass(frozen=True)
class Hostile:
    """A message to send: its type, fields (None: the time now) and sender."""

    name: str
    fields: dict[str, Any]
    src_system: int = BOARD
    src_component: int = 1

    def at(self, t_s: float) -> list[Incoming]:
        """Encoded and decoded, unset stamps filled in with ``t_s``."""
        now = {
            "time_boot_ms": round(t_s * 1e3),
            "time_usec": round(t_s * 1e6),
            "ts1": round(t_s * 1e9),
        }
        f = {k: (now[k] if v is None else v) for k, v in self.fields.items()}
        return wire(self.name, f, self.src_system, self.src_component)


def vehicle_messages() -> st.SearchStrategy[Hostile]:
    return st.sampled_from(sorted(VEHICLE_MESSAGES)).flatmap(
        lambda name: st.builds(
            Hostile,
            st.just(name),
            hostile_fields(name, **VEHICLE_MESSAGES[name]),
            st.sampled_from((BOARD, BOARD, BOARD, 2, 255)),
            hostile_ints("uint8_t"),
        )
    )


@fuzz(40)
@given(plan=st.lists(st.tuples(st.integers(0, 19), vehicle_messages()), min_size=1, max_size=12))
def test_hostile_sensor_messages_never_crash_the_node_or_leave_the_pwm_range(
    plan: list[tuple[int, Hostile]],
) -> None:
    """Given a node flying TRACK, when hostile board messages arrive among 1 s of clean
    frames, then it keeps its arming, flies on or holds, and its thrusters stay in range."""
    with rig() as r:
        r.fly()
        for frame in range(20):
            extra = [m for at, hostile in plan if at == frame for m in hostile.at(r.t_s + T)]
            r.frame(extra)
        for _ in range(40):  # 2 s of clean frames: the estimate recovers
            r.frame()
        sup = r.node.supervisor
        assert sup.armed, "disarmed by a board message"
        assert sup.mode is Mode.TRACK or (
            sup.mode is Mode.HOLD and sup.mode_before_failsafe is Mode.TRACK
        ), sup.mode
        event(f"mode after: {sup.mode.name}")
        if r.node.nav.counters.time_jumps:
            event("a time jump")
        nav = r.node.nav.nav_state()
        assert math.hypot(nav.north_m, nav.east_m) < 5.0, nav
        assert r.checked["overrides"] >= 60


def test_one_sample_stamped_an_hour_ahead_is_dropped_and_a_confirmed_jump_is_taken() -> None:
    """Given a flying node, when one ATTITUDE is stamped an hour ahead (a corrupt or
    hostile time_boot_ms), then the node drops it (counted): no control step at the
    bogus time, no frame lost, TRACK flies on. When the board's clock really jumps (two
    stamps in a row), the node goes on from there and the EKF restarts its clock instead
    of integrating an hour (72000 RK4 substeps, seconds of CPU, a covariance that trips
    the position failsafe); the telemetry streams and MISSION_CURRENT go on once the
    clock is back."""
    with rig() as r:
        r.fly()
        sigma = r.node.nav.nav_state().position_sigma_m
        overrides = r.checked["overrides"]
        jump = Hostile("ATTITUDE", {**_attitude(), "time_boot_ms": round((r.t_s + 3600) * 1e3)})
        r.frame(jump.at(0.0))
        assert r.node.vehicle_clock.implausible_stamps == 1 and r.node.nav.counters.time_jumps == 0
        for _ in range(40):
            r.frame()
        assert r.checked["overrides"] >= overrides + 41  # every frame's step ran
        # The clock jumps for real: two messages in a row an hour ahead.
        ahead = round((r.t_s + 3600) * 1e3)
        first = Hostile("ATTITUDE", {**_attitude(), "time_boot_ms": ahead}).at(0.0)
        second = Hostile("ATTITUDE", {**_attitude(), "time_boot_ms": ahead + 20}).at(0.0)
        start = time.perf_counter()
        r.frame(first + second)
        took_s = time.perf_counter() - start
        assert took_s < 1.0, f"a frame took {took_s:.1f} s"
        assert r.node.vehicle_clock.implausible_stamps == 2 and r.node.nav.counters.time_jumps == 1
        overrides, sent = r.checked["overrides"], len(r.gcs.sent)
        for _ in range(40):
            r.frame()
        # Frames are lost to the clock going back an hour, which the node takes for a
        # reboot of the board; then it flies on.
        assert r.checked["overrides"] >= overrides + 38
        names = [n for n, _ in r.gcs.sent[sent:]]
        assert names.count("attitude") >= 15, names  # 10 Hz for 2 s
        assert names.count("sys_status") >= 1 and names.count("mission_current") >= 1, names
        assert r.node.supervisor.mode is Mode.TRACK
        assert r.node.nav.nav_state().position_sigma_m < 2.0 * sigma + 0.05


def _attitude() -> dict[str, Any]:
    return {
        "time_boot_ms": 0,
        "roll": 0.0,
        "pitch": 0.0,
        "yaw": 0.0,
        "rollspeed": 0.0,
        "pitchspeed": 0.0,
        "yawspeed": 0.0,
    }


# ================================================================ the GCS link
KNOWN_COMMANDS = (176, 224, 300, 400, 410, 511, 512, 520)
PARAM_NAMES = tuple(make_store(CONFIG, None).names())


def command_params() -> st.SearchStrategy[float]:
    """A command parameter: a meaningful value or a hostile one."""
    return st.one_of(st.sampled_from((0.0, 1.0, 2.0, 3.0, 21196.0, 33.0, 242.0)), hostile_floats())


def param_ids() -> st.SearchStrategy[bytes]:
    names = st.sampled_from(PARAM_NAMES).map(str.encode)
    mangled = names.flatmap(
        lambda n: st.sampled_from((n.lower(), n[:-1], n + b"X", b" " + n, n + b"\x00junk"))
    )
    return st.one_of(names, names, mangled, st.binary(max_size=16))


def param_values() -> st.SearchStrategy[float]:
    """Hostile values, and each parameter's bounds and the floats either side."""
    bounds: list[float] = []
    for spec in make_store(CONFIG, None).specs:
        for b in (spec.lo, spec.hi):
            if b is not None:
                bounds += [
                    b,
                    float(np.nextafter(np.float32(b), np.float32(-np.inf))),
                    float(np.nextafter(np.float32(b), np.float32(np.inf))),
                ]
    return st.one_of(hostile_floats(), st.sampled_from(sorted(set(bounds))))


def _gcs(name: str, **fixed: Any) -> st.SearchStrategy[Hostile]:
    defaults = {"target_system": targets(AP[0]), "target_component": targets(AP[1])}
    fields = hostile_fields(name, **{**defaults, **fixed})
    return st.builds(
        Hostile,
        st.just(name),
        fields,
        st.sampled_from((GCS[0], GCS[0], 254, 0)),
        st.sampled_from((GCS[1], GCS[1], 1, 0)),
    )


def _seq() -> st.SearchStrategy[int]:
    return st.one_of(st.integers(0, 3), hostile_ints("uint16_t"))


def _mission_type() -> st.SearchStrategy[int]:
    return st.one_of(st.just(0), hostile_ints("uint8_t"))


def gcs_messages() -> st.SearchStrategy[Hostile]:
    cmd = st.one_of(st.sampled_from(KNOWN_COMMANDS), hostile_ints("uint16_t"))
    params = {f"param{i}": command_params() for i in range(1, 8)}
    return st.one_of(
        _gcs(
            "COMMAND_LONG",
            command=st.sampled_from((176, 300, 400)),
            param1=st.sampled_from((0.0, 1.0)),
            param2=st.sampled_from((0.0, 1.0, 3.0)),
        ),
        _gcs("COMMAND_LONG", command=cmd, **params),
        _gcs("COMMAND_INT", command=cmd, **{k: params[k] for k in ("param1", "param2")}),
        _gcs(
            "SET_MODE",
            base_mode=st.sampled_from((1, 0, 129, 255)),
            custom_mode=st.one_of(st.integers(0, 4), hostile_ints("uint32_t")),
        ),
        _gcs("PARAM_SET", param_id=param_ids(), param_value=param_values()),
        _gcs("PARAM_REQUEST_READ", param_id=param_ids()),
        _gcs("PARAM_REQUEST_LIST"),
        _gcs("HEARTBEAT", type=st.sampled_from((6, 1, 12, 255))),
        _gcs(
            "MISSION_COUNT",
            count=st.one_of(st.integers(0, 3), hostile_ints("uint16_t")),
            mission_type=_mission_type(),
        ),
        _gcs(
            "MISSION_ITEM_INT",
            seq=_seq(),
            mission_type=_mission_type(),
            command=st.sampled_from([int(c) for c in MissionCommand]),
            frame=st.sampled_from([int(f) for f in MavFrame]),
        ),
        _gcs(
            "MISSION_ITEM",
            seq=_seq(),
            mission_type=_mission_type(),
            command=st.sampled_from([int(c) for c in MissionCommand]),
            frame=st.sampled_from([int(f) for f in MavFrame]),
        ),
        _gcs("MISSION_REQUEST_LIST", mission_type=_mission_type()),
        _gcs("MISSION_REQUEST_INT", seq=_seq(), mission_type=_mission_type()),
        _gcs("MISSION_REQUEST", seq=_seq(), mission_type=_mission_type()),
        _gcs("MISSION_ACK", mission_type=_mission_type()),
        _gcs("MISSION_CLEAR_ALL", mission_type=_mission_type()),
        _gcs("MISSION_SET_CURRENT", seq=_seq()),
        _gcs("RC_CHANNELS_OVERRIDE"),  # a vehicle message on the GCS link: ignored
        _gcs("TIMESYNC"),
    )


def _addressed(f: dict[str, Any]) -> bool:
    return f.get("target_system", 0) in (0, AP[0]) and f.get("target_component", 0) in (0, AP[1])


def _allowed_transition(
    msg: Incoming, before: tuple[Mode, bool], after: tuple[Mode, bool], acks: list[int]
) -> bool:
    """Whether ``msg`` is a valid command that makes ``before`` into ``after``."""
    f = msg.fields
    if not _addressed(f):
        return False
    if msg.type == "SET_MODE":
        return (
            before[1] == after[1]
            and int(f["base_mode"]) & 1 == 1
            and Mode.from_custom_mode(int(f["custom_mode"])) is after[0]
        )
    commanded = msg.type in ("COMMAND_LONG", "COMMAND_INT") and acks == [0]
    return commanded and _command_allows(f, before, after)


def _command_allows(f: dict[str, Any], before: tuple[Mode, bool], after: tuple[Mode, bool]) -> bool:
    """Whether an accepted COMMAND_LONG / COMMAND_INT with fields ``f`` makes that change."""
    (mode0, armed0), (mode1, armed1) = before, after
    command, p1, p2 = int(f["command"]), float(f["param1"]), float(f["param2"])
    if command == MavCmd.COMPONENT_ARM_DISARM:
        return mode0 == mode1 and p1 == float(armed1)
    if armed0 != armed1:
        return False
    if command == MavCmd.DO_SET_MODE:
        valid = math.isfinite(p1) and int(p1) & 1 and math.isfinite(p2)
        return bool(valid) and Mode.from_custom_mode(int(p2)) is mode1
    return command == MavCmd.MISSION_START and mode1 is Mode.MISSION


def gcs_step(r: Rig, msg: Incoming) -> None:
    """Hand one GCS message to the node and check what it may have changed."""
    node = r.node
    sup = node.supervisor
    before = (sup.mode, sup.armed)
    params = {n: node.params.get(n) for n in PARAM_NAMES}
    items = list(node.missions.server.items)
    answers = r.gcs_message(msg)
    after = (sup.mode, sup.armed)
    acks = [int(f["result"]) for n, f in answers if n == "command_ack"]
    if after != before:
        assert _allowed_transition(msg, before, after, acks), (msg.fields, before, after)
        event("mode or arming changed by a valid command")
    for name in PARAM_NAMES:
        now = node.params.get(name)
        if now != params[name]:
            f = msg.fields
            assert msg.type == "PARAM_SET" and _addressed(f), (name, msg.fields)
            assert f["param_id"] == name, (name, f["param_id"])
            assert as_float32(now) == as_float32(float(f["param_value"])), (name, now, f)
            event("a parameter changed by a valid PARAM_SET")
    if node.missions.server.items != items:
        mission_acks = [f for n, f in answers if n == "mission_ack"]
        assert mission_acks and mission_acks[-1]["type"] == 0, (msg.fields, answers)
        assert _addressed(msg.fields)
        event("the mission replaced")


@fuzz(40)
@given(plan=st.lists(gcs_messages(), min_size=1, max_size=25))
def test_hostile_ground_station_messages_change_nothing_they_may_not(
    plan: list[Hostile],
) -> None:
    """Given a warm node (TRACK, armed) hearing clean sensor frames, when hostile ground
    station messages arrive, then only valid commands addressed to it change its mode or
    arming, only valid PARAM_SETs its parameters, only complete uploads its mission."""
    with rig() as r:
        r.fly()
        for hostile in plan:
            for msg in hostile.at(r.t_s):
                gcs_step(r, msg)
            r.frame()


@fuzz(60)
@given(
    name=st.sampled_from(PARAM_NAMES),
    value=param_values(),
    target=st.tuples(targets(AP[0]), targets(AP[1])),
)
def test_a_param_set_is_applied_only_when_valid_and_for_us(
    name: str, value: float, target: tuple[int, int]
) -> None:
    """Given the node's parameters, when PARAM_SET carries any float32 for any of them,
    then a refused value leaves the parameter as it was and an accepted one is in range."""
    with rig() as r:
        old = r.node.params.get(name)
        fields = {
            "target_system": target[0],
            "target_component": target[1],
            "param_id": name.encode(),
            "param_value": value,
            "param_type": 9,
        }
        (msg,) = wire("PARAM_SET", fields, *GCS)
        answers = r.gcs_message(msg)
        now = r.node.params.get(name)
        spec = r.node.params.spec(name)
        if not _addressed(msg.fields):
            assert now == old and answers == []
            return
        sent = float(msg.fields["param_value"])
        replies = [f for n, f in answers if n == "param_value"]
        assert [f["param_id"] for f in replies] == [name.encode()]
        assert replies[0]["param_value"] == now
        if not math.isfinite(sent):
            assert now == old
        if now != old:
            assert spec.in_range(now) and as_float32(now) == as_float32(sent)
        event(
            "accepted"
            if replies and not [n for n, _ in answers if n == "statustext"]
            else "refused"
        )


# ------------------------------------------------------------ mission uploads
def mostly(value: Any, hostile: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """``value`` seven times in eight, else ``hostile``: whole items come out valid often
    enough for uploads to be accepted, and any one field can still spoil one."""
    return st.integers(0, 7).flatmap(lambda i: st.just(value) if i else hostile)


def mission_items() -> st.SearchStrategy[dict[str, Any]]:
    """MISSION_ITEM(_INT) fields, plausible or hostile field by field."""
    frames = st.one_of(st.sampled_from([int(f) for f in MavFrame]), hostile_ints("uint8_t"))
    commands = st.one_of(
        st.sampled_from([int(c) for c in MissionCommand]), hostile_ints("uint16_t")
    )
    return st.fixed_dictionaries(
        {
            "frame": mostly(int(MavFrame.GLOBAL_RELATIVE_ALT_INT), frames),
            "command": mostly(16, commands),
            "current": st.integers(0, 1),
            "autocontinue": st.integers(0, 1),
            **{f"param{i}": mostly(0.0, hostile_floats()) for i in range(1, 5)},
            "x": mostly(round(HOME[0] * 1e7), hostile_ints("int32_t")),
            "y": mostly(round(HOME[1] * 1e7), hostile_ints("int32_t")),
            "z": mostly(-1.0, hostile_floats()),
        }
    )


FLOAT_X = mostly(HOME[0], st.one_of(st.sampled_from(FLOAT_SPECIALS), st.floats(width=32)))
FLOAT_Y = mostly(HOME[1], st.one_of(st.sampled_from(FLOAT_SPECIALS), st.floats(width=32)))


@fuzz(50)
@given(
    items=st.lists(mission_items(), min_size=1, max_size=4),
    as_float=st.booleans(),
    float_xy=st.lists(st.tuples(FLOAT_X, FLOAT_Y), min_size=4, max_size=4),
    stray=st.lists(gcs_messages(), max_size=4),
)
def test_a_mission_upload_replaces_the_mission_only_when_every_item_is_valid(
    items: list[dict[str, Any]],
    as_float: bool,
    float_xy: list[tuple[float, float]],
    stray: list[Hostile],
) -> None:
    """Given a node with a mission in force, when a ground station uploads hostile items
    (another station's stray messages between them), then the new mission is in force
    exactly when every item passed and the upload was acknowledged; else the old stays."""
    name = "MISSION_ITEM" if as_float else "MISSION_ITEM_INT"
    with rig() as r:
        upload(r, [_waypoint(0), _waypoint(1)], "MISSION_ITEM_INT")
        old = list(r.node.missions.server.items)
        assert len(old) == 2
        sent = []
        for seq, f in enumerate(items):
            item = {**f, "seq": seq}
            if as_float:
                item["x"], item["y"] = float_xy[seq]
            sent.append(item)
        answers = upload(r, sent, name, stray)
        acks = [f["type"] for n, f in answers if n == "mission_ack"]
        now = r.node.missions.server.items
        event(f"upload of {len(sent)}: {'accepted' if acks and acks[-1] == 0 else 'refused'}")
        if acks and acks[-1] == 0:
            assert len(now) == len(sent)
            assert [(i.frame, i.command, i.seq) for i in now] == [
                (f["frame"], f["command"], f["seq"]) for f in sent
            ]
        else:
            # Refused: the old mission stays, unless another station cleared it meanwhile
            # (a MISSION_CLEAR_ALL among the strays, accepted once no transfer is running).
            cleared = any(h.name == "MISSION_CLEAR_ALL" for h in stray)
            assert now == old or (cleared and now == []), (acks, now)


def _waypoint(seq: int) -> dict[str, Any]:
    return {
        "seq": seq,
        "frame": int(MavFrame.GLOBAL_RELATIVE_ALT_INT),
        "command": 16,
        "current": 0,
        "autocontinue": 1,
        "param1": 0.0,
        "param2": 0.0,
        "param3": 0.0,
        "param4": math.nan,
        "x": round(HOME[0] * 1e7) + 100 * seq,
        "y": round(HOME[1] * 1e7),
        "z": -1.0,
    }


def upload(
    r: Rig, items: list[dict[str, Any]], name: str, stray: Sequence[Hostile] = ()
) -> list[tuple[str, dict[str, Any]]]:
    """MISSION_COUNT, then every item the node asks for; what the node answered."""
    to = {"target_system": AP[0], "target_component": AP[1], "mission_type": 0}
    answers = []
    (count,) = wire("MISSION_COUNT", {**to, "count": len(items)}, *GCS)
    answers += r.gcs_message(count)
    for seq, item in enumerate(items):
        if seq < len(stray):
            for msg in stray[seq].at(r.t_s):
                if msg.src_system != GCS[0]:
                    gcs_step(r, msg)
        requests = [f for n, f in answers if n == "mission_request_int"]
        if not requests or requests[-1]["seq"] != seq:
            break
        answers += r.gcs_message(wire(name, {**to, **item}, *GCS)[0])
    return answers


def test_a_mission_item_that_mission_item_int_cannot_carry_is_refused() -> None:
    """Given a node, when MISSION_ITEM (float x, y) uploads a DO_CHANGE_SPEED with
    x = 3e38, then it is refused: stored, it could never be sent back as MISSION_ITEM_INT
    (int32 x), and a download would fail to encode."""
    with rig() as r:
        item = {
            **_waypoint(0),
            "frame": int(MavFrame.MISSION),
            "command": 178,
            "param2": 0.5,
            "x": 3e38,
            "y": 0.0,
        }
        answers = upload(r, [item], "MISSION_ITEM")
        assert [f["type"] for n, f in answers if n == "mission_ack"] != [0]
        assert r.node.missions.server.items == []
        local = {**_waypoint(0), "frame": int(MavFrame.LOCAL_NED), "x": 1e30, "y": 0.0}
        answers = upload(r, [local], "MISSION_ITEM")
        assert [f["type"] for n, f in answers if n == "mission_ack"] != [0]


# ==================================================================== the SITL
SITL_CONFIG = load_sitl(config_dir() / "sitl.toml")
SITL_PWM = SITL_CONFIG.vehicle.pwm
SITL_CHANNELS = [t.channel for t in SITL_CONFIG.vehicle.thrusters]


class FeedEndpoint(MavlinkEndpoint):
    """A real endpoint whose receive returns what the test fed it; sends are kept."""

    def __init__(self, port: int) -> None:
        super().__init__(f"udpout:127.0.0.1:{port}", system_id=BOARD, component_id=1)
        self.inbox: list[Incoming] = []
        self.sent: list[tuple[str, dict[str, Any]]] = []

    def receive(self) -> list[Incoming]:
        got, self.inbox = self.inbox, []
        return got

    def send(self, name: str, **fields: Any) -> None:
        self.sent.append((name, fields))
        super().send(name, **fields)


SITL_MESSAGES: dict[str, dict[str, Any]] = {
    "RC_CHANNELS_OVERRIDE": {
        "target_system": targets(BOARD),
        **{
            f"chan{ch}_raw": st.one_of(st.integers(700, 2300), hostile_ints("uint16_t"))
            for ch in range(1, 19)
        },
    },
    "TIMESYNC": {},
    "COMMAND_LONG": {
        "target_system": targets(BOARD),
        "command": st.one_of(st.sampled_from((511, 512)), hostile_ints("uint16_t")),
        "param1": st.one_of(
            st.sampled_from((0.0, 1.0, 24.0, 26.0, 30.0, 36.0, 108.0)), hostile_floats()
        ),
        "param2": st.one_of(st.sampled_from((-1.0, 0.0, 1.0, 1e5)), hostile_floats()),
    },
    "HEARTBEAT": {},
    "PARAM_SET": {},
    "SET_MODE": {},
}


def sitl_messages() -> st.SearchStrategy[Hostile]:
    return st.sampled_from(sorted(SITL_MESSAGES)).flatmap(
        lambda name: st.builds(
            Hostile,
            st.just(name),
            hostile_fields(name, **SITL_MESSAGES[name]),
            st.sampled_from((255, 255, 1, 0)),
            hostile_ints("uint8_t"),
        )
    )


def _expected_pulse(f: dict[str, Any], ch: int, was: int) -> int:
    """What RC_CHANNELS_OVERRIDE ``f`` leaves on channel ``ch`` (MAVLink's rules)."""
    raw = int(f[f"chan{ch}_raw"])
    ignore = raw == 65535 if ch <= 8 else raw in (0, 65535)
    release = raw == 0 if ch <= 8 else raw == 65534
    plausible = SITL_CONFIG.override
    if ignore:
        return was
    if release:
        return SITL_PWM.neutral_us
    if plausible.plausible_min_us <= raw <= plausible.plausible_max_us:
        return min(max(raw, SITL_PWM.min_us), SITL_PWM.max_us)
    return was


@fuzz(60)
@given(plan=st.lists(sitl_messages(), min_size=1, max_size=20))
def test_hostile_messages_to_the_sitl_apply_only_valid_overrides_for_it(
    plan: list[Hostile],
) -> None:
    """Given a SITL with its jets overridden, when hostile messages arrive, then only an
    override addressed to it changes a pulse, as MAVLink's rules say, every pulse stays
    in the PWM range, the plant stays finite and every answer can be encoded."""
    with sink_port() as port:
        link = FeedEndpoint(port)
        try:
            server = SitlServer(SITL_CONFIG, load_profile("pool"), link, speedup=1e9)
            step_s = 1.0 / server.rate_hz
            link.inbox += wire("RC_CHANNELS_OVERRIDE", _override(1600), 255, 190)
            server.run(lambda: False, duration_s=step_s * 2)
            for hostile in plan:
                before = server.overrides.pulses_us(SITL_CHANNELS)
                msgs = hostile.at(server.t_s)
                link.inbox += msgs
                server.run(lambda: False, duration_s=server.t_s + step_s)
                after = server.overrides.pulses_us(SITL_CHANNELS)
                (msg,) = msgs
                if msg.type == "RC_CHANNELS_OVERRIDE" and msg.fields["target_system"] in (0, 1):
                    want = [
                        _expected_pulse(msg.fields, ch, was)
                        for ch, was in zip(SITL_CHANNELS, before, strict=True)
                    ]
                    assert after == want, (msg.fields, before, after)
                    event("override for us" + (" changed a pulse" if after != before else ""))
                else:
                    assert after == before, (msg.type, msg.fields)
                assert all(SITL_PWM.min_us <= p <= SITL_PWM.max_us for p in after), after
                state = server.plant.state
                values = [v for v in dataclasses.astuple(state) if not isinstance(v, tuple)]
                values += list(state.thrust_n)
                assert all(math.isfinite(v) for v in values), state
            for interval in server.intervals.values():
                assert isinstance(interval, int) and interval >= 0
            servo = [f for n, f in link.sent if n == "servo_output_raw"]
            for f in servo:
                for ch in SITL_CHANNELS:
                    assert SITL_PWM.min_us <= f[f"servo{ch}_raw"] <= SITL_PWM.max_us
        finally:
            link.close()


def test_a_forged_or_stale_echo_does_not_hide_the_lockstep_echo() -> None:
    """Given a SITL in lockstep, when the peer's echo of this frame's TIMESYNC arrives
    followed, in the same read, by a TIMESYNC "echo" of a time not reached yet and one
    of an older frame, then the frame ends on the real echo: the SITL neither waits
    lockstep.wait_s nor free-runs."""
    with sink_port() as port:
        link = FeedEndpoint(port)
        try:
            server = SitlServer(
                SITL_CONFIG, load_profile("pool"), link, lockstep=True, lockstep_wait_s=0.5
            )
            frame_ns = server.frame_steps * 1_000_000_000 // int(server.rate_hz)
            for ts1 in (frame_ns, frame_ns + 10**12, frame_ns - 10**6):
                link.inbox += wire("TIMESYNC", {"tc1": 1, "ts1": ts1}, 255, 190)
            start = time.perf_counter()
            server.run(lambda: False, duration_s=frame_ns * 1e-9)
            took_s = time.perf_counter() - start
            texts = [bytes(f["text"]) for n, f in link.sent if n == "statustext"]
            assert not [t for t in texts if b"free-running" in t], texts
            assert took_s < 0.4, f"the frame took {took_s:.2f} s: the echo was missed"
        finally:
            link.close()


def _override(pulse: int) -> dict[str, Any]:
    f: dict[str, Any] = {"target_system": BOARD, "target_component": 0}
    f.update({f"chan{ch}_raw": IGNORE[ch] for ch in range(1, 19)})
    f.update({f"chan{ch}_raw": pulse for ch in SITL_CHANNELS})
    return f


def test_decoding_gives_what_the_wire_carries() -> None:
    """The harness itself: a float field arrives as float32, NaN as NaN, a char array
    cut at 16 bytes, and a frame broken in its CRC is not decoded at all."""
    f = {
        "target_system": 1,
        "target_component": 1,
        "param_id": b"MPC_Q_X",
        "param_value": 0.1,
        "param_type": 9,
    }
    (msg,) = wire("PARAM_SET", f)
    assert msg.fields["param_value"] == as_float32(0.1) != 0.1
    assert math.isnan(wire("PARAM_SET", {**f, "param_value": math.nan})[0].fields["param_value"])
    assert wire("PARAM_SET", {**f, "param_id": b"A" * 16})[0].fields["param_id"] == "A" * 16
    frame = bytearray(pack("PARAM_SET", f))
    frame[-1] ^= 0xFF
    assert decode(bytes(frame)) == []
