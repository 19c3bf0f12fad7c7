"""Fixed against adaptive Q on the paper's four cases, offline, on a small process pool.

The comparison of issue 14: for one controller preset, the configured fixed Q, the
adaptive Q with the paper's eq. 17 (``law = "paper"``), the adaptive Q with the law
relative to the base Q (``law = "relative"``, the default) and any other fixed Q (the
one config/tuned/ holds). Each (variant, case) pair is one closed-loop run of
:func:`asr_autopilot.sim.offline.simulate`; the runs are independent, so they are spread
over ``jobs`` worker processes (at most a handful: a run is a few seconds of one core).
Only the two cross-track figures the comparison is about are kept (see
:data:`METRICS`), so results travel between processes as small dicts.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

from asr_autopilot.errors import UsageError
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES, make_scenario
from asr_autopilot.settings.config import ControllerConfig
from asr_autopilot.sim.offline import simulate

METRICS = ("cross_track_rms_converged_m", "cross_track_rms_m")
"""asr-sim's cross-track RMS after converging (first step within 0.05 m) and over the run."""

MAX_JOBS = 8
"""More workers than this is a mistake on a machine that also runs other work."""


@dataclass(frozen=True)
class Variant:
    """One controller to compare: a name for the table and the configuration it runs."""

    name: str
    config: ControllerConfig


def with_q(config: ControllerConfig, q_weights: Sequence[float]) -> ControllerConfig:
    """``config`` with fixed Q = diag(q_weights) (adaptive off)."""
    mpc = replace(config.mpc, q_weights=tuple(float(q) for q in q_weights))
    return replace(config, mpc=mpc).with_adaptive(False)


def with_law(config: ControllerConfig, law: str) -> ControllerConfig:
    """``config`` with adaptive Q on with ``law`` and the file's other adaptive settings.

    The paper law also gets eq. 15 on x and y as they are (``position_error =
    "output"``), so that it is the law as printed (with absolute errors), as before
    issue 14, whatever the file sets for the relative law.
    """
    adaptive = replace(config.adaptive, enabled=True, law=law)
    if law == "paper":
        adaptive = replace(adaptive, position_error="output")
    return replace(config, adaptive=adaptive)


def standard_variants(
    config: ControllerConfig, tuned_q: Sequence[float] | None = None
) -> list[Variant]:
    """The issue's comparison: fixed Q, eq. 17, the relative law and (if given) a tuned Q."""
    variants = [
        Variant("fixed", config.with_adaptive(False)),
        Variant("paper", with_law(config, "paper")),
        Variant("relative", with_law(config, "relative")),
    ]
    if tuned_q is not None:
        variants.append(Variant("tuned", with_q(config, tuned_q)))
    return variants


def run_case(config: ControllerConfig, case: str) -> dict[str, float | None]:
    """The :data:`METRICS` of one closed-loop run of ``case`` with ``config``."""
    scenario = make_scenario(
        case,
        speed_m_s=config.guidance.cruise_speed_m_s,
        corner_radius_m=config.guidance.corner_radius_m,
    )
    metrics = simulate(config, scenario).metrics
    out: dict[str, float | None] = {}
    for key in METRICS:
        value = metrics[key]
        out[key] = None if value is None else float(value)
    return out


def _run(job: tuple[ControllerConfig, str]) -> dict[str, float | None]:
    return run_case(*job)


def run_cases(
    jobs_list: Iterable[tuple[ControllerConfig, str]], jobs: int = 2
) -> list[dict[str, float | None]]:
    """:func:`run_case` of every (config, case), in order, on ``jobs`` processes (1: here)."""
    if not 1 <= jobs <= MAX_JOBS:
        raise UsageError(f"jobs must be in [1, {MAX_JOBS}], got {jobs}")
    work = list(jobs_list)
    if jobs == 1 or len(work) <= 1:
        return [_run(job) for job in work]
    with ProcessPoolExecutor(max_workers=min(jobs, len(work))) as pool:
        return list(pool.map(_run, work))


def compare(
    variants: Sequence[Variant], cases: Sequence[str] = SCENARIO_NAMES, jobs: int = 2
) -> dict[str, dict[str, dict[str, float | None]]]:
    """``{variant: {case: metrics}}`` for every variant on every case."""
    unknown = sorted(set(cases) - set(SCENARIO_NAMES))
    if unknown:
        raise UsageError(f"unknown case {unknown[0]!r}; want one of {', '.join(SCENARIO_NAMES)}")
    pairs = [(v, c) for v in variants for c in cases]
    results = run_cases(((v.config, c) for v, c in pairs), jobs)
    out: dict[str, dict[str, dict[str, float | None]]] = {v.name: {} for v in variants}
    for (v, c), m in zip(pairs, results, strict=True):
        out[v.name][c] = m
    return out
