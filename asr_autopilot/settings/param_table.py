"""The autopilot's MAVLink parameters: MPC, adaptive Q, EKF, failsafes and the track.

The MPC_*, ADPT_* and EKF_* names come from :mod:`asr_autopilot.settings.params`; this adds the
failsafe (FS_*, ARM_*) and guidance (TRK_*) ones and builds the store from a loaded
:class:`~asr_autopilot.settings.autopilot.AutopilotConfig`: the config's values are the
defaults a ground station sees, and values set over MAVLink persist in a JSON file.
"""

from __future__ import annotations

from pathlib import Path

from asr_autopilot.guidance.settings import GuidanceSettings, TrackSettings
from asr_autopilot.safety.supervisor import FailsafeSettings
from asr_autopilot.settings.autopilot import AutopilotConfig
from asr_autopilot.settings.params import (
    DEFAULT_REFS,
    DEFAULT_SECTIONS,
    ParamRef,
    ParamStore,
    specs_for,
)

NODE_REFS: tuple[ParamRef, ...] = (
    ParamRef("FS_GCS_TMO", "failsafe", "gcs_timeout_s"),
    ParamRef("FS_GCS_ACT", "failsafe", "gcs_action"),
    ParamRef("FS_SNS_TMO", "failsafe", "sensor_timeout_s"),
    ParamRef("FS_POS_SD_MAX", "failsafe", "position_sigma_max_m"),
    ParamRef("FS_POS_ACT", "failsafe", "position_action"),
    ParamRef("FS_SOLV_MAX", "failsafe", "solver_failures_max"),
    ParamRef("FS_SOLV_ACT", "failsafe", "solver_action"),
    ParamRef("FS_FENCE_R", "failsafe", "geofence_radius_m"),
    ParamRef("FS_FENCE_ACT", "failsafe", "geofence_action"),
    ParamRef("FS_DEPTH_MAX", "failsafe", "max_depth_m"),
    ParamRef("FS_DEPTH_ACT", "failsafe", "depth_action"),
    ParamRef("FS_BATT_CELLS", "failsafe", "battery_cells"),
    ParamRef("FS_BATT_CELL_V", "failsafe", "battery_min_cell_v"),
    ParamRef("FS_BATT_PCT", "failsafe", "battery_min_remaining_pct"),
    ParamRef("FS_BATT_ACT", "failsafe", "battery_action"),
    ParamRef("FS_JET_TMO", "failsafe", "thruster_timeout_s"),
    ParamRef("FS_JET_TOL", "failsafe", "thruster_tolerance_us"),
    ParamRef("FS_JET_ACT", "failsafe", "thruster_action"),
    ParamRef("FS_CLR_MARGIN", "failsafe", "clear_margin"),
    ParamRef("FS_CLR_TIME", "failsafe", "clear_after_s"),
    ParamRef("ARM_EKF_REQ", "failsafe", "require_ekf_converged"),
    ParamRef("ARM_SNS_FRESH", "failsafe", "sensor_fresh_s"),
    ParamRef("TRK_PATH", "track", "path"),
    ParamRef("TRK_SPEED", "guidance", "cruise_speed_m_s"),
    ParamRef("TRK_CORNER_R", "guidance", "corner_radius_m"),
)
"""Failsafe, arming and guidance parameters."""

NODE_SECTIONS: dict[str, type] = {
    **DEFAULT_SECTIONS,
    "failsafe": FailsafeSettings,
    "guidance": GuidanceSettings,
    "track": TrackSettings,
}


def make_store(config: AutopilotConfig, persist_path: Path | None) -> ParamStore:
    """The parameter store of ``config``, with values set earlier loaded from ``persist_path``."""
    c = config.controller
    settings = {
        "mpc": c.mpc,
        "adaptive": c.adaptive,
        "ekf": config.ekf,
        "failsafe": config.failsafe,
        "guidance": c.guidance,
        "track": config.track,
    }
    specs = specs_for(NODE_SECTIONS, (*DEFAULT_REFS, *NODE_REFS))
    return ParamStore(settings, specs, persist_path=persist_path)
