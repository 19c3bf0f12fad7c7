"""The node's missions: the mission in force, its store, and MISSION's events.

:class:`Missions` joins the pure parts (:mod:`asr_autopilot.mission`): it stores every
accepted mission before it is put in force, keeps its current item, and turns the
flight's events into MAVLink: MISSION_ITEM_REACHED, MISSION_CURRENT (on change and at
1 Hz of vehicle time) and a STATUSTEXT when the mission ends. The transfers on the GCS
link are :mod:`.mission_transfer`'s; the flight is MISSION mode's
(:class:`~asr_autopilot.guidance.modes.MissionMode`), which reads the mission from here
(:class:`~asr_autopilot.guidance.modes.MissionSource`) and is restarted from here
(:class:`Flight`) when the current item or the mission changes.

The store, the protocol and downloads keep the wire items exactly as uploaded; the
runner flies typed commands (:mod:`asr_autopilot.mission.commands`), converted here once
when a mission is loaded or committed.

The fence (MAV_MISSION_TYPE_FENCE) is uploaded, stored (``fence.json`` beside
``mission.json``; beside another mission file ``<stem>.fence.json``) and reloaded the
same way; :meth:`Missions.fence_clearance_m` places it about home once home is known and
tells the geofence failsafe how far inside it (or outside) the robot is.

Items too far from home are refused at upload (:class:`~.mission_transfer.Reach`); a
global item uploaded before home is known is measured when MISSION is asked for
(:meth:`Missions.available`), once home is known; MISSION cannot be selected before
that anyway. Refusing such uploads outright, as a "go here" before home is, would refuse
every mission a ground station sends on connecting, before the first fixes. The same
check at MISSION also catches a mission stored by an earlier run about another home, and
a limit lowered since the upload.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Protocol

from asr_autopilot.estimation import NavState
from asr_autopilot.estimation.navigator import Home
from asr_autopilot.guidance.mission_runner import (
    Event,
    EventKind,
    MissionSettings,
    skips_home_item,
)
from asr_autopilot.io import telemetry
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.mission_store import FENCE_FILE_MAX_BYTES, MissionStore
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import Severity
from asr_autopilot.mission.commands import MissionCommandT, commands_from_items
from asr_autopilot.mission.fence import Fence, LocalFence, check_fence, within_geofence
from asr_autopilot.mission.items import MissionItem
from asr_autopilot.mission.reach import ReachLimit
from asr_autopilot.node.mission_transfer import MissionTransfer, Reach

log = logging.getLogger(__name__)

#: MISSION_CURRENT period, s of vehicle time.
CURRENT_PERIOD_S = 1.0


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


class Flight(Protocol):
    """What the store asks of MISSION's flight (a
    :class:`~asr_autopilot.guidance.modes.MissionMode`)."""

    @property
    def ended(self) -> bool:
        """The run in progress has flown the whole mission."""

    def restart(self) -> None:
        """A new run from the current item at the next step."""


class NotFlying:
    """No flight attached yet: nothing has ended, nothing to restart."""

    ended = False

    def restart(self) -> None:
        """Nothing to restart."""


class Missions:
    """The mission in force, its transfers and its flight."""

    def __init__(
        self,
        store_path: Path | None,
        settings: MissionSettings,
        system_id: int,
        component_id: int,
    ) -> None:
        self.store = MissionStore(store_path)
        items = self.store.load()
        if self.store.load_warning:
            log.warning("%s", self.store.load_warning)
        self.commands: list[MissionCommandT] = commands_from_items(items)
        """The mission in force as the runner flies it (``server.items`` converted)."""
        self.fence = FenceInForce(None if store_path is None else fence_path(store_path))
        self.reach = Reach(settings)
        self.transfer = MissionTransfer(
            items,
            self._commit,
            self.fence.items,
            self.fence.commit,
            self.reach,
            system_id,
            component_id,
        )
        self.server = self.transfer.server
        self.settings = settings
        self.flight: Flight = NotFlying()
        """MISSION's flight, restarted when the current item or the mission changes
        (the node attaches its :class:`~asr_autopilot.guidance.modes.MissionMode`)."""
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
        """Answer a mission message from the GCS link (:class:`MissionTransfer`), then
        MISSION_CURRENT if the mission or its current item changed."""
        return self.transfer.handle(msg, now_s) + self._changed()

    def poll(self, now_s: float) -> list[Message]:
        """Retries and timeouts of a transfer in progress (wall clock)."""
        return self.transfer.poll(now_s)

    def set_current(self, seq: int) -> bool:
        """MAV_CMD_DO_SET_MISSION_CURRENT: False if there is no such item."""
        if not self.server.set_current(seq):
            return False
        self.pending += self._changed()
        self.flight.restart()  # MISSION restarts from the new current item next step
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
    def begin(self, first_item: int) -> bool:
        """MAV_CMD_MISSION_START (once MISSION is selected): fly from ``first_item``;
        with 0, go on from the current item, or, once the mission has ended, start it
        again from its first item. False if there is no such item."""
        if first_item > 0:
            return self.set_current(first_item)
        if self.flight.ended:
            if self.available():
                self.server.set_current(self._first_item())
                self.pending += self._changed()
            self.flight.restart()
        return True

    # --------------------------------- what MISSION reads (guidance.modes.MissionSource)
    @property
    def current(self) -> int:
        """The current item, where a new run starts."""
        return self.server.current

    def flying_from(self, current: int, total: int) -> None:
        """A new run starts at item ``current`` of ``total``."""
        log.info("mission: flying from item %d of %d", current, total)

    def flown(self, events: Sequence[Event], t_s: float) -> None:
        """The runner's events of the step at ``t_s`` as MAVLink: MISSION_ITEM_REACHED,
        the current item, a STATUSTEXT when the mission ends; MISSION_CURRENT on change."""
        for event in events:
            log.info("mission: %s %d at %.2f s", event.kind.value, event.seq, t_s)
            if event.kind is EventKind.REACHED:
                self.pending.append(("mission_item_reached", {"seq": event.seq}))
            elif event.kind is EventKind.CURRENT:
                self.server.set_current(event.seq)
            elif event.kind is EventKind.ENDED:
                self.pending.append(telemetry.statustext(Severity.INFO, "Mission complete"))
        self.pending += self._changed()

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
            self.flight.restart()
        return [self._current_message()]

    def _current_message(self) -> Message:
        return ("mission_current", {"seq": self.server.current, "total": len(self.server.items)})
