"""The running autopilot: both links, the control loop on vehicle time, the watchdogs.

One pass of the loop (every T = ``mpc.dt_s`` of *vehicle* time)::

    sensor samples -> Navigator (EKF, depth) -> Supervisor (modes, failsafes)
      -> the mode's room (reference window) -> ControlChain (MPC -> allocation -> PWM)
      -> RC_CHANNELS_OVERRIDE on the thruster channels; telemetry to the GCS

Time is the vehicle's. Control instants are the multiples of T; the step for instant
t runs as soon as the vehicle's clock is known to have reached it: a message stamped
after t, or a TIMESYNC request stamped t. The SITL's lockstep is the second case: its
frame's samples come first, then TIMESYNC(tc1=0, ts1=t); the node runs the step for t,
sends the override and only then echoes the TIMESYNC, in one datagram, so the SITL
applies the command from t on. The wall clock only drives heartbeats, link watchdogs,
reconnection and stream requests: when the vehicle goes silent there is no vehicle
time, so the watchdog steps the supervisor (link down: thrusters neutral) by itself.

:class:`Node` is the wiring and the loop's order; its parts are built by :mod:`.build`
and each side has its own module: the vehicle's time in :mod:`.clock`, the vehicle link
in :mod:`.vehicle_side`, the GCS link in :mod:`.gcs_side` (routed by :mod:`.gcs` to
commands :mod:`.commands`, modes :mod:`.modes`, parameters :mod:`.param_protocol`, and
the mission protocol :mod:`.mission_transfer`), the mission in force in
:mod:`.missions`, each mode's reference looked up in :mod:`.references`, the telemetry
in :mod:`.reports`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from asr_autopilot.control.chain import Command
from asr_autopilot.estimation import NavState
from asr_autopilot.estimation.samples import BatterySample
from asr_autopilot.guidance.targets import Target
from asr_autopilot.io import telemetry
from asr_autopilot.io.links import Link, wait_any
from asr_autopilot.io.systemd import SystemdNotifier
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import MavResult, MavState
from asr_autopilot.node import build
from asr_autopilot.node.clock import VehicleClock
from asr_autopilot.node.control_input import control_input
from asr_autopilot.node.cpu_load import CpuLoad
from asr_autopilot.node.gcs import GcsProtocol
from asr_autopilot.node.gcs_side import GcsSide
from asr_autopilot.node.param_wiring import ParamWiring
from asr_autopilot.node.references import References
from asr_autopilot.node.reports import Reports
from asr_autopilot.node.streams import Streams
from asr_autopilot.node.vehicle_side import VehicleSide
from asr_autopilot.safety.supervisor import CommandOutcome, Decision, Health, Mode, Supervisor
from asr_autopilot.settings.autopilot import AutopilotConfig
from asr_autopilot.settings.params import ParamStore

if TYPE_CHECKING:  # only the telemetry layer imports rerun, and only when recording
    from asr_autopilot.io.recording import Recording

log = logging.getLogger("asr_autopilot")

#: Wall time a lockstep answer is polled for before sleeping (see MavlinkEndpoint.wait).
SPIN_S = 0.002
#: Wall period of the watchdog's neutral overrides while the vehicle is silent.
STALL_PERIOD_S = 0.1
#: Longest wall time a stop waits for a TCP peer to read the last messages and close.
CLOSE_DRAIN_S = 0.5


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
        notifier: SystemdNotifier | None = None,
    ) -> None:
        self.config = config
        self.recording = recording
        """Rerun log of every step (``--rrd`` / ``--rerun-connect``), or None."""
        self.notifier = notifier if notifier is not None else SystemdNotifier({})
        """systemd's READY/WATCHDOG (a no-op outside a ``Type=notify`` unit)."""
        self.vehicle = vehicle
        self.gcs = gcs
        self.params = params
        self.clock = clock
        self.dt_s = config.controller.mpc.dt_s
        self.nav = build.navigator(config, params)
        parts = build.control_parts(config, params)
        self.chain = parts.chain
        self.mode_context = parts.modes
        self.supervisor = Supervisor(params.settings("failsafe"))
        self.streams = Streams(config.telemetry, self.dt_s)
        self.missions = build.missions(config, mission_path, self.nav, self.supervisor)
        self.modes = build.mode_table(self.mode_context, self.missions, self.nav)
        self.references = References(self.modes, self.missions, self.nav)
        links = config.links
        self.protocol = GcsProtocol(
            self.supervisor,
            params,
            self.streams,
            self,
            links.gcs_system_id,
            links.gcs_component_id,
            uid=build.UID,
        )
        manual = build.manual_control(config)
        self.gcs_side = GcsSide(gcs, self.protocol, self.missions, clock, recording, manual)
        params.on_change(
            ParamWiring(params, self.chain, self.mode_context, self.nav, self.supervisor)
        )
        self.vehicle_clock = VehicleClock(self.dt_s)
        self.vehicle_side = VehicleSide(
            config,
            vehicle,
            self.nav,
            self.vehicle_clock,
            clock,
            self.chain.channels,
            control=self._control,
            report=self._report,
            to_gcs=self.gcs_side.send,
            recording=recording,
        )
        self.command: Command = self.chain.neutral()
        self.decision: Decision | None = None
        self.target: Target | None = None
        self._unreported: tuple[float, NavState] | None = None
        """(t_s, estimate) of a control step whose telemetry is not sent yet."""
        self.steps = 0
        self._next_heartbeat_s = -math.inf
        self._next_stall_s = -math.inf
        cpu = CpuLoad(time.process_time(), clock())
        self.reports = Reports(
            self,
            self.nav,
            self.chain,
            self.supervisor,
            params,
            self.streams,
            self.missions,
            (vehicle, gcs),
            load_permille=lambda: cpu.update(time.process_time(), self.clock()),
            send=self.gcs_side.send,
            recording=recording,
        )

    # ================================================ the vehicle side's state
    @property
    def vehicle_t_s(self) -> float:
        """The latest vehicle time known, s (-inf before the first stamp)."""
        return self.vehicle_clock.t_s

    @property
    def battery(self) -> BatterySample | None:
        """The board's last battery report."""
        return self.vehicle_side.battery

    # =============================================================== the loop
    def run(self, should_stop: Callable[[], bool]) -> None:
        """Serve both links until ``should_stop()``; then leave the thrusters neutral."""
        notifier = self.notifier
        # The links are open (the Link constructors opened them): serving from here on.
        notifier.ready(f"vehicle {self.vehicle.url}, gcs {self.gcs.url}")
        # Wait at most a quarter of the watchdog period, so the pings keep their pace
        # when nothing arrives; only a stalled loop misses them.
        wait_cap_s = (
            math.inf if notifier.watchdog_period_s is None else notifier.watchdog_period_s / 4
        )
        try:
            while not should_stop():
                now = self.clock()
                notifier.watchdog(now)
                timeout = min(self.housekeeping(now), wait_cap_s)
                # Spin only in lockstep, where the next frame follows the echo within a
                # millisecond; in real time spinning would only burn the CPU.
                spin = SPIN_S if self.vehicle_side.in_lockstep(now) else 0.0
                watch_gcs, timeout = self.gcs_side.wait_plan(now, timeout)
                links = [self.vehicle, self.gcs] if watch_gcs else [self.vehicle]
                wait_any(links, timeout, spin_s=spin)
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
                        self.vehicle_side.handle(msg)
                self._report()
                # The next step's linearisation along this step's plan, while the SITL
                # (or the board) works towards the next sample.
                self.chain.prepare()
            self.gcs_side.serve()

    def housekeeping(self, now_s: float) -> float:
        """Wall-clock duties; returns how long the loop may wait before the next one."""
        for link in (self.vehicle, self.gcs):
            if link.poll(now_s):
                log.info("%s link re-established (%s)", link.name, link.url)
        self.gcs_side.poll(now_s)
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + 1.0 / self.config.links.heartbeat_hz
            for message in self.reports.heartbeats():
                self.gcs_side.send(message)
            self.vehicle_side.heartbeat(now_s)
            self.gcs_side.report_refusals((self.gcs, self.vehicle), now_s)
        wake_s = min(self._next_heartbeat_s, now_s + STALL_PERIOD_S)
        if not self.vehicle_alive(now_s):
            if now_s >= self._next_stall_s:
                self._next_stall_s = now_s + STALL_PERIOD_S
                self._stall_step(now_s)
            wake_s = min(wake_s, self._next_stall_s)
        return max(0.0, wake_s - now_s)

    def shutdown(self) -> None:
        """Thrusters neutral, a last heartbeat, links closed."""
        self.notifier.stopping()
        self.command = self.chain.neutral()
        for _ in range(3):  # three datagrams: one may be lost, the board keeps the last
            self.vehicle_side.send_override(self.command)
        name, fields = telemetry.heartbeat(*self.supervisor.heartbeat_modes(), MavState.POWEROFF)
        self.gcs.send(name, **fields)
        self.vehicle.close(drain_s=CLOSE_DRAIN_S)  # the neutral must reach the board
        self.gcs.close(drain_s=CLOSE_DRAIN_S)
        if self.recording is not None:
            self.recording.close()
        self.notifier.close()

    def vehicle_alive(self, now_s: float | None = None) -> bool:
        """Something arrived from the vehicle within the link timeout (wall clock)."""
        return self.vehicle_side.alive(now_s)

    # ========================================================== control step
    def health(self, t_s: float | None = None, nav: NavState | None = None) -> Health:
        """What the supervisor looks at, at vehicle time ``t_s`` (default: the latest)."""
        nav = self.nav.nav_state() if nav is None else nav
        now, battery = self.clock(), self.vehicle_side.battery
        t = self.vehicle_t_s if t_s is None else t_s
        return Health(
            t_s=t if math.isfinite(t) else 0.0,
            ekf_converged=nav.converged and self.nav.home is not None,
            position_sigma_m=nav.position_sigma_m,
            last_sensor_t_s=self.nav.last_sensor_t_s,
            vehicle_link_alive=self.vehicle_alive(now),
            gcs_heartbeat_age_s=self.gcs_side.heartbeat_age_s(now),
            consecutive_solver_failures=self.chain.consecutive_failures,
            distance_from_home_m=math.hypot(nav.north_m, nav.east_m),
            depth_m=self.nav.depth_m,
            battery_v=None if battery is None else battery.voltage_v,
            battery_cells=self.vehicle_side.battery_cells,
            battery_remaining_pct=None if battery is None else battery.remaining_pct,
            fence_clearance_m=self.missions.fence_clearance_m(nav, self.nav.home),
            thrusters_not_following_s=self.vehicle_side.feedback.not_following_s(
                t, self.supervisor.armed, self.vehicle_alive(now)
            ),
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
        self.target = self.references.target(decision, t_s, nav)
        if decision.control_allowed and decision.mode is Mode.MANUAL:
            command = self.chain.wrench(self.gcs_side.manual_wrench())
        elif decision.control_allowed and self.target is not None:
            command = self.chain.step(control_input(nav), self.target.window)
        else:
            command = self.chain.neutral()
        self.command = command
        self.nav.set_wrench(command.tau_applied)
        self.vehicle_side.send_override(command)
        self._unreported = (t_s, nav)

    def _report(self) -> None:
        """The telemetry of the last control step, unless it was sent already."""
        pending, self._unreported = self._unreported, None
        if pending is not None:
            self.reports.step(*pending)

    def _decide(self, health: Health) -> Decision:
        decision = self.supervisor.update(health)
        for event in decision.events:
            self.gcs_side.status(event.severity, event.text)
            log.warning("%s", event.text)
        self.decision = decision
        return decision

    def _stall_step(self, now_s: float) -> None:
        """No vehicle time: step the supervisor on the wall clock, thrusters neutral."""
        heard = self.vehicle.last_heard_s
        t = self.vehicle_clock.latest_s
        if heard is not None:
            t += now_s - heard
        self._decide(self.health(t))
        if not self.vehicle_side.stalled:
            self.vehicle_side.stalled = True
            log.warning("vehicle link silent: thrusters neutral")
        self.command = self.chain.neutral()
        self.nav.set_wrench(np.zeros(2))
        self.vehicle_side.send_override(self.command)

    # ================================================= what GcsProtocol asks
    def mission_available(self) -> bool:
        """A mission with something to fly is in force: MISSION can be selected."""
        return self.missions.available()

    def begin_mission(self, first_item: int) -> bool:
        """MAV_CMD_MISSION_START (see :meth:`Missions.begin`)."""
        return self.missions.begin(first_item)

    def reposition(self, lat_deg: float, lon_deg: float) -> CommandOutcome:
        """MAV_CMD_DO_REPOSITION: GUIDED to the point, refused off home's geofence."""
        where = self.references.place(lat_deg, lon_deg, self.supervisor.settings.geofence_radius_m)
        if isinstance(where, str):
            return CommandOutcome(MavResult.DENIED, f"Go here refused: {where}")
        outcome = self.supervisor.set_mode(Mode.GUIDED, self.health(), self.mission_available())
        if outcome.result is MavResult.ACCEPTED:
            self.references.go_to(*where)
        return outcome

    def set_mission_current(self, seq: int) -> bool:
        """MAV_CMD_DO_SET_MISSION_CURRENT; a running MISSION goes on from ``seq``."""
        return self.missions.set_current(seq)

    def message(self, name: str) -> Message | None:
        """The current value of telemetry message ``name`` (see :class:`GcsProtocol`)."""
        if name == "heartbeat":
            return self.reports.heartbeat()
        return self.reports.build(name, self.vehicle_clock.latest_s, self.nav.nav_state())
