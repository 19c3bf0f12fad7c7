"""Start asr-sitl as a real process on a free 127.0.0.1 UDP port, for the tests."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from asr_autopilot.io.links import free_udp_port
from asr_autopilot.sim.stack import SitlOptions, udpin
from sitl.client import SitlClient
from sitl.settings import SitlConfig


@dataclass
class RunningSitl:
    """A started asr-sitl and a client connected to it."""

    proc: subprocess.Popen[str]
    port: int
    truth: Path | None
    client: SitlClient

    def stop(self, timeout_s: float = 10.0) -> int:
        """SIGTERM, then wait for a clean exit; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.terminate()
        return self.proc.wait(timeout=timeout_s)


@contextmanager
def running_sitl(
    *args: str, truth: Path | None = None, lockstep: bool = False
) -> Iterator[RunningSitl]:
    """``asr-sitl --listen udpin:127.0.0.1:<free port> *args`` for the with-block (the
    command line from :class:`asr_autopilot.sim.stack.SitlOptions`)."""
    port = free_udp_port()
    cmd = SitlOptions(lockstep=lockstep, truth=truth, extra=args).command(udpin(port))
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    client = SitlClient(f"udpout:127.0.0.1:{port}")
    client.alive = lambda: proc.poll() is None
    run = RunningSitl(proc=proc, port=port, truth=truth, client=client)
    try:
        yield run
    finally:
        client.close()
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=10)
        if proc.stdout is not None:
            proc.stdout.close()
        if proc.stderr is not None:
            proc.stderr.close()


NEUTRAL = 1500


@contextmanager
def running_sitl_lockstep(truth: Path | None, *args: str) -> Iterator[RunningSitl]:
    """asr-sitl in lockstep with the pool profile and the shipped config."""
    with running_sitl(*args, truth=truth, lockstep=True) as run:
        yield run


def jet_thrusts(pulses_us: Sequence[int], config: SitlConfig) -> npt.NDArray[np.float64]:
    """Steady thrust (N) of each jet at ``pulses_us``, as the plant makes it."""
    jets = config.vehicle.thrusters
    pwm = config.vehicle.pwm
    thrust = np.array(
        [
            float(pwm.pwm_to_thrust(p, j.max_forward_n, j.max_reverse_n, j.reversed)[0])
            for p, j in zip(pulses_us, jets, strict=True)
        ]
    )
    factor = config.plant.reverse_thrust_factor
    return np.where(thrust < 0.0, thrust * factor, thrust)
