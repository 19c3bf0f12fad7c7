"""asr_autopilot.sim.baseline: the flags a baseline run is given, the figures and ratios
of two reports, and the baseline's copy of a moved benchmark (folders in tmp_path). The
run in a real git worktree is in tests/process/test_sim_baseline_git.py (a subprocess)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pytest

from asr_autopilot.sim import baseline
from asr_autopilot.sim.baseline import (
    BaselineError,
    Figure,
    baseline_module,
    figures,
    forwarded,
)


# ------------------------------------------------------------------ forwarded
def test_forwarded_drops_the_baseline_and_json_flags_and_keeps_the_rest() -> None:
    argv = ["--sim-seconds", "5", "--baseline", "HEAD~2", "--json", "--seed", "3"]
    assert forwarded(argv) == ["--sim-seconds", "5", "--seed", "3"]


def test_forwarded_drops_the_equals_form_of_baseline() -> None:
    assert forwarded(["--baseline=v1.0", "--runs", "2", "--json"]) == ["--runs", "2"]


def test_forwarded_with_baseline_last_and_no_value_drops_only_it() -> None:
    assert forwarded(["--quick", "--baseline"]) == ["--quick"]


def test_forwarded_keeps_everything_after_a_double_dash() -> None:
    assert forwarded(["--quick", "--", "--json", "--baseline", "x"]) == [
        "--quick",
        "--",
        "--json",
        "--baseline",
        "x",
    ]


def test_forwarded_keeps_flags_that_only_start_like_json() -> None:
    assert forwarded(["--json-out", "f.json", "--jsonl"]) == ["--json-out", "f.json", "--jsonl"]


def test_add_baseline_argument_parses_both_spellings() -> None:
    parser = argparse.ArgumentParser()
    baseline.add_baseline_argument(parser)
    assert parser.parse_args([]).baseline is None
    assert parser.parse_args(["--baseline", "HEAD~1"]).baseline == "HEAD~1"
    assert parser.parse_args(["--baseline=abc123"]).baseline == "abc123"


# -------------------------------------------------------------------- figures
def test_figures_dot_nested_keys_and_skip_bools_strings_lists_and_non_finite() -> None:
    current = {
        "sim_s": 5,
        "ok": True,
        "commit": "abc",
        "offsets": [1.0, 2.0],
        "clean": {"override_hz": 20.0, "gap": math.inf, "deep": {"x": 3.0}},
        "nan": math.nan,
        "none": None,
    }
    base = {"sim_s": 4.0, "ok": False, "clean": {"override_hz": 10.0, "deep": {"x": 0.0}}}
    got = {f.name: f for f in figures(current, base)}
    assert set(got) == {"sim_s", "clean.override_hz", "clean.deep.x"}
    assert got["sim_s"] == Figure("sim_s", 5.0, 4.0)
    assert isinstance(got["sim_s"].current, float)
    assert got["sim_s"].ratio == pytest.approx(1.25)
    assert got["clean.override_hz"].ratio == pytest.approx(2.0)
    assert got["clean.deep.x"].baseline == 0.0
    assert got["clean.deep.x"].ratio is None  # a baseline of 0: no ratio


def test_a_number_missing_from_the_baseline_has_no_baseline_and_no_ratio() -> None:
    (only,) = figures({"new_figure": 1.5}, {"old_figure": 2.0})
    assert only == Figure("new_figure", 1.5, None)
    assert only.ratio is None


def test_a_non_finite_baseline_number_counts_as_missing() -> None:
    (only,) = figures({"gap_s": 0.1}, {"gap_s": math.inf})
    assert only.baseline is None
    assert only.ratio is None


def test_a_bool_in_the_baseline_is_not_a_number_for_a_current_number() -> None:
    (only,) = figures({"x": 2.0}, {"x": True})
    assert only.baseline is None


# ------------------------------------------------------------- baseline_module
def _touch(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("", encoding="utf-8")
    return path


def test_baseline_module_is_the_same_path_when_the_script_has_not_moved(tmp_path: Path) -> None:
    repo, tree = tmp_path / "repo", tmp_path / "tree"
    script = _touch(repo / "tools" / "benchmarks" / "system" / "bench_sitl.py")
    _touch(tree / "tools" / "benchmarks" / "system" / "bench_sitl.py")
    _touch(tree / "tools" / "bench_sitl.py")  # an old copy too: the same path wins
    assert baseline_module(tree, script, repo) == "tools.benchmarks.system.bench_sitl"


def test_baseline_module_finds_a_moved_script_by_its_name(tmp_path: Path) -> None:
    repo, tree = tmp_path / "repo", tmp_path / "tree"
    script = _touch(repo / "tools" / "benchmarks" / "system" / "bench_sitl.py")
    _touch(tree / "tools" / "bench_sitl.py")
    _touch(tree / "tools" / "bench_flood.py")
    assert baseline_module(tree, script, repo) == "tools.bench_sitl"


def test_baseline_module_looks_under_benchmarks_too(tmp_path: Path) -> None:
    repo, tree = tmp_path / "repo", tmp_path / "tree"
    script = _touch(repo / "tools" / "benchmarks" / "system" / "bench_sweep.py")
    _touch(tree / "benchmarks" / "sweep" / "bench_sweep.py")
    assert baseline_module(tree, script, repo) == "benchmarks.sweep.bench_sweep"


def test_baseline_module_refuses_none_or_several_candidates(tmp_path: Path) -> None:
    repo, tree = tmp_path / "repo", tmp_path / "tree"
    script = _touch(repo / "tools" / "benchmarks" / "system" / "bench_sitl.py")
    (tree / "tools").mkdir(parents=True)
    with pytest.raises(BaselineError, match="none"):
        baseline_module(tree, script, repo)
    _touch(tree / "tools" / "a" / "bench_sitl.py")
    _touch(tree / "tools" / "b" / "bench_sitl.py")
    with pytest.raises(BaselineError, match=r"bench_sitl\.py in the baseline"):
        baseline_module(tree, script, repo)
