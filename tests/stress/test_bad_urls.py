"""Every CLI that takes a MAVLink link address refuses a bad one like a Unix tool (issue
20, item 5): exit status 2 and one line on stderr, ``PROG: <which> link URL: reason``,
never a traceback. asr-sitl's --listen used to end in pymavlink's OverflowError or
ValueError; asr-autopilot's --vehicle and --gcs and asr-mission's --connect are held
to the same. A port another socket holds is one line too.

Each case is a real process. They are started together (asr-autopilot imports the
whole controller: seconds each), and each parametrised test reads its own result.
"""

from __future__ import annotations

import socket
import subprocess
import sys
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest

from asr_autopilot.io.links import free_udp_port
from asr_autopilot.sim.stack import AutopilotOptions, SitlOptions, udpout

#: Processes run at once (the machine's cores are shared with other work).
PARALLEL = 4
#: Longest a refusal may take, s: a process still running by then took the URL.
DEADLINE_S = 60.0

BAD_URLS = {
    "port 99999": "udpin:127.0.0.1:99999",
    "port -1": "udpin:127.0.0.1:-1",
    "unknown scheme": "garbage://x",
    "missing port": "udpin:127.0.0.1",
    "empty host": "udpin::14550",
    "no such serial device": "{tmp}/no-such-dir/ttyASR0",
    "port in use": "tcpin:127.0.0.1:{busy}",
}
CLIS = {
    "asr-sitl --listen": "asr-sitl",
    "asr-mission --connect": "asr-mission",
    "asr-autopilot --vehicle": "asr-autopilot",
    "asr-autopilot --gcs": "asr-autopilot",
}
#: --gcs goes through the same check as --vehicle: a few cases show it is wired.
GCS_CASES = ("port 99999", "unknown scheme", "port in use")
CASES = [
    (cli, case)
    for cli in CLIS
    for case in BAD_URLS
    if cli != "asr-autopilot --gcs" or case in GCS_CASES
]


@dataclass(frozen=True)
class Run:
    url: str
    returncode: int
    stderr: str


def _command(cli: str, url: str, tmp: Path) -> list[str]:
    if cli == "asr-sitl --listen":
        return SitlOptions(lockstep=False, duration_s=1).command(url)
    if cli == "asr-mission --connect":
        py = sys.executable
        return [py, "-m", "asr_autopilot.cli.mission", "--connect", url, "--retries", "0", "clear"]
    autopilot = AutopilotOptions(params=tmp / "params.json", mission=tmp / "mission.json")
    if cli == "asr-autopilot --vehicle":
        return autopilot.command(url)
    return autopilot.command(udpout(free_udp_port()), url)


def _run(cli: str, url: str, tmp: Path) -> Run:
    done = subprocess.run(
        _command(cli, url, tmp), capture_output=True, text=True, timeout=DEADLINE_S, check=False
    )
    return Run(url, done.returncode, done.stderr)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Run]:
    """Every (CLI, case) of CASES run once, PARALLEL at a time, while a TCP port is held."""
    tmp = tmp_path_factory.mktemp("bad-urls")
    jobs: dict[tuple[str, str], Future[Run]] = {}
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        busy = holder.getsockname()[1]
        with ThreadPoolExecutor(PARALLEL) as pool:
            for cli, case in CASES:
                url = BAD_URLS[case].format(tmp=tmp, busy=busy)
                folder = tmp / f"{len(jobs)}"
                folder.mkdir()
                jobs[cli, case] = pool.submit(_run, cli, url, folder)
            return {key: job.result() for key, job in jobs.items()}


@pytest.mark.parametrize(("cli", "case"), CASES)
def test_a_bad_url_is_one_line_naming_it_and_exit_2(
    runs: dict[tuple[str, str], Run], cli: str, case: str
) -> None:
    run = runs[cli, case]
    lines = run.stderr.splitlines()
    assert "Traceback" not in run.stderr, run.stderr
    assert run.returncode == 2, (run.returncode, run.stderr)
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith(f"{CLIS[cli]}: "), lines[0]
    assert run.url in lines[0], lines[0]
