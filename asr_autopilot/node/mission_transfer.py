"""The mission protocol on the GCS link: the transfer half of the node's missions.

:class:`MissionTransfer` answers the mission messages of the GCS link (uploads, downloads,
clears of the mission and of the fence) on wall-clock time, since transfers are about the
link, through :class:`~asr_autopilot.mission.protocol.MissionServer`, and encodes its
answers as the node sends them. What is in force, and its flight, is the store's
(:mod:`.missions`); a complete upload is handed to it through ``commit``.

An uploaded item whose point lies at or beyond ``[mission] max_distance_m`` from home (0:
the geofence radius in force) is refused with MAV_MISSION_INVALID and a STATUSTEXT
(:class:`Reach`, :mod:`asr_autopilot.mission.reach`; the uploaded home item, not flown,
is not measured). A global item uploaded before home is known cannot be measured yet:
the upload is accepted with a STATUSTEXT saying so (:data:`UNMEASURED_TEXT`), and the
mission is measured when MISSION is asked for, once home is known.
"""

from __future__ import annotations

from collections.abc import Callable

from asr_autopilot.estimation.navigator import Home
from asr_autopilot.guidance.mission_runner import MissionSettings, skips_home_item
from asr_autopilot.io import telemetry
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import Severity
from asr_autopilot.mission.commands import command_from_item
from asr_autopilot.mission.items import (
    POSITION_COMMANDS,
    MissionItem,
    MissionItemError,
)
from asr_autopilot.mission.protocol import MissionServer, Outgoing, Peer
from asr_autopilot.mission.reach import ReachLimit, check_reach
from asr_autopilot.mission.wire import is_global
from asr_autopilot.node.gcs import addressed_to

#: Said with the ACK of an upload some of whose points cannot be measured yet.
UNMEASURED_TEXT = "No home yet: item distances checked at MISSION"


def _no_home() -> Home | None:
    return None


def _no_geofence_m() -> float:
    return 0.0


class Reach:
    """How far from home mission items may lie, and the home they are measured from.

    ``home`` and ``geofence_radius_m`` are read when an item is checked: the node's home
    (None until it is known) and the geofence radius in force (FS_FENCE_R, which a
    PARAM_SET changes). Until they are given, no home is known and no geofence is set.
    """

    def __init__(self, settings: MissionSettings) -> None:
        self.settings = settings
        self.home: Callable[[], Home | None] = _no_home
        self.geofence_radius_m: Callable[[], float] = _no_geofence_m

    def limit(self) -> ReachLimit:
        """``[mission] max_distance_m``, or the geofence radius when that is 0."""
        own_m = self.settings.max_distance_m
        if own_m > 0.0:
            return ReachLimit(own_m, "[mission] max_distance_m")
        return ReachLimit(self.geofence_radius_m(), "FS_FENCE_R (geofence radius)")

    def home_lat_lon(self) -> tuple[float, float] | None:
        home = self.home()
        return None if home is None else (home.lat_deg, home.lon_deg)

    def check_item(self, item: MissionItem) -> None:
        """An uploaded item (already found well-formed): refused if it lies too far."""
        if not self._is_home_item(item):
            check_reach(item, self.home_lat_lon(), self.limit())

    def first_too_far(self, items: list[MissionItem]) -> MissionItemError | None:
        """Why the first item of ``items`` lying too far is refused (None: none does)."""
        for item in items:
            try:
                self.check_item(item)
            except MissionItemError as err:
                return err
        return None

    def unmeasured(self, items: list[MissionItem]) -> bool:
        """Some item flies to a global point while home is not known to measure it from."""
        if self.home() is None:
            return any(_global_point(item) and not self._is_home_item(item) for item in items)
        return False

    def _is_home_item(self, item: MissionItem) -> bool:
        """Item 0 as the home an ArduPilot-style ground station uploads: not flown, so
        not measured (``[mission] home_item``)."""
        return item.seq == 0 and skips_home_item([command_from_item(item)], self.settings)


def _global_point(item: MissionItem) -> bool:
    return item.command in POSITION_COMMANDS and is_global(item.frame)


class MissionTransfer:
    """The mission protocol's server for one vehicle, its uploads checked by ``reach``."""

    def __init__(
        self,
        items: list[MissionItem],
        commit: Callable[[list[MissionItem]], None],
        fence_items: list[MissionItem],
        commit_fence: Callable[[list[MissionItem]], None],
        reach: Reach,
        system_id: int,
        component_id: int,
    ) -> None:
        self.server = MissionServer(
            items,
            commit,
            fence_items=fence_items,
            commit_fence=commit_fence,
            check_mission_item=reach.check_item,
        )
        self.reach = reach
        self.system_id = system_id
        self.component_id = component_id

    @property
    def items(self) -> list[MissionItem]:
        """The mission in force, as uploaded."""
        return self.server.items

    def handle(self, msg: Incoming, now_s: float) -> list[Message]:
        """Answer a mission message from the GCS link (anything else: nothing)."""
        fields = msg.fields
        if not addressed_to(fields, self.system_id, self.component_id):
            return []
        uploads = self.server.counters["uploads"]
        out = self.server.handle(msg.type, fields, Peer(msg.src_system, msg.src_component), now_s)
        if self.server.counters["uploads"] != uploads and self.reach.unmeasured(self.items):
            # Before the ACK, so that a client reading the ACK finds it already there.
            out.insert(0, ("statustext", {"severity": Severity.NOTICE, "text": UNMEASURED_TEXT}))
        return encode(out)

    def poll(self, now_s: float) -> list[Message]:
        """Retries and timeouts of a transfer in progress (wall clock)."""
        return encode(self.server.poll(now_s))


def encode(out: list[Outgoing]) -> list[Message]:
    """The protocol's answers as the node sends them (STATUSTEXT cut to one message)."""
    encoded: list[Message] = []
    for name, f in out:
        if name == "statustext":
            encoded.append(telemetry.statustext(int(f["severity"]), str(f["text"])))
        else:
            encoded.append((name, f))
    return encoded
