#!/usr/bin/env python3
"""Soak: missions flown for a long stretch of simulated time, in lockstep, with the
autopilot's memory and CPU measured in windows of simulated time.

    python tools/scripts/soak.py [--sim-minutes N] [--window-s S] [--laps-per-mission K]
                         [--no-rrd] [--workdir DIR] [--json]

It starts, on 127.0.0.1 only, ``asr-sitl --lockstep`` (pool profile, config/sitl.toml),
``asr-autopilot`` (config/autopilot.toml, throw-away ``--params`` and ``--mission``
files, ``--rrd`` recording unless ``--no-rrd``) and a
:class:`~asr_autopilot.gcs.groundstation.GroundStation`. The ground station uploads a 4 x 4 m
rectangle about home (LOCAL_NED waypoints, the paper's Gazebo corners) whose last item
is a DO_JUMP back to the second corner, so one mission flies ``K`` laps without
stopping; selects MISSION and arms; and every time "Mission complete" comes, uploads
the same mission again and sends MAV_CMD_MISSION_START, until the vehicle's clock (ATTITUDE
time_boot_ms) has run ``N`` simulated minutes.

Every ``S`` simulated seconds it samples the autopilot's resident memory (VmRSS of
/proc/PID/status) and CPU time (utime + stime of /proc/PID/stat, all threads), and
prints one row per window: RSS MiB, CPU ms per simulated second (CPU time over the
window's vehicle time) and the lockstep speed. Laps are cut at MISSION_ITEM_REACHED of
the closing corner; each lap's cross-track RMS and max come from NAV_CONTROLLER_OUTPUT
xtrack_error (the autopilot's estimate against its path, at the telemetry rate). The
first lap of every mission starts with the approach from wherever the robot was and is
flagged, not compared.

The summary compares the end of the run with its start after a warm-up (the first
``--warmup-windows`` windows: imports, the MPC's first solves, allocator pools):
RSS growth (median of the last three windows minus median of the first three after
warm-up), the CPU per simulated second (median of the last third of the windows over
the median of the first third) and the lap cross-track RMS (median of the last third
of the clean laps over the first third). ``--json`` prints all of it as one object.
Exit status 0 when the run completed (whatever the figures), 1 if a process died or
the vehicle stopped making progress.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

from asr_autopilot.errors import AsrError
from asr_autopilot.gcs.mission_client import MissionClient
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand
from asr_autopilot.mission.items import MissionItem
from asr_autopilot.mission.wire import m_to_e4
from asr_autopilot.sim.processes import cpu_s, rss_kib
from asr_autopilot.sim.stack import (
    AutopilotOptions,
    ProcessDiedError,
    SitlOptions,
    Stack,
    StackOptions,
)

RECTANGLE_M = ((2.0, 2.0), (-2.0, 2.0), (-2.0, -2.0), (2.0, -2.0), (2.0, 2.0))
"""Corners (north, east) m about home: the paper's Gazebo rectangle, closed."""
LAP_END_SEQ = len(RECTANGLE_M) - 1
"""The item whose MISSION_ITEM_REACHED closes a lap (the closing corner)."""
KEEP = {"HEARTBEAT", "COMMAND_ACK", "STATUSTEXT", "PARAM_VALUE"}
"""Message types the ground station keeps (the rest is folded into the figures)."""
STALL_WALL_S = 60.0
"""Wall time without the vehicle's clock advancing after which the run is failed."""


class SoakError(AsrError, RuntimeError):
    """The run could not go on (a process died, the vehicle stopped)."""


def rectangle_mission(laps: int) -> list[MissionItem]:
    """The rectangle as LOCAL_NED waypoints at the surface, flown ``laps`` times (DO_JUMP
    to corner 2)."""
    items = [
        MissionItem(
            seq=i,
            frame=MavFrame.LOCAL_NED,
            command=MissionCommand.NAV_WAYPOINT,
            x=m_to_e4(north),
            y=m_to_e4(east),
        )
        for i, (north, east) in enumerate(RECTANGLE_M)
    ]
    jump = MissionItem(
        seq=len(items),
        frame=MavFrame.MISSION,
        command=MissionCommand.DO_JUMP,
        param1=1.0,
        param2=float(laps - 1),
    )
    return [*items, jump]


@dataclass
class Window:
    """One window of simulated time."""

    sim_s: float
    """Vehicle time at its end, s."""
    wall_s: float
    rss_mib: float
    cpu_s: float
    """The autopilot's CPU time so far, s."""
    cpu_ms_per_sim_s: float = math.nan
    speed_x: float = math.nan
    """Simulated over wall seconds in the window (the lockstep speed)."""
    sitl_rss_mib: float = math.nan


@dataclass
class Lap:
    """One lap, closed by MISSION_ITEM_REACHED of the closing corner."""

    mission: int
    lap: int
    """Lap of its mission, 0 the first (with the approach)."""
    end_sim_s: float
    xte_rms_m: float
    xte_max_m: float
    samples: int

    @property
    def clean(self) -> bool:
        return self.lap > 0


@dataclass
class Soak:
    """What the ground station sees, folded into windows and laps as it arrives."""

    window_s: float
    pid: int
    sitl_pid: int
    sim_s: float = 0.0
    windows: list[Window] = field(default_factory=list)
    laps: list[Lap] = field(default_factory=list)
    missions_started: int = 0
    missions_completed: int = 0
    texts: list[str] = field(default_factory=list)
    _sumsq: float = 0.0
    _max: float = 0.0
    _n: int = 0
    _lap: int = 0
    _complete: bool = False
    _progress_wall_s: float = field(default_factory=time.monotonic)

    def sample(self) -> Window:
        w = Window(self.sim_s, time.monotonic(), rss_kib(self.pid) / 1024.0, cpu_s(self.pid))
        w.sitl_rss_mib = rss_kib(self.sitl_pid) / 1024.0
        if self.windows:
            prev = self.windows[-1]
            dt_sim = w.sim_s - prev.sim_s
            w.cpu_ms_per_sim_s = 1e3 * (w.cpu_s - prev.cpu_s) / dt_sim
            w.speed_x = dt_sim / (w.wall_s - prev.wall_s)
        self.windows.append(w)
        return w

    def take(self, msg: Incoming) -> bool:
        """Fold one message in; whether the ground station should keep it."""
        if msg.src_system != 1:
            return msg.type in KEEP
        f = msg.fields
        if msg.type == "ATTITUDE":
            t = float(f["time_boot_ms"]) / 1e3
            if t > self.sim_s:
                self.sim_s = t
                self._progress_wall_s = time.monotonic()
        elif msg.type == "NAV_CONTROLLER_OUTPUT" and self.missions_started:
            xte = float(f["xtrack_error"])
            self._sumsq += xte * xte
            self._max = max(self._max, abs(xte))
            self._n += 1
        elif msg.type == "MISSION_ITEM_REACHED" and int(f["seq"]) == LAP_END_SEQ:
            n = max(self._n, 1)
            self.laps.append(
                Lap(
                    self.missions_started,
                    self._lap,
                    self.sim_s,
                    math.sqrt(self._sumsq / n),
                    self._max,
                    self._n,
                )
            )
            self._lap += 1
            self._sumsq, self._max, self._n = 0.0, 0.0, 0
        elif msg.type == "STATUSTEXT":
            text = str(f["text"])
            self.texts.append(text)
            if text == "Mission complete":
                self._complete = True
                self.missions_completed += 1
        return msg.type in KEEP

    def begin_mission(self) -> None:
        self.missions_started += 1
        self._lap = 0
        self._complete = False
        self._sumsq, self._max, self._n = 0.0, 0.0, 0

    @property
    def complete(self) -> bool:
        return self._complete

    def stalled(self) -> bool:
        return time.monotonic() - self._progress_wall_s > STALL_WALL_S


def _median(values: list[float]) -> float:
    good = [v for v in values if math.isfinite(v)]
    return statistics.median(good) if good else math.nan


def summary(windows: list[Window], laps: list[Lap], warmup: int) -> dict[str, Any]:
    """RSS growth, CPU and cross-track drift: the end of the run against its start."""
    steady = windows[1 + warmup :]  # window 0 is the first sample: no rates
    out: dict[str, Any] = {"steady_windows": len(steady)}
    if len(steady) >= 6:
        first = [w.rss_mib for w in steady[:3]]
        last = [w.rss_mib for w in steady[-3:]]
        out["rss_start_mib"] = _median(first)
        out["rss_end_mib"] = _median(last)
        out["rss_growth_mib"] = out["rss_end_mib"] - out["rss_start_mib"]
        third = max(1, len(steady) // 3)
        out["cpu_start_ms_per_sim_s"] = _median([w.cpu_ms_per_sim_s for w in steady[:third]])
        out["cpu_end_ms_per_sim_s"] = _median([w.cpu_ms_per_sim_s for w in steady[-third:]])
        out["cpu_ratio"] = out["cpu_end_ms_per_sim_s"] / out["cpu_start_ms_per_sim_s"]
    clean = [lap for lap in laps if lap.clean]
    out["clean_laps"] = len(clean)
    if len(clean) >= 3:
        third = max(1, len(clean) // 3)
        out["xte_start_rms_m"] = _median([lap.xte_rms_m for lap in clean[:third]])
        out["xte_end_rms_m"] = _median([lap.xte_rms_m for lap in clean[-third:]])
        out["xte_worst_rms_m"] = max(lap.xte_rms_m for lap in clean)
    return out


def start_stack(workdir: Path, duration_s: float, rrd: Path | None) -> Stack:
    """asr-sitl (lockstep, ending by itself after ``duration_s``), asr-autopilot (its
    state in ``workdir``, recording to ``rrd``) and a ground station: sim/stack.py's."""
    options = StackOptions(
        logs=workdir,
        sitl=SitlOptions(lockstep=True, duration_s=duration_s),
        autopilot=AutopilotOptions(
            params=workdir / "params.json", mission=workdir / "mission.json", rrd=rrd
        ),
        stop_timeout_s=15.0,
    )
    return Stack(options)


def _accepted(stack: Stack, ask: Callable[[], int]) -> Callable[[], bool]:
    def check() -> bool:
        stack.check_alive()
        return ask() == 0

    return check


def run(
    workdir: Path,
    sim_minutes: float,
    window_s: float,
    laps_per_mission: int,
    rrd: bool,
    progress: Callable[[Window], None] | None = None,
) -> tuple[Soak, dict[str, Any]]:
    """Fly the soak; the folded observations and facts about the run."""
    end_s = 60.0 * sim_minutes
    rrd_path = workdir / "soak.rrd" if rrd else None
    stack = start_stack(workdir, end_s + 120.0, rrd_path)
    wall0 = time.monotonic()
    try:
        gs = stack.gcs
        soak = Soak(window_s, stack.autopilot.pid, stack.sitl.pid)
        gs.keep = soak.take
        gs.until(
            lambda: gs.last_vehicle_heartbeat() is not None, 60.0, what="the autopilot's HEARTBEAT"
        )
        client = MissionClient(gs.link, system_id=255, target_system=1)
        client.upload(rectangle_mission(laps_per_mission))
        soak.begin_mission()
        gs.until(_accepted(stack, lambda: gs.set_mode("mission", 5.0)), 60.0, what="MISSION")
        gs.until(_accepted(stack, lambda: gs.arm(5.0)), 60.0, what="arming accepted")
        soak.sample()
        next_window_s = soak.sim_s + window_s

        def event() -> bool:
            stack.check_alive()
            if soak.stalled():
                raise SoakError(f"vehicle time stuck at {soak.sim_s:.1f} s")
            return soak.complete or soak.sim_s >= min(next_window_s, end_s)

        while soak.sim_s < end_s:
            gs.until(event, STALL_WALL_S + 5.0, what="vehicle time or the mission's end")
            if soak.sim_s >= next_window_s:
                window = soak.sample()
                next_window_s += window_s
                for kept in gs.heard.by_type.values():  # bounded, however long the run
                    del kept[:-50]
                if progress is not None:
                    progress(window)
            if soak.complete and soak.sim_s < end_s:
                # The same mission again: an accepted upload is flown anew.
                client.upload(rectangle_mission(laps_per_mission))
                soak.begin_mission()
                client.start()
        facts: dict[str, Any] = {"wall_s": time.monotonic() - wall0}
        stack.autopilot.send_signal(signal.SIGINT)
        facts["autopilot_exit"] = stack.autopilot.wait(timeout=30)
        if rrd_path is not None:
            facts["rrd_mib"] = rrd_path.stat().st_size / 2**20
        return soak, facts
    finally:
        stack.close()


def _row(w: Window) -> str:
    return (
        f"{w.sim_s / 60.0:8.1f} {w.rss_mib:9.1f} {w.cpu_ms_per_sim_s:11.1f} "
        f"{w.speed_x:7.1f} {w.sitl_rss_mib:9.1f}"
    )


HEADER = f"{'sim min':>8} {'RSS MiB':>9} {'CPU ms/s':>11} {'speed':>7} {'SITL MiB':>9}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sim-minutes", type=float, default=30.0, help="vehicle time (30)")
    parser.add_argument("--window-s", type=float, default=60.0, help="window, sim s (60)")
    parser.add_argument("--laps-per-mission", type=int, default=5, help="laps per upload (5)")
    parser.add_argument("--warmup-windows", type=int, default=2, help="left out (2)")
    parser.add_argument("--no-rrd", action="store_true", help="fly without --rrd")
    parser.add_argument("--workdir", type=Path, help="keep the logs and files here")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.sim_minutes <= 0 or args.window_s <= 0 or args.laps_per_mission < 1:
        parser.error("--sim-minutes and --window-s must be positive, --laps-per-mission >= 1")

    def stop(signum: int, _frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    quiet = args.json

    def show(w: Window) -> None:
        if not quiet:
            print(_row(w), flush=True)

    with tempfile.TemporaryDirectory(prefix="asr-soak-") as tmp:
        workdir = args.workdir or Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        if not quiet:
            print(HEADER, flush=True)
        try:
            soak, facts = run(
                workdir,
                args.sim_minutes,
                args.window_s,
                args.laps_per_mission,
                not args.no_rrd,
                show,
            )
        except (SoakError, ProcessDiedError, TimeoutError, OSError) as err:
            print(f"soak failed: {err}", file=sys.stderr)
            for log in ("autopilot.log", "sitl.log"):
                lines = (workdir / log).read_text(encoding="utf-8", errors="replace").splitlines()
                print(f"--- last lines of {log}:", *lines[-15:], sep="\n", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            return 130
    report = {
        "sim_minutes": args.sim_minutes,
        "window_s": args.window_s,
        **facts,
        "missions_started": soak.missions_started,
        "missions_completed": soak.missions_completed,
        "summary": summary(soak.windows, soak.laps, args.warmup_windows),
        "windows": [asdict(w) for w in soak.windows],
        "laps": [{**asdict(lap), "clean": lap.clean} for lap in soak.laps],
    }
    if args.json:
        print(json.dumps(report, allow_nan=True))
        return 0
    print()
    print(f"{'mission':>7} {'lap':>4} {'end min':>8} {'XTE RMS m':>10} {'max m':>7}")
    for lap in soak.laps:
        flag = "" if lap.clean else "  (approach)"
        print(
            f"{lap.mission:7d} {lap.lap:4d} {lap.end_sim_s / 60.0:8.1f} "
            f"{lap.xte_rms_m:10.4f} {lap.xte_max_m:7.3f}{flag}"
        )
    print()
    for key, value in report["summary"].items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
    print(
        f"missions: {soak.missions_completed} completed of {soak.missions_started}; "
        f"wall {facts['wall_s']:.0f} s; autopilot exit {facts['autopilot_exit']}"
        + (f"; recording {facts['rrd_mib']:.1f} MiB" if "rrd_mib" in facts else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
