#!/usr/bin/env python3
"""Print the README's "Adaptive Q, measured" table: fixed Q, eq. 17, the relative law, tuned Q.

    python tools/scripts/adaptive_table.py [--presets paper asr] [--jobs 2]
        [--demo | --demo-json FILE]

For each preset (config/paper.toml, config/asr.toml) and each of the paper's four cases
it runs asr-sim's closed loop (:mod:`asr_autopilot.sim.compare`) with

* the preset's fixed Q,
* adaptive Q with the paper's law (eqs. 15-17 as printed, absolute errors),
* adaptive Q with the relative law and the preset's [adaptive] settings (the default),
* the best fixed Q tools/tune_q.py found for the preset (config/tuned/<preset>-q.toml),

and prints one Markdown row per (preset, case): cross-track RMS after converging / over
the whole run, in m, the metrics asr-sim's JSON gives. ``--demo`` also flies asr-demo's
rectangle in SITL with the same four (``asr-demo rectangle --paper-law --q-weights
<asr tuned Q>``; about 4 minutes) and adds its row; ``--demo-json`` reads an earlier
asr-demo's ``metrics.json`` instead. The first line printed names the commit and the
command that reproduces the table.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from asr_autopilot.errors import UsageError
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES
from asr_autopilot.settings.config import ControllerConfig, load_controller, preset_path
from asr_autopilot.settings.files import read_toml
from asr_autopilot.sim.compare import compare, standard_variants
from asr_autopilot.sim.provenance import source_commit

ROOT = Path(__file__).resolve().parents[2]
TUNED = ROOT / "config" / "tuned"
COLUMNS = (
    ("fixed", "fixed Q"),
    ("paper", "adaptive, eq. 17"),
    ("relative", "adaptive, relative (default)"),
    ("tuned", "best fixed Q (search)"),
)
DEMO_LABELS = {"fixed": "fixed", "paper-law": "paper", "adaptive": "relative", "tuned": "tuned"}

Cell = tuple[float | None, float | None]


def commit() -> str:
    """The checked-out commit of this repository (see :func:`source_commit`)."""
    return source_commit(ROOT)


def tuned_q(preset: str) -> tuple[float, ...] | None:
    """The Q tools/tune_q.py wrote for ``preset``, or None if it has not been run."""
    path = TUNED / f"{preset}-q.toml"
    if not path.exists():
        return None
    q = read_toml(path).get("mpc", {}).get("q_weights")
    if not isinstance(q, list) or len(q) != 5:
        raise UsageError(f"{path}: want [mpc] q_weights = [5 numbers]")
    return tuple(float(v) for v in q)


def _fmt(cell: Cell) -> str:
    after, whole = cell
    a = "never" if after is None else f"{after:.4f}"
    w = "-" if whole is None or not math.isfinite(whole) else f"{whole:.4f}"
    return f"{a} / {w}"


def _verdict(fixed: Cell, relative: Cell) -> str:
    """Whether the relative law is no worse than fixed Q on both figures, and by how much."""
    parts = []
    for name, f, r in (("after", fixed[0], relative[0]), ("run", fixed[1], relative[1])):
        if f is None or r is None:
            parts.append(f"{name} -")
            continue
        parts.append(f"{name} {100.0 * (r - f) / f:+.0f}%" if f > 0 else f"{name} -")
    worse = any(
        r is None or (f is not None and r > f)
        for f, r in ((fixed[0], relative[0]), (fixed[1], relative[1]))
    )
    return ("**worse**: " if worse else "no worse: ") + ", ".join(parts)


def _row(preset: str, case: str, cells: dict[str, Cell]) -> str:
    shown = [_fmt(cells[k]) if k in cells else "-" for k, _ in COLUMNS]
    verdict = _verdict(cells["fixed"], cells["relative"])
    return f"| {preset} | {case} | " + " | ".join(shown) + f" | {verdict} |"


def offline_rows(preset: str, config: ControllerConfig, jobs: int) -> list[str]:
    """One row per case for ``preset``."""
    results = compare(standard_variants(config, tuned_q(preset)), SCENARIO_NAMES, jobs)
    rows = []
    for case in SCENARIO_NAMES:
        cells = {
            name: (
                per_case[case]["cross_track_rms_converged_m"],
                per_case[case]["cross_track_rms_m"],
            )
            for name, per_case in results.items()
        }
        rows.append(_row(preset, case, cells))
    return rows


def fly_demo(out: Path, q: tuple[float, ...] | None) -> Path:
    """Run asr-demo's rectangle with all four controllers; its metrics.json."""
    cmd = [sys.executable, "-m", "asr_autopilot.cli.demo", "rectangle", "--paper-law"]
    if q is not None:
        cmd += ["--q-weights", ",".join(f"{v:g}" for v in q)]
    cmd += ["--out", str(out)]
    print(f"flying: {' '.join(cmd[1:])}", file=sys.stderr, flush=True)
    done = subprocess.run(cmd, check=False)
    if done.returncode != 0:
        raise UsageError(f"asr-demo failed (exit {done.returncode}); see {out}")
    return out / "metrics.json"


def demo_row(metrics_json: Path) -> str:
    """The row of an asr-demo run from its metrics.json."""
    doc: dict[str, Any] = json.loads(metrics_json.read_text(encoding="utf-8"))
    cells: dict[str, Cell] = {}
    for label, run in doc["runs"].items():
        if label in DEMO_LABELS:
            cells[DEMO_LABELS[label]] = (run["rms_after_m"], run["rms_m"])
    if "fixed" not in cells or "relative" not in cells:
        raise UsageError(f"{metrics_json}: want at least the fixed and adaptive runs")
    return _row(f"asr-demo, SITL (seed {doc['seed']})", str(doc["scenario"]), cells)


def settings_lines(preset: str, config: ControllerConfig) -> list[str]:
    """What each column ran for ``preset``, for the lines under the table."""
    a = config.adaptive
    q = tuned_q(preset)
    return [
        f"- {preset}: fixed Q = diag{tuple(config.mpc.q_weights)}; eq. 17 with S = "
        f"{list(a.amplification)}, K = {list(a.gain)}, c = {a.offset:g}; relative with "
        f"max_multiple = {list(a.max_multiple)}, the same K and c, position_error = "
        f'"{a.position_error}"; best fixed Q = '
        + ("(not searched: run tools/tune_q.py)" if q is None else f"diag{q}")
    ]


def main(argv: list[str] | None = None) -> int:
    """Entry point; see the module docstring."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument(
        "--presets",
        nargs="*",
        default=["paper", "asr"],
        help="default: paper asr (none: demo only)",
    )
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    demo = p.add_mutually_exclusive_group()
    demo.add_argument("--demo", action="store_true", help="also fly asr-demo's rectangle")
    demo.add_argument("--demo-json", type=Path, default=None, help="asr-demo metrics.json")
    p.add_argument("--demo-out", type=Path, default=None, help="asr-demo folder (default: temp)")
    args = p.parse_args(argv)
    command = "python tools/scripts/adaptive_table.py " + " ".join(
        a if " " not in a else repr(a) for a in (argv if argv is not None else sys.argv[1:])
    )
    print(f"From `{command.strip()}` at commit {commit()}:")
    print()
    titles = " | ".join(title for _, title in COLUMNS)
    print(f"| preset | case | {titles} | relative against fixed Q |")
    print("|" + " --- |" * (len(COLUMNS) + 3))
    configs = {preset: load_controller(preset_path(preset)) for preset in args.presets}
    for preset, config in configs.items():
        for row in offline_rows(preset, config, args.jobs):
            print(row, flush=True)
    if args.demo or args.demo_json is not None:
        if args.demo_json is not None:
            path: Path = args.demo_json
        elif args.demo_out is not None:
            path = fly_demo(args.demo_out, tuned_q("asr"))
        else:
            path = fly_demo(Path(tempfile.mkdtemp(prefix="asr-demo-")), tuned_q("asr"))
        print(demo_row(path))
    print()
    print("Cells: cross-track RMS after converging / over the whole run, m.")
    for preset, config in configs.items():
        for line in settings_lines(preset, config):
            print(line)
    if args.demo or args.demo_json is not None:
        print(
            "- asr-demo: config/autopilot.toml (asr.toml's [adaptive], Q = diag(30, 30, 1, 1, 1), "
            "Np = 50); its best fixed Q is the asr preset's, flown as MPC_Q_*"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
