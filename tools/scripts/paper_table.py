#!/usr/bin/env python3
"""Print the README's metrics table: the paper's four cases, fixed and adaptive Q.

    python tools/scripts/paper_table.py [--config FILE] [--law relative|paper]

Runs asr_autopilot.sim.offline.simulate for every case with the given controller file
(default: the paper preset) and prints one Markdown table. ``--law`` picks the adaptive
law (default: the file's ``[adaptive] law``); ``paper`` is eq. 17 as printed, on the
outputs' own errors (``position_error = "output"``), as before issue 14.
tools/scripts/adaptive_table.py compares the laws with each other and with a tuned fixed Q.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from asr_autopilot.control.adaptive import LAWS
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES, make_scenario
from asr_autopilot.settings.config import load_controller, preset_path
from asr_autopilot.sim.compare import with_law
from asr_autopilot.sim.offline import simulate

COLUMNS = (
    ("converge_time_s", "converge s", "{:.2f}"),
    ("cross_track_rms_m", "XTE RMS m", "{:.3f}"),
    ("cross_track_rms_converged_m", "XTE RMS conv. m", "{:.4f}"),
    ("cross_track_max_converged_m", "XTE max conv. m", "{:.3f}"),
    ("heading_rms_converged_rad", "heading RMS conv. rad", "{:.3f}"),
    ("effort_f_u_rms_n", "F_u RMS N", "{:.2f}"),
    ("effort_f_r_rms_n_m", "F_r RMS N m", "{:.3f}"),
    ("constrained_steps", "constrained steps", "{:d}"),
    ("solver_failures", "failures", "{:d}"),
)


def main() -> None:
    """Entry point; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--config", type=Path, default=None)
    parser.add_argument("--law", choices=LAWS, default=None, help="default: the file's")
    args = parser.parse_args()
    base = load_controller(args.config or preset_path("paper"))
    law: str = args.law or base.adaptive.law
    print("| case | Q | " + " | ".join(title for _, title, _ in COLUMNS) + " |")
    print("|" + " --- |" * (len(COLUMNS) + 2))
    for name in SCENARIO_NAMES:
        for adaptive in (False, True):
            config = with_law(base, law) if adaptive else base.with_adaptive(False)
            scenario = make_scenario(
                name,
                speed_m_s=config.guidance.cruise_speed_m_s,
                corner_radius_m=config.guidance.corner_radius_m,
            )
            m = simulate(config, scenario).metrics
            cells = []
            for key, _, fmt in COLUMNS:
                value = m[key]
                cells.append("never" if value is None else fmt.format(value))
            q = f"adaptive ({law})" if adaptive else "fixed"
            print(f"| {name} | {q} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
