#!/usr/bin/env python3
"""The tracking and speed targets measured on the whole stack, as real processes.

    python tools/benchmarks/system/bench_autopilot.py [--seed N] [--quick] [--json] [--verbose]
        [--baseline REV]

Every case starts, through :class:`~asr_autopilot.sim.stack.Stack`, three things on
127.0.0.1 only: ``asr-sitl`` (pool sensor profile, config/sitl.toml: sensor noise and
plant/model mismatch on) with ``--truth``, the ``asr-autopilot`` process
(config/autopilot.toml, a throw-away ``--params`` file) and a
:class:`~asr_autopilot.gcs.groundstation.GroundStation`. The ground station waits for the
autopilot's HEARTBEAT, sets TRK_PATH, retries arming every 0.5 s wall until it is
accepted (the EKF has converged), switches to TRACK and listens until the SITL's
``--duration`` ends. The metrics come from the SITL's truth file: the true position in
the SITL's NED frame, against TRACK's path built as the autopilot builds it (the
config's cruise speed and corner radius). The autopilot's home is the mean of its first
fixes, not the SITL's origin; the offset (the pool profile's fix noise over the fixes
averaged, a few mm) is left in the numbers.

Cases:

* line-y3, lockstep, 60 s of TRACK: cross-track RMS and max after converging (from the
  first truth sample within 0.05 m of the path) and after settling (from the last exit
  from the 0.05 m band on; None if it never settles).
* rectangle, lockstep: cross-track RMS and max over one lap (path length / speed)
  starting at convergence.
* lockstep speed of both runs: simulated seconds (truth t_s from TRACK to the SITL's
  exit) over wall seconds (TRACK accepted to the SITL process gone).
* real time (``--speedup 1``, no lockstep), rectangle: CPU time of the autopilot (and
  of the SITL) over a 15 s wall window after TRACK, from /proc/<pid>/stat.

``--quick``: line 30 s, rectangle 40 s (a partial lap, flagged), no real-time run.
``--json`` prints one JSON object; ``--verbose`` adds the STATUSTEXTs the ground station
heard and the autopilot's warnings, per run. ``--baseline REV`` runs the same at REV too
(:mod:`asr_autopilot.sim.baseline`) and prints both and the ratio of every number. Single
runs, printed as measured. Exit status 0 when every run completed (whether or not the
targets are met), 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import AsrError
from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES, make_scenario
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.settings.autopilot import AutopilotConfig, load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.sim import baseline
from asr_autopilot.sim.metrics import CONVERGED_M, cross_track_m
from asr_autopilot.sim.processes import cpu_ticks, stop
from asr_autopilot.sim.stack import (
    AutopilotOptions,
    ProcessDiedError,
    SitlOptions,
    Stack,
    StackOptions,
)
from sitl.settings import load_profile, load_sitl
from sitl.truth import read_truth

FloatArray = npt.NDArray[np.float64]

TARGET_LINE_RMS_M = 0.03
TARGET_RECT_RMS_M = 0.10
TARGET_LOCKSTEP_X = 20.0
TARGET_CPU_PERCENT = 15.0

#: Simulated time the SITL is given before TRACK starts (autopilot start, EKF
#: convergence, arming retries); what is left over after the window is not used.
PRE_TRACK_BUDGET_S = 30.0
#: Simulated time allowed to converge onto the rectangle before its lap starts.
RECT_CONVERGE_ALLOWANCE_S = 25.0
RECT_MARGIN_S = 5.0
HEARTBEAT_TIMEOUT_S = 30.0
ARM_DEADLINE_S = 60.0
ARM_RETRY_S = 0.5
CPU_WINDOW_S = 15.0
REALTIME_RUN_S = 20.0
KEEP = frozenset(
    {"HEARTBEAT", "COMMAND_ACK", "PARAM_VALUE", "STATUSTEXT", "LOCAL_POSITION_NED", "HOME_POSITION"}
)


class BenchError(AsrError, RuntimeError):
    """A run did not get as far as the measurement."""


class BenchStack(Stack):
    """:class:`~asr_autopilot.sim.stack.Stack` with the pool profile, the shipped
    autopilot config, per-run file names, and the steps of a run."""

    def __init__(self, workdir: Path, sitl: SitlOptions, log_name: str) -> None:
        super().__init__(
            StackOptions(
                logs=workdir,
                sitl=replace(sitl, profile="pool"),
                autopilot=AutopilotOptions(
                    config=config_dir() / "autopilot.toml",
                    params=workdir / f"{log_name}.params.json",
                    mission=workdir / f"{log_name}.mission.json",
                ),
                sitl_log=f"{log_name}.sitl.log",
                autopilot_log=f"{log_name}.autopilot.log",
            )
        )
        self.gcs.keep = lambda m: m.type in KEEP

    def connect_and_track(self, path_name: str) -> tuple[float, float, int]:
        """HEARTBEAT, TRK_PATH, arm (retried), TRACK; (wall, vehicle time, arm attempts)."""
        gs = self.gcs
        self.wait_heartbeat(HEARTBEAT_TIMEOUT_S)
        index = SCENARIO_NAMES.index(path_name)
        got = gs.param_set("TRK_PATH", index)
        if round(got) != index:
            raise BenchError(f"TRK_PATH set to {index} answered {got}")
        deadline = time.monotonic() + ARM_DEADLINE_S
        attempts = 0
        while True:
            self.check_alive()
            attempts += 1
            try:
                result = gs.arm(timeout_s=5.0)
            except TimeoutError:
                result = -1
            if result == 0:
                break
            if time.monotonic() >= deadline:
                raise BenchError(f"arming not accepted within {ARM_DEADLINE_S} s (last {result})")
            gs.spin(ARM_RETRY_S)  # the retry interval, not a synchronisation
        result = gs.set_mode("track")
        if result != 0:
            raise BenchError(f"set_mode(track) answered {result}")
        wall = time.monotonic()
        pos = gs.wait_for("LOCAL_POSITION_NED", 10.0)
        return wall, float(pos.fields["time_boot_ms"]) / 1000.0, attempts

    def wait_sitl_exit(self, timeout_s: float) -> bool:
        """Listen until the SITL exits; SIGTERM it after ``timeout_s``. True: it ended itself."""
        ended = self.gcs.until(
            lambda: self.sitl.poll() is not None, timeout_s, raise_on_timeout=False
        )
        if not ended:
            stop(self.sitl, 30.0)
        return ended

    def home_offset_m(self, sitl_home: tuple[float, float]) -> tuple[float, float] | None:
        """The autopilot's HOME_POSITION in the SITL's NED frame (1e-7 deg quantised)."""
        home = self.gcs.heard.last("HOME_POSITION")
        if home is None:
            return None
        lat = float(home.fields["latitude"]) * 1e-7
        lon = float(home.fields["longitude"]) * 1e-7
        return geodetic_to_ned(lat, lon, sitl_home[0], sitl_home[1])

    def stop_autopilot(self) -> int:
        return stop(self.autopilot, self.options.stop_timeout_s)


@dataclass
class RunRecord:
    """What one run heard and measured."""

    name: str
    statustexts: list[str] = field(default_factory=list)
    autopilot_warnings: list[str] = field(default_factory=list)
    log_tail: list[str] = field(default_factory=list)
    """The last lines of both processes' output (printed if the run fails)."""
    arm_attempts: int = 0
    track_vehicle_s: float | None = None
    details: dict[str, Any] = field(default_factory=dict)


def _texts(heard: list[Incoming]) -> list[str]:
    return [str(m.fields["text"]) for m in heard]


def _tail(path: Path, n: int = 15) -> list[str]:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return []
    return [f"{path.name}: {ln}" for ln in lines[-n:]]


def _log_warnings(path: Path) -> list[str]:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return []
    return [ln for ln in lines if "WARNING" in ln or "ERROR" in ln or "Traceback" in ln]


def _rms(x: FloatArray) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else None


def _max_abs(x: FloatArray) -> float | None:
    return float(np.max(np.abs(x))) if x.size else None


def _lockstep_run(
    config: AutopilotConfig,
    workdir: Path,
    path_name: str,
    track_s: float,
    seed: int,
    record: RunRecord,
) -> tuple[FloatArray, FloatArray, float]:
    """One lockstep run; (t_s since TRACK, cross-track, lockstep factor) of the TRACK part."""
    guidance = config.controller.guidance
    scenario = make_scenario(path_name, guidance.cruise_speed_m_s, guidance.corner_radius_m)
    truth_path = workdir / f"{record.name}.truth.npz"
    duration = PRE_TRACK_BUDGET_S + track_s
    stack = BenchStack(
        workdir,
        SitlOptions(lockstep=True, truth=truth_path, duration_s=duration, seed=seed),
        record.name,
    )
    try:
        wall_track, t_track, record.arm_attempts = stack.connect_and_track(path_name)
        record.track_vehicle_s = t_track
        ap_ticks0 = cpu_ticks(stack.autopilot.pid)
        self0 = resource.getrusage(resource.RUSAGE_SELF)
        if t_track + track_s > duration:
            raise BenchError(
                f"TRACK started at {t_track:.1f} s, too late for {track_s:g} s of TRACK "
                f"in --duration {duration:g}"
            )
        ended = stack.wait_sitl_exit(timeout_s=duration + 60.0)
        wall_exit = time.monotonic()
        self1 = resource.getrusage(resource.RUSAGE_SELF)
        ap_ticks1 = cpu_ticks(stack.autopilot.pid)
        record.details["sitl_ended_by_duration"] = ended
        record.details["sitl_exit_status"] = stack.sitl.returncode
        profile = load_profile("pool")
        offset = stack.home_offset_m((profile.home_lat_deg, profile.home_lon_deg))
        record.details["home_position_offset_m"] = None if offset is None else list(offset)
        record.details["autopilot_exit_status"] = stack.stop_autopilot()
    finally:
        record.statustexts = _texts(stack.gcs.heard.of("STATUSTEXT"))
        stack.close()
        record.autopilot_warnings = _log_warnings(stack.autopilot_log)
        record.log_tail = _tail(stack.sitl_log) + _tail(stack.autopilot_log)
    truth = read_truth(truth_path)
    t = truth["t_s"]
    sim_s = float(t[-1]) - t_track
    wall_s = wall_exit - wall_track
    factor = sim_s / wall_s
    ground_cpu_s = (self1.ru_utime + self1.ru_stime) - (self0.ru_utime + self0.ru_stime)
    record.details.update(
        {
            "autopilot_cpu_percent": 100.0
            * (ap_ticks1 - ap_ticks0)
            / os.sysconf("SC_CLK_TCK")
            / wall_s,
            "ground_station_cpu_percent": 100.0 * ground_cpu_s / wall_s,
            "truth_end_s": float(t[-1]),
            "track_sim_s": sim_s,
            "track_wall_s": wall_s,
            "lockstep_factor": factor,
        }
    )
    keep = (t >= t_track) & (t <= t_track + track_s + 1e-9)
    xte = cross_track_m(scenario.trajectory.path, truth["north_m"][keep], truth["east_m"][keep])
    return t[keep] - t_track, xte, factor


def _first_inside(xte: FloatArray) -> int | None:
    inside = np.flatnonzero(np.abs(xte) < CONVERGED_M)
    return int(inside[0]) if inside.size else None


def _settled_from(xte: FloatArray) -> int | None:
    outside = np.flatnonzero(np.abs(xte) >= CONVERGED_M)
    if not outside.size:
        return 0 if xte.size else None
    k = int(outside[-1]) + 1
    return k if k < xte.size else None


def bench_line(
    config: AutopilotConfig, workdir: Path, track_s: float, seed: int, record: RunRecord
) -> dict[str, Any]:
    t, xte, factor = _lockstep_run(config, workdir, "line-y3", track_s, seed, record)
    k0 = _first_inside(xte)
    ks = _settled_from(xte)
    out: dict[str, Any] = {
        "track_s": track_s,
        "converge_time_s": None if k0 is None else float(t[k0]),
        "rms_after_converging_m": None if k0 is None else _rms(xte[k0:]),
        "max_after_converging_m": None if k0 is None else _max_abs(xte[k0:]),
        "settle_time_s": None if ks is None else float(t[ks]),
        "rms_after_settling_m": None if ks is None else _rms(xte[ks:]),
        "max_after_settling_m": None if ks is None else _max_abs(xte[ks:]),
        "rms_whole_track_m": _rms(xte),
        "lockstep_factor": factor,
    }
    return out


def bench_rectangle(
    config: AutopilotConfig, workdir: Path, seed: int, quick: bool, record: RunRecord
) -> dict[str, Any]:
    guidance = config.controller.guidance
    scenario = make_scenario("rectangle", guidance.cruise_speed_m_s, guidance.corner_radius_m)
    lap_s = scenario.trajectory.path.length_m / guidance.cruise_speed_m_s
    track_s = 40.0 if quick else RECT_CONVERGE_ALLOWANCE_S + lap_s + RECT_MARGIN_S
    t, xte, factor = _lockstep_run(config, workdir, "rectangle", track_s, seed, record)
    k0 = _first_inside(xte)
    out: dict[str, Any] = {
        "track_s": track_s,
        "lap_s": lap_s,
        "lap_length_m": scenario.trajectory.path.length_m,
        "converge_time_s": None if k0 is None else float(t[k0]),
        "lap_covered_s": None,
        "full_lap": False,
        "rms_lap_m": None,
        "max_lap_m": None,
        "lockstep_factor": factor,
    }
    if k0 is not None:
        lap = (t >= t[k0]) & (t <= t[k0] + lap_s)
        covered = float(t[lap][-1] - t[k0])
        out.update(
            {
                "lap_covered_s": covered,
                "full_lap": covered >= lap_s - 0.01,
                "rms_lap_m": _rms(xte[lap]),
                "max_lap_m": _max_abs(xte[lap]),
            }
        )
    return out


def bench_realtime(workdir: Path, seed: int, record: RunRecord) -> dict[str, Any]:
    stack = BenchStack(workdir, SitlOptions(lockstep=False, speedup_x=1.0, seed=seed), record.name)
    try:
        _, record.track_vehicle_s, record.arm_attempts = stack.connect_and_track("rectangle")
        tick = os.sysconf("SC_CLK_TCK")
        ap0, sitl0 = cpu_ticks(stack.autopilot.pid), cpu_ticks(stack.sitl.pid)
        w0 = time.monotonic()
        stack.gcs.spin(CPU_WINDOW_S)  # the measurement window itself
        stack.check_alive()
        ap1, sitl1 = cpu_ticks(stack.autopilot.pid), cpu_ticks(stack.sitl.pid)
        wall = time.monotonic() - w0
        # The rest of the ~20 s of TRACK, so the run ends as it would have.
        stack.gcs.spin(max(0.0, REALTIME_RUN_S - CPU_WINDOW_S))
        state = stack.gcs.heartbeat_state()
        record.statustexts = _texts(stack.gcs.heard.of("STATUSTEXT"))
        record.details["autopilot_exit_status"] = stack.stop_autopilot()
    finally:
        stack.close()
        record.autopilot_warnings = _log_warnings(stack.autopilot_log)
        record.log_tail = _tail(stack.sitl_log) + _tail(stack.autopilot_log)
    out: dict[str, Any] = {
        "window_wall_s": wall,
        "autopilot_cpu_percent": 100.0 * (ap1 - ap0) / tick / wall,
        "sitl_cpu_percent": 100.0 * (sitl1 - sitl0) / tick / wall,
        "clock_ticks_per_s": tick,
        "armed_at_end": None if state is None else state[0],
        "custom_mode_at_end": None if state is None else state[1],
    }
    return out


def _fmt(value: float | None, spec: str, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "None"
    return f"{value:{spec}}{unit}"


def _verdict(value: float | None, limit: float, upper: bool = True) -> str:
    if value is None:
        return "n/a"
    ok = value <= limit if upper else value >= limit
    return "met" if ok else "MISSED"


def _print_report(report: dict[str, Any], records: list[RunRecord], verbose: bool) -> None:
    line = report["line_y3"]
    rect = report["rectangle"]
    rt = report.get("realtime")
    home = report["home"]
    print(
        "asr-autopilot whole stack: asr-sitl (pool profile, config/sitl.toml: noise and "
        "model mismatch on) + asr-autopilot + ground station, 127.0.0.1, "
        f"seed {report['seed']}{' (--quick)' if report['quick'] else ''}"
    )
    print(
        f"  TRACK trajectories from config: cruise {report['cruise_speed_m_s']:g} m/s, "
        f"corner radius {report['corner_radius_m']:g} m; cross-track from the SITL truth "
        f"(every {1000.0 / report['truth_rate_hz']:g} ms physics step), converged = "
        f"|xte| < {CONVERGED_M:g} m"
    )
    print(
        f"  positions: the SITL's true NED about its origin; the autopilot's home is the mean "
        f"of its first {home['fix_count']} fixes (fix sigma {home['fix_sigma_m']:g} m: "
        f"~{home['expected_offset_m'] * 1000:.1f} mm 1-sigma per axis), not corrected for"
    )
    rows: list[tuple[str, str, str, str]] = [
        (
            f"line-y3 ({line['track_s']:g} s TRACK): converged at",
            _fmt(line["converge_time_s"], ".1f", " s"),
            "",
            "",
        ),
        (
            "  cross-track RMS after converging",
            _fmt(line["rms_after_converging_m"], ".4f", " m"),
            f"<= {TARGET_LINE_RMS_M:g} m",
            _verdict(line["rms_after_converging_m"], TARGET_LINE_RMS_M),
        ),
        (
            "  cross-track max after converging",
            _fmt(line["max_after_converging_m"], ".4f", " m"),
            "",
            "",
        ),
        ("  settled (stays < 5 cm) from", _fmt(line["settle_time_s"], ".1f", " s"), "", ""),
        (
            "  cross-track RMS after settling",
            _fmt(line["rms_after_settling_m"], ".4f", " m"),
            f"<= {TARGET_LINE_RMS_M:g} m",
            _verdict(line["rms_after_settling_m"], TARGET_LINE_RMS_M),
        ),
        (
            "  cross-track max after settling",
            _fmt(line["max_after_settling_m"], ".4f", " m"),
            "",
            "",
        ),
        (
            "  cross-track RMS, whole TRACK (context)",
            _fmt(line["rms_whole_track_m"], ".4f", " m"),
            "",
            "",
        ),
        (
            f"rectangle ({rect['track_s']:.1f} s TRACK): converged at",
            _fmt(rect["converge_time_s"], ".1f", " s"),
            "",
            "",
        ),
        (
            f"  lap from convergence ({rect['lap_length_m']:.2f} m, {rect['lap_s']:.1f} s)",
            _fmt(rect["lap_covered_s"], ".1f", " s covered")
            + ("" if rect["full_lap"] else " PARTIAL"),
            "",
            "",
        ),
        (
            "  cross-track RMS over the lap",
            _fmt(rect["rms_lap_m"], ".4f", " m"),
            f"<= {TARGET_RECT_RMS_M:g} m",
            _verdict(rect["rms_lap_m"], TARGET_RECT_RMS_M),
        ),
        ("  cross-track max over the lap", _fmt(rect["max_lap_m"], ".4f", " m"), "", ""),
    ]
    for name, case in (("line-y3", line), ("rectangle", rect)):
        rows.append(
            (
                f"lockstep speed, {name} run",
                _fmt(case["lockstep_factor"], ".1f", "x real time"),
                f">= {TARGET_LOCKSTEP_X:g}x",
                _verdict(case["lockstep_factor"], TARGET_LOCKSTEP_X, upper=False),
            )
        )
    if rt is not None:
        rows.append(
            (
                f"real time, rectangle: autopilot CPU ({rt['window_wall_s']:.1f} s window)",
                _fmt(rt["autopilot_cpu_percent"], ".1f", " % of a core"),
                f"<= {TARGET_CPU_PERCENT:g} %",
                _verdict(rt["autopilot_cpu_percent"], TARGET_CPU_PERCENT),
            )
        )
        rows.append(
            (
                "  asr-sitl CPU (context)",
                _fmt(rt["sitl_cpu_percent"], ".1f", " % of a core"),
                "",
                "",
            )
        )
    else:
        rows.append(("real-time CPU", "skipped (--quick)", "", ""))
    width = max(len(r[0]) for r in rows)
    vwidth = max(len(r[1]) for r in rows)
    print()
    print(f"{'metric':<{width}}  {'value':<{vwidth}}  {'target':<10}  verdict")
    for name, value, target, verdict in rows:
        print(f"{name:<{width}}  {value:<{vwidth}}  {target:<10}  {verdict}".rstrip())
    print()
    _print_runs(records, rt, verbose)


def _print_runs(records: list[RunRecord], rt: dict[str, Any] | None, verbose: bool) -> None:
    print("runs:")
    for rec in records:
        d = rec.details
        parts = [f"arm accepted on attempt {rec.arm_attempts}"]
        if rec.track_vehicle_s is not None:
            parts.append(f"TRACK at vehicle t = {rec.track_vehicle_s:.2f} s")
        if "track_sim_s" in d:
            how = "ended by --duration" if d["sitl_ended_by_duration"] else "TERMINATED"
            parts.append(
                f"{d['track_sim_s']:.1f} s simulated in {d['track_wall_s']:.2f} s wall after "
                f"TRACK (SITL {how}, status {d['sitl_exit_status']})"
            )
        if "autopilot_cpu_percent" in d:
            parts.append(
                f"meanwhile CPU: asr-autopilot {d['autopilot_cpu_percent']:.0f} %, this ground "
                f"station {d['ground_station_cpu_percent']:.0f} % of a core "
                f"({os.cpu_count()} cores)"
            )
        if d.get("home_position_offset_m") is not None:
            dn, de = d["home_position_offset_m"]
            parts.append(
                f"HOME_POSITION - SITL origin = ({dn * 1000:+.1f}, {de * 1000:+.1f}) mm "
                "(1e-7 deg steps: 11.1 mm N, 8.5 mm E)"
            )
        parts.append(f"{len(rec.statustexts)} STATUSTEXT")
        parts.append(f"{len(rec.autopilot_warnings)} autopilot warnings")
        print(f"  {rec.name}: " + ";\n    ".join(parts))
    if rt is not None:
        print(
            f"  realtime-rectangle at end: armed {rt['armed_at_end']}, "
            f"custom_mode {rt['custom_mode_at_end']} (3 = track)"
        )
    if verbose:
        for rec in records:
            print()
            print(f"[{rec.name}] STATUSTEXT heard by the ground station:")
            for text in rec.statustexts or ["(none)"]:
                print(f"    {text}")
            print(f"[{rec.name}] asr-autopilot warnings/errors on stderr:")
            for text in rec.autopilot_warnings or ["(none)"]:
                print(f"    {text}")


def main(argv: list[str] | None = None) -> int:
    """Entry point; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--seed", type=int, default=0, help="asr-sitl noise seed (default 0)")
    parser.add_argument("--quick", action="store_true", help="short runs, no real-time run")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--verbose", action="store_true", help="STATUSTEXTs and warnings per run")
    baseline.add_baseline_argument(parser)
    args = parser.parse_args(argv)

    def on_sigterm(signum: int, _frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)  # unwinds through every finally: no orphans

    signal.signal(signal.SIGTERM, on_sigterm)
    config = load_autopilot(config_dir() / "autopilot.toml")
    guidance = config.controller.guidance
    profile = load_profile("pool")
    records: list[RunRecord] = []
    report: dict[str, Any] = {
        "seed": args.seed,
        "quick": args.quick,
        "cruise_speed_m_s": guidance.cruise_speed_m_s,
        "corner_radius_m": guidance.corner_radius_m,
        "truth_rate_hz": 200.0,
        "home": {
            "fix_count": config.home.fix_count,
            "fix_sigma_m": profile.fix_sigma_m,
            "expected_offset_m": profile.fix_sigma_m / math.sqrt(config.home.fix_count),
        },
        "targets": {
            "line_rms_m": TARGET_LINE_RMS_M,
            "rectangle_rms_m": TARGET_RECT_RMS_M,
            "lockstep_x": TARGET_LOCKSTEP_X,
            "cpu_percent": TARGET_CPU_PERCENT,
        },
    }
    try:
        report["truth_rate_hz"] = float(load_sitl(config_dir() / "sitl.toml").physics.rate_hz)
        with tempfile.TemporaryDirectory(prefix="bench_autopilot_") as tmp:
            workdir = Path(tmp)
            records.append(RunRecord("line-y3"))
            report["line_y3"] = bench_line(
                config, workdir, 30.0 if args.quick else 60.0, args.seed, records[-1]
            )
            records.append(RunRecord("rectangle"))
            report["rectangle"] = bench_rectangle(
                config, workdir, args.seed, args.quick, records[-1]
            )
            if not args.quick:
                records.append(RunRecord("realtime-rectangle"))
                report["realtime"] = bench_realtime(workdir, args.seed, records[-1])
    except (BenchError, ProcessDiedError, TimeoutError) as err:
        print(f"bench_autopilot: {err}", file=sys.stderr)
        if records:
            rec = records[-1]
            print(f"  in run {rec.name}; STATUSTEXT heard:", file=sys.stderr)
            for text in rec.statustexts:
                print(f"    {text}", file=sys.stderr)
            print("  its processes' last output:", file=sys.stderr)
            for text in rec.log_tail:
                print(f"    {text}", file=sys.stderr)
        return 1
    report["runs"] = {
        rec.name: {
            "arm_attempts": rec.arm_attempts,
            "track_vehicle_s": rec.track_vehicle_s,
            **rec.details,
            "statustexts": rec.statustexts,
            "autopilot_warnings": rec.autopilot_warnings,
        }
        for rec in records
    }
    if args.baseline is not None:
        baseline.report(report, args.baseline, Path(__file__), argv, args.json)
    elif args.json:
        print(json.dumps(report))
    else:
        _print_report(report, records, args.verbose)
    return 0


if __name__ == "__main__":
    sys.exit(main())
