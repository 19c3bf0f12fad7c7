"""The vehicle side of the node: what the board sends in, and what the node sends it.

:class:`VehicleSide` takes the board's messages in their order: each message's stamp
goes to the :class:`~.clock.VehicleClock` first, and the control step it makes due
runs (through the node's ``control`` and ``report``) before the message's own sample
reaches the estimator, since that sample belongs after the step. A TIMESYNC request
(the SITL's lockstep) runs the step due at its stamp, and only then is echoed, so the
override and the echo leave in one datagram and the SITL applies the command from
that instant on. Out go the overrides on the thruster channels, the heartbeat and the
requests for the sensor streams the estimator was set up for.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from asr_autopilot.control.chain import Command
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.estimation.samples import BatterySample
from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.io import telemetry, vehicle_messages
from asr_autopilot.io.links import Link
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import MavCmd, MessageId, Severity
from asr_autopilot.node.clock import VehicleClock
from asr_autopilot.node.stream_requests import StreamRequests
from asr_autopilot.node.thruster_feedback import ThrusterFeedback
from asr_autopilot.safety.battery import counted_cells
from asr_autopilot.settings.autopilot import AutopilotConfig

if TYPE_CHECKING:  # only the telemetry layer imports rerun, and only when recording
    from asr_autopilot.io.recording import Recording

log = logging.getLogger("asr_autopilot")

#: Wall time after a TIMESYNC request during which the vehicle counts as in lockstep, s.
LOCKSTEP_RECENT_S = 0.5
#: Vehicle messages the node expects and has nothing to do with (not counted as ignored).
UNUSED = frozenset({"HEARTBEAT", "SYSTEM_TIME", "COMMAND_ACK"})


class VehicleSide:
    """The board's messages in, overrides, heartbeats and stream requests out."""

    def __init__(
        self,
        config: AutopilotConfig,
        link: Link,
        nav: Navigator,
        vehicle_clock: VehicleClock,
        wall_clock: Callable[[], float],
        channels: Sequence[int],
        control: Callable[[float], None],
        report: Callable[[], None],
        to_gcs: Callable[[Message], None],
        recording: Recording | None = None,
    ) -> None:
        self.link = link
        self.nav = nav
        self.vehicle_clock = vehicle_clock
        self.wall_clock = wall_clock
        self.channels = channels
        """The thruster channels of the overrides, in jet order."""
        self._control = control
        """Run the control step at a vehicle time (its telemetry left pending)."""
        self._report = report
        """Send the pending telemetry of the last step, if any."""
        self._to_gcs = to_gcs
        self.recording = recording
        self.timeout_s = config.links.vehicle_timeout_s
        self.min_fix_type = config.vehicle_io.min_fix_type
        self.target_system = config.links.vehicle_target_system
        """The board's system id (0 in the config: the first one heard)."""
        self.battery: BatterySample | None = None
        self.battery_cells: int | None = None
        """Cells of the pack, counted from the highest voltage reported (the failsafe's
        limit unless ``battery_cells`` is configured; :func:`counted_cells`)."""
        self.ignored = 0
        """Messages from another system, or of a type the node does not use."""
        self.stalled = False
        """The watchdog has taken over since the board was last heard."""
        self._timesync_s = -math.inf
        self.feedback = ThrusterFeedback(channels, config.controller.vehicle.pwm.neutral_us)
        """The pulses commanded against those the board reports applying."""
        self.feedback_tolerance_us = config.failsafe.thruster_tolerance_us
        io = config.vehicle_io
        pressure_type = io.pressure_message.upper()
        self.stream_requests = StreamRequests(
            {
                "SCALED_IMU": io.imu_hz,
                "ATTITUDE": io.attitude_hz,
                "GPS_RAW_INT": io.position_hz,
                pressure_type: io.pressure_hz,
                "SYS_STATUS": io.battery_hz,
                "SERVO_OUTPUT_RAW": io.servo_hz,
            },
            config.links.stream_request_period_s,
        )
        self._handlers: dict[str, Callable[[Incoming], None]] = {
            "SCALED_IMU": lambda m: self.nav.add_imu(vehicle_messages.imu(m.fields)),
            "ATTITUDE": lambda m: self.nav.add_attitude(vehicle_messages.attitude(m.fields)),
            "GPS_RAW_INT": self._on_fix,
            pressure_type: lambda m: self.nav.add_pressure(vehicle_messages.pressure(m.fields)),
            "SYS_STATUS": self._on_battery,
            "STATUSTEXT": self._on_board_text,
            "SERVO_OUTPUT_RAW": self._on_servo_output,
        }
        if recording is not None:  # the SITL's truth, only to log it beside the estimate
            self._handlers["SIM_STATE"] = self._on_sim_state

    def alive(self, now_s: float | None = None) -> bool:
        """Something arrived from the vehicle within the link timeout (wall clock)."""
        heard = self.link.last_heard_s
        now = self.wall_clock() if now_s is None else now_s
        return heard is not None and now - heard < self.timeout_s

    def in_lockstep(self, now_s: float) -> bool:
        """A TIMESYNC request came lately: the next frame follows the echo closely."""
        return now_s - self._timesync_s < LOCKSTEP_RECENT_S

    def handle(self, msg: Incoming) -> None:
        """One message from the vehicle link: the step it makes due, then its content."""
        if self.target_system == 0:
            self.target_system = msg.src_system
        if msg.src_system != self.target_system:
            self.ignored += 1
            return
        self.stalled = False
        self.stream_requests.heard(msg.type, self.wall_clock())
        if msg.type == "TIMESYNC":
            self._on_timesync(msg)
            return
        stamp_s = VehicleClock.stamp(msg.type, msg.fields)
        if stamp_s is not None:
            tick = self.vehicle_clock.stamped(stamp_s)
            if not tick.believed:
                return
            if tick.step_s is not None:
                self._control(tick.step_s)
            self._report()  # before this message changes what the telemetry shows
        handler = self._handlers.get(msg.type)
        if handler is None:
            if msg.type not in UNUSED:
                self.ignored += 1
            return
        handler(msg)

    def heartbeat(self, now_s: float) -> None:
        """The node's heartbeat to the board, and the stream requests due."""
        name, fields = telemetry.gcs_heartbeat()
        self.link.send(name, **fields)
        self._request_streams(now_s)

    def send_override(self, command: Command) -> None:
        """RC_CHANNELS_OVERRIDE of ``command`` on the thruster channels."""
        if self.target_system == 0:
            return  # no board heard yet: nobody to address
        fields = vehicle_messages.override_fields(
            self.target_system, self.channels, command.pulses_us
        )
        self.link.send("rc_channels_override", **fields)
        self.feedback.commanded(self.vehicle_clock.latest_s, command.pulses_us)

    def _on_servo_output(self, msg: Incoming) -> None:
        self.feedback.reported(self.vehicle_clock.latest_s, msg.fields, self.feedback_tolerance_us)

    def _on_timesync(self, msg: Incoming) -> None:
        tc1, ts1 = int(msg.fields.get("tc1", 0)), int(msg.fields.get("ts1", 0))
        if tc1 != 0:
            return  # an answer to a request of ours: we send none
        step_s = self.vehicle_clock.timesync(ts1 * 1e-9)
        if step_s is not None:
            self._control(step_s)
        self._timesync_s = self.wall_clock()
        self.link.send("timesync", tc1=max(1, time.monotonic_ns()), ts1=ts1)

    def _on_fix(self, msg: Incoming) -> None:
        sample = vehicle_messages.fix(msg.fields, self.min_fix_type)
        if sample is not None and not math.isfinite(sample.t_s):  # stamped in UNIX time
            sample = dataclasses.replace(sample, t_s=self.vehicle_clock.t_s)  # as of arrival
        if sample is not None:
            had_home = self.nav.home is not None
            self.nav.add_fix(sample)
            if not had_home and self.nav.home is not None:
                h = self.nav.home
                self._status(Severity.INFO, f"Home set {h.lat_deg:.7f} {h.lon_deg:.7f}")
                self._to_gcs(telemetry.home_position(h, self.nav.home_settings.alt_m))

    def _on_battery(self, msg: Incoming) -> None:
        self.battery = vehicle_messages.battery(msg.fields)
        voltage = self.battery.voltage_v
        cells = counted_cells(self.battery_cells, voltage)
        if cells != self.battery_cells and voltage is not None:
            self.battery_cells = cells
            self._status(Severity.INFO, f"Battery {cells}S at {voltage:.2f} V")

    def _on_board_text(self, msg: Incoming) -> None:
        text = str(msg.fields.get("text", ""))
        self._status(int(msg.fields.get("severity", Severity.INFO)), text)

    def _on_sim_state(self, msg: Incoming) -> None:
        """SIM_STATE (a SITL's true pose): into the recording, about our home."""
        home = self.nav.home
        if self.recording is None or home is None:
            return
        # lat_int / lon_int (1e-7 deg): the float lat of SIM_STATE is float32, ~1 m steps.
        f = msg.fields
        lat = vehicle_messages.number(f.get("lat_int")) * 1e-7
        lon = vehicle_messages.number(f.get("lon_int")) * 1e-7
        if math.isfinite(lat) and math.isfinite(lon) and (lat, lon) != (0.0, 0.0):
            north, east = geodetic_to_ned(lat, lon, home.lat_deg, home.lon_deg)
            self.recording.truth(north, east, vehicle_messages.number(f.get("yaw")))

    def _status(self, severity: int, text: str) -> None:
        self._to_gcs(telemetry.statustext(severity, text))

    def _request_streams(self, now_s: float) -> None:
        """Ask the board for every stream missing or off its rate (SET_MESSAGE_INTERVAL)."""
        if not self.link.up:
            return
        for name, hz in self.stream_requests.due(now_s):
            self.link.send(
                "command_long",
                target_system=self.target_system,
                target_component=0,
                command=MavCmd.SET_MESSAGE_INTERVAL,
                confirmation=0,
                param1=float(MessageId[name]),
                param2=1e6 / hz,
                param3=0.0,
                param4=0.0,
                param5=0.0,
                param6=0.0,
                param7=0.0,
            )
