"""``asr-demo [SCENARIO]``: the whole system in one command, on this machine.

It starts the SITL as a process and reads its truth files; it never imports the SITL.

For the scenario's mission it runs asr-sitl (lockstep, a truth file) and asr-autopilot
as real processes talking MAVLink over UDP on 127.0.0.1, uploads the mission through
the mission protocol, selects MISSION, arms, and waits for "Mission complete"; once
with the fixed Q, once with the adaptive Q (eqs. 15-16 with the law configured, the
relative one by default), and on request once with the paper's eq. 17 and once with a
given fixed Q. Each run's settings are set as MAVLink parameters (ADPT_ENABLE, ADPT_LAW,
MPC_Q_*) before arming, as a ground station would. Then it writes into the output folder
the truth files, the autopilot's Rerun recordings (``run-fixed.rrd``,
``run-adaptive.rrd``, ...), the paper-style figures (:mod:`asr_autopilot.sim.figures`) and
the metrics table (``metrics.txt``, also printed, and ``metrics.json``). Processes it
started are always stopped, also on Ctrl-C or a failure.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from asr_autopilot.control.adaptive import LAWS, POSITION_ERRORS
from asr_autopilot.errors import AsrError
from asr_autopilot.exits import missing_extra, unix_tool
from asr_autopilot.gcs.mission_client import MissionProtocolError
from asr_autopilot.io.truth_file import read_truth
from asr_autopilot.sim import flight
from asr_autopilot.sim.figures import Track, metrics, render, track_of
from asr_autopilot.sim.flight import FlightSetup
from asr_autopilot.sim.waypoint_missions import SCENARIOS, WaypointMission, reference_path
from asr_autopilot.version import add_version_option

DemoScenario = WaypointMission
"""asr-demo's scenarios are :data:`asr_autopilot.sim.flight.SCENARIOS`."""


@dataclass(frozen=True)
class DemoRun:
    """One flight: its label (file names) and the parameters set before arming."""

    label: str
    """``fixed``, ``adaptive``, ``paper-law`` or ``tuned``: names the truth, rrd and logs."""
    title: str
    """Its row in the printed table."""
    params: dict[str, float] = field(default_factory=dict)


_Q_NAMES = ("MPC_Q_X", "MPC_Q_Y", "MPC_Q_YAW", "MPC_Q_U", "MPC_Q_R")

FIXED = DemoRun("fixed", "fixed Q", {"ADPT_ENABLE": 0.0})
ADAPTIVE = DemoRun(
    "adaptive", "adaptive Q", {"ADPT_ENABLE": 1.0, "ADPT_LAW": float(LAWS.index("relative"))}
)
PAPER_LAW = DemoRun(
    "paper-law",
    "eq. 17 Q",
    {
        "ADPT_ENABLE": 1.0,
        "ADPT_LAW": float(LAWS.index("paper")),
        "ADPT_POS_ERR": float(POSITION_ERRORS.index("output")),
    },
)


def tuned_run(q_weights: tuple[float, ...]) -> DemoRun:
    """A fixed-Q flight with the given Q = diag(x, y, yaw, u, r) set as MPC_Q_*."""
    return DemoRun(
        "tuned", "tuned Q", {"ADPT_ENABLE": 0.0, **dict(zip(_Q_NAMES, q_weights, strict=True))}
    )


def _say(text: str) -> None:
    print(f"asr-demo: {text}", file=sys.stderr, flush=True)


def fly(scenario: DemoScenario, out: Path, run: DemoRun, seed: int) -> Path:
    """One run of the scenario's mission with ``run``'s parameters; the truth file it leaves."""
    setup = FlightSetup(out=out, label=run.label, title=run.title, seed=seed, params=run.params)
    return flight.fly(scenario, setup, say=_say)


def _table(rows: list[tuple[str, dict[str, float | None]]]) -> str:
    def fmt(v: float | None, unit: str) -> str:
        return "-" if v is None or not math.isfinite(v) else f"{v:.3f} {unit}"

    def ratio(v: float | None, ref: float | None) -> str:
        ok = v is not None and ref is not None and math.isfinite(v) and ref > 0.0
        return f"{v / ref:.2f}x" if ok and v is not None and ref is not None else "-"

    fixed = rows[0][1]
    lines = [
        f"{'run':<12}{'converged at':>14}{'RMS after':>14}{'max after':>14}{'RMS whole run':>16}"
        f"{'RMS after / fixed':>20}"
    ]
    for label, m in rows:
        lines.append(
            f"{label:<12}{fmt(m['converged_at_s'], 's'):>14}{fmt(m['rms_after_m'], 'm'):>14}"
            f"{fmt(m['max_after_m'], 'm'):>14}{fmt(m['rms_m'], 'm'):>16}"
            f"{ratio(m['rms_after_m'], fixed['rms_after_m']):>20}"
        )
    return "\n".join(lines)


def _q_weights(text: str) -> tuple[float, ...]:
    """``--q-weights X,Y,YAW,U,R``: five positive numbers."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"want five numbers X,Y,YAW,U,R, got {text!r}") from None
    if len(values) != 5 or not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise argparse.ArgumentTypeError(f"want five numbers >= 0 X,Y,YAW,U,R, got {text!r}")
    return values


@unix_tool("asr-demo")
def main(argv: list[str] | None = None) -> int:
    """Entry point of ``asr-demo``."""
    p = argparse.ArgumentParser(
        prog="asr-demo",
        description="Fly a scenario's waypoint mission in SITL with asr-autopilot (fixed and "
        "adaptive Q, optionally the paper's eq. 17 and a given fixed Q), then write figures and "
        "the metrics table. Scenarios: "
        + "; ".join(f"{s.name}: {s.description}" for s in SCENARIOS.values()),
    )
    add_version_option(p)
    p.add_argument("scenario", nargs="?", default="rectangle", choices=sorted(SCENARIOS))
    p.add_argument(
        "--out", type=Path, default=Path("demo-out"), help="output folder (default demo-out)"
    )
    p.add_argument("--seed", type=int, default=1, help="sensor noise seed (default 1)")
    p.add_argument("--fixed-only", action="store_true", help="one run, fixed Q (faster)")
    p.add_argument(
        "--paper-law",
        action="store_true",
        help="also fly the adaptive Q of the paper's eq. 17 (ADPT_LAW = paper)",
    )
    p.add_argument(
        "--q-weights",
        type=_q_weights,
        default=None,
        metavar="X,Y,YAW,U,R",
        help="also fly fixed Q = diag(X, Y, YAW, U, R), e.g. config/tuned/asr-q.toml",
    )
    args = p.parse_args(argv)
    problem = missing_extra("asr-demo", "matplotlib", "tools")  # before anything runs
    if problem is not None:
        print(problem, file=sys.stderr)
        return 2
    scenario = SCENARIOS[args.scenario]
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    runs = [FIXED]
    if not args.fixed_only:
        runs.append(ADAPTIVE)
    if args.paper_law:
        runs.append(PAPER_LAW)
    if args.q_weights is not None:
        runs.append(tuned_run(args.q_weights))
    try:
        truths = {run.label: fly(scenario, out, run, seed=args.seed) for run in runs}
    except KeyboardInterrupt:
        _say("interrupted: processes stopped")
        return 130
    except (AsrError, MissionProtocolError, TimeoutError, OSError) as err:
        _say(f"failed: {err}")
        return 1
    path = reference_path(scenario)
    titles = {run.label: run.title for run in runs}
    tracks: dict[str, Track] = {
        k: track_of(read_truth(v), path, titles[k]) for k, v in truths.items()
    }
    figures = render(
        out / "figures", path, tracks["fixed"], tracks.get("adaptive"), title=scenario.name
    )
    results = {k: metrics(t) for k, t in tracks.items()}
    table = _table([(titles[k], m) for k, m in results.items()])
    (out / "metrics.txt").write_text(table + "\n", encoding="utf-8")
    document = {
        "scenario": scenario.name,
        "seed": args.seed,
        "runs": {
            k: {"title": titles[k], "params": run.params, **results[k]}
            for k, run in ((r.label, r) for r in runs)
        },
    }
    (out / "metrics.json").write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
    print(f"{scenario.name}: {scenario.description}; cross-track error of the true track")
    print(table)
    print(f"figures: {', '.join(str(f) for f in figures)}")
    for run in runs:
        print(f"recording ({run.title}): open it with `rerun {out / f'run-{run.label}.rrd'}`")
    _say(f"done in {time.monotonic() - started:.0f} s; everything is in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
