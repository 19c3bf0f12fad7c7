"""The whole stack for the tests, a thin layer on :mod:`asr_autopilot.sim.stack`: asr-sitl,
asr-autopilot and a ground station as real processes on 127.0.0.1, with relays that
inject faults, signing keys, and the truth's cross-track error."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import numpy.typing as npt

from asr_autopilot.guidance.scenarios import SCENARIO_NAMES, make_scenario
from asr_autopilot.io.signing import load_key
from asr_autopilot.settings.config import config_dir
from asr_autopilot.sim import stack as sim_stack
from sitl.truth import read_truth
from tests.harness.udp_proxy import Faults, UdpProxy

FloatArray = npt.NDArray[np.float64]


def sitl_config(tmp_path: Path, **plant: float) -> Path:
    """A copy of config/sitl.toml with ``plant`` keys replaced (e.g. current_east_m_s)."""
    text = (config_dir() / "sitl.toml").read_text(encoding="utf-8")
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if key == "vehicle":
            lines.append(f'vehicle = "{config_dir() / "vehicle.toml"}"')
        elif key in plant:
            lines.append(f"{key} = {plant[key]}")
        else:
            lines.append(line)
    path = tmp_path / "sitl.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


class Stack(sim_stack.Stack):
    """The running processes and the ground station talking to the autopilot, with the
    files and the fault-injecting relays the tests look at."""

    def __init__(
        self,
        options: sim_stack.StackOptions,
        ports: sim_stack.Ports,
        proxy: UdpProxy | None = None,
        vehicle_proxy: UdpProxy | None = None,
    ) -> None:
        self.proxy = proxy
        """The GCS link's fault-injecting relay (``gcs_faults``)."""
        self.vehicle_proxy = vehicle_proxy
        """The vehicle link's fault-injecting relay (``vehicle_faults``)."""
        super().__init__(options, ports)

    @property
    def truth(self) -> Path:
        truth = self.options.sitl.truth
        assert truth is not None
        return truth

    @property
    def params(self) -> Path:
        params = self.options.autopilot.params
        assert params is not None
        return params

    @property
    def sitl_port(self) -> int:
        return self.ports.sitl

    @property
    def autopilot_cmd(self) -> list[str]:
        return self.autopilot_command

    def wait_sitl(self, timeout_s: float = 120.0) -> None:
        """Wait (listening) until the SITL's --duration ends and it has exited."""
        self.gcs.until(lambda: self.sitl.poll() is not None, timeout_s, what="SITL exit")

    def engage(self, path: str | None = None, timeout_s: float = 60.0) -> None:
        """Choose ``path`` for TRACK, arm as soon as the EKF allows it, fly TRACK."""
        gcs = self.gcs
        gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
        if path is not None:
            index = SCENARIO_NAMES.index(path)
            assert gcs.param_set("TRK_PATH", index) == index

        def accepted(ask: Callable[[], int]) -> Callable[[], bool]:
            def check() -> bool:
                if not self.alive():
                    raise RuntimeError(f"a process died: {self.stderr()}")
                return ask() == 0

            return check

        # Both are refused while a start-up failsafe is active (no vehicle data yet).
        gcs.until(accepted(lambda: gcs.set_mode("track", 5.0)), timeout_s, what="TRACK accepted")
        gcs.until(accepted(lambda: gcs.arm(5.0)), timeout_s, what="arming accepted")

    def stderr(self) -> str:
        """The stderr of each process that has exited."""
        out = []
        for proc, log in ((self.sitl, self.sitl_log), (self.autopilot, self.autopilot_log)):
            if proc.poll() is not None:
                out.append(log.read_text(encoding="utf-8", errors="replace"))
        return "\n".join(out)

    def close(self) -> None:
        try:
            super().close()
        finally:
            for relay in (self.proxy, self.vehicle_proxy):
                if relay is not None:
                    relay.close()


@contextmanager
def running_stack(
    tmp_path: Path,
    sitl_args: Sequence[str] = (),
    autopilot_args: Sequence[str] = (),
    lockstep: bool = True,
    gcs_faults: Faults | None = None,
    vehicle_faults: Faults | None = None,
    gcs_key: Path | None = None,
    vehicle_key: Path | None = None,
) -> Iterator[Stack]:
    """asr-sitl (lockstep, truth file), asr-autopilot and a GroundStation for the block,
    started by :class:`asr_autopilot.sim.stack.Stack` (their stderr in ``tmp_path``).

    With ``gcs_faults`` the GCS link runs through a :class:`UdpProxy` with those faults
    both ways (``stack.proxy``); with ``vehicle_faults`` the vehicle link does
    (``stack.vehicle_proxy``). ``gcs_key``: a signing key file for the GCS link, used by
    the autopilot and the GroundStation; ``vehicle_key``: one for the vehicle link, used
    by the autopilot and the SITL.
    """
    tmp_path.mkdir(parents=True, exist_ok=True)
    picked = sim_stack.Ports.pick()
    proxy = None if gcs_faults is None else UdpProxy(picked.gcs, gcs_faults, seed=7)
    vehicle_proxy = (
        None if vehicle_faults is None else UdpProxy(picked.sitl, vehicle_faults, seed=11)
    )
    ports = sim_stack.Ports(
        sitl=picked.sitl,
        gcs=picked.gcs,
        autopilot_vehicle=picked.sitl if vehicle_proxy is None else vehicle_proxy.port,
        autopilot_gcs=picked.gcs if proxy is None else proxy.port,
    )
    options = sim_stack.StackOptions(
        logs=tmp_path,
        sitl=sim_stack.SitlOptions(
            lockstep=lockstep,
            truth=tmp_path / "truth.npz",
            key_file=vehicle_key,
            extra=tuple(sitl_args),
        ),
        autopilot=sim_stack.AutopilotOptions(
            params=tmp_path / "params.json",
            mission=tmp_path / "mission.json",
            gcs_key_file=gcs_key,
            vehicle_key_file=vehicle_key,
            extra=tuple(autopilot_args),
        ),
        sitl_log="sitl.stderr.log",
        autopilot_log="autopilot.stderr.log",
        log_stdout=False,
        gcs_signing=None if gcs_key is None else load_key(gcs_key),
    )
    try:
        stack = Stack(options, ports, proxy, vehicle_proxy)
    except BaseException:
        for relay in (proxy, vehicle_proxy):
            if relay is not None:
                relay.close()
        raise
    with stack:
        yield stack


def key_file(
    directory: Path, passphrase: str = "tank-test-passphrase", name: str = "signing.key"
) -> Path:
    """A signing key file ``directory/name`` holding ``passphrase``, owner-only."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / name
    path.write_text(passphrase + "\n", encoding="ascii")
    path.chmod(0o600)
    return path


def truth_xte(
    truth: Path, path: str, speed_m_s: float = 0.2, corner_m: float = 0.5
) -> tuple[FloatArray, FloatArray]:
    """(t_s, signed cross-track error) of the true track against TRACK's ``path``."""
    t = read_truth(truth)
    scenario = make_scenario(path, speed_m_s, corner_m)
    every = 10  # 20 Hz of the 200 Hz truth
    ts, n, e = t["t_s"][::every], t["north_m"][::every], t["east_m"][::every]
    p = scenario.trajectory.path
    xte = np.array([p.nearest(float(a), float(b)).cross_track_m for a, b in zip(n, e, strict=True)])
    return np.asarray(ts, dtype=np.float64), xte


def rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))
