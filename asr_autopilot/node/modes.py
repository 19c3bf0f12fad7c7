"""The mode service on the GCS link: SET_MODE, MAV_CMD_DO_SET_MODE, the standard modes,
pause and continue, and the mode reported.

:class:`ModeService` selects a mode through the supervisor for whichever message or
command asks (our custom numbers, PX4's encoding, a standard mode; see
:mod:`.standard_modes`), and answers with the outcome: a STATUSTEXT saying why on a
refusal, CURRENT_MODE after a change. MAV_CMD_DO_PAUSE_CONTINUE holds the pose and
remembers the mode paused, which continue selects again; any other selection forgets it.
"""

from __future__ import annotations

import math
from typing import Protocol

from asr_autopilot.io import telemetry
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.io.vehicle_messages import number
from asr_autopilot.mavlink_numbers import MavResult, ModeFlag, Severity
from asr_autopilot.node import standard_modes
from asr_autopilot.safety.supervisor import CommandOutcome, Health, Mode, Supervisor

#: A command's result and what is sent after its COMMAND_ACK.
Answer = tuple[int, list[Message]]


class ModeVehicle(Protocol):
    """What selecting a mode needs of the running node."""

    def health(self) -> Health:
        """A health snapshot at the latest vehicle time."""

    def mission_available(self) -> bool:
        """A mission is loaded, so MISSION can be selected."""


def outcome_answer(outcome: CommandOutcome) -> Answer:
    """A supervisor's outcome as a result and a STATUSTEXT saying it."""
    severity = Severity.INFO if outcome.result is MavResult.ACCEPTED else Severity.WARNING
    return int(outcome.result), [telemetry.statustext(severity, outcome.message)]


class ModeService:
    """Mode selection for the ground station, and the mode it is told is flown."""

    def __init__(self, supervisor: Supervisor, vehicle: ModeVehicle) -> None:
        self.supervisor = supervisor
        self.vehicle = vehicle
        self._paused: Mode | None = None
        """The mode a MAV_CMD_DO_PAUSE_CONTINUE pause left for HOLD (resumed by continue)."""

    def select(self, mode: Mode | None, unknown: MavResult = MavResult.DENIED) -> Answer:
        """Select ``mode``; None (a mode we do not have) is answered with ``unknown``."""
        if mode is None:
            return int(unknown), [
                telemetry.statustext(Severity.WARNING, "Unknown mode: see AVAILABLE_MODES")
            ]
        outcome = self.supervisor.set_mode(
            mode, self.vehicle.health(), self.vehicle.mission_available()
        )
        result, messages = outcome_answer(outcome)
        if outcome.result is MavResult.ACCEPTED:
            messages.append(self.selected())
        return result, messages

    def selected(self) -> Message:
        """A mode was selected (here or by another command, as a "go here"): a pause is
        forgotten. Returns the CURRENT_MODE to send."""
        self._paused = None
        return self.current_mode()

    def current_mode(self) -> Message:
        """CURRENT_MODE now."""
        s = self.supervisor
        return standard_modes.current_mode(s.mode, s.mode_before_failsafe)

    def custom_mode(self, base: float, custom: float) -> Answer:
        """MAV_CMD_DO_SET_MODE and SET_MODE: our custom numbers, or PX4's encoding."""
        if not (math.isfinite(base) and int(base) & ModeFlag.CUSTOM_MODE_ENABLED):
            return int(MavResult.DENIED), [
                telemetry.statustext(Severity.WARNING, "Set mode: use custom modes (base_mode 1)")
            ]
        if not (math.isfinite(custom) and custom == int(custom) and custom >= 0):
            return self.select(None)
        number = int(custom)
        if standard_modes.is_px4_encoded(number):  # a library made for PX4
            return self.select(standard_modes.mode_of_px4(number), MavResult.FAILED)
        return self.select(Mode.from_custom_mode(number))

    def do_set_mode(self, p: dict[str, float]) -> Answer:
        """MAV_CMD_DO_SET_MODE: param1 base mode, param2 custom mode."""
        return self.custom_mode(p["p1"], p["p2"])

    def set_standard_mode(self, p: dict[str, float]) -> Answer:
        """MAV_CMD_DO_SET_STANDARD_MODE: one we do not fly is FAILED, as the spec asks."""
        mode = standard_modes.mode_of_standard(p["p1"]) if math.isfinite(p["p1"]) else None
        return self.select(mode, MavResult.FAILED)

    def pause_continue(self, p: dict[str, float]) -> Answer:
        """MAV_CMD_DO_PAUSE_CONTINUE: param1 0 holds the pose (the mission keeps its
        place), 1 goes back to the mode paused."""
        s = self.supervisor
        if p["p1"] == 0.0:
            if s.mode not in (Mode.MISSION, Mode.GUIDED, Mode.RTL, Mode.TRACK):
                return int(MavResult.DENIED), [
                    telemetry.statustext(
                        Severity.WARNING, f"Pause: nothing to pause in {s.mode.name}"
                    )
                ]
            paused = s.mode
            result, messages = self.select(Mode.HOLD)
            if result == int(MavResult.ACCEPTED):
                self._paused = paused
            return result, messages
        if p["p1"] == 1.0:
            if self._paused is None or s.mode is not Mode.HOLD:
                return int(MavResult.DENIED), [
                    telemetry.statustext(Severity.WARNING, "Continue: nothing paused")
                ]
            return self.select(self._paused)
        return int(MavResult.DENIED), [
            telemetry.statustext(Severity.WARNING, "Pause/continue: param1 must be 0 or 1")
        ]

    def set_mode_message(self, msg: Incoming) -> list[Message]:
        """SET_MODE (no COMMAND_ACK: only the STATUSTEXT and CURRENT_MODE)."""
        f = msg.fields
        _result, extra = self.custom_mode(number(f.get("base_mode")), number(f.get("custom_mode")))
        return extra
