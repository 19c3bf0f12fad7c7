"""The stack launcher: asr-sitl and asr-autopilot as real processes on 127.0.0.1 and a
ground station talking to the autopilot; what asr-demo, asr-sweep's SITL runs, the
system benchmarks, the soak and the process tests all start.

It owns the two command lines (built from :class:`SitlOptions` and
:class:`AutopilotOptions`: a test that needs an odd one builds it here and changes only
what it is about), the free ports, the process group, the ground-station link, liveness
(heartbeats awaited with a deadline; a dead process reported with its stderr's tail) and
the way down: the autopilot first, so it drains its neutral overrides into a SITL still
listening, then the SITL; each SIGTERMed, waited for, SIGKILLed if it does not exit.

The processes are started as ``python -m`` of their modules with this interpreter, so
they run the code this process imports (an installed package, or PYTHONPATH inherited).
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType

from asr_autopilot.errors import AsrError
from asr_autopilot.gcs.groundstation import GroundStation
from asr_autopilot.io.links import free_udp_port
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.signing import SigningKey
from asr_autopilot.sim.processes import STOP_TIMEOUT_S, ProcessGroup, stop

SITL_MODULE = "sitl.cli"
"""asr-sitl's entry point, run as ``python -m``."""
AUTOPILOT_MODULE = "asr_autopilot.cli.autopilot"
"""asr-autopilot's entry point, run as ``python -m``."""
HOST = "127.0.0.1"
HEARTBEAT_TIMEOUT_S = 30.0
"""Wall seconds the autopilot has to send its first HEARTBEAT."""
TAIL_LINES = 15
"""Lines of a process's stderr shown when it died."""


def udpin(port: int) -> str:
    """The pymavlink URL listening on ``port`` of 127.0.0.1."""
    return f"udpin:{HOST}:{port}"


def udpout(port: int) -> str:
    """The pymavlink URL sending to ``port`` of 127.0.0.1."""
    return f"udpout:{HOST}:{port}"


def python_module(module: str, python: str | None = None) -> list[str]:
    """``python -m module`` with this interpreter unless ``python`` names another."""
    return [python or sys.executable, "-m", module]


@dataclass(frozen=True)
class SitlOptions:
    """What asr-sitl is given besides where it listens."""

    lockstep: bool = True
    """Step the physics on the autopilot's handshakes (else real time or ``speedup_x``)."""
    truth: Path | None = None
    """The truth file (``--truth``)."""
    seed: int | None = None
    duration_s: float | None = None
    """Simulated seconds before it exits by itself (``--duration``)."""
    speedup_x: float | None = None
    """Times real time, without lockstep (``--speedup``)."""
    profile: str | None = None
    """The sensor profile (``--profile``, e.g. pool)."""
    config: Path | None = None
    key_file: Path | None = None
    """A signing key file for the vehicle link."""
    extra: tuple[str, ...] = ()
    """Further arguments, last (so they win over the ones above)."""

    def command(self, listen: str, python: str | None = None) -> list[str]:
        """asr-sitl's command line, listening on ``listen`` (a pymavlink URL)."""
        cmd = [*python_module(SITL_MODULE, python), "--listen", listen]
        if self.profile is not None:
            cmd += ["--profile", self.profile]
        if self.lockstep:
            cmd.append("--lockstep")
        if self.truth is not None:
            cmd += ["--truth", str(self.truth)]
        if self.duration_s is not None:
            cmd += ["--duration", f"{self.duration_s:g}"]
        if self.seed is not None:
            cmd += ["--seed", str(self.seed)]
        if self.speedup_x is not None:
            cmd += ["--speedup", f"{self.speedup_x:g}"]
        if self.config is not None:
            cmd += ["--config", str(self.config)]
        if self.key_file is not None:
            cmd += ["--key-file", str(self.key_file)]
        return [*cmd, *self.extra]


@dataclass(frozen=True)
class AutopilotOptions:
    """What asr-autopilot is given besides its two links."""

    config: Path | None = None
    params: Path | None = None
    """Its parameter file (``--params``)."""
    mission: Path | None = None
    """Its mission file (``--mission``)."""
    rrd: Path | None = None
    """Record to this Rerun file (``--rrd``)."""
    gcs_key_file: Path | None = None
    vehicle_key_file: Path | None = None
    extra: tuple[str, ...] = ()
    """Further arguments, last (so they win over the ones above)."""

    def command(self, vehicle: str, gcs: str | None = None, python: str | None = None) -> list[str]:
        """asr-autopilot's command line on the ``vehicle`` and ``gcs`` links (URLs)."""
        cmd = [*python_module(AUTOPILOT_MODULE, python), "--vehicle", vehicle]
        if gcs is not None:
            cmd += ["--gcs", gcs]
        if self.config is not None:
            cmd += ["--config", str(self.config)]
        if self.rrd is not None:
            cmd += ["--rrd", str(self.rrd)]
        if self.params is not None:
            cmd += ["--params", str(self.params)]
        if self.mission is not None:
            cmd += ["--mission", str(self.mission)]
        if self.gcs_key_file is not None:
            cmd += ["--gcs-key-file", str(self.gcs_key_file)]
        if self.vehicle_key_file is not None:
            cmd += ["--vehicle-key-file", str(self.vehicle_key_file)]
        return [*cmd, *self.extra]


@dataclass(frozen=True)
class Ports:
    """The UDP ports on 127.0.0.1: where the SITL and the ground station listen, and
    where the autopilot sends (the same unless a relay sits between)."""

    sitl: int
    gcs: int
    autopilot_vehicle: int
    autopilot_gcs: int

    @classmethod
    def pick(cls) -> Ports:
        """Two free ports, distinct, the autopilot sending straight to them. Each probe's
        socket is closed before the next, so the kernel may hand the same port out twice;
        then the second is drawn again."""
        sitl = free_udp_port()
        gcs = free_udp_port()
        while gcs == sitl:
            gcs = free_udp_port()
        return cls(sitl, gcs, sitl, gcs)


@dataclass(frozen=True)
class StackOptions:
    """One stack: the two processes' options and where their output goes."""

    logs: Path
    """Folder of the processes' logs."""
    sitl: SitlOptions = field(default_factory=SitlOptions)
    autopilot: AutopilotOptions = field(default_factory=AutopilotOptions)
    sitl_log: str = "sitl.log"
    autopilot_log: str = "autopilot.log"
    log_stdout: bool = True
    """Their stdout goes to the log too (else it is discarded)."""
    gcs_signing: SigningKey | None = None
    """The ground station signs with this key and hears only what is signed with it."""
    stop_timeout_s: float = STOP_TIMEOUT_S


class ProcessDiedError(AsrError, RuntimeError):
    """asr-sitl or asr-autopilot exited while the stack was wanted running."""


class Stack:
    """asr-sitl, asr-autopilot and a :class:`GroundStation`; always stopped by :meth:`close`
    (a context manager)."""

    def __init__(self, options: StackOptions, ports: Ports | None = None) -> None:
        self.options = options
        self.ports = ports or Ports.pick()
        self.group = ProcessGroup(stop_timeout_s=options.stop_timeout_s)
        options.logs.mkdir(parents=True, exist_ok=True)
        self.sitl_log = options.logs / options.sitl_log
        self.autopilot_log = options.logs / options.autopilot_log
        self.sitl_command = options.sitl.command(udpin(self.ports.sitl))
        self.autopilot_command = options.autopilot.command(
            udpout(self.ports.autopilot_vehicle), udpout(self.ports.autopilot_gcs)
        )
        self.gcs = GroundStation(udpin(self.ports.gcs), signing=options.gcs_signing)
        try:
            self.sitl = self._start(self.sitl_command, self.sitl_log)
            self.autopilot = self._start(self.autopilot_command, self.autopilot_log)
        except BaseException:
            self.close()
            raise

    def _start(self, cmd: list[str], log: Path) -> subprocess.Popen[bytes]:
        return self.group.start(cmd, log, stdout=self.options.log_stdout)

    # ------------------------------------------------------------ liveness
    def alive(self) -> bool:
        """Both processes run."""
        return self.sitl.poll() is None and self.autopilot.poll() is None

    def check_alive(self) -> None:
        """Raise :class:`ProcessDiedError`, with its status and stderr's tail, if either
        process has exited."""
        for proc, name, log in (
            (self.sitl, "asr-sitl", self.sitl_log),
            (self.autopilot, "asr-autopilot", self.autopilot_log),
        ):
            if proc.poll() is not None:
                raise ProcessDiedError(
                    f"{name} exited early with status {proc.returncode}; "
                    f"the end of {log}:\n{tail(log)}"
                )

    def wait_heartbeat(self, timeout_s: float = HEARTBEAT_TIMEOUT_S) -> Incoming:
        """The autopilot's first HEARTBEAT (system 1), both processes alive meanwhile."""

        def heard() -> bool:
            self.check_alive()
            return self.gcs.last_vehicle_heartbeat() is not None

        self.gcs.until(heard, timeout_s, what="the autopilot's HEARTBEAT")
        beat = self.gcs.last_vehicle_heartbeat()
        assert beat is not None
        return beat

    def stderr_tail(self, lines: int = TAIL_LINES) -> str:
        """The last ``lines`` of both logs."""
        return "\n".join(
            f"{log.name}:\n{tail(log, lines)}" for log in (self.sitl_log, self.autopilot_log)
        )

    # ------------------------------------------------------------ restarts
    def restart_sitl(self, cmd: list[str] | None = None) -> subprocess.Popen[bytes]:
        """A new SITL (after the old one stopped): ``cmd``, by default the same command."""
        self.sitl = self._start(cmd or self.sitl_command, self.sitl_log.with_suffix(".2.log"))
        return self.sitl

    def restart_autopilot(
        self, cmd: list[str] | None = None, log: Path | None = None
    ) -> subprocess.Popen[bytes]:
        """A new autopilot (after the old one stopped) on the same files by default."""
        out = log or self.autopilot_log.with_suffix(f".{len(self.group.procs)}.log")
        self.autopilot = self._start(cmd or self.autopilot_command, out)
        return self.autopilot

    # --------------------------------------------------------------- close
    def close(self) -> None:
        """The autopilot down first (its neutral overrides reach a listening SITL), then
        the SITL, then everything else started; the ground station's link last."""
        try:
            for proc in (getattr(self, "autopilot", None), getattr(self, "sitl", None)):
                if proc is not None:
                    stop(proc, self.options.stop_timeout_s)
            self.group.close()
        finally:
            self.gcs.close()

    def __enter__(self) -> Stack:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def tail(path: Path, lines: int = TAIL_LINES) -> str:
    """The last ``lines`` lines of the text file ``path`` ("" if it cannot be read)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
    return "\n".join(text.splitlines()[-lines:])
