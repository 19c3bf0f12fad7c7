"""Loading a vehicle file (``config/vehicle.toml``) into a validated
:class:`~asr_autopilot.vehicle.config.VehicleConfig`: the model parameters of eq. 7, the
thrusters and the PWM map. The SITL plant and the controller read the same file, so
plant and allocator agree on the geometry; this loader imports only ``vehicle/``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from asr_autopilot.errors import ConfigError
from asr_autopilot.schema import from_table
from asr_autopilot.settings.files import check_keys, read_toml
from asr_autopilot.settings.locate import find_config
from asr_autopilot.vehicle.config import VehicleConfig
from asr_autopilot.vehicle.model import ModelParams
from asr_autopilot.vehicle.pwm import PwmMap
from asr_autopilot.vehicle.thrusters import ThrusterSpec, checked_effectiveness


def load_vehicle(path: str | Path) -> VehicleConfig:
    """Read and validate a vehicle file."""
    path = Path(path)
    file = str(path)
    doc = read_toml(path)
    check_keys(doc, {"model", "thrusters", "pwm"}, file, "")
    model = from_table(ModelParams, doc.get("model", {}), file, "model")
    pwm = from_table(PwmMap, doc.get("pwm", {}), file, "pwm")
    raw = doc.get("thrusters")
    if not isinstance(raw, list) or not raw:
        raise ConfigError(file, "thrusters", "want an array of [[thrusters]] tables, at least one")
    thrusters = tuple(
        from_table(ThrusterSpec, t, file, f"thrusters[{i}]") for i, t in enumerate(raw)
    )
    channels = [t.channel for t in thrusters]
    if len(set(channels)) != len(channels):
        raise ConfigError(file, "thrusters.channel", f"channels must differ, got {channels}")
    try:
        checked_effectiveness(thrusters)
    except ValueError as err:
        raise ConfigError(file, "thrusters", str(err)) from None
    return VehicleConfig(model=model, thrusters=thrusters, pwm=pwm, source=file)


def vehicle_file(doc: Mapping[str, Any], path: Path) -> Path:
    """The vehicle file a controller or SITL file names (``vehicle = ...``): beside it,
    else in the search order of :mod:`asr_autopilot.settings.locate`."""
    ref = doc.get("vehicle", "vehicle.toml")
    if not isinstance(ref, str) or not ref.strip():
        raise ConfigError(str(path), "vehicle", f"want a file name, got {ref!r}")
    return find_config(ref, beside=path.parent, referrer=(str(path), "vehicle"))
