#!/usr/bin/env python3
"""Search the five fixed-Q weights of a controller preset on the paper's four cases.

    python tools/tune_q.py [--config FILE] [--candidates N] [--seed S] [--jobs J] [--out FILE]

Why: issue 14 asks whether adaptive Q earns its place against fixed Q, and the fair
opponent is not only the Q the preset ships but the best fixed Q one can find.

How (say it like this when quoting the result): a seeded random search, log-uniform
over Q = diag(x, y, yaw, u, r) with x, y in [0.3, 100] and yaw, u, r in [0.01, 10]
(numpy default_rng(seed)), preceded by the preset's own Q, so the best is never worse
than what ships. Objective: the mean over line-y3, line-yx, broken-line and rectangle
of asr-sim's cross-track RMS after converging (a case that never converges counts as
infinite). Each candidate runs the cases in pairs, worst cases first (rectangle,
broken-line, line-yx, line-y3), and is dropped once its partial sum already exceeds
four times the best mean (the remaining cases cannot bring it back), which saves about
a third of the runs without changing the result.

Writes the best Q as a config snippet (``[mpc] q_weights = [...]``, the form of
``config/autopilot.toml``'s ``[mpc]`` overrides) with the search, its result and the
command that reproduces it in comments, and prints the same. Adaptive Q is off in
every run.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from asr_autopilot.settings.config import ControllerConfig, load_controller, preset_path
from asr_autopilot.sim.compare import mean_converged_rms, run_cases, with_q
from asr_autopilot.sim.provenance import source_commit

ROOT = Path(__file__).resolve().parents[1]
ORDER = ("rectangle", "broken-line", "line-yx", "line-y3")
"""Cases in the order they are run: the largest errors first, so pruning bites early."""
METRIC = "cross_track_rms_converged_m"
"""The objective's metric (asr-sim's cross-track RMS after converging)."""
LOG_LO = np.array([0.3, 0.3, 0.01, 0.01, 0.01])
LOG_HI = np.array([100.0, 100.0, 10.0, 10.0, 10.0])


def commit() -> str:
    """The checked-out commit of this repository (see :func:`source_commit`)."""
    return source_commit(ROOT)


def _value(v: float | None) -> float:
    return math.inf if v is None else v


def candidates(base_q: tuple[float, ...], n: int, seed: int) -> list[tuple[float, ...]]:
    """The preset's Q, then ``n`` log-uniform draws (3 significant digits)."""
    rng = np.random.default_rng(seed)
    draws = np.exp(rng.uniform(np.log(LOG_LO), np.log(LOG_HI), size=(n, 5)))
    out = [tuple(float(q) for q in base_q)]
    out += [tuple(float(f"{q:.3g}") for q in row) for row in draws]
    return out


def search(
    config: ControllerConfig, n: int, seed: int, jobs: int
) -> tuple[tuple[float, ...], float, list[tuple[tuple[float, ...], float | None]], int]:
    """Best Q, its objective, every candidate with its mean (None: pruned), and the run count."""
    best_q: tuple[float, ...] = tuple(config.mpc.q_weights)
    best = math.inf
    history: list[tuple[tuple[float, ...], float | None]] = []
    runs = 0
    for i, q in enumerate(candidates(tuple(config.mpc.q_weights), n, seed)):
        cfg = with_q(config, q)
        per_case: list[dict[str, float | None]] = []
        pruned = False
        for start in range(0, len(ORDER), jobs):
            chunk = ORDER[start : start + jobs]
            per_case += run_cases(((cfg, c) for c in chunk), jobs)
            runs += len(chunk)
            partial = sum(_value(m[METRIC]) for m in per_case)
            if len(per_case) < len(ORDER) and partial > len(ORDER) * best:
                pruned = True
                break
        mean = None if pruned else mean_converged_rms(per_case)
        history.append((q, mean))
        shown = "pruned" if mean is None else f"{mean:.4f} m"
        print(f"  {i:3d} Q = {list(q)}: {shown}", file=sys.stderr, flush=True)
        if mean is not None and mean < best:
            best, best_q = mean, q
    return best_q, best, history, runs


def main(argv: list[str] | None = None) -> int:
    """Entry point; see the module docstring."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--config", type=Path, default=None, help="preset (default config/paper.toml)")
    p.add_argument("--candidates", type=int, default=10, help="random candidates (default 10)")
    p.add_argument("--seed", type=int, default=14, help="numpy seed (default 14, the issue)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--out", type=Path, default=None, help="snippet (default config/tuned/...)")
    args = p.parse_args(argv)
    config_path: Path = args.config or preset_path("paper")
    config = load_controller(config_path)
    out: Path = args.out or ROOT / "config" / "tuned" / f"{config_path.stem}-q.toml"
    try:
        shown_path = config_path.resolve().relative_to(ROOT)
    except ValueError:
        shown_path = config_path
    command = (
        f"python tools/tune_q.py --config {shown_path} --candidates {args.candidates} "
        f"--seed {args.seed}"
    )
    started = time.monotonic()
    best_q, best, history, runs = search(config, args.candidates, args.seed, args.jobs)
    base = history[0][1]
    lines = [
        f"# Best fixed Q for {shown_path} found by tools/tune_q.py at commit {commit()}:",
        f"# seeded random search (numpy default_rng({args.seed})), log-uniform over x, y in",
        "# [0.3, 100] and yaw, u, r in [0.01, 10], after the preset's own Q; "
        f"{len(history)} candidates,",
        f"# {runs} closed-loop runs (candidates pruned once they could not win). Objective: the",
        "# mean over the four paper cases of the cross-track RMS after converging (asr-sim).",
        f"# Preset's Q {list(history[0][0])}: "
        + ("never converged" if base is None else f"{base:.4f} m")
        + f"; best: {best:.4f} m.",
        f"# Reproduce: {command}",
        "[mpc]",
        "q_weights = [" + ", ".join(f"{q:g}" for q in best_q) + "]",
    ]
    text = "\n".join(lines) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(text, end="")
    print(f"wrote {out} in {time.monotonic() - started:.0f} s; reproduce with: {command}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
