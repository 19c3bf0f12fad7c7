"""Tests of asr_autopilot.sim.compare (the fixed-against-adaptive comparison) without runs."""

from __future__ import annotations

import argparse

import pytest

from asr_autopilot.cli.demo import ADAPTIVE, FIXED, PAPER_LAW, _q_weights, tuned_run
from asr_autopilot.errors import UsageError
from asr_autopilot.settings.config import load_controller, preset_path
from asr_autopilot.sim.compare import (
    compare,
    run_cases,
    standard_variants,
    with_law,
    with_q,
)


def test_the_variants_are_fixed_eq_17_relative_and_tuned() -> None:
    config = load_controller(preset_path("asr"))
    fixed, paper, relative, tuned = standard_variants(config, (1.0, 2.0, 3.0, 4.0, 5.0))
    assert [v.name for v in (fixed, paper, relative, tuned)] == [
        "fixed",
        "paper",
        "relative",
        "tuned",
    ]
    assert not fixed.config.adaptive.enabled and fixed.config.mpc == config.mpc
    # eq. 17 as printed: the paper law on the outputs' own errors, whatever the file says
    assert paper.config.adaptive.enabled and paper.config.adaptive.law == "paper"
    assert paper.config.adaptive.position_error == "output"
    # the relative law keeps the file's settings
    assert relative.config.adaptive == with_law(config, "relative").adaptive
    assert relative.config.adaptive.position_error == config.adaptive.position_error
    assert tuned.config.mpc.q_weights == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert not tuned.config.adaptive.enabled
    assert len(standard_variants(config)) == 3
    assert with_q(config, [2, 2, 2, 2, 2]).mpc.q_weights == (2.0,) * 5


def test_bad_arguments_are_usage_errors() -> None:
    config = load_controller(preset_path("paper"))
    with pytest.raises(UsageError, match="jobs"):
        run_cases([(config, "line-y3")], jobs=0)
    with pytest.raises(UsageError, match="unknown case"):
        compare(standard_variants(config), ["circle"])


def test_demo_runs_set_the_law_and_the_weights_as_parameters() -> None:
    assert FIXED.params == {"ADPT_ENABLE": 0.0}
    assert ADAPTIVE.params == {"ADPT_ENABLE": 1.0, "ADPT_LAW": 0.0}  # "relative"
    assert PAPER_LAW.params == {"ADPT_ENABLE": 1.0, "ADPT_LAW": 1.0, "ADPT_POS_ERR": 1.0}
    tuned = tuned_run(_q_weights("7.25,25.1,1.41,0.252,0.522"))
    assert tuned.params["MPC_Q_Y"] == 25.1 and tuned.params["ADPT_ENABLE"] == 0.0
    assert tuned.label == "tuned"
    for bad in ("1,2,3", "a,b,c,d,e", "1,2,3,4,-1", "1,2,3,4,nan"):
        with pytest.raises(argparse.ArgumentTypeError, match="five numbers"):
            _q_weights(bad)
