"""tools/benchmarks/micro/: bench_mpc.py and bench_chain.py run, report their fields,
and the paths they compare agree.

Only correctness is asserted here; the speed figures are for the README, measured by
running the tool, never in a timed test.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def _run_tool(script: str, *args: str) -> dict[str, Any]:
    """Run tools/<script> with ``args`` (one of them --json) and return its JSON report."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "benchmarks" / "micro" / script), *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    report: dict[str, Any] = json.loads(proc.stdout)
    return report


def test_bench_reports_json_and_the_baseline_solves_the_same_qp() -> None:
    report = _run_tool("bench_mpc.py", "--json", "--steps", "120", "--baseline-steps", "40")
    assert set(report) >= {"median_us", "p99_us", "baseline_median_us", "ratio"}
    assert report["median_us"] > 0 and report["baseline_median_us"] > 0
    assert report["ratio"] == report["baseline_median_us"] / report["median_same_steps_us"]
    # Same QP, same tolerances: the commands differ by solver tolerance only.
    assert report["max_command_difference"] < 5e-3


def test_fast_and_textbook_controllers_agree_when_solved_tightly() -> None:
    # The fast formulation (in-place updates, speed rows at steps 1..Nc and Np only) and
    # the loop-by-loop textbook one (speed rows at every step) are the same QP: solved
    # to 1e-10, their commands agree to 1e-6 N along a closed-loop run.
    report = _run_tool(
        "bench_mpc.py",
        "--json",
        "--steps",
        "60",
        "--baseline-steps",
        "60",
        "--eps",
        "1e-10",
        "--agree",
        "1e-6",
    )
    assert report["max_command_difference"] < 1e-6


def test_bench_reports_the_flown_preset_with_its_parts_and_counters() -> None:
    report = _run_tool(
        "bench_mpc.py", "--json", "--preset", "flown", "--steps", "60", "--baseline-steps", "20"
    )
    assert (report["preset"], report["solver"], report["steps"]) == ("flown", "daqp", 120)
    assert (report["fallbacks"], report["max_iter_hits"], report["clip_count"]) == (0, 0, 0)
    parts = report["parts_median_us"]
    assert set(parts) == {"prepare_us", "prediction_us", "qp_build_us", "solve_us", "rest_us"}
    assert all(v > 0 for v in parts.values()), parts
    assert report["counters"]["solved"] == 120


def test_bench_chain_reports_the_float_path_equal_to_the_reference() -> None:
    """tools/benchmarks/micro/bench_chain.py: allocation + PWM on the float path give the
    same pulses and the same applied wrench as the vectorised reference, flown and saturating."""
    report = _run_tool(
        "bench_chain.py", "--json", "--steps", "200", "--random", "200", "--seed", "14"
    )
    assert report["jets"] == 4
    assert (report["pulse_mismatches"], report["applied_wrench_bit_equal"]) == (0, True)
    assert report["random_saturated"] > 0  # the saturating branch ran
    for part in ("alloc_pwm", "alloc_pwm_saturating", "chain_after_mpc"):
        timing = report[part]
        assert timing["fast_median_us"] > 0 and timing["reference_median_us"] > 0, timing
