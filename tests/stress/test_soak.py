"""A bounded soak in lockstep: missions flown and restarted for a stretch of simulated
time by tools/scripts/soak.py (real processes on 127.0.0.1, the autopilot recording with
``--rrd``), with the autopilot's memory flat, its CPU per simulated second steady and
its tracking as good at the end as at the start.

``ASR_SOAK_SIM_MINUTES`` sets the length (default 8 simulated minutes, under a minute
of wall time on a shared 2-core machine, where the stack runs 12-18x real time with
the recording on); ``python tools/scripts/soak.py --sim-minutes 480`` is the long run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from asr_autopilot.io import telemetry
from sitl import encode

ROOT = Path(__file__).resolve().parents[2]
SIM_MINUTES = float(os.environ.get("ASR_SOAK_SIM_MINUTES", "8"))
WINDOW_S = 30.0
LAPS_PER_MISSION = 3
RSS_GROWTH_MAX_MIB = 2.0
"""After the first minute the autopilot's RSS settles within about a MiB (0.3-1.1 MiB
over 30 simulated minutes measured); the recording's footer manifest, the one growth
found, added 0.45 MiB per simulated minute (3.6 MiB over this run), beyond it."""
CPU_RATIO_MAX = 1.5
"""Median CPU per simulated second of the last third of the windows over the first
third: a step that slowed down as the run went on (a list scanned every step, a
solver that stops warm-starting) shows as a steady climb; the windows' own spread on
this shared machine is about +-20 %."""
XTE_RATIO_MAX = 1.5
XTE_SLACK_M = 0.01
XTE_WORST_M = 0.15


def test_missions_for_minutes_keep_memory_flat_cpu_steady_and_tracking_good(
    tmp_path: Path,
) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "tools" / "scripts" / "soak.py"),
            "--sim-minutes",
            str(SIM_MINUTES),
            "--window-s",
            str(WINDOW_S),
            "--laps-per-mission",
            str(LAPS_PER_MISSION),
            "--workdir",
            str(tmp_path),
            "--json",
        ],
        check=False,
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        timeout=60.0 * SIM_MINUTES + 300.0,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout)
    s = report["summary"]
    windows = report["windows"]
    table = "\n".join(
        f"{w['sim_s'] / 60:6.1f} min {w['rss_mib']:7.1f} MiB {w['cpu_ms_per_sim_s']:6.1f} ms/s"
        for w in windows
    )
    print(table)
    print(json.dumps(s, indent=1))

    # It ran the whole stretch, and the autopilot shut down cleanly at the end.
    assert windows[-1]["sim_s"] >= 60.0 * SIM_MINUTES - WINDOW_S, table
    assert report["autopilot_exit"] == 0

    # The missions kept being flown: each one started, but the last, was completed.
    assert report["missions_completed"] >= max(1, report["missions_started"] - 1), report
    laps_min = int(SIM_MINUTES * 60.0 / 100.0)  # a lap of 16 m at 0.2 m/s is 80-90 s
    assert len(report["laps"]) >= laps_min, f"want >= {laps_min} laps, got {len(report['laps'])}"

    # Memory flat after the warm-up.
    assert s["rss_growth_mib"] < RSS_GROWTH_MAX_MIB, f"RSS grew {s['rss_growth_mib']:.2f} MiB"

    # The CPU per simulated second did not drift up.
    assert s["cpu_ratio"] < CPU_RATIO_MAX, (
        f"CPU {s['cpu_start_ms_per_sim_s']:.1f} -> {s['cpu_end_ms_per_sim_s']:.1f} ms per sim s"
    )

    # Control quality did not degrade: the later laps track as well as the early ones.
    assert s["clean_laps"] >= 3, s
    assert s["xte_end_rms_m"] <= XTE_RATIO_MAX * s["xte_start_rms_m"] + XTE_SLACK_M, s
    assert s["xte_worst_rms_m"] < XTE_WORST_M, s


@pytest.mark.parametrize(
    "t_s", [4294.0, 2**32 / 1e6 - 0.01, 2**32 / 1e6 + 0.01, 4295.0, 8 * 3600.0, 3.7e6]
)
def test_servo_output_raw_packs_however_long_the_flight(t_s: float) -> None:
    """SERVO_OUTPUT_RAW's time_usec is a uint32: the soak and the fuzzing found the
    autopilot dying with a struct.error at 71.6 simulated minutes (2**32 us), or at one
    stamp 43 days ahead, before it was wrapped."""
    mav = mavlink.MAVLink(None)
    _name, fields = telemetry.servo_output_raw(t_s, [1, 2, 3, 4], [1500, 1600, 1400, 1500])
    sitl_fields = encode.servo_output_raw(t_s, {1: 1500, 2: 1600})
    for f in (fields, sitl_fields):
        packed = mav.servo_output_raw_encode(**f).pack(mav)
        decoded = mav.decode(bytearray(packed))
        assert decoded.time_usec == round(t_s * 1e6) % 2**32
