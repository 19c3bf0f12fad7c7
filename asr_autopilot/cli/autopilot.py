"""``asr-autopilot``: the companion-computer process between the robot and a ground station."""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from asr_autopilot.errors import AsrError
from asr_autopilot.exits import unix_tool
from asr_autopilot.io.atomic import write_text_atomic
from asr_autopilot.io.links import Link, LinkOpenError
from asr_autopilot.io.signing import load_key
from asr_autopilot.io.systemd import SystemdNotifier
from asr_autopilot.node.node import Node
from asr_autopilot.settings.autopilot import AutopilotConfig, load_autopilot
from asr_autopilot.settings.locate import find_config
from asr_autopilot.settings.param_table import make_store
from asr_autopilot.vehicle.thrusters import ThrusterSpec
from asr_autopilot.version import __version__, add_version_option

if TYPE_CHECKING:
    from asr_autopilot.io.recording import Recording

DEFAULT_GCS = "udpout:127.0.0.1:14550"
"""Where QGroundControl listens by default."""
RERUN_DEFAULT = "default"
"""``--rerun-connect`` given without a URL: Rerun's default viewer address."""


def default_params_path() -> Path:
    """Where accepted parameter values persist: params.json in systemd's
    $STATE_DIRECTORY (``StateDirectory=`` of the unit, the first if several), else in
    $XDG_STATE_HOME/asr-autopilot/ (~/.local/state/asr-autopilot/)."""
    unit_state = os.environ.get("STATE_DIRECTORY", "").split(":")[0]
    if unit_state:
        return Path(unit_state) / "params.json"
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "asr-autopilot" / "params.json"


def default_mission_path() -> Path:
    """Where the mission in force is kept: mission.json beside params.json."""
    return default_params_path().with_name("mission.json")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="asr-autopilot",
        description="MPC trajectory-tracking autopilot: reads the robot's sensors over "
        "MAVLink, estimates its state, and drives its thrusters with RC_CHANNELS_OVERRIDE.",
    )
    add_version_option(p)
    p.add_argument(
        "--vehicle",
        required=True,
        metavar="URL",
        help="link to the I/O board or asr-sitl: udpout:127.0.0.1:14560, udpin:0.0.0.0:14550, "
        "tcp:HOST:5760, or a serial port /dev/ttyUSB0,921600",
    )
    p.add_argument(
        "--gcs",
        default=DEFAULT_GCS,
        metavar="URL",
        help=f"link to the ground station (default {DEFAULT_GCS}, where QGroundControl "
        "listens); also udpin:/udp:0.0.0.0:14550, udpbcast:192.168.2.255:14550, "
        "tcpin:0.0.0.0:5760 (one client at a time), tcp:HOST:PORT",
    )
    p.add_argument(
        "--gcs-key-file",
        type=Path,
        default=None,
        metavar="FILE",
        help="sign the GCS link with MAVLink 2 signing and refuse unsigned, badly signed and "
        "replayed messages on it; FILE holds the passphrase (as MAVProxy's `signing key`) "
        "and must be readable by its owner only (chmod 600)",
    )
    p.add_argument(
        "--vehicle-key-file",
        type=Path,
        default=None,
        metavar="FILE",
        help="sign the vehicle link the same way (the board or asr-sitl --key-file must "
        "have the same passphrase)",
    )
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="autopilot TOML file (default config/autopilot.toml)",
    )
    p.add_argument(
        "--params",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"where parameters set over MAVLink persist (default {default_params_path()})",
    )
    p.add_argument(
        "--mission",
        type=Path,
        default=None,
        metavar="FILE",
        help="where the mission uploaded from a ground station is kept across restarts "
        f"(default {default_mission_path()})",
    )
    p.add_argument(
        "--rrd",
        type=Path,
        default=None,
        metavar="FILE",
        help="save a Rerun recording of every control step to FILE (.rrd)",
    )
    p.add_argument(
        "--rerun-connect",
        nargs="?",
        const=RERUN_DEFAULT,
        default=None,
        metavar="URL",
        help="stream a Rerun recording to a viewer (default rerun+http://127.0.0.1:9876/proxy, "
        "where `rerun` listens)",
    )
    p.add_argument(
        "--stats",
        type=Path,
        default=None,
        metavar="FILE",
        help="at a clean stop, write the controller's counters (MPC steps, solves, "
        "fallbacks, solver failures) to FILE as JSON (asr-sweep reads it)",
    )
    p.add_argument(
        "--log-level",
        default="info",
        choices=("debug", "info", "warning", "error"),
        help="log detail on stderr (default info)",
    )
    return p


@unix_tool("asr-autopilot")
def main(argv: list[str] | None = None) -> int:
    """Entry point of ``asr-autopilot``."""
    args = _parser().parse_args(argv)
    logging.basicConfig(
        level=args.log_level.upper(), format="asr-autopilot: %(levelname)s: %(message)s"
    )
    # pymavlink logs each signing stream it meets ("new stream") and each refusal at
    # INFO; the refusals are reported, counted by type, by the node itself.
    logging.getLogger("pymavlink").setLevel(logging.WARNING)
    log = logging.getLogger("asr_autopilot")
    try:
        config = load_autopilot(args.config or find_config("autopilot.toml"))
        params_path = args.params or default_params_path()
        params_path.parent.mkdir(parents=True, exist_ok=True)
        params = make_store(config, params_path)
        mission_path = args.mission or default_mission_path()
        mission_path.parent.mkdir(parents=True, exist_ok=True)
        gcs_key = None if args.gcs_key_file is None else load_key(args.gcs_key_file)
        vehicle_key = None if args.vehicle_key_file is None else load_key(args.vehicle_key_file)
    except (AsrError, OSError) as err:
        print(f"asr-autopilot: {err}", file=sys.stderr)
        return 2
    for warning in params.load_warnings:
        log.warning("%s", warning)  # each names the file
    links = config.links
    try:
        vehicle = Link(
            args.vehicle,
            links.vehicle_system_id,
            links.vehicle_component_id,
            name="vehicle",
            signing=vehicle_key,
        )
    except LinkOpenError as err:
        print(f"asr-autopilot: {err}", file=sys.stderr)
        return 2
    try:
        gcs = Link(
            args.gcs,
            links.gcs_system_id,
            links.gcs_component_id,
            name="gcs",
            signing=gcs_key,
            flood_guard=True,
        )
    except LinkOpenError as err:
        vehicle.close()
        print(f"asr-autopilot: {err}", file=sys.stderr)
        return 2

    stop = {"requested": False}

    def request_stop(signum: int, _frame: FrameType | None) -> None:
        stop["requested"] = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    try:
        recording = _recording(args, config)
    except Exception as err:  # rerun's sinks raise their own types
        vehicle.close()
        gcs.close()
        print(f"asr-autopilot: cannot open the Rerun recording: {err}", file=sys.stderr)
        return 2
    node = Node(
        config, vehicle, gcs, params, mission_path, recording=recording, notifier=SystemdNotifier()
    )
    # One start-up line whatever the log level: what it talks to and what it flies.
    print(
        f"asr-autopilot {__version__}: vehicle {args.vehicle}, gcs {args.gcs}, "
        f"controller {config.controller.source}, parameters {params_path}, "
        f"mission {mission_path}",
        file=sys.stderr,
        flush=True,
    )
    for name, key in (("gcs", gcs_key), ("vehicle", vehicle_key)):
        if key is not None:
            log.info("%s link signed (key file %s)", name, key.path)
    held = held_after_a_crash(config.controller.vehicle.thrusters)
    if held:
        print(f"asr-autopilot: warning: {held}", file=sys.stderr, flush=True)
    node.run(lambda: stop["requested"])
    log.info("stopped: thrusters neutral")
    if args.stats is not None:
        _write_stats(args.stats, node)
    return 0


def _write_stats(path: Path, node: Node) -> None:
    """The counters of the MPC flying at the stop (a parameter change that rebuilds the
    controller starts them anew), written whole or not at all."""
    counters = node.chain.mpc.counters
    document = {"mpc": counters.as_dict(), "failure_statuses": counters.failure_statuses}
    try:
        write_text_atomic(path, json.dumps(document, indent=1) + "\n")
    except OSError as err:
        logging.getLogger("asr_autopilot").warning("cannot write the stats to %s: %s", path, err)


#: The RC channels ArduSub's pilot-input failsafe puts back to their trim when the
#: overrides stop (its six pilot inputs, RCMAP_*; docs/ardusub.md).
ARDUSUB_PILOT_CHANNELS = range(1, 7)


def held_after_a_crash(thrusters: Sequence[ThrusterSpec]) -> str | None:
    """The warning for jets on channels an ArduSub board would hold at their last pulse
    if this process died (kill -9, a cut cable), or None when every jet is on 1-6."""
    held = [t for t in thrusters if t.channel not in ARDUSUB_PILOT_CHANNELS]
    if not held:
        return None
    jets = ", ".join(f"{t.name} on RC channel {t.channel}" for t in held)
    return (
        f"{jets}: outside ArduSub's pilot channels 1-6, which its pilot-input failsafe "
        "returns to neutral; after a crash the board holds their last pulse unless the "
        "ESCs or servo outputs stop it (docs/ardusub.md, 'Other channel layouts')"
    )


def _recording(args: argparse.Namespace, config: AutopilotConfig) -> Recording | None:
    """The Rerun recording the flags ask for; None (rerun never imported) without them."""
    if args.rrd is None and args.rerun_connect is None:
        return None
    from asr_autopilot.io.recording import DEFAULT_CONNECT_URL, Recording  # noqa: PLC0415

    url = args.rerun_connect
    if url == RERUN_DEFAULT:
        url = DEFAULT_CONNECT_URL
    if args.rrd is not None:
        args.rrd.parent.mkdir(parents=True, exist_ok=True)
    return Recording(config.controller.vehicle, rrd=args.rrd, connect_url=url)


if __name__ == "__main__":
    sys.exit(main())
