"""Loading a *controller* file (``config/paper.toml``, ``config/asr.toml``) into a
validated, frozen :class:`ControllerConfig`: the MPC, adaptive weights, guidance and
offline-simulation settings, and the vehicle file it uses (``vehicle = "vehicle.toml"``,
relative to the controller file; loaded by :mod:`asr_autopilot.settings.vehicle_file`).

Each table's settings class lives beside the code that reads it (``[mpc]`` in
:mod:`asr_autopilot.control.mpc_settings`, ``[adaptive]`` in
:mod:`asr_autopilot.control.adaptive`, ``[guidance]`` in
:mod:`asr_autopilot.guidance.settings`, ``[sim]`` in :mod:`asr_autopilot.vehicle.plant`);
this module only reads the file and assembles them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from asr_autopilot.control.adaptive import AdaptiveSettings
from asr_autopilot.control.allocation import Allocator
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.errors import ConfigError
from asr_autopilot.guidance.settings import GuidanceSettings
from asr_autopilot.schema import from_table, to_table
from asr_autopilot.settings.files import check_keys, read_toml
from asr_autopilot.settings.locate import find_config, packaged_dir
from asr_autopilot.settings.vehicle_file import load_vehicle, vehicle_file
from asr_autopilot.vehicle.config import VehicleConfig
from asr_autopilot.vehicle.plant import SimSettings


def config_dir() -> Path:
    """The folder of the shipped presets (package data; ``config/`` in the repository).

    Programs find a file by name with :func:`asr_autopilot.settings.locate.find_config`,
    which looks in the user's and the system's folders first.
    """
    return packaged_dir()


def preset_path(name: str) -> Path:
    """A controller preset by name, e.g. ``paper`` -> the first ``paper.toml`` of the
    search order (:mod:`asr_autopilot.settings.locate`)."""
    return find_config(f"{name}.toml")


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller and the offline simulation need."""

    mpc: MpcSettings
    adaptive: AdaptiveSettings
    guidance: GuidanceSettings
    sim: SimSettings
    vehicle: VehicleConfig
    source: str

    def with_adaptive(self, enabled: bool) -> ControllerConfig:
        """A copy with adaptive Q switched on or off."""
        return replace(self, adaptive=replace(self.adaptive, enabled=enabled))


def check_input_box(vehicle: VehicleConfig, mpc: MpcSettings, file: str) -> None:
    """Refuse an MPC input box whose corners the vehicle's thrusters cannot produce."""
    ok, corner = Allocator(vehicle.thrusters).wrench_box_is_allocatable(
        np.asarray(mpc.tau_min), np.asarray(mpc.tau_max)
    )
    if not ok:
        raise ConfigError(
            file,
            "mpc.tau_min/tau_max",
            f"the thrusters of {vehicle.source} cannot produce the corner "
            f"F_u = {corner[0]:g} N, F_r = {corner[1]:g} N m of the input box; "
            "shrink the box or use sim.actuator = 'ideal'",
        )


#: A controller file's settings tables (besides ``vehicle``).
CONTROLLER_TABLES: dict[str, type] = {
    "mpc": MpcSettings,
    "adaptive": AdaptiveSettings,
    "guidance": GuidanceSettings,
    "sim": SimSettings,
}


def with_settings(
    config: ControllerConfig, tables: Mapping[str, Mapping[str, Any]], file: str
) -> ControllerConfig:
    """``config`` with the keys of ``tables`` (table -> key -> value) replaced, checked as
    the loader checks a file (``file`` and the key named on a bad value), and the input
    box against the jets when the thrusters act."""
    changes: dict[str, Any] = {
        name: from_table(
            CONTROLLER_TABLES[name], {**to_table(getattr(config, name)), **keys}, file, name
        )
        for name, keys in tables.items()
        if keys
    }
    if not changes:
        return config
    out = replace(config, **changes)
    if out.sim.actuator == "thrusters":
        check_input_box(out.vehicle, out.mpc, file)
    return out


def load_controller(path: str | Path) -> ControllerConfig:
    """Read and validate a controller file and the vehicle file it names."""
    path = Path(path)
    file = str(path)
    doc = read_toml(path)
    check_keys(doc, {"vehicle", "mpc", "adaptive", "guidance", "sim"}, file, "")
    vehicle = load_vehicle(vehicle_file(doc, path))
    mpc = from_table(MpcSettings, doc.get("mpc", {}), file, "mpc")
    adaptive = from_table(AdaptiveSettings, doc.get("adaptive", {}), file, "adaptive")
    guidance = from_table(GuidanceSettings, doc.get("guidance", {}), file, "guidance")
    sim = from_table(SimSettings, doc.get("sim", {}), file, "sim")
    if sim.actuator == "thrusters":
        check_input_box(vehicle, mpc, file)
    return ControllerConfig(
        mpc=mpc, adaptive=adaptive, guidance=guidance, sim=sim, vehicle=vehicle, source=file
    )
