"""The mission on disk (asr_autopilot.io.mission_store): exact round trip, atomic replace,
a bad file set aside."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from asr_autopilot.io.mission_store import MissionStore
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand
from asr_autopilot.mission.items import MissionItem

ITEMS = [
    MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_INT,
        command=MissionCommand.NAV_WAYPOINT,
        param1=math.nan,
        x=473977419,
        y=85455938,
        z=-1.5,
    ),
    MissionItem(seq=1, frame=MavFrame.MISSION, command=MissionCommand.DO_JUMP, param1=0, param2=3),
]


def test_a_saved_mission_loads_back_exactly(tmp_path: Path) -> None:
    store = MissionStore(tmp_path / "state" / "mission.json")
    store.save(ITEMS)
    back = MissionStore(store.path).load()
    assert [i.x for i in back] == [i.x for i in ITEMS] and isinstance(back[0].x, int)
    assert math.isnan(back[0].param1)
    assert back[1:] == ITEMS[1:] and back[0].z == -1.5


def test_a_save_that_fails_half_way_leaves_the_old_mission(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = MissionStore(tmp_path / "mission.json")
    store.save(ITEMS[:1])

    def crash(src: str, dst: str) -> None:
        raise OSError("power cut")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        store.save(ITEMS)
    monkeypatch.undo()
    assert len(MissionStore(store.path).load()) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["mission.json"]  # no temp file left


_UNKNOWN_COMMAND = (
    '{"version": 1, "items": [{"seq": 0, "frame": 0, "command": 999, "current": 0, '
    '"autocontinue": 1, "param1": 0, "param2": 0, "param3": 0, "param4": 0, "x": 1, "y": 1, '
    '"z": 0, "mission_type": 0}]}'
)


@pytest.mark.parametrize(
    "text",
    [
        "{not json",
        '{"version": 9, "items": []}',
        '{"version": 1, "items": [{"seq": 0}]}',
        _UNKNOWN_COMMAND,
    ],
)
def test_a_bad_file_is_set_aside_and_the_robot_starts_with_no_mission(
    tmp_path: Path, text: str
) -> None:
    path = tmp_path / "mission.json"
    path.write_text(text, encoding="utf-8")
    store = MissionStore(path)
    assert store.load() == []
    assert store.load_warning is not None and "mission.json" in store.load_warning
    assert (tmp_path / "mission.json.corrupt").read_text(encoding="utf-8") == text
