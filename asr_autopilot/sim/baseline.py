"""A system benchmark against a baseline commit, in the same run: ``--baseline REV``.

The baseline is checked out into a temporary git worktree (``git worktree add --detach``,
removed at the end) and its own copy of the benchmark is run there as ``python -m`` of its
module, with PYTHONPATH at that worktree and the same flags plus ``--json``; the module is
found by the script's file name, so a benchmark that has moved since (``tools/bench_sitl.py``
then, ``tools/benchmarks/system/bench_sitl.py`` now) is still found. Every number in both
JSON reports is printed for both, with the ratio current / baseline.

It lives in the package, not beside the benchmarks, so that a benchmark imports it the same
way whether it is run as a script or as ``python -m``, installed or from a checkout. It
imports only the standard library and :mod:`asr_autopilot.errors` (a leaf).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from asr_autopilot.errors import AsrError

BASELINE_TIMEOUT_S = 3600.0
"""Wall seconds the baseline's benchmark may take."""


class BaselineError(AsrError, RuntimeError):
    """The baseline could not be checked out, found, run or read."""


def add_baseline_argument(parser: argparse.ArgumentParser) -> None:
    """``--baseline REV`` on a benchmark's parser."""
    parser.add_argument(
        "--baseline",
        metavar="REV",
        help="also run this benchmark at git revision REV (a temporary worktree), "
        "print both and the ratio current/baseline",
    )


def forwarded(argv: Sequence[str]) -> list[str]:
    """``argv`` without ``--baseline REV`` (or ``--baseline=REV``) and ``--json`` (the
    baseline gets ``--json``); everything after a ``--`` is kept as it is."""
    out: list[str] = []
    rest = iter(argv)
    for arg in rest:
        if arg == "--":
            out += [arg, *rest]
        elif arg == "--baseline":
            next(rest, None)
        elif not arg.startswith("--baseline=") and arg != "--json":
            out.append(arg)
    return out


def _git(cwd: Path, *args: str) -> str:
    done = subprocess.run(
        ["git", "-C", str(cwd), *args], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise BaselineError(f"git {' '.join(args)}: {done.stderr.strip()}")
    return done.stdout.strip()


@contextmanager
def worktree(repo: Path, rev: str) -> Iterator[Path]:
    """``rev`` checked out (detached) in a temporary folder for the block; removed after
    (and git's record of it pruned, should the remove itself fail)."""
    try:
        with tempfile.TemporaryDirectory(prefix="asr-baseline-") as tmp:
            folder = Path(tmp) / "tree"
            _git(repo, "worktree", "add", "--detach", "--quiet", str(folder), rev)
            try:
                yield folder
            finally:
                _git(repo, "worktree", "remove", "--force", str(folder))
    finally:
        subprocess.run(
            ["git", "-C", str(repo), "worktree", "prune"], capture_output=True, check=False
        )


def baseline_module(tree: Path, script: Path, repo: Path) -> str:
    """The ``python -m`` name of ``script``'s counterpart in ``tree``: the same path if it
    is there, else the one file of that name under tools/ or benchmarks/."""
    same = script.resolve().relative_to(repo.resolve())
    if (tree / same).is_file():
        found = same
    else:
        hits = sorted(
            p.relative_to(tree)
            for top in ("tools", "benchmarks")
            if (tree / top).is_dir()
            for p in (tree / top).rglob(script.name)
        )
        if len(hits) != 1:
            raise BaselineError(f"{script.name} in the baseline: found {hits or 'none'}")
        found = hits[0]
    return ".".join(found.with_suffix("").parts)


def _last_json(stdout: str) -> dict[str, Any]:
    for line in reversed(stdout.splitlines()):
        if line.startswith("{"):
            report: dict[str, Any] = json.loads(line)
            return report
    raise BaselineError("no JSON report on its stdout")


def run_at(
    rev: str, script: Path, argv: Sequence[str], timeout_s: float = BASELINE_TIMEOUT_S
) -> tuple[str, dict[str, Any]]:
    """(the commit, its JSON report) of ``script``'s benchmark at ``rev`` with ``argv``."""
    repo = Path(_git(script.resolve().parent, "rev-parse", "--show-toplevel"))
    commit = _git(repo, "rev-parse", "--verify", f"{rev}^{{commit}}")
    with worktree(repo, commit) as tree:
        module = baseline_module(tree, script, repo)
        env = {**os.environ, "PYTHONPATH": str(tree)}
        cmd = [sys.executable, "-m", module, *forwarded(argv), "--json"]
        try:
            done = subprocess.run(
                cmd,
                cwd=tree,
                env=env,
                capture_output=True,
                text=True,
                timeout=timeout_s,
                check=False,
            )
        except subprocess.TimeoutExpired:
            raise BaselineError(
                f"{' '.join(cmd)} at {commit[:7]} took over {timeout_s:g} s"
            ) from None
        try:
            return commit, _last_json(done.stdout)
        except (BaselineError, json.JSONDecodeError) as err:
            tail = "\n".join(done.stderr.splitlines()[-15:])
            raise BaselineError(
                f"{' '.join(cmd)} at {commit[:7]} exited {done.returncode}: {err}\n{tail}"
            ) from None


@dataclass(frozen=True)
class Figure:
    """One number of both reports."""

    name: str
    """Its place in the report, dotted (``clean.override_hz``)."""
    current: float
    baseline: float | None

    @property
    def ratio(self) -> float | None:
        """current / baseline; None without a baseline or for a baseline of 0."""
        if self.baseline is None or self.baseline == 0.0:
            return None
        return self.current / self.baseline


def _numbers(report: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    for key, value in report.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_numbers(value, f"{name}."))
        elif (
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        ):
            out[name] = float(value)
    return out


def figures(current: Mapping[str, Any], baseline: Mapping[str, Any]) -> list[Figure]:
    """Every number of ``current`` (nested keys dotted) beside the baseline's."""
    theirs = _numbers(baseline)
    return [Figure(k, v, theirs.get(k)) for k, v in _numbers(current).items()]


def report(
    current: dict[str, Any],
    rev: str,
    script: Path,
    argv: Sequence[str] | None,
    as_json: bool,
) -> None:
    """Run the baseline with the flags ``argv`` (a benchmark's ``main(argv)``: None for
    ``sys.argv[1:]``) and print both: one JSON object (``as_json``) or a table."""
    given = sys.argv[1:] if argv is None else argv
    commit, theirs = run_at(rev, script, given)
    both = figures(current, theirs)
    if as_json:
        print(
            json.dumps(
                {
                    "current": current,
                    "baseline": theirs,
                    "baseline_rev": rev,
                    "baseline_commit": commit,
                    "ratio": {f.name: f.ratio for f in both},
                }
            )
        )
        return
    width = max((len(f.name) for f in both), default=6)
    print(f"against the baseline {rev} ({commit[:10]}), same flags, same run:")
    print(f"{'figure':<{width}}  {'current':>12}  {'baseline':>12}  {'ratio':>7}")
    for f in both:
        base = "-" if f.baseline is None else f"{f.baseline:12.6g}"
        ratio = "-" if f.ratio is None else f"{f.ratio:7.3f}"
        print(f"{f.name:<{width}}  {f.current:12.6g}  {base:>12}  {ratio:>7}")
