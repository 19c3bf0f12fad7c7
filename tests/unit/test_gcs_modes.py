"""Modes from any ground station: the standard modes microservice, PX4-encoded
DO_SET_MODE, pause and continue, "go here", return to launch (GcsProtocol with a real
supervisor and parameter store; the vehicle side is a recorder)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import pytest
from pymavlink.dialects.v20 import all as mavlink

from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import (
    MavCmd,
    MavFrame,
    MavResult,
    MessageId,
    ModeFlag,
    Px4AutoMode,
    Px4MainMode,
    StandardMode,
)
from asr_autopilot.node import standard_modes
from asr_autopilot.node.gcs import GcsProtocol
from asr_autopilot.node.streams import Streams
from asr_autopilot.safety.supervisor import CommandOutcome, Health, Mode, Supervisor
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.param_table import make_store

CONFIG = load_autopilot(config_dir() / "autopilot.toml")
MAV = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def _healthy() -> Health:
    return Health(
        t_s=10.0,
        ekf_converged=True,
        position_sigma_m=0.05,
        last_sensor_t_s=10.0,
        vehicle_link_alive=True,
        gcs_heartbeat_age_s=0.2,
        consecutive_solver_failures=0,
        distance_from_home_m=1.0,
        depth_m=0.0,
        battery_v=16.0,
        battery_cells=4,
    )


@dataclass
class Vehicle:
    """What GcsProtocol asks of the node, recorded."""

    health_now: Health = field(default_factory=_healthy)
    has_mission: bool = True
    repositions: list[tuple[float, float]] = field(default_factory=list)
    supervisor: Supervisor | None = None

    def health(self) -> Health:
        return self.health_now

    def mission_available(self) -> bool:
        return self.has_mission

    def set_mission_current(self, seq: int) -> bool:
        return True

    def begin_mission(self, first_item: int) -> bool:
        return True

    def reposition(self, lat_deg: float, lon_deg: float) -> CommandOutcome:
        self.repositions.append((lat_deg, lon_deg))
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            return CommandOutcome(MavResult.DENIED, "Go here refused: point is not a number")
        assert self.supervisor is not None
        return self.supervisor.set_mode(Mode.GUIDED, self.health_now, self.has_mission)

    def message(self, name: str) -> Message | None:
        return None


@pytest.fixture
def rig() -> tuple[GcsProtocol, Supervisor, Vehicle]:
    supervisor = Supervisor(CONFIG.failsafe)
    supervisor.update(_healthy())
    vehicle = Vehicle(supervisor=supervisor)
    protocol = GcsProtocol(
        supervisor,
        make_store(CONFIG, None),
        Streams(CONFIG.telemetry, 0.05),
        vehicle,
        system_id=1,
        component_id=1,
        uid=1,
    )
    return protocol, supervisor, vehicle


def _incoming(msg: Any) -> Incoming:
    msg.pack(MAV)  # as sent: the header and the encoded fields
    return Incoming(msg)


def _command(protocol: GcsProtocol, command: int, *params: float) -> list[Message]:
    p = [*params, *([0.0] * (7 - len(params)))]
    msg = mavlink.MAVLink_command_long_message(1, 1, command, 0, *p)
    return protocol.handle(_incoming(msg))


def _command_int(
    protocol: GcsProtocol, command: int, frame: int, x: int, y: int, **params: float
) -> list[Message]:
    p = [params.get(f"p{i}", 0.0) for i in range(1, 5)]
    msg = mavlink.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *p, x, y, 0.0)
    return protocol.handle(_incoming(msg))


def _ack(messages: list[Message]) -> int:
    acks = [fields for name, fields in messages if name == "command_ack"]
    assert len(acks) == 1, messages
    return int(acks[0]["result"])


def _of(messages: list[Message], name: str) -> list[dict[str, Any]]:
    return [fields for n, fields in messages if n == name]


def _px4(main: int, sub: int = 0) -> float:
    return float(main << 16 | sub << 24)


# ----------------------------------------------------------- the standard modes
def test_every_mode_is_listed_with_its_name_and_standard_id(rig: Any) -> None:
    protocol, _, _ = rig
    answer = _command(protocol, MavCmd.REQUEST_MESSAGE, MessageId.AVAILABLE_MODES, 0)
    assert _ack(answer) == MavResult.ACCEPTED
    modes = _of(answer, "available_modes")
    assert [m["mode_index"] for m in modes] == list(range(1, len(Mode) + 1))
    assert {m["number_modes"] for m in modes} == {len(Mode)}
    by_name = {m["mode_name"].decode(): m for m in modes}
    assert set(by_name) == {"Standby", "Manual", "Hold", "Mission", "Guided", "Return", "Track"}
    assert by_name["Hold"]["standard_mode"] == StandardMode.POSITION_HOLD
    assert by_name["Mission"]["standard_mode"] == StandardMode.MISSION
    assert by_name["Return"]["standard_mode"] == StandardMode.SAFE_RECOVERY
    assert by_name["Manual"]["standard_mode"] == StandardMode.NON_STANDARD
    # our custom numbers are kept: each one selects its mode
    assert {m["custom_mode"] for m in modes} == {int(mode.custom_mode) for mode in Mode}
    for name, fields in answer:  # each packs as pymavlink's message
        if name == "available_modes":
            mavlink.MAVLink_available_modes_message(**fields).pack(MAV)


def test_one_mode_by_index_and_a_bad_index(rig: Any) -> None:
    protocol, _, _ = rig
    one = _command(protocol, MavCmd.REQUEST_MESSAGE, MessageId.AVAILABLE_MODES, 3)
    assert [m["mode_index"] for m in _of(one, "available_modes")] == [3]
    bad = _command(protocol, MavCmd.REQUEST_MESSAGE, MessageId.AVAILABLE_MODES, 99)
    assert _ack(bad) == MavResult.DENIED and _of(bad, "available_modes") == []


def test_a_standard_mode_is_selected_and_reported(rig: Any) -> None:
    protocol, supervisor, _ = rig
    answer = _command(protocol, MavCmd.DO_SET_STANDARD_MODE, StandardMode.POSITION_HOLD)
    assert _ack(answer) == MavResult.ACCEPTED
    assert supervisor.mode is Mode.HOLD
    (current,) = _of(answer, "current_mode")
    assert current["standard_mode"] == StandardMode.POSITION_HOLD
    assert current["custom_mode"] == Mode.HOLD.custom_mode
    asked = _command(protocol, MavCmd.REQUEST_MESSAGE, MessageId.CURRENT_MODE)
    assert _of(asked, "current_mode") == [current]


@pytest.mark.parametrize("standard", [2.0, 3.0, 99.0, math.nan, 1.5])
def test_a_standard_mode_we_do_not_fly_is_failed_and_nothing_changes(
    rig: Any, standard: float
) -> None:
    # ORBIT, CRUISE, none at all: the spec's MAV_RESULT_FAILED
    protocol, supervisor, _ = rig
    answer = _command(protocol, MavCmd.DO_SET_STANDARD_MODE, standard)
    assert _ack(answer) == MavResult.FAILED
    assert supervisor.mode is Mode.STANDBY
    assert any(name == "statustext" for name, _ in answer)


# ------------------------------------------------ what libraries made for PX4 send
@pytest.mark.parametrize(
    ("custom", "mode"),
    [
        (_px4(Px4MainMode.AUTO, Px4AutoMode.MISSION), Mode.MISSION),
        (_px4(Px4MainMode.AUTO, Px4AutoMode.LOITER), Mode.HOLD),
        (_px4(Px4MainMode.AUTO, Px4AutoMode.RTL), Mode.RTL),
        (_px4(Px4MainMode.POSCTL), Mode.MANUAL),
        (_px4(Px4MainMode.ALTCTL), Mode.MANUAL),
        (_px4(Px4MainMode.MANUAL), Mode.MANUAL),
        (_px4(Px4MainMode.STABILIZED), Mode.MANUAL),
    ],
)
def test_px4_encoded_modes_select_ours(rig: Any, custom: float, mode: Mode) -> None:
    protocol, supervisor, _ = rig
    answer = _command(protocol, MavCmd.DO_SET_MODE, ModeFlag.CUSTOM_MODE_ENABLED, custom)
    assert _ack(answer) == MavResult.ACCEPTED
    assert supervisor.mode is mode


@pytest.mark.parametrize(
    "custom",
    [
        _px4(Px4MainMode.OFFBOARD),
        _px4(Px4MainMode.ACRO),
        _px4(Px4MainMode.AUTO, Px4AutoMode.TAKEOFF),
    ],
)
def test_px4_modes_we_do_not_fly_are_failed(rig: Any, custom: float) -> None:
    protocol, supervisor, _ = rig
    answer = _command(protocol, MavCmd.DO_SET_MODE, ModeFlag.CUSTOM_MODE_ENABLED, custom)
    assert _ack(answer) == MavResult.FAILED
    assert supervisor.mode is Mode.STANDBY


def test_our_own_custom_numbers_still_work_and_an_unknown_one_is_denied(rig: Any) -> None:
    protocol, supervisor, _ = rig
    for mode in (Mode.HOLD, Mode.MANUAL, Mode.GUIDED, Mode.RTL, Mode.STANDBY):
        flags = ModeFlag.CUSTOM_MODE_ENABLED
        answer = _command(protocol, MavCmd.DO_SET_MODE, flags, mode.custom_mode)
        assert _ack(answer) == MavResult.ACCEPTED and supervisor.mode is mode
    unknown = _command(protocol, MavCmd.DO_SET_MODE, ModeFlag.CUSTOM_MODE_ENABLED, 77)
    assert _ack(unknown) == MavResult.DENIED and supervisor.mode is Mode.STANDBY


# ------------------------------------------------------------- pause and continue
def test_a_mission_paused_holds_and_continues_where_it_was(rig: Any) -> None:
    protocol, supervisor, _ = rig
    assert supervisor.set_mode(Mode.MISSION, _healthy(), True).result is MavResult.ACCEPTED
    assert _ack(_command(protocol, MavCmd.DO_PAUSE_CONTINUE, 0)) == MavResult.ACCEPTED
    paused: Mode = supervisor.mode
    assert paused is Mode.HOLD
    assert _ack(_command(protocol, MavCmd.DO_PAUSE_CONTINUE, 1)) == MavResult.ACCEPTED
    resumed: Mode = supervisor.mode
    assert resumed is Mode.MISSION
    # nothing left to continue
    assert _ack(_command(protocol, MavCmd.DO_PAUSE_CONTINUE, 1)) == MavResult.DENIED


def test_pause_needs_something_moving_and_a_param1_of_0_or_1(rig: Any) -> None:
    protocol, supervisor, _ = rig
    assert _ack(_command(protocol, MavCmd.DO_PAUSE_CONTINUE, 0)) == MavResult.DENIED  # STANDBY
    supervisor.set_mode(Mode.MISSION, _healthy(), True)
    assert _ack(_command(protocol, MavCmd.DO_PAUSE_CONTINUE, 2)) == MavResult.DENIED
    assert supervisor.mode is Mode.MISSION


# --------------------------------------------------------- go here, return home
def test_go_here_takes_a_global_point_in_deg_e7(rig: Any) -> None:
    protocol, supervisor, vehicle = rig
    answer = _command_int(
        protocol,
        MavCmd.DO_REPOSITION,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
        399600123,
        1163000456,
        p1=-1.0,
        p2=1.0,  # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    )
    assert _ack(answer) == MavResult.ACCEPTED
    assert vehicle.repositions == [pytest.approx((39.9600123, 116.3000456), abs=1e-9)]
    assert supervisor.mode is Mode.GUIDED


@pytest.mark.parametrize("frame", [MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.GLOBAL_TERRAIN_ALT_INT])
def test_go_here_in_a_terrain_altitude_frame_is_a_global_point_too(rig: Any, frame: int) -> None:
    """MAVLink's terrain frames are global (x, y degE7, mission.wire); the node once took
    only GLOBAL, GLOBAL_INT and the RELATIVE_ALT ones and denied these "want a global frame"."""
    protocol, supervisor, vehicle = rig
    answer = _command_int(protocol, MavCmd.DO_REPOSITION, frame, 399600123, 1163000456, p2=1.0)
    assert _ack(answer) == MavResult.ACCEPTED
    assert vehicle.repositions == [pytest.approx((39.9600123, 116.3000456), abs=1e-9)]
    assert supervisor.mode is Mode.GUIDED


@pytest.mark.parametrize(
    ("frame", "flags", "why"),
    [
        (MavFrame.LOCAL_NED, 1.0, "global frame"),
        (MavFrame.LOCAL_ENU, 1.0, "global frame"),
        (MavFrame.MISSION, 1.0, "global frame"),
        (13, 1.0, "global frame"),  # reserved: no frame MAVLink defines
        (MavFrame.GLOBAL_INT, 0.0, "not in GUIDED"),
    ],
)
def test_go_here_in_a_local_frame_or_without_the_mode_flag_is_denied(
    rig: Any, frame: int, flags: float, why: str
) -> None:
    protocol, supervisor, vehicle = rig
    answer = _command_int(protocol, MavCmd.DO_REPOSITION, frame, 0, 0, p2=flags)
    assert _ack(answer) == MavResult.DENIED
    assert vehicle.repositions == [] and supervisor.mode is Mode.STANDBY
    assert any(why in str(f.get("text")) for _, f in answer)


def test_go_here_to_nan_is_denied_and_nothing_moves(rig: Any) -> None:
    protocol, supervisor, _ = rig
    answer = _command(protocol, MavCmd.DO_REPOSITION, -1.0, 1.0, 0.0, 0.0, math.nan, math.nan)
    assert _ack(answer) == MavResult.DENIED
    assert supervisor.mode is Mode.STANDBY


def test_return_to_launch_selects_rtl(rig: Any) -> None:
    protocol, supervisor, _ = rig
    assert _ack(_command(protocol, MavCmd.NAV_RETURN_TO_LAUNCH)) == MavResult.ACCEPTED
    assert supervisor.mode is Mode.RTL
    assert standard_modes.standard_mode(supervisor.mode) is StandardMode.SAFE_RECOVERY
