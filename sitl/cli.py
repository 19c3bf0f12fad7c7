"""``asr-sitl``: the simulated robot as a process speaking MAVLink like its I/O board."""

from __future__ import annotations

import argparse
import errno
import os
import signal
import socket
import sys
from pathlib import Path
from types import FrameType

from asr_autopilot.errors import AsrError
from asr_autopilot.exits import unix_tool
from asr_autopilot.io.links import LinkOpenError, parse_url
from asr_autopilot.io.mavlink_io import MavlinkEndpoint
from asr_autopilot.io.signing import SigningKey, load_key
from asr_autopilot.settings.locate import find_config
from asr_autopilot.version import __version__, add_version_option
from sitl.server import SitlServer
from sitl.settings import load_profile, load_sitl, with_battery_cells
from sitl.truth import TruthWriter


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="asr-sitl",
        description="Simulated amphibious spherical robot: 3-DOF plant, sensors and "
        "thrusters over MAVLink (see the README for the lockstep handshake).",
    )
    add_version_option(p)
    p.add_argument(
        "--listen",
        required=True,
        metavar="URL",
        help="link to serve: udpin:HOST:PORT (e.g. udpin:127.0.0.1:14560), udpout:, tcp:, "
        "tcpin:HOST:PORT or a serial device DEVICE[,BAUD]",
    )
    p.add_argument(
        "--profile", default="pool", help="sensor profile: pool, gps, or a TOML file (default pool)"
    )
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="SITL TOML file (default config/sitl.toml)",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep", action="store_true", help="advance only as fast as the peer echoes TIMESYNC"
    )
    mode.add_argument(
        "--speedup", type=float, default=1.0, metavar="N", help="real-time factor (default 1)"
    )
    p.add_argument("--seed", type=int, default=0, metavar="N", help="sensor noise seed (default 0)")
    p.add_argument(
        "--battery-cells",
        type=int,
        default=None,
        metavar="N",
        help="cells of the simulated pack (3: a 3S, as ArduSub's SITL; default: the config's)",
    )
    p.add_argument(
        "--truth",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the true state of every physics step to FILE (.csv or .npz)",
    )
    p.add_argument(
        "--system-id", type=int, default=1, metavar="N", help="MAVLink system id (default 1)"
    )
    p.add_argument(
        "--key-file",
        type=Path,
        default=None,
        metavar="FILE",
        help="MAVLink 2 signing: sign the link and refuse unsigned or replayed messages; "
        "FILE holds the passphrase and must be readable by its owner only (chmod 600)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S simulated seconds (default: run until signalled)",
    )
    return p


def _open(url: str, system_id: int, key: SigningKey | None) -> MavlinkEndpoint:
    """The --listen link, opened; LinkOpenError naming it and why not, in one line.

    The address is checked first, as asr-autopilot checks its own: pymavlink would take
    a port out of range or a mistyped scheme and fail deep inside with a traceback
    (OverflowError, ValueError), or bind ``udpin::PORT`` to every interface.
    """
    given = " ".join(url.split())
    try:
        target = parse_url(url)
    except LinkOpenError as err:
        raise LinkOpenError(f"listen link {err}") from None
    try:
        return MavlinkEndpoint(target, system_id=system_id, component_id=1, signing=key)
    except (OSError, ValueError, OverflowError) as err:
        raise LinkOpenError(f"listen link {given}: cannot open: {_open_problem(err)}") from None


def _open_problem(err: BaseException) -> str:
    """Why a link did not open, in a few words (its errno's text, not the whole chain
    pyserial or pymavlink wraps around it)."""
    if isinstance(err, socket.gaierror):
        return "host not found"
    code = getattr(err, "errno", None)
    if code == errno.EADDRINUSE:
        return "port already in use"
    reason = os.strerror(code) if isinstance(code, int) and code > 0 else str(err)
    return " ".join(reason.split())


@unix_tool("asr-sitl")
def main(argv: list[str] | None = None) -> int:
    """Entry point of ``asr-sitl``."""
    args = _parser().parse_args(argv)
    if not args.speedup > 0.0:
        print("asr-sitl: --speedup must be positive", file=sys.stderr)
        return 2
    if not 1 <= args.system_id <= 255:
        print("asr-sitl: --system-id must be in [1, 255]", file=sys.stderr)
        return 2
    try:
        config = load_sitl(args.config or find_config("sitl.toml"))
        if args.battery_cells is not None:
            config = with_battery_cells(config, args.battery_cells)
        profile = load_profile(args.profile)
        key = None if args.key_file is None else load_key(args.key_file)
    except (AsrError, ValueError) as err:
        print(f"asr-sitl: {err}", file=sys.stderr)
        return 2
    try:
        link = _open(args.listen, args.system_id, key)
    except LinkOpenError as err:
        print(f"asr-sitl: {err}", file=sys.stderr)
        return 2
    truth = None
    try:
        server = SitlServer(
            config,
            profile,
            link,
            seed=args.seed,
            lockstep=args.lockstep,
            speedup=args.speedup,
            system_id=args.system_id,
        )
        if args.truth is not None:
            truth = TruthWriter(args.truth, server.truth_columns)
            server.truth = truth
    except (OSError, ValueError) as err:
        link.close()
        print(f"asr-sitl: {err}", file=sys.stderr)
        return 2

    pace = "lockstep" if args.lockstep else f"real time x{args.speedup:g}"
    print(
        f"asr-sitl {__version__}: listening on {args.listen}, system {args.system_id}, "
        f"{pace}, profile {args.profile}, seed {args.seed}",
        file=sys.stderr,
        flush=True,
    )
    stop = {"requested": False}

    def request_stop(signum: int, _frame: FrameType | None) -> None:
        stop["requested"] = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    try:
        server.run(lambda: stop["requested"], duration_s=args.duration)
    finally:
        if truth is not None:
            truth.close()
        link.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
