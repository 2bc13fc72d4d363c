"""Write closed-loop runs to one Rerun recording (``.rrd``) with an embedded dashboard blueprint
(``wmr_mj.outputs.recording.blueprint``; read back with ``wmr_mj.outputs.recording.reader``).

Temporal data is logged in columns (``send_columns``: about 100x faster than one ``log`` call per
sample) on the timeline ``sim_time`` (a duration, seconds), one call per entity and chunk of a run:
``RecordingWriter`` logs a run while it goes, ``write_recording`` Results already in hand. Entity
tree, one subtree per plant (``<p>`` is ``Result.plant``, e.g. ``mujoco`` or ``analytic``)::

    /                               ViewCoordinates RIGHT_HAND_Z_UP (world: x, y on the floor)
    /terrain                        AnyValues: floor and wheel friction, slope (only with a terrain)
    /terrain/patches                Boxes3D (static): friction patches, translucent, labelled "mu = ..."
    /terrain/downhill               Arrows3D (static): downhill direction, only on a slope
    /<p>                            AnyValues: controller, dt, control period, L, status, cause; the
                                    RMS error and the whole run's peak roll, pitch and airborne
                                    tipping / hopping fractions (``log_metrics``, MuJoCo only)
    /<p>/robot                      Transform3D over time: M at (x, y, r), yaw theta
    /<p>/robot/chassis, caster      Boxes3D, Ellipsoids3D (static, robot frame at M)
    /<p>/robot/markers              Points3D M, G (a ahead) and the tracked point P (L ahead, a light shade of the plant)
    /<p>/robot/ring                 LineStrips3D: a ring 1 m across around M, followed by the 3D camera
    /<p>/robot/wheel_{right,left}   static Transform3D to (0, -/+b, 0)
        .../spin                    Transform3D over time: rotation by the wheel angle about +y,
                                    with a Cylinders3D tyre and two spokes that make the spin visible
    /<p>/reference/path, target     LineStrips3D (static), Points3D over time: the target T
    /<p>/top_view                   static Transform3D scale (1, -1, 1): Rerun's 2D view draws y
                                    downwards (rerun issue #1387); this flip shows y upwards while
                                    the children keep true world coordinates
        .../reference, path_m, path_p   LineStrips2D (static): T, M and P paths
        .../target, m, p                Points2D over time
        .../terrain/patches, downhill   Boxes2D, Arrows2D (static): the terrain's patches and slope
        .../axes/grid, ticks, scale     LineStrips2D, Points2D (static): metre grid, labels, scale bar
    /<p>/tracking/position_error    Scalars |p_T - p_P| (``Result.position_error``)
    /<p>/torques/applied, commanded, disturbance    Scalars (right, left) [N m]
    /<p>/slip/longitudinal, lateral                 Scalars [m/s]
    /<p>/contact/normal_force, wheel_contact        Scalars
    /<p>/contact/lift, tilt         Scalars: each wheel on the floor / tipping / hopping (0, 1, 2), the
                                    chassis' roll and pitch [rad] (MuJoCo only)
    /<p>/signals/<name>             Scalars, one series per component of each controller signal
    /<p>/estimation/true_pose, true_velocity, position_error   Scalars beside the signals
                                    estimated_pose, estimated_velocity of a run under sensing
    /<p>/top_view/path_estimated    LineStrips2D (static): the path of M the controller believed
    /<p>/learning/reference_weights Scalars at the first and last time: LQR weights W* (if given)
    /<p>/status                     TextLog at the end time: how the run ended (with the headline errors of log_metrics)

A slope is drawn as an arrow, not as a tilted floor: both plants report poses in floor-frame
coordinates (the MuJoCo plant's floor is an inclined plane, it rotates its state into the plane's
frame; the analytic plant applies the in-plane part of gravity); so the floor is drawn level and the
logged poses need no transform.

Series that are NaN throughout (a plant that does not model them) are not logged. The 3D pose,
the moving markers and the drawn paths are decimated to ``pose_rate`` (a scenario's
``recording.frame_rate``, 30 Hz; always keeping the last finite sample), the time series to every
``series_stride``-th row (a scenario's ``recording.series_rate``, 100 Hz: every 10th step at 1 ms)
and the last. Metrics are computed at the full rate elsewhere (``wmr_mj.run.metrics``). Size and
cost: docs/rerun.md.
"""

from __future__ import annotations

import math
import os
import re
import uuid
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import rerun as rr

from wmr_mj.outputs.atomic import atomic_path
from wmr_mj.outputs.recording.blueprint import (REFERENCE_COLOUR, RING_ENTITY, TIMELINE, _blueprint, _floor_extent,
                                               _Overview, _path_overview, _reference_weight_series, _Series,
                                               _series_style, _time_series, component_shades, plant_colour)
from wmr_mj.params import RobotParams
from wmr_mj.run.metrics import WholeRun
from wmr_mj.run.record import Chunk, Consumer, selected, take
from wmr_mj.run.result import COMPLETED, DIVERGED, FAILED, Result
from wmr_mj.plants.terrain import Terrain

DEFAULT_POSE_RATE = 100.0  # [Hz] of the decimated 3D pose: smooth playback, 1/10 of the 1 ms rows

# Visual-only robot shape in the frame of M (x forward, y left, z up), the visual geoms of
# models/wmr.xml (chassis_visual, caster_visual, wheel_*_visual); b, r and a come from RobotParams.
CHASSIS_CENTRE = (0.15, 0.0, 0.02)
CHASSIS_HALF_SIZE = (0.35, 0.24, 0.03)
CASTER_X = 0.45
CASTER_RADIUS = 0.03
WHEEL_HALF_WIDTH = 0.025
RING_RADIUS = 0.5  # [m] of the scale ring (1 m across) drawn on the floor around M

# The second plant's chassis is a wire frame: where both plants agree, the solid one shows through it
# instead of the two flickering through each other.
_WIREFRAME_PLANTS = frozenset({"analytic"})
_ESTIMATE_COLOUR = (150, 150, 150)
_GRID_COLOUR = (110, 110, 110)
_NAME = re.compile(r"[A-Za-z0-9_\-]+")
_WHEELS = (("wheel_right", -1.0), ("wheel_left", 1.0))

# Terrain drawing. Patch colours run from ice (friction 0) to dry ground (friction >= 1).
_ICE_COLOUR = np.array((150, 200, 255))
_GRIP_COLOUR = np.array((190, 150, 90))
_MARKER_POINTS = 6.0  # [screen points] radius of the moving top-view markers
_PATCH_ALPHA_3D = 90  # translucent: the robot's wheels stay visible on the patch
_PATCH_ALPHA_2D = 220  # a 2D box is an outline only
# Height of the top of the first patch [m]; later ones are lower, so where patches overlap the one
# drawn on top is the first listed, the one that wins (wmr_mj.plants.terrain.Terrain).
PATCH_THICKNESS = 0.002
_PATCH_DRAW_ORDER = 5.0  # below the paths (LineStrips2D default 20) and markers (Points2D 30)
DOWNHILL_ARROW_LENGTH = 1.0  # [m], drawn from the world origin
_DOWNHILL_COLOUR = (150, 40, 160)

# Whole-run metrics logged beside a plant's run info (``RecordingWriter.log_metrics``).
TILT_AND_LIFT_METRICS = ("peak_roll", "peak_pitch", "airborne_tipping", "airborne_hopping")

FLUSH_TIMEOUT = 120.0  # [s] a 300 s two-plant recording flushes in a few seconds


def write_recording(path: str | os.PathLike, results: Sequence[Result], **options) -> Path:
    """Write ``results`` to ``path`` whole or not at all, and return ``path``.

    ``save_recording`` into a temporary file in the same directory (``wmr_mj.outputs.atomic``), fsynced and
    renamed when complete, so a failure (or Ctrl-C) leaves ``path`` as it was and no temporary file
    behind; missing folders are created. ``options`` are those of ``save_recording``; the recording
    name defaults to the file's stem.
    """
    path = Path(path)
    options.setdefault("recording_name", path.stem)
    with atomic_path(path) as partial:
        save_recording(partial, results, **options)
    return path


def save_recording(
    path: str | os.PathLike,
    results: Sequence[Result],
    params: RobotParams = RobotParams(),
    application_id: str = "wmr-mj",
    recording_name: str | None = None,
    pose_rate: float = DEFAULT_POSE_RATE,
    series_stride: int = 1,
    terrain: Terrain | None = None,
    reference_weights: np.ndarray | None = None,
) -> None:
    """Write ``results`` (one per plant) straight to ``path``, a single ``.rrd`` with an embedded blueprint.

    ``write_recording`` wraps it in an atomic write; call this one to write into a temporary file of
    your own. No viewer is spawned; open the file with ``rerun FILE.rrd``. A run can instead be
    logged while it goes, chunk by chunk: ``RecordingWriter``.

    Parameters
    ----------
    path : destination file.
    results : one ``Result`` per plant; plant names must be distinct words (letters, digits, _ -),
        they name the subtrees.
    params : robot geometry used for drawing (r, b, a).
    application_id : Rerun application id (the blueprint is stored for this id).
    recording_name : name shown in the viewer; defaults to the file's stem.
    pose_rate : rate [Hz] of the decimated 3D pose, markers and drawn paths.
    series_stride : log every ``series_stride``-th row of the time series (and the last row);
        1 (the default) logs every row of the Results.
    terrain : the ground the runs drove on (e.g. ``Scenario.terrain``), or None to draw none.
        Its friction patches are drawn (static) in the 3D view and in every plant's top view,
        labelled with their friction; a non-zero slope as an arrow pointing downhill.
    reference_weights : the LQR weights W* the critic and actor weights are compared with (e.g.
        ``wmr_mj.compose.build.reference_weights``), one per basis term, or None. Logged as
        ``/<plant>/learning/reference_weights`` at the first and last time and drawn thin in the
        reference's colour in both weight plots.

    Raises
    ------
    ValueError
        For no results, duplicate or unusable plant names, series whose length differs from
        ``time``, a non-positive ``pose_rate``, ``series_stride`` < 1 or a ``terrain`` that is
        not a ``Terrain``.
    RuntimeError
        If Rerun logging is switched off (environment variable ``RERUN=off``).
    """
    results = list(results)
    _check_results(results)
    with RecordingWriter(path, params, application_id, recording_name, pose_rate, series_stride, terrain,
                         reference_weights) as writer:
        for result in results:
            writer.plant(result.plant)(Chunk(result, 0, True))


class RecordingWriter:
    """A recording written while its runs go: the chunks of one plant after another, then the blueprint.

    Each chunk (``wmr_mj.run.record.Chunk``, full-rate rows) is logged at once, one ``send_columns``
    per entity: the time series at every ``series_stride``-th row of the run, the 3D pose and
    markers at ``pose_rate``; the run's last row always. What stays in memory is the drawn paths
    (six floats per frame, eight under sensing) and one row; the static paths, the run's status and
    (on closing) the blueprint are logged when they are known. Use as a context manager (or call ``close``)::

        with RecordingWriter(path, params, terrain=terrain, series_stride=10) as writer:
            simulate(..., consumers=[writer.plant("mujoco")])

    The parameters are those of ``save_recording``; the file is written straight to ``path`` (wrap
    it in ``wmr_mj.outputs.atomic`` for an atomic write). Leaving the block by an exception closes
    the file without a blueprint.
    """

    def __init__(self, path: str | os.PathLike, params: RobotParams = RobotParams(), application_id: str = "wmr-mj",
                 recording_name: str | None = None, pose_rate: float = DEFAULT_POSE_RATE, series_stride: int = 1,
                 terrain: Terrain | None = None, reference_weights: np.ndarray | None = None) -> None:
        path = Path(path)
        _check_rates(pose_rate, series_stride)
        if terrain is not None and not isinstance(terrain, Terrain):
            raise ValueError(f"terrain = {terrain!r}: expected a wmr_mj.plants.terrain.Terrain or None")
        self.params, self.terrain = params, terrain
        self.reference_weights = None if reference_weights is None else np.asarray(reference_weights, dtype=float)
        self.pose_rate, self.series_stride = pose_rate, int(series_stride)
        self._plants: dict[str, _PlantLog] = {}
        # each plant's evaluation window start, RMS and max error (log_metrics): the window the plots'
        # ranges come from and the status panel's headline
        self._headlines: dict[str, tuple[float, float, float | None]] = {}
        rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
        if not rec.is_enabled():
            raise RuntimeError(f"Rerun logging is disabled (RERUN={os.environ.get('RERUN')}): {path} not written")
        # Only sim_time: the wall-clock and tick timelines would make files differ between runs.
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        self._rec = rec
        try:
            rec.save(path)
            rec.send_recording_name(recording_name or path.stem)
            rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            if terrain is not None:
                _log_terrain(rec, terrain)
        except BaseException:
            rec.disconnect()
            raise

    def plant(self, name: str) -> Consumer:
        """The consumer of plant ``name``'s chunks (a new subtree ``/<name>``)."""
        if not _NAME.fullmatch(name):
            raise ValueError(f"results: plant name {name!r} cannot name an entity path "
                             "(expected letters, digits, _ or -)")
        if name in self._plants:
            raise ValueError(f"results: plant name {name!r} repeats (expected one Result per plant)")
        log = _PlantLog(self, name, plant_colour(name))
        self._plants[name] = log
        return log

    def log_metrics(self, plant: str, after: float, rms_error: float, whole_run: WholeRun | None = None,
                    max_error: float | None = None) -> None:
        """The RMS (and max) position error of ``plant``'s run over [``after``, end], computed at the full
        rate (``wmr_mj.run.metrics``), beside its run info: a reader of the decimated series (``wmr-mj
        report``) shows them instead of figures of the kept rows. They are the headline of the status
        panel too, and ``after`` sets the window the dashboard's plots take their y ranges from. With
        ``whole_run``, also the run's peak roll and pitch of the chassis and its airborne tipping and
        hopping fractions, where the plant models them (finite)."""
        values = {"after": float(after), "rms_error": float(rms_error)}
        if max_error is not None:
            values["max_error"] = float(max_error)
        if whole_run is not None:
            values.update({name: float(getattr(whole_run, name)) for name in TILT_AND_LIFT_METRICS
                           if np.isfinite(getattr(whole_run, name))})
        self._rec.log(f"/{plant}", rr.AnyValues(**values), static=True)
        self._headlines[plant] = (float(after), float(rms_error), max_error)

    def close(self) -> None:
        """Log the blueprint of what was logged, flush and close the file."""
        try:
            logs = [log for log in self._plants.values() if log.overview is not None]
            extent = _floor_extent([log.overview.bounds for log in logs])
            for log in logs:
                _log_top_view_axes(self._rec, log.plant, extent)
                if log.completed:
                    _log_completed(self._rec, log.plant, log.overview.end_time, self._headlines.get(log.plant))
            if logs:
                self._rec.send_blueprint(
                    _blueprint([log.overview for log in logs], {log.plant: log.envelopes() for log in logs},
                               self.terrain is not None, references={log.plant: log.reference for log in logs
                                                                     if log.reference is not None},
                               windows={plant: headline[0] for plant, headline in self._headlines.items()}),
                    make_active=True, make_default=True)
            # A bounded wait: when the file sink fails (a full disk), Rerun 0.41's flush sometimes never
            # returns (1 run in 6 here); past the timeout it raises, like the failure itself.
            self._rec.flush(timeout_sec=FLUSH_TIMEOUT)
        finally:
            # Close the file before the caller renames it (or removes it after a failure).
            self._rec.disconnect()

    def __enter__(self) -> "RecordingWriter":
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.close()
        else:
            self._rec.disconnect()


class _PlantLog:
    """One plant's subtree, logged chunk by chunk (``RecordingWriter.plant``)."""

    def __init__(self, writer: RecordingWriter, plant: str, colour: tuple[int, int, int]) -> None:
        self.writer, self.plant, self.colour = writer, plant, colour
        self.series: dict[str, _Series] = {}  # logged so far, by entity, with their last chunk's logged rows
        self._paths: list[np.ndarray] = []  # T, M and P at the drawn frames (N, 6), for the static paths
        self._estimated: list[np.ndarray] = []  # M as the controller believed it there, under sensing
        self._last_drawable: tuple[int, Result] | None = None  # (row, that row) of the last finite pose
        self._last_frame = -1
        self._started = False
        self._first_time = 0.0
        # For the blueprint's plot ranges, per block of _ENVELOPE_ROWS logged rows: its first time
        # (twice) and, by entity, its (min, max) rows; a few floats per block, not the series.
        self._envelope_times: list[np.ndarray] = []
        self._envelopes: dict[str, list[np.ndarray]] = {}
        self.reference: _Series | None = None  # the reference weights beside this plant's weights
        self.overview: _Overview | None = None  # once the final chunk is logged
        self.completed = False  # its status line is logged on closing, with the headline numbers

    def __call__(self, chunk: Chunk) -> None:
        rec, writer, rows = self.writer._rec, self.writer, chunk.rows
        if not self._started:
            self._started = True
            self._first_time = float(rows.time[0])
            self.reference = _reference_weight_series([rows], writer.reference_weights).get(self.plant)
            _log_robot_shape(rec, self.plant, rows.tracking_offset, writer.params, self.colour)
            _log_top_view_style(rec, self.plant, self.colour)
            if writer.terrain is not None:
                _log_terrain_top_view(rec, self.plant, writer.terrain)
        self._log_series(rec, chunk)
        self._log_frames(rec, chunk)
        if chunk.final:
            self._log_paths(rec, float(rows.time[-1]))
            _log_run_info(rec, rows)
            self.completed = rows.status == COMPLETED
            if not self.completed:
                _log_status(rec, rows)
            if self.reference is not None:
                _log_reference_weights(rec, self.plant, self.reference, self._first_time, float(rows.time[-1]))

    def envelopes(self) -> list[_Series]:
        """The logged series as their blocks' (min, max) rows, on ``overview.time`` (for ``_blueprint``)."""
        return [replace(s, values=np.concatenate(self._envelopes[entity])) for entity, s in self.series.items()]

    def _log_series(self, rec: rr.RecordingStream, chunk: Chunk) -> None:
        rows = selected(chunk.start, len(chunk.rows.time), self.writer.series_stride, chunk.final)
        time_column = _time_column(chunk.rows.time[rows])
        blocks = np.arange(0, rows.size, _ENVELOPE_ROWS)
        blocks_before = sum(t.size for t in self._envelope_times)
        if rows.size:
            self._envelope_times.append(np.repeat(chunk.rows.time[rows][blocks], 2))
        for s in _time_series(chunk.rows, keep=self.series):
            entity = f"/{self.plant}/{s.entity}"
            if s.entity not in self.series:
                rec.log(entity, _series_style(self.plant, s), static=True)
                self._envelopes[s.entity] = [np.full((blocks_before, s.values.shape[1]), np.nan)]
            logged = replace(s, values=s.values[rows])  # a copy: the chunk's arrays are the runner's buffer
            self.series[s.entity] = logged
            if rows.size:
                self._envelopes[s.entity].append(_block_extrema(logged.values, blocks))
            rec.send_columns(entity, indexes=time_column, columns=rr.Scalars.columns(scalars=logged.values))

    def _log_frames(self, rec: rr.RecordingStream, chunk: Chunk) -> None:
        """Frames at ``pose_rate`` whose pose and target are finite, and the run's last such row.

        A run that diverged on a non-finite state ends with a NaN row; drawing it would blank the views.
        """
        result, start = chunk.rows, chunk.start
        every = max(1, int(round(1.0 / (self.writer.pose_rate * result.dt))))
        drawable = np.isfinite(result.states[:, :5]).all(axis=1) & np.isfinite(result.reference[:, :2]).all(axis=1)
        rows = selected(start, len(result.time), every, False)
        rows = rows[drawable[rows]]
        finite = np.flatnonzero(drawable)
        earlier = None  # the run's last drawable row, when it came in an earlier chunk
        if chunk.final and finite.size and (rows.size == 0 or rows[-1] != finite[-1]):
            rows = np.append(rows, finite[-1])
        elif chunk.final and not finite.size and self._last_drawable is not None:
            last, earlier = self._last_drawable
            earlier = None if last == self._last_frame else earlier
        if finite.size:
            self._last_drawable = (start + int(finite[-1]), take(result, finite[-1:]))
        if rows.size:
            self._last_frame = start + int(rows[-1])
            self._log_frame_rows(rec, take(result, rows))
        if earlier is not None:
            self._log_frame_rows(rec, earlier)

    def _log_frame_rows(self, rec: rr.RecordingStream, frames: Result) -> None:
        if frames.time.size:
            _log_robot_motion(rec, frames, self.writer.params)
            _log_top_view_markers(rec, frames)
            self._paths.append(np.column_stack((frames.reference[:, :2], frames.states[:, :2], frames.tracked_point)))
            estimated = frames.signals.get("estimated_pose")
            if estimated is not None:
                self._estimated.append(estimated[:, :2])

    def _log_paths(self, rec: rr.RecordingStream, end_time: float) -> None:
        points = np.concatenate(self._paths) if self._paths else np.empty((0, 6))
        times = np.concatenate(self._envelope_times) if self._envelope_times else np.empty(0)
        self.overview = _Overview(self.plant, times, end_time, *_path_overview(points[:, 0:2], points[:, 2:4],
                                                                               points[:, 4:6]))
        if not self._paths:
            return
        _log_drawn_paths(rec, self.plant, points[:, 0:2], points[:, 2:4], points[:, 4:6], self.colour)
        self._paths = []
        if self._estimated:
            believed = np.concatenate(self._estimated)
            believed = believed[np.isfinite(believed).all(axis=1)]
            rec.log(f"/{self.plant}/top_view/path_estimated",
                    rr.LineStrips2D([believed], colors=[_ESTIMATE_COLOUR], radii=0.008, labels=["estimated M"]),
                    static=True)
            self._estimated = []


# Logged rows of a series per (min, max) pair the writer keeps for the blueprint's plot ranges.
_ENVELOPE_ROWS = 100


def _block_extrema(values: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """(2 len(starts), k): the finite min and max rows of the blocks of ``values`` beginning at ``starts``."""
    low, high = np.fmin.reduceat(values, starts, axis=0), np.fmax.reduceat(values, starts, axis=0)
    return np.stack((low, high), axis=1).reshape(-1, values.shape[1])


def _check_rates(pose_rate: float, series_stride: int) -> None:
    if not (np.isfinite(pose_rate) and pose_rate > 0):
        raise ValueError(f"pose_rate = {pose_rate!r}: expected a positive rate in Hz")
    if isinstance(series_stride, bool) or not isinstance(series_stride, (int, np.integer)) or series_stride < 1:
        raise ValueError(f"series_stride = {series_stride!r}: expected a whole number >= 1")


def _check_results(results: list[Result]) -> None:
    if not results:
        raise ValueError("results: expected at least one Result")
    plants = [result.plant for result in results]
    for plant in plants:
        if not _NAME.fullmatch(plant):
            raise ValueError(f"results: plant name {plant!r} cannot name an entity path "
                             "(expected letters, digits, _ or -)")
    if len(set(plants)) != len(plants):
        raise ValueError(f"results: plant names {plants} repeat (expected one Result per plant)")
    for result in results:
        n = len(result.time)
        if n == 0:
            raise ValueError(f"results[{result.plant}].time: empty (expected at least one sample)")
        fields = {"states": result.states, "inputs": result.inputs, "commanded": result.commanded,
                  "reference": result.reference, "slip_longitudinal": result.slip_longitudinal,
                  "slip_lateral": result.slip_lateral, "normal_force": result.normal_force,
                  "wheel_contact": result.wheel_contact, "disturbance": result.disturbance, "tilt": result.tilt,
                  "lift": result.lift}
        fields.update({f"signals[{name!r}]": value for name, value in result.signals.items()})
        for name, value in fields.items():
            if len(value) != n:
                raise ValueError(f"results[{result.plant}].{name}: {len(value)} rows (expected {n}, as time)")


def _log_reference_weights(rec: rr.RecordingStream, plant: str, reference: _Series, start: float, end: float) -> None:
    entity = f"/{plant}/{reference.entity}"
    rec.log(entity, _series_style(plant, reference), static=True)
    rec.send_columns(entity, indexes=_time_column([start, end]),
                     columns=rr.Scalars.columns(scalars=reference.values))


def _grid_spacing(extent: float) -> float:
    """A 1-2-5 grid spacing [m] giving about 6 to 15 lines over ``extent``."""
    raw = extent / 8.0
    magnitude = 10.0 ** math.floor(math.log10(raw))
    return next(step * magnitude for step in (1.0, 2.0, 5.0, 10.0) if step * magnitude >= raw)


def _log_top_view_axes(rec: rr.RecordingStream, plant: str,
                       extent: tuple[tuple[float, float], tuple[float, float]]) -> None:
    """A metre grid with labelled lines and a scale bar under one plant's top view (static, world
    coordinates below its y flip; the plants' copies coincide, so each subtree stays self-contained)."""
    (x_low, x_high), (y_low, y_high) = extent
    root = f"/{plant}/top_view/axes"
    step = _grid_spacing(max(x_high - x_low, y_high - y_low))
    xs = np.arange(math.ceil(x_low / step), math.floor(x_high / step) + 1) * step
    ys = np.arange(math.ceil(y_low / step), math.floor(y_high / step) + 1) * step
    lines = [[(x, y_low), (x, y_high)] for x in xs] + [[(x_low, y), (x_high, y)] for y in ys]
    rec.log(f"{root}/grid", rr.LineStrips2D(lines, colors=[_GRID_COLOUR], radii=rr.Radius.ui_points(0.5),
                                                     draw_order=1.0), static=True)
    inset = 0.02 * max(x_high - x_low, y_high - y_low)  # tick labels inside the view's bounds
    # x labels along the top edge, y labels along the left one: a label is drawn below its point.
    # A y label within the x labels' row at the top would overlap the x label of the left corner
    # ("x -3" over "y 3"): it is left out (its grid line stays).
    ys_labelled = [y for y in ys if y_high - y > 4 * inset]
    ticks = [(x, y_high - inset) for x in xs] + [(x_low + inset, y) for y in ys_labelled]
    labels = [f"x {x:g}" for x in xs] + [f"y {y:g}" for y in ys_labelled]
    rec.log(f"{root}/ticks", rr.Points2D(ticks, labels=labels, show_labels=True, colors=[_GRID_COLOUR],
                                                  radii=rr.Radius.ui_points(2.0), draw_order=2.0), static=True)
    bar = [(x_high - step - 2 * inset, y_low + 3 * inset)]
    bar.append((bar[0][0] + step, bar[0][1]))
    rec.log(f"{root}/scale", rr.LineStrips2D([bar], colors=[(240, 240, 240)], radii=rr.Radius.ui_points(2.5),
                                                      labels=[f"{step:g} m"], show_labels=True, draw_order=40.0),
            static=True)


def _time_column(times: np.ndarray) -> list[rr.TimeColumn]:
    return [rr.TimeColumn(TIMELINE, duration=np.asarray(times, dtype=float))]


def _axis_quaternions(angle: np.ndarray, axis: int) -> np.ndarray:
    """(N, 4) x, y, z, w quaternions of rotations by ``angle`` about coordinate ``axis``."""
    quaternions = np.zeros((len(angle), 4))
    quaternions[:, axis] = np.sin(angle / 2)
    quaternions[:, 3] = np.cos(angle / 2)
    return quaternions


def _log_run_info(rec: rr.RecordingStream, result: Result) -> None:
    rec.log(
        f"/{result.plant}",
        rr.AnyValues(controller=result.controller, dt=result.dt, control_period=result.control_period,
                     tracking_offset=result.tracking_offset, status=result.status, cause=result.cause,
                     end_time=result.end_time),
        static=True,
    )


def _log_robot_shape(rec: rr.RecordingStream, plant: str, tracking_offset: float, params: RobotParams,
                     colour: tuple[int, int, int]) -> None:
    """The robot's geometry, static in the robot and wheel frames, and the style of the target."""
    root = f"/{plant}/robot"
    r, b = params.wheel_radius, params.half_track
    solid = rr.components.FillMode.Solid
    body = rr.components.FillMode.MajorWireframe if plant in _WIREFRAME_PLANTS else solid
    rec.log(f"{root}/chassis", rr.Boxes3D(centers=[CHASSIS_CENTRE], half_sizes=[CHASSIS_HALF_SIZE], colors=[colour],
                                          fill_mode=body, radii=0.008), static=True)
    # The caster ball touches the floor whatever r is.
    rec.log(f"{root}/caster", rr.Ellipsoids3D(centers=[(CASTER_X, 0.0, -(r - CASTER_RADIUS))],
                                              half_sizes=[(CASTER_RADIUS,) * 3], colors=[(150, 150, 150)],
                                              fill_mode=solid), static=True)
    rec.log(f"{root}/markers", rr.Points3D([(0, 0, 0), (params.com_offset, 0, 0), (tracking_offset, 0, 0)],
                                           labels=["M", "G", "P"], radii=0.015,
                                           # one plant's labels: two sets on top of each other are unreadable
                                           show_labels=plant not in _WIREFRAME_PLANTS,
                                           colors=[(255, 255, 255), (0, 0, 0), _tracked_point_colour(colour)]),
            static=True)
    # A ring 1 m across on the floor around M: a scale in the 3D view, and the entity the camera follows
    # (the viewer frames a tracked entity by its size: the chassis alone would fill the view).
    ring = np.linspace(0.0, 2 * np.pi, 65)
    rec.log(f"{root}/{RING_ENTITY}", rr.LineStrips3D(
        [np.column_stack((RING_RADIUS * np.cos(ring), RING_RADIUS * np.sin(ring), np.full(ring.shape, -r)))],
        colors=[colour], radii=rr.Radius.ui_points(1.0), labels=[f"{2 * RING_RADIUS:g} m across"], show_labels=False), static=True)
    # Cylinders3D runs along z: a quarter turn about x lays it along the wheel axis y.
    tyre = rr.Cylinders3D(lengths=[2 * WHEEL_HALF_WIDTH], radii=[r], quaternions=[(np.sqrt(0.5), 0, 0, np.sqrt(0.5))],
                          colors=[(40, 40, 40)], fill_mode=solid)
    face = WHEEL_HALF_WIDTH + 0.002
    spokes = rr.LineStrips3D([[(-r, side * face, 0), (r, side * face, 0)] for side in (-1, 1)]
                             + [[(0, side * face, -r), (0, side * face, r)] for side in (-1, 1)],
                             colors=[(240, 240, 240)], radii=0.006)
    for wheel, side in _WHEELS:
        rec.log(f"{root}/{wheel}", rr.Transform3D(translation=(0.0, side * b, 0.0)), static=True)
        rec.log(f"{root}/{wheel}/spin", tyre, spokes, static=True)
    rec.log(f"/{plant}/reference/target", rr.Points3D.from_fields(radii=0.04, colors=[REFERENCE_COLOUR]),
            static=True)


def _log_robot_motion(rec: rr.RecordingStream, frames: Result, params: RobotParams) -> None:
    """The robot posed at the rows of ``frames``: M, the wheel angles and the target."""
    root = f"/{frames.plant}/robot"
    times = _time_column(frames.time)
    x, y, theta = frames.states[:, 0], frames.states[:, 1], frames.states[:, 2]
    # The planar pose of M; M sits on the axle, a wheel radius above the floor.
    rec.send_columns(root, indexes=times, columns=rr.Transform3D.columns(
        translation=np.column_stack((x, y, np.full_like(x, params.wheel_radius))),
        quaternion=_axis_quaternions(theta, 2)))
    for index, (wheel, _) in enumerate(_WHEELS):
        # A positive wheel angle rolls forward: a rotation about +y moves the top of the wheel to +x.
        spin = _axis_quaternions(frames.states[:, 3 + index], 1)
        rec.send_columns(f"{root}/{wheel}/spin", indexes=times, columns=rr.Transform3D.columns(quaternion=spin))
    reference = np.column_stack((frames.reference[:, :2], np.zeros(len(frames.time))))
    rec.send_columns(f"/{frames.plant}/reference/target", indexes=times,
                     columns=rr.Points3D.columns(positions=reference))


def _top_view_layers(colour: tuple[int, int, int]) -> tuple[tuple[str, str, tuple[int, int, int], float], ...]:
    """(path entity, marker entity, colour, marker radius [screen points]) of T, M and P in a top view."""
    return (("reference", "target", REFERENCE_COLOUR, _MARKER_POINTS), ("path_m", "m", colour, _MARKER_POINTS),
            ("path_p", "p", _tracked_point_colour(colour), 0.6 * _MARKER_POINTS))


def _tracked_point_colour(colour: tuple[int, int, int]) -> tuple[int, int, int]:
    """P, the tracked point, in a light shade of its plant's colour (M is the plant's colour itself)."""
    return tuple(int(c) for c in component_shades(colour, 3)[2])


def _log_top_view_style(rec: rr.RecordingStream, plant: str, colour: tuple[int, int, int]) -> None:
    """The top view's flip of y and the style of its markers."""
    root = f"/{plant}/top_view"
    rec.log(root, rr.Transform3D(scale=(1.0, -1.0, 1.0)), static=True)
    for _, marker_name, marker_colour, radius in _top_view_layers(colour):
        # Sizes in screen points: the markers stay visible whether the view shows 1 m or 100 m.
        rec.log(f"{root}/{marker_name}", rr.Points2D.from_fields(radii=rr.Radius.ui_points(radius),
                                                                 colors=[marker_colour]), static=True)


def _log_top_view_markers(rec: rr.RecordingStream, frames: Result) -> None:
    """Where T, M and P are at the rows of ``frames``, seen from above."""
    root = f"/{frames.plant}/top_view"
    times = _time_column(frames.time)
    for (_, marker_name, _, _), points in zip(_top_view_layers(REFERENCE_COLOUR),
                                              (frames.reference[:, :2], frames.states[:, :2], frames.tracked_point)):
        rec.send_columns(f"{root}/{marker_name}", indexes=times, columns=rr.Points2D.columns(positions=points))


def _log_drawn_paths(rec: rr.RecordingStream, plant: str, reference: np.ndarray, m: np.ndarray, p: np.ndarray,
                     colour: tuple[int, int, int]) -> None:
    """The paths of T (also on the 3D floor), M and P over the drawn frames, static."""
    floor = np.column_stack((reference, np.zeros(len(reference))))
    rec.log(f"/{plant}/reference/path", rr.LineStrips3D([floor], colors=[REFERENCE_COLOUR], radii=0.01), static=True)
    for (path_name, _, path_colour, _), points in zip(_top_view_layers(colour), (reference, m, p)):
        rec.log(f"/{plant}/top_view/{path_name}",
                rr.LineStrips2D([points], colors=[path_colour], radii=rr.Radius.ui_points(1.0)), static=True)


def _patch_colours(terrain: Terrain, alpha: int) -> np.ndarray:
    """(n, 4) RGBA of the patches: ice blue at friction 0 to ground brown at friction >= 1."""
    grip = np.array([min(patch.friction, 1.0) for patch in terrain.patches])[:, None]
    rgb = np.rint((1.0 - grip) * _ICE_COLOUR + grip * _GRIP_COLOUR)
    return np.column_stack((rgb, np.full(len(rgb), alpha))).astype(np.uint8)


def _patch_extents(terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) centres and half sizes of the patches in the floor plane [m]."""
    ranges = np.array([(patch.x_range, patch.y_range) for patch in terrain.patches], dtype=float)  # (n, 2, 2)
    return ranges.mean(axis=2), 0.5 * (ranges[:, :, 1] - ranges[:, :, 0])


def _patch_labels(terrain: Terrain) -> list[str]:
    return [f"mu = {patch.friction:g}" for patch in terrain.patches]


def _downhill(terrain: Terrain) -> tuple[np.ndarray, str] | None:
    """Unit vector of steepest descent in the floor plane and its label; None on level ground."""
    slope = terrain.slope
    if slope.angle == 0.0:
        return None
    # The direction the plants accelerate in: along the heading, against it for a negative angle.
    in_plane = slope.downhill_acceleration()
    label = (f"downhill, slope {np.degrees(abs(slope.angle)):.2f} deg "
             "(floor frame drawn level, arrow: in-plane gravity)")
    return in_plane / np.linalg.norm(in_plane), label


def _log_terrain(rec: rr.RecordingStream, terrain: Terrain) -> None:
    """The terrain in the 3D scene: a summary, translucent patch slabs and the downhill arrow."""
    rec.log("/terrain", rr.AnyValues(floor_friction=terrain.floor_friction,
                                     wheel_friction_right=terrain.wheel_friction[0],
                                     wheel_friction_left=terrain.wheel_friction[1],
                                     slope_angle=terrain.slope.angle,
                                     downhill_heading=terrain.slope.downhill_heading), static=True)
    if terrain.patches:
        centres, half_sizes = _patch_extents(terrain)
        count = len(terrain.patches)
        tops = PATCH_THICKNESS * (count - np.arange(count)) / count
        rec.log("/terrain/patches", rr.Boxes3D(
            centers=np.column_stack((centres, 0.5 * tops)), half_sizes=np.column_stack((half_sizes, 0.5 * tops)),
            colors=_patch_colours(terrain, _PATCH_ALPHA_3D), fill_mode=rr.components.FillMode.Solid,
            labels=_patch_labels(terrain), show_labels=True), static=True)
    downhill = _downhill(terrain)
    if downhill is not None:
        direction, label = downhill
        rec.log("/terrain/downhill", rr.Arrows3D(
            origins=[(0.0, 0.0, PATCH_THICKNESS)], vectors=[(*(DOWNHILL_ARROW_LENGTH * direction), 0.0)],
            colors=[_DOWNHILL_COLOUR], radii=0.01, labels=[label], show_labels=True), static=True)


def _log_terrain_top_view(rec: rr.RecordingStream, plant: str, terrain: Terrain) -> None:
    """The patches (outlined rectangles) and the downhill arrow below one plant's top view."""
    root = f"/{plant}/top_view/terrain"
    if terrain.patches:
        centres, half_sizes = _patch_extents(terrain)
        rec.log(f"{root}/patches", rr.Boxes2D(
            centers=centres, half_sizes=half_sizes, colors=_patch_colours(terrain, _PATCH_ALPHA_2D),
            labels=_patch_labels(terrain), show_labels=True, draw_order=_PATCH_DRAW_ORDER), static=True)
    downhill = _downhill(terrain)
    if downhill is not None:
        direction, label = downhill
        rec.log(f"{root}/downhill", rr.Arrows2D(
            origins=[(0.0, 0.0)], vectors=[DOWNHILL_ARROW_LENGTH * direction], colors=[_DOWNHILL_COLOUR],
            radii=0.01, labels=[label], show_labels=True, draw_order=_PATCH_DRAW_ORDER), static=True)


def _log_status(rec: rr.RecordingStream, result: Result) -> None:
    """How a run that did not complete ended, at its end time: ERROR (WARN for an interruption)."""
    level = rr.TextLogLevel.ERROR if result.status in (DIVERGED, FAILED) else rr.TextLogLevel.WARN
    text = (f"{result.plant}: {result.status} at {result.end_time:.3f} s "
            f"({result.error or result.cause or 'no cause given'})")
    rec.send_columns(f"/{result.plant}/status", indexes=_time_column([result.end_time]),
                     columns=rr.TextLog.columns(text=[text], level=[level]))


def _log_completed(rec: rr.RecordingStream, plant: str, end_time: float,
                   headline: tuple[float, float, float | None] | None) -> None:
    """A completed run's line in the status panel (INFO at its end time), with the headline numbers of
    ``log_metrics`` (the summary's, full rate) when given: the panel is never an empty table."""
    # Short enough for a narrow status pane (about 80 characters): the plant and how it ended first.
    text = f"{plant}: completed at {end_time:.3f} s"
    if headline is not None:
        after, rms_error, max_error = headline
        if math.isfinite(rms_error):
            largest = f", max {max_error * 1e3:.3g}" if max_error is not None and math.isfinite(max_error) else ""
            text += f"; P error over [{after:g}, {end_time:g}] s: RMS {rms_error * 1e3:.3g}{largest} mm"
    rec.send_columns(f"/{plant}/status", indexes=_time_column([end_time]),
                     columns=rr.TextLog.columns(text=[text], level=[rr.TextLogLevel.INFO]))
