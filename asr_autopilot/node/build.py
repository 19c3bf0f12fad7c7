"""The node's parts, each built by one small function from the configuration and the
parameter store: what :class:`~.node.Node` is made of, in the order it wires them.

The control parts (:func:`control_parts`: the chain and the modes' shared settings)
are built from the parameters, which a PARAM_SET changes later
(:class:`~.param_wiring.ParamWiring` reconfigures them); the rest from the
configuration file.
"""

from __future__ import annotations

from dataclasses import dataclass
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


@dataclass(frozen=True)
class ControlParts:
    """The control parts built from the parameters in force: what the node, the
    benchmarks and the tests fly."""

    chain: ControlChain
    """MPC -> allocation -> PWM."""
    modes: ModeContext
    """What every mode reads: guidance and track settings, T and the horizon Np."""


def control_parts(config: AutopilotConfig, params: ParamStore) -> ControlParts:
    """The control chain and the modes' shared settings from ``params`` (the vehicle
    and T from ``config``, which no parameter changes)."""
    mpc = params.settings("mpc")
    chain = ControlChain(
        config.controller.vehicle,
        mpc,
        params.settings("adaptive"),
        params.settings("ekf").sway_model(),
    )
    modes = ModeContext(
        params.settings("guidance"),
        params.settings("track"),
        config.controller.mpc.dt_s,
        mpc.prediction_horizon,
    )
    return ControlParts(chain, modes)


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
