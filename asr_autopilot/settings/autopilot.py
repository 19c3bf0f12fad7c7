"""The autopilot process's configuration: ``config/autopilot.toml``.

One file names the controller preset it flies (``controller = "asr.toml"``, relative to
it; the preset names the vehicle file), optionally the sensor profile of its board
(``sensors = "pool"``: the profile's fix sigma, pressure noise, water density and
surface pressure become the ``[ekf]`` and ``[depth]`` defaults, so the estimators
assume the noise the board has, and its home_alt_m the ``[home] alt_m`` default; the
file's own keys still win), and holds what only
the running process needs: link identities, what to read from the vehicle, telemetry
rates, the built-in track, home, the estimator, the depth filter and the failsafes. An
``[mpc]`` table replaces keys of the preset's ``[mpc]`` (the preset file itself is left
as the paper runs use it). Every table is optional; missing keys take the documented defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asr_autopilot.errors import ConfigError
from asr_autopilot.estimation import DepthFilterSettings, EkfSettings
from asr_autopilot.estimation.settings import HomeSettings, VehicleIoSettings
from asr_autopilot.guidance.mission_runner import MissionSettings
from asr_autopilot.guidance.settings import TrackSettings
from asr_autopilot.safety.supervisor import FailsafeSettings
from asr_autopilot.schema import from_table, param
from asr_autopilot.settings.config import ControllerConfig, load_controller, with_settings
from asr_autopilot.settings.files import check_keys, read_toml
from asr_autopilot.settings.locate import find_config
from asr_autopilot.settings.sensor_profile import load_profile
from asr_autopilot.vehicle.sensors import SensorProfile


@dataclass(frozen=True)
class LinkSettings:
    """Who the autopilot is on each link, and when a silent vehicle counts as lost."""

    vehicle_system_id: int = param(
        255,
        unit="-",
        doc="source system id on the vehicle link; ArduSub takes RC overrides only from "
        "its SYSID_MYGCS (default 255)",
        lo=1,
        hi=255,
    )
    vehicle_component_id: int = param(
        191,
        unit="-",
        doc="source component id on the vehicle link (191 = onboard computer)",
        lo=0,
        hi=255,
    )
    vehicle_target_system: int = param(
        0,
        unit="-",
        doc="system id of the I/O board the overrides are for (0 = the first one heard)",
        lo=0,
        hi=255,
    )
    gcs_system_id: int = param(
        1, unit="-", doc="system id the ground station sees this vehicle as", lo=1, hi=255
    )
    gcs_component_id: int = param(
        1, unit="-", doc="component id of the autopilot (1 = MAV_COMP_ID_AUTOPILOT1)", lo=1, hi=255
    )
    vehicle_timeout_s: float = param(
        1.0,
        unit="s",
        doc="wall time without any message from the vehicle before its link counts as down",
        lo=0.0,
        lo_open=True,
        hi=60.0,
    )
    heartbeat_hz: float = param(
        1.0, unit="Hz", doc="HEARTBEAT rate on both links (wall clock)", lo=0.1, hi=50.0
    )
    stream_request_period_s: float = param(
        2.0,
        unit="s",
        doc="wall time between SET_MESSAGE_INTERVAL requests for a sensor stream not yet seen",
        lo=0.1,
        hi=600.0,
    )


@dataclass(frozen=True)
class TelemetrySettings:
    """Default rates of the ground-station streams, on vehicle time (0 = off).

    MAV_CMD_SET_MESSAGE_INTERVAL changes them while the process runs.
    """

    attitude_hz: float = param(10.0, unit="Hz", doc="ATTITUDE", lo=0.0, hi=100.0)
    global_position_hz: float = param(5.0, unit="Hz", doc="GLOBAL_POSITION_INT", lo=0.0, hi=100.0)
    local_position_hz: float = param(10.0, unit="Hz", doc="LOCAL_POSITION_NED", lo=0.0, hi=100.0)
    nav_controller_hz: float = param(10.0, unit="Hz", doc="NAV_CONTROLLER_OUTPUT", lo=0.0, hi=100.0)
    sys_status_hz: float = param(1.0, unit="Hz", doc="SYS_STATUS", lo=0.0, hi=100.0)
    home_position_hz: float = param(0.2, unit="Hz", doc="HOME_POSITION", lo=0.0, hi=100.0)
    servo_output_hz: float = param(
        5.0, unit="Hz", doc="SERVO_OUTPUT_RAW (the pulses commanded)", lo=0.0, hi=100.0
    )
    vfr_hud_hz: float = param(
        4.0,
        unit="Hz",
        doc="VFR_HUD (speeds over ground and through the water, heading, the jets' effort, "
        "altitude, climb)",
        lo=0.0,
        hi=100.0,
    )
    battery_status_hz: float = param(
        1.0, unit="Hz", doc="BATTERY_STATUS (the board's pack)", lo=0.0, hi=100.0
    )
    extended_sys_state_hz: float = param(
        1.0, unit="Hz", doc="EXTENDED_SYS_STATE (under way while armed)", lo=0.0, hi=100.0
    )


@dataclass(frozen=True)
class ManualSettings:
    """The joystick's deadman."""

    timeout_s: float = param(
        0.5,
        unit="s",
        doc="wall time without MANUAL_CONTROL after which MANUAL's jets go neutral",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )


@dataclass(frozen=True)
class AutopilotConfig:
    """Everything ``asr-autopilot`` runs with."""

    controller: ControllerConfig
    links: LinkSettings = field(default_factory=LinkSettings)
    vehicle_io: VehicleIoSettings = field(default_factory=VehicleIoSettings)
    telemetry: TelemetrySettings = field(default_factory=TelemetrySettings)
    track: TrackSettings = field(default_factory=TrackSettings)
    home: HomeSettings = field(default_factory=HomeSettings)
    ekf: EkfSettings = field(default_factory=EkfSettings)
    depth: DepthFilterSettings = field(default_factory=DepthFilterSettings)
    failsafe: FailsafeSettings = field(default_factory=FailsafeSettings)
    mission: MissionSettings = field(default_factory=MissionSettings)
    manual: ManualSettings = field(default_factory=ManualSettings)
    sensors: SensorProfile | None = None
    """The board's sensor profile, if the file names one."""
    source: str = ""


_TABLES: dict[str, type] = {
    "links": LinkSettings,
    "vehicle_io": VehicleIoSettings,
    "telemetry": TelemetrySettings,
    "track": TrackSettings,
    "home": HomeSettings,
    "ekf": EkfSettings,
    "depth": DepthFilterSettings,
    "failsafe": FailsafeSettings,
    "mission": MissionSettings,
    "manual": ManualSettings,
}


def _with_mpc_overrides(
    controller: ControllerConfig, overrides: Any, file: str
) -> ControllerConfig:
    """The controller preset with the keys of this file's [mpc] table replaced."""
    if not isinstance(overrides, dict):
        raise ConfigError(file, "mpc", f"want a table, got {overrides!r}")
    return with_settings(controller, {"mpc": overrides}, file)


def load_flown_controller(path: str | Path) -> ControllerConfig:
    """A controller file, or the controller an autopilot file flies (the preset it
    names with its [mpc] on top): what asr-sim's --config takes."""
    doc = read_toml(Path(path))
    if "controller" in doc:
        return load_autopilot(path).controller
    return load_controller(path)


def load_autopilot(path: str | Path) -> AutopilotConfig:
    """Read and validate an autopilot file and the controller (and vehicle) it names."""
    path = Path(path)
    file = str(path)
    doc = read_toml(path)
    check_keys(doc, {"controller", "sensors", "mpc", *_TABLES}, file)
    ref = doc.get("controller", "asr.toml")
    if not isinstance(ref, str) or not ref.strip():
        raise ConfigError(file, "controller", f"want a file name, got {ref!r}")
    controller_path = find_config(ref, beside=path.parent, referrer=(file, "controller"))
    controller = _with_mpc_overrides(load_controller(controller_path), doc.get("mpc", {}), file)
    sensors = _sensor_profile(doc, path)
    defaults = _sensor_defaults(sensors)
    tables: dict[str, Any] = {}
    for key, cls in _TABLES.items():
        table = doc.get(key, {})
        if isinstance(table, dict):
            table = {**defaults.get(key, {}), **table}
        tables[key] = from_table(cls, table, file, key)
    return AutopilotConfig(controller=controller, sensors=sensors, source=file, **tables)


#: Floors of the noise taken from a profile: a noiseless simulated sensor is still not
#: a perfect one to the estimators (their sigmas must be positive).
_MIN_FIX_SIGMA_M = 0.005
_MIN_PRESSURE_SIGMA_PA = 1.0


def _sensor_profile(doc: dict[str, Any], path: Path) -> SensorProfile | None:
    """The profile the file's ``sensors`` names (beside it, then the search order)."""
    if "sensors" not in doc:
        return None
    ref = doc["sensors"]
    if not isinstance(ref, str) or not ref.strip():
        raise ConfigError(str(path), "sensors", f"want a sensor profile name, got {ref!r}")
    return load_profile(ref, beside=path.parent, referrer=(str(path), "sensors"))


def _sensor_defaults(profile: SensorProfile | None) -> dict[str, dict[str, Any]]:
    """The [home], [ekf] and [depth] keys a sensor profile sets (before the file's own)."""
    if profile is None:
        return {}
    return {
        "home": {"alt_m": profile.home_alt_m},
        "ekf": {"position_sigma_m": max(profile.fix_sigma_m, _MIN_FIX_SIGMA_M)},
        "depth": {
            "pressure_sigma_pa": max(profile.pressure_noise_pa, _MIN_PRESSURE_SIGMA_PA),
            "water_density_kg_m3": profile.water_density_kg_m3,
            "surface_pressure_pa": profile.surface_pressure_pa,
        },
    }
