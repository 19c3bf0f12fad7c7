"""``asr-sweep tune SPEC.toml --out DIR``: the best fixed Q and R for the spec's runs.

Each trial is a setting of ``mpc.q_weights`` and ``mpc.r_weights`` flown on every run
of the spec (its scenarios, seeds, currents, ...); its score is the mean of the spec's
metric over them, and a trial with a failed run, or one where the metric is undefined
(a run that never converged), scores infinity. Trial 0 is the spec's own setting, the
baseline. The search (``[tune]``): ``random`` draws every diagonal entry log-uniformly
in its range (seeded; all trials at once, in parallel); ``tpe`` asks Optuna's TPE
sampler (the tune extra) for a batch of trials as wide as the workers, tells it their
scores and asks again.

Writes ``DIR/results.csv`` (every run, with its trial), ``DIR/trials.csv`` (each
trial's weights and score) and ``DIR/best.toml``: an autopilot file that flies the
best weights, which ``asr-autopilot --config`` and ``asr-sim --config`` accept (an
offline tune's names the spec's controller file; a SITL tune's is the spec's autopilot
file with the weights in its [mpc]).
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asr_autopilot.errors import AsrError
from asr_autopilot.exits import missing_extra
from asr_autopilot.io.atomic import write_text_atomic
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.files import read_toml
from asr_autopilot.settings.locate import find_config
from asr_autopilot.settings.toml_write import toml_text
from asr_autopilot.sweep.columns import OK, STATUS
from asr_autopilot.sweep.execute import Row, job_for, recorder, run_local
from asr_autopilot.sweep.plan import Run, plan, run_id
from asr_autopilot.sweep.progress import Progress
from asr_autopilot.sweep.results import ResultsTable
from asr_autopilot.sweep.spec import SweepSpec, TuneSettings, load_spec

TRIAL = "trial"
Q_AXIS = "mpc.q_weights"
R_AXIS = "mpc.r_weights"
#: Significant digits the drawn weights keep (readable files, stable run ids).
DIGITS = 4


@dataclass(frozen=True)
class Trial:
    """One candidate and, once flown, its score."""

    number: int
    q_weights: tuple[float, ...]
    r_weights: tuple[float, ...]


def _round(x: float) -> float:
    return float(f"{x:.{DIGITS}g}")


def _say(text: str) -> None:
    print(f"asr-sweep tune: {text}", file=sys.stderr, flush=True)


def _draws(
    ranges: tuple[tuple[float, float], ...] | None,
    held: tuple[float, ...],
    draw: Callable[[int, float, float], float],
) -> tuple[float, ...]:
    """One weight per entry, ``draw(k, lo, hi)`` in its range (rounded), or ``held``
    when the spec holds them ("fixed")."""
    if ranges is None:
        return held
    return tuple(_round(draw(k, lo, hi)) for k, (lo, hi) in enumerate(ranges))


class RandomSearch:
    """Log-uniform draws of every searched entry, seeded: all trials known at once."""

    def __init__(self, tune: TuneSettings, baseline: Trial) -> None:
        self.tune = tune
        self.baseline = baseline
        self.rng = np.random.default_rng(tune.seed)

    def ask(self, first: int, n: int) -> list[Trial]:
        """Trials ``first`` to ``first + n - 1``."""
        return [self._draw(first + i) for i in range(n)]

    def tell(self, trial: Trial, score: float) -> None:
        """Random search learns nothing."""

    def _draw(self, number: int) -> Trial:
        def log_uniform(_k: int, lo: float, hi: float) -> float:
            return math.exp(self.rng.uniform(math.log(lo), math.log(hi)))

        b, t = self.baseline, self.tune
        return Trial(
            number,
            _draws(t.q_ranges, b.q_weights, log_uniform),
            _draws(t.r_ranges, b.r_weights, log_uniform),
        )


def _suggester(handle: Any, name: str) -> Callable[[int, float, float], float]:
    """Entry k of ``name`` (q or r) suggested log-uniformly by an Optuna trial."""

    def one(k: int, lo: float, hi: float) -> float:
        return float(handle.suggest_float(f"{name}{k}", lo, hi, log=True))

    return one


class TpeSearch:
    """Optuna's TPE sampler (seeded), asked and told in batches."""

    def __init__(self, tune: TuneSettings, baseline: Trial) -> None:
        import optuna  # noqa: PLC0415

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.optuna = optuna
        self.tune = tune
        self.baseline = baseline
        self.study = optuna.create_study(
            direction="minimize", sampler=optuna.samplers.TPESampler(seed=tune.seed)
        )
        self._asked: dict[int, Any] = {}

    def ask(self, first: int, n: int) -> list[Trial]:
        out = []
        for i in range(n):
            handle = self.study.ask()
            b, t = self.baseline, self.tune
            q = _draws(t.q_ranges, b.q_weights, _suggester(handle, "q"))
            r = _draws(t.r_ranges, b.r_weights, _suggester(handle, "r"))
            self._asked[first + i] = handle
            out.append(Trial(first + i, q, r))
        return out

    def tell(self, trial: Trial, score: float) -> None:
        handle = self._asked.pop(trial.number)
        if math.isfinite(score):
            self.study.tell(handle, score)
        else:
            self.study.tell(handle, state=self.optuna.trial.TrialState.FAIL)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="asr-sweep tune",
        description="Search for the best fixed Q and R over the runs of SPEC (its [tune] "
        "table says how); write the trials, every run and the best setting as an autopilot "
        "file (DIR/best.toml) into DIR.",
    )
    p.add_argument("spec", type=Path)
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--workers", type=int, default=None, metavar="N")
    p.add_argument("--resume", action="store_true", help="go on with DIR/results.csv")
    return p


def tune_main(argv: Sequence[str]) -> int:
    """Entry point of ``asr-sweep tune``."""
    args = _parser().parse_args(list(argv))
    try:
        spec = load_spec(args.spec.resolve())
        if spec.tune is None:
            raise AsrError(f"{spec.file}: no [tune] table: say what to search (see --help)")
        if spec.tune.search == "tpe":
            problem = missing_extra("asr-sweep tune: search = 'tpe'", "optuna", "tune")
            if problem is not None:
                print(problem, file=sys.stderr)
                return 2
        runs = plan(spec)
        table = ResultsTable(args.out, [*spec.axes, TRIAL, Q_AXIS, R_AXIS], resume=args.resume)
    except (AsrError, OSError) as err:
        print(f"asr-sweep: {err}", file=sys.stderr)
        return 2
    workers = args.workers or os.cpu_count() or 1
    tune = spec.tune
    base_mpc = spec.base_table("mpc")
    baseline = Trial(0, tuple(base_mpc["q_weights"]), tuple(base_mpc["r_weights"]))
    search: RandomSearch | TpeSearch = (
        TpeSearch(tune, baseline) if tune.search == "tpe" else RandomSearch(tune, baseline)
    )
    total = (tune.trials + 1) * len(runs)
    _say(
        f"{spec.name}: {tune.trials} trials ({tune.search}) and the baseline, each on "
        f"{len(runs)} {spec.runner} runs: {total} runs on {workers} workers"
    )
    progress = Progress(total, done=len(table.done_ids()))
    scores: dict[int, float] = {}
    trials = [baseline]
    batch = tune.trials if tune.search == "random" else workers
    try:
        _fly([baseline], spec, runs, table, workers, args.out, progress, scores)
        while len(trials) <= tune.trials:
            asked = search.ask(len(trials), min(batch, tune.trials + 1 - len(trials)))
            _fly(asked, spec, runs, table, workers, args.out, progress, scores)
            for trial in asked:
                search.tell(trial, scores[trial.number])
            trials.extend(asked)
    except KeyboardInterrupt:
        progress.close()
        _say(f"interrupted: {len(table.rows)} runs in {table.path}; --resume goes on")
        return 130
    progress.close()
    return _report(spec, trials, scores, args.out)


def _values(run: Run, trial: Trial) -> dict[str, Any]:
    return {
        **run.values,
        TRIAL: trial.number,
        Q_AXIS: list(trial.q_weights),
        R_AXIS: list(trial.r_weights),
    }


def _fly(
    trials: Sequence[Trial],
    spec: SweepSpec,
    runs: Sequence[Run],
    table: ResultsTable,
    workers: int,
    out: Path,
    progress: Progress,
    scores: dict[int, float],
) -> None:
    """Fly ``trials`` on every run (those not yet in the table), then score them."""
    done = table.done_ids()
    ids: dict[int, list[str]] = {}
    jobs = []
    for trial in trials:
        for run in runs:
            values = _values(run, trial)
            rid = run_id(spec, values)
            ids.setdefault(trial.number, []).append(rid)
            if rid not in done:
                jobs.append(job_for(spec, rid, values, out))
    run_local(jobs, workers, recorder(table, progress))
    rows = {str(r["run_id"]): r for r in table.rows}
    for trial in trials:
        scores[trial.number] = score([rows[i] for i in ids[trial.number]], spec.metric)


def score(rows: Sequence[Row], metric: str) -> float:
    """The mean of ``metric`` over ``rows``; infinity if a run failed or left it undefined."""
    values = [r.get(metric) for r in rows]
    if not rows or any(r[STATUS] != OK for r in rows) or any(v is None for v in values):
        return math.inf
    return float(np.mean([float(v) for v in values]))  # type: ignore[arg-type]


def _report(spec: SweepSpec, trials: list[Trial], scores: dict[int, float], out: Path) -> int:
    ranked = sorted(trials, key=lambda t: (scores[t.number], t.number))
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow([TRIAL, Q_AXIS, R_AXIS, f"mean_{spec.metric}"])
    for t in trials:
        writer.writerow([t.number, list(t.q_weights), list(t.r_weights), scores[t.number]])
    write_text_atomic(out / "trials.csv", text.getvalue())
    best = ranked[0]
    base = scores[0]
    if not math.isfinite(scores[best.number]):
        _say(f"no trial flew every run with {spec.metric} defined; see {out / 'trials.csv'}")
        return 1
    path = write_best(spec, best, scores[best.number], base, out / "best.toml")
    gain = f"{scores[best.number] / base:.2f}x the baseline's" if math.isfinite(base) else ""
    print(
        f"baseline (trial 0): Q = {list(trials[0].q_weights)}, R = {list(trials[0].r_weights)}: "
        f"mean {spec.metric} = {base:.4g}"
    )
    print(
        f"best (trial {best.number}): Q = {list(best.q_weights)}, R = {list(best.r_weights)}: "
        f"mean {spec.metric} = {scores[best.number]:.4g} {gain}"
    )
    print(f"written: {path} (asr-autopilot --config / asr-sim --config), {out / 'trials.csv'}")
    return 0


def _reference(name: str, found: Path, folder: Path) -> str:
    """How a file written in ``folder`` names the controller file ``found`` (named
    ``name`` where it was read): by that name when the search order finds the same file
    from ``folder`` (a shipped preset: the file then works on any machine), else by its
    absolute path."""
    try:
        if find_config(name, beside=folder).resolve() == found.resolve():
            return name
    except AsrError:
        pass
    return str(found.resolve())


def write_best(spec: SweepSpec, best: Trial, score_: float, base: float, path: Path) -> Path:
    """The autopilot file that flies ``best``; checked by the autopilot's loader."""
    weights = {"q_weights": list(best.q_weights), "r_weights": list(best.r_weights)}
    beside = spec.path.parent
    if spec.runner == "offline":
        controller = find_config(spec.controller, beside=beside)
        doc: dict[str, Any] = {
            "controller": _reference(spec.controller, controller, path.parent),
            "mpc": weights,
        }
    else:
        source = find_config(spec.autopilot, beside=beside)
        doc = read_toml(source)
        ref = str(doc.get("controller", "asr.toml"))
        doc["controller"] = _reference(ref, find_config(ref, beside=source.parent), path.parent)
        doc["mpc"] = {**doc.get("mpc", {}), **weights}
    header = (
        f"asr-sweep tune {spec.path.name}: trial {best.number}, mean {spec.metric} "
        f"{score_:.4g} over the spec's runs (baseline {base:.4g})"
    )
    write_text_atomic(path, toml_text(doc, header))
    load_autopilot(path)
    return path
