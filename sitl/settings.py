"""Settings of the SITL plant, its sensors and its battery, loaded from TOML.

Two kinds of file:

* ``config/sitl.toml``: the vehicle file it simulates (``vehicle = "vehicle.toml"``,
  relative to the file) and the tables ``[plant]``, ``[physics]``, ``[override]`` and
  ``[battery]``, loaded by :func:`load_sitl` into a :class:`SitlConfig`.
* a sensor profile, ``config/sensors/<name>.toml``, loaded by :func:`load_profile` into a
  :class:`SensorProfile` (:mod:`asr_autopilot.settings.sensor_profile`: the autopilot
  reads the same file for its sensors' noise).

Every setting carries its unit, meaning and range (:func:`asr_autopilot.schema.param`);
an unknown key, a wrong type or a value out of range is a
:class:`~asr_autopilot.errors.ConfigError` naming the file, the key and the range.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from asr_autopilot.errors import ConfigError, SettingError
from asr_autopilot.schema import from_table, param, to_table
from asr_autopilot.settings.files import check_keys, read_toml
from asr_autopilot.settings.sensor_profile import SHIPPED_PROFILES, load_profile, profile_path
from asr_autopilot.settings.vehicle_file import load_vehicle, vehicle_file
from asr_autopilot.vehicle.config import VehicleConfig
from asr_autopilot.vehicle.plant import PlantSettings  # re-exported: the SITL's plant
from asr_autopilot.vehicle.sensors import SensorProfile

__all__ = [
    "SHIPPED_PROFILES",
    "BatterySettings",
    "LockstepSettings",
    "OverrideSettings",
    "PhysicsSettings",
    "PlantSettings",
    "SensorProfile",
    "SitlConfig",
    "load_profile",
    "load_sitl",
    "profile_path",
    "with_battery_cells",
]


@dataclass(frozen=True)
class PhysicsSettings:
    """The plant's integrator."""

    rate_hz: int = param(200, unit="Hz", doc="RK4 steps per simulated second", lo=100, hi=2000)


@dataclass(frozen=True)
class OverrideSettings:
    """How RC_CHANNELS_OVERRIDE pulses are accepted (ArduPilot's RC_OVERRIDE_TIME)."""

    timeout_s: float = param(
        1.0,
        unit="s",
        doc="without a fresh override for this long every jet goes to neutral",
        lo=0.0,
        lo_open=True,
        hi=60.0,
    )
    plausible_min_us: int = param(
        800, unit="us", doc="shorter pulses are garbage and ignored", lo=0, hi=1500
    )
    plausible_max_us: int = param(
        2200, unit="us", doc="longer pulses are garbage and ignored", lo=1500, hi=3000
    )

    def __post_init__(self) -> None:
        if self.plausible_min_us >= self.plausible_max_us:
            raise SettingError("plausible_min_us", "want plausible_min_us < plausible_max_us")


@dataclass(frozen=True)
class LockstepSettings:
    """The lockstep handshake (see sitl/server.py)."""

    frame_s: float = param(
        0.05,
        unit="s",
        doc="simulated time between two handshakes; input is applied only at them",
        lo=0.0,
        lo_open=True,
        hi=1.0,
    )
    wait_s: float = param(
        2.0,
        unit="s",
        doc="wall time to wait for the echo before free-running in real time",
        lo=0.01,
        hi=600.0,
    )


@dataclass(frozen=True)
class BatterySettings:
    """The battery: a pack of ``cells`` in series, its open-circuit voltage linear in
    charge from ``cells`` x the full cell voltage to ``cells`` x the empty one, sagging
    over an internal resistance. 4 cells is the robot's 4S pack; 3 is ArduSub SITL's."""

    cells: int = param(4, unit="cells", doc="cells in series (3S, 4S, ...)", lo=1, hi=24)
    full_cell_voltage_v: float = param(
        4.2,
        unit="V",
        doc="open-circuit voltage of a cell when full (Li-ion/LiPo: 4.2, LiHV: 4.35)",
        lo=0.0,
        lo_open=True,
        hi=5.0,
    )
    empty_cell_voltage_v: float = param(
        3.3, unit="V", doc="open-circuit voltage of a cell when empty", lo=0.0, lo_open=True, hi=5.0
    )
    capacity_ah: float = param(
        5.0, unit="A h", doc="usable charge from full to empty", lo=0.0, lo_open=True, hi=1e3
    )
    internal_resistance_ohm: float = param(
        0.05, unit="ohm", doc="series resistance: voltage drop per ampere drawn", lo=0.0, hi=10.0
    )
    idle_current_a: float = param(
        0.5,
        unit="A",
        doc="current drawn by the electronics with the jets stopped",
        lo=0.0,
        hi=100.0,
    )
    amps_per_newton: float = param(
        2.0,
        unit="A/N",
        doc="current per newton of |thrust| summed over the jets",
        lo=0.0,
        hi=100.0,
    )

    def __post_init__(self) -> None:
        if self.empty_cell_voltage_v >= self.full_cell_voltage_v:
            raise SettingError(
                "empty_cell_voltage_v", "want empty_cell_voltage_v < full_cell_voltage_v"
            )

    @property
    def full_voltage_v(self) -> float:
        """Open-circuit voltage of the pack when full, V."""
        return self.cells * self.full_cell_voltage_v

    @property
    def empty_voltage_v(self) -> float:
        """Open-circuit voltage of the pack when empty, V."""
        return self.cells * self.empty_cell_voltage_v


@dataclass(frozen=True)
class SitlConfig:
    """Everything the simulated robot needs: the vehicle it is and how it deviates."""

    vehicle: VehicleConfig
    plant: PlantSettings
    physics: PhysicsSettings
    override: OverrideSettings
    battery: BatterySettings
    source: str
    lockstep: LockstepSettings = LockstepSettings()


def load_sitl(path: str | Path) -> SitlConfig:
    """Read and validate a SITL file and the vehicle file it names."""
    path = Path(path)
    file = str(path)
    doc = read_toml(path)
    check_keys(doc, {"vehicle", "plant", "physics", "override", "battery", "lockstep"}, file)
    physics = from_table(PhysicsSettings, doc.get("physics", {}), file, "physics")
    return SitlConfig(
        vehicle=load_vehicle(vehicle_file(doc, path)),
        plant=from_table(PlantSettings, doc.get("plant", {}), file, "plant"),
        physics=physics,
        override=from_table(OverrideSettings, doc.get("override", {}), file, "override"),
        battery=from_table(BatterySettings, doc.get("battery", {}), file, "battery"),
        source=file,
        lockstep=_lockstep(doc, file, physics),
    )


def with_battery_cells(config: SitlConfig, cells: int) -> SitlConfig:
    """``config`` with a pack of ``cells`` (asr-sitl --battery-cells), range-checked."""
    table = {**to_table(config.battery), "cells": cells}
    battery = from_table(BatterySettings, table, "--battery-cells", "battery")
    return dataclasses.replace(config, battery=battery)


def _lockstep(doc: dict[str, Any], file: str, physics: PhysicsSettings) -> LockstepSettings:
    settings = from_table(LockstepSettings, doc.get("lockstep", {}), file, "lockstep")
    steps = settings.frame_s * physics.rate_hz
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise ConfigError(
            file,
            "lockstep.frame_s",
            f"{settings.frame_s} s is not a whole number of {physics.rate_hz} Hz physics steps",
        )
    return settings
