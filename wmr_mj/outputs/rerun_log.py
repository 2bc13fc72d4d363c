"""Write closed-loop runs to one Rerun recording (``.rrd``) with an embedded dashboard blueprint.

Everything is logged once, at the end of a run, in columns (``send_columns``: about 100x faster
than one ``log`` call per sample) on the timeline ``sim_time`` (a duration, seconds). Entity tree,
one subtree per plant (``<p>`` is ``Result.plant``, e.g. ``mujoco`` or ``analytic``)::

    /                               ViewCoordinates RIGHT_HAND_Z_UP (world: x, y on the floor)
    /terrain                        AnyValues: floor and wheel friction, slope (only with a terrain)
    /terrain/patches                Boxes3D (static): friction patches, translucent, labelled "mu = ..."
    /terrain/downhill               Arrows3D (static): downhill direction, only on a slope
    /<p>                            AnyValues: controller, dt, control period, L, status, cause
    /<p>/robot                      Transform3D over time: M at (x, y, r), yaw theta
    /<p>/robot/chassis, caster      Boxes3D, Ellipsoids3D (static, robot frame at M)
    /<p>/robot/markers              Points3D M, G (a ahead) and the tracked point P (L ahead)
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
    /<p>/tracking/position_error    Scalars |p_T - p_P| (``Result.position_error``)
    /<p>/torques/applied, commanded, disturbance    Scalars (right, left) [N m]
    /<p>/slip/longitudinal, lateral                 Scalars [m/s]
    /<p>/contact/normal_force, wheel_contact        Scalars
    /<p>/signals/<name>             Scalars, one series per component of each controller signal
    /<p>/estimation/true_pose, true_velocity, position_error   Scalars beside the signals
                                    estimated_pose, estimated_velocity of a run under sensing
    /<p>/top_view/path_estimated    LineStrips2D (static): the path of M the controller believed
    /<p>/status                     TextLog at the end time if the run did not complete

A slope is drawn as an arrow, not as a tilted floor: both plants report poses in floor-plane
coordinates, the MuJoCo plant keeps its floor at z = 0 and tilts gravity, the analytic plant applies
the in-plane part of gravity; so the floor is drawn level and the logged poses need no transform.

Series that are NaN throughout (a plant that does not model them) are not logged. The 3D pose,
the moving markers and the drawn paths are decimated to ``pose_rate`` (100 Hz by default, every
10th step at 1 ms, always keeping the last finite sample); the time series are logged at full rate
unless ``series_stride`` > 1, so metrics computed from the file equal those of the ``Result``.
Cost of a 60 s run at 1 ms on two plants: ~0.6 s and ~66 MB (8 bytes per scalar plus ~14 bytes per
entity and row; see docs/rerun.md).
"""

from __future__ import annotations

import os
import re
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from wmr_mj.outputs.atomic import atomic_path
from wmr_mj.params import RobotParams
from wmr_mj.run.result import COMPLETED, DIVERGED, Result
from wmr_mj.plants.terrain import Terrain

TIMELINE = "sim_time"
DEFAULT_POSE_RATE = 100.0  # [Hz] of the decimated 3D pose: smooth playback, 1/10 of the 1 ms rows

# Visual-only robot shape in the frame of M (x forward, y left, z up), the visual geoms of
# models/wmr.xml (chassis_visual, caster_visual, wheel_*_visual); b, r and a come from RobotParams.
CHASSIS_CENTRE = (0.15, 0.0, 0.02)
CHASSIS_HALF_SIZE = (0.35, 0.24, 0.03)
CASTER_X = 0.45
CASTER_RADIUS = 0.03
WHEEL_HALF_WIDTH = 0.025

# Dashboard tabs, in order, and the panel of each known controller signal: (tab, plot title).
TABS = ("tracking", "torques", "learning", "observer", "slip & contact", "estimation", "controller")
SIGNAL_PANELS = {
    "e_p": ("tracking", "e_p (robot frame)"),
    "zeta": ("tracking", "zeta"),
    "kappa_det": ("tracking", "det kappa"),
    "critic_weights": ("learning", "critic weights W1"),
    "actor_weights": ("learning", "actor weights W2"),
    "bellman_residual": ("learning", "Bellman residual e1 (27)"),
    "probe_signal": ("learning", "probing signal"),
    "d_hat": ("observer", "d_hat vs d"),
    "d_true": ("observer", "d_hat vs d"),
    "estimated_pose": ("estimation", "pose: estimate vs truth"),
    "estimated_velocity": ("estimation", "velocity: estimate vs truth"),
    "estimate_covariance": ("estimation", "EKF covariance"),
}
OTHER_SIGNALS_TAB = "controller"

_PLANT_COLOURS = ((40, 110, 220), (235, 130, 30), (40, 170, 90), (200, 50, 160))
_REFERENCE_COLOUR = (200, 30, 30)
_TRACKED_POINT_COLOUR = (255, 200, 0)
_ESTIMATE_COLOUR = (150, 150, 150)
_NAME = re.compile(r"[A-Za-z0-9_\-]+")
_WHEELS = (("wheel_right", -1.0), ("wheel_left", 1.0))

# Terrain drawing. Patch colours run from ice (friction 0) to dry ground (friction >= 1).
_ICE_COLOUR = np.array((150, 200, 255))
_GRIP_COLOUR = np.array((190, 150, 90))
_PATCH_ALPHA_3D = 90  # translucent: the robot's wheels stay visible on the patch
_PATCH_ALPHA_2D = 220  # a 2D box is an outline only
# Height of the top of the first patch [m]; later ones are lower, so where patches overlap the one
# drawn on top is the first listed, the one that wins (wmr_mj.plants.terrain.Terrain).
PATCH_THICKNESS = 0.002
_PATCH_DRAW_ORDER = 5.0  # below the paths (LineStrips2D default 20) and markers (Points2D 30)
DOWNHILL_ARROW_LENGTH = 1.0  # [m], drawn from the world origin
_DOWNHILL_COLOUR = (150, 40, 160)


FLUSH_TIMEOUT = 120.0  # [s] a 300 s two-plant recording flushes in a few seconds

@dataclass(frozen=True)
class _Series:
    """One logged time series: ``values`` (N, k) at ``/<plant>/<entity>``, shown in ``panel``."""

    entity: str
    values: np.ndarray
    labels: tuple[str, ...]
    panel: tuple[str, str]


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
) -> None:
    """Write ``results`` (one per plant) straight to ``path``, a single ``.rrd`` with an embedded blueprint.

    ``write_recording`` wraps it in an atomic write; call this one to write into a temporary file of
    your own (``wmr_mj.outputs.summary`` renames a recording and its summary together). No viewer is
    spawned; open the file with ``rerun FILE.rrd``.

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
        1 (the default) logs every row, so metrics computed from the file equal the Result's.
    terrain : the ground the runs drove on (e.g. ``Scenario.terrain``), or None to draw none.
        Its friction patches are drawn (static) in the 3D view and in every plant's top view,
        labelled with their friction; a non-zero slope as an arrow pointing downhill.

    Raises
    ------
    ValueError
        For no results, duplicate or unusable plant names, series whose length differs from
        ``time``, a non-positive ``pose_rate``, ``series_stride`` < 1 or a ``terrain`` that is
        not a ``Terrain``.
    RuntimeError
        If Rerun logging is switched off (environment variable ``RERUN=off``).
    """
    path = Path(path)
    results = list(results)
    _check_arguments(results, pose_rate, series_stride)
    if terrain is not None and not isinstance(terrain, Terrain):
        raise ValueError(f"terrain = {terrain!r}: expected a wmr_mj.plants.terrain.Terrain or None")
    series = {result.plant: _time_series(result) for result in results}
    blueprint = _blueprint([result.plant for result in results], series, terrain is not None)

    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    if not rec.is_enabled():
        raise RuntimeError(f"Rerun logging is disabled (RERUN={os.environ.get('RERUN')}): {path} not written")
    # Only sim_time: the wall-clock and tick timelines would make files differ between runs.
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    try:
        rec.save(path, default_blueprint=blueprint)
        rec.send_recording_name(recording_name or path.stem)
        rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if terrain is not None:
            _log_terrain(rec, terrain)
        for index, result in enumerate(results):
            colour = _PLANT_COLOURS[index % len(_PLANT_COLOURS)]
            pose_rows = _drawable_rows(result, max(1, int(round(1.0 / (pose_rate * result.dt)))))
            _log_run_info(rec, result)
            _log_robot(rec, result, params, pose_rows, colour)
            _log_top_view(rec, result, pose_rows, colour)
            if terrain is not None:
                _log_terrain_top_view(rec, result.plant, terrain)
            _log_time_series(rec, result, series[result.plant], _every(len(result.time), series_stride))
            _log_status(rec, result)
        # A bounded wait: when the file sink fails (a full disk), Rerun 0.41's flush sometimes never
        # returns (1 run in 6 here); past the timeout it raises, like the failure itself.
        rec.flush(timeout_sec=FLUSH_TIMEOUT)
    finally:
        # Close the file before the caller renames it (or removes it after a failure).
        rec.disconnect()


def read_series(
    path: str | os.PathLike, entity: str, component: str = "Scalars:scalars"
) -> tuple[np.ndarray, np.ndarray]:
    """Read one time-indexed component back from a recording, e.g. to recompute metrics from it.

    Parameters
    ----------
    path : an ``.rrd`` file.
    entity : full entity path, e.g. ``"/mujoco/tracking/position_error"``.
    component : component column, e.g. ``"Scalars:scalars"`` or ``"Transform3D:translation"``.

    Returns
    -------
    times : (N,) ``sim_time`` [s], ascending (a long series is stored in several chunks).
    values : (N, k) float values, one row per time.

    Raises
    ------
    ValueError
        If the file holds no temporal ``component`` at ``entity``.
    """
    stream = RrdReader(path).stream().filter(content=entity, is_static=False, components=component)
    batches = [chunk.to_record_batch() for chunk in stream.to_chunks()]
    batches = [b for b in batches if b.num_rows and TIMELINE in b.schema.names]
    if not batches:
        raise ValueError(f"entity = {entity!r}: {path} holds no {component} on {TIMELINE} there")
    times = np.concatenate([b.column(TIMELINE).cast("int64").to_numpy() for b in batches]) * 1e-9
    values = [row for b in batches for row in b.column(component).to_pylist()]
    order = np.argsort(times, kind="stable")
    return times[order], np.array([values[i] for i in order], dtype=float).reshape(len(times), -1)


def _check_arguments(results: list[Result], pose_rate: float, series_stride: int) -> None:
    if not results:
        raise ValueError("results: expected at least one Result")
    if not (np.isfinite(pose_rate) and pose_rate > 0):
        raise ValueError(f"pose_rate = {pose_rate!r}: expected a positive rate in Hz")
    if isinstance(series_stride, bool) or not isinstance(series_stride, (int, np.integer)) or series_stride < 1:
        raise ValueError(f"series_stride = {series_stride!r}: expected a whole number >= 1")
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
                  "wheel_contact": result.wheel_contact, "disturbance": result.disturbance}
        fields.update({f"signals[{name!r}]": value for name, value in result.signals.items()})
        for name, value in fields.items():
            if len(value) != n:
                raise ValueError(f"results[{result.plant}].{name}: {len(value)} rows (expected {n}, as time)")


def _time_series(result: Result) -> list[_Series]:
    """Every time series of ``result`` with its entity path below the plant root and its panel."""
    def wheels(quantity: str) -> tuple[str, str]:
        return (f"{quantity} right", f"{quantity} left")

    slip_contact = "slip & contact"
    base = [
        _Series("tracking/position_error", result.position_error[:, None], ("position error",),
                ("tracking", "position error")),
        _Series("torques/applied", result.inputs, wheels("applied"), ("torques", "wheel torque")),
        _Series("torques/commanded", result.commanded, wheels("commanded"), ("torques", "wheel torque")),
        _Series("torques/disturbance", result.disturbance, wheels("tau_d"),
                ("torques", "input disturbance tau_d (4)")),
        _Series("slip/longitudinal", result.slip_longitudinal, wheels("longitudinal"),
                (slip_contact, "longitudinal slip")),
        _Series("slip/lateral", result.slip_lateral[:, None], ("lateral",), (slip_contact, "lateral slip")),
        _Series("contact/normal_force", result.normal_force, wheels("normal"), (slip_contact, "normal force")),
        _Series("contact/wheel_contact", result.wheel_contact, wheels("contact"), (slip_contact, "wheel contact")),
    ]
    estimated = result.signals.get("estimated_pose")
    if estimated is not None:
        estimation = "estimation"
        pose_labels, velocity_labels = ("true x", "true y", "true theta"), ("true x'", "true y'", "true theta'")
        error = np.linalg.norm(estimated[:, :2] - result.pose[:, :2], axis=1)[:, None]
        base += [
            _Series("estimation/true_pose", result.pose, pose_labels, (estimation, "pose: estimate vs truth")),
            _Series("estimation/true_velocity", result.velocity, velocity_labels,
                    (estimation, "velocity: estimate vs truth")),
            _Series("estimation/position_error", error, ("|estimated M - true M|",), (estimation, "estimation error")),
        ]
    signals = []
    for name, values in result.signals.items():
        values = np.asarray(values, dtype=float).reshape(len(result.time), -1)
        labels = (name,) if values.shape[1] == 1 else tuple(f"{name}[{i}]" for i in range(values.shape[1]))
        panel = SIGNAL_PANELS.get(name, (OTHER_SIGNALS_TAB, name))
        signals.append(_Series(f"signals/{name}", values, labels, panel))
    # A series that is NaN throughout is one the plant (or controller) does not model.
    return [s for s in base + signals if s.values.size and not np.all(np.isnan(s.values))]


def _blueprint(plants: list[str], series: dict[str, list[_Series]], with_terrain: bool) -> rrb.Blueprint:
    """The dashboard: 3D and top view on the left, the time-series tabs on the right."""
    panels: dict[str, dict[str, list[str]]] = {tab: {} for tab in TABS}
    for plant in plants:
        for s in series[plant]:
            tab, title = s.panel
            panels[tab].setdefault(title, []).append(f"/{plant}/{s.entity}")
    tabs = [
        rrb.Vertical(*(rrb.TimeSeriesView(name=title, contents=entities) for title, entities in plots.items()),
                     name=tab)
        for tab, plots in panels.items() if plots
    ]
    scene = rrb.Spatial3DView(
        name="robots 3D", origin="/",
        contents=["/"] + [f"/{p}/robot/**" for p in plants] + [f"/{p}/reference/**" for p in plants]
        + (["/terrain/**"] if with_terrain else []),
    )
    top_view = rrb.Spatial2DView(name="top view (x right, y up)", origin="/",
                                 contents=[f"/{p}/top_view/**" for p in plants])
    status = rrb.TextLogView(name="status", contents=[f"/{p}/status" for p in plants])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, top_view, row_shares=[3, 2]),
            rrb.Vertical(rrb.Tabs(*tabs), status, row_shares=[6, 1]),
            column_shares=[1, 1],
        ),
        collapse_panels=True,
    )


def _every(n: int, stride: int) -> np.ndarray:
    """Indices of every ``stride``-th of ``n`` >= 1 rows, always including the first and the last."""
    rows = np.arange(0, n, stride)
    return rows if rows[-1] == n - 1 else np.append(rows, n - 1)


def _drawable_rows(result: Result, stride: int) -> np.ndarray:
    """Every ``stride``-th row whose pose and target are finite, and the last such row.

    A run that diverged on a non-finite state ends with a NaN row; drawing it would blank the views.
    """
    drawable = np.isfinite(result.states[:, :5]).all(axis=1) & np.isfinite(result.reference[:, :2]).all(axis=1)
    finite = np.flatnonzero(drawable)
    return finite[_every(len(finite), stride)] if finite.size else finite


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


def _log_robot(rec: rr.RecordingStream, result: Result, params: RobotParams, rows: np.ndarray,
               colour: tuple[int, int, int]) -> None:
    """The robot posed over time (decimated), its geometry static in the robot and wheel frames."""
    root = f"/{result.plant}/robot"
    r, b = params.wheel_radius, params.half_track
    times = result.time[rows]
    x, y, theta = result.states[rows, 0], result.states[rows, 1], result.states[rows, 2]
    # The planar pose of M; M sits on the axle, a wheel radius above the floor.
    rec.send_columns(root, indexes=_time_column(times), columns=rr.Transform3D.columns(
        translation=np.column_stack((x, y, np.full_like(x, r))), quaternion=_axis_quaternions(theta, 2)))
    solid = rr.components.FillMode.Solid
    rec.log(f"{root}/chassis", rr.Boxes3D(centers=[CHASSIS_CENTRE], half_sizes=[CHASSIS_HALF_SIZE], colors=[colour],
                                          fill_mode=solid), static=True)
    # The caster ball touches the floor whatever r is.
    rec.log(f"{root}/caster", rr.Ellipsoids3D(centers=[(CASTER_X, 0.0, -(r - CASTER_RADIUS))],
                                              half_sizes=[(CASTER_RADIUS,) * 3], colors=[(150, 150, 150)],
                                              fill_mode=solid), static=True)
    rec.log(f"{root}/markers", rr.Points3D([(0, 0, 0), (params.com_offset, 0, 0), (result.tracking_offset, 0, 0)],
                                           labels=["M", "G", "P"], radii=0.015,
                                           colors=[(255, 255, 255), (0, 0, 0), _TRACKED_POINT_COLOUR]), static=True)
    # Cylinders3D runs along z: a quarter turn about x lays it along the wheel axis y.
    tyre = rr.Cylinders3D(lengths=[2 * WHEEL_HALF_WIDTH], radii=[r], quaternions=[(np.sqrt(0.5), 0, 0, np.sqrt(0.5))],
                          colors=[(40, 40, 40)], fill_mode=solid)
    face = WHEEL_HALF_WIDTH + 0.002
    spokes = rr.LineStrips3D([[(-r, side * face, 0), (r, side * face, 0)] for side in (-1, 1)]
                             + [[(0, side * face, -r), (0, side * face, r)] for side in (-1, 1)],
                             colors=[(240, 240, 240)], radii=0.006)
    for index, (wheel, side) in enumerate(_WHEELS):
        rec.log(f"{root}/{wheel}", rr.Transform3D(translation=(0.0, side * b, 0.0)), static=True)
        # A positive wheel angle rolls forward: a rotation about +y moves the top of the wheel to +x.
        spin = _axis_quaternions(result.states[rows, 3 + index], 1)
        rec.send_columns(f"{root}/{wheel}/spin", indexes=_time_column(times),
                         columns=rr.Transform3D.columns(quaternion=spin))
        rec.log(f"{root}/{wheel}/spin", tyre, spokes, static=True)

    reference = np.column_stack((result.reference[rows, :2], np.zeros(len(rows))))
    rec.log(f"/{result.plant}/reference/path", rr.LineStrips3D([reference], colors=[_REFERENCE_COLOUR], radii=0.01),
            static=True)
    rec.send_columns(f"/{result.plant}/reference/target", indexes=_time_column(times),
                     columns=rr.Points3D.columns(positions=reference))
    rec.log(f"/{result.plant}/reference/target", rr.Points3D.from_fields(radii=0.04, colors=[_REFERENCE_COLOUR]),
            static=True)


def _log_top_view(rec: rr.RecordingStream, result: Result, rows: np.ndarray, colour: tuple[int, int, int]) -> None:
    """Paths of T, M and P seen from above, and where each is at every (decimated) instant."""
    root = f"/{result.plant}/top_view"
    rec.log(root, rr.Transform3D(scale=(1.0, -1.0, 1.0)), static=True)
    times = result.time[rows]
    tracked = result.tracked_point[rows]
    m = result.states[rows, :2]
    reference = result.reference[rows, :2]
    for path_name, marker_name, points, path_colour, radius in (
        ("reference", "target", reference, _REFERENCE_COLOUR, 0.04),
        ("path_m", "m", m, colour, 0.03),
        ("path_p", "p", tracked, _TRACKED_POINT_COLOUR, 0.03),
    ):
        rec.log(f"{root}/{path_name}", rr.LineStrips2D([points], colors=[path_colour], radii=0.01), static=True)
        rec.send_columns(f"{root}/{marker_name}", indexes=_time_column(times),
                         columns=rr.Points2D.columns(positions=points))
        rec.log(f"{root}/{marker_name}", rr.Points2D.from_fields(radii=radius, colors=[path_colour]), static=True)
    estimated = result.signals.get("estimated_pose")
    if estimated is not None:
        believed = estimated[rows, :2]
        believed = believed[np.isfinite(believed).all(axis=1)]
        rec.log(f"{root}/path_estimated", rr.LineStrips2D([believed], colors=[_ESTIMATE_COLOUR], radii=0.008,
                                                          labels=["estimated M"]), static=True)


def _log_time_series(rec: rr.RecordingStream, result: Result, series: list[_Series], rows: np.ndarray) -> None:
    time_column = _time_column(result.time[rows])
    for s in series:
        entity = f"/{result.plant}/{s.entity}"
        rec.log(entity, rr.SeriesLines(names=[f"{result.plant} {label}" for label in s.labels]), static=True)
        rec.send_columns(entity, indexes=time_column, columns=rr.Scalars.columns(scalars=s.values[rows]))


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
             "(floor drawn level: the plants tilt gravity)")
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
    if result.status == COMPLETED:
        return
    level = rr.TextLogLevel.ERROR if result.status == DIVERGED else rr.TextLogLevel.WARN
    text = f"{result.plant}: {result.status} at t = {result.end_time:.3f} s ({result.cause or 'no cause given'})"
    rec.send_columns(f"/{result.plant}/status", indexes=_time_column([result.end_time]),
                     columns=rr.TextLog.columns(text=[text], level=[level]))
