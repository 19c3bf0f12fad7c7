"""Rerun log of the autopilot: the only module that imports rerun.

A :class:`Recording` is opened by ``asr-autopilot --rrd FILE`` and/or
``--rerun-connect [URL]``; without either the node holds none, never imports this
module, and pays nothing. Each control step is logged on the timeline
``vehicle_time`` (the vehicle's clock, as durations in seconds), after the step's
override has gone out.

The entities are listed, with their archetypes and units, in the README ("Rerun
telemetry"); ``tests/process/test_recording.py`` reads that table and checks a real
run's recording against it. In short: ``plan/...`` is the pool seen from above (2D),
``map/...`` the same on a map (lat/lon, once home is set from a global fix), one
``Scalars`` entity per quantity whose name ends in its unit (``errors/cross_track_m``,
``actuators/pwm_us``, ...), ``<plot>/events`` a marker on each plot where an event
happened, and ``events`` the text log (modes, arming, every STATUSTEXT sent, mission
items reached).

Plan coordinates: x = east_m, y = -north_m. Rerun's 2D views draw y downwards, so
this shows the pool as a map seen from above, north up and east to the right; read
values back as (north, east) = (-y, x).

The solver status code is the index of :class:`~asr_autopilot.control.mpc.SolveStatus`:
0 solved, 1 fallback plan, 2 fallback neutral.

Trails. The true and estimated tracks are logged as one short segment per plan step
(from the last point to this one), and the default blueprint shows each trail entity
over the last :data:`TRAIL_S` of vehicle time (a visible time range): the viewer draws
a growing trail, and no message grows with the run.

The file. Streamed without Rerun's footer (``FileSink(write_footer=False)``): the
footer's chunk manifest is kept in memory until the stream closes and grew the
autopilot by ~27 MiB per simulated hour of flight (tools/scripts/soak.py). At a clean close
(:meth:`Recording.close`: the end of a run, SIGINT, SIGTERM) :func:`finalize_rrd`
rewrites it with the footer beside it and moves it into place, so that ``rerun rrd
verify`` passes and the viewer reads it at random.

After a crash. Every :data:`SCALAR_BATCH` steps (2.5 s of vehicle time) the buffered
scalars are sent and the stream is flushed to the file, so a ``kill -9`` loses at most
the last 2.5 s of vehicle time (plus what Rerun's writer thread had not written yet).
Rerun writes each message with one ``write``; a kill inside it can still leave a
partial last message, which makes Rerun's reader refuse the whole file:
:func:`recover_rrd` cuts it off. While a recording is open, ``<name>.open`` lies beside
it (removed by :meth:`Recording.close`); a recording whose marker is still there when
its path is opened again (the autopilot restarted after a crash) is not overwritten but
kept, recovered, as ``<stem>.crashed-<n><suffix>`` (:func:`keep_unfinished`).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

# Rerun warns at every start that a file written without its footer is slower to read at
# random (the footer is written at a clean close, see above); its other warnings stay,
# and a RUST_LOG of the user's own wins. Read by Rerun when it is imported.
os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")

import rerun as rr

from asr_autopilot.angles import wrap_pi
from asr_autopilot.control.chain import Command
from asr_autopilot.control.mpc import SolveStatus
from asr_autopilot.errors import UsageError
from asr_autopilot.estimation import NavState
from asr_autopilot.estimation.navigator import Home
from asr_autopilot.geodesy import ned_to_geodetic
from asr_autopilot.guidance.mission_runner import ned_of, position_ned
from asr_autopilot.guidance.targets import Target
from asr_autopilot.guidance.trajectory import Path as GuidancePath
from asr_autopilot.io import rerun_views as views
from asr_autopilot.io.atomic import write_text_atomic
from asr_autopilot.io.rrd_file import finalize_rrd, finalizing, keep_unfinished, open_marker
from asr_autopilot.mission.commands import LoiterTime, MissionCommandT, Waypoint
from asr_autopilot.safety.supervisor import Decision
from asr_autopilot.vehicle.config import VehicleConfig
from asr_autopilot.version import DISTRIBUTION, __version__

logger = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

TIMELINE = views.TIMELINE
APPLICATION_ID = "asr-autopilot"
DEFAULT_CONNECT_URL = "rerun+http://127.0.0.1:9876/proxy"
"""Rerun's default gRPC address (a viewer started with ``rerun``)."""
SIGMAS = 2.0
"""Size of the drawn position ellipse, in standard deviations."""
PLAN_EVERY = 10
"""The plan view (paths, poses, ellipse, trails) is logged every this many steps (2 Hz
at T = 0.05 s): enough to watch, and one strip costs as much as a step's scalars. In
tools/benchmarks/micro/bench_recording.py (with/without, median of a step) every 5
steps with 20-step scalar batches gave 1.28; every 10 with 50-step batches 0.93-1.05."""
MAP_EVERY = 20
"""The map view (lat/lon) is logged every this many steps (1 Hz)."""
SCALAR_BATCH = 50
"""Steps of scalars sent together as columns (one call per entity, not one per step);
a live viewer sees them 2.5 s late. The stream is flushed (without waiting) after each
batch: the most of the recording a kill -9 can lose is this many steps."""
PATH_STEP_M = 0.05
"""Spacing of the points drawn along the whole reference path, m."""
PATH_POINTS_MAX = 2000
"""At most this many points are drawn along it (a longer path gets them spread wider)."""

_STATUS_CODES = {status: code for code, status in enumerate(SolveStatus)}
_ELLIPSE_POINTS = 33  # closed polygon: 32 segments
_CIRCLE = np.stack(
    [
        np.cos(np.linspace(0.0, 2.0 * math.pi, _ELLIPSE_POINTS)),
        np.sin(np.linspace(0.0, 2.0 * math.pi, _ELLIPSE_POINTS)),
    ]
)  # (2, K) unit circle in (north, east)
_ESTIMATE_COLOUR = (80, 160, 255)  # blue: what the autopilot believes
_TRUTH_COLOUR = (255, 200, 60)  # amber: where the SITL says the robot is
_PATH_COLOUR = (150, 150, 150)  # grey: the whole reference path
_MARKER_COLOUR = (255, 70, 70)


def _heading_arrow(
    north_m: float, east_m: float, heading_rad: float
) -> tuple[FloatArray, FloatArray]:
    """(origin, vector) of a 0.3 m arrow along the heading (from north, clockwise) in plan
    coordinates."""
    vector = plan_xy([0.3 * math.cos(heading_rad)], [0.3 * math.sin(heading_rad)])[0]
    return plan_xy([north_m], [east_m])[0], vector


def plan_xy(north_m: npt.ArrayLike, east_m: npt.ArrayLike) -> FloatArray:
    """Plan-view coordinates (x = east, y = -north) of NED points, shape (K, 2)."""
    out: FloatArray = np.column_stack(
        [np.asarray(east_m, dtype=np.float64), -np.asarray(north_m, dtype=np.float64)]
    )
    return out


def covariance_ellipse(
    north_m: float, east_m: float, cov_ne_m2: FloatArray, sigmas: float = SIGMAS
) -> FloatArray:
    """The ``sigmas`` ellipse of a 2x2 (north, east) covariance as a closed polygon (K, 2)
    in plan coordinates: {p + sigmas * C c : |c| = 1} with C C' = cov (Cholesky)."""
    cov = 0.5 * (cov_ne_m2 + cov_ne_m2.T)
    a = math.sqrt(max(float(cov[0, 0]), 0.0))
    c = float(cov[1, 0]) / a if a > 0.0 else 0.0
    b = math.sqrt(max(float(cov[1, 1]) - c * c, 0.0))
    chol = np.array([[a, 0.0], [c, b]])
    ne = sigmas * (chol @ _CIRCLE)
    return plan_xy(north_m + ne[0], east_m + ne[1])


def path_points_ne(path: GuidancePath) -> FloatArray:
    """(north, east) points along the whole of ``path``, shape (K, 2): one every
    :data:`PATH_STEP_M`, at most :data:`PATH_POINTS_MAX`, both ends included."""
    length = path.length_m
    count = int(min(max(math.ceil(length / PATH_STEP_M) + 1, 2), PATH_POINTS_MAX))
    rows = path.sample(np.linspace(0.0, length, count))
    out: FloatArray = rows[:, :2]
    return out


@dataclass
class _Rows:
    """Rows of one entity buffered until the next batch: an archetype's ``columns`` and,
    per row, its time and the value of each field (one instance per row)."""

    columns: Callable[..., rr.ComponentColumnList]
    times_s: list[float] = field(default_factory=list)
    fields: dict[str, list[Any]] = field(default_factory=dict)


class Recording:
    """One Rerun recording stream: to an ``.rrd`` file, to a viewer, or both.

    A recording at ``rrd`` that was never closed is kept aside first
    (:func:`~asr_autopilot.io.rrd_file.keep_unfinished`).
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        rrd: Path | None = None,
        connect_url: str | None = None,
    ) -> None:
        if rrd is None and connect_url is None:
            raise UsageError("a Recording needs an .rrd path or a viewer URL")
        self.rrd = rrd
        self.stream = rr.RecordingStream(APPLICATION_ID)
        sinks: list[rr.FileSink | rr.GrpcSink] = []
        if rrd is not None:
            kept = keep_unfinished(rrd)
            if kept is not None:
                logger.warning("%s was not closed (a crash?): kept as %s", rrd, kept.name)
            write_text_atomic(open_marker(rrd), f"{os.getpid()}\n")
            sinks.append(rr.FileSink(rrd, write_footer=False))
        if connect_url is not None:
            sinks.append(rr.GrpcSink(connect_url))
        self.stream.set_sinks(*sinks, default_blueprint=views.blueprint())
        # Which software wrote it: Rerun's viewer lists it under the recording's properties.
        self.stream.send_property(
            "autopilot", rr.AnyValues(version=__version__, distribution=DISTRIBUTION)
        )
        pwm = vehicle.pwm
        jets = vehicle.thrusters
        self._min_us = pwm.min_us
        pulses = np.arange(pwm.min_us, pwm.max_us + 1)
        # Thrust of each jet at every integer pulse: a look-up per step, no numpy map.
        self._thrust_at_pulse: FloatArray = np.array(
            [pwm.pwm_to_thrust(pulses, j.max_forward_n, j.max_reverse_n, j.reversed) for j in jets],
            dtype=np.float64,
        )
        self._jets = np.arange(len(jets))
        self._log_styles([f"jet {i + 1}" for i in range(len(jets))])
        self._t_s = 0.0
        self._controlling: tuple[str, bool] | None = None
        self._mission_version: int | None = None
        self._mission_ne: list[tuple[float, float]] = []
        self._path: GuidancePath | None = None
        self._path_on_map: tuple[GuidancePath, Home] | None = None
        self._scalar_t_s: dict[str, list[float]] = {}
        self._scalar_rows: dict[str, list[FloatArray | float]] = {}
        self._rows: dict[str, _Rows] = {}
        self._latest: dict[str, float] = {}  # first value of each plot's latest row
        self._truth: tuple[float, float, float] | None = None
        self._trail_end: dict[str, tuple[float, float]] = {}
        self._pending_steps = 0
        self._steps = 0

    def _log_styles(self, jets: list[str]) -> None:
        """The static parts: series names, colours, sizes, the event markers' look."""
        log = self.stream.log
        log(views.PWM, rr.SeriesLines(names=jets), static=True)
        log(views.THRUST, rr.SeriesLines(names=jets), static=True)
        log(views.Q_WEIGHTS, rr.SeriesLines(names=["n", "e", "psi", "u", "r"]), static=True)
        position = views.INNOVATION["position"]
        log(position, rr.SeriesLines(names=["north", "east"]), static=True)
        marker = rr.SeriesPoints(
            names=["event"], markers=["diamond"], colors=[_MARKER_COLOUR], marker_sizes=[6.0]
        )
        for plot in views.PLOTS:
            log(views.events_of(plot.entity), marker, static=True)
        log(
            "plan/estimate",
            rr.Points2D.from_fields(radii=0.05, colors=_ESTIMATE_COLOUR),
            static=True,
        )
        log("plan/truth", rr.Points2D.from_fields(radii=0.05, colors=_TRUTH_COLOUR), static=True)
        for entity, colour in zip(
            views.PLAN_TRAILS, (_ESTIMATE_COLOUR, _TRUTH_COLOUR), strict=True
        ):
            log(entity, rr.LineStrips2D.from_fields(colors=colour, radii=0.02), static=True)
        for entity, colour in zip(views.MAP_TRAILS, (_ESTIMATE_COLOUR, _TRUTH_COLOUR), strict=True):
            log(entity, rr.GeoLineStrings.from_fields(colors=colour), static=True)
        log("plan/reference_path", rr.LineStrips2D.from_fields(colors=_PATH_COLOUR), static=True)
        dot = rr.Radius.ui_points(6.0)
        for entity, colour in (("map/estimate", _ESTIMATE_COLOUR), ("map/truth", _TRUTH_COLOUR)):
            log(entity, rr.GeoPoints.from_fields(radii=dot, colors=colour), static=True)

    def _scalar(self, entity: str, value: FloatArray | float) -> None:
        """Buffer one row of scalars of ``entity`` at the current step's time."""
        self._scalar_t_s.setdefault(entity, []).append(self._t_s)
        self._scalar_rows.setdefault(entity, []).append(value)

    def _row(
        self, entity: str, columns: Callable[..., rr.ComponentColumnList], **values: Any
    ) -> None:
        """Buffer one row of a plan or map entity (``columns``: its archetype's) at the
        current step's time: sent with the scalars, one ``send_columns`` per entity."""
        rows = self._rows.get(entity)
        if rows is None:
            rows = self._rows[entity] = _Rows(columns)
        rows.times_s.append(self._t_s)
        for name, value in values.items():
            rows.fields.setdefault(name, []).append(value)

    def _send_scalars(self) -> None:
        """Send the buffered scalars and rows, one ``send_columns`` per entity."""
        for entity, buffered in self._rows.items():
            self.stream.send_columns(
                entity,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.array(buffered.times_s))],
                columns=buffered.columns(**buffered.fields),
            )
        self._rows.clear()
        for entity, times in self._scalar_t_s.items():
            rows = np.array(self._scalar_rows[entity], dtype=np.float64)
            width = 1 if rows.ndim == 1 else rows.shape[1]
            self._latest[entity] = float(rows.reshape(len(times), width)[-1, 0])
            self.stream.send_columns(
                entity,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.array(times))],
                columns=rr.Scalars.columns(scalars=rows.reshape(-1)).partition(
                    [width] * len(times)
                ),
            )
        self._scalar_t_s.clear()
        self._scalar_rows.clear()
        self._pending_steps = 0

    def _at(self, t_s: float) -> None:
        if math.isfinite(t_s):
            self._t_s = t_s
        self.stream.set_time(TIMELINE, duration=self._t_s)

    def _event(self, text: str, level: rr.TextLogLevel) -> None:
        """An event: a line of the text log and a marker on every plot, at the latest step."""
        self._at(self._t_s)
        self.stream.log(views.EVENTS, rr.TextLog(text, level=level))
        for plot in views.PLOTS:
            rows = self._scalar_rows.get(plot.entity)
            if rows:
                value = float(np.asarray(rows[-1], dtype=np.float64).reshape(-1)[0])
            elif plot.entity in self._latest:
                value = self._latest[plot.entity]
            else:
                continue
            if math.isfinite(value):
                self.stream.log(views.events_of(plot.entity), rr.Scalars([value]))

    def step(
        self,
        t_s: float,
        nav: NavState,
        position_cov_m2: FloatArray,
        command: Command,
        target: Target | None,
        decision: Decision | None,
        home: Home | None = None,
    ) -> None:
        """Log one control step at vehicle time ``t_s``.

        ``position_cov_m2``: the EKF's 2x2 (north, east) position covariance; ``home``:
        the origin of the plan's NED frame (None until it is set: no map yet).
        """
        self._at(t_s)
        plan = self._steps % PLAN_EVERY == 0
        on_map = home is not None and self._steps % MAP_EVERY == 0
        self._steps += 1
        if plan:
            self._plan(nav, position_cov_m2, target)
        if on_map and home is not None:
            self._map(nav, home)
        if target is not None:
            self._scalar(views.CROSS_TRACK, target.cross_track_m)
            self._scalar(views.HEADING_ERROR, wrap_pi(float(target.now[2]) - nav.yaw_rad))
        pulses = np.asarray(command.pulses_us)
        thrust = self._thrust_at_pulse[self._jets, pulses - self._min_us]
        self._scalar(views.FORCE, float(command.tau_command[0]))
        self._scalar(views.MOMENT, float(command.tau_command[1]))
        self._scalar(views.THRUST, thrust)
        self._scalar(views.PWM, pulses.astype(np.float64))
        mpc = command.mpc
        if mpc is not None:
            if plan:
                predicted = mpc.predicted_states
                self.stream.log(
                    "plan/predicted",
                    rr.LineStrips2D([plan_xy(predicted[:, 0], predicted[:, 1])]),
                )
            self._scalar(views.SOLVE_TIME, 1e3 * mpc.solve_time_s)
            self._scalar(views.ITERATIONS, float(mpc.iterations))
            self._scalar(views.STATUS, float(_STATUS_CODES[mpc.status]))
            self._scalar(views.Q_WEIGHTS, mpc.q_weights)
        if decision is not None:  # after this step's scalars: its markers sit on them
            now = (decision.mode.name, decision.armed)
            if now != self._controlling:
                self._controlling = now
                armed = "armed" if decision.armed else "disarmed"
                self._event(f"mode {now[0]}, {armed}", rr.TextLogLevel.INFO)

        self._pending_steps += 1
        if self._pending_steps >= SCALAR_BATCH:
            self._send_scalars()
            self.stream.flush(timeout_sec=0.0)  # to the file now, not at the batcher's tick

    def _plan(self, nav: NavState, cov_m2: FloatArray, target: Target | None) -> None:
        """The plan view at this step: poses, the ellipse, the trails, the reference."""
        points, arrows, strips = rr.Points2D.columns, rr.Arrows2D.columns, rr.LineStrips2D.columns
        north, east = nav.north_m, nav.east_m
        self._row("plan/estimate", points, positions=plan_xy([north], [east])[0])
        origin, vector = _heading_arrow(north, east, nav.yaw_rad)
        self._row("plan/heading", arrows, origins=origin, vectors=vector)
        self._row("plan/covariance", strips, strips=covariance_ellipse(north, east, cov_m2))
        self._trail(views.PLAN_TRAILS[0], north, east)
        if self._truth is not None:
            true_north, true_east, true_heading = self._truth
            self._row("plan/truth", points, positions=plan_xy([true_north], [true_east])[0])
            origin, vector = _heading_arrow(true_north, true_east, true_heading)
            self._row("plan/true_heading", arrows, origins=origin, vectors=vector)
            self._trail(views.PLAN_TRAILS[1], true_north, true_east)
        if target is None:
            return
        window = target.window
        self._row("plan/reference", strips, strips=plan_xy(window[:, 0], window[:, 1]))
        if target.path is not self._path:  # a new path: once, so logged at once
            self._path = target.path
            if target.path is None:
                self.stream.log("plan/reference_path", rr.Clear(recursive=False))
            else:
                ne = path_points_ne(target.path)
                path_xy = plan_xy(ne[:, 0], ne[:, 1])
                self.stream.log("plan/reference_path", rr.LineStrips2D([path_xy]))

    def _trail(self, entity: str, a: float, b: float) -> None:
        """One segment of a trail, from its last point to (a, b): plan (north, east) for
        a plan trail, (lat, lon) for a map trail."""
        last = self._trail_end.get(entity)
        self._trail_end[entity] = (a, b)
        if last is None or last == (a, b):
            return
        if entity in views.PLAN_TRAILS:
            segment = plan_xy([last[0], a], [last[1], b])
            self._row(entity, rr.LineStrips2D.columns, strips=segment)
        else:
            self._row(entity, rr.GeoLineStrings.columns, line_strings=[last, (a, b)])

    def _map(self, nav: NavState, home: Home) -> None:
        """The map view at this step: the estimate, the truth, their trails, the path."""
        here = ned_to_geodetic(nav.north_m, nav.east_m, home.lat_deg, home.lon_deg)
        self._row("map/estimate", rr.GeoPoints.columns, positions=here)
        self._trail(views.MAP_TRAILS[0], *here)
        if self._truth is not None:
            truth = ned_to_geodetic(self._truth[0], self._truth[1], home.lat_deg, home.lon_deg)
            self._row("map/truth", rr.GeoPoints.columns, positions=truth)
            self._trail(views.MAP_TRAILS[1], *truth)
        log = self.stream.log
        path = self._path
        if path is not None and self._path_on_map != (path, home):
            self._path_on_map = (path, home)
            ne = path_points_ne(path)
            lat_lon = [ned_to_geodetic(n, e, home.lat_deg, home.lon_deg) for n, e in ne]
            log("map/reference_path", rr.GeoLineStrings(lat_lon=[lat_lon], colors=_PATH_COLOUR))
        elif path is None and self._path_on_map is not None:
            self._path_on_map = None
            log("map/reference_path", rr.Clear(recursive=False))

    def innovations(self, innovations: Mapping[str, FloatArray]) -> None:
        """The EKF's latest innovation of each measurement kind (z - h(x))."""
        for kind, value in innovations.items():
            entity = views.INNOVATION.get(kind, f"ekf/innovation/{kind}")
            self._scalar(entity, np.asarray(value, dtype=np.float64))

    def truth(self, north_m: float, east_m: float, heading_rad: float) -> None:
        """The true pose the SITL reports (SIM_STATE): drawn at the next plan step."""
        self._truth = (north_m, east_m, heading_rad)

    def mission(self, version: int, commands: Sequence[MissionCommandT], home: Home | None) -> None:
        """Log the waypoints of the mission in force when it is new (needs home)."""
        if version == self._mission_version or home is None:
            return
        self._mission_version = version
        to_ned = ned_of(home.lat_deg, home.lon_deg)
        points: list[tuple[float, float]] = []
        labels: list[str] = []
        for command in commands:
            if isinstance(command, (Waypoint, LoiterTime)):  # the others have no position
                points.append(position_ned(command.position, to_ned))
                labels.append(str(command.seq))
        self._at(self._t_s)
        north = [p[0] for p in points]
        east = [p[1] for p in points]
        self.stream.log("plan/waypoints", rr.Points2D(plan_xy(north, east), labels=labels))
        lat_lon = [ned_to_geodetic(n, e, home.lat_deg, home.lon_deg) for n, e in points]
        self.stream.log(
            "map/waypoints", rr.GeoPoints(lat_lon=lat_lon, radii=rr.Radius.ui_points(8.0))
        )
        self._event(f"mission in force: {len(points)} waypoints", rr.TextLogLevel.INFO)

    def text(self, severity: int, text: str | bytes) -> None:
        """Log a STATUSTEXT the node sends (MAV_SEVERITY ``severity``), at the latest step."""
        if isinstance(text, bytes):
            text = text.decode("ascii", "replace")
        self._event(text, _level(severity))

    def close(self) -> None:
        """Write out what is buffered, close the sinks, and give the file its footer."""
        self._send_scalars()
        self.stream.flush(timeout_sec=5.0)
        self.stream.disconnect()
        if self.rrd is None:
            return
        try:
            finalize_rrd(
                self.rrd, APPLICATION_ID, self.stream.get_recording_id(), views.blueprint()
            )
        # A stop path: whatever Rerun raises, the stream on disk is whole (footerless) and
        # the jets went neutral before; say so and go on stopping.
        except Exception as exc:
            logger.warning(
                "%s: could not write Rerun's footer (%s); the stream is whole", self.rrd, exc
            )
            with contextlib.suppress(OSError):
                finalizing(self.rrd).unlink(missing_ok=True)
        open_marker(self.rrd).unlink(missing_ok=True)


def _level(severity: int) -> rr.TextLogLevel:
    """MAV_SEVERITY (0 emergency .. 7 debug) as a Rerun text-log level."""
    if severity <= 2:
        return rr.TextLogLevel.CRITICAL
    if severity == 3:
        return rr.TextLogLevel.ERROR
    if severity == 4:
        return rr.TextLogLevel.WARN
    if severity == 7:
        return rr.TextLogLevel.DEBUG
    return rr.TextLogLevel.INFO
