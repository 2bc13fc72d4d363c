"""The dashboard of a recording: its tabs and plots, the entity and panel of every time series, and
the colours of the plants, the reference and the truth (the report's figures use the same).

``dashboard`` is the blueprint ``wmr_mj.outputs.recording.writer`` embeds in every ``.rrd``; the
entity tree it shows is described there.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from wmr_mj.run.result import Result

TIMELINE = "sim_time"
RING_ENTITY = "ring"

# Dashboard tabs, in order, and the panel of each known controller signal: (tab, plot title).
TABS = ("tracking", "torques", "learning", "observer", "slip & contact", "estimation", "controller")
SIGNAL_PANELS = {
    "e_p": ("tracking", "e_p (robot frame)"),
    "zeta": ("tracking", "zeta"),
    "kappa_det": ("tracking", "det kappa"),
    "critic_weights": ("learning", "critic weights W1"),
    "actor_weights": ("learning", "actor weights W2"),
    "bellman_residual": ("learning", "Bellman residual e1 (27)"),
    "probe": ("learning", "probing signal"),
    "d_hat": ("observer", "d_hat vs d"),
    "d_true": ("observer", "d_hat vs d"),
    "estimated_pose": ("estimation", "pose: estimate vs truth"),
    "estimated_velocity": ("estimation", "velocity: estimate vs truth"),
    "estimate_covariance": ("estimation", "EKF covariance"),
}
OTHER_SIGNALS_TAB = "controller"

# One colour per plant in every view and plot (the report's figures use the same), the reference a third.
PLANT_COLOURS = {"mujoco": (40, 110, 220), "analytic": (235, 130, 30)}
_OTHER_PLANT_COLOURS = ((40, 170, 90), (200, 50, 160))
REFERENCE_COLOUR = (200, 30, 30)
# Names of the components of known signals: the error coordinates of eqs (5), (12) (e = R(theta) (p_T - p_P),
# e1 ahead, e2 to the left) and the 9 terms of the paper's basis (controllers.basis.paper_basis).
_WHEEL_COMPONENTS = ("right", "left")
_ZETA_COMPONENTS = ("z1a = e1", "z1b = e2", "z2a = e1' + lam e1", "z2b = e2' + lam e2")
_BASIS_TERMS = ("z1a^2", "z1a*z2a", "z1a*z2b", "z1b^2", "z1b*z2a", "z1b*z2b", "z2a^2", "z2a*z2b", "z2b^2")
SIGNAL_COMPONENTS = {
    "zeta": _ZETA_COMPONENTS,
    "e_p": ("e1 (ahead)", "e2 (left)"),
    "critic_weights": _BASIS_TERMS,
    "actor_weights": _BASIS_TERMS,
    "d_hat": ("z2a row", "z2b row"),
    "d_true": ("z2a row", "z2b row"),
    "u_r": _WHEEL_COMPONENTS, "u_d": _WHEEL_COMPONENTS, "probe": _WHEEL_COMPONENTS, "torque": _WHEEL_COMPONENTS,
    "wheel_rate_command": _WHEEL_COMPONENTS, "rate_integral": _WHEEL_COMPONENTS,
    "velocity_command": ("v", "w"),
}
# Series that are a true value an estimate is compared with, or a command the applied value follows:
# drawn thinner, the true lumped d in grey (red shades would blend with the orange of a plant).
REFERENCE_WEIGHTS_ENTITY = "learning/reference_weights"
_TRUTH_SERIES = frozenset({"signals/d_true"})
_COMMAND_SERIES = frozenset({"torques/commanded"})
_TRUTH_COLOUR = (200, 200, 200)


@dataclass(frozen=True)
class _Series:
    """One logged time series: ``values`` (N, k) at ``/<plant>/<entity>``, shown in ``panel``."""

    entity: str
    values: np.ndarray
    labels: tuple[str, ...]
    panel: tuple[str, str]


def plant_colour(plant: str) -> tuple[int, int, int]:
    """RGB of ``plant``: fixed for the known plants, for others one drawn from the name (stable across files)."""
    return PLANT_COLOURS.get(plant, _OTHER_PLANT_COLOURS[zlib.crc32(plant.encode()) % len(_OTHER_PLANT_COLOURS)])


def component_shades(colour: tuple[int, int, int], count: int) -> np.ndarray:
    """(count, 3) shades of ``colour``, darker to lighter: the components of one plant keep its hue."""
    base = np.asarray(colour, dtype=float)
    mix = np.linspace(-0.45, 0.45, count)[:, None] if count > 1 else np.zeros((1, 1))
    shades = np.where(mix < 0, base * (1 + mix), base + (255 - base) * mix)
    return np.rint(np.clip(shades, 0, 255)).astype(np.uint8)


@dataclass(frozen=True)
class _Overview:
    """What the blueprint needs of one plant's run: the times of the plotted values (a ``Result``'s,
    or the writer's blocks), the end time, where M starts and the bounds of the drawn paths (or None)."""

    plant: str
    time: np.ndarray
    end_time: float
    first_pose: tuple[float, float]
    bounds: tuple[np.ndarray, np.ndarray] | None


def _path_overview(*paths: np.ndarray) -> tuple[tuple[float, float], tuple[np.ndarray, np.ndarray] | None]:
    """First pose of M (the second path; the origin if none) and the (low, high) corners of ``paths`` (N, 2)."""
    m = paths[1]
    first = (float(m[0, 0]), float(m[0, 1])) if len(m) else (0.0, 0.0)
    points = np.vstack(paths)
    return first, ((points.min(axis=0), points.max(axis=0)) if len(points) else None)


def _result_overview(result: Result) -> _Overview:
    drawable = np.isfinite(result.states[:, :5]).all(axis=1) & np.isfinite(result.reference[:, :2]).all(axis=1)
    return _Overview(result.plant, result.time, float(result.time[-1]),
                     *_path_overview(result.reference[drawable, :2], result.states[drawable, :2],
                                     result.tracked_point[drawable]))


def _time_series(result: Result, keep: Collection[str] = ()) -> list[_Series]:
    """Every time series of ``result`` with its entity path below the plant root and its panel.

    Series that are NaN throughout are left out unless their entity is in ``keep`` (logged from an
    earlier chunk: here NaN is a gap).
    """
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
        _Series("contact/lift", result.lift, wheels("lift"),
                (slip_contact, "wheel lift: 0 on the floor, 1 tipping, 2 hopping")),
        _Series("contact/tilt", result.tilt, ("roll", "pitch"), (slip_contact, "chassis tilt [rad]")),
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
        labels = _component_labels(name, values.shape[1])
        panel = SIGNAL_PANELS.get(name, (OTHER_SIGNALS_TAB, name))
        signals.append(_Series(f"signals/{name}", values, labels, panel))
    # A series that is NaN throughout is one the plant (or controller) does not model.
    return [s for s in base + signals
            if s.values.size and (s.entity in keep or not np.all(np.isnan(s.values)))]


def _component_labels(name: str, count: int) -> tuple[str, ...]:
    """``name`` alone, ``name <component>`` for a known signal of the expected size, else ``name[i]``."""
    if count == 1:
        return (name,)
    known = SIGNAL_COMPONENTS.get(name, ())
    if len(known) == count:
        return tuple(f"{name} {component}" for component in known)
    return tuple(f"{name}[{i}]" for i in range(count))


def _series_style(plant: str, s: _Series) -> rr.SeriesLines:
    """The plant's shades (grey ones for a true value), named with the plant."""
    colour = (_TRUTH_COLOUR if s.entity in _TRUTH_SERIES else REFERENCE_COLOUR if s.entity == REFERENCE_WEIGHTS_ENTITY
              else plant_colour(plant))
    thin = s.entity in _TRUTH_SERIES or s.entity in _COMMAND_SERIES or s.entity == REFERENCE_WEIGHTS_ENTITY
    return rr.SeriesLines(names=[f"{plant} {label}" for label in s.labels],
                          colors=component_shades(colour, len(s.labels)), widths=1.0 if thin else 1.75)


def dashboard(results: Sequence[Result], with_terrain: bool = False, active_tab: str | None = None,
              at_end: bool = False, reference_weights: np.ndarray | None = None) -> rrb.Blueprint:
    """The blueprint ``save_recording`` embeds for ``results`` (with the same ``terrain is not None``
    and ``reference_weights``); ``active_tab`` and ``at_end`` (time cursor at the end) pick what a
    viewer opened on it shows first, e.g. for screenshots."""
    results = list(results)
    return _blueprint([_result_overview(r) for r in results], {r.plant: _time_series(r) for r in results},
                      with_terrain, active_tab, at_end, _reference_weight_series(results, reference_weights))


def _reference_weight_series(results: Sequence[Result], weights: np.ndarray | None) -> dict[str, _Series]:
    """Per plant with weight signals of the same size: the reference weights as a two-row series."""
    if weights is None:
        return {}
    weights = np.asarray(weights, dtype=float).reshape(-1)
    terms = _BASIS_TERMS if weights.size == len(_BASIS_TERMS) else tuple(f"[{i}]" for i in range(weights.size))
    labels = tuple(f"LQR W* {term}" for term in terms)
    return {r.plant: _Series(REFERENCE_WEIGHTS_ENTITY, np.vstack((weights, weights)), labels,
                             ("learning", "critic weights W1"))
            for r in results if np.shape(r.signals.get("critic_weights", ()))[1:] == weights.shape}


def _blueprint(results: list[_Overview], series: dict[str, list[_Series]], with_terrain: bool,
               active_tab: str | None = None, at_end: bool = False,
               references: dict[str, _Series] | None = None) -> rrb.Blueprint:
    """The dashboard: 3D and top view on the left, the time-series tabs on the right."""
    plants = [result.plant for result in results]
    end_time = max(result.end_time for result in results)
    panels: dict[str, dict[str, list[tuple[_Overview, _Series]]]] = {tab: {} for tab in TABS}
    for result in results:
        for s in series[result.plant]:
            tab, title = s.panel
            panels[tab].setdefault(title, []).append((result, s))
        if result.plant in (references or {}):
            for title in ("critic weights W1", "actor weights W2"):
                panels["learning"].setdefault(title, []).append((result, references[result.plant]))
    tabs = []
    for tab, plots in panels.items():
        views = [_plot(title, members) for title, members in plots.items()]
        if tab == "tracking" and "position error" in plots:
            # The start-up error (metres) hides the steady state (sub-millimetre) on one linear axis.
            steady = _plot("position error, last half (steady state)", plots["position error"],
                           since=0.5 * end_time)
            views[0] = rrb.Horizontal(views[0], steady)
        if views:
            tabs.append(rrb.Vertical(*views, name=tab))
    x0, y0 = results[0].first_pose
    scene = rrb.Spatial3DView(
        name="robots 3D", origin="/",
        contents=["/"] + [f"/{p}/robot/**" for p in plants] + [f"/{p}/reference/**" for p in plants]
        + (["/terrain/**"] if with_terrain else []),
        # Following the first plant's robot, framed by its ring 1 m across: the chassis (0.7 m) fills a
        # useful part of the view; the top view keeps the whole path.
        eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, tracking_entity=f"/{plants[0]}/robot/{RING_ENTITY}",
                                       position=(x0 - 1.8, y0 - 1.8, 1.4), look_target=(x0, y0, 0.1)),
        line_grid=rrb.LineGrid3D(visible=True, spacing=1.0),
    )
    (x_low, x_high), (y_low, y_high) = _floor_extent([result.bounds for result in results])
    top_view = rrb.Spatial2DView(
        name="top view (x right, y up)", origin="/",
        contents=[f"/{p}/top_view/**" for p in plants],
        # The view's coordinates are (x, -y) (the flip of /<p>/top_view).
        visual_bounds=rrb.VisualBounds2D(x_range=(x_low, x_high), y_range=(-y_high, -y_low)),
    )
    status = rrb.TextLogView(name="status", contents=[f"/{p}/status" for p in plants])
    tab_names = [tab for tab, plots in panels.items() if plots]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, top_view, row_shares=[3, 2]),
            rrb.Vertical(rrb.Tabs(*tabs, active_tab=tab_names.index(active_tab) if active_tab in tab_names else 0),
                         status, row_shares=[6, 1]),
            column_shares=[1, 1],
        ),
        *([rrb.TimePanel(state="collapsed", play_state="following")] if at_end else []),
        collapse_panels=True,
    )


# Legend entries a plot a few rows high shows without covering the data (one per plant); a plot with
# more (components) hides its legend and tells the shades in its title, the names show on hover.
_MAX_LEGEND_ENTRIES = 2


def _plot(title: str, members: list[tuple[_Overview, _Series]], since: float | None = None) -> rrb.TimeSeriesView:
    """One time-series plot of ``members`` (from ``since`` on, if given) with its legend in the top right
    corner over a y range that leaves room above the data for it."""
    entries = sum(len(s.labels) for _, s in members)
    finite = np.concatenate([s.values[(result.time >= since) if since is not None else slice(None)].ravel()
                             for result, s in members])
    finite = finite[np.isfinite(finite)]
    options = {}
    if entries <= _MAX_LEGEND_ENTRIES:
        options["plot_legend"] = rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=True)
        if finite.size:
            low, high = float(finite.min()), float(finite.max())
            span = high - low if high > low else max(abs(high), 1e-9)
            # The legend takes the top ~40% of a small plot: the data stays below it.
            options["axis_y"] = rrb.ScalarAxis(range=(low - 0.05 * span, high + 0.75 * span))
    else:
        options["plot_legend"] = rrb.PlotLegend(visible=False)
        components = members[0][1].labels
        names = ", ".join(label.split(" ", 1)[-1] for label in components) if len(components) <= 4 else \
            f"{len(components)} terms"
        title = f"{title} [shades dark to light: {names}; hover for names]"
    if since is not None:
        options["time_ranges"] = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.absolute(seconds=since),
                                                      end=rrb.TimeRangeBoundary.infinite())
        options["axis_x"] = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=since),
                                                                  end=rrb.TimeRangeBoundary.infinite()))
    return rrb.TimeSeriesView(name=title, contents=[f"/{result.plant}/{s.entity}" for result, s in members],
                              **options)


def _floor_extent(bounds: Sequence[tuple[np.ndarray, np.ndarray] | None]) -> tuple[tuple[float, float], tuple[float, float]]:
    """(x_low, x_high), (y_low, y_high) [m] holding every drawn path (``bounds``: their corners) with a
    margin, in whole metres."""
    bounds = [b for b in bounds if b is not None]
    if not bounds:
        return (-1.0, 1.0), (-1.0, 1.0)
    low, high = np.min([b[0] for b in bounds], axis=0), np.max([b[1] for b in bounds], axis=0)
    margin = 0.05 * float(np.max(high - low)) + 0.5
    return ((math.floor(low[0] - margin), math.ceil(high[0] + margin)),
            (math.floor(low[1] - margin), math.ceil(high[1] + margin)))
