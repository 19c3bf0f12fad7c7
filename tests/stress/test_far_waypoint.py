"""A waypoint 10 km from home, uploaded to the real asr-autopilot flying asr-sitl on
127.0.0.1 (issue 20, item 6): refused at upload with MAV_MISSION_INVALID and a
STATUSTEXT naming the item, its distance and the limit (the 50 m geofence radius of
the shipped config), and the mission in force stays as it was, in memory and on disk."""

from __future__ import annotations

from pathlib import Path

import pytest

from asr_autopilot.gcs.mission_client import MissionRefusedError
from asr_autopilot.io.mission_store import MissionStore
from asr_autopilot.mavlink_numbers import MissionResult
from tests.harness.missions import client, global_wp, same
from tests.harness.stack import running_stack


def test_a_waypoint_10_km_from_home_is_refused_and_the_mission_in_force_stays(
    tmp_path: Path,
) -> None:
    with running_stack(tmp_path, ["--duration", "60"]) as stack:
        c = client(stack)
        # Measured from the home the vehicle reports: wait until it has one.
        home_msg = stack.gcs.wait_for("HOME_POSITION", 60.0, since=0)
        home = (home_msg.fields["latitude"] * 1e-7, home_msg.fields["longitude"] * 1e-7)
        kept = [global_wp(0, 2.0, 0.0, home), global_wp(1, 2.0, 2.0, home)]
        c.upload(kept)
        far = [*kept, global_wp(2, 0.0, 2.0, home), global_wp(3, 10e3, 0.0, home)]
        with pytest.raises(MissionRefusedError) as err:
            c.upload(far)
        assert err.value.result == MissionResult.INVALID  # the MISSION_ACK's type
        said = err.value.vehicle_text or ""
        assert "Mission item 3 refused: 10000 m from home >= 50 m" in said, said
        assert "Max from home: FS_FENCE_R (geofence radius)" in said, said
        assert same(c.download(), kept)
        assert stack.alive()
    assert same(MissionStore(tmp_path / "mission.json").load(), kept)
