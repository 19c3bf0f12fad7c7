"""asr-sweep tune's [tune] ranges: one range for every diagonal entry, one per entry, or
"fixed" (the spec's own weights held), as config/sweeps/tune-fixed-q.toml uses them to
search Q alone with tools/tune_q.py's ranges."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from asr_autopilot.errors import ConfigError
from asr_autopilot.sweep.spec import TuneSettings, load_spec
from asr_autopilot.sweep.tune import RandomSearch, Trial

SPEC = """
runner = "offline"
[axes]
scenario = ["line-y3"]
seed = [0]
[tune]
trials = 30
seed = 14
"""
PER_ENTRY_Q = [[0.3, 100.0], [0.3, 100.0], [0.01, 10.0], [0.01, 10.0], [0.01, 10.0]]


def tune_of(tmp_path: Path, lines: str) -> TuneSettings:
    path = tmp_path / "spec.toml"
    path.write_text(SPEC + lines, encoding="utf-8")
    tune = load_spec(path).tune
    assert tune is not None
    return tune


def test_one_range_is_every_entrys_and_per_entry_ranges_are_kept_in_order(
    tmp_path: Path,
) -> None:
    tune = tune_of(
        tmp_path,
        f"q_weights = {{log_uniform = {PER_ENTRY_Q}}}\nr_weights = {{log_uniform = [0.1, 50]}}\n",
    )
    assert tune.q_ranges == tuple(tuple(p) for p in PER_ENTRY_Q)
    assert tune.r_ranges == ((0.1, 50.0), (0.1, 50.0))


def test_a_fixed_r_holds_the_baseline_and_q_is_drawn_in_each_entrys_range(
    tmp_path: Path,
) -> None:
    tune = tune_of(tmp_path, f'q_weights = {{log_uniform = {PER_ENTRY_Q}}}\nr_weights = "fixed"\n')
    assert tune.r_ranges is None
    baseline = Trial(0, (10.0, 10.0, 1.0, 1.0, 1.0), (0.5, 20.0))
    trials = RandomSearch(tune, baseline).ask(1, tune.trials)
    assert all(t.r_weights == (0.5, 20.0) for t in trials)
    for k, (lo, hi) in enumerate(PER_ENTRY_Q):
        drawn = [t.q_weights[k] for t in trials]
        # the rounding to 4 digits may step a hair past a bound
        assert all(lo * (1 - 1e-4) <= q <= hi * (1 + 1e-4) for q in drawn), (k, drawn)
        # log-uniform: about half of the draws below the range's geometric middle
        below = sum(q < math.sqrt(lo * hi) for q in drawn)
        assert 5 <= below <= 25, (k, drawn)
    # the same seed draws the same trials
    again = RandomSearch(tune, baseline).ask(1, tune.trials)
    assert again == trials


@pytest.mark.parametrize(
    ("lines", "key", "words"),
    [
        ('q_weights = "fixed"\nr_weights = "fixed"\n', "tune.q_weights", "nothing to search"),
        ("q_weights = {log_uniform = [[0.3, 100.0], [0.3, 100.0]]}\n", "tune.q_weights", "5 pairs"),
        ("r_weights = {log_uniform = [[0.1, 1.0], [0.0, 1.0]]}\n", "tune.r_weights", "0 < LO"),
        ("q_weights = {log_uniform = [10.0, 1.0]}\n", "tune.q_weights", "LO <= HI"),
        ('r_weights = "held"\n', "tune.r_weights", '"fixed"'),
        (
            "q_weights = {log_uniform = [[0.3, 100.0], 1.0, 2.0, 3.0, 4.0]}\n",
            "tune.q_weights",
            "pairs",
        ),
    ],
)
def test_a_bad_tune_range_names_the_key_and_what_it_takes(
    tmp_path: Path, lines: str, key: str, words: str
) -> None:
    with pytest.raises(ConfigError) as err:
        tune_of(tmp_path, lines)
    assert err.value.key == key
    assert words in str(err.value)
