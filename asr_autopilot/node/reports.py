"""The telemetry of the control steps: what the ground station is sent, and the Rerun log.

:class:`Reports` sends a step's telemetry once its override has gone out: the mission's
events, every stream due at the step's vehicle time (:class:`~.streams.Streams`) built
from the estimate the step used, and the step into the recording. It chooses what the
messages say of the vehicle's health: the MAV_STATE of the heartbeat, and SYS_STATUS's
sensor bits, which QGroundControl shows as the vehicle's health; VFR_HUD's throttle
(:class:`JetEffort`), BATTERY_STATUS's charge state and EXTENDED_SYS_STATE's landed state.
The MAVLink encoding itself is :mod:`asr_autopilot.io.telemetry`'s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from asr_autopilot.control.chain import Command, ControlChain
from asr_autopilot.estimation import EkfIndex, NavState
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.estimation.samples import BatterySample
from asr_autopilot.guidance.targets import Target
from asr_autopilot.io import telemetry
from asr_autopilot.io.links import Link
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import MavBatteryChargeState, MavState, SysStatusSensor
from asr_autopilot.node import standard_modes
from asr_autopilot.node.missions import Missions
from asr_autopilot.node.streams import Streams
from asr_autopilot.safety.supervisor import Decision, Supervisor
from asr_autopilot.settings.params import ParamStore
from asr_autopilot.vehicle.config import VehicleConfig

if TYPE_CHECKING:  # only the telemetry layer imports rerun, and only when recording
    from asr_autopilot.io.recording import Recording


class Outputs(Protocol):
    """What the reports need of the running node besides its parts."""

    @property
    def command(self) -> Command:
        """The thruster command of the last step (or the neutral one)."""

    @property
    def decision(self) -> Decision | None:
        """The supervisor's decision of the last step; None before the first."""

    @property
    def target(self) -> Target | None:
        """What the last step steered to; None when nothing is flown."""

    @property
    def battery(self) -> BatterySample | None:
        """The board's last battery report; None before one."""

    def vehicle_alive(self, now_s: float | None = None) -> bool:
        """Something arrived from the vehicle within the link timeout."""


class JetEffort:
    """VFR_HUD's throttle: how hard the commanded jets are driven, % of their range.

    throttle = 100 / n * sum_i |T_i| / T_i,max over the n jets, where T_i is the thrust
    jet i's commanded pulse gives by the vehicle file's PWM map (the deadband and the
    thrust curve count as the jet feels them) and T_i,max the jet's limit that way
    (``max_forward_n`` or ``max_reverse_n``): 0 with every jet at neutral, 100 with every
    jet at full thrust either way, 50 with all four at half thrust or two of four at full
    (a turn on the spot works the jets as hard as a half-speed run).
    """

    def __init__(self, vehicle: VehicleConfig) -> None:
        pwm = vehicle.pwm
        self._jets = tuple(
            (
                pwm.for_jet(j.max_forward_n, j.max_reverse_n, j.reversed),
                j.max_forward_n,
                j.max_reverse_n,
            )
            for j in vehicle.thrusters
        )

    def percent(self, pulses_us: Sequence[int]) -> float:
        """The effort of ``pulses_us`` (one per jet, in vehicle-file order), %."""
        total = 0.0
        for (jet, forward_n, reverse_n), pulse in zip(self._jets, pulses_us, strict=True):
            thrust = jet.thrust_n(pulse)
            limit = forward_n if thrust > 0.0 else reverse_n
            if thrust != 0.0 and limit > 0.0:
                total += min(1.0, abs(thrust) / limit)
        return 100.0 * total / len(self._jets) if self._jets else 0.0


class Reports:
    """A step's telemetry sent; telemetry message ``name`` at ``t_s`` built."""

    def __init__(
        self,
        outputs: Outputs,
        nav: Navigator,
        chain: ControlChain,
        supervisor: Supervisor,
        params: ParamStore,
        streams: Streams,
        missions: Missions,
        links: Sequence[Link],
        load_permille: Callable[[], int],
        send: Callable[[Message], None],
        recording: Recording | None = None,
    ) -> None:
        self.outputs = outputs
        self.nav = nav
        self.chain = chain
        self.supervisor = supervisor
        self.params = params
        self.streams = streams
        self.missions = missions
        self.links = links
        """Whose malformed frames SYS_STATUS counts (errors_comm)."""
        self.load_permille = load_permille
        """The process's CPU load, permille (see :class:`~.cpu_load.CpuLoad`)."""
        self.send = send
        """To the ground station."""
        self.recording = recording
        self.effort = JetEffort(chain.vehicle)
        self._builders: dict[str, Callable[[float, NavState], Message | None]] = {
            "attitude": self._attitude,
            "global_position_int": self._global_position,
            "local_position_ned": self._local_position,
            "nav_controller_output": self._nav_controller,
            "sys_status": self._sys_status,
            "home_position": self._home_position,
            "servo_output_raw": self._servo_output,
            "vfr_hud": self._vfr_hud,
            "battery_status": self._battery_status,
            "extended_sys_state": self._extended_sys_state,
        }

    def step(self, t_s: float, nav: NavState) -> None:
        """The telemetry of the step at ``t_s``, which steered on the estimate ``nav``."""
        for event in self.missions.telemetry(t_s):
            self.send(event)
        for name in self.streams.due(t_s):
            message = self.build(name, t_s, nav)
            if message is not None:
                self.send(message)
        if self.recording is not None:
            self._record(self.recording, t_s, nav)

    def build(self, name: str, t_s: float, nav: NavState) -> Message | None:
        """Telemetry message ``name`` at ``t_s`` (None: unknown, or not available yet, as
        a position before the home is set)."""
        builder = self._builders.get(name)
        return None if builder is None else builder(t_s, nav)

    def heartbeats(self) -> list[Message]:
        """What goes out at the heartbeat rate: HEARTBEAT, CURRENT_MODE (the mode flown,
        and the one asked for if a failsafe overrode it) and AVAILABLE_MODES_MONITOR."""
        s = self.supervisor
        return [
            self.heartbeat(),
            standard_modes.current_mode(s.mode, s.mode_before_failsafe),
            standard_modes.available_modes_monitor(),
        ]

    def heartbeat(self) -> Message:
        """The vehicle's HEARTBEAT: BOOT until the first step, CRITICAL while a failsafe
        is active, else ACTIVE armed and STANDBY disarmed."""
        base, custom = self.supervisor.heartbeat_modes()
        decision = self.outputs.decision
        if decision is None:
            state = MavState.BOOT
        elif decision.active:
            state = MavState.CRITICAL
        elif decision.armed:
            state = MavState.ACTIVE
        else:
            state = MavState.STANDBY
        return telemetry.heartbeat(base, custom, state)

    def _record(self, recording: Recording, t_s: float, nav: NavState) -> None:
        """The step at ``t_s`` into the Rerun recording (its override has gone out)."""
        north, east = int(EkfIndex.NORTH), int(EkfIndex.EAST)
        cov = self.nav.ekf.covariance[np.ix_([north, east], [north, east])]
        o = self.outputs
        recording.step(t_s, nav, cov, o.command, o.target, o.decision, self.nav.home)
        recording.innovations(self.nav.innovations)
        if self.missions.commands:
            recording.mission(self.missions.server.version, self.missions.commands, self.nav.home)

    def _attitude(self, t_s: float, nav: NavState) -> Message:
        return telemetry.attitude(t_s, nav, self.nav.last_attitude)

    @property
    def home_alt_m(self) -> float:
        """Altitude (AMSL) of the water surface at home, m (``[home] alt_m``)."""
        return float(self.nav.home_settings.alt_m)

    def _global_position(self, t_s: float, nav: NavState) -> Message | None:
        home = self.nav.home
        if home is None:
            return None
        depth, rate = self.nav.depth_m, self.nav.depth.depth_rate_m_s
        return telemetry.global_position_int(t_s, nav, home, self.home_alt_m, depth, rate)

    def _vfr_hud(self, _t_s: float, nav: NavState) -> Message:
        throttle = self.effort.percent(self.outputs.command.pulses_us)
        depth, rate = self.nav.depth_m, self.nav.depth.depth_rate_m_s
        return telemetry.vfr_hud(nav, throttle, self.home_alt_m, depth, rate)

    def _battery_status(self, _t_s: float, _nav: NavState) -> Message | None:
        """BATTERY_STATUS once the board has reported its battery; charge state CRITICAL
        while the battery failsafe is active (its action, surfacing, is the abort the
        state asks for), else OK; UNDEFINED before the first step."""
        battery = self.outputs.battery
        if battery is None:
            return None
        decision = self.outputs.decision
        if decision is None:
            state = MavBatteryChargeState.UNDEFINED
        elif "battery" in decision.active:
            state = MavBatteryChargeState.CRITICAL
        else:
            state = MavBatteryChargeState.OK
        return telemetry.battery_status(battery, state)

    def _extended_sys_state(self, _t_s: float, _nav: NavState) -> Message:
        decision = self.outputs.decision
        return telemetry.extended_sys_state(None if decision is None else decision.armed)

    def _local_position(self, t_s: float, nav: NavState) -> Message:
        depth, rate = self.nav.depth_m, self.nav.depth.depth_rate_m_s
        return telemetry.local_position_ned(t_s, nav, depth, rate)

    def _nav_controller(self, _t_s: float, nav: NavState) -> Message:
        return telemetry.nav_controller_output(self.outputs.target, nav)

    def _home_position(self, _t_s: float, _nav: NavState) -> Message | None:
        home = self.nav.home
        return None if home is None else telemetry.home_position(home, self.home_alt_m)

    def _servo_output(self, t_s: float, _nav: NavState) -> Message:
        pulses = self.outputs.command.pulses_us
        return telemetry.servo_output_raw(t_s, self.chain.channels, pulses)

    def _sys_status(self, t_s: float, nav: NavState) -> Message:
        """SYS_STATUS: a sensor is healthy while its part of the estimate is (the gyro and
        compass while samples are fresh, the GPS once the home is set and the EKF has
        converged), the motor outputs while the board is heard, the battery while its
        failsafe is not active, the pre-arm check while no failsafe is."""
        load = self.load_permille()
        decision = self.outputs.decision
        timeout_s = self.params.settings("failsafe").sensor_timeout_s
        fresh = t_s - self.nav.last_sensor_t_s <= timeout_s
        bits = {
            SysStatusSensor.SENSOR_3D_GYRO: fresh,
            SysStatusSensor.SENSOR_3D_MAG: fresh,
            SysStatusSensor.AHRS: nav.converged,
            SysStatusSensor.SENSOR_GPS: self.nav.home is not None and nav.converged,
            SysStatusSensor.SENSOR_ABSOLUTE_PRESSURE: self.nav.depth.stats.accepted > 0,
            SysStatusSensor.SENSOR_MOTOR_OUTPUTS: self.outputs.vehicle_alive(),
            SysStatusSensor.SENSOR_BATTERY: decision is None or "battery" not in decision.active,
            SysStatusSensor.PREARM_CHECK: decision is not None and not decision.active,
        }
        present = sum(bits)
        healthy = sum(bit for bit, ok in bits.items() if ok)
        bad_frames = sum(link.stats.bad_data for link in self.links)
        return telemetry.sys_status(self.outputs.battery, healthy, present, load, bad_frames)
