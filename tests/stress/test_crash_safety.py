"""Nothing lost to kill -9: the mission store, the parameter store and the Rerun
recording, with the autopilot killed at random (seeded) moments.

Two levels. A writer process saving missions through the real MissionStore in a loop
is killed many times at random instants, most of them inside a write: the file must
always load and hold the last save that returned, or the one in progress, never a mix,
and the temp files a killed save leaves are cleared at the next load. Then the whole
stack: asr-autopilot with ``--rrd`` is killed while a stream of parameter sets and
mission uploads goes on (mid-upload, right after a PARAM_SET, while flying a mission);
after each kill the files must load cleanly with every acknowledged value and nothing
never sent, the recording must read back up to its last flush, and the restarted
autopilot must report exactly the stored parameters and mission over MAVLink.

The seed is ``ASR_CRASH_SEED`` (default below); every failure message names it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import select
import shutil
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from rerun.chunk import RrdReader

from asr_autopilot.gcs.mission_client import MissionClient
from asr_autopilot.io.atomic import remove_stale_temps, write_text_atomic
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.mission_store import MissionStore
from asr_autopilot.io.recording import SCALAR_BATCH
from asr_autopilot.io.rrd_file import keep_unfinished, open_marker, recover_rrd, rrd_tail
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand, MissionResult
from asr_autopilot.mission.items import MissionItem, item_fields
from asr_autopilot.settings.params import as_float32
from tests.harness.stack import Stack, running_stack

SEED = int(os.environ.get("ASR_CRASH_SEED", "20261213"))
ROOT = Path(__file__).resolve().parents[2]
STEP_S = 0.05
FLUSH_EVERY_S = SCALAR_BATCH * STEP_S
"""The recording's flush cadence in vehicle time (a kill loses at most this)."""
WRITER_KILLS = 50
STACK_KILLS = 9
PHASES = ("upload", "param", "flight")

# Parameters the stream of sets draws from: each harmless to a mission in flight.
PARAM_VALUES: dict[str, list[float]] = {
    "FS_GCS_TMO": [float(v) for v in range(6, 40)],
    "FS_FENCE_R": [float(v) for v in range(60, 400, 10)],
    "FS_DEPTH_MAX": [float(v) for v in range(11, 60)],
    "FS_SOLV_MAX": [float(v) for v in range(11, 90)],
    "FS_CLR_TIME": [0.25 * v for v in range(2, 40)],
    "TRK_CORNER_R": [0.125 * v for v in range(1, 9)],
}


def _ctx(what: str) -> str:
    return f"[ASR_CRASH_SEED={SEED}] {what}"


def _strays(folder: Path, name: str) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(f".{name}."))


def _corrupt(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".corrupt"))


# ------------------------------------------------------------------ atomic write

WRITER = """
import sys
from pathlib import Path
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand
from asr_autopilot.mission.items import MissionItem
from asr_autopilot.io.mission_store import MissionStore

store = MissionStore(Path(sys.argv[1]))
first = int(sys.argv[2])
print("ready", flush=True)
for i in range(first, first + 100000):
    # Mission i: i % 300 + 1 waypoints, each carrying i: a mix of two saves shows.
    n = i % 300 + 1
    store.save([
        MissionItem(seq=s, frame=MavFrame.LOCAL_NED, command=MissionCommand.NAV_WAYPOINT, x=i, y=s)
        for s in range(n)
    ])
    print(i, flush=True)
"""


def _mission_number(items: list[MissionItem]) -> int:
    """The i of a mission the writer saved (and a check that it is one of them)."""
    i = items[0].x
    assert len(items) == i % 300 + 1, _ctx(f"mission {i} has {len(items)} items")
    assert all(item.x == i and item.y == s for s, item in enumerate(items)), _ctx(
        f"mission {i} mixes items of different saves"
    )
    return i


def test_a_save_killed_at_any_moment_leaves_the_old_file_or_the_new_one(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    path = tmp_path / "mission.json"
    last = 0  # the mission on disk
    mid_write = 0
    for kill in range(WRITER_KILLS):
        proc = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(path), str(last + 1)],
            stdout=subprocess.PIPE,
            cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        assert proc.stdout is not None
        out = proc.stdout.fileno()
        seen = b""
        while b"ready\n" not in seen:
            seen += os.read(out, 65536)
        # The kill point: a random instant, whatever the writer is doing (listening to
        # its output meanwhile, so the pipe never fills and holds it up).
        deadline = time.monotonic() + rng.uniform(0.005, 0.08)
        while (left := deadline - time.monotonic()) > 0:
            if select.select([out], [], [], left)[0]:
                seen += os.read(out, 65536)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        seen += proc.stdout.read()
        proc.stdout.close()
        saved = [int(word) for word in seen.split() if word.isdigit()]
        acked = saved[-1] if saved else last  # the last save that returned
        strays = _strays(tmp_path, path.name)
        assert len(strays) <= 1, _ctx(f"kill {kill}: temp files {strays}")
        mid_write += len(strays)
        store = MissionStore(path)
        items = store.load()
        assert store.load_warning is None, _ctx(f"kill {kill}: {store.load_warning}")
        assert _corrupt(tmp_path) == []
        on_disk = _mission_number(items) if items else 0
        # The last save that returned, or the one the kill interrupted (done or not).
        assert on_disk in (acked, acked + 1), _ctx(
            f"kill {kill}: on disk mission {on_disk}, last saved {acked}"
        )
        assert _strays(tmp_path, path.name) == [], _ctx("load leaves the temp files")
        last = on_disk
    print(f"{mid_write} of {WRITER_KILLS} kills caught a save in the act")
    # The kills must have caught saves in the act, or this proved nothing.
    assert mid_write >= 1, _ctx(f"only {mid_write} of {WRITER_KILLS} kills hit a save")


def test_stale_temps_of_other_files_are_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    write_text_atomic(path, "{}\n")
    ours = tmp_path / ".params.json.abc123_x.tmp"
    other = tmp_path / ".params.json.bak.abc123_x.tmp"  # a temp of params.json.bak
    for p in (ours, other):
        p.write_text("partial", encoding="utf-8")
    assert remove_stale_temps(path) == [ours.name]
    assert other.exists() and path.read_text(encoding="utf-8") == "{}\n"


# ----------------------------------------------------------------- the recording

RRD_WRITER = """
import sys, time
import rerun as rr
stream = rr.RecordingStream("crash")
stream.set_sinks(rr.FileSink(sys.argv[1], write_footer=False))
for i in range(10**6):
    stream.set_time("t", duration=0.05 * i)
    stream.log("x", rr.Scalars(float(i)))
    stream.log("p", rr.LineStrips2D([[[0.0, float(i)], [1.0, 2.0], [3.0, float(i)]]]))
    if i % 20 == 19:
        stream.flush()
        print(i, flush=True)
"""


def _rows(path: Path, entity: str) -> list[int]:
    """vehicle_time (ns) or t of every row of ``entity``, read with Rerun's reader."""
    out: list[int] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no footer/manifest": written so on purpose
        for chunk in RrdReader(path).stream().to_chunks():
            if chunk.entity_path != entity:
                continue
            batch = chunk.to_record_batch()
            for name in ("vehicle_time", "t"):
                if name in batch.schema.names:
                    out.extend(batch.column(name).cast("int64").to_pylist())
    return sorted(out)


def test_a_recording_cut_anywhere_reads_back_to_its_last_whole_message(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    rrd = tmp_path / "w.rrd"
    proc = subprocess.Popen(
        [sys.executable, "-c", RRD_WRITER, str(rrd)], stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    flushed = -1
    while flushed < 400:
        flushed = int(proc.stdout.readline())
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    proc.stdout.close()
    full = _rows(rrd, "/x")
    # Everything flushed before the kill is there, in order.
    assert len(full) >= flushed + 1 and full == sorted(set(full))
    data = rrd.read_bytes()
    whole = 0
    for cut_at in sorted(rng.sample(range(200, len(data)), 25)):
        cut = tmp_path / f"cut-{cut_at}.rrd"
        cut.write_bytes(data[:cut_at])
        tail = rrd_tail(cut)
        assert tail is not None and not tail.finished
        if tail.whole_bytes < cut_at:
            whole += 1  # the cut fell inside a message
        assert recover_rrd(cut) == cut_at - tail.whole_bytes
        # Our behaviour, whatever a Rerun version makes of a partial message (0.46 skips
        # it, older ones refused the file): the file now ends on a whole message ...
        assert cut.stat().st_size == tail.whole_bytes
        after = rrd_tail(cut)
        assert after is not None and after.whole_bytes == tail.whole_bytes
        rows = _rows(cut, "/x")  # ... and reads back everything before the cut
        assert rows == full[: len(rows)], _ctx(f"cut at {cut_at}: rows not a prefix")
    assert whole >= 10, "the cuts should mostly fall inside a message"


def test_a_recording_left_open_is_kept_not_overwritten(tmp_path: Path) -> None:
    rrd = tmp_path / "run.rrd"
    header = b"RRF2" + bytes(8)  # the stream header
    message = (2).to_bytes(8, "little") + (3).to_bytes(8, "little") + b"abc"  # ArrowMsg
    partial = (2).to_bytes(8, "little") + (100).to_bytes(8, "little") + b"cut"
    assert keep_unfinished(rrd) is None  # nothing there
    rrd.write_bytes(header + message + partial)
    assert keep_unfinished(rrd) is None  # no open marker: closed cleanly, overwritten
    open_marker(rrd).write_text("1\n", encoding="utf-8")
    first = keep_unfinished(rrd)
    assert first == tmp_path / "run.crashed-1.rrd" and not rrd.exists()
    assert first.read_bytes() == header + message  # the partial message cut off
    assert not open_marker(rrd).exists()
    rrd.write_bytes(header)
    open_marker(rrd).write_text("1\n", encoding="utf-8")
    assert keep_unfinished(rrd) is None  # only a header: nothing worth keeping
    rrd.write_bytes(header + message)
    open_marker(rrd).write_text("1\n", encoding="utf-8")
    assert keep_unfinished(rrd) == tmp_path / "run.crashed-2.rrd"


# ---------------------------------------------------------------- the whole stack


def _key(item: MissionItem) -> tuple[object, ...]:
    """An item as the wire carries it: integers exact, params as float32, NaN as NaN."""
    out: list[object] = []
    for value in dataclasses.astuple(item):
        if isinstance(value, float):
            out.append("nan" if math.isnan(value) else float(np.float32(value)))
        else:
            out.append(int(value))
    return tuple(out)


def _keys(items: list[MissionItem]) -> list[tuple[object, ...]]:
    return [_key(i) for i in items]


def _random_mission(rng: random.Random) -> list[MissionItem]:
    """2-12 LOCAL_NED waypoints within 3 m of home, random holds and radii."""
    return [
        MissionItem(
            seq=s,
            frame=MavFrame.LOCAL_NED,
            command=MissionCommand.NAV_WAYPOINT,
            x=rng.randint(-30000, 30000),
            y=rng.randint(-30000, 30000),
            z=0.0,
            param1=rng.choice([0.0, 0.0, 0.5, 1.0]),
            param2=rng.choice([0.25, 0.5, 0.75]),
        )
        for s in range(rng.randint(2, 12))
    ]


def _is_request(seq: int) -> Callable[[Incoming], bool]:
    return lambda msg: int(msg.fields["seq"]) == seq


class Crashes:
    """The stack, what was committed, and the kills; the checks after each kill."""

    def __init__(self, stack: Stack, tmp_path: Path, rng: random.Random) -> None:
        self.stack = stack
        self.gcs = stack.gcs
        self.tmp = tmp_path
        self.rng = rng
        self.rrd = tmp_path / "run.rrd"
        self.mission_file = tmp_path / "mission.json"
        self.defaults: dict[str, float] = {}
        self.params: dict[str, float] = {}
        """Values acknowledged (or found on disk after a kill): must survive."""
        self.maybe_params: dict[str, float] = {}
        """Sent, not acknowledged when the kill came: old or new after it."""
        self.mission: list[MissionItem] = []
        self.maybe_mission: list[MissionItem] | None = None
        self.kills: list[str] = []
        self.kept_rrds: list[Path] = []
        self.lost_s: list[float] = []
        self.started = 0
        """Index of the first ATTITUDE the running autopilot can have sent."""
        """Vehicle time reported but not in the recording, per kill."""

    # -- traffic
    def heartbeat(self) -> None:
        self.gcs.wait_for("HEARTBEAT", 60.0, lambda m: m.src_system == 1)

    def client(self) -> MissionClient:
        return MissionClient(self.gcs.link, system_id=255, target_system=1)

    def set_param(self, name: str | None = None) -> tuple[str, float]:
        """An acknowledged PARAM_SET of a new value."""
        name, value = self._new_value(name)
        got = self.gcs.param_set(name, value)
        assert got == as_float32(value), _ctx(f"{name}={value}: answered {got}")
        self.params[name] = value
        return name, value

    def _new_value(self, name: str | None) -> tuple[str, float]:
        name = name or self.rng.choice(sorted(PARAM_VALUES))
        now = self.params.get(name, self.defaults[name])
        value = self.rng.choice([v for v in PARAM_VALUES[name] if v != now])
        return name, value

    def upload(self) -> None:
        items = _random_mission(self.rng)
        self.client().upload(items)
        self.mission = items

    def listen_until(self, wall_s: float) -> None:
        """Listen (the kill point: a random instant, not a wait for anything)."""
        if time.monotonic() < wall_s:
            self.gcs.until(lambda: time.monotonic() >= wall_s, 5.0, what="the kill point")

    # -- the kill and the checks
    def kill(self, phase: str) -> None:
        ap = self.stack.autopilot
        os.kill(ap.pid, signal.SIGKILL)
        ap.wait(timeout=10)
        for msg in self.gcs.link.receive():  # what it sent before dying
            self.gcs.heard.add(msg)
        if ap.stderr is not None:
            ap.stderr.close()
        self.kills.append(phase)

    def ran(self, vehicle_s: float) -> Callable[[], bool]:
        """Whether this autopilot has reported ``vehicle_s`` of vehicle time since it started."""

        def check() -> bool:
            return self.reported_s(self.started) - self.first_s(self.started) >= vehicle_s

        return check

    def first_s(self, since: int) -> float:
        times = [
            float(m.fields["time_boot_ms"]) / 1e3
            for m in self.gcs.heard.of("ATTITUDE")[since:]
            if m.src_system == 1
        ]
        return min(times, default=math.nan)

    def reported_s(self, since: int) -> float:
        times = [
            float(m.fields["time_boot_ms"]) / 1e3
            for m in self.gcs.heard.of("ATTITUDE")[since:]
            if m.src_system == 1
        ]
        return max(times, default=math.nan)

    def check_files(self, what: str) -> None:
        """Both stores load cleanly with the committed values (or the pending ones)."""
        assert _corrupt(self.tmp) == [], _ctx(f"{what}: {_corrupt(self.tmp)}")
        for name in ("params.json", "mission.json"):
            strays = _strays(self.tmp, name)
            assert len(strays) <= 1, _ctx(f"{what}: temp files {strays}")
        on_disk: dict[str, float] = {}
        if self.stack.params.exists():
            doc = json.loads(self.stack.params.read_text(encoding="utf-8"))  # whole JSON
            assert doc["version"] == 1 and isinstance(doc["params"], dict), _ctx(what)
            on_disk = {k: float(v) for k, v in doc["params"].items()}
        for name in sorted(set(self.defaults)):
            got = on_disk.get(name, self.defaults[name])
            want = [self.params.get(name, self.defaults[name])]
            if name in self.maybe_params:
                want.append(self.maybe_params[name])
            assert any(as_float32(got) == as_float32(w) for w in want), _ctx(
                f"{what}: {name} on disk {got}, want one of {want}"
            )
            if name in self.maybe_params:
                new = as_float32(got) == as_float32(self.maybe_params[name])
                print(f"  unacknowledged {name}: {'new' if new else 'old'} value on disk")
            self.params[name] = got
        self.maybe_params.clear()
        store = MissionStore(self.mission_file)
        items = store.load()
        assert store.load_warning is None, _ctx(f"{what}: {store.load_warning}")
        allowed = [_keys(self.mission)]
        if self.maybe_mission is not None:
            allowed.append(_keys(self.maybe_mission))
        assert _keys(items) in allowed, _ctx(
            f"{what}: mission on disk has {len(items)} items, neither old nor new"
        )
        if self.maybe_mission is not None and _keys(self.maybe_mission) != _keys(self.mission):
            new = _keys(items) == _keys(self.maybe_mission)
            print(f"  unacknowledged mission: {'new' if new else 'old'} one on disk")
        self.mission = items
        self.maybe_mission = None

    def check_recording(self, what: str, reported_s: float, flying: bool) -> Path:
        """The killed run's recording reads back up to its last flush."""
        copy = self.tmp / f"kill-{len(self.kills)}.rrd"
        shutil.copyfile(self.rrd, copy)
        recover_rrd(copy)  # a partial last message, if the kill cut one
        pwm_t = _rows(copy, "/actuators/pwm_us")  # Rerun's reader, without raising
        last_s = pwm_t[-1] * 1e-9 if pwm_t else 0.0
        # The last flush was at most one batch before the last step; after it Rerun's
        # writer thread needs a moment of wall time, up to ~1.5 s of vehicle time in
        # lockstep on a loaded machine (2.55 s lost in all was the worst seen).
        assert last_s >= reported_s - FLUSH_EVERY_S - 1.5, _ctx(
            f"{what}: recording ends at {last_s:.2f} s, vehicle reported {reported_s:.2f} s"
        )
        self.lost_s.append(reported_s - last_s)
        if flying:
            assert _rows(copy, "/errors/cross_track_m"), _ctx(f"{what}: no cross-track rows")
        return copy

    def restart(self, what: str, copy: Path) -> None:
        """The autopilot again on the same files; it must report exactly what is stored."""
        start = len(self.gcs.heard.of("HEARTBEAT"))
        self.started = len(self.gcs.heard.of("ATTITUDE"))
        self.stack.restart_autopilot(log=self.tmp / f"autopilot-{len(self.kills)}.log")
        self.gcs.wait_for("HEARTBEAT", 60.0, lambda m: m.src_system == 1, since=start)
        # The killed run's recording was kept, not overwritten by the new one.
        kept = self.tmp / f"run.crashed-{len(self.kept_rrds) + 1}.rrd"
        self.gcs.until(kept.exists, 10.0, what=f"{kept.name}")
        assert kept.read_bytes() == copy.read_bytes(), _ctx(f"{what}: {kept.name} differs")
        self.kept_rrds.append(kept)
        # The stale temp files went with the stores' load.
        for name in ("params.json", "mission.json"):
            assert _strays(self.tmp, name) == [], _ctx(f"{what}: temp files left")
        table = self.gcs.param_list()
        for name, default in self.defaults.items():
            want = as_float32(self.params.get(name, default))
            assert table[name][0] == want, _ctx(f"{what}: {name} = {table[name][0]}, want {want}")
        got = self.client().download()
        assert _keys(got) == _keys(self.mission), _ctx(f"{what}: downloaded mission differs")

    # -- the phases
    def kill_mid_upload(self) -> str:
        items = _random_mission(self.rng)
        # Kill before item `at` was sent; half the time after the last one, inside or
        # after the store's write (the vehicle saves, then acknowledges).
        at = len(items) if self.rng.random() < 0.5 else self.rng.randint(0, len(items) - 1)
        self.maybe_mission = items if at == len(items) else None
        link, gcs = self.gcs.link, self.gcs
        start = len(gcs.heard.of("MISSION_REQUEST_INT"))
        acks = len(gcs.heard.of("MISSION_ACK"))
        link.send("mission_count", target_system=1, target_component=1, count=len(items))
        for item in items[:at]:
            gcs.wait_for("MISSION_REQUEST_INT", 10.0, _is_request(item.seq), since=start)
            link.send("mission_item_int", target_system=1, target_component=1, **item_fields(item))
        if at == len(items):
            self.listen_until(time.monotonic() + self.rng.choice([0.0, 0.001, 0.003]))
        self.kill("upload")
        accepted = any(
            int(m.fields["type"]) == MissionResult.ACCEPTED
            for m in gcs.heard.of("MISSION_ACK")[acks:]
        )
        if accepted:  # acknowledged: it must be the one on disk
            self.mission, self.maybe_mission = items, None
        return f"kill {len(self.kills)}: upload, {at} of {len(items)} items sent, ack {accepted}"

    def kill_after_param_set(self) -> str:
        name, value = self._new_value(None)
        start = len(self.gcs.heard.of("PARAM_VALUE"))
        self.gcs.link.send(
            "param_set",
            target_system=1,
            target_component=1,
            param_id=name.encode("ascii"),
            param_value=value,
            param_type=9,
        )
        self.maybe_params[name] = value
        self.listen_until(time.monotonic() + self.rng.choice([0.0, 0.0005, 0.001, 0.003]))
        self.kill("param")
        echoed = any(
            str(m.fields["param_id"]) == name
            and float(m.fields["param_value"]) == as_float32(value)
            for m in self.gcs.heard.of("PARAM_VALUE")[start:]
        )
        if echoed:  # acknowledged: it must be on disk
            self.params[name] = value
            del self.maybe_params[name]
        return f"kill {len(self.kills)}: PARAM_SET {name}={value}, echoed {echoed}"

    def fly_then_kill(self) -> str:
        if len(self.mission) < 2:
            self.upload()
        gcs = self.gcs

        def accepted(ask: Callable[[], int]) -> Callable[[], bool]:
            def check() -> bool:
                return ask() == 0

            return check

        gcs.until(accepted(lambda: gcs.set_mode("mission", 5.0)), 60.0, what="MISSION")
        gcs.until(accepted(lambda: gcs.arm(5.0)), 60.0, what="arming")
        armed_s = self.reported_s(0)
        fly_s = self.rng.uniform(4.0, 12.0)
        self.set_param()  # a set in flight, acknowledged
        gcs.until(lambda: self.reported_s(-5) >= armed_s + fly_s, 60.0, what="flight")
        self.listen_until(time.monotonic() + self.rng.uniform(0.0, 0.05))
        self.kill("flight")
        return f"kill {len(self.kills)}: flying, {fly_s:.1f} s after arming"


@contextmanager
def _crash_stack(tmp_path: Path) -> Iterator[Crashes]:
    rrd = tmp_path / "run.rrd"
    with running_stack(tmp_path, ["--duration", "900"], autopilot_args=["--rrd", str(rrd)]) as st:
        yield Crashes(st, tmp_path, random.Random(SEED))  # the stack closes the logs


def test_kill_9_at_random_moments_loses_nothing_acknowledged(tmp_path: Path) -> None:
    print(f"ASR_CRASH_SEED={SEED}")
    with _crash_stack(tmp_path) as c:
        c.heartbeat()
        table = c.gcs.param_list()
        c.defaults = {name: table[name][0] for name in PARAM_VALUES}
        phases = [PHASES[i % len(PHASES)] for i in range(STACK_KILLS)]
        c.rng.shuffle(phases)
        done = []
        for phase in phases:
            # The stream of traffic before the kill: acknowledged sets and uploads.
            for _ in range(c.rng.randint(1, 3)):
                c.set_param()
            if c.rng.random() < 0.6:
                c.upload()
            # Some flushes into this run's recording, so its tail can be checked.
            c.gcs.until(c.ran(3 * FLUSH_EVERY_S), 60.0, what="vehicle time")
            if phase == "upload":
                what = c.kill_mid_upload()
            elif phase == "param":
                what = c.kill_after_param_set()
            else:
                what = c.fly_then_kill()
            print(what)
            done.append(what)
            c.check_files(what)
            copy = c.check_recording(what, c.reported_s(c.started), flying=phase == "flight")
            c.restart(what, copy)
        assert sorted(set(c.kills)) == sorted(PHASES), _ctx(f"phases {c.kills}")
        assert len(c.kept_rrds) == STACK_KILLS
        # A clean stop closes the recording: no open marker, so the next start overwrites it.
        c.gcs.until(c.ran(1.0), 60.0, what="vehicle time")
        c.stack.autopilot.send_signal(signal.SIGTERM)
        assert c.stack.autopilot.wait(timeout=20) == 0
        assert not open_marker(c.rrd).exists()
        assert keep_unfinished(c.rrd) is None and _rows(c.rrd, "/actuators/pwm_us")
        print("vehicle time reported but not recorded, per kill:", [f"{t:.2f}" for t in c.lost_s])
