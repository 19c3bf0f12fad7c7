"""The vehicle side of the MAVLink mission protocol, as a pure state machine.

:class:`MissionServer` is fed what ground stations send (message name, fields, sender,
and a monotonic time in s) and returns what to send back, every answer addressed to
the requester's system and component. :meth:`MissionServer.poll` drives the timeouts.
It never touches a socket or a clock.

What it does, per https://mavlink.io/en/services/mission.html:

* Upload: MISSION_COUNT -> MISSION_REQUEST_INT(0) -> MISSION_ITEM_INT(0) -> ... ->
  MISSION_ACK. A request not answered within ``timeout_s`` is sent again, up to
  ``retries`` times; then the upload is cancelled (MISSION_ACK OPERATION_CANCELLED). An
  item out of order is requested again (a duplicated or reordered packet never lands in
  the wrong place); a bad item is refused with its MAV_MISSION_RESULT and a STATUSTEXT;
  a MISSION_ACK from the uploader before the end cancels. The new mission replaces the
  old only when every item is in and checked and ``commit`` has stored it: a failed,
  timed-out or cancelled upload leaves the previous mission in force.
* Download: MISSION_REQUEST_LIST -> MISSION_COUNT, then any MISSION_REQUEST_INT (or the
  deprecated MISSION_REQUEST) is answered with MISSION_ITEM_INT from the mission in force,
  pipelined or repeated, with or without the client's final MISSION_ACK.
* MISSION_CLEAR_ALL, MISSION_SET_CURRENT (answered with MISSION_CURRENT), and
  :meth:`set_current` for MAV_CMD_DO_SET_MISSION_CURRENT.
* Two plan types, kept apart (each checked, committed and downloaded on its own): the
  flight plan (MAV_MISSION_TYPE_MISSION) and the geofence (MAV_MISSION_TYPE_FENCE,
  checked by :mod:`asr_autopilot.mission.fence`). Every message of a transfer carries
  its type; MISSION_CLEAR_ALL with MAV_MISSION_TYPE_ALL clears both. Rally points are
  answered MAV_MISSION_UNSUPPORTED.
* One transfer at a time, of either type: while one client uploads or downloads,
  another client's MISSION_COUNT, MISSION_REQUEST_LIST or MISSION_CLEAR_ALL is refused
  (MAV_MISSION_DENIED).

Uploads of the deprecated MISSION_ITEM (float x, y) are taken as well, converted to
the integers MISSION_ITEM_INT carries, since some ground stations still send them.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from asr_autopilot.errors import AsrError
from asr_autopilot.mavlink_numbers import MissionResult, MissionType, Severity
from asr_autopilot.mission.fence import check_fence, check_fence_item
from asr_autopilot.mission.items import (
    INT32_MAX,
    MAX_ITEMS,
    MissionItem,
    MissionItemError,
    check_item,
    check_mission,
    item_fields,
    item_from_fields,
)
from asr_autopilot.mission.wire import UnknownFrameError, xy_from_int, xy_to_int

Outgoing = tuple[str, dict[str, Any]]
"""(message name in lower case, fields): what the node encodes and sends."""


@dataclass(frozen=True)
class Peer:
    """Who sent a message: the address of every answer."""

    system: int
    component: int


class Phase(enum.Enum):
    IDLE = "idle"
    UPLOAD = "upload"
    DOWNLOAD = "download"


class MissionCommitError(AsrError, RuntimeError):
    """``commit`` could not store the new mission (the old one stays)."""


Commit = Callable[[list[MissionItem]], None]
"""Stores a complete, checked plan before it is put in force (raises to refuse it)."""


@dataclass
class _Plan:
    """One plan type the server keeps: its items in force and how new ones are checked."""

    noun: str
    """What a STATUSTEXT calls it: "Mission", "Fence"."""
    items: list[MissionItem]
    check_item: Callable[[MissionItem], None]
    check_all: Callable[[list[MissionItem]], None]
    commit: Commit
    version: int = 0
    """Bumped whenever its items in force change (an upload of the same ones too)."""


def _keep_in_memory(items: list[MissionItem]) -> None:
    del items


def _both(further: Callable[[MissionItem], None]) -> Callable[[MissionItem], None]:
    """:func:`check_item`, then ``further`` (which may assume a well-formed item)."""

    def check(item: MissionItem) -> None:
        check_item(item)
        further(item)

    return check


class MissionServer:
    """The mission and the fence in force, and the transfer in progress.

    ``commit(items)`` is called with a complete, checked mission before it replaces the
    one in force (the node stores it on disk there); if it raises, the upload fails with
    MAV_MISSION_ERROR and nothing changes. ``commit_fence`` does the same for the fence
    (None: kept in memory only). ``check_mission_item`` checks each mission item further
    as it arrives, after :func:`check_item` (the node's: its distance from home, which
    only the node knows); it raises :class:`MissionItemError` to refuse the upload.
    """

    def __init__(
        self,
        items: list[MissionItem],
        commit: Commit,
        timeout_s: float = 1.5,
        retries: int = 5,
        *,
        fence_items: list[MissionItem] | None = None,
        commit_fence: Commit | None = None,
        check_mission_item: Callable[[MissionItem], None] | None = None,
    ) -> None:
        mission_check = check_item if check_mission_item is None else _both(check_mission_item)
        self._plans: dict[int, _Plan] = {
            MissionType.MISSION: _Plan(
                "Mission", list(items), mission_check, check_mission, commit
            ),
            MissionType.FENCE: _Plan(
                "Fence",
                list(fence_items or []),
                check_fence_item,
                check_fence,
                commit_fence or _keep_in_memory,
            ),
        }
        self.current = 0
        """Seq of the current item (MISSION_CURRENT)."""
        self.version = 0
        """Bumped whenever the mission in force or the current item changes."""
        self.timeout_s = timeout_s
        self.retries = retries
        self._phase = Phase.IDLE
        self._kind: int = MissionType.MISSION
        """The plan type of the transfer in progress."""
        self._peer: Peer | None = None
        self._count = 0
        self._received: list[MissionItem] = []
        self._last_s = 0.0
        self._retries_left = 0
        self._done: tuple[Peer, int, int] | None = None
        """(uploader, plan type, count) of the last upload put in force: a repeat of its
        last item gets the ACK again."""
        self.counters = {
            "uploads": 0,
            "fence_uploads": 0,
            "downloads": 0,
            "refused_items": 0,
            "timeouts": 0,
        }

    @property
    def items(self) -> list[MissionItem]:
        """The mission in force."""
        return self._plans[MissionType.MISSION].items

    @property
    def fence_items(self) -> list[MissionItem]:
        """The fence in force (its items as uploaded)."""
        return self._plans[MissionType.FENCE].items

    @property
    def fence_version(self) -> int:
        """Bumped whenever the fence in force changes."""
        return self._plans[MissionType.FENCE].version

    # ------------------------------------------------------------------ input
    def handle(self, name: str, fields: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        """The answer to one message from ``peer`` (``name`` as pymavlink types it)."""
        handler = _HANDLERS.get(name)
        if handler is None:
            return []
        self._expire(now_s)
        return handler(self, fields, peer, now_s)

    def poll(self, now_s: float) -> list[Outgoing]:
        """Retries and timeouts of the upload in progress (call it every loop)."""
        if self._phase is not Phase.UPLOAD or now_s - self._last_s < self.timeout_s:
            self._expire(now_s)
            return []
        assert self._peer is not None
        if self._retries_left > 0:
            self._retries_left -= 1
            self._last_s = now_s
            return [self._request(len(self._received))]
        peer, kind = self._peer, self._kind
        self._end()
        self.counters["timeouts"] += 1
        noun = self._plans[kind].noun
        return [
            _ack(peer, MissionResult.OPERATION_CANCELLED, kind),
            _text(Severity.WARNING, f"{noun} upload timed out; previous {noun.lower()} kept"),
        ]

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current item (MAV_CMD_DO_SET_MISSION_CURRENT); False if out of range."""
        if not 0 <= seq < len(self.items):
            return False
        if seq != self.current:
            self.current = seq
            self.version += 1
        return True

    @property
    def busy(self) -> bool:
        return self._phase is not Phase.IDLE

    # --------------------------------------------------------------- upload
    def _on_count(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        kind = int(f.get("mission_type", MissionType.MISSION))
        if kind not in self._plans:
            return [_ack(peer, MissionResult.UNSUPPORTED, kind), _unsupported_text(kind)]
        if self._phase is not Phase.IDLE and self._peer != peer:
            return self._busy(peer, kind)
        count = int(f.get("count", 0))
        noun = self._plans[kind].noun
        if count > MAX_ITEMS:
            return [
                _ack(peer, MissionResult.NO_SPACE, kind),
                _text(Severity.WARNING, f"{noun} refused: {count} items, at most {MAX_ITEMS}"),
            ]
        if count == 0:
            self._end()
            return self._replace(kind, [], peer)
        self._phase = Phase.UPLOAD
        self._kind = kind
        self._peer = peer
        self._count = count
        self._received = []
        self._last_s = now_s
        self._retries_left = self.retries
        return [self._request(0)]

    def _on_item(self, f: dict[str, Any], peer: Peer, now_s: float, as_int: bool) -> list[Outgoing]:
        kind = int(f.get("mission_type", MissionType.MISSION))
        ours = self._phase is Phase.UPLOAD and peer == self._peer and kind == self._kind
        if not ours:
            if self._phase is Phase.IDLE and self._done == (peer, kind, int(f.get("seq", -1)) + 1):
                # The last item again: our ACK was lost, the uploader is retrying it.
                return [_ack(peer, MissionResult.ACCEPTED, kind)]
            return []  # a late or stray item: no transfer of this peer to put it in
        seq = int(f.get("seq", -1))
        expected = len(self._received)
        if seq != expected:
            # A duplicate of one already taken (its request was answered twice) is
            # dropped; one ahead of the one asked for is asked for again.
            self._last_s = now_s if seq > expected else self._last_s
            return [self._request(expected)] if seq > expected else []
        item = _item(f, as_int)
        plan = self._plans[kind]
        try:
            plan.check_item(item)
            self._received.append(item)
            if len(self._received) == self._count:
                plan.check_all(self._received)
        except MissionItemError as err:
            return self._refuse(err)
        self._last_s = now_s
        self._retries_left = self.retries
        if len(self._received) < self._count:
            return [self._request(len(self._received))]
        items = self._received
        self._end()
        return self._replace(kind, items, peer)

    def _on_item_int(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        return self._on_item(f, peer, now_s, as_int=True)

    def _on_item_float(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        return self._on_item(f, peer, now_s, as_int=False)

    def _refuse(self, err: MissionItemError) -> list[Outgoing]:
        assert self._peer is not None
        peer, kind = self._peer, self._kind
        self._end()
        self.counters["refused_items"] += 1
        # The reason first: a client reading the ACK then finds it already there.
        noun = self._plans[kind].noun
        note = [_text(Severity.WARNING, err.note)] if err.note else []
        return [
            _text(Severity.WARNING, f"{noun} item {err.seq} refused: {err.problem}"),
            *note,
            _ack(peer, err.result, kind),
        ]

    def _replace(self, kind: int, items: list[MissionItem], peer: Peer) -> list[Outgoing]:
        plan = self._plans[kind]
        try:
            plan.commit(items)
        except (OSError, MissionCommitError) as err:
            noun = plan.noun
            return [
                _ack(peer, MissionResult.ERROR, kind),
                _text(Severity.ERROR, f"{noun} not stored ({err}); previous {noun.lower()} kept"),
            ]
        plan.items = list(items)
        plan.version += 1
        if kind == MissionType.MISSION:
            self.current = 0
            self.version += 1
            self.counters["uploads"] += 1
        else:
            self.counters["fence_uploads"] += 1
        self._done = (peer, kind, len(items))
        return [_ack(peer, MissionResult.ACCEPTED, kind)]

    def _request(self, seq: int) -> Outgoing:
        assert self._peer is not None
        return (
            "mission_request_int",
            {**_to(self._peer), "seq": seq, "mission_type": int(self._kind)},
        )

    def _busy(self, peer: Peer, kind: int) -> list[Outgoing]:
        return [
            _ack(peer, MissionResult.DENIED, kind),
            _text(Severity.WARNING, "Mission busy: transfer in progress"),
        ]

    # ------------------------------------------------------------- download
    def _on_request_list(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        kind = int(f.get("mission_type", MissionType.MISSION))
        if kind not in self._plans:
            return [_ack(peer, MissionResult.UNSUPPORTED, kind), _unsupported_text(kind)]
        if self._phase is not Phase.IDLE and self._peer != peer:
            return self._busy(peer, kind)
        if self._phase is Phase.UPLOAD:
            self._end()  # the uploader itself gave up and now reads: the old plan stays
        items = self._plans[kind].items
        if items:
            self._phase = Phase.DOWNLOAD
            self._kind = kind
            self._peer = peer
            self._last_s = now_s
        self.counters["downloads"] += 1
        return [("mission_count", {**_to(peer), "count": len(items), "mission_type": kind})]

    def _on_request_int(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        return self._on_request(f, peer, now_s, as_int=True)

    def _on_request_float(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        return self._on_request(f, peer, now_s, as_int=False)

    def _on_request(
        self, f: dict[str, Any], peer: Peer, now_s: float, as_int: bool
    ) -> list[Outgoing]:
        """An item of the plan in force: MISSION_ITEM_INT, or MISSION_ITEM to a client
        that asked with the deprecated MISSION_REQUEST."""
        kind = int(f.get("mission_type", MissionType.MISSION))
        plan = self._plans.get(kind)
        if plan is None:
            return []
        seq = int(f.get("seq", -1))
        if not 0 <= seq < len(plan.items):
            return [
                _ack(peer, MissionResult.INVALID_SEQUENCE, kind),
                _text(Severity.WARNING, f"{plan.noun} has no item {seq}"),
            ]
        downloading = self._phase is Phase.DOWNLOAD and self._kind == kind
        if downloading and self._peer == peer:
            self._last_s = now_s
            if seq == len(plan.items) - 1:
                self._end()  # the last one: done, whether or not a final ACK follows
        return [_item_message(plan.items[seq], peer, as_int)]

    def _on_ack(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        kind = int(f.get("mission_type", MissionType.MISSION))
        if self._peer != peer or kind != self._kind:
            return []
        if self._phase is Phase.DOWNLOAD:
            self._end()
            return []
        if self._phase is Phase.UPLOAD and int(f.get("type", 0)) != MissionResult.ACCEPTED:
            self._end()
            noun = self._plans[kind].noun
            return [_text(Severity.INFO, f"{noun} upload cancelled; previous {noun.lower()} kept")]
        return []

    # ---------------------------------------------------------------- others
    def _on_clear(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        kind = int(f.get("mission_type", MissionType.MISSION))
        if kind != MissionType.ALL and kind not in self._plans:
            return [_ack(peer, MissionResult.UNSUPPORTED, kind), _unsupported_text(kind)]
        if self._phase is not Phase.IDLE and self._peer != peer:
            return self._busy(peer, kind)
        self._end()
        if kind != MissionType.ALL:
            return self._replace(kind, [], peer)
        # Both, the fence first: a fence that cannot be cleared leaves the mission too.
        for each in (MissionType.FENCE, MissionType.MISSION):
            out = self._replace(each, [], peer)
            if out[0][1]["type"] != MissionResult.ACCEPTED:
                out[0][1]["mission_type"] = int(MissionType.ALL)
                return out
        return [_ack(peer, MissionResult.ACCEPTED, MissionType.ALL)]

    def _on_set_current(self, f: dict[str, Any], peer: Peer, now_s: float) -> list[Outgoing]:
        seq = int(f.get("seq", -1))
        if not self.set_current(seq):
            return [_text(Severity.WARNING, f"Mission has no item {seq}"), self.current_message()]
        return [self.current_message()]

    def current_message(self) -> Outgoing:
        """MISSION_CURRENT: the current item and the item count."""
        return ("mission_current", {"seq": self.current, "total": len(self.items)})

    # --------------------------------------------------------------- helpers
    def _expire(self, now_s: float) -> None:
        """A download the client abandoned ends after the time a transfer may take."""
        if self._phase is Phase.DOWNLOAD and now_s - self._last_s > self.timeout_s * (
            self.retries + 1
        ):
            self._end()

    def _end(self) -> None:
        if self._phase is not Phase.IDLE:
            self._done = None  # a new transfer began since: repeats are stale
        self._phase = Phase.IDLE
        self._peer = None
        self._received = []
        self._count = 0


def _to(peer: Peer) -> dict[str, int]:
    return {"target_system": peer.system, "target_component": peer.component}


def _ack(peer: Peer, result: MissionResult, mission_type: int) -> Outgoing:
    return ("mission_ack", {**_to(peer), "type": int(result), "mission_type": int(mission_type)})


def _text(severity: Severity, text: str) -> Outgoing:
    return ("statustext", {"severity": int(severity), "text": text})


def _unsupported_text(kind: int) -> Outgoing:
    name = "rally" if kind == MissionType.RALLY else f"type {kind}"
    return _text(Severity.WARNING, f"Mission: {name} plans are not supported")


def _item(f: dict[str, Any], as_int: bool) -> MissionItem:
    """A MissionItem from MISSION_ITEM_INT fields, or MISSION_ITEM's floats converted."""
    if as_int:
        return item_from_fields(f)
    frame = int(f.get("frame", 0))
    x, y = _scaled(float(f.get("x", 0.0)), frame), _scaled(float(f.get("y", 0.0)), frame)
    return item_from_fields({**f, "x": x, "y": y})


def _scaled(value: float, frame: int) -> int:
    """MISSION_ITEM's x or y as MISSION_ITEM_INT's (:func:`~asr_autopilot.mission.wire.
    xy_to_int`). A frame MAVLink does not define keeps the number as it is: the item's
    checks refuse the frame (MAV_MISSION_UNSUPPORTED_FRAME, after its command)."""
    if not math.isfinite(value):
        # Beyond MISSION_ITEM_INT's int32, so check_item refuses it (INVALID_PARAM5_X /
        # PARAM6_Y) in every frame; 2**31 - 1 passed as a LOCAL_NED point 214 km away.
        return INT32_MAX + 1
    try:
        return xy_to_int(value, frame)
    except UnknownFrameError:
        return round(value)


def _item_message(item: MissionItem, peer: Peer, as_int: bool) -> Outgoing:
    fields = {**_to(peer), **item_fields(item)}
    if as_int:
        return ("mission_item_int", fields)
    x, y = xy_from_int(item.x, item.frame), xy_from_int(item.y, item.frame)
    return ("mission_item", {**fields, "x": x, "y": y})


_Handler = Callable[[MissionServer, dict[str, Any], Peer, float], list[Outgoing]]
_HANDLERS: dict[str, _Handler] = {
    "MISSION_COUNT": MissionServer._on_count,
    "MISSION_ITEM_INT": MissionServer._on_item_int,
    "MISSION_ITEM": MissionServer._on_item_float,
    "MISSION_REQUEST_LIST": MissionServer._on_request_list,
    "MISSION_REQUEST_INT": MissionServer._on_request_int,
    "MISSION_REQUEST": MissionServer._on_request_float,
    "MISSION_ACK": MissionServer._on_ack,
    "MISSION_CLEAR_ALL": MissionServer._on_clear,
    "MISSION_SET_CURRENT": MissionServer._on_set_current,
}
