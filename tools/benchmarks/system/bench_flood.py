#!/usr/bin/env python3
"""Flood: the rectangle in TRACK at real time, with and without a flood of requests on
the ground station's link; what reaches the thrusters, the track, and the CPU.

    python tools/benchmarks/system/bench_flood.py [--rate-hz N] [--flood-s S] [--json]
        [--baseline REV]

It starts (:class:`~asr_autopilot.sim.stack.Stack`), on 127.0.0.1 only, ``asr-sitl`` in
real time (pool profile, a truth file), ``asr-autopilot`` (config/autopilot.toml) and a
:class:`~asr_autopilot.gcs.groundstation.GroundStation`, sets TRK_PATH to the rectangle,
selects TRACK and arms. Twice, in one process: a clean run, then a run in which a
second process (this script with ``--flood-child``) sends ``N`` messages a second (20k
by default) of each of PARAM_REQUEST_LIST, PARAM_REQUEST_READ, MISSION_REQUEST_LIST,
MISSION_REQUEST_INT, COMMAND_LONG (REQUEST_MESSAGE AUTOPILOT_VERSION) and HEARTBEAT
(of a companion computer, system 200) for ``S`` seconds. The flood goes out of the
ground station's own socket (the child inherits it), so it comes from the one address
the autopilot's connected GCS socket hears: a buggy or hostile ground station, or
anyone who forges its address. The real ground station goes on sending its heartbeat
at 1 Hz in the same stream.

Measured over the same window of each run (the flood's, from its 5th second to its
end; the truth's time):

* ``override_hz`` and ``override_gap_max_s``: RC_CHANNELS_OVERRIDEs the SITL accepted
  (its truth file's ``overrides`` column, at the physics rate), their rate and the
  longest time without one;
* ``cross_track_rms_m``: the true position's distance from the rectangle;
* ``autopilot_cpu_pct``: the autopilot's CPU time over the wall time, % of one core;
* ``failsafes``: the failsafe STATUSTEXTs the ground station heard;
* the GCS link's ``coalesced`` and ``shed`` counts are not visible from outside: the
  ratio of messages sent to PARAM_VALUEs answered is printed instead.

The flood run is judged against the clean one: ``ok`` is true when the override rate
is at least 19 Hz, no gap is over 0.1 s, the cross-track RMS is within 1.2x of the
clean run's and no failsafe was heard. ``--baseline REV`` runs the same at REV too
(:mod:`asr_autopilot.sim.baseline`) and prints both and the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from asr_autopilot.errors import AsrError
from asr_autopilot.gcs.groundstation import MODES
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES, make_scenario
from asr_autopilot.sim import baseline
from asr_autopilot.sim.metrics import cross_track_m
from asr_autopilot.sim.processes import cpu_s
from asr_autopilot.sim.stack import AutopilotOptions, SitlOptions, Stack, StackOptions
from sitl.truth import override_figures, read_truth

#: The flooder's MAVLink system id (a companion computer on the link).
FLOOD_SYSTEM = 200
#: Frames of each type in one datagram, and the datagrams sent per burst.
FRAMES_PER_TYPE = 10
BURST_PERIOD_S = 0.005
#: Simulated seconds flown before the measured window starts.
SETTLE_S = 20.0
#: Seconds of the flood before its measured window starts.
FLOOD_WARMUP_S = 5.0
#: The autopilot's rectangle (TRK_PATH) at its cruise speed and corner radius.
PATH = "rectangle"


# ------------------------------------------------------------------ the flooder
def flood_frames(target_system: int) -> list[bytes]:
    """One datagram's worth of each flood message for every sequence number, as
    pymavlink frames them (a real sender's bytes: MAVLink 2, numbered 0..255)."""
    mav = mavlink2.MAVLink(None, srcSystem=FLOOD_SYSTEM, srcComponent=191)
    builders: tuple[Callable[[], Any], ...] = (
        lambda: mav.param_request_list_encode(target_system, 1),
        lambda: mav.param_request_read_encode(target_system, 1, b"MPC_N", -1),
        lambda: mav.mission_request_list_encode(target_system, 1, 0),
        lambda: mav.mission_request_int_encode(target_system, 1, 0, 0),
        lambda: mav.command_long_encode(target_system, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0),
        lambda: mav.heartbeat_encode(18, 8, 0, 0, 4, 3),  # ONBOARD_CONTROLLER, INVALID
    )
    datagrams = []
    for _ in range(256 // (FRAMES_PER_TYPE * len(builders)) + 1):
        frames = []
        for _ in range(FRAMES_PER_TYPE):
            for build in builders:
                frames.append(bytes(build().pack(mav)))
                mav.seq = (mav.seq + 1) % 256  # numbered as mav.send numbers them
        datagrams.append(b"".join(frames))
    return datagrams


def flood_child(fd: int, host: str, port: int, rate_hz: float, duration_s: float) -> int:
    """Send the flood from the inherited socket ``fd`` for ``duration_s``; print how many
    messages went out."""
    sock = socket.socket(fileno=fd)
    datagrams = flood_frames(1)
    per_datagram = FRAMES_PER_TYPE  # of each type
    datagrams_per_burst = max(1, round(rate_hz * BURST_PERIOD_S / per_datagram))
    sent = 0
    start = time.monotonic()
    burst = 0
    while (now := time.monotonic()) - start < duration_s:
        for i in range(datagrams_per_burst):
            try:
                sock.sendto(datagrams[(burst + i) % len(datagrams)], (host, port))
                sent += per_datagram
            except BlockingIOError:
                pass  # the socket's buffer is full: that datagram is lost, as on a link
        burst += datagrams_per_burst
        # Rate generation, not synchronisation: the next burst's due time.
        due = start + (sent / rate_hz)
        if due > now:
            time.sleep(due - now)
    print(json.dumps({"sent_per_type": sent, "seconds": time.monotonic() - start}))
    return 0


# --------------------------------------------------------------------- a run
@dataclass
class RunFigures:
    override_hz: float
    override_gap_max_s: float
    cross_track_rms_m: float
    autopilot_cpu_pct: float
    failsafes: list[str]
    sent_per_type_per_s: float = 0.0
    param_values_per_s: float = 0.0


def fly(workdir: Path, flood: tuple[float, float] | None) -> RunFigures:
    """The rectangle in TRACK; with ``flood`` = (rate_hz, seconds), flooded."""
    workdir.mkdir(parents=True, exist_ok=True)
    truth_path = workdir / "truth.npz"
    options = StackOptions(
        logs=workdir,
        sitl=SitlOptions(lockstep=False, truth=truth_path),
        autopilot=AutopilotOptions(
            params=workdir / "params.json", mission=workdir / "mission.json"
        ),
    )
    with Stack(options) as stack:
        gcs, autopilot = stack.gcs, stack.autopilot
        stack.wait_heartbeat(60.0)
        index = SCENARIO_NAMES.index(PATH)
        if gcs.param_set("TRK_PATH", index) != index:
            raise AsrError("the autopilot refused TRK_PATH")
        gcs.until(lambda: gcs.set_mode("track", 5.0) == 0, 60.0, what="TRACK accepted")
        gcs.until(lambda: gcs.arm(5.0) == 0, 60.0, what="arming accepted")
        gcs.until(lambda: gcs.heartbeat_state() == (True, MODES["track"]), 10.0, what="TRACK")
        armed_ms = int(gcs.wait_for("ATTITUDE", 5.0).fields["time_boot_ms"])

        def sim_s() -> float:
            return int(gcs.heard.of("ATTITUDE")[-1].fields["time_boot_ms"]) / 1e3

        gcs.until(lambda: sim_s() > armed_ms / 1e3 + SETTLE_S, 120.0, what="settling")
        texts_seen = len(gcs.heard.texts())
        rate_hz, flood_s = flood if flood is not None else (0.0, 30.0)
        peer = gcs.link.peer
        assert peer is not None
        child = None
        if flood is not None:
            fd = gcs.link.fileno()
            assert fd is not None
            child = subprocess.Popen(
                [
                    sys.executable,
                    __file__,
                    "--flood-child",
                    str(fd),
                    peer[0],
                    str(peer[1]),
                    str(rate_hz),
                    str(flood_s),
                ],
                pass_fds=(fd,),
                stdout=subprocess.PIPE,
                text=True,
            )
        start_sim = sim_s()
        gcs.until(lambda: sim_s() > start_sim + FLOOD_WARMUP_S, 60.0, what="warm-up")
        t0, cpu0, wall0 = sim_s(), cpu_s(autopilot.pid), time.monotonic()
        values0 = len(gcs.heard.of("PARAM_VALUE"))
        gcs.until(lambda: sim_s() > start_sim + flood_s, flood_s + 60.0, what="the flood")
        t1, cpu1, wall1 = sim_s(), cpu_s(autopilot.pid), time.monotonic()
        values = len(gcs.heard.of("PARAM_VALUE")) - values0
        sent = 0.0
        if child is not None:
            out, _ = child.communicate(timeout=60.0)
            sent = float(json.loads(out)["sent_per_type"]) / flood_s
        failsafes = [t for t in gcs.heard.texts()[texts_seen:] if "ailsafe" in t]
    truth = read_truth(truth_path)
    rate, gap = override_figures(truth, t0, t1)
    inside = (truth["t_s"] >= t0) & (truth["t_s"] <= t1)
    path = make_scenario(PATH, 0.2, 0.5).trajectory.path
    xte = cross_track_m(path, truth["north_m"][inside], truth["east_m"][inside])
    return RunFigures(
        override_hz=rate,
        override_gap_max_s=gap,
        cross_track_rms_m=float(np.sqrt(np.mean(np.square(xte)))),
        autopilot_cpu_pct=100.0 * (cpu1 - cpu0) / (wall1 - wall0),
        failsafes=failsafes,
        sent_per_type_per_s=sent,
        param_values_per_s=values / (wall1 - wall0),
    )


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--flood-child"]:
        fd, host, port, rate, seconds = args[1:6]
        return flood_child(int(fd), host, int(port), float(rate), float(seconds))
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rate-hz", type=float, default=20000.0, help="messages/s of each type")
    p.add_argument("--flood-s", type=float, default=30.0, help="seconds of flood")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    baseline.add_baseline_argument(p)
    a = p.parse_args(args)
    with tempfile.TemporaryDirectory(prefix="bench-flood-") as tmp:
        clean = fly(Path(tmp) / "clean", None)
        flooded = fly(Path(tmp) / "flood", (a.rate_hz, a.flood_s))
    ratio = flooded.cross_track_rms_m / clean.cross_track_rms_m
    ok = (
        flooded.override_hz >= 19.0
        and flooded.override_gap_max_s <= 0.1
        and ratio <= 1.2
        and not flooded.failsafes
    )
    result: dict[str, Any] = {
        "rate_per_type_hz": a.rate_hz,
        "clean": asdict(clean),
        "flood": asdict(flooded),
        "cross_track_ratio": ratio,
        "ok": ok,
        "cpus": os.cpu_count(),
    }
    if a.baseline is not None:
        baseline.report(result, a.baseline, Path(__file__), argv, a.json)
    elif a.json:
        print(json.dumps(result))
    else:
        for name, run in (("clean", clean), ("flood", flooded)):
            print(
                f"{name:6s} overrides {run.override_hz:5.2f} Hz, longest gap "
                f"{run.override_gap_max_s:.3f} s, cross-track RMS {run.cross_track_rms_m:.4f} m, "
                f"autopilot CPU {run.autopilot_cpu_pct:4.1f} %, failsafes {run.failsafes}"
            )
        print(
            f"flood sent {flooded.sent_per_type_per_s:.0f} messages/s of each of 6 types; "
            f"cross-track {ratio:.2f}x the clean run; ok: {ok}"
        )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
