"""The SITL main loop: physics, sensor streams, overrides in, and the lockstep handshake.

Time
----
Simulated time advances in physics steps of 1 / ``physics.rate_hz``. Streams are due on
the steps that are multiples of their interval; every message carries the simulated
time (``time_boot_ms`` / ``time_usec``; SYSTEM_TIME accompanies the untimed HEARTBEAT).

* real time: the loop sleeps (waiting on the socket, so overrides apply at once) until
  wall time catches up with simulated time / ``speedup``;
* lockstep: time runs in frames of ``lockstep.frame_s`` (default 0.05 s, the
  autopilot's T). The frame's messages, each stamped with its own instant, go out
  together at the frame end, followed by ``TIMESYNC(tc1=0, ts1=t_ns)`` with ``t_ns`` the
  simulated time in nanoseconds; the SITL does not advance until the peer echoes it,
  ``TIMESYNC(tc1=<anything but 0>, ts1=t_ns)``, as the TIMESYNC protocol answers a
  request. The SITL reads its input only then: everything the peer sent before the
  echo (its RC_CHANNELS_OVERRIDE for that instant) acts from the frame end on. Runs are
  therefore deterministic for a given seed, and as fast as the peer answers. If no
  echo comes within ``lockstep_wait_s`` of wall time (peer crashed, link cut) the SITL
  free-runs in real time, so the override timeout still brings the jets to neutral,
  and locks again as soon as an echo for the current step arrives.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from asr_autopilot.io.mavlink_io import Incoming, MavlinkEndpoint
from asr_autopilot.mavlink_numbers import MavCmd, MavResult, MessageId, Severity
from sitl import encode
from sitl.overrides import RcOverrides
from sitl.plant import Plant, PlantState
from sitl.sensors import SensorSuite
from sitl.settings import SensorProfile, SitlConfig
from sitl.truth import TruthWriter

#: MAVLink message id of each stream the board sends.
STREAM_IDS = {
    name: int(MessageId[name.upper()])
    for name in (
        "heartbeat",
        "sys_status",
        "gps_raw_int",
        "scaled_imu",
        "scaled_pressure",
        "attitude",
        "servo_output_raw",
        "sim_state",
    )
}
STREAM_BY_ID = {sid: name for name, sid in STREAM_IDS.items()}
#: One message to send: its pymavlink name and keyword fields.
Message = tuple[str, dict[str, Any]]
#: Wall time a lockstep wait polls before it sleeps (see MavlinkEndpoint.wait): longer
#: than the peer's control step (~2-3 ms for asr-autopilot), so the echo finds the SITL
#: polling, not asleep (a wake-up costs ~0.1 ms a frame). The poll yields the CPU
#: between polls, so it costs the peer next to nothing.
LOCKSTEP_SPIN_S = 0.01
#: Simulated seconds between two reports of bad input (only when something changed).
STATS_PERIOD_S = 5.0


class SitlServer:
    """One simulated robot behind one MAVLink endpoint."""

    def __init__(
        self,
        config: SitlConfig,
        profile: SensorProfile,
        link: MavlinkEndpoint,
        *,
        seed: int = 0,
        lockstep: bool = False,
        speedup: float = 1.0,
        truth: TruthWriter | None = None,
        system_id: int = 1,
        lockstep_wait_s: float | None = None,
    ) -> None:
        self.config = config
        self.profile = profile
        self.link = link
        self.lockstep = lockstep
        self.speedup = speedup
        self.truth = truth
        self.system_id = system_id
        self.lockstep_wait_s = (
            config.lockstep.wait_s if lockstep_wait_s is None else lockstep_wait_s
        )
        self.plant = Plant(config)
        self.sensors = SensorSuite(profile, seed, battery=config.battery)
        pwm = config.vehicle.pwm
        self.overrides = RcOverrides(
            system_id=system_id,
            neutral_us=pwm.neutral_us,
            min_us=pwm.min_us,
            max_us=pwm.max_us,
            plausible_min_us=config.override.plausible_min_us,
            plausible_max_us=config.override.plausible_max_us,
            timeout_s=config.override.timeout_s,
        )
        self.channels = [t.channel for t in config.vehicle.thrusters]
        self.rate_hz = float(config.physics.rate_hz)
        self.frame_steps = max(1, round(config.lockstep.frame_s * self.rate_hz))
        self._frame_ns = self.frame_steps * 1_000_000_000 // int(self.rate_hz)
        self.steps = 0
        self.intervals = {name: self._interval_steps(hz) for name, hz in self._rates().items()}
        self._echoed_ns: int | None = None
        self._unlocked_at_ns = -1
        self._wall0, self._t_wall0 = time.monotonic(), 0.0
        self._locked = True
        self._ignored = 0
        self._reported = (0, 0, 0, 0, 0, 0)
        self._next_stats_s = STATS_PERIOD_S
        self._battery_t_s = 0.0
        self._emitters: dict[str, Callable[[float, PlantState], list[Message]]] = {
            "heartbeat": self._heartbeat,
            "scaled_imu": self._imu,
            "attitude": self._attitude,
            "gps_raw_int": self._fix,
            "scaled_pressure": self._pressure,
            "sys_status": self._battery,
            "servo_output_raw": self._servo,
            "sim_state": self._truth,
        }
        self._commands: dict[int, Callable[[dict[str, Any]], int]] = {
            MavCmd.SET_MESSAGE_INTERVAL: self._message_interval,
            MavCmd.REQUEST_MESSAGE: self._request_message,
        }
        self._handlers: dict[str, Callable[[Incoming], None]] = {
            "RC_CHANNELS_OVERRIDE": self._on_override,
            "TIMESYNC": self._on_timesync,
            "COMMAND_LONG": self._on_command_long,
            "HEARTBEAT": lambda _msg: None,
        }

    # ----------------------------------------------------------------- time
    @property
    def t_s(self) -> float:
        """Simulated time (s)."""
        return self.steps / self.rate_hz

    def _rates(self) -> dict[str, float]:
        p = self.profile
        return {
            "heartbeat": p.heartbeat_hz,
            "scaled_imu": p.scaled_imu_hz,
            "attitude": p.attitude_hz,
            "gps_raw_int": p.gps_raw_int_hz,
            "scaled_pressure": p.scaled_pressure_hz,
            "sys_status": p.sys_status_hz,
            "servo_output_raw": p.servo_output_raw_hz,
            "sim_state": p.sim_state_hz,
        }

    def _interval_steps(self, hz: float) -> int:
        """Physics steps between two messages of a stream at ``hz`` (0 = off)."""
        if hz <= 0.0:
            return 0
        return max(1, round(self.rate_hz / hz))

    # ------------------------------------------------------------- the loop
    def run(self, should_stop: Callable[[], bool], duration_s: float | None = None) -> None:
        """Simulate until ``should_stop()`` or ``duration_s`` of simulated time."""
        while not self.link.peer_known and not should_stop():
            if self.link.wait(0.2):
                self._drain()
        self._wall0, self._t_wall0 = time.monotonic(), self.t_s
        while not should_stop():
            if duration_s is not None and self.t_s >= duration_s - 0.5 / self.rate_hz:
                break
            locked = self.lockstep and self._locked
            if not locked:
                self._drain()  # real time: input acts as soon as it arrives
            self._step()
            frame_end = self.lockstep and self.steps % self.frame_steps == 0
            # Locked, a frame's messages (each stamped with its own instant) go out in
            # one datagram with the frame's TIMESYNC request; else one per instant.
            self.link.begin_batch()
            sent = self._emit_due()
            if frame_end:
                self.link.send("timesync", tc1=0, ts1=self._t_ns())
            if frame_end or not locked:
                self.link.end_batch()
            if sent and self.truth is not None and (frame_end or not locked):
                self.truth.flush()
            self._keep_time(frame_end, should_stop)

    def _keep_time(self, frame_end: bool, should_stop: Callable[[], bool]) -> None:
        """Pace to the wall clock, or hold at a frame end for the lockstep echo."""
        if not self.lockstep:
            self._pace(self.speedup, should_stop)
            return
        if frame_end:
            was_locked = self._locked
            if self._handshake(should_stop):
                return
            if was_locked:  # just lost the peer: free-run in real time from here
                self._wall0, self._t_wall0 = time.monotonic(), self.t_s
        if not self._locked:
            self._pace(1.0, should_stop)
            if self._echoed_ns is not None and self._echoed_ns > self._unlocked_at_ns:
                self._locked = True
                self._status(Severity.INFO, "SITL: lockstep peer back, locked")

    def _step(self) -> None:
        now = self.t_s
        if self.overrides.expire(now):
            self._status(Severity.WARNING, "SITL: RC override timeout, thrusters neutral")
        self.plant.step(self.overrides.pulses_us(self.channels))
        self.steps += 1
        if self.truth is not None:
            self.truth.write((*self.plant.truth_row(), float(self.overrides.stats.accepted)))

    def _pace(self, speed: float, should_stop: Callable[[], bool]) -> None:
        """Wait until wall time reaches simulated time / ``speed``, handling input."""
        target = self._wall0 + (self.t_s - self._t_wall0) / speed
        while not should_stop():
            remaining = target - time.monotonic()
            if remaining <= 0.0:
                return
            if self.link.wait(min(remaining, 0.2)):
                self._drain()

    def _t_ns(self) -> int:
        return self.steps * 1_000_000_000 // int(self.rate_hz)

    def _handshake(self, should_stop: Callable[[], bool]) -> bool:
        """Lockstep: wait for the echo of this frame's TIMESYNC; True when it came.

        Everything the peer sent before the echo is applied here, at the frame end.
        """
        t_ns = self._t_ns()
        if not self._locked:
            return False
        deadline = time.monotonic() + self.lockstep_wait_s
        while not should_stop():
            self._drain()
            if self._echoed_ns == t_ns:
                return True
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                self._locked = False
                # Only an echo newer than any seen so far means the peer is back.
                self._unlocked_at_ns = self._echoed_ns if self._echoed_ns is not None else -1
                self._status(Severity.WARNING, "SITL: lockstep peer silent, free-running")
                return False
            self.link.wait(min(remaining, 0.2), spin_s=LOCKSTEP_SPIN_S)
        return False

    # -------------------------------------------------------------- output
    def _emit_due(self) -> bool:
        sent = False
        state: PlantState | None = None
        for name, every in self.intervals.items():
            if every and self.steps % every == 0:
                # One snapshot of the plant for every stream due at this step.
                state = self.plant.state if state is None else state
                self._emit(name, state)
                sent = True
        if self.t_s >= self._next_stats_s:
            self._next_stats_s += STATS_PERIOD_S
            self._report_bad_input()
        return sent

    def _emit(self, name: str, state: PlantState | None = None) -> None:
        """Send stream ``name`` now, from ``state`` (default: the plant's state now)."""
        state = self.plant.state if state is None else state
        for msg_name, fields in self._emitters[name](self.t_s, state):
            self.link.send(msg_name, **fields)

    @staticmethod
    def _system_time(t: float) -> Message:
        """SYSTEM_TIME, sent beside every message that has no time field of its own."""
        return ("system_time", {"time_unix_usec": 0, "time_boot_ms": encode.time_boot_ms(t)})

    def _heartbeat(self, t: float, _state: PlantState) -> list[Message]:
        return [("heartbeat", encode.heartbeat()), self._system_time(t)]

    def _imu(self, t: float, state: PlantState) -> list[Message]:
        reading = self.sensors.imu(state, self.plant.accel_body_mps2())
        return [("scaled_imu", encode.scaled_imu(t, reading))]

    def _attitude(self, t: float, state: PlantState) -> list[Message]:
        return [("attitude", encode.attitude(t, self.sensors.attitude(state)))]

    def _fix(self, t: float, state: PlantState) -> list[Message]:
        return [("gps_raw_int", encode.gps_raw_int(t, self.sensors.position_fix(state)))]

    def _pressure(self, t: float, state: PlantState) -> list[Message]:
        return [("scaled_pressure", encode.scaled_pressure(t, self.sensors.pressure(state)))]

    def _battery(self, t: float, state: PlantState) -> list[Message]:
        dt = t - self._battery_t_s  # the charge is counted over the real gap
        self._battery_t_s = t
        reading = self.sensors.battery(state, self.plant.total_abs_thrust_n(), dt)
        return [("sys_status", encode.sys_status(reading)), self._system_time(t)]

    def _servo(self, t: float, _state: PlantState) -> list[Message]:
        pulses = dict(zip(self.channels, self.overrides.pulses_us(self.channels), strict=True))
        return [("servo_output_raw", encode.servo_output_raw(t, pulses))]

    @property
    def truth_columns(self) -> tuple[tuple[str, str], ...]:
        """The truth file's columns: the plant's, then the overrides accepted so far
        (when it steps, an override arrived: their rate and gaps, seen by the board)."""
        return (*self.plant.truth_columns, ("overrides", "-"))

    def _truth(self, t: float, state: PlantState) -> list[Message]:
        p = self.profile
        return [
            ("sim_state", encode.sim_state(state, p.home_lat_deg, p.home_lon_deg, p.home_alt_m)),
            self._system_time(t),
        ]

    def _status(self, severity: int, text: str) -> None:
        self.link.send("statustext", **encode.statustext(severity, text))

    def _report_bad_input(self) -> None:
        s = self.overrides.stats
        link = self.link.stats
        refused = link.unsigned + link.bad_signature  # signing on: unsigned, forged, replayed
        counts = (
            link.bad_data,
            link.foreign,
            s.wrong_target,
            s.garbage_fields,
            self._ignored,
            refused,
        )
        if counts != self._reported:
            self._reported = counts
            bad, foreign, target, pwm, cmd, sig = counts
            self._status(
                Severity.WARNING,
                f"SITL drop bad={bad} src={foreign} tgt={target} pwm={pwm} cmd={cmd} sig={sig}",
            )

    # --------------------------------------------------------------- input
    def _drain(self) -> None:
        for msg in self.link.receive():
            handler = self._handlers.get(msg.type)
            if handler is None:
                self._ignored += 1
            else:
                handler(msg)

    def _on_override(self, msg: Incoming) -> None:
        self.overrides.handle(msg.fields, self.t_s)

    def _on_timesync(self, msg: Incoming) -> None:
        tc1, ts1 = int(msg.fields.get("tc1", 0)), int(msg.fields.get("ts1", 0))
        if tc1 == 0:  # a request from the peer: answer with our (simulated) clock
            self.link.send("timesync", tc1=self._t_ns(), ts1=ts1)
        elif ts1 > self._t_ns():
            self._ignored += 1  # an "echo" of a time not reached yet answers nothing of ours
        elif self._echoed_ns is None or ts1 > self._echoed_ns:
            self._echoed_ns = ts1  # an older echo after it must not hide this frame's

    def _on_command_long(self, msg: Incoming) -> None:
        f = msg.fields
        if int(f.get("target_system", 0)) not in (0, self.system_id):
            self.overrides.stats.wrong_target += 1
            return
        command = int(f.get("command", -1))
        handler = self._commands.get(command)
        result = MavResult.UNSUPPORTED if handler is None else handler(f)
        if result != MavResult.ACCEPTED:
            self._ignored += 1
        self.link.send(
            "command_ack",
            command=max(0, min(65535, command)),
            result=result,
            progress=0,
            result_param2=0,
            target_system=msg.src_system,
            target_component=msg.src_component,
        )

    @staticmethod
    def _stream_name(msg_id: Any) -> str | None:
        if not isinstance(msg_id, (int, float)) or not math.isfinite(msg_id):
            return None
        return STREAM_BY_ID.get(int(msg_id))

    def _request_message(self, f: dict[str, Any]) -> int:
        """MAV_CMD_REQUEST_MESSAGE: param1 is the message id, sent once now."""
        name = self._stream_name(f.get("param1"))
        if name is None:
            return MavResult.UNSUPPORTED
        self._emit(name)
        return MavResult.ACCEPTED

    def _message_interval(self, f: dict[str, Any]) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval in us."""
        return self._set_interval(f.get("param1"), f.get("param2"))

    def _set_interval(self, msg_id: Any, interval_us: Any) -> int:
        name = self._stream_name(msg_id)
        if name is None:
            return MavResult.UNSUPPORTED
        if not isinstance(interval_us, (int, float)) or not math.isfinite(interval_us):
            return MavResult.DENIED
        if interval_us == -1:
            self.intervals[name] = 0
        elif interval_us == 0:
            self.intervals[name] = self._interval_steps(self._rates()[name])
        elif interval_us > 0:
            self.intervals[name] = max(1, round(interval_us * 1e-6 * self.rate_hz))
        else:
            return MavResult.DENIED
        return MavResult.ACCEPTED
