"""Missions for the end-to-end tests: the two styles ground stations upload; MAVProxy."""

from __future__ import annotations

import dataclasses
import math
import select
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from asr_autopilot.gcs.mission_client import MissionClient
from asr_autopilot.geodesy import ned_to_geodetic
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand
from asr_autopilot.mission.items import MissionItem
from asr_autopilot.settings.sensor_profile import load_profile
from tests.harness.stack import Stack

_SITL_PROFILE = load_profile("pool")
#: Where the SITL's robot is (its default profile's origin; it starts a few m from it):
#: the vehicle refuses items farther than the geofence radius from its home.
HOME = (_SITL_PROFILE.home_lat_deg, _SITL_PROFILE.home_lon_deg)


def global_wp(
    seq: int, north_m: float, east_m: float, home: tuple[float, float] = HOME, **kw: float
) -> MissionItem:
    lat, lon = ned_to_geodetic(north_m, east_m, *home)
    return MissionItem(
        seq=seq,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=int(lat * 1e7),
        y=int(lon * 1e7),
        z=-0.5,
        **kw,  # type: ignore[arg-type]
    )


def ardupilot_style() -> list[MissionItem]:
    home = MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_INT,
        command=MissionCommand.NAV_WAYPOINT,
        current=1,
        x=round(HOME[0] * 1e7),
        y=round(HOME[1] * 1e7),
        z=488.0,
    )
    return [
        home,
        global_wp(1, 2.0, 0.0, param2=0.3),
        MissionItem(
            seq=2,
            frame=MavFrame.MISSION,
            command=MissionCommand.DO_CHANGE_SPEED,
            param1=1.0,
            param2=0.25,
            param3=-1.0,
        ),
        global_wp(3, 2.0, 2.0, param1=math.nan, param2=math.nan, param4=math.nan),
        MissionItem(
            seq=4, frame=MavFrame.MISSION, command=MissionCommand.DO_JUMP, param1=1, param2=2
        ),
        MissionItem(
            seq=5,
            frame=MavFrame.LOCAL_NED,
            command=MissionCommand.NAV_LOITER_TIME,
            param1=3.0,
            x=12345,
            y=-6789,
            z=0.5,
        ),
        MissionItem(seq=6, frame=MavFrame.MISSION, command=MissionCommand.NAV_RETURN_TO_LAUNCH),
    ]


def px4_style() -> list[MissionItem]:
    return [global_wp(0, 1.0, 1.0), global_wp(1, -1.0, 1.0, param1=2.0)]


def same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    """Equal field for field: the integers exactly, the params and z as the float32 the
    wire carries them (NaN equal to NaN)."""

    def key(item: MissionItem) -> tuple[object, ...]:
        out: list[object] = []
        for value in dataclasses.astuple(item):
            if isinstance(value, float):
                out.append("nan" if math.isnan(value) else float(np.float32(value)))
            else:
                out.append(int(value))
        return tuple(out)

    return [key(i) for i in a] == [key(i) for i in b]


def client(stack: Stack) -> MissionClient:
    stack.gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
    return MissionClient(stack.gcs.link, system_id=255, target_system=1)


class MavProxyConsole:
    """A running MAVProxy, driven through its console."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.proc = proc

    def say(self, command: str, answer: str, timeout_s: float = 30.0) -> list[str]:
        """Type ``command``; its output lines up to the first containing ``answer``."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return _read_until(self.proc, answer, timeout_s)


@contextmanager
def mavproxy(
    tmp_path: Path, port: int, modules: str = "wp,cmdlong,param"
) -> Iterator[MavProxyConsole]:
    """MAVProxy listening on udpin:127.0.0.1:``port`` with ``modules``, once it has
    detected vehicle 1:1; killed on the way out."""
    proc = subprocess.Popen(
        [
            str(Path(sys.executable).parent / "mavproxy.py"),
            f"--master=udpin:127.0.0.1:{port}",
            f"--state-basedir={tmp_path}",
            f"--default-modules={modules}",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=tmp_path,
    )
    try:
        _read_until(proc, "Detected vehicle 1:1", 30.0)
        yield MavProxyConsole(proc)
    finally:
        proc.kill()  # its threads outlive SIGTERM; nothing of it is needed any more
        proc.wait(timeout=10)
        if proc.stdout is not None:
            proc.stdout.close()


def _read_until(proc: subprocess.Popen[str], want: str, timeout_s: float) -> list[str]:
    """MAVProxy's output lines up to the first containing ``want`` (deadline in wall time)."""
    assert proc.stdout is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], deadline - time.monotonic())
        if not ready:
            break
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if want in line:
            return lines
    raise AssertionError(f"MAVProxy never said {want!r}; it said:\n{''.join(lines)}")
