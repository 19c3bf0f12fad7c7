"""The vehicle description: what a vehicle file (``config/vehicle.toml``) holds, loaded by
:mod:`asr_autopilot.settings.vehicle_file` and shared by the plant and the controller."""

from __future__ import annotations

from dataclasses import dataclass

from asr_autopilot.vehicle.model import ModelParams
from asr_autopilot.vehicle.pwm import PwmMap
from asr_autopilot.vehicle.thrusters import ThrusterSpec


@dataclass(frozen=True)
class VehicleConfig:
    """What the vehicle is: model (eq. 7), jets, and their PWM curve."""

    model: ModelParams
    thrusters: tuple[ThrusterSpec, ...]
    pwm: PwmMap
    source: str
