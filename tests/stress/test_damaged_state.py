"""asr-autopilot starts whatever is in its state folder (issue 20).

For each kind of damage (bytes that are not UTF-8, JSON nested 100000 deep, a file over
its size cap, a directory in the file's place) all three state files (params.json,
mission.json, fence.json) are damaged that way and the real asr-autopilot is started on
them: it must warn of each file, naming it, print its start-up line, run its loop (its
MAVLink heartbeats reach the ground station's port), stop on SIGTERM with status 0, and
leave each file set aside as ``<name>.corrupt``; started again, it says nothing of them.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from asr_autopilot.io.mission_store import FENCE_FILE_MAX_BYTES, MISSION_FILE_MAX_BYTES
from asr_autopilot.settings.params import PARAMS_FILE_MAX_BYTES
from asr_autopilot.sim.stack import AutopilotOptions, udpout
from asr_autopilot.version import __version__

STATE_FILES = {
    "params.json": PARAMS_FILE_MAX_BYTES,
    "mission.json": MISSION_FILE_MAX_BYTES,
    "fence.json": FENCE_FILE_MAX_BYTES,
}
"""Each state file and its size cap, bytes."""
START_TIMEOUT_S = 30.0
"""Longest wait for the start-up line and the first heartbeat (a cold numba cache)."""
STOP_TIMEOUT_S = 15.0
MAVLINK2_MAGIC = 0xFD
STARTUP_LINE = f"asr-autopilot {__version__}: vehicle "
VALID_TEXT = {
    "params.json": '{"version": 1, "params": {"FS_GCS_TMO": 20.0}}',
    "mission.json": '{"version": 1, "items": []}',
    "fence.json": '{"version": 1, "items": []}',
}
"""A valid file of each kind: the oversized damage is one padded past its cap."""


def _not_utf8(path: Path, _cap: int) -> str:
    path.write_bytes(VALID_TEXT[path.name].encode("utf-16"))  # as an editor may save it
    return "corrupt (UnicodeDecodeError)" if path.name == "params.json" else "not UTF-8"


def _nested(path: Path, _cap: int) -> str:
    path.write_bytes(b"[" * 100000)
    return "nested too deep"


def _oversized(path: Path, cap: int) -> str:
    text = VALID_TEXT[path.name].encode("utf-8")
    path.write_bytes(text + b" " * (cap + 1 - len(text)))
    return f"too large ({cap + 1} bytes, at most {cap})"


def _directory(path: Path, _cap: int) -> str:
    (path / "inside").mkdir(parents=True)
    return "a directory, not a file"


DAMAGE: dict[str, Callable[[Path, int], str]] = {
    "not-utf8": _not_utf8,
    "nested-100000": _nested,
    "oversized": _oversized,
    "directory": _directory,
}
"""How to damage a state file; each returns the reason its warning must give."""


class Autopilot:
    """asr-autopilot on the state folder, its GCS link a UDP port this test listens on."""

    def __init__(self, state: Path) -> None:
        self.gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gcs.bind(("127.0.0.1", 0))
        vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        vehicle.bind(("127.0.0.1", 0))  # a port held by nobody that answers
        self.vehicle = vehicle
        options = AutopilotOptions(params=state / "params.json", mission=state / "mission.json")
        cmd = options.command(udpout(vehicle.getsockname()[1]), udpout(self.gcs.getsockname()[1]))
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.err = b""

    def read_until(self, done: Callable[[str], bool], timeout_s: float) -> str:
        """Read stderr until ``done(text so far)`` or the deadline (then fail)."""
        assert self.proc.stderr is not None
        fd = self.proc.stderr.fileno()
        deadline = time.monotonic() + timeout_s
        while not done(self.text()):
            left = deadline - time.monotonic()
            assert left > 0, f"timed out; stderr so far:\n{self.text()}"
            if select.select([fd], [], [], left)[0]:
                chunk = os.read(fd, 65536)
                assert chunk, f"stderr closed (exit {self.proc.wait()}):\n{self.text()}"
                self.err += chunk
        return self.text()

    def heartbeat(self, timeout_s: float) -> None:
        """Wait for a MAVLink 2 frame on the GCS port: the loop is running."""
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            assert left > 0, f"no MAVLink from the autopilot; stderr:\n{self.text()}"
            if select.select([self.gcs], [], [], left)[0]:
                data = self.gcs.recv(65536)
                if data and data[0] == MAVLINK2_MAGIC:
                    return

    def stop(self) -> int:
        """SIGTERM, then the exit status (everything it wrote to stderr is read)."""
        self.proc.send_signal(signal.SIGTERM)
        assert self.proc.stderr is not None
        rest, _ = self.proc.communicate(timeout=STOP_TIMEOUT_S)
        self.err += rest or b""
        return self.proc.returncode

    def text(self) -> str:
        return self.err.decode("utf-8", errors="replace")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=STOP_TIMEOUT_S)
        if self.proc.stderr is not None:
            self.proc.stderr.close()
        self.gcs.close()
        self.vehicle.close()


def _started(text: str) -> bool:
    """Whether ``text`` holds the start-up line (printed once the state is loaded)."""
    return any(line.startswith(STARTUP_LINE) for line in text.splitlines())


def _run(state: Path) -> str:
    """Start asr-autopilot on ``state``, see it run, stop it; its stderr."""
    autopilot = Autopilot(state)
    try:
        autopilot.read_until(_started, START_TIMEOUT_S)
        autopilot.heartbeat(START_TIMEOUT_S)
        assert autopilot.proc.poll() is None, autopilot.text()
        status = autopilot.stop()
        assert status == 0, f"exit {status}:\n{autopilot.text()}"
        return autopilot.text()
    finally:
        autopilot.close()


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_the_autopilot_starts_on_damaged_state_files(tmp_path: Path, damage: str) -> None:
    reasons = {name: DAMAGE[damage](tmp_path / name, cap) for name, cap in STATE_FILES.items()}
    text = _run(tmp_path)
    assert "Traceback" not in text, text
    for name, reason in reasons.items():
        path = tmp_path / name
        warned = [line for line in text.splitlines() if f"{path}:" in line and "WARNING" in line]
        assert len(warned) == 1, f"{name}: {warned}\n{text}"
        assert reason in warned[0] and f"kept as {name}.corrupt" in warned[0], warned[0]
        assert (tmp_path / f"{name}.corrupt").exists(), sorted(os.listdir(tmp_path))
        assert not path.exists(), f"{name} still in place"
    if damage == "not-utf8":  # once: the next start finds no file and says nothing of it
        again = _run(tmp_path)
        warned = [line for line in again.splitlines() if "WARNING" in line and ".json" in line]
        assert warned == [], again
