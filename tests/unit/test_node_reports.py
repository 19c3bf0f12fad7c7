"""The node's telemetry: the CPU load of SYS_STATUS, the heartbeat's state, SYS_STATUS's
health bits, and the streams a step sends."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from asr_autopilot.control.chain import Command, ControlChain
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.estimation.samples import BatterySample
from asr_autopilot.guidance.targets import Target
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import MavState, SysStatusSensor
from asr_autopilot.node.cpu_load import LOAD_WINDOW_S, CpuLoad
from asr_autopilot.node.missions import Missions
from asr_autopilot.node.reports import Reports
from asr_autopilot.node.streams import Streams
from asr_autopilot.safety.supervisor import Decision, FailsafeAction, Mode, Supervisor
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.param_table import make_store

CONFIG = load_autopilot(config_dir() / "autopilot.toml")


# ------------------------------------------------------------------------ CPU load
def test_the_load_is_cpu_time_over_wall_time_in_permille() -> None:
    # given a process measured from cpu 10 s, wall 100 s
    load = CpuLoad(cpu_s=10.0, wall_s=100.0)
    # when 0.3 s of CPU went into 1 s of wall time, then the load is 300 permille
    assert load.update(cpu_s=10.3, wall_s=101.0) == 300
    assert load.permille == 300


def test_the_load_is_refreshed_at_most_every_half_second() -> None:
    # given a load measured once, 250 permille
    load = CpuLoad(cpu_s=0.0, wall_s=0.0)
    assert load.update(cpu_s=0.25, wall_s=1.0) == 250
    # when asked again within LOAD_WINDOW_S, at a busier moment, then it says the same:
    # a few milliseconds say only whether a step fell in them
    assert load.update(cpu_s=0.25 + 0.4, wall_s=1.0 + LOAD_WINDOW_S) == 250
    # when more than the window has passed, then it is measured over all of it
    assert load.update(cpu_s=0.25 + 0.6, wall_s=1.0 + 2 * LOAD_WINDOW_S) == 600


def test_the_load_is_zero_until_a_window_has_passed() -> None:
    # given a process just started, then its load is 0 until LOAD_WINDOW_S has passed
    load = CpuLoad(cpu_s=5.0, wall_s=50.0)
    assert load.permille == 0
    assert load.update(cpu_s=5.4, wall_s=50.0 + LOAD_WINDOW_S) == 0
    assert load.update(cpu_s=5.4, wall_s=50.0 + LOAD_WINDOW_S + 0.3) == 500


# --------------------------------------------------------------------- the reports
@dataclass
class Outputs:
    """The node's last step, as the reports see it."""

    command: Command
    decision: Decision | None = None
    target: Target | None = None
    battery: BatterySample | None = None
    alive: bool = True

    def vehicle_alive(self, now_s: float | None = None) -> bool:
        return self.alive


@dataclass
class Rig:
    outputs: Outputs
    nav: Navigator
    reports: Reports
    sent: list[Message] = field(default_factory=list)


@pytest.fixture
def rig() -> Rig:
    params = make_store(CONFIG, None)
    c = CONFIG.controller
    nav = Navigator(
        c.vehicle.model, params.settings("ekf"), CONFIG.depth, CONFIG.vehicle_io, CONFIG.home
    )
    chain = ControlChain(
        c.vehicle,
        params.settings("mpc"),
        params.settings("adaptive"),
        params.settings("ekf").sway_model(),
    )
    links = CONFIG.links
    missions = Missions(
        None, CONFIG.mission, links.gcs_system_id, links.gcs_component_id, c.mpc.dt_s
    )
    outputs = Outputs(command=chain.neutral())
    sent: list[Message] = []
    reports = Reports(
        outputs,
        nav,
        chain,
        Supervisor(params.settings("failsafe")),
        params,
        Streams(CONFIG.telemetry, c.mpc.dt_s),
        missions,
        links=(),
        load_permille=lambda: 123,
        send=sent.append,
    )
    return Rig(outputs, nav, reports, sent)


def decision(armed: bool, active: tuple[str, ...] = ()) -> Decision:
    action = FailsafeAction.HOLD if active else FailsafeAction.NONE
    return Decision(Mode.HOLD, armed, True, action, active, ())


def test_the_heartbeat_says_boot_then_the_vehicles_state(rig: Rig) -> None:
    def state() -> int:
        return int(rig.reports.heartbeat()[1]["system_status"])

    # given no step yet, then BOOT
    assert state() == MavState.BOOT
    # given a step disarmed, armed, and with a failsafe active
    rig.outputs.decision = decision(armed=False)
    assert state() == MavState.STANDBY
    rig.outputs.decision = decision(armed=True)
    assert state() == MavState.ACTIVE
    rig.outputs.decision = decision(armed=True, active=("depth",))
    assert state() == MavState.CRITICAL


def test_sys_status_says_what_is_healthy(rig: Rig) -> None:
    def bits() -> tuple[int, int, int]:
        message = rig.reports.build("sys_status", 0.0, rig.nav.nav_state())
        assert message is not None
        f = message[1]
        return (
            f["onboard_control_sensors_present"],
            f["onboard_control_sensors_health"],
            f["load"],
        )

    # given a node that has estimated nothing yet and taken no step, the board heard
    present, healthy, load = bits()
    # then every sensor is reported, the load comes from the CPU load, and of the
    # healthy ones only the motor outputs (the board is heard) and the battery (no
    # failsafe active) are; the pre-arm check has not passed before a step
    assert present == sum(SysStatusSensor) - SysStatusSensor.SENSOR_3D_ACCEL
    assert healthy & SysStatusSensor.SENSOR_MOTOR_OUTPUTS
    assert healthy & SysStatusSensor.SENSOR_BATTERY
    assert not healthy & (SysStatusSensor.PREARM_CHECK | SysStatusSensor.SENSOR_GPS)
    assert load == 123
    # when the board goes silent and the battery failsafe is active
    rig.outputs.alive = False
    rig.outputs.decision = decision(armed=True, active=("battery",))
    _, healthy, _ = bits()
    # then the motor outputs, the battery and the pre-arm check are unhealthy
    bad = (
        SysStatusSensor.SENSOR_MOTOR_OUTPUTS
        | SysStatusSensor.SENSOR_BATTERY
        | SysStatusSensor.PREARM_CHECK
    )
    assert not healthy & bad
    # when the failsafe has cleared, then the pre-arm check passes
    rig.outputs.decision = decision(armed=True)
    _, healthy, _ = bits()
    assert healthy & SysStatusSensor.PREARM_CHECK and healthy & SysStatusSensor.SENSOR_BATTERY


def test_a_position_is_not_reported_before_the_home_is_set(rig: Rig) -> None:
    # given no fix yet, then GLOBAL_POSITION_INT and HOME_POSITION are not available,
    # while the local position and unknown names are (the latter as None)
    nav = rig.nav.nav_state()
    assert rig.reports.build("global_position_int", 0.0, nav) is None
    assert rig.reports.build("home_position", 0.0, nav) is None
    assert rig.reports.build("local_position_ned", 0.0, nav) is not None
    assert rig.reports.build("no_such_message", 0.0, nav) is None


def test_a_step_sends_the_streams_due_at_its_vehicle_time(rig: Rig) -> None:
    # given a first step at vehicle time 0, then every stream available is sent once,
    # the servo outputs with the step's command
    rig.reports.step(0.0, rig.nav.nav_state())
    names = [name for name, _ in rig.sent]
    assert "attitude" in names and "sys_status" in names and "servo_output_raw" in names
    assert "global_position_int" not in names  # no home yet
    assert len(names) == len(set(names))
    servo = next(f for name, f in rig.sent if name == "servo_output_raw")
    assert servo["servo1_raw"] == rig.outputs.command.pulses_us[0]
