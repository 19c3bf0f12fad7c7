"""``asr-sim``: the paper's cases in offline closed loop, with a metrics table and JSON."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from asr_autopilot.control import kernels
from asr_autopilot.errors import AsrError, UsageError
from asr_autopilot.exits import unix_tool
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES, make_scenario
from asr_autopilot.schema import to_table
from asr_autopilot.settings.autopilot import load_flown_controller
from asr_autopilot.settings.config import preset_path
from asr_autopilot.sim.metrics import format_table
from asr_autopilot.sim.offline import SimResult, simulate
from asr_autopilot.version import add_version_option

#: Longest run asr-sim accepts (s of simulated time): 10 h, 720 000 control steps.
MAX_DURATION_S = 36000.0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="asr-sim",
        description="Simulate one of the paper's trajectory-tracking cases in closed loop "
        "(nonlinear model, RK4, no MAVLink) and print its metrics.",
    )
    add_version_option(p)
    p.add_argument("scenario", choices=SCENARIO_NAMES, help="the paper's case to run")
    p.add_argument("--adaptive", action="store_true", help="adaptive Q (eqs. 14-17)")
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="controller TOML file (default: the paper preset, config/paper.toml), or an "
        "autopilot file: the controller it flies (asr-sweep tune's best.toml)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated time in s (default: the scenario's)",
    )
    p.add_argument(
        "--json",
        type=Path,
        default=None,
        metavar="FILE",
        help="write metrics and the per-step trajectory to FILE",
    )
    return p


def result_to_json(result: SimResult) -> dict[str, Any]:
    """The JSON document of a run (see the README for its fields)."""
    log = result.log
    cfg = result.config
    return {
        "scenario": result.scenario.name,
        "config": {
            "source": cfg.source,
            "vehicle_source": cfg.vehicle.source,
            "mpc": to_table(cfg.mpc),
            "adaptive": to_table(cfg.adaptive),
            "guidance": to_table(cfg.guidance),
            "sim": to_table(cfg.sim),
            "model": to_table(cfg.vehicle.model),
        },
        "metrics": result.metrics,
        "trajectory": {
            "t_s": log.t_s.tolist(),
            "x_m": log.state[:, 0].tolist(),
            "y_m": log.state[:, 1].tolist(),
            "theta_rad": log.state[:, 2].tolist(),
            "u_m_s": log.state[:, 3].tolist(),
            "r_rad_s": log.state[:, 4].tolist(),
            "tau": log.tau.tolist(),
            "ref_x_m": log.reference[:, 0].tolist(),
            "ref_y_m": log.reference[:, 1].tolist(),
        },
    }


@unix_tool("asr-sim")
def main(argv: list[str] | None = None) -> int:
    """Entry point of ``asr-sim``."""
    args = _parser().parse_args(argv)
    if args.duration is not None and not 0.0 < args.duration <= MAX_DURATION_S:
        print(f"asr-sim: --duration must be in (0, {MAX_DURATION_S:g}] s", file=sys.stderr)
        return 2
    try:
        config = load_flown_controller(args.config or preset_path("paper"))
        if args.duration is not None and args.duration < config.mpc.dt_s:
            raise UsageError(
                f"--duration must be at least one control period, {config.mpc.dt_s:g} s"
            )
        config = config.with_adaptive(args.adaptive or config.adaptive.enabled)
        scenario = make_scenario(
            args.scenario,
            speed_m_s=config.guidance.cruise_speed_m_s,
            corner_radius_m=config.guidance.corner_radius_m,
        )
    except (AsrError, ValueError) as err:
        print(f"asr-sim: {err}", file=sys.stderr)
        return 2
    # Compile the MPC's kernels now (25 s on the first run after an install), before the
    # run's output is opened: a Ctrl-C that lands inside the compiler's callbacks is
    # swallowed by ctypes, so the run starts only once they are built.
    kernels.warm_up()
    json_out = None
    if args.json is not None:
        try:  # fail before the run, not after it
            json_out = args.json.open("w", encoding="utf-8")
        except OSError as err:
            print(f"asr-sim: cannot write {args.json}: {err.strerror}", file=sys.stderr)
            return 2
    result = simulate(config, scenario, args.duration)
    q_mode = "adaptive Q" if config.adaptive.enabled else "fixed Q"
    title = f"{scenario.name}: {scenario.description}\n[{config.source}, {q_mode}]"
    print(format_table(result.metrics, title))
    if json_out is not None:
        with json_out:
            json.dump(result_to_json(result), json_out, indent=1)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
