"""The whole stack as real processes on 127.0.0.1: asr-sitl, asr-autopilot, a ground station."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from asr_autopilot.gcs.groundstation import GroundStation
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES, make_scenario
from asr_autopilot.io.links import free_udp_port
from asr_autopilot.io.signing import load_key
from asr_autopilot.settings.config import config_dir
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


@dataclass
class Stack:
    """The running processes and the ground station talking to the autopilot."""

    sitl: subprocess.Popen[str]
    autopilot: subprocess.Popen[str]
    gcs: GroundStation
    truth: Path
    sitl_port: int
    params: Path
    autopilot_cmd: list[str]
    proxy: UdpProxy | None = None
    """The GCS link's fault-injecting relay (``gcs_faults``)."""
    vehicle_proxy: UdpProxy | None = None
    """The vehicle link's fault-injecting relay (``vehicle_faults``)."""

    def alive(self) -> bool:
        return self.sitl.poll() is None and self.autopilot.poll() is None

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
        out = []
        for proc in (self.sitl, self.autopilot):
            if proc.poll() is not None and proc.stderr is not None:
                out.append(proc.stderr.read())
        return "\n".join(out)


def _popen(cmd: Sequence[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(list(cmd), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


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
    """asr-sitl (lockstep, truth file), asr-autopilot and a GroundStation for the block.

    With ``gcs_faults`` the GCS link runs through a :class:`UdpProxy` with those faults
    both ways (``stack.proxy``); with ``vehicle_faults`` the vehicle link does
    (``stack.vehicle_proxy``). ``gcs_key``: a signing key file for the GCS link, used by
    the autopilot and the GroundStation; ``vehicle_key``: one for the vehicle link, used
    by the autopilot and the SITL.
    """
    tmp_path.mkdir(parents=True, exist_ok=True)
    sitl_port, gcs_port = free_udp_port(), free_udp_port()
    proxy = None if gcs_faults is None else UdpProxy(gcs_port, gcs_faults, seed=7)
    autopilot_gcs_port = gcs_port if proxy is None else proxy.port
    vehicle_proxy = None if vehicle_faults is None else UdpProxy(sitl_port, vehicle_faults, seed=11)
    autopilot_vehicle_port = sitl_port if vehicle_proxy is None else vehicle_proxy.port
    truth = tmp_path / "truth.npz"
    params = tmp_path / "params.json"
    sitl_cmd = [
        sys.executable,
        "-m",
        "sitl.cli",
        "--listen",
        f"udpin:127.0.0.1:{sitl_port}",
        "--truth",
        str(truth),
        *(["--lockstep"] if lockstep else []),
        *([] if vehicle_key is None else ["--key-file", str(vehicle_key)]),
        *sitl_args,
    ]
    ap_cmd = [
        sys.executable,
        "-m",
        "asr_autopilot.cli.autopilot",
        "--vehicle",
        f"udpout:127.0.0.1:{autopilot_vehicle_port}",
        "--gcs",
        f"udpout:127.0.0.1:{autopilot_gcs_port}",
        "--params",
        str(params),
        "--mission",
        str(tmp_path / "mission.json"),
        *([] if gcs_key is None else ["--gcs-key-file", str(gcs_key)]),
        *([] if vehicle_key is None else ["--vehicle-key-file", str(vehicle_key)]),
        *autopilot_args,
    ]
    signing = None if gcs_key is None else load_key(gcs_key)
    gcs = GroundStation(f"udpin:127.0.0.1:{gcs_port}", signing=signing)
    sitl = _popen(sitl_cmd)
    autopilot = _popen(ap_cmd)
    stack = Stack(sitl, autopilot, gcs, truth, sitl_port, params, ap_cmd, proxy, vehicle_proxy)
    try:
        yield stack
    finally:
        gcs.close()
        for relay in (proxy, vehicle_proxy):
            if relay is not None:
                relay.close()
        for proc in (stack.autopilot, stack.sitl):
            if proc.poll() is None:
                proc.terminate()
        for proc in (stack.autopilot, stack.sitl):
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
            if proc.stderr is not None:
                proc.stderr.close()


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
