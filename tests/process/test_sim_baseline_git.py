"""asr_autopilot.sim.baseline.run_at for real: a small git repository in tmp_path (a
benchmark script committed, then moved and changed), the first commit's copy run in a
temporary worktree, its JSON report read back, and the worktree removed afterwards."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from asr_autopilot.sim.baseline import BaselineError, figures, run_at

GIT_ENV = {
    "GIT_AUTHOR_NAME": "test",
    "GIT_AUTHOR_EMAIL": "test@example.invalid",
    "GIT_COMMITTER_NAME": "test",
    "GIT_COMMITTER_EMAIL": "test@example.invalid",
    "GIT_CONFIG_NOSYSTEM": "1",
    "GIT_CONFIG_GLOBAL": os.devnull,
}
"""A known identity and no user or system configuration, for every git run here."""


@pytest.fixture(autouse=True)
def _git_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for key, value in GIT_ENV.items():
        monkeypatch.setenv(key, value)


def _touch(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("", encoding="utf-8")
    return path


# ------------------------------------------------------------ run_at, for real
BENCH_V1 = """\
import json
import sys

print("warming up")
print(json.dumps({"argv": sys.argv[1:], "speed": 10.0, "nested": {"n": 4}}))
"""

BENCH_V2 = """\
import json
import sys

print(json.dumps({"argv": sys.argv[1:], "speed": 20.0, "nested": {"n": 8}}))
"""


def _git(repo: Path, *args: str) -> str:
    done = subprocess.run(
        ["git", "-C", str(repo), *args],
        capture_output=True,
        text=True,
        check=True,
    )
    return done.stdout.strip()


def _worktrees(repo: Path) -> list[str]:
    listing = _git(repo, "worktree", "list", "--porcelain")
    return [line for line in listing.splitlines() if line.startswith("worktree ")]


@pytest.fixture
def small_repo(tmp_path: Path) -> tuple[Path, str]:
    """A git repository with tools/bench_x.py committed twice (moved by the second
    commit to tools/benchmarks/system/); (the repository, the first commit)."""
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "--quiet")
    _touch(repo / "tools" / "bench_x.py").write_text(BENCH_V1, encoding="utf-8")
    _git(repo, "add", "-A")
    _git(repo, "commit", "--quiet", "-m", "first")
    first = _git(repo, "rev-parse", "HEAD")
    moved = repo / "tools" / "benchmarks" / "system" / "bench_x.py"
    moved.parent.mkdir(parents=True)
    _git(repo, "mv", "tools/bench_x.py", str(moved.relative_to(repo)))
    moved.write_text(BENCH_V2, encoding="utf-8")
    _git(repo, "commit", "--quiet", "-am", "second")
    return repo, first


def test_run_at_runs_the_baseline_copy_in_a_worktree_and_removes_it(
    small_repo: tuple[Path, str],
) -> None:
    repo, first = small_repo
    script = repo / "tools" / "benchmarks" / "system" / "bench_x.py"
    commit, report = run_at(first, script, ["--n", "3", "--baseline", first, "--json"])
    assert commit == first
    # The first commit's copy (at its old path), with the flags forwarded and --json.
    assert report == {"argv": ["--n", "3", "--json"], "speed": 10.0, "nested": {"n": 4}}
    ours = json.loads(
        subprocess.run(
            [sys.executable, str(script)], capture_output=True, text=True, check=True
        ).stdout
    )
    (speed,) = (f for f in figures(ours, report) if f.name == "speed")
    assert speed.ratio == pytest.approx(2.0)
    assert _worktrees(repo) == [f"worktree {repo.resolve()}"]


def test_run_at_a_revision_that_does_not_exist_is_a_baseline_error(
    small_repo: tuple[Path, str],
) -> None:
    repo, _ = small_repo
    script = repo / "tools" / "benchmarks" / "system" / "bench_x.py"
    with pytest.raises(BaselineError, match="rev-parse"):
        run_at("no-such-rev", script, [])
    assert _worktrees(repo) == [f"worktree {repo.resolve()}"]


def test_a_baseline_without_a_json_report_is_an_error_and_its_worktree_goes(
    small_repo: tuple[Path, str],
) -> None:
    repo, _ = small_repo
    script = repo / "tools" / "benchmarks" / "system" / "bench_x.py"
    script.write_text("import sys\nprint('no report')\nsys.exit(3)\n", encoding="utf-8")
    _git(repo, "commit", "--quiet", "-am", "third: no JSON")
    with pytest.raises(BaselineError, match="exited 3: no JSON report"):
        run_at("HEAD", script, [])
    assert _worktrees(repo) == [f"worktree {repo.resolve()}"]
