"""asr-sweep's specification and plan: bad specs are refused naming the key, before
anything runs; the grid and the draws; run ids that are stable and that change with
what the run flies."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from asr_autopilot.errors import ConfigError
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.sweep.plan import plan, resolve
from asr_autopilot.sweep.spec import load_spec

BASE = """
runner = "offline"
[axes]
scenario = ["line-y3", "rectangle"]
seed = [1, 2, 3]
"""


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ('runner = "gazebo"\n[axes]\nscenario = ["line-y3"]', "runner", "offline, sitl"),
        ('runner = "offline"\ncolour = 1\n[axes]\nscenario = ["line-y3"]', "colour", "unknown"),
        ('runner = "offline"\n[axes]\nseed = [1]', "axes.scenario", "scenarios"),
        ('runner = "offline"\n[axes]\nscenario = ["moon"]', "axes.scenario[0]", "not found"),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\n"mpc.horizon" = [5]',
            "axes.mpc.horizon[0]",
            "unknown key",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\n"mpc.prediction_horizon" = [0]',
            "axes.mpc.prediction_horizon[0]",
            "allowed [1, 200]",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\ncolour = [1]',
            "axes.colour[0]",
            "unknown axis",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\n"plant.thruster_lag_s" = [0.1]',
            "axes.plant.thruster_lag_s[0]",
            "offline runner's plant",
        ),
        (
            'runner = "sitl"\n[axes]\nscenario = ["line-y3"]\n"plant.mass_factor" = [20.0]',
            "axes.plant.mass_factor[0]",
            "out of range",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\nsensors = ["pool"]',
            "axes.sensors[0]",
            "sitl runner",
        ),
        (
            'runner = "sitl"\n[axes]\nscenario = ["line-y3"]\nsensors = ["fog"]',
            "axes.sensors[0]",
            "pool",
        ),
        (
            # the schema's checks: a TOML true is no number, and a bound is shown whole
            'runner = "offline"\ntimeout_s = true\n[axes]\nscenario = ["line-y3"]',
            "timeout_s",
            "want a number in (0, 86400] s, got True",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\nseed = [-1]',
            "axes.seed[0]",
            "allowed [0, 2147483647]",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\ncurrent_speed_m_s = [-0.1]',
            "axes.current_speed_m_s[0]",
            "out of range",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\nseed = {uniform = [0, 1]}',
            "axes.seed",
            "samples",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\nvariant = ["x"]',
            "axes.variant[0]",
            "unknown variant",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\nseed = [1, 1]',
            "axes.seed",
            "twice",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\nvariant = ["a"]\n'
            '[variants.a]\n"adaptive.law" = "magic"',
            "variants.a.adaptive.law",
            "magic",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3", "rectangle"]\n'
            '[compare]\naxis = "scenario"\nbaseline = "broken-line"',
            "compare.baseline",
            "line-y3",
        ),
        (
            'runner = "offline"\nmetric = "speed"\n[axes]\nscenario = ["line-y3"]',
            "metric",
            "cross_track_rms_converged_m",
        ),
        (
            'runner = "offline"\n[axes]\nscenario = ["line-y3"]\n'
            '"mpc.prediction_horizon" = {integers = [30, 500]}\n[sampling]\nsamples = 3',
            "axes.mpc.prediction_horizon.integers hi",
            "allowed [1, 200]",
        ),
    ],
)
def test_a_bad_spec_is_refused_naming_the_key(
    tmp_path: Path, text: str, key: str, words: str
) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_spec(path)
    assert err.value.file == str(path)
    assert err.value.key == key, str(err.value)
    assert words in str(err.value)


def test_a_mission_file_that_is_not_waypoints_is_refused_at_load(tmp_path: Path) -> None:
    write(
        tmp_path,
        "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t0\t1\n"
        "1\t0\t3\t177\t0\t2\t0\t0\t0\t0\t0\t1\n",
        "jump.waypoints",
    )
    path = write(tmp_path, 'runner = "offline"\n[axes]\nscenario = ["jump.waypoints"]')
    with pytest.raises(ConfigError, match="NAV_WAYPOINT") as err:
        load_spec(path)
    assert err.value.key == "axes.scenario[0]"


def test_the_grid_crosses_every_axis_and_ids_are_stable(tmp_path: Path) -> None:
    spec = load_spec(write(tmp_path, BASE))
    runs = plan(spec)
    assert len(runs) == 6
    assert {(r.values["scenario"], r.values["seed"]) for r in runs} == {
        (s, n) for s in ("line-y3", "rectangle") for n in (1, 2, 3)
    }
    assert len({r.run_id for r in runs}) == 6
    again = plan(load_spec(write(tmp_path, BASE, "copy.toml")))
    assert [r.run_id for r in again] == [r.run_id for r in runs]


def test_a_new_seed_keeps_the_other_runs_ids_and_a_changed_setting_changes_them(
    tmp_path: Path,
) -> None:
    before = {r.run_id for r in plan(load_spec(write(tmp_path, BASE)))}
    more = plan(load_spec(write(tmp_path, BASE.replace("[1, 2, 3]", "[1, 2, 3, 4]"), "b.toml")))
    assert before < {r.run_id for r in more}
    longer = BASE.replace('runner = "offline"', 'runner = "offline"\nduration_s = 5.0')
    changed = {r.run_id for r in plan(load_spec(write(tmp_path, longer, "c.toml")))}
    assert not before & changed


def test_a_variants_settings_are_part_of_its_runs_id(tmp_path: Path) -> None:
    text = BASE + 'variant = ["v"]\n[variants.v]\n"mpc.prediction_horizon" = 10\n'
    first = {r.run_id for r in plan(load_spec(write(tmp_path, text)))}
    other = text.replace("= 10", "= 12")
    second = {r.run_id for r in plan(load_spec(write(tmp_path, other, "b.toml")))}
    assert not first & second


def test_draws_are_reproducible_within_their_range_and_cross_every_seed(tmp_path: Path) -> None:
    text = (
        BASE
        + '"mpc.prediction_horizon" = {integers = [10, 30]}\n'
        + "current_speed_m_s = {uniform = [0.0, 0.2]}\n"
        + '"plant.mass_factor" = {log_uniform = [0.5, 2.0]}\n'
        + "[sampling]\nsamples = 7\nseed = 11\n"
    )
    runs = plan(load_spec(write(tmp_path, text)))
    assert len(runs) == 7 * 3
    for run in runs:
        v = run.values
        assert isinstance(v["mpc.prediction_horizon"], int)
        assert 10 <= v["mpc.prediction_horizon"] <= 30
        assert 0.0 <= float(v["current_speed_m_s"]) <= 0.2  # type: ignore[arg-type]
        assert 0.5 <= float(v["plant.mass_factor"]) <= 2.0  # type: ignore[arg-type]
    draws = {tuple((k, v) for k, v in r.values.items() if k != "seed") for r in runs}
    assert len(draws) == 7
    for draw in draws:
        seeds = [
            r.values["seed"]
            for r in runs
            if tuple((k, v) for k, v in r.values.items() if k != "seed") == draw
        ]
        assert seeds == [1, 2, 3]
    again = plan(load_spec(write(tmp_path, text, "b.toml")))
    assert [r.run_id for r in again] == [r.run_id for r in runs]
    reseeded = plan(load_spec(write(tmp_path, text.replace("seed = 11", "seed = 12"), "c.toml")))
    assert [r.run_id for r in reseeded] != [r.run_id for r in runs]


def test_a_setting_in_both_a_variant_and_an_axis_is_refused(tmp_path: Path) -> None:
    text = (
        BASE
        + 'variant = ["v"]\n"mpc.prediction_horizon" = [10]\n'
        + '[variants.v]\n"mpc.prediction_horizon" = 12\n'
    )
    with pytest.raises(ConfigError) as err:
        plan(load_spec(write(tmp_path, text)))
    assert err.value.key == "variants.v.mpc.prediction_horizon"


def test_settings_that_do_not_fly_together_are_refused_before_anything_runs(
    tmp_path: Path,
) -> None:
    text = BASE + '"mpc.prediction_horizon" = [10, 30]\n"mpc.control_horizon" = [8, 12]\n'
    spec = load_spec(write(tmp_path, text))  # each value flies with the preset's others
    with pytest.raises(ConfigError) as err:
        plan(spec)
    assert err.value.key == "axes"
    assert "mpc.prediction_horizon = 10, mpc.control_horizon = 12 together" in str(err.value)


def test_a_run_resolves_to_its_settings_the_current_as_components(tmp_path: Path) -> None:
    text = (
        'runner = "sitl"\n[axes]\nscenario = ["line-y3"]\nseed = [4]\nvariant = ["v"]\n'
        "current_speed_m_s = [0.1]\ncurrent_direction_deg = [90.0]\n"
        '"plant.mass_factor" = [1.2]\nsensors = ["gps"]\n'
        '[variants.v]\n"adaptive.enabled" = true\n"mpc.prediction_horizon" = 12\n'
    )
    (run,) = plan(load_spec(write(tmp_path, text)))
    settings = resolve(load_spec(tmp_path / "spec.toml"), run)
    assert settings.seed == 4
    assert settings.sensors == "gps"
    assert settings.plant == {"mass_factor": 1.2}
    assert settings.controller == {"adaptive": {"enabled": True}, "mpc": {"prediction_horizon": 12}}
    assert math.isclose(settings.current_north_m_s, 0.0, abs_tol=1e-12)
    assert math.isclose(settings.current_east_m_s, 0.1)


SHIPPED = Path(__file__).resolve().parents[2] / "config" / "sweeps"
#: The shipped specs the README gives results of, and how many runs each plans.
SHIPPED_RUNS = {
    "adaptive-vs-fixed.toml": 4 * 20 * 3 * 4,
    "adaptive-vs-fixed-sitl.toml": 4 * 20 * 3 * 5,
    "current-envelope.toml": 3 * 6 * 3 * 2,
    "tune-fixed-q.toml": 4,
    "tune-fixed-q-sitl.toml": 4 * 2,
}


@pytest.mark.parametrize(("name", "runs"), sorted(SHIPPED_RUNS.items()))
def test_every_shipped_spec_loads_and_plans_its_runs(name: str, runs: int) -> None:
    # The README's commands name these files: a clean clone must hold them (an ignore
    # rule for the output folder once kept all of config/sweeps/ out of the repository).
    spec = load_spec(SHIPPED / name)
    assert len(plan(spec)) == runs
    assert (spec.comparison is not None) != (spec.tune is not None)  # a sweep or a tune


def test_the_shipped_specs_are_all_checked() -> None:
    assert sorted(p.name for p in SHIPPED.glob("*.toml")) == sorted(SHIPPED_RUNS)


def test_the_shipped_sitl_tune_result_is_the_weights_the_comparison_flies() -> None:
    tuned = load_autopilot(SHIPPED.parent / "tuned" / "autopilot-sitl-q.toml").controller.mpc
    variant = load_spec(SHIPPED / "adaptive-vs-fixed-sitl.toml").variants["sitl-tuned"]
    assert list(tuned.q_weights) == variant["mpc.q_weights"]
    assert list(tuned.r_weights) == variant["mpc.r_weights"]
