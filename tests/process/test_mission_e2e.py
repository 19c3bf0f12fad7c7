"""Missions against the running autopilot, real processes on 127.0.0.1: round trips
exact to the integer, refusals, a cancelled upload, a lossy link, a restart, MAVProxy's
``wp load`` / ``wp save``, and a mission flown in SITL reaching every waypoint."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from asr_autopilot.gcs.mission_client import MissionClient, MissionRefusedError
from asr_autopilot.gcs.mission_files import read_mission
from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.io.links import free_udp_port
from asr_autopilot.io.mission_store import MissionStore
from asr_autopilot.mavlink_numbers import MavFrame, MissionResult
from asr_autopilot.mission.items import MissionItem, item_fields
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.sensor_profile import load_profile
from sitl.truth import read_truth
from tests.harness.missions import (
    ardupilot_style,
    client,
    global_wp,
    mavproxy,
    px4_style,
    same,
)
from tests.harness.rrd import columns as rrd_columns
from tests.harness.rrd import rerun_cli, undocumented_or_missing
from tests.harness.stack import running_stack
from tests.harness.udp_proxy import Faults

FloatArray = npt.NDArray[np.float64]
README = Path(__file__).resolve().parents[2] / "README.md"
GPS_PROFILE = load_profile("gps")


def test_uploads_with_and_without_a_home_item_download_exact_to_the_integer(tmp_path: Path) -> None:
    with running_stack(tmp_path, ["--duration", "60"]) as stack:
        c = client(stack)
        for items in (ardupilot_style(), px4_style()):
            c.upload(items)
            assert same(c.download(), items)
        assert same(MissionStore(tmp_path / "mission.json").load(), px4_style())
        c.clear()
        assert c.download() == []


def test_a_bad_item_or_a_cancelled_upload_leaves_the_old_mission(tmp_path: Path) -> None:
    with running_stack(tmp_path, ["--duration", "60"]) as stack:
        c = client(stack)
        c.upload(px4_style())
        bad = [global_wp(0, 1.0, 0.0), MissionItem(seq=1, frame=MavFrame.MISSION, command=31337)]
        with pytest.raises(MissionRefusedError) as err:
            c.upload(bad)
        assert err.value.result == MissionResult.UNSUPPORTED
        assert err.value.vehicle_text is not None and "31337" in err.value.vehicle_text
        # A transfer the ground station cancels half way: MISSION_COUNT, one item, then
        # MISSION_ACK(OPERATION_CANCELLED).
        gcs = stack.gcs
        link = gcs.link
        start = len(gcs.heard.of("MISSION_REQUEST_INT"))
        link.send("mission_count", target_system=1, target_component=1, count=3, mission_type=0)
        gcs.wait_for("MISSION_REQUEST_INT", 5.0, lambda m: m.fields["seq"] == 0, since=start)
        item = global_wp(0, 5.0, 5.0)
        link.send("mission_item_int", target_system=1, target_component=1, **item_fields(item))
        gcs.wait_for("MISSION_REQUEST_INT", 5.0, lambda m: m.fields["seq"] == 1, since=start)
        link.send(
            "mission_ack",
            target_system=1,
            target_component=1,
            type=MissionResult.OPERATION_CANCELLED,
            mission_type=0,
        )
        gcs.until(lambda: any("cancelled" in t for t in gcs.heard.texts()), 5.0, what="cancel text")
        assert same(c.download(), px4_style())


def test_an_upload_through_a_link_losing_30_percent_both_ways_completes(tmp_path: Path) -> None:
    items = [global_wp(i, float(i % 4), float(i // 4), param2=0.3) for i in range(12)]
    with running_stack(tmp_path, ["--duration", "120"], gcs_faults=Faults(drop=0.3)) as stack:
        proxy = stack.proxy
        assert proxy is not None
        stack.gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
        # A ground station on a bad link retries more and sooner than the defaults: each
        # exchange then fails 20 times in a row with probability 0.51^21, about 1e-6.
        c = MissionClient(stack.gcs.link, system_id=255, target_system=1, timeout_s=0.5, retries=20)
        c.upload(items)
        assert proxy.counters[True].dropped > 3 and proxy.counters[False].dropped > 3
        proxy.faults = proxy.back_faults = Faults()  # read it back over a clean link
        assert same(c.download(), items)


def test_the_mission_survives_a_restart(tmp_path: Path) -> None:
    with running_stack(tmp_path, ["--duration", "60"]) as stack:
        client(stack).upload(ardupilot_style())
    with running_stack(tmp_path, ["--duration", "60"]) as stack:
        assert same(client(stack).download(), ardupilot_style())


def test_mavproxy_loads_and_saves_a_waypoint_file_against_the_autopilot(tmp_path: Path) -> None:
    mp_port = free_udp_port()
    plan = tmp_path / "square.waypoints"
    plan.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t39.960000\t116.300000\t488.000000\t1\n"
        "1\t0\t3\t16\t0.000000\t0.300000\t0.000000\t0.000000\t39.960018\t116.300006\t-1.000000\t1\n"
        "2\t0\t3\t16\t2.000000\t0.300000\t0.000000\t0.000000\t39.960038\t116.300026\t-1.000000\t1\n"
        "3\t0\t2\t178\t1.000000\t0.250000\t-1.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1\n",
        encoding="utf-8",
    )
    saved = tmp_path / "saved.waypoints"
    with (
        running_stack(tmp_path, ["--duration", "120"], ["--gcs", f"udpout:127.0.0.1:{mp_port}"]),
        mavproxy(tmp_path, mp_port) as console,
    ):
        console.say(f"wp load {plan}", "Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        console.say(f"wp save {saved}", f"Saved 4 waypoints to {saved}")
    loaded = read_mission(plan).items
    assert same(MissionStore(tmp_path / "mission.json").load(), loaded)
    assert same(read_mission(saved).items, loaded)


def test_a_mission_flown_in_sitl_reaches_every_waypoint_within_its_radius(tmp_path: Path) -> None:
    radius_m = 0.3
    rrd = tmp_path / "mission.rrd"
    with running_stack(tmp_path, ["--duration", "150"], ["--rrd", str(rrd)]) as stack:
        gcs = stack.gcs
        c = client(stack)
        home_msg = gcs.wait_for("HOME_POSITION", 60.0, since=0)
        home = (home_msg.fields["latitude"] * 1e-7, home_msg.fields["longitude"] * 1e-7)
        legs = [(1.5, 0.0), (1.5, 1.5), (0.0, 1.5)]
        items = [global_wp(i, n, e, home, param2=radius_m) for i, (n, e) in enumerate(legs)]
        items.append(global_wp(3, 0.0, 0.0, home, param1=2.0, param2=radius_m))
        c.upload(items)
        # Both are refused until the EKF has converged and home is known.
        gcs.until(lambda: gcs.set_mode("mission", 5.0) == 0, 60.0, what="MISSION accepted")
        gcs.until(lambda: gcs.arm(5.0) == 0, 60.0, what="arming accepted")
        gcs.until(lambda: "Mission complete" in gcs.heard.texts(), 120.0, what="the mission's end")
        reached = [int(m.fields["seq"]) for m in gcs.heard.of("MISSION_ITEM_REACHED")]
        flown = [m for m in gcs.heard.of("MISSION_CURRENT") if int(m.fields["total"]) == 4]
        stack.autopilot.terminate()
        stack.autopilot.wait(10)
        err = stack.stderr()
        assert reached == [0, 1, 2, 3], (reached, err)
        assert sorted({int(m.fields["seq"]) for m in flown}) == [0, 1, 2, 3], (
            [m.fields for m in flown],
            err,
        )
    # the recording has the mission's events and waypoints
    data = rrd_columns(rrd)
    texts = [t for row in data["/events"]["TextLog:text"] for t in row]
    assert [t for t in texts if "reached" in t] == [f"mission item {i} reached" for i in range(4)]
    assert "Mission complete" in texts
    assert len(data["/plan/waypoints"]["Points2D:positions"][-1]) == 4
    assert len(data["/map/waypoints"]["GeoPoints:positions"][-1]) == 4
    # every entity the README documents, with its archetype and its unit in its name
    assert undocumented_or_missing(rrd, README) == []
    verify = rerun_cli(["rrd", "verify", str(rrd)], tmp_path)
    assert verify.returncode == 0, verify.stderr  # SIGTERM after the mission's end
    truth = read_truth(stack.truth)
    track = np.column_stack([truth["north_m"], truth["east_m"]])
    for n, e in [*legs, (0.0, 0.0)]:
        closest = float(np.min(np.hypot(track[:, 0] - n, track[:, 1] - e)))
        assert closest < radius_m, (n, e, closest)


def _cross_track_m(track: FloatArray, corners: list[tuple[float, float]]) -> FloatArray:
    """Each point's distance to the nearest leg of the closed polyline ``corners``."""
    a = np.array(corners, dtype=float)
    b = np.roll(a, -1, axis=0)
    d = b - a
    rel = track[:, None, :] - a[None, :, :]
    s = np.clip((rel * d).sum(axis=2) / (d * d).sum(axis=1), 0.0, 1.0)
    nearest = a[None, :, :] + s[:, :, None] * d[None, :, :]
    dist: FloatArray = np.linalg.norm(track[:, None, :] - nearest, axis=2).min(axis=1)
    return dist


def test_a_mission_on_surface_gps_arms_and_flies_every_leg(tmp_path: Path) -> None:
    # Issue 16: with a 1.5 m GPS the EKF never came below the 0.1 m convergence limit, so
    # a surface robot could never arm. Now convergence follows the fix's own accuracy.
    radius_m, side_m = 1.5, 6.0
    # the shipped autopilot file on the gps profile (a key it did not name would take
    # the code's default, not the shipped value)
    shipped = (config_dir() / "autopilot.toml").read_text(encoding="utf-8")
    assert 'sensors = "pool"' in shipped
    config = tmp_path / "autopilot.toml"
    config.write_text(shipped.replace('sensors = "pool"', 'sensors = "gps"'), encoding="utf-8")
    # and on ArduSub SITL's 3S pack, which the first version's 13.6 V refused at once
    sitl = ["--profile", "gps", "--battery-cells", "3", "--duration", "300"]
    with running_stack(tmp_path, sitl, ["--config", str(config)]) as stack:
        gcs = stack.gcs
        c = client(stack)
        home_msg = gcs.wait_for("HOME_POSITION", 60.0, since=0)
        home = (home_msg.fields["latitude"] * 1e-7, home_msg.fields["longitude"] * 1e-7)
        square = [(side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)]
        items = [
            replace(global_wp(i, n, e, home, param2=radius_m), z=0.0)  # at the surface
            for i, (n, e) in enumerate(square)
        ]
        c.upload(items)
        gcs.until(lambda: gcs.set_mode("mission", 5.0) == 0, 60.0, what="MISSION accepted")
        gcs.until(lambda: gcs.arm(5.0) == 0, 60.0, what="arming accepted")
        armed_at = len(gcs.heard.texts())  # the start-up failsafes have all cleared
        gcs.until(lambda: "Mission complete" in gcs.heard.texts(), 240.0, what="the mission's end")
        reached = [int(m.fields["seq"]) for m in gcs.heard.of("MISSION_ITEM_REACHED")]
        failsafes = [t for t in gcs.heard.texts()[armed_at:] if t.startswith("Failsafe")]
        stack.autopilot.terminate()
        stack.autopilot.wait(10)
        texts = gcs.heard.texts()
    assert reached == [0, 1, 2, 3]
    assert failsafes == []
    assert [t[:11] for t in texts if t.startswith("Battery")] == ["Battery 3S "], texts
    # The truth is about the SITL's home; the waypoints about the one the autopilot set
    # from its first fixes: put them where they are on the earth, in the truth's frame.
    sim_home = (GPS_PROFILE.home_lat_deg, GPS_PROFILE.home_lon_deg)
    home_error_m = float(np.hypot(*geodetic_to_ned(*home, *sim_home)))
    corners = [
        geodetic_to_ned(item.x * 1e-7, item.y * 1e-7, *sim_home) for item in [*items[-1:], *items]
    ]
    truth = read_truth(stack.truth)
    track = np.column_stack([truth["north_m"], truth["east_m"]])
    # on the legs: moving, and not inside a corner's acceptance radius (where the leg
    # ends and the next begins, the robot cuts the corner by design)
    corner_m = np.min([np.hypot(track[:, 0] - n, track[:, 1] - e) for n, e in corners], axis=0)
    on_legs = (truth["surge_m_s"] > 0.05) & (corner_m > radius_m)
    xte = _cross_track_m(track[on_legs], corners[:-1])
    rms, worst = float(np.sqrt(np.mean(xte**2))), float(xte.max())
    print(
        f"gps mission: cross-track on the legs RMS {rms:.3f} m, max {worst:.3f} m (truth), "
        f"home {home_error_m:.2f} m from the truth's"
    )
    # A 1.5 m fix at 5 Hz: what is flown is the filter's estimate, not the fixes; the
    # legs are flown within half a fix's sigma, and never outside a waypoint's radius.
    assert rms < 0.5 * GPS_PROFILE.fix_sigma_m, rms
    assert worst < radius_m, worst
