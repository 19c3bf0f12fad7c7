"""asr-sitl as a process over real UDP on 127.0.0.1, driven like the autopilot drives it.

Every test waits on simulated time (the lockstep handshake) or on a message with a
wall-clock deadline; none sleeps.
"""

from __future__ import annotations

import math
import os
import re
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from asr_autopilot.settings.config import config_dir
from asr_autopilot.sim.stack import SitlOptions, udpin
from asr_autopilot.vehicle.thrusters import effectiveness_matrix
from sitl.client import Received, SitlClient, override_fields
from sitl.settings import load_profile, load_sitl
from sitl.truth import read_truth
from tests.harness.sitl import NEUTRAL, jet_thrusts, running_sitl, running_sitl_lockstep

CONFIG = load_sitl(config_dir() / "sitl.toml")
PWM = CONFIG.vehicle.pwm
JETS = CONFIG.vehicle.thrusters


def test_terminal_surge_speed_matches_the_closed_form(tmp_path: Path) -> None:
    # given all four jets at 1700 us for 40 s of simulated time
    truth = tmp_path / "truth.csv"
    with running_sitl_lockstep(truth) as sitl:
        sitl.client.lockstep(40.0, lambda _t: [1700] * 4)
        assert sitl.stop() == 0
    data = read_truth(truth)
    # then the surge speed settles where d11 u + X_u u|u| = F, with the plant's factors
    force_n = float(effectiveness_matrix(JETS)[0] @ jet_thrusts([1700] * 4, CONFIG))
    plant_model = CONFIG.plant.plant_model(CONFIG.vehicle.model)
    want = plant_model.terminal_surge_speed_m_s(force_n)
    got = float(data["surge_m_s"][-1])
    assert got == pytest.approx(want, rel=5e-3), f"want {want:.4f} m/s, got {got:.4f} m/s"
    # the SITL runs one frame past the last echo, then waits for the next one
    assert 40.0 <= data["t_s"][-1] <= 40.0 + CONFIG.lockstep.frame_s + 1e-9


def test_pure_yaw_command_turns_in_place(tmp_path: Path) -> None:
    # given port jets forward and starboard jets in reverse, the reverse pulse chosen
    # so that, with the plant's weaker reverse thrust, the surge forces cancel
    fwd = 1700
    f_fwd = float(jet_thrusts([fwd] * 4, CONFIG)[0])
    rev = min(
        range(PWM.min_us, PWM.neutral_us),
        key=lambda p: abs(f_fwd + float(jet_thrusts([p] * 4, CONFIG)[0])),
    )
    pulses = [fwd if j.y_m < 0 else rev for j in JETS]
    wrench = effectiveness_matrix(JETS) @ jet_thrusts(pulses, CONFIG)
    truth = tmp_path / "truth.csv"
    with running_sitl_lockstep(truth) as sitl:
        sitl.client.lockstep(10.0, lambda _t: pulses)
    data = read_truth(truth)
    # then it turns at the closed-form yaw rate and its centre stays put: what is left
    # of the surge force after the 1 us pulse steps (|F_u| < 3 mN) moves it < 2 cm
    assert abs(float(wrench[0])) < 3e-3, wrench
    drift = math.hypot(
        data["north_m"][-1] - data["north_m"][0], data["east_m"][-1] - data["east_m"][0]
    )
    assert drift < 0.02, f"drifted {drift:.3f} m"
    yaw = CONFIG.plant.plant_model(CONFIG.vehicle.model)
    want = yaw.terminal_yaw_rate_rad_s(float(wrench[1]))
    assert data["yaw_rate_rad_s"][-1] == pytest.approx(want, rel=1e-2)
    assert abs(data["heading_rad"][-1] - data["heading_rad"][0]) > 1.0


def test_override_timeout_brings_every_thruster_to_neutral() -> None:
    # given overrides until t = 2 s, then the peer keeps answering but stops overriding
    with running_sitl_lockstep(None) as sitl:
        kept = sitl.client.lockstep(2.0, lambda _t: [1700] * 4)
        later = sitl.client.lockstep(4.0, lambda _t: [1700] * 4, send_override=lambda t: t < 2.0)
    timeout_s = CONFIG.override.timeout_s
    frame_s = CONFIG.lockstep.frame_s  # the last override acts from the last frame end < 2 s
    servo = later.of("SERVO_OUTPUT_RAW")
    assert kept.of("SERVO_OUTPUT_RAW")[-1].fields["servo1_raw"] == 1700
    # then from 2 s + the timeout every thruster channel reads neutral, and not before
    for msg in servo:
        t = msg.fields["time_usec"] / 1e6
        pulses = [msg.fields[f"servo{j.channel}_raw"] for j in JETS]
        # SERVO_OUTPUT_RAW at t reports the step that ended at t
        if t > 2.0 + timeout_s + 1.0 / CONFIG.physics.rate_hz:
            assert pulses == [NEUTRAL] * 4, (t, pulses)
        elif t < 2.0 - frame_s + timeout_s:
            assert pulses == [1700] * 4, (t, pulses)
    texts = [m.fields["text"] for m in later.of("STATUSTEXT")]
    assert any("override timeout" in t for t in texts), texts


def up_to(data: dict[str, np.ndarray], t_end_s: float) -> dict[str, np.ndarray]:
    """Truth rows up to the last handshake answered (the SITL may be a frame ahead)."""
    keep = data["t_s"] <= t_end_s + 1e-9
    return {k: v[keep] for k, v in data.items()}


def imu_stream(received: Received) -> list[tuple[int, ...]]:
    return [
        tuple(int(m.fields[k]) for k in ("time_boot_ms", "xacc", "zgyro", "xmag"))
        for m in received.of("SCALED_IMU")
    ]


def test_lockstep_runs_with_the_same_seed_are_identical(tmp_path: Path) -> None:
    def pulses(t: float) -> list[int]:
        return [1650, 1650, 1550, 1550] if t < 5.0 else [1500, 1700, 1300, 1600]

    runs = []
    for name, seed in (("a", "7"), ("b", "7"), ("c", "8")):
        truth = tmp_path / f"{name}.csv"
        with running_sitl_lockstep(truth, "--seed", seed) as sitl:
            got = sitl.client.lockstep(8.0, pulses)
            assert sitl.stop() == 0
        runs.append((up_to(read_truth(truth), 8.0), imu_stream(got)))
    (truth_a, imu_a), (truth_b, imu_b), (truth_c, imu_c) = runs
    assert len(truth_a["t_s"]) == len(truth_b["t_s"]) == 1600
    for key in truth_a:
        np.testing.assert_array_equal(truth_a[key], truth_b[key], err_msg=key)
    assert imu_a == imu_b
    # another seed: other noise, same physics (the overrides do not depend on the noise)
    assert imu_a != imu_c
    np.testing.assert_array_equal(truth_a["north_m"], truth_c["north_m"])


def test_position_fix_noise_matches_the_pool_profile() -> None:
    profile = load_profile("pool")
    with running_sitl_lockstep(None) as sitl:
        got = sitl.client.lockstep(
            30.0, lambda _t: [NEUTRAL] * 4, keep_types=frozenset({"GPS_RAW_INT", "SCALED_IMU"})
        )
    fixes = got.of("GPS_RAW_INT")
    assert len(fixes) == pytest.approx(30.0 * profile.gps_raw_int_hz, abs=2)
    lat = np.array([m.fields["lat"] for m in fixes]) * 1e-7
    lon = np.array([m.fields["lon"] for m in fixes]) * 1e-7
    north = np.radians(lat - lat.mean()) * 6378137.0
    east = np.radians(lon - lon.mean()) * 6378137.0 * math.cos(math.radians(lat.mean()))
    n = len(north)
    # 99.9 % chi-square bounds of the sample standard deviation for n - 1 dof
    lo, hi = _chi2_bounds(n - 1)
    for axis in (north, east):
        s = float(np.std(axis, ddof=1))
        sigma = profile.fix_sigma_m
        # degE7 quantisation adds (1.1 cm)^2 / 12 of variance
        want = math.sqrt(sigma**2 + (0.0111**2) / 12.0)
        assert want * lo < s < want * hi, f"want {want:.4f} m, got {s:.4f} m"
    assert {m.fields["fix_type"] for m in fixes} == {3}
    h_acc = {m.fields["h_acc"] for m in fixes}
    assert h_acc == {round(profile.fix_sigma_m * 1000)}
    gyro_z = np.array([m.fields["zgyro"] for m in got.of("SCALED_IMU")]) / 1000.0
    lo, hi = _chi2_bounds(len(gyro_z) - 1)
    want = math.sqrt(profile.gyro_noise_rad_s**2 + (1e-3) ** 2 / 12.0)
    assert want * lo < float(np.std(gyro_z, ddof=1)) < want * hi


def _chi2_bounds(dof: int) -> tuple[float, float]:
    """Bounds on s / sigma holding with 99.9 % probability (Wilson-Hilferty)."""
    z = 3.29

    def q(sign: float) -> float:
        a = 2.0 / (9.0 * dof)
        return dof * (1.0 - a + sign * z * math.sqrt(a)) ** 3

    return math.sqrt(q(-1.0) / dof), math.sqrt(q(1.0) / dof)


def hostile_traffic(port: int) -> None:
    """Garbage datagrams straight at the SITL's socket."""
    rng = np.random.default_rng(3)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _ in range(20):
            s.sendto(
                bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8)),
                ("127.0.0.1", port),
            )
        # a MAVLink 2 frame with a bad checksum
        s.sendto(
            bytes([0xFD, 9, 0, 0, 1, 255, 190, 0, 0, 0]) + bytes(9) + b"\x00\x00",
            ("127.0.0.1", port),
        )


def test_garbage_and_hostile_values_change_nothing(tmp_path: Path) -> None:
    def pulses(t: float) -> list[int]:
        return [1650, 1650, 1600, 1600] if t < 3.0 else [1550, 1550, 1450, 1450]

    clean, dirty = tmp_path / "clean.csv", tmp_path / "dirty.csv"
    with running_sitl_lockstep(clean) as sitl:
        sitl.client.lockstep(6.0, pulses)
        assert sitl.stop() == 0

    with running_sitl_lockstep(dirty) as sitl:
        client = sitl.client

        def hostile(_t: float) -> None:
            # after the real override and before the echo, so each of these would act
            # if it were accepted: garbage bytes from a stranger, a wrong target, pulses
            # that are no pulses, channels 9-18 "ignore" values, a hostile command
            hostile_traffic(sitl.port)
            # and from the peer itself: random bytes and a frame with a bad checksum
            client.link.send_raw(bytes(range(7, 250, 3)))
            client.link.send_raw(bytes([0xFD, 9, 0, 0, 1, 255, 190, 0, 0, 0]) + bytes(11))
            client.link.send(
                "rc_channels_override", **override_fields(42, [1900, 1900, 1100, 1100])
            )
            client.link.send("rc_channels_override", **override_fields(1, [5000, 2, 799, 2201]))
            nine_to_18 = [65535] * 8 + [0, 65535] * 5
            client.link.send("rc_channels_override", **override_fields(1, nine_to_18))
            client.link.send(
                "command_long",
                target_system=1,
                target_component=1,
                command=511,
                confirmation=0,
                param1=float("nan"),
                param2=float("inf"),
                param3=0.0,
                param4=0.0,
                param5=0.0,
                param6=0.0,
                param7=0.0,
            )
            client.link.send("param_request_list", target_system=1, target_component=1)

        got = client.lockstep(6.0, pulses, before_echo=hostile)
        assert sitl.proc.poll() is None, "the SITL died"
        assert sitl.stop() == 0
    a, b = up_to(read_truth(clean), 6.0), up_to(read_truth(dirty), 6.0)
    assert len(a["t_s"]) == 1200
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    for msg in got.of("SERVO_OUTPUT_RAW"):
        for j in JETS:
            assert PWM.min_us <= msg.fields[f"servo{j.channel}_raw"] <= PWM.max_us
    reports = [m.fields["text"] for m in got.of("STATUSTEXT") if "drop" in m.fields["text"]]
    assert reports, "the drops must be reported"
    counts = dict(re.findall(r"(\w+)=(\d+)", reports[-1]))
    for word in ("bad", "src", "tgt", "pwm", "cmd"):
        assert int(counts.get(word, 0)) > 0, f"want {word} drops counted in {reports[-1]!r}"
    acks = got.of("COMMAND_ACK")
    assert acks and all(m.fields["result"] != 0 for m in acks)


def test_a_released_channel_acts_even_when_sent_after_the_pulse() -> None:
    # The guard for the test above: a hostile message sent where it was sent does act
    # when it is valid (here: a release of channel 1 after its pulse).
    with running_sitl_lockstep(None) as sitl:
        client = sitl.client

        def release(_t: float) -> None:
            client.link.send("rc_channels_override", **override_fields(1, [0]))

        got = client.lockstep(1.0, lambda _t: [1700] * 4, before_echo=release)
    servo = got.of("SERVO_OUTPUT_RAW")[-1].fields
    assert [servo[f"servo{j.channel}_raw"] for j in JETS] == [NEUTRAL, 1700, 1700, 1700]


def test_a_dead_peer_leaves_the_jets_neutral_within_wait_plus_timeout() -> None:
    # given a peer that overrides 1700 us in lockstep, then stops answering at all
    with running_sitl_lockstep(None) as sitl:
        client = sitl.client
        client.lockstep(2.0, lambda _t: [1700] * 4)
        stopped = time.monotonic()
        got = Received()
        deadline = stopped + CONFIG.lockstep.wait_s + CONFIG.override.timeout_s + 3.0
        neutral_at = None
        while time.monotonic() < deadline and neutral_at is None:
            client.collect(0.05, got)
            servo = got.of("SERVO_OUTPUT_RAW")
            if servo and all(servo[-1].fields[f"servo{j.channel}_raw"] == NEUTRAL for j in JETS):
                neutral_at = time.monotonic() - stopped
    # then the SITL free-runs after wait_s and the override timeout releases the jets
    assert neutral_at is not None, "the jets never went neutral"
    assert neutral_at < CONFIG.lockstep.wait_s + CONFIG.override.timeout_s + 1.0, neutral_at
    texts = [m.fields["text"] for m in got.of("STATUSTEXT")]
    assert any("free-running" in t for t in texts), texts
    assert not any("peer back" in t for t in texts), texts  # no stale-echo relock


def test_a_second_peer_is_ignored() -> None:
    # given a lockstep peer, and a second client on another port sending overrides
    with running_sitl_lockstep(None) as sitl:
        other = SitlClient(f"udpout:127.0.0.1:{sitl.port}")
        try:

            def intruder(_t: float) -> None:
                other.override([1100] * 4)
                other.link.send("timesync", tc1=1, ts1=0)

            got = sitl.client.lockstep(2.0, lambda _t: [1700] * 4, before_echo=intruder)
            leaked = other.collect(0.2)
        finally:
            other.close()
    # then only the first peer's pulses act, and the stranger hears nothing
    for msg in got.of("SERVO_OUTPUT_RAW"):
        assert [msg.fields[f"servo{j.channel}_raw"] for j in JETS] == [1700] * 4
    assert not leaked.by_type, leaked.by_type.keys()


def test_out_of_range_pulses_are_clamped_and_release_means_neutral() -> None:
    with running_sitl_lockstep(None) as sitl:
        got = sitl.client.lockstep(
            1.0, lambda t: [1000, 2100, 0, 1500] if t < 0.5 else [65535, 65535, 1700, 1500]
        )
    last_before = [m for m in got.of("SERVO_OUTPUT_RAW") if m.fields["time_usec"] <= 500_000]
    after = got.of("SERVO_OUTPUT_RAW")[-1]
    first = last_before[-1].fields
    # 1000 -> 1100 and 2100 -> 1900 (clamped), 0 releases channel 3 (neutral)
    assert [first["servo1_raw"], first["servo2_raw"], first["servo3_raw"]] == [1100, 1900, 1500]
    # UINT16_MAX leaves channels 1 and 2 as they were
    assert [after.fields["servo1_raw"], after.fields["servo2_raw"]] == [1100, 1900]
    assert after.fields["servo3_raw"] == 1700


def test_sigterm_leaves_a_complete_npz_truth(tmp_path: Path) -> None:
    truth = tmp_path / "truth.npz"
    with running_sitl_lockstep(truth) as sitl:
        sitl.client.lockstep(3.0, lambda _t: [1600] * 4)
        assert sitl.stop() == 0
    data = read_truth(truth)
    assert data["t_s"][-1] >= 3.0 - 1e-9
    rate = CONFIG.physics.rate_hz
    np.testing.assert_allclose(np.diff(data["t_s"]), 1.0 / rate, rtol=1e-9)
    assert data["surge_m_s"][-1] > 0.0


def test_bad_config_and_busy_port_are_one_line_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    vehicle = config_dir() / "vehicle.toml"
    bad.write_text(f'vehicle = "{vehicle}"\n[physics]\nrate_hz = 5\n')
    proc = subprocess.run(
        SitlOptions(lockstep=False, config=bad).command("udpin:127.0.0.1:0"),
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert str(bad) in proc.stderr and "physics.rate_hz" in proc.stderr
    assert "Traceback" not in proc.stderr
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        proc = subprocess.run(
            SitlOptions(lockstep=False).command(udpin(port)),
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
            env={**os.environ},
        )
    assert proc.returncode == 2
    assert "cannot open" in proc.stderr and "Traceback" not in proc.stderr


def test_real_time_mode_keeps_to_the_speedup_and_applies_overrides() -> None:
    # given a SITL at 4x real time and a client overriding for one wall second
    with running_sitl("--speedup", "4") as sitl:
        client = sitl.client
        first = client.connect()
        t0_wall = time.monotonic()
        got = Received()
        while time.monotonic() - t0_wall < 1.0:
            client.override([1700] * 4)
            client.collect(0.05, got)
        wall_s = time.monotonic() - t0_wall
    stamps = [m.fields["time_boot_ms"] / 1000.0 for m in got.of("ATTITUDE")]
    assert first.by_type and stamps, "no ATTITUDE in real-time mode"
    sim_s = stamps[-1] - stamps[0]
    # then simulated time runs at most 4x the wall clock (plus a frame) and does run
    # (the lower bound only shows that time runs: the machine may be loaded)
    assert 0.25 * wall_s < sim_s <= 4.0 * wall_s + 0.1, (sim_s, wall_s)
    # the overrides act (a stalled client on a loaded machine may let the 1 s timeout,
    # 0.25 s of wall time here, release them for a moment, so not every sample must show it)
    pulses = [[m.fields[f"servo{j.channel}_raw"] for j in JETS] for m in got.of("SERVO_OUTPUT_RAW")]
    assert [1700] * 4 in pulses, pulses
