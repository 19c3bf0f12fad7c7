"""A sweep's SITL run: a lockstep asr-sitl and asr-autopilot pair over UDP, flown as
asr-demo flies (:func:`asr_autopilot.sim.flight.fly`), on its own free ports and in its
own folder, with the run's settings written into its own config files:

* ``controller.toml``: the autopilot file's controller preset with the run's adaptive,
  guidance and sim settings;
* ``autopilot.toml``: the spec's autopilot file naming it, the run's ``mpc.*`` settings
  in its ``[mpc]`` (above the preset's, as the autopilot reads them) and its sensor
  profile;
* ``sitl.toml``: the spec's SITL file with the run's plant factors and current.

Its metrics are of the SITL's true track against the path the autopilot flies, from
the moment the robot sets off (:func:`asr_autopilot.sim.figures.track_of`), and the
autopilot's MPC counters (``asr-autopilot --stats``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asr_autopilot.io.truth_file import read_truth
from asr_autopilot.settings.autopilot import AutopilotConfig, load_autopilot
from asr_autopilot.settings.files import read_toml
from asr_autopilot.settings.locate import find_config
from asr_autopilot.settings.toml_write import toml_text
from asr_autopilot.settings.vehicle_file import vehicle_file
from asr_autopilot.sim.figures import metrics, track_of
from asr_autopilot.sim.flight import FlightSetup, fly
from asr_autopilot.sim.waypoint_missions import SCENARIOS, WaypointMission, reference_path
from asr_autopilot.sweep.columns import Metrics
from asr_autopilot.sweep.missions import read_waypoints
from asr_autopilot.sweep.plan import RunSettings
from asr_autopilot.sweep.spec import SweepSpec

DEFAULT_PROFILE = "pool"


@dataclass(frozen=True)
class RunFiles:
    """A SITL run's config files, the autopilot's config as loaded from them, and the
    sensor profile both processes use."""

    autopilot: Path
    config: AutopilotConfig
    sitl: Path
    profile: str


def write_run_files(spec: SweepSpec, settings: RunSettings, folder: Path) -> RunFiles:
    """The run's autopilot and SITL files in ``folder`` (and the controller file the
    first names), checked by the autopilot's loader."""
    base = spec.path.parent
    autopilot_src = find_config(spec.autopilot, beside=base)
    autopilot: dict[str, Any] = read_toml(autopilot_src)
    controller_src = find_config(
        autopilot.get("controller", "asr.toml"),
        beside=autopilot_src.parent,
        referrer=(str(autopilot_src), "controller"),
    )
    controller = read_toml(controller_src)
    controller["vehicle"] = str(vehicle_file(controller, controller_src))
    for table, keys in settings.controller.items():
        target = autopilot if table == "mpc" else controller
        target[table] = {**target.get(table, {}), **keys}
    controller_path = folder / "controller.toml"
    controller_path.write_text(
        toml_text(controller, f"asr-sweep run: {controller_src} with the run's settings"),
        encoding="utf-8",
    )
    autopilot["controller"] = str(controller_path)
    profile = settings.sensors or str(autopilot.get("sensors", DEFAULT_PROFILE))
    autopilot["sensors"] = profile
    autopilot_path = folder / "autopilot.toml"
    autopilot_path.write_text(
        toml_text(autopilot, f"asr-sweep run: {autopilot_src} with the run's settings"),
        encoding="utf-8",
    )
    config = load_autopilot(autopilot_path)  # a setting the files refuse fails here, named
    sitl_src = find_config(spec.sitl, beside=base)
    sitl: dict[str, Any] = read_toml(sitl_src)
    sitl["vehicle"] = str(vehicle_file(sitl, sitl_src))
    sitl["plant"] = {
        **sitl.get("plant", {}),
        **settings.plant,
        "current_north_m_s": settings.current_north_m_s,
        "current_east_m_s": settings.current_east_m_s,
    }
    sitl_path = folder / "sitl.toml"
    sitl_path.write_text(
        toml_text(sitl, f"asr-sweep run: {sitl_src} with the run's plant"), encoding="utf-8"
    )
    return RunFiles(autopilot_path, config, sitl_path, profile)


def mission_for(spec: SweepSpec, settings: RunSettings) -> WaypointMission:
    """The waypoint mission a scenario value names."""
    path = spec.scenario_path(settings.scenario)
    if path is None:
        return SCENARIOS[settings.scenario]
    return read_waypoints(path)


def run_sitl(spec: SweepSpec, settings: RunSettings, folder: Path) -> Metrics:
    """Fly one SITL run in ``folder``; its metrics."""
    folder.mkdir(parents=True, exist_ok=True)
    files = write_run_files(spec, settings, folder)
    config = files.config
    mission = mission_for(spec, settings)
    stats = folder / "stats.json"
    setup = FlightSetup(
        out=folder,
        label="run",
        title=settings.scenario,
        seed=settings.seed,
        sitl_args=("--config", str(files.sitl), "--profile", files.profile),
        autopilot_args=("--config", str(files.autopilot), "--stats", str(stats)),
        rrd=False,
        run_timeout_s=spec.timeout_s,
    )
    truth = read_truth(fly(mission, setup))
    path = reference_path(mission, config.controller.guidance.corner_radius_m)
    track = track_of(truth, path, settings.scenario)
    m = metrics(track)
    counters = json.loads(stats.read_text(encoding="utf-8"))["mpc"]
    thrust = np.concatenate(list(track.thrust_n.values()))
    return {
        "cross_track_rms_converged_m": m["rms_after_m"],
        "cross_track_rms_m": m["rms_m"],
        "cross_track_max_m": float(np.max(np.abs(track.cross_track_m))),
        "converge_time_s": m["converged_at_s"],
        "heading_rms_rad": float(np.sqrt(np.mean(np.square(track.heading_error_rad)))),
        "thrust_rms_n": float(np.sqrt(np.mean(np.square(thrust)))),
        "fallbacks": int(counters["fallbacks"]),
        "solver_failures": int(counters["solver_failures"]),
    }
