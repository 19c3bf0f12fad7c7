"""One waypoint mission flown by the whole stack on this machine: asr-sitl (lockstep, a
truth file) and asr-autopilot as real processes over MAVLink/UDP on 127.0.0.1, the
mission uploaded through the mission protocol, MISSION selected, armed, until "Mission
complete". asr-demo and asr-sweep's SITL runner fly this way.

It starts the stack with :mod:`asr_autopilot.sim.stack` and reads the SITL's truth file;
it never imports the SITL.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from asr_autopilot.errors import AsrError
from asr_autopilot.gcs.mission_client import MissionClient
from asr_autopilot.sim.stack import (
    AUTOPILOT_MODULE,
    SITL_MODULE,
    AutopilotOptions,
    SitlOptions,
    Stack,
    StackOptions,
)
from asr_autopilot.sim.waypoint_missions import WaypointMission, mission_items

#: Wall-clock limits, s.
START_TIMEOUT_S = 30.0
ARM_TIMEOUT_S = 60.0
RUN_TIMEOUT_S = 120.0


@dataclass(frozen=True)
class FlightSetup:
    """How one flight is flown: where its files go and what the processes are given."""

    out: Path
    """Folder of the truth file, the logs and the autopilot's state files."""
    label: str
    """Names the files: ``truth-LABEL.npz``, ``run-LABEL.rrd``, ``params-LABEL.json``, ..."""
    title: str
    seed: int
    params: dict[str, float] = field(default_factory=dict)
    """MAVLink parameters set before arming, as a ground station would."""
    sitl_args: tuple[str, ...] = ("--profile", "pool")
    autopilot_args: tuple[str, ...] = ()
    rrd: bool = True
    """Record the flight in Rerun (``run-LABEL.rrd``)."""
    run_timeout_s: float = RUN_TIMEOUT_S
    """Wall seconds from arming to "Mission complete"."""


def fly(
    mission: WaypointMission, setup: FlightSetup, say: Callable[[str], None] | None = None
) -> Path:
    """Fly ``mission`` as ``setup`` says; the truth file it leaves. ``say`` hears its
    progress (waypoints, the end). Raises AsrError (a process stopped, a parameter
    refused), TimeoutError or MissionProtocolError; the processes are always stopped."""
    tell = say or (lambda _text: None)
    out, label = setup.out, setup.label
    truth = out / f"truth-{label}.npz"
    options = StackOptions(
        logs=out,
        sitl=SitlOptions(lockstep=True, truth=truth, seed=setup.seed, extra=setup.sitl_args),
        autopilot=AutopilotOptions(
            rrd=out / f"run-{label}.rrd" if setup.rrd else None,
            params=out / f"params-{label}.json",
            mission=out / f"mission-{label}.json",
            extra=setup.autopilot_args,
        ),
        sitl_log=f"{SITL_MODULE}-{label}.log",
        autopilot_log=f"{AUTOPILOT_MODULE}-{label}.log",
        log_stdout=False,
    )
    with Stack(options) as stack:
        gcs = stack.gcs

        def alive() -> bool:
            stack.check_alive()  # ProcessDiedError (an AsrError) names the process and its log
            return True

        stack.wait_heartbeat(START_TIMEOUT_S)
        for name, value in setup.params.items():
            got = gcs.param_set(name, value)
            if not math.isclose(got, value, rel_tol=1e-6):
                raise AsrError(f"the autopilot refused {name} = {value:g} (it holds {got:g})")
        home_msg = gcs.wait_for("HOME_POSITION", START_TIMEOUT_S, since=0)
        home = (home_msg.fields["latitude"] * 1e-7, home_msg.fields["longitude"] * 1e-7)
        items = mission_items(mission, home)
        MissionClient(gcs.link, system_id=255, target_system=1).upload(items)
        tell(f"{setup.title}: mission of {len(items)} waypoints uploaded; arming")
        gcs.until(
            lambda: alive() and gcs.set_mode("mission", 5.0) == 0,
            ARM_TIMEOUT_S,
            what="MISSION accepted",
        )
        gcs.until(lambda: alive() and gcs.arm(5.0) == 0, ARM_TIMEOUT_S, what="arming accepted")
        shown = [-1]

        def done() -> bool:
            alive()
            current = gcs.heard.of("MISSION_CURRENT")
            if current and int(current[-1].fields["seq"]) != shown[0]:
                shown[0] = int(current[-1].fields["seq"])
                tell(f"{setup.title}: waypoint {shown[0] + 1} of {len(items)}")
            return "Mission complete" in gcs.heard.texts()

        gcs.until(done, setup.run_timeout_s, what="the end of the mission")
        tell(f"{setup.title}: mission complete")
    return truth
