"""The node's parts, each built by one small function from the configuration and the
parameter store: what :class:`~.node.Node` is made of, in the order it wires them.

The control chain (:func:`control_chain`) and the modes' shared settings
(:func:`mode_context`) are built from the parameters, which a PARAM_SET changes later
(:class:`~.param_wiring.ParamWiring` reconfigures them); the rest from the
configuration file.
"""

from __future__ import annotations

from pathlib import Path

from asr_autopilot.control.chain import ControlChain
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.guidance.modes import ModeContext, ModeTable
from asr_autopilot.node.manual import ManualControl
from asr_autopilot.node.missions import Missions
from asr_autopilot.safety.supervisor import Supervisor
from asr_autopilot.settings.autopilot import AutopilotConfig
from asr_autopilot.settings.params import ParamStore

#: AUTOPILOT_VERSION's uid: "asr-auto" in ASCII.
UID = int.from_bytes(b"asr-auto", "big")


def navigator(config: AutopilotConfig, params: ParamStore) -> Navigator:
    """The estimator (EKF and depth filter) and home."""
    c = config.controller
    return Navigator(
        c.vehicle.model, params.settings("ekf"), config.depth, config.vehicle_io, config.home
    )


def control_chain(config: AutopilotConfig, params: ParamStore) -> ControlChain:
    """MPC -> allocation -> PWM, from the parameters in force."""
    return ControlChain(
        config.controller.vehicle,
        params.settings("mpc"),
        params.settings("adaptive"),
        params.settings("ekf").sway_model(),
    )


def mode_context(config: AutopilotConfig, params: ParamStore) -> ModeContext:
    """What every mode reads: guidance and track settings, T and the horizon Np."""
    return ModeContext(
        params.settings("guidance"),
        params.settings("track"),
        config.controller.mpc.dt_s,
        params.settings("mpc").prediction_horizon,
    )


def missions(
    config: AutopilotConfig, mission_path: Path | None, nav: Navigator, supervisor: Supervisor
) -> Missions:
    """The mission in force and its transfers; uploads are measured from home, within
    the geofence radius ([mission])."""
    links = config.links
    out = Missions(mission_path, config.mission, links.gcs_system_id, links.gcs_component_id)
    out.measure_from(lambda: nav.home, lambda: supervisor.settings.geofence_radius_m)
    return out


def mode_table(context: ModeContext, missions: Missions, nav: Navigator) -> ModeTable:
    """Every mode's room; MISSION flies ``missions``' items about ``nav``'s home and is
    restarted by it."""

    def home() -> tuple[float, float] | None:
        h = nav.home
        return None if h is None else (h.lat_deg, h.lon_deg)

    table = ModeTable(context, missions, home, missions.settings)
    missions.flight = table.mission
    return table


def manual_control(config: AutopilotConfig) -> ManualControl:
    """MANUAL's joystick, scaled to the MPC's input box."""
    mpc = config.controller.mpc
    return ManualControl(config.manual, mpc.tau_min, mpc.tau_max, config.links.gcs_system_id)
