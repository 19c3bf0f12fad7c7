"""The recording's file: the footer written at a clean close (same recording, same rows,
the blueprint), what a failed rewrite leaves, and a rewrite cut off by a kill."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

import asr_autopilot.io.recording as recording_module
from asr_autopilot.io import rerun_views as views
from asr_autopilot.io.recording import APPLICATION_ID, Recording
from asr_autopilot.io.rrd_file import (
    finalize_rrd,
    finalizing,
    keep_unfinished,
    open_marker,
    rrd_tail,
)
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.vehicle_file import load_vehicle


def _footerless(path: Path, rows: int) -> str:
    """A stream as the autopilot writes it (no footer); its recording id."""
    stream = rr.RecordingStream(APPLICATION_ID)
    stream.set_sinks(rr.FileSink(path, write_footer=False))
    for i in range(rows):
        stream.set_time(views.TIMELINE, duration=0.05 * i)
        stream.log(views.CROSS_TRACK, rr.Scalars([float(i)]))
    stream.flush(timeout_sec=10.0)
    stream.disconnect()
    return stream.get_recording_id()


def _read(path: Path) -> tuple[list[str], list[str], list[float]]:
    """(recording ids, blueprint stores, the cross-track values) of ``path``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a footerless file is read slower: that is fine
        reader = RrdReader(path)
        values: list[float] = []
        for chunk in reader.stream().to_chunks():
            if chunk.entity_path == f"/{views.CROSS_TRACK}":
                column = chunk.to_record_batch().column("Scalars:scalars")
                values += [row[0] for row in column.to_pylist()]
        ids = [s.recording_id for s in reader.recordings()]
        return ids, [s.recording_id for s in reader.blueprints()], values


def _has_footer(path: Path) -> bool:
    """Rerun's reader finds the footer (its manifest): it warns when there is none."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        RrdReader(path).recordings()
    return not any("footer" in str(w.message).lower() for w in caught)


def test_finalizing_gives_the_same_recording_its_footer_and_the_blueprint(
    tmp_path: Path,
) -> None:
    rrd = tmp_path / "run.rrd"
    recording_id = _footerless(rrd, 200)
    ids, blueprints, before = _read(rrd)
    assert ids == [recording_id] and blueprints == [] and not _has_footer(rrd)
    finalize_rrd(rrd, APPLICATION_ID, recording_id, views.blueprint())
    ids, blueprints, after = _read(rrd)
    assert ids == [recording_id] and len(blueprints) == 1
    assert after == before == [float(i) for i in range(200)]
    assert _has_footer(rrd) and not finalizing(rrd).exists()
    tail = rrd_tail(rrd)
    assert tail is not None and tail.finished  # and the stream's end-of-stream message


def test_a_footer_that_cannot_be_written_leaves_the_stream_and_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    def broken(path: Path, *_: object) -> None:
        finalizing(path).write_bytes(b"half")  # what a failing rewrite may leave
        raise RuntimeError("disk full")

    monkeypatch.setattr(recording_module, "finalize_rrd", broken)
    rrd = tmp_path / "run.rrd"
    vehicle = load_vehicle(config_dir() / "vehicle.toml")
    recording = Recording(vehicle, rrd=rrd)
    assert open_marker(rrd).exists()
    recording.close()
    assert not open_marker(rrd).exists() and not finalizing(rrd).exists()
    assert "could not write Rerun's footer (disk full)" in caplog.text
    ids, _, _ = _read(rrd)  # the stream itself is whole and readable
    assert ids == [recording.stream.get_recording_id()]
    assert caplog.records[-1].levelno == logging.WARNING


def test_a_rewrite_cut_off_by_a_kill_is_dropped_and_the_stream_kept(tmp_path: Path) -> None:
    rrd = tmp_path / "run.rrd"
    _footerless(rrd, 50)
    whole = rrd.read_bytes()
    open_marker(rrd).write_text("1\n", encoding="utf-8")  # killed while finalizing:
    finalizing(rrd).write_bytes(whole[: len(whole) // 2])  # marker there, copy half done
    kept = keep_unfinished(rrd)
    assert kept == tmp_path / "run.crashed-1.rrd" and kept.read_bytes() == whole
    assert not finalizing(rrd).exists() and not open_marker(rrd).exists()
    assert np.allclose(_read(kept)[2], np.arange(50.0))
