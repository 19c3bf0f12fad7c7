#!/usr/bin/env python3
"""How much faster than real time asr-sitl runs in lockstep with a minimal client.

    python tools/benchmarks/system/bench_sitl.py [--sim-seconds S] [--json] [--baseline REV]

Starts ``asr-sitl --lockstep`` as a process on a free 127.0.0.1 port and answers every
handshake with :class:`sitl.client.SitlClient` (an override and the TIMESYNC echo,
nothing else), for S simulated seconds. The ratio printed is simulated time over wall
time, both measured in this process from the first to the last handshake; ``--json``
prints {"sim_s", "wall_s", "realtime_factor", "handshakes_per_s"}. ``--baseline REV``
runs the same at REV too (:mod:`asr_autopilot.sim.baseline`) and prints both and the ratios.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from asr_autopilot.io.links import free_udp_port
from asr_autopilot.sim import baseline
from asr_autopilot.sim.processes import stop
from asr_autopilot.sim.stack import SitlOptions, udpin, udpout
from sitl.client import SitlClient


def main(argv: list[str] | None = None) -> int:
    """Entry point; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--sim-seconds", type=float, default=60.0)
    parser.add_argument("--json", action="store_true")
    baseline.add_baseline_argument(parser)
    args = parser.parse_args(argv)
    port = free_udp_port()
    proc = subprocess.Popen(SitlOptions(lockstep=True).command(udpin(port)))
    client = SitlClient(udpout(port))
    try:
        client.lockstep(0.1, lambda _t: [1500] * 4)  # connected and locked
        counted = {"n": 0}

        def pulses(_t: float) -> list[int]:
            counted["n"] += 1
            return [1600, 1600, 1500, 1500]

        t0_sim = client.sim_time_ns / 1e9
        t0 = time.perf_counter()
        client.lockstep(t0_sim + args.sim_seconds, pulses, keep_types=frozenset())
        wall = time.perf_counter() - t0
        sim = client.sim_time_ns / 1e9 - t0_sim
    finally:
        client.close()
        stop(proc)
    report = {
        "sim_s": sim,
        "wall_s": wall,
        "realtime_factor": sim / wall,
        "handshakes_per_s": counted["n"] / wall,
    }
    if args.baseline is not None:
        baseline.report(report, args.baseline, Path(__file__), argv, args.json)
    elif args.json:
        print(json.dumps(report))
    else:
        print(f"asr-sitl lockstep, minimal client: {sim:.1f} s simulated in {wall:.2f} s wall")
        print(
            f"  real-time factor: {report['realtime_factor']:.1f}x "
            f"({report['handshakes_per_s']:.0f} handshakes per wall second)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
