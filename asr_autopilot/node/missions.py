"""The node's missions: the protocol on the GCS link, the store, and MISSION mode.

:class:`Missions` joins the pure parts (:mod:`asr_autopilot.mission`): it answers the
mission messages of the GCS link (on wall-clock time: transfers are about the link),
stores every accepted mission before it is put in force, starts MISSION from the
current item and turns the runner's events into MAVLink: MISSION_ITEM_REACHED,
MISSION_CURRENT (on change and at 1 Hz of vehicle time) and a STATUSTEXT when the
mission ends.

The store, the protocol and downloads keep the wire items exactly as uploaded; the
runner flies typed commands (:mod:`asr_autopilot.mission.commands`), converted here once
when a mission is loaded or committed.

The fence (MAV_MISSION_TYPE_FENCE) is uploaded, stored (``fence.json`` beside
``mission.json``; beside another mission file ``<stem>.fence.json``) and reloaded the
same way; :meth:`Missions.fence_clearance_m` places it about home once home is known and
tells the geofence failsafe how far inside it (or outside) the robot is.

An uploaded item whose point lies at or beyond ``[mission] max_distance_m`` from home (0:
the geofence radius in force) is refused with MAV_MISSION_INVALID and a STATUSTEXT
(:mod:`asr_autopilot.mission.reach`; the uploaded home item, not flown, is not
measured). A global item uploaded before home is known cannot be measured yet: the
upload is accepted with a STATUSTEXT saying so, and the mission is measured when MISSION
is asked for (:meth:`Missions.available`), once home is known; MISSION cannot be
selected before that anyway. Refusing such uploads outright, as a "go here" before home
is, would refuse every mission a ground station sends on connecting, before the first
fixes. The same check at MISSION also catches a mission stored by an earlier run about
another home, and a limit lowered since the upload.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from asr_autopilot.angles import wrap_pi
from asr_autopilot.estimation import NavState
from asr_autopilot.estimation.navigator import Home
from asr_autopilot.guidance.mission_runner import (
    EventKind,
    MissionRunner,
    MissionSettings,
    ned_of,
    skips_home_item,
)
from asr_autopilot.guidance.targets import Target, TargetReport, crabbed
from asr_autopilot.guidance.trajectory import Path as GuidancePath
from asr_autopilot.io import telemetry
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.mission_store import FENCE_FILE_MAX_BYTES, MissionStore
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import Severity
from asr_autopilot.mission.commands import MissionCommandT, command_from_item, commands_from_items
from asr_autopilot.mission.fence import Fence, LocalFence, check_fence, within_geofence
from asr_autopilot.mission.items import (
    POSITION_COMMANDS,
    MissionItem,
    MissionItemError,
)
from asr_autopilot.mission.protocol import MissionServer, Outgoing, Peer
from asr_autopilot.mission.reach import ReachLimit, check_reach
from asr_autopilot.mission.wire import is_global
from asr_autopilot.node.gcs import addressed_to

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

#: MISSION_CURRENT period, s of vehicle time.
CURRENT_PERIOD_S = 1.0
#: Said with the ACK of an upload some of whose points cannot be measured yet.
UNMEASURED_TEXT = "No home yet: item distances checked at MISSION"


def fence_path(mission_path: Path) -> Path:
    """Where the fence is kept beside the mission file at ``mission_path``."""
    if mission_path.name == "mission.json":
        return mission_path.with_name("fence.json")
    return mission_path.with_name(f"{mission_path.stem}.fence.json")


class FenceInForce:
    """The fence in force, and where it lies about home (placed once home is known)."""

    def __init__(self, store_path: Path | None) -> None:
        self.store = MissionStore(store_path, check_fence, "fence", FENCE_FILE_MAX_BYTES)
        self.items = self.store.load()
        """The fence's items as stored (what the protocol serves)."""
        if self.store.load_warning:
            log.warning("%s", self.store.load_warning)
        self.fence = Fence.from_items(self.items)
        self._placed: tuple[tuple[float, float], LocalFence] | None = None
        """(home's lat_deg, lon_deg), the fence about it."""

    def commit(self, items: list[MissionItem]) -> None:
        """Store a complete, checked fence; it is in force from the next step."""
        fence = Fence.from_items(items)
        self.store.save(items)
        self.fence, self._placed = fence, None
        log.info("fence: %d zones in force", len(fence.zones))

    def about(self, home: Home | None) -> LocalFence | None:
        """The fence in local NED about ``home`` (None: no zones, or no home yet)."""
        if home is None or not self.fence.zones:
            return None
        origin = (home.lat_deg, home.lon_deg)
        if self._placed is None or self._placed[0] != origin:
            self._placed = (origin, self.fence.about(*origin))
        return self._placed[1]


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


@dataclass(frozen=True)
class MissionReference:
    """What MISSION mode follows this step."""

    window: FloatArray
    now: FloatArray
    cross_track_m: float
    path: GuidancePath | None = None
    """The whole path of the leg being flown."""


class Missions:
    """The mission in force, its transfers and its flight."""

    def __init__(
        self,
        store_path: Path | None,
        settings: MissionSettings,
        system_id: int,
        component_id: int,
        dt_s: float,
    ) -> None:
        self.store = MissionStore(store_path)
        items = self.store.load()
        if self.store.load_warning:
            log.warning("%s", self.store.load_warning)
        self.commands: list[MissionCommandT] = commands_from_items(items)
        """The mission in force as the runner flies it (``server.items`` converted)."""
        self.fence = FenceInForce(None if store_path is None else fence_path(store_path))
        self.reach = Reach(settings)
        self.server = MissionServer(
            items,
            self._commit,
            fence_items=self.fence.items,
            commit_fence=self.fence.commit,
            check_mission_item=self.reach.check_item,
        )
        self.settings = settings
        self.system_id = system_id
        self.component_id = component_id
        self.dt_s = dt_s
        self.runner: MissionRunner | None = None
        self._version = self.server.version
        self._uploads = self.server.counters["uploads"]
        self._next_current_s = 0.0
        self.pending: list[Message] = []
        """Messages produced on vehicle time (events), sent with the step's telemetry."""
        self._reach_told: tuple[int, tuple[float, float] | None, ReachLimit] | None = None
        """(uploads, home, limit) when an item was last reported too far at MISSION."""

    def measure_from(
        self, home: Callable[[], Home | None], geofence_radius_m: Callable[[], float]
    ) -> None:
        """Where uploads are measured from (the node's home, None until known) and the
        geofence radius in force, which ``[mission] max_distance_m`` 0 stands for."""
        self.reach.home = home
        self.reach.geofence_radius_m = geofence_radius_m

    # ---------------------------------------------------------------- link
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
        return self._encode(out) + self._changed()

    def poll(self, now_s: float) -> list[Message]:
        """Retries and timeouts of a transfer in progress (wall clock)."""
        return self._encode(self.server.poll(now_s))

    def set_current(self, seq: int) -> bool:
        """MAV_CMD_DO_SET_MISSION_CURRENT: False if there is no such item."""
        if not self.server.set_current(seq):
            return False
        self.pending += self._changed()
        if self.runner is not None:
            self.runner = None  # MISSION restarts from the new current item next step
        return True

    def fence_clearance_m(self, nav: NavState, home: Home | None) -> float | None:
        """How far inside the fence the robot (``nav``'s position about ``home``) is, m
        (negative: outside; None: no fence in force, or no home yet to place it)."""
        placed = self.fence.about(home)
        return None if placed is None else placed.clearance_m(nav.north_m, nav.east_m)

    def within_geofence(
        self, north_m: float, east_m: float, home: Home | None, radius_m: float
    ) -> bool:
        """Whether a point about ``home`` may be flown to (a reposition's check): finite,
        short of the geofence radius (0 = off) and inside the fence. With a fence but no
        home to place it, no point is."""
        placed = self.fence.about(home)
        if placed is None and self.fence.fence.zones:
            return False
        return within_geofence(north_m, east_m, radius_m, placed)

    @property
    def items(self) -> list[MissionItem]:
        """The mission in force, as uploaded."""
        return self.server.items

    def available(self) -> bool:
        """A mission with at least one item to fly is in force, none of its items too far
        from home (measured once home is known; a STATUSTEXT names the first too far)."""
        return len(self.server.items) > self._first_item() and self._within_reach()

    def _within_reach(self) -> bool:
        """No item lies too far from the home known now (True while none is known:
        MISSION waits for home anyway). The first too far is reported once per mission,
        home and limit."""
        home = self.reach.home_lat_lon()
        if home is None:
            return True
        limit = self.reach.limit()
        far = self.reach.first_too_far(self.items)
        if far is None:
            return True
        told = (self.server.counters["uploads"], home, limit)
        if told != self._reach_told:
            self._reach_told = told
            self.pending.append(
                telemetry.statustext(Severity.WARNING, f"Mission item {far.seq} is {far.problem}")
            )
            self.pending.append(telemetry.statustext(Severity.WARNING, far.note))
        return False

    def _first_item(self) -> int:
        """The first item flown: 1 when item 0 is the uploaded home, else 0."""
        return 1 if skips_home_item(self.commands, self.settings) else 0

    # -------------------------------------------------------------- flying
    def start(self) -> None:
        """MISSION (re)starts from the current item at the next step."""
        self.runner = None

    def begin(self, first_item: int) -> bool:
        """MAV_CMD_MISSION_START (once MISSION is selected): fly from ``first_item``;
        with 0, go on from the current item, or, once the mission has ended, start it
        again from its first item. False if there is no such item."""
        if first_item > 0:
            return self.set_current(first_item)
        if self.runner is not None and self.runner.ended:
            if self.available():
                self.server.set_current(self._first_item())
                self.pending += self._changed()
            self.runner = None
        return True

    def reference(
        self,
        t_s: float,
        nav: NavState,
        home: tuple[float, float],
        cruise_speed_m_s: float,
        corner_radius_m: float,
        horizon: int,
    ) -> MissionReference | None:
        """MISSION's reference this step (None: no mission in force)."""
        if not self.commands:
            return None
        if self.runner is None:
            log.info("mission: flying from item %d of %d", self.server.current, len(self.commands))
            self.runner = MissionRunner(
                commands=list(self.commands),
                to_ned=ned_of(*home),
                settings=self.settings,
                cruise_speed_m_s=cruise_speed_m_s,
                corner_radius_m=corner_radius_m,
                dt_s=self.dt_s,
                horizon=horizon,
                current=self.server.current,
            )
        runner = self.runner
        window, events = runner.step(t_s, nav.north_m, nav.east_m, nav.yaw_rad)
        for event in events:
            log.info("mission: %s %d at %.2f s", event.kind.value, event.seq, t_s)
            if event.kind is EventKind.REACHED:
                self.pending.append(("mission_item_reached", {"seq": event.seq}))
            elif event.kind is EventKind.CURRENT:
                self.server.set_current(event.seq)
            elif event.kind is EventKind.ENDED:
                self.pending.append(telemetry.statustext(Severity.INFO, "Mission complete"))
        self.pending += self._changed()
        now, cross = runner.reference_now(t_s, nav.north_m, nav.east_m, nav.yaw_rad)
        return MissionReference(window, now, cross, runner.path)

    def target(
        self,
        t_s: float,
        nav: NavState,
        home: tuple[float, float],
        cruise_speed_m_s: float,
        corner_radius_m: float,
        horizon: int,
    ) -> Target | None:
        """MISSION's :class:`Target` this step, crabbed like TRACK's (None: no mission)."""
        ref = self.reference(t_s, nav, home, cruise_speed_m_s, corner_radius_m, horizon)
        if ref is None:
            return None
        drift = nav.drift_m_s()
        now = crabbed(ref.now[None, :], drift)[0]
        dn, de = float(now[0]) - nav.north_m, float(now[1]) - nav.east_m
        report = TargetReport(
            now=now,
            cross_track_m=ref.cross_track_m,
            distance_m=math.hypot(dn, de),
            bearing_rad=wrap_pi(math.atan2(de, dn)),
        )
        return Target(crabbed(ref.window, drift), lambda: report, ref.path)

    def telemetry(self, t_s: float) -> list[Message]:
        """Event messages of this step, and MISSION_CURRENT once a second."""
        out, self.pending = self.pending, []
        # Also when the vehicle clock went back (a reboot, or one sample stamped ahead).
        if not self._next_current_s - CURRENT_PERIOD_S <= t_s < self._next_current_s:
            self._next_current_s = t_s + CURRENT_PERIOD_S
            out.append(self._current_message())
        return out

    # ------------------------------------------------------------- helpers
    def _commit(self, items: list[MissionItem]) -> None:
        """Store a complete, checked upload, then keep its commands: the server puts it in
        force once this returns (a failed save raises and leaves the old mission and its
        commands)."""
        commands = commands_from_items(items)
        self.store.save(items)
        self.commands = commands

    def _changed(self) -> list[Message]:
        """MISSION_CURRENT when the mission or its current item changed."""
        if self.server.version == self._version:
            return []
        self._version = self.server.version
        uploads = self.server.counters["uploads"]
        if uploads != self._uploads:  # a mission uploaded (the same one too): flown anew
            self._uploads = uploads
            self.runner = None
        return [self._current_message()]

    def _current_message(self) -> Message:
        return ("mission_current", {"seq": self.server.current, "total": len(self.server.items)})

    def _encode(self, out: list[Outgoing]) -> list[Message]:
        """The protocol's answers as the node sends them (STATUSTEXT cut to one message)."""
        encoded: list[Message] = []
        for name, f in out:
            if name == "statustext":
                encoded.append(telemetry.statustext(int(f["severity"]), str(f["text"])))
            else:
                encoded.append((name, f))
        return encoded
