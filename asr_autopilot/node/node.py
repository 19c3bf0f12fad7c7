"""The running autopilot: both links, the control loop on vehicle time, the watchdogs.

One pass of the loop (every T = ``mpc.dt_s`` of *vehicle* time)::

    sensor samples -> Navigator (EKF, depth) -> Supervisor (modes, failsafes)
      -> Guidance (reference window) -> ControlChain (MPC -> allocation -> PWM)
      -> RC_CHANNELS_OVERRIDE on the thruster channels; telemetry to the GCS

Time is the vehicle's. Control instants are the multiples of T; the step for instant
t runs as soon as the vehicle's clock is known to have reached it: a message stamped
after t, or a TIMESYNC request stamped t. The SITL's lockstep is the second case: its
frame's samples come first, then TIMESYNC(tc1=0, ts1=t); the node runs the step for t,
sends the override and only then echoes the TIMESYNC, in one datagram, so the SITL
applies the command from t on. The wall clock only drives heartbeats, link watchdogs,
reconnection and stream requests: when the vehicle goes silent there is no vehicle
time, so the watchdog steps the supervisor (link down: thrusters neutral) by itself.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from asr_autopilot.control.chain import Command, ControlChain
from asr_autopilot.estimation import EkfIndex, NavState
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.estimation.samples import BatterySample
from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.guidance.targets import Guidance, Target
from asr_autopilot.io import telemetry, vehicle_messages
from asr_autopilot.io.links import Link, wait_any
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import (
    MavCmd,
    MavState,
    MavType,
    MessageId,
    Severity,
    SysStatusSensor,
)
from asr_autopilot.node.gcs import GcsProtocol
from asr_autopilot.node.missions import Missions
from asr_autopilot.node.refusals import RefusalReporter
from asr_autopilot.node.stream_requests import StreamRequests
from asr_autopilot.node.streams import Streams
from asr_autopilot.safety.supervisor import Decision, Health, Mode, Supervisor
from asr_autopilot.settings.autopilot import AutopilotConfig
from asr_autopilot.settings.params import ParamStore

if TYPE_CHECKING:  # only the telemetry layer imports rerun, and only when recording
    from asr_autopilot.io.recording import Recording

log = logging.getLogger("asr_autopilot")

#: Wall time a lockstep answer is polled for before sleeping (see MavlinkEndpoint.wait).
SPIN_S = 0.002
#: Wall period of the watchdog's neutral overrides while the vehicle is silent.
STALL_PERIOD_S = 0.1
#: A TIMESYNC stamp further than this from the sensors' clock is not the vehicle's clock.
TIMESYNC_PLAUSIBLE_S = 0.5
#: A stamp further ahead of the vehicle clock than this is believed only when the next
#: stamped message confirms it, s (one corrupt or forged time_boot_ms is one message).
STAMP_JUMP_S = 10.0
#: Wall time after a TIMESYNC request during which the vehicle counts as in lockstep.
LOCKSTEP_RECENT_S = 0.5


class Node:
    """The autopilot process's state and loop."""

    def __init__(
        self,
        config: AutopilotConfig,
        vehicle: Link,
        gcs: Link,
        params: ParamStore,
        mission_path: Path | None = None,
        clock: Callable[[], float] = time.monotonic,
        recording: Recording | None = None,
    ) -> None:
        self.config = config
        self.recording = recording
        """Rerun log of every step (``--rrd`` / ``--rerun-connect``), or None."""
        self.vehicle = vehicle
        self.gcs = gcs
        self.params = params
        self.clock = clock
        c = config.controller
        self.dt_s = c.mpc.dt_s
        self.nav = Navigator(
            c.vehicle.model, params.settings("ekf"), config.depth, config.vehicle_io, config.home
        )
        self.chain = ControlChain(
            c.vehicle,
            params.settings("mpc"),
            params.settings("adaptive"),
            params.settings("ekf").sway_model(),
        )
        self.guidance = Guidance(
            params.settings("guidance"),
            params.settings("track"),
            self.dt_s,
            params.settings("mpc").prediction_horizon,
        )
        self.supervisor = Supervisor(params.settings("failsafe"))
        self.streams = Streams(config.telemetry, self.dt_s)
        links = config.links
        self.missions = Missions(
            mission_path, config.mission, links.gcs_system_id, links.gcs_component_id, self.dt_s
        )
        self.protocol = GcsProtocol(
            self.supervisor,
            params,
            self.streams,
            self,
            links.gcs_system_id,
            links.gcs_component_id,
            uid=int.from_bytes(b"asr-auto", "big"),
        )
        params.on_change(self._on_param_change)
        self.target_system = links.vehicle_target_system
        self.pressure_type = config.vehicle_io.pressure_message.upper()
        self.vehicle_t_s = -math.inf
        """The latest vehicle time known, s."""
        self.next_k: int | None = None
        """Index of the next control instant k T."""
        self.command: Command = self.chain.neutral()
        self.decision: Decision | None = None
        self.target: Target | None = None
        self._unreported: tuple[float, NavState] | None = None
        """(t_s, estimate) of a control step whose telemetry is not sent yet."""
        self.battery: BatterySample | None = None
        self.gcs_heard_s: float | None = None
        self.steps = 0
        self.ignored_vehicle = 0
        self.implausible_stamps = 0
        """Vehicle messages dropped for a stamp far ahead that the next did not confirm."""
        self._jump_to_s: float | None = None
        self._controlling = (Mode.STANDBY, False)  # (mode, armed) of the last step
        self._next_heartbeat_s = -math.inf
        self._next_stall_s = -math.inf
        self._stalled = False
        self._timesync_s = -math.inf
        io = config.vehicle_io
        self.stream_requests = StreamRequests(
            {
                "SCALED_IMU": io.imu_hz,
                "ATTITUDE": io.attitude_hz,
                "GPS_RAW_INT": io.position_hz,
                io.pressure_message.upper(): io.pressure_hz,
                "SYS_STATUS": io.battery_hz,
            },
            config.links.stream_request_period_s,
        )
        self.refusals = RefusalReporter()
        self._cpu = (time.process_time(), clock())
        self._load_permille = 0
        self._builders: dict[str, Callable[[float, NavState], Message | None]] = {
            "attitude": self._attitude,
            "global_position_int": self._global_position,
            "local_position_ned": self._local_position,
            "nav_controller_output": self._nav_controller,
            "sys_status": self._sys_status,
            "home_position": self._home_position,
            "servo_output_raw": self._servo_output,
        }
        self._vehicle_handlers: dict[str, Callable[[Incoming], None]] = {
            "SCALED_IMU": lambda m: self.nav.add_imu(vehicle_messages.imu(m.fields)),
            "ATTITUDE": lambda m: self.nav.add_attitude(vehicle_messages.attitude(m.fields)),
            "GPS_RAW_INT": self._on_fix,
            self.pressure_type: lambda m: self.nav.add_pressure(
                vehicle_messages.pressure(m.fields)
            ),
            "SYS_STATUS": self._on_battery,
            "STATUSTEXT": self._on_board_text,
        }
        if recording is not None:  # the SITL's truth, only to log it beside the estimate
            self._vehicle_handlers["SIM_STATE"] = self._on_sim_state

    # =============================================================== the loop
    def run(self, should_stop: Callable[[], bool]) -> None:
        """Serve both links until ``should_stop()``; then leave the thrusters neutral."""
        try:
            while not should_stop():
                now = self.clock()
                timeout = self.housekeeping(now)
                # Spin only in lockstep, where the next frame follows the echo within a
                # millisecond; in real time spinning would only burn the CPU.
                spin = SPIN_S if now - self._timesync_s < LOCKSTEP_RECENT_S else 0.0
                wait_any([self.vehicle, self.gcs], timeout, spin_s=spin)
                self.drain()
        finally:
            self.shutdown()

    def drain(self) -> None:
        """Handle everything that arrived on both links.

        The vehicle's answers (override, TIMESYNC echo) leave as one datagram as soon
        as its messages are handled; the telemetry of a step run for a TIMESYNC is built
        only after that (:meth:`_report`), while a lockstep SITL computes its next frame.
        """
        with self.gcs.batch():
            msgs = self.vehicle.receive()
            if msgs:
                with self.vehicle.batch():
                    for msg in msgs:
                        self._report()
                        self._on_vehicle(msg)
                self._report()
                # The next step's linearisation along this step's plan, while the SITL
                # (or the board) works towards the next sample.
                self.chain.prepare()
            for msg in self.gcs.receive():
                self._on_gcs(msg)

    def housekeeping(self, now_s: float) -> float:
        """Wall-clock duties; returns how long the loop may wait before the next one."""
        for link in (self.vehicle, self.gcs):
            if link.poll(now_s):
                log.info("%s link re-established (%s)", link.name, link.url)
        for message in self.missions.poll(now_s):
            self._send_gcs(message)
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + 1.0 / self.config.links.heartbeat_hz
            self._send_gcs(self._heartbeat())
            name, fields = telemetry.gcs_heartbeat()
            self.vehicle.send(name, **fields)
            self._request_streams(now_s)
            self._report_refusals(now_s)
        wake_s = min(self._next_heartbeat_s, now_s + STALL_PERIOD_S)
        if not self.vehicle_alive(now_s):
            if now_s >= self._next_stall_s:
                self._next_stall_s = now_s + STALL_PERIOD_S
                self._stall_step(now_s)
            wake_s = min(wake_s, self._next_stall_s)
        return max(0.0, wake_s - now_s)

    def _report_refusals(self, now_s: float) -> None:
        """STATUSTEXT and log what the signed links refused since the last report."""
        for link in (self.gcs, self.vehicle):
            if link.signing is None:
                continue
            refusals = self.refusals.check(link.name, link.stats, now_s)
            if refusals is None:
                continue
            log.warning("%s", refusals.log_line())
            for text in refusals.status_texts():
                self._status(Severity.WARNING, text)

    def shutdown(self) -> None:
        """Thrusters neutral, a last heartbeat, links closed."""
        self.command = self.chain.neutral()
        for _ in range(3):  # three datagrams: one may be lost, the board keeps the last
            self._send_override(self.command)
        name, fields = telemetry.heartbeat(*self.supervisor.heartbeat_modes(), MavState.POWEROFF)
        self.gcs.send(name, **fields)
        self.vehicle.close()
        self.gcs.close()
        if self.recording is not None:
            self.recording.close()

    # ========================================================== vehicle link
    def vehicle_alive(self, now_s: float | None = None) -> bool:
        """Something arrived from the vehicle within the link timeout (wall clock)."""
        heard = self.vehicle.last_heard_s
        now = self.clock() if now_s is None else now_s
        return heard is not None and now - heard < self.config.links.vehicle_timeout_s

    def _on_vehicle(self, msg: Incoming) -> None:
        if self.target_system == 0:
            self.target_system = msg.src_system
        if msg.src_system != self.target_system:
            self.ignored_vehicle += 1
            return
        self._stalled = False
        self.stream_requests.heard(msg.type, self.clock())
        if msg.type == "TIMESYNC":
            self._on_timesync(msg)
            return
        stamp = self._stamp(msg)
        if stamp is not None and math.isfinite(stamp):
            if not self._plausible(stamp):
                self.implausible_stamps += 1
                return
            self._run_due(stamp, inclusive=False)
            self._report()  # before this message changes what the telemetry shows
            self.vehicle_t_s = (
                max(self.vehicle_t_s, stamp) if stamp > self.vehicle_t_s - 1.0 else stamp
            )
        handler = self._vehicle_handlers.get(msg.type)
        if handler is None:
            if msg.type not in ("HEARTBEAT", "SYSTEM_TIME", "COMMAND_ACK"):
                self.ignored_vehicle += 1
            return
        handler(msg)

    def _plausible(self, stamp_s: float) -> bool:
        """Whether to believe a message's stamp: one more than STAMP_JUMP_S ahead of the
        vehicle clock is believed only if the next stamped message is near it too (a
        board whose clock jumped, or a link back after a long cut, goes on from there;
        one corrupt or forged stamp does not). Time going back is a reboot: believed."""
        ahead = stamp_s - self.vehicle_t_s
        if not math.isfinite(self.vehicle_t_s) or ahead <= STAMP_JUMP_S:
            self._jump_to_s = None
            return True
        if self._jump_to_s is not None and abs(stamp_s - self._jump_to_s) <= STAMP_JUMP_S:
            self._jump_to_s = None
            return True
        self._jump_to_s = stamp_s
        return False

    @staticmethod
    def _stamp(msg: Incoming) -> float | None:
        if msg.type == "GPS_RAW_INT":
            return vehicle_messages.stamp_us(msg.fields)
        if msg.type in ("HEARTBEAT", "STATUSTEXT", "SYS_STATUS", "COMMAND_ACK"):
            return None
        f = msg.fields
        return vehicle_messages.stamp_ms(f) if "time_boot_ms" in f else None

    def _on_timesync(self, msg: Incoming) -> None:
        tc1, ts1 = int(msg.fields.get("tc1", 0)), int(msg.fields.get("ts1", 0))
        if tc1 != 0:
            return  # an answer to a request of ours: we send none
        t_s = ts1 * 1e-9
        if abs(t_s - self.vehicle_t_s) <= TIMESYNC_PLAUSIBLE_S:
            self._run_due(t_s, inclusive=True)
            self.vehicle_t_s = max(self.vehicle_t_s, t_s)
        self._timesync_s = self.clock()
        self.vehicle.send("timesync", tc1=max(1, time.monotonic_ns()), ts1=ts1)

    def _on_fix(self, msg: Incoming) -> None:
        sample = vehicle_messages.fix(msg.fields, self.config.vehicle_io.min_fix_type)
        if sample is not None and not math.isfinite(sample.t_s):  # stamped in UNIX time
            sample = dataclasses.replace(sample, t_s=self.vehicle_t_s)  # as of its arrival
        if sample is not None:
            had_home = self.nav.home is not None
            self.nav.add_fix(sample)
            if not had_home and self.nav.home is not None:
                h = self.nav.home
                self._status(Severity.INFO, f"Home set {h.lat_deg:.7f} {h.lon_deg:.7f}")
                self._send_gcs(telemetry.home_position(h))

    def _on_battery(self, msg: Incoming) -> None:
        self.battery = vehicle_messages.battery(msg.fields)

    def _on_board_text(self, msg: Incoming) -> None:
        text = str(msg.fields.get("text", ""))
        self._status(int(msg.fields.get("severity", Severity.INFO)), text)

    def _request_streams(self, now_s: float) -> None:
        """Ask the board for every stream missing or off its rate (SET_MESSAGE_INTERVAL)."""
        if not self.vehicle.up:
            return
        for name, hz in self.stream_requests.due(now_s):
            self.vehicle.send(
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

    # ========================================================== control step
    def _run_due(self, t_s: float, inclusive: bool) -> None:
        """Run the control step of the latest instant k T the vehicle clock has passed.

        ``inclusive``: the clock is known to be at ``t_s`` itself (a TIMESYNC request),
        so the instant t_s is due; else only instants strictly before ``t_s`` are. After
        a gap only the latest instant runs, not every one missed.
        """
        T = self.dt_s
        if self.next_k is None or t_s < (self.next_k - 1) * T - 1.0:  # first, or rebooted
            self.next_k = math.floor(t_s / T + 1e-9) + 1
        k = math.floor(t_s / T + 1e-9) if inclusive else math.ceil(t_s / T - 1e-9) - 1
        if k < self.next_k:
            return
        self.next_k = k + 1
        self._control(k * T)

    def health(self, t_s: float | None = None, nav: NavState | None = None) -> Health:
        """What the supervisor looks at, at vehicle time ``t_s`` (default: the latest)."""
        nav = self.nav.nav_state() if nav is None else nav
        now = self.clock()
        t = self.vehicle_t_s if t_s is None else t_s
        return Health(
            t_s=t if math.isfinite(t) else 0.0,
            ekf_converged=nav.converged and self.nav.home is not None,
            position_sigma_m=nav.position_sigma_m,
            last_sensor_t_s=self.nav.last_sensor_t_s,
            vehicle_link_alive=self.vehicle_alive(now),
            gcs_heartbeat_age_s=None if self.gcs_heard_s is None else now - self.gcs_heard_s,
            consecutive_solver_failures=self.chain.consecutive_failures,
            distance_from_home_m=math.hypot(nav.north_m, nav.east_m),
            depth_m=self.nav.depth_m,
            battery_v=None if self.battery is None else self.battery.voltage_v,
        )

    def step(self, t_s: float) -> None:
        """One control step at vehicle time ``t_s``: the thrusters, then the telemetry."""
        self._control(t_s)
        self._report()

    def _control(self, t_s: float) -> None:
        """The thrusters' part of the step at ``t_s``; its telemetry is left pending for
        :meth:`_report`, which must run before anything else changes the node's state."""
        self.steps += 1
        self.nav.predict_to(t_s)
        nav = self.nav.nav_state()
        decision = self._decide(self.health(t_s, nav))
        self._start_modes(decision, t_s, nav)
        self.target = None
        if decision.armed and decision.mode is Mode.MISSION:
            self.target = self._mission_target(t_s, nav)
        elif decision.armed and decision.mode is not Mode.STANDBY:
            self.target = self.guidance.target(decision.mode, t_s, nav)
        if decision.control_allowed and self.target is not None:
            command = self.chain.step(nav, self.target.window)
        else:
            command = self.chain.neutral()
        self.command = command
        self.nav.set_wrench(command.tau_applied)
        self._send_override(command)
        self._unreported = (t_s, nav)

    def _report(self) -> None:
        """The telemetry of the last control step, unless it was sent already."""
        pending, self._unreported = self._unreported, None
        if pending is not None:
            self._telemetry(*pending)

    def _decide(self, health: Health) -> Decision:
        decision = self.supervisor.update(health)
        for event in decision.events:
            self._status(event.severity, event.text)
            log.warning("%s", event.text)
        self.decision = decision
        return decision

    def _start_modes(self, decision: Decision, t_s: float, nav: NavState) -> None:
        """Start the reference of a mode when the vehicle starts flying it."""
        now = (decision.mode, decision.armed)
        if now != self._controlling and decision.armed:
            if decision.mode is Mode.HOLD:
                self.guidance.start_hold(nav)
            elif decision.mode is Mode.TRACK:
                self.guidance.start_track(t_s)
            elif decision.mode is Mode.MISSION:
                self.missions.start()
        self._controlling = now

    def _mission_target(self, t_s: float, nav: NavState) -> Target | None:
        home = self.nav.home
        if home is None:
            return None
        g = self.guidance.guidance
        return self.missions.target(
            t_s,
            nav,
            (home.lat_deg, home.lon_deg),
            g.cruise_speed_m_s,
            g.corner_radius_m,
            self.guidance.horizon,
        )

    def _stall_step(self, now_s: float) -> None:
        """No vehicle time: step the supervisor on the wall clock, thrusters neutral."""
        heard = self.vehicle.last_heard_s
        t = self.vehicle_t_s if math.isfinite(self.vehicle_t_s) else 0.0
        if heard is not None:
            t += now_s - heard
        self._decide(self.health(t))
        if not self._stalled:
            self._stalled = True
            log.warning("vehicle link silent: thrusters neutral")
        self.command = self.chain.neutral()
        self.nav.set_wrench(np.zeros(2))
        self._send_override(self.command)

    def _send_override(self, command: Command) -> None:
        if self.target_system == 0:
            return  # no board heard yet: nobody to address
        fields = vehicle_messages.override_fields(
            self.target_system, self.chain.channels, command.pulses_us
        )
        self.vehicle.send("rc_channels_override", **fields)

    # ============================================================ GCS link
    def _on_gcs(self, msg: Incoming) -> None:
        if msg.type == "HEARTBEAT":
            if int(msg.fields.get("type", -1)) == MavType.GCS:
                self.gcs_heard_s = self.clock()
            return
        if msg.type == "SETUP_SIGNING":  # a key sent in the clear is not taken
            self._status(Severity.WARNING, "SETUP_SIGNING ignored: key is set in its file")
            return
        if msg.type.startswith("MISSION_"):
            for message in self.missions.handle(msg, self.clock()):
                self._send_gcs(message)
            return
        for message in self.protocol.handle(msg):
            self._send_gcs(message)

    def _send_gcs(self, message: Message) -> None:
        name, fields = message
        self.gcs.send(name, **fields)
        if self.recording is not None:
            if name == "statustext":
                self.recording.text(fields["severity"], fields["text"])
            elif name == "mission_item_reached":
                self.recording.text(int(Severity.INFO), f"mission item {fields['seq']} reached")

    def _status(self, severity: int, text: str) -> None:
        self._send_gcs(telemetry.statustext(severity, text))

    def mission_available(self) -> bool:
        """A mission with something to fly is in force: MISSION can be selected."""
        return self.missions.available()

    def begin_mission(self, first_item: int) -> bool:
        """MAV_CMD_MISSION_START (see :meth:`Missions.begin`)."""
        return self.missions.begin(first_item)

    def set_mission_current(self, seq: int) -> bool:
        """MAV_CMD_DO_SET_MISSION_CURRENT; a running MISSION goes on from ``seq``."""
        return self.missions.set_current(seq)

    def _heartbeat(self) -> Message:
        base, custom = self.supervisor.heartbeat_modes()
        if self.decision is None:
            state = MavState.BOOT
        elif self.decision.active:
            state = MavState.CRITICAL
        elif self.decision.armed:
            state = MavState.ACTIVE
        else:
            state = MavState.STANDBY
        return telemetry.heartbeat(base, custom, state)

    def message(self, name: str) -> Message | None:
        """The current value of telemetry message ``name`` (see :class:`GcsProtocol`)."""
        if name == "heartbeat":
            return self._heartbeat()
        t = self.vehicle_t_s if math.isfinite(self.vehicle_t_s) else 0.0
        return self._build(name, t, self.nav.nav_state())

    def _build(self, name: str, t_s: float, nav: NavState) -> Message | None:
        """Telemetry message ``name`` at ``t_s`` (None: not available yet)."""
        builder = self._builders.get(name)
        return None if builder is None else builder(t_s, nav)

    def _attitude(self, t_s: float, nav: NavState) -> Message:
        return telemetry.attitude(t_s, nav, self.nav.last_attitude)

    def _global_position(self, t_s: float, nav: NavState) -> Message | None:
        home = self.nav.home
        if home is None:
            return None
        depth, rate = self.nav.depth_m, self.nav.depth.depth_rate_m_s
        return telemetry.global_position_int(t_s, nav, home, depth, rate)

    def _local_position(self, t_s: float, nav: NavState) -> Message:
        depth, rate = self.nav.depth_m, self.nav.depth.depth_rate_m_s
        return telemetry.local_position_ned(t_s, nav, depth, rate)

    def _nav_controller(self, _t_s: float, nav: NavState) -> Message:
        return telemetry.nav_controller_output(self.target, nav)

    def _home_position(self, _t_s: float, _nav: NavState) -> Message | None:
        return None if self.nav.home is None else telemetry.home_position(self.nav.home)

    def _servo_output(self, t_s: float, _nav: NavState) -> Message:
        return telemetry.servo_output_raw(t_s, self.chain.channels, self.command.pulses_us)

    def _telemetry(self, t_s: float, nav: NavState) -> None:
        for event in self.missions.telemetry(t_s):
            self._send_gcs(event)
        for name in self.streams.due(t_s):
            message = self._build(name, t_s, nav)
            if message is not None:
                self._send_gcs(message)
        if self.recording is not None:
            self._record(t_s, nav)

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

    def _record(self, t_s: float, nav: NavState) -> None:
        """The step at ``t_s`` into the Rerun recording (its override has gone out)."""
        assert self.recording is not None
        north, east = int(EkfIndex.NORTH), int(EkfIndex.EAST)
        cov = self.nav.ekf.covariance[np.ix_([north, east], [north, east])]
        self.recording.step(t_s, nav, cov, self.command, self.target, self.decision)
        self.recording.innovations(self.nav.innovations)
        server = self.missions.server
        if server.items:
            self.recording.mission(server.version, server.items, self.nav.home)

    def _sys_status(self, t_s: float, nav: NavState) -> Message:
        cpu, wall = time.process_time(), self.clock()
        cpu0, wall0 = self._cpu
        if wall - wall0 > 0.5:
            self._load_permille = round(1000.0 * (cpu - cpu0) / (wall - wall0))
            self._cpu = (cpu, wall)
        timeout_s = self.params.settings("failsafe").sensor_timeout_s
        fresh = t_s - self.nav.last_sensor_t_s <= timeout_s
        bits = {
            SysStatusSensor.SENSOR_3D_GYRO: fresh,
            SysStatusSensor.SENSOR_3D_MAG: fresh,
            SysStatusSensor.AHRS: nav.converged,
            SysStatusSensor.SENSOR_GPS: self.nav.home is not None and nav.converged,
            SysStatusSensor.SENSOR_ABSOLUTE_PRESSURE: self.nav.depth.stats.accepted > 0,
            SysStatusSensor.SENSOR_MOTOR_OUTPUTS: self.vehicle_alive(),
            SysStatusSensor.SENSOR_BATTERY: self.decision is None
            or "battery" not in self.decision.active,
            SysStatusSensor.PREARM_CHECK: self.decision is not None and not self.decision.active,
        }
        present = sum(bits)
        healthy = sum(bit for bit, ok in bits.items() if ok)
        bad_frames = self.vehicle.stats.bad_data + self.gcs.stats.bad_data
        return telemetry.sys_status(self.battery, healthy, present, self._load_permille, bad_frames)

    # ============================================================ parameters
    def _on_param_change(self, section: str, settings: Any) -> None:
        p = self.params
        if section in ("mpc", "adaptive"):
            self.chain.reconfigure(p.settings("mpc"), p.settings("adaptive"))
        if section in ("mpc", "guidance", "track"):
            self.guidance.reconfigure(
                p.settings("guidance"), p.settings("track"), p.settings("mpc").prediction_horizon
            )
        if section == "ekf":
            self.nav.reconfigure_ekf(settings)
        if section == "failsafe":
            self.supervisor.reconfigure(settings)
        log.info("parameters of %s changed", section)
