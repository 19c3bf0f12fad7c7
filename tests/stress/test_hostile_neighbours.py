"""Hostile neighbours on 127.0.0.1: a request flood on the ground station's link, a
stranger's sensor datagrams on the vehicle link, a second process on a udpin port, and
thrusters that stop following the commands (issue 20's attacks, each bounded in count
and time).

The flood comes out of the ground station's own socket (a child process inherits it:
``tools/benchmarks/system/bench_flood.py --flood-child``), the only address the
autopilot's connected GCS socket hears. The figures are printed; the benchmark
(``tools/benchmarks/system/bench_flood.py``) measures them against a clean run for the README.
"""

from __future__ import annotations

import errno
import json
import math
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from asr_autopilot.gcs.groundstation import MODES
from asr_autopilot.io.links import free_udp_port
from asr_autopilot.mavlink_numbers import MessageId
from asr_autopilot.sim.processes import cpu_s
from asr_autopilot.sim.stack import AutopilotOptions, SitlOptions, udpin, udpout
from sitl.truth import override_figures, read_truth
from tests.harness.stack import Stack, running_stack, truth_xte
from tests.harness.udp_proxy import Faults

ROOT = Path(__file__).resolve().parents[2]
FLOOD_TOOL = ROOT / "tools" / "benchmarks" / "system" / "bench_flood.py"
#: Messages a second of each of the six kinds the flood sends.
FLOOD_RATE_HZ = 20000.0
FLOOD_S = 10.0
#: RC_CHANNELS_OVERRIDE's message id (common.xml).
RC_CHANNELS_OVERRIDE_ID = 70


def _sim_s(stack: Stack) -> float:
    return int(stack.gcs.heard.of("ATTITUDE")[-1].fields["time_boot_ms"]) / 1e3


def _fly_for(stack: Stack, seconds: float, wall_timeout_s: float = 120.0) -> float:
    """Listen until ``seconds`` more of the vehicle's time have passed; the time then."""
    start = _sim_s(stack)
    stack.gcs.until(lambda: _sim_s(stack) >= start + seconds, wall_timeout_s, what="flight")
    return _sim_s(stack)


def _fly_until(stack: Stack, t_s: float, wall_timeout_s: float = 120.0) -> float:
    """Listen until the vehicle's time reaches ``t_s``; the time then."""
    stack.gcs.until(lambda: _sim_s(stack) >= t_s, wall_timeout_s, what="flight")
    return _sim_s(stack)


def _failsafes(stack: Stack, since: int) -> list[str]:
    return [t for t in stack.gcs.heard.texts()[since:] if "ailsafe" in t]


# ------------------------------------------------------------------- the flood
def test_a_request_flood_on_the_gcs_link_leaves_the_thrusters_at_20_hz(tmp_path: Path) -> None:
    # Real time, as on the board: the thrusters' 20 Hz is what the flood once broke
    # (5-7 Hz, gaps over the board's 1 s override timeout, and "GCS lost").
    with running_stack(tmp_path, ["--duration", "200"], lockstep=False) as stack:
        gcs = stack.gcs
        stack.engage("rectangle")
        gcs.until(lambda: gcs.heartbeat_state() == (True, MODES["track"]), 10.0, what="TRACK")
        _fly_for(stack, 5.0)
        since = len(gcs.heard.texts())
        peer, fd = gcs.link.peer, gcs.link.fileno()
        assert peer is not None and fd is not None
        flood = subprocess.Popen(
            [
                *(sys.executable, str(FLOOD_TOOL), "--flood-child", str(fd)),
                *(peer[0], str(peer[1]), str(FLOOD_RATE_HZ), str(FLOOD_S)),
            ],
            pass_fds=(fd,),
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            t0 = _fly_for(stack, 2.0)  # the flood under way
            cpu0, wall0 = cpu_s(stack.autopilot.pid), time.monotonic()
            # The real ground station is still served: a whole parameter list, in the flood.
            table = gcs.param_list(timeout_s=10.0)
            t1 = _fly_until(stack, t0 + FLOOD_S - 3.0)  # before the flood's end
            cpu_pct = 100.0 * (cpu_s(stack.autopilot.pid) - cpu0) / (time.monotonic() - wall0)
            out, _ = flood.communicate(timeout=60.0)
        finally:
            if flood.poll() is None:
                flood.kill()
                flood.wait()
        sent_hz = float(json.loads(out)["sent_per_type"]) / FLOOD_S
        failsafes = _failsafes(stack, since)
        still = gcs.heartbeat_state()
    rate_hz, gap_s = override_figures(read_truth(stack.truth), t0, t1)
    ts, xte = truth_xte(stack.truth, "rectangle")
    xte_rms_m = float(np.sqrt(np.mean(np.square(xte[(ts >= t0) & (ts <= t1)]))))
    print(
        f"flood {sent_hz:.0f} msg/s of each of 6 kinds: overrides {rate_hz:.2f} Hz, longest "
        f"gap {gap_s:.3f} s, cross-track RMS {xte_rms_m:.3f} m, autopilot CPU {cpu_pct:.0f} % "
        f"of a core, failsafes {failsafes}"
    )
    assert sent_hz > 0.5 * FLOOD_RATE_HZ, "the flood itself fell short: nothing was tested"
    assert rate_hz >= 19.0
    # The benchmark holds the 0.1 s of issue 20 on a quiet machine (0.080-0.085 s); a
    # shared CI machine can add a scheduling step. The flood once made 1.06-1.47 s.
    assert gap_s <= 0.25
    assert failsafes == []  # "GCS lost" among them: the real heartbeat was seen
    assert still == (True, MODES["track"])
    assert len(table) == int(gcs.heard.of("PARAM_VALUE")[-1].fields["param_count"])
    assert xte_rms_m < 0.06  # the clean run: 0.031-0.033 m; the flood once made 0.09-0.12 m


# -------------------------------------------------------- strangers' sensors
def _udp_sockets(pid: int) -> list[tuple[tuple[str, int], tuple[str, int]]]:
    """(local, remote) addresses of process ``pid``'s IPv4 UDP sockets (as ``ss -u``
    shows anyone on the machine)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])

    def address(text: str) -> tuple[str, int]:
        host, port = text.split(":")
        return socket.inet_ntoa(bytes.fromhex(host)[::-1]), int(port, 16)

    out = []
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        f = line.split()
        if f[9] in inodes:
            out.append((address(f[1]), address(f[2])))
    return out


def _forged_board_frames(t_ms: int) -> bytes:
    """A fake GPS 1 km north-east, a heading 90 deg off and a TIMESYNC stamped a minute
    ahead, framed as the board (system 1) would frame them."""
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [
        mav.gps_raw_int_encode(t_ms * 1000, 3, 399_900_000, 1_163_100_000, 0, 100, 100, 0, 0, 12),
        mav.attitude_encode(t_ms, 0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0),
        mav.timesync_encode(0, (t_ms + 60_000) * 1_000_000),
    ]
    return b"".join(bytes(m.pack(mav)) for m in frames)


def test_a_strangers_gps_attitude_and_timesync_on_the_vehicle_link_change_nothing(
    tmp_path: Path,
) -> None:
    with running_stack(tmp_path, ["--duration", "300"]) as stack:
        gcs = stack.gcs
        stack.engage("line-y3")
        _fly_for(stack, 30.0)  # on the line (it starts 3 m off it)
        vehicle = [
            local
            for local, remote in _udp_sockets(stack.autopilot.pid)
            if remote == ("127.0.0.1", stack.sitl_port)
        ]
        assert len(vehicle) == 1, _udp_sockets(stack.autopilot.pid)  # connected to the SITL
        t0 = _sim_s(stack)
        sent = 0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:
                stranger.sendto(_forged_board_frames(int(_sim_s(stack) * 1e3)), vehicle[0])
                sent += 1
                gcs.spin(0.005)  # 200 forged datagrams a second, the GCS listening
        t1 = _fly_for(stack, 5.0)
        estimates = [
            m
            for m in gcs.heard.of("LOCAL_POSITION_NED")
            if t0 <= int(m.fields["time_boot_ms"]) / 1e3 <= t1
        ]
    truth = read_truth(stack.truth)
    worst_m = 0.0
    for m in estimates:
        t = int(m.fields["time_boot_ms"]) / 1e3
        north = float(np.interp(t, truth["t_s"], truth["north_m"]))
        east = float(np.interp(t, truth["t_s"], truth["east_m"]))
        worst_m = max(
            worst_m, math.hypot(float(m.fields["x"]) - north, float(m.fields["y"]) - east)
        )
    ts, xte = truth_xte(stack.truth, "line-y3")
    during = np.abs(xte[(ts >= t0) & (ts <= t1)])
    print(
        f"{sent} forged datagrams: estimate off the truth by at most {worst_m:.2f} m, "
        f"true cross-track at most {during.max():.3f} m"
    )
    assert sent > 100
    assert len(estimates) > 10
    assert worst_m < 0.5  # a believed fix 1 km away moved it 1002 m
    assert during.max() < 0.2  # a believed heading 90 deg off steered it 1.8 m away


# ------------------------------------------------------------- port sharing
@contextmanager
def _started(cmd: list[str], started: str) -> Iterator[subprocess.Popen[str]]:
    """``cmd`` running, once its stderr has said ``started``."""
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()  # its one start-up line (or its error, and EOF)
        assert started in line, line
        yield proc
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        if proc.stderr is not None:
            proc.stderr.close()


def _second(cmd: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)


def _sitl(port: int) -> list[str]:
    return SitlOptions(lockstep=False).command(udpin(port))


def _autopilot(tmp_path: Path, gcs_port: int) -> list[str]:
    """asr-autopilot listening on ``gcs_port`` for its ground station (udpin)."""
    options = AutopilotOptions(params=tmp_path / "params.json", mission=tmp_path / "mission.json")
    return options.command(udpout(free_udp_port()), udpin(gcs_port))


@pytest.mark.parametrize("program", ["asr-sitl", "asr-autopilot"])
def test_a_second_process_on_a_udpin_port_fails_in_one_line_and_nobody_can_share_it(
    tmp_path: Path, program: str
) -> None:
    port = free_udp_port()
    cmd = _sitl(port) if program == "asr-sitl" else _autopilot(tmp_path, port)
    with _started(cmd, f"{program} "):
        # A hijacker asks for the port the way pymavlink does, with SO_REUSEADDR: with
        # it, Linux shares a port whose first socket set it too (the SITL's overrides
        # went to whoever bound last).
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as hijacker:
            hijacker.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            with pytest.raises(OSError) as refused:
                hijacker.bind(("127.0.0.1", port))
            assert refused.value.errno == errno.EADDRINUSE
        second = _second(cmd if program == "asr-sitl" else _autopilot(tmp_path / "b", port))
    assert second.returncode == 2, second.stderr
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "port already in use" in lines[0], second.stderr
    assert f"udpin:127.0.0.1:{port}" in lines[0]


# --------------------------------------------------- thrusters not following
def test_overrides_that_stop_reaching_the_board_trip_thrusters_not_following(
    tmp_path: Path,
) -> None:
    # What the port hijack did: the board kept sending, the overrides went elsewhere, and
    # the autopilot flew on, armed in TRACK, with the jets neutral. Here the relay on
    # the vehicle link takes the overrides out of every datagram (the TIMESYNC echo in
    # the same datagram goes on, so the lockstep does).
    faults = Faults()
    with running_stack(tmp_path, ["--duration", "300"], vehicle_faults=faults) as stack:
        gcs = stack.gcs
        proxy = stack.vehicle_proxy
        assert proxy is not None
        stack.engage("line-y3")
        _fly_for(stack, 5.0)
        since = len(gcs.heard.texts())
        assert not [t for t in gcs.heard.texts() if "thrusters" in t]  # none in flight
        faults.strip_ids = frozenset({RC_CHANNELS_OVERRIDE_ID})
        start = _sim_s(stack)
        gcs.until(
            lambda: "Failsafe thrusters not following: SURFACE" in gcs.heard.texts()[since:],
            60.0,
            what="the thrusters failsafe",
        )
        tripped_after_s = _sim_s(stack) - start
        faults.strip_ids = frozenset()  # the overrides reach the board again
        _fly_for(stack, 3.0)
        # Latched: the commands are neutral now, and a board at neutral proves nothing.
        assert "Failsafe cleared: thrusters" not in gcs.heard.texts()[since:]
        assert gcs.disarm(5.0) == 0
        gcs.until(
            lambda: "Failsafe cleared: thrusters" in gcs.heard.texts()[since:],
            30.0,
            what="the failsafe cleared by disarming",
        )
    print(f"overrides cut: thrusters failsafe after {tripped_after_s:.2f} s of vehicle time")
    # The board's 1 s override timeout, then the failsafe's 1 s (FS_JET_TMO), and a
    # report period: the jets do not follow from the cut on, whatever the timeout.
    assert tripped_after_s < 3.0


def test_a_board_that_stops_reporting_its_outputs_trips_thrusters_not_following(
    tmp_path: Path,
) -> None:
    faults = Faults()
    with running_stack(tmp_path, ["--duration", "300"], vehicle_faults=faults) as stack:
        gcs = stack.gcs
        stack.engage("line-y3")
        _fly_for(stack, 5.0)
        since = len(gcs.heard.texts())
        assert not [t for t in gcs.heard.texts() if "thrusters" in t]  # none in flight
        faults.strip_ids = frozenset({int(MessageId.SERVO_OUTPUT_RAW)})
        start = _sim_s(stack)
        gcs.until(
            lambda: "Failsafe thrusters not following: SURFACE" in gcs.heard.texts()[since:],
            60.0,
            what="the thrusters failsafe",
        )
        silent_s = _sim_s(stack) - start
    print(f"SERVO_OUTPUT_RAW stopped: thrusters failsafe after {silent_s:.2f} s")
    # FS_JET_TMO: 1 s since the last report, which came up to a report period (0.2 s at
    # the 5 Hz asked for) before they were cut.
    assert 0.75 <= silent_s < 1.5
