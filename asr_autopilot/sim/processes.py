"""Child processes of the programs that run the whole stack (asr-demo, the benchmarks,
the soak): started with their output in log files, always stopped; and what one costs,
read from /proc (Linux)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import BinaryIO

STOP_TIMEOUT_S = 10.0
"""Wall seconds a process has to exit after SIGTERM before it is killed."""


def stop(proc: subprocess.Popen[bytes], timeout_s: float = STOP_TIMEOUT_S) -> int:
    """SIGTERM ``proc`` if it runs, SIGKILL it if it has not exited ``timeout_s`` later;
    its exit status."""
    if proc.poll() is None:
        proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=timeout_s)
    return proc.returncode


class ProcessGroup:
    """Processes started together and stopped together by :meth:`close`."""

    def __init__(self, stop_timeout_s: float = STOP_TIMEOUT_S) -> None:
        self.stop_timeout_s = stop_timeout_s
        self.procs: list[subprocess.Popen[bytes]] = []
        self._logs: list[BinaryIO] = []

    def start(self, cmd: list[str], log: Path, *, stdout: bool = True) -> subprocess.Popen[bytes]:
        """Start ``cmd`` with its stderr, and its stdout unless ``stdout`` is False (then
        discarded), written to ``log``."""
        out = log.open("wb")
        self._logs.append(out)
        if stdout:
            proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)
        else:
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=out)
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        """SIGTERM every process still running (the last started first), wait for each,
        SIGKILL any that does not exit in time; close the logs."""
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs:
            stop(proc, self.stop_timeout_s)
        for out in self._logs:
            out.close()


def cpu_ticks(pid: int) -> int:
    """utime + stime of process ``pid`` (every thread), in clock ticks (SC_CLK_TCK)."""
    stat = Path(f"/proc/{pid}/stat").read_text(encoding="ascii")
    rest = stat[stat.rindex(")") + 2 :].split()  # fields from 3 (state) on
    return int(rest[11]) + int(rest[12])  # fields 14 and 15


def cpu_s(pid: int) -> float:
    """utime + stime of process ``pid`` (every thread), s."""
    return cpu_ticks(pid) / os.sysconf("SC_CLK_TCK")


def rss_kib(pid: int) -> int:
    """Resident memory of process ``pid`` (VmRSS), KiB."""
    for line in Path(f"/proc/{pid}/status").read_text(encoding="ascii").splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise OSError(f"no VmRSS in /proc/{pid}/status")
