"""asr-sweep as a user runs it: real processes (the sweep, its workers, SITL pairs over
UDP on 127.0.0.1), a local Ray, a sweep killed with kill -9 and resumed, a run that
hangs, a bad spec, the tune."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from asr_autopilot.settings.autopilot import load_flown_controller
from asr_autopilot.sweep.columns import METRIC_NAMES
from asr_autopilot.sweep.worker import PARENT_ENV

OFFLINE = """
runner = "offline"
duration_s = 20.0
timeout_s = 240
[axes]
scenario = ["line-y3"]
seed = [1, 2]
"""
SITL = """
runner = "sitl"
timeout_s = 240
[axes]
scenario = ["line-y3"]
seed = [1]
current_speed_m_s = [0.0, 0.05]
current_direction_deg = [90.0]
"mpc.prediction_horizon" = [40]
"""


def sweep(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "asr_autopilot.cli.sweep", *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        env=env,
    )


def start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "asr_autopilot.cli.sweep", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "results.csv").open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def spec_file(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def until(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.1)


def workers_of(pid: int) -> list[int]:
    """Worker processes of the asr-sweep process ``pid`` still running (they carry its
    pid in their environment)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            environ = Path(f"/proc/{entry}/environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"{PARENT_ENV}={pid}".encode() in environ:
            found.append(int(entry))
    return found


def by_id(table: list[dict[str, str]]) -> dict[str, dict[str, str]]:
    return {r["run_id"]: r for r in table}


@pytest.mark.parametrize("runner", ["offline", "sitl"])
def test_a_tiny_sweep_gives_the_same_table_on_the_pool_and_on_a_local_ray(
    tmp_path: Path, runner: str
) -> None:
    spec = spec_file(tmp_path, OFFLINE if runner == "offline" else SITL)
    pool = sweep(str(spec), "--out", str(tmp_path / "pool"), "--workers", "2")
    assert pool.returncode == 0, pool.stderr
    pytest.importorskip("ray", reason="the ray extra is not installed: the Ray half skipped")
    ray = sweep(str(spec), "--out", str(tmp_path / "ray"), "--ray", "local")
    assert ray.returncode == 0, ray.stderr
    a, b = by_id(rows(tmp_path / "pool")), by_id(rows(tmp_path / "ray"))
    assert len(a) == 2 and a.keys() == b.keys()
    for run_id, row in a.items():
        other = b[run_id]
        assert row["status"] == other["status"] == "ok", (row, other)
        for axis in ("scenario", "seed", "current_speed_m_s"):
            assert row.get(axis) == other.get(axis)
        for metric in METRIC_NAMES:
            if runner == "offline":  # the same computation: the same numbers
                assert row[metric] == other[metric], (metric, row, other)
            elif metric.startswith("cross_track_rms"):
                # a SITL pair arms at a wall-clock moment: its tracks differ a little
                assert math.isclose(float(row[metric]), float(other[metric]), abs_tol=0.01)
    summary = (tmp_path / "ray" / "summary.md").read_text(encoding="utf-8")
    assert "| line-y3 |" in summary
    assert (tmp_path / "pool" / "figures" / "box-cross_track_rms_converged_m.png").is_file()
    if runner == "sitl":  # each pair flew its own files: its current, its horizon
        for run_id, row in a.items():
            folder = tmp_path / "pool" / "runs" / run_id
            sitl = (folder / "sitl.toml").read_text(encoding="utf-8")
            assert f"current_east_m_s = {float(row['current_speed_m_s'])!r}" in sitl
            flown = load_flown_controller(folder / "autopilot.toml")
            assert flown.mpc.prediction_horizon == 40
            assert int(row["fallbacks"]) == 0


def test_a_sweep_killed_with_kill_9_resumes_and_loses_only_the_runs_in_flight(
    tmp_path: Path,
) -> None:
    spec = spec_file(tmp_path, OFFLINE.replace("seed = [1, 2]", "seed = [1, 2, 3, 4, 5, 6]"))
    out = tmp_path / "out"
    proc = start(str(spec), "--out", str(out), "--workers", "1", "--no-figures")
    try:
        until(lambda: (out / "results.csv").exists() and len(rows(out)) >= 2, 240, "two rows")
    finally:
        proc.kill()
        proc.wait(timeout=30)
    kept = (out / "results.csv").read_text(encoding="utf-8")
    before = rows(out)
    assert 2 <= len(before) < 6
    until(lambda: not workers_of(proc.pid), 30, "the killed sweep's workers to stop")
    again = sweep(str(spec), "--out", str(out), "--workers", "2", "--resume", "--no-figures")
    assert again.returncode == 0, again.stderr
    assert f"{len(before)} already in" in again.stderr, again.stderr
    after = rows(out)
    assert (out / "results.csv").read_text(encoding="utf-8").startswith(kept)
    assert len(after) == 6 and len({r["run_id"] for r in after}) == 6
    assert sorted(int(r["seed"]) for r in after) == [1, 2, 3, 4, 5, 6]
    assert all(r["status"] == "ok" for r in after), after


def test_a_run_that_hangs_is_killed_at_its_timeout_and_the_sweep_goes_on(
    tmp_path: Path,
) -> None:
    # 1000 RK4 substeps a control step over 300 s: 6000 steps of about 5 ms of plant
    # integration each, 30 s on the fastest day measured here (2026-12-25: 100 s took
    # 10 s, and a 100 s run once finished inside the 15 s), far past 15 s
    spec = spec_file(
        tmp_path,
        OFFLINE.replace("timeout_s = 240", "timeout_s = 15")
        .replace("seed = [1, 2]", 'seed = [1]\n"sim.rk4_substeps" = [5, 1000]')
        .replace("duration_s = 20.0", "duration_s = 300.0"),
    )
    started = time.monotonic()
    proc = start(str(spec), "--out", str(tmp_path / "out"), "--workers", "2", "--no-figures")
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    table = {r["sim.rk4_substeps"]: r for r in rows(tmp_path / "out")}
    assert table["5"]["status"] == "ok", table
    hung = table["1000"]
    assert hung["status"] == "failed"
    assert hung["reason"] == "timed out after 15 s"
    assert 15.0 <= float(hung["wall_s"]) < 30.0
    assert time.monotonic() - started < 120
    assert not workers_of(proc.pid)
    assert "1 failed" in stderr
    assert "runs ok" in (tmp_path / "out" / "summary.md").read_text(encoding="utf-8")


def test_a_bad_spec_is_one_line_naming_the_key_and_nothing_runs(tmp_path: Path) -> None:
    spec = spec_file(tmp_path, OFFLINE + '"mpc.prediction_horizon" = [0]\n')
    proc = sweep(str(spec), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert f"{spec}: axes.mpc.prediction_horizon[0]: 0 is out of range" in lines[0]
    assert not (tmp_path / "out").exists()


def test_without_the_ray_extra_ray_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "blocker" / "ray"
    blocker.mkdir(parents=True)
    (blocker / "__init__.py").write_text('raise ImportError("not installed (test)")\n')
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(blocker.parent), *sys.path])}
    proc = sweep(
        str(spec_file(tmp_path, OFFLINE)), "--out", str(tmp_path / "o"), "--ray", "local", env=env
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "asr-sweep --ray: needs ray, which is in the 'ray' extra: pip install 'asr-autopilot[ray]'"
    ], proc.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.usefixtures("sigint_handled")
def test_ctrl_c_stops_the_runs_in_flight_and_keeps_the_table(tmp_path: Path) -> None:
    # sigint_handled: under a shell's background job the sweep would start with SIGINT
    # ignored and fly all its runs (exit 0). 40 runs of 1-2 s on one worker: far more
    # than can finish between the first row and the Ctrl-C
    spec = spec_file(tmp_path, OFFLINE.replace("seed = [1, 2]", "seed = {from = 1, to = 40}"))
    out = tmp_path / "out"
    proc = start(str(spec), "--out", str(out), "--workers", "1", "--no-figures")
    until(lambda: (out / "results.csv").exists() and len(rows(out)) >= 1, 240, "a row")
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "--resume goes on" in stderr
    assert 1 <= len(rows(out)) < 40
    until(lambda: not workers_of(proc.pid), 30, "the workers to stop")


def test_tune_writes_a_best_setting_that_asr_sim_flies(tmp_path: Path) -> None:
    spec = spec_file(tmp_path, OFFLINE + "[tune]\ntrials = 2\nseed = 3\n")
    proc = sweep("tune", str(spec), "--out", str(tmp_path / "t"), "--workers", "2")
    assert proc.returncode == 0, proc.stderr
    best = tmp_path / "t" / "best.toml"
    trials = list(csv.DictReader((tmp_path / "t" / "trials.csv").open(encoding="utf-8")))
    assert [t["trial"] for t in trials] == ["0", "1", "2"]
    scores = [float(t["mean_cross_track_rms_converged_m"]) for t in trials]
    best_trial = min(range(3), key=lambda i: (scores[i], i))
    config = load_flown_controller(best)
    assert list(config.mpc.q_weights) == json.loads(trials[best_trial]["mpc.q_weights"])
    sim = subprocess.run(
        [
            sys.executable,
            "-m",
            "asr_autopilot.cli.sim",
            "line-y3",
            "--config",
            str(best),
            "--duration",
            "2",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert sim.returncode == 0, sim.stderr
    assert len(rows(tmp_path / "t")) == 3 * 2
