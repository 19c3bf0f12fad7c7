"""``asr-sim`` as a user runs it: a real process, its table, its JSON, its errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SCENARIOS = ("line-y3", "line-yx", "broken-line", "rectangle")


def asr_sim(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "asr_autopilot.cli.sim", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_case_prints_the_table_and_writes_json(scenario: str, tmp_path: Path) -> None:
    out = tmp_path / f"{scenario}.json"
    proc = asr_sim(scenario, "--duration", "4", "--json", str(out))
    assert proc.returncode == 0, proc.stderr
    for label in (
        "cross-track RMS (whole run)",
        "time to converge",
        "control effort",
        "steps with an active constraint",
        "solver failures",
        "MPC step time p99",
    ):
        assert label in proc.stdout, f"want {label!r} in the table:\n{proc.stdout}"
    doc = json.loads(out.read_text())
    assert doc["scenario"] == scenario
    assert doc["config"]["mpc"]["prediction_horizon"] == 15
    traj = doc["trajectory"]
    n = doc["metrics"]["steps"]
    assert n == 80  # 4 s at T = 0.05 s
    for key in ("t_s", "x_m", "y_m", "theta_rad", "u_m_s", "r_rad_s", "tau", "ref_x_m", "ref_y_m"):
        assert len(traj[key]) == n, key
    assert all(len(pair) == 2 for pair in traj["tau"])
    assert traj["t_s"][1] - traj["t_s"][0] == pytest.approx(0.05)


def test_adaptive_flag_switches_q(tmp_path: Path) -> None:
    fixed, adaptive = tmp_path / "f.json", tmp_path / "a.json"
    assert asr_sim("line-y3", "--duration", "2", "--json", str(fixed)).returncode == 0
    proc = asr_sim("line-y3", "--duration", "2", "--adaptive", "--json", str(adaptive))
    assert proc.returncode == 0, proc.stderr
    assert "adaptive Q" in proc.stdout
    assert json.loads(fixed.read_text())["config"]["adaptive"]["enabled"] is False
    assert json.loads(adaptive.read_text())["config"]["adaptive"]["enabled"] is True


def test_bad_config_is_one_clear_line(tmp_path: Path) -> None:
    shipped = Path(__file__).resolve().parents[2] / "config"
    bad = tmp_path / "bad.toml"
    bad.write_text(f'vehicle = "{shipped / "vehicle.toml"}"\n[mpc]\nprediction_horizon = 0\n')
    proc = asr_sim("line-y3", "--config", str(bad))
    assert proc.returncode == 2
    assert str(bad) in proc.stderr
    assert "mpc.prediction_horizon" in proc.stderr
    assert "[1, 200]" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_unknown_scenario_and_bad_duration_are_refused() -> None:
    proc = asr_sim("circle")
    assert proc.returncode == 2 and "invalid choice" in proc.stderr
    for bad in ("-1", "0", "inf", "nan", "1e9"):
        proc = asr_sim("line-y3", "--duration", bad)
        assert proc.returncode == 2 and "--duration must be in" in proc.stderr, bad
    proc = asr_sim("line-y3", "--duration", "0.01")
    assert proc.returncode == 2 and "at least one control period" in proc.stderr
    proc = asr_sim("line-y3", "--duration", "1", "--json", "/nonexistent/dir/x.json")
    assert proc.returncode == 2 and "cannot write" in proc.stderr
    assert "Traceback" not in proc.stderr
