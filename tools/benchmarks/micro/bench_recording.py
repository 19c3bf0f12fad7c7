#!/usr/bin/env python3
"""What the Rerun log costs the control step: the same steps with and without a Recording.

    python tools/benchmarks/micro/bench_recording.py [--steps N] [--rounds R] [--path NAME] [--json]

One step is the node's work for a TRACK step, from the parts the node flies
(``asr_autopilot.node.build.control_parts`` of config/autopilot.toml): the
reference window (TRACK mode), the MPC -> allocation -> PWM chain (ControlChain), the
reference point behind NAV_CONTROLLER_OUTPUT (the path search), the next step's
linearisation (``prepare``) and, in the recorded runs, ``Recording.truth`` (as a SITL's
SIM_STATE) and ``Recording.step`` with a home (so the map is logged too) to an .rrd in
a temporary directory; the close, which writes the footer once, is timed apart. The
loop is closed on the MPC's own model (the next estimate is the first predicted
state), so both runs fly the same states. Links, EKF and telemetry encoding are left
out: they are the same with or without the log, so leaving them out makes the ratio
an upper bound of the node's.

Runs alternate (without, with, without, ...) in one process, R rounds of N steps; the
first 20 steps of each run are a warm-up and not counted. Prints the per-step median
and mean of each and the ratio with/without (the target: at most 1.2).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from asr_autopilot.errors import AsrError
from asr_autopilot.estimation import known_nav_state
from asr_autopilot.estimation.navigator import Home
from asr_autopilot.guidance.modes import TrackMode
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES
from asr_autopilot.io.recording import Recording
from asr_autopilot.node.build import control_parts
from asr_autopilot.node.control_input import control_input
from asr_autopilot.settings.autopilot import AutopilotConfig, load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.param_table import make_store

WARMUP = 20
COV_NE_M2 = np.diag([0.04, 0.09])  # a plausible EKF position covariance, m^2
HOME = Home(lat_deg=47.3977419, lon_deg=8.5455938)  # where the SITL starts
CLOSE_S: list[float] = []  # how long each Recording.close took, s


#: A plausible estimate's 1-sigma position uncertainty, m (the map logs its ellipse).
SIGMAS_M = {"north_sigma_m": 0.2, "east_sigma_m": 0.3, "position_sigma_m": 0.3}


def run(config: AutopilotConfig, path: str, steps: int, rrd: Path | None) -> list[float]:
    """Per-step wall times (s) of ``steps`` TRACK steps, logged to ``rrd`` if given."""
    params = make_store(config, None)
    chosen = params.set("TRK_PATH", SCENARIO_NAMES.index(path))
    if not chosen.accepted:
        raise AsrError(chosen.detail or chosen.message)
    c = config.controller
    parts = control_parts(config, params)
    chain, mpc = parts.chain, params.settings("mpc")
    guidance = TrackMode(parts.modes)
    guidance.start(0.0, known_nav_state(np.zeros(5), **SIGMAS_M))
    recording = None if rrd is None else Recording(c.vehicle, rrd=rrd)
    x = np.zeros(5)
    times: list[float] = []
    for k in range(steps):
        t_s = k * mpc.dt_s
        start = time.perf_counter()
        nav = known_nav_state(x, **SIGMAS_M)
        target = guidance.target(t_s, nav)
        assert target is not None
        command = chain.step(control_input(nav), target.window)
        _ = target.cross_track_m  # NAV_CONTROLLER_OUTPUT's, computed after the override
        if recording is not None:
            recording.truth(nav.north_m, nav.east_m, nav.yaw_rad)  # a SITL's SIM_STATE
            recording.step(t_s, nav, COV_NE_M2, command, target, None, HOME)
        chain.prepare()
        times.append(time.perf_counter() - start)
        assert command.mpc is not None
        x = command.mpc.predicted_states[0]
    if recording is not None:
        start = time.perf_counter()
        recording.close()  # the footer: once per recording, not per step
        CLOSE_S.append(time.perf_counter() - start)
    return times[WARMUP:]


def main(argv: list[str] | None = None) -> int:
    """Entry point: print (or ``--json``) the per-step times and the ratio."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=600, help="steps per run (default 600)")
    p.add_argument("--rounds", type=int, default=3, help="runs of each kind (default 3)")
    p.add_argument("--path", default="line-y3", help="TRACK path (default line-y3)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    config = load_autopilot(config_dir() / "autopilot.toml")
    without: list[float] = []
    with_log: list[float] = []
    rrd_bytes = 0
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            without += run(config, args.path, args.steps, None)
            rrd = Path(tmp) / f"bench{r}.rrd"
            with_log += run(config, args.path, args.steps, rrd)
            rrd_bytes = rrd.stat().st_size
    out = {
        "steps_counted": len(without),
        "without_median_us": 1e6 * statistics.median(without),
        "with_median_us": 1e6 * statistics.median(with_log),
        "without_mean_us": 1e6 * statistics.fmean(without),
        "with_mean_us": 1e6 * statistics.fmean(with_log),
        "rrd_bytes_per_run": rrd_bytes,
        "close_max_s": max(CLOSE_S),
    }
    out["ratio_median"] = out["with_median_us"] / out["without_median_us"]
    out["ratio_mean"] = out["with_mean_us"] / out["without_mean_us"]
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{out['steps_counted']} steps of each, {args.path}")
        print(
            f"without Recording: median {out['without_median_us']:.0f} us, "
            f"mean {out['without_mean_us']:.0f} us per step"
        )
        print(
            f"with Recording:    median {out['with_median_us']:.0f} us, "
            f"mean {out['with_mean_us']:.0f} us per step ({rrd_bytes} B .rrd per run)"
        )
        print(f"ratio with/without: median {out['ratio_median']:.3f}, mean {out['ratio_mean']:.3f}")
        print(f"closing a recording (its footer): at most {out['close_max_s']:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
