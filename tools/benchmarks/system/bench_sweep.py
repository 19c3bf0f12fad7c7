#!/usr/bin/env python3
"""What asr-sweep's parallelism buys, and what a run costs beyond its flight.

    python tools/benchmarks/system/bench_sweep.py [--runs N] [--no-ray] [--json] [--baseline REV]

One small SITL spec (the paper's line y = 3 as a waypoint mission, seeds 1 to N, the
shipped autopilot and SITL files) flown four ways in one run of this tool:

* the baseline: the same N flights one after another in this process
  (:func:`asr_autopilot.sweep.sitl_runner.run_sitl`, what a worker does), no sweep;
* ``asr-sweep --workers 1``, ``--workers 2`` and ``--ray local`` (skipped with
  ``--no-ray`` or without the ray extra), each a fresh sweep into its own folder.

Prints one JSON object (``--json``) or a table: runs per minute of each (wall time of
the whole asr-sweep process, start-up included), the 2-worker rate over the 1-worker
rate, and ``overhead_s_per_run`` = (the 1-worker sweep's wall time - the baseline's) / N:
what the worker process, its imports and the table cost each run. ``--baseline REV``
runs the same at REV too (:mod:`asr_autopilot.sim.baseline`) and prints both and the ratios
(the direct runs here are this tool's "baseline" flights, not a revision).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from asr_autopilot.sim import baseline
from asr_autopilot.sim.provenance import source_commit
from asr_autopilot.sweep.plan import plan, resolve
from asr_autopilot.sweep.sitl_runner import run_sitl
from asr_autopilot.sweep.spec import load_spec

ROOT = Path(__file__).resolve().parents[3]

SPEC = """
name = "bench"
runner = "sitl"
timeout_s = 240
[axes]
scenario = ["line-y3"]
seed = {{from = 1, to = {runs}}}
"""


def _sweep(spec: Path, out: Path, *how: str) -> float:
    """Wall seconds of one asr-sweep process; raises if it failed or a run failed."""
    started = time.monotonic()
    cmd = [sys.executable, "-m", "asr_autopilot.cli.sweep", str(spec), "--out", str(out)]
    proc = subprocess.run(
        [*cmd, "--no-figures", *how],
        capture_output=True,
        text=True,
        check=False,
    )
    wall_s = time.monotonic() - started
    if proc.returncode != 0 or " 0 failed" not in proc.stderr:
        raise SystemExit(f"bench_sweep: asr-sweep {' '.join(how)} failed:\n{proc.stderr}")
    return wall_s


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=4, help="SITL runs per sweep (default 4)")
    p.add_argument("--no-ray", action="store_true", help="leave out the local Ray")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    baseline.add_baseline_argument(p)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        folder = Path(tmp)
        spec_path = folder / "spec.toml"
        spec_path.write_text(SPEC.format(runs=args.runs), encoding="utf-8")
        spec = load_spec(spec_path)
        started = time.monotonic()
        for run in plan(spec):
            run_sitl(spec, resolve(spec, run), folder / "direct" / run.run_id)
        direct_s = time.monotonic() - started
        w1 = _sweep(spec_path, folder / "w1", "--workers", "1")
        w2 = _sweep(spec_path, folder / "w2", "--workers", "2")
        ray = None
        if not args.no_ray and importlib.util.find_spec("ray") is not None:
            ray = _sweep(spec_path, folder / "ray", "--ray", "local")
    n = args.runs

    def rate(wall_s: float | None) -> float | None:
        return None if wall_s is None else round(60.0 * n / wall_s, 2)

    result = {
        "runs": n,
        "commit": source_commit(ROOT),
        "direct_runs_per_min": rate(direct_s),
        "workers_1_runs_per_min": rate(w1),
        "workers_2_runs_per_min": rate(w2),
        "ray_local_runs_per_min": rate(ray),
        "workers_2_over_1": round(w1 / w2, 3),
        "overhead_s_per_run": round((w1 - direct_s) / n, 3),
    }
    if args.baseline is not None:
        baseline.report(result, args.baseline, Path(__file__), argv, args.json)
    elif args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:<24} {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
