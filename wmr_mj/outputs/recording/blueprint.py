"""The dashboard of a recording: its tabs and plots, the entity and panel of every time series, and
the colours of the plants, the reference and the truth (the report's figures use the same).

``dashboard`` is the blueprint ``wmr_mj.outputs.recording.writer`` embeds in every ``.rrd``; the
entity tree it shows is described there.
"""

from __future__ import annotations

import functools
import math
import zlib
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import rerun.blueprint.encodings as rrbe

from wmr_mj.outputs.units import signal_unit
from wmr_mj.run.result import Result

TIMELINE = "sim_time"
RING_ENTITY = "ring"

# Dashboard tabs, in order, and the panel of each known controller signal: (tab, plot title).
TABS = ("tracking", "torques", "learning", "observer", "slip & contact", "estimation", "controller")
SIGNAL_PANELS = {
    "e_p": ("tracking", "e_p (robot frame)"),
    "zeta": ("tracking", "zeta"),  # the legend names z1 = e and z2 = e' + lam e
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
                (slip_contact, "wheel lift: 0 floor, 1 tipping, 2 hopping")),
        _Series("contact/tilt", result.tilt, ("roll", "pitch"), (slip_contact, "chassis tilt")),  # unit from outputs.units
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
    truth = s.entity in _TRUTH_SERIES
    thin = s.entity in _COMMAND_SERIES
    # The viewer draws the first plant over the second: the second drawn wider, so both show where they agree;
    # a true value thinnest, over its estimate, whose colour shows on both sides of it; the LQR weights
    # widest, beneath the learned ones: a weight at W* shows a red edge.
    rank = list(PLANT_COLOURS).index(plant) if plant in PLANT_COLOURS else 0
    width = (0.6 if truth else 6.0 if s.entity == REFERENCE_WEIGHTS_ENTITY
             else (1.0 if thin else 1.5) + 1.5 * rank)
    return rr.SeriesLines(names=[f"{plant} {label}" for label in s.labels],
                          colors=component_shades(colour, len(s.labels)), widths=width)


def dashboard(results: Sequence[Result], with_terrain: bool = False, active_tab: str | None = None,
              at_end: bool = False, reference_weights: np.ndarray | None = None,
              windows: dict[str, float] | None = None) -> rrb.Blueprint:
    """The blueprint ``save_recording`` embeds for ``results`` (with the same ``terrain is not None``,
    ``reference_weights`` and ``windows``: each plant's evaluation window start ``after`` [s], default
    the middle of its run); ``active_tab`` and ``at_end`` (time cursor at the end) pick what a viewer
    opened on it shows first, e.g. for screenshots."""
    results = list(results)
    return _blueprint([_result_overview(r) for r in results], {r.plant: _time_series(r) for r in results},
                      with_terrain, active_tab, at_end, _reference_weight_series(results, reference_weights),
                      windows)


def dashboard_tabs(results: Sequence[Result]) -> list[str]:
    """The names of the tabs ``dashboard`` shows for ``results``, in order (a tab with nothing to show is left out)."""
    panels = {s.panel[0] for r in results for s in _time_series(r)}
    return [tab for tab in TABS if tab in panels]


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
               references: dict[str, _Series] | None = None, windows: dict[str, float] | None = None) -> rrb.Blueprint:
    """The dashboard: 3D and top view on the left, the time-series tabs on the right.

    ``windows``: each plant's evaluation window start [s] (default: the middle of its run); a plot
    whose start-up would squash the steady state takes its y range from the windows."""
    plants = [result.plant for result in results]
    end_time = max(result.end_time for result in results)
    starts = {result.plant: (windows or {}).get(result.plant, 0.5 * result.end_time) for result in results}
    contact = {plant for plant in plants if any(s.entity == "contact/normal_force" for s in series[plant])}
    panels: dict[str, dict[str, list[tuple[_Overview, _Series]]]] = {tab: {} for tab in TABS}
    for result in results:
        for s in series[result.plant]:
            if s.entity == "contact/wheel_contact" and result.plant not in contact:
                continue  # a plant without normal forces does not model contact: its "contact" is 1 by construction
            tab, title = s.panel
            panels[tab].setdefault(title, []).append((result, s))
        if result.plant in (references or {}):
            for title in ("critic weights W1", "actor weights W2"):
                panels["learning"].setdefault(title, []).append((result, references[result.plant]))
    tabs = []
    for tab, plots in panels.items():
        # Each plot as (its lines, legend lines shown, its plot given its height's y steps and title width).
        specs = [(_legend_entries(members), _shown_entries(members),
                  functools.partial(_plot, title, members, starts, end_time, clip=tab not in _WHOLE_RANGE_TABS))
                 for title, members in plots.items()]
        if tab == "tracking" and "position error" in plots and min(starts.values()) > 0:
            # The start-up error (metres) hides the steady state (sub-millimetre) on one linear axis
            # (a window from t = 0, a run that diverged at once, is the whole run: no second plot).
            since, members = min(starts.values()), plots["position error"]
            specs[0:1] = [(*specs[0][:2], functools.partial(_plot, "position error, whole run", members, starts,
                                                            end_time, clip=False)),
                          (*specs[0][:2], functools.partial(_plot, "position error", members, starts, end_time,
                                                            since=since, suffix=f" over [{since:g}, {end_time:g}] s"))]
        if specs:
            rows = _rows([(lines, shown) for lines, shown, _ in specs])
            total = sum(share for _, share in rows)
            views = []
            for indices, share in rows:
                steps, width = labelled_steps(share / total * TAB_PX), "half" if len(indices) > 1 else "full"
                row = [specs[i][2](max_steps=steps, width=width) for i in indices]
                views.append(row[0] if len(row) == 1 else rrb.Horizontal(*row))
            tabs.append(rrb.Vertical(*views, row_shares=[share for _, share in rows], name=tab))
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
    # Each line names its plant and how the run ended: the entity path and level columns would only
    # take the width the line needs in a narrow pane.
    status = rrb.TextLogView(name="status", contents=[f"/{p}/status" for p in plants],
                             columns=rrb.TextLogColumns(text_log_columns=[
                                 rrbe.TextLogColumn(rrbe.TextLogColumnKind.EntityPath, visible=False),
                                 rrbe.TextLogColumn(rrbe.TextLogColumnKind.LogLevel, visible=False),
                                 rrbe.TextLogColumn(rrbe.TextLogColumnKind.Body)]))
    tab_names = [tab for tab, plots in panels.items() if plots]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, top_view, row_shares=[3, 2]),
            rrb.Vertical(rrb.Tabs(*tabs, active_tab=tab_names.index(active_tab) if active_tab in tab_names else 0),
                         status, row_shares=[5, 1]),
            column_shares=[1, 1],
        ),
        *([rrb.TimePanel(state="collapsed", play_state="following")] if at_end else []),
        collapse_panels=True,
    )


# Legend entries a plot shows: a legend of more would cover the plot (the 9 weights per plant), so
# it is hidden and the title names the shades; the names show on hover.
_MAX_LEGEND_ENTRIES = 8
# Plots with at most this many legend entries share a row, two side by side.
_PAIRED_ENTRIES = 4
# Heights in points of the screenshots' 1600x900 window (docs/make_screenshots.py): the tabs' area
# (without the status panel), a plot's title bar and time axis, one legend line, the legend's
# padding, and the least height of a plot's data area. Rows get heights in proportion to what they
# need (``_rows``), and each plot's y range as many labelled steps as its height can show.
TAB_PX = 620
PLOT_FRAME_PX = 45
LEGEND_LINE_PX = 22
LEGEND_PADDING_PX = 15
MIN_DATA_PX = 105
# The viewer labels its y axis at multiples of powers of ten only, and leaves a label out where they
# are less than 20 points apart (fading it in up to 30): at least this far apart, labels read well.
LABEL_SPACING_PX = 26
# A plot beside another gets half the tab's width, a plot alone all of it: the points of its data
# area, and the characters its title may hold and still show whole (the unit comes right after the
# name, so a narrower pane cuts the note after it first).
PLOT_WIDTH_PX = {"half": 330, "full": 690}
TITLE_CHARS = {"half": 42, "full": 84}
# Half the width of the last time label ("+1m 20s"): the time axis reaches that far past the end.
TIME_LABEL_HALF_PX = 30
# A y range set from the evaluation windows hides what lies outside them only if the whole run spans
# this many times the windows' range (the report's figures use the same rule).
CLIP_RATIO = 3.0
# Tabs whose plots keep the whole run's range: slip, normal forces and contact are there to show the
# events (a wheel sliding on ice, lifting), not a steady state.
_WHOLE_RANGE_TABS = frozenset({"slip & contact"})
# Series of known levels: wheel contact is 0 or 1, lift 0, 1 or 2 (room above for the legend).
_FIXED_RANGES = {"contact/wheel_contact": (-0.1, 1.6), "contact/lift": (-0.15, 3.4)}
# The least y span a plot of each unit shows: below it a signal's variation is numerical noise (the
# chassis tilt of a level run, 1e-5 rad; a slip of 1e-9 m/s) that a range set from the data would
# blow up to fill the plot. Chosen as 2 x 10^k, so that a flat line at 0 gets the ticks -10^k, 0, 10^k.
MIN_SPANS = {"m": 2e-4, "m/s": 2e-3, "m/s^2": 2e-2, "m^2": 2e-4, "rad": 2e-2, "rad/s": 2e-2, "N": 2.0,
             "N m": 2e-2, "cost units": 2e-3, "steps": 2.0}


def _legend_entries(members: list[tuple[_Overview, _Series]]) -> int:
    return sum(len(s.labels) for _, s in members)


def _shown_entries(members: list[tuple[_Overview, _Series]]) -> int:
    """Lines the plot's legend names (0 when there are too many to show one)."""
    entries = _legend_entries(members)
    return entries if entries <= _MAX_LEGEND_ENTRIES else 0


def needed_height(entries: int) -> float:
    """Points a plot whose legend names ``entries`` lines needs to show it whole (and label its y axis)."""
    return PLOT_FRAME_PX + max(MIN_DATA_PX, LEGEND_PADDING_PX + LEGEND_LINE_PX * entries)


def labelled_steps(height: float) -> float:
    """How many steps of the labelled power of ten a y range may hold in a plot ``height`` points high."""
    return max(height - PLOT_FRAME_PX, MIN_DATA_PX) / LABEL_SPACING_PX


def _rows(plots: list[tuple[int, int]]) -> list[tuple[list[int], float]]:
    """The tab's plots, each as (its lines, the lines its legend names), in rows: (the plots' indices,
    the row's height share). Two plots of few lines side by side, a plot of more alone (the width
    shows them apart); a row's share is the height its largest legend needs."""
    rows: list[tuple[list[int], float]] = []
    for index, (lines, shown) in enumerate(plots):
        if lines <= _PAIRED_ENTRIES and rows and len(rows[-1][0]) == 1 and plots[rows[-1][0][0]][0] <= _PAIRED_ENTRIES:
            rows[-1] = (rows[-1][0] + [index], max(rows[-1][1], needed_height(shown)))
        else:
            rows.append(([index], needed_height(shown)))
    return rows


def _at_least(low: float, high: float, min_span: float | None) -> tuple[float, float]:
    """[low, high] widened about its middle to ``min_span`` (None: as it is)."""
    if min_span is None or high - low >= min_span:
        return low, high
    middle = 0.5 * (low + high)
    return middle - 0.5 * min_span, middle + 0.5 * min_span


def _tick_range(low: float, high: float, max_steps: float) -> tuple[float, float]:
    """[low, high] widened as little as needed for the viewer to label its y axis at two values or more.

    The viewer labels multiples of a power of ten only, and only where they are far enough apart: the
    range must hold two multiples of some 10^k and at most ``max_steps`` steps of it (in a plot 130
    points high, -0.2 to 0.7 holds 9 steps of 0.1, too dense to label, and one multiple of 1: the plot
    showed a single "0"). Of the powers of ten that qualify, the one that widens the range least is taken,
    extended to its next multiple on the cheaper side where it holds only one; then a 3% margin. A
    constant (of a unit without ``MIN_SPANS``) is first widened to +-max(10% of it, 1)."""
    if high - low <= 1e-9 * max(1.0, abs(low), abs(high)):  # a probe that is off: all 0
        half = max(0.1 * abs(high), 1.0)
        low, high = low - half, high + half
    span = high - low
    best: tuple[float, float] | None = None
    for k in range(math.floor(math.log10(span)), math.floor(math.log10(span)) + 3):
        step = 10.0 ** k
        first, last = math.ceil(low / step - 1e-9), math.floor(high / step + 1e-9)
        if last > first:
            bottom, top = low, high
        elif last == first:  # one multiple inside: reach the next one on the cheaper side
            bottom, top = min(((min(low, (first - 1) * step), high), (low, max(high, (first + 1) * step))),
                              key=lambda r: r[1] - r[0])
        else:  # between two multiples
            bottom, top = first * step - step, first * step
        if (top - bottom) / step <= max_steps and (best is None or top - bottom < best[1] - best[0]):
            best = (bottom, top)
    bottom, top = best
    margin = 0.03 * (top - bottom)
    return bottom - margin, top + margin


def _plot(title: str, members: list[tuple[_Overview, _Series]], starts: dict[str, float], end_time: float,
          *, max_steps: float, width: str, since: float | None = None, clip: bool = True,
          suffix: str = "") -> rrb.TimeSeriesView:
    """One time-series plot of ``members`` (from ``since`` on, if given), its unit in the title (then
    ``suffix`` and a note, the note shortened where the title would exceed its ``width``'s
    ``TITLE_CHARS``), its legend shown when it can name every line.

    Where the start-up would squash the steady state on one linear axis (the whole run spans more
    than ``CLIP_RATIO`` times the plants' windows [after, end]), the y range is the windows' and the
    title ends "peak X clipped"; the legend then sits top left, over the clipped start-up. Else the
    range holds the whole run and leaves room above it for the legend (top right). Either range
    spans at least the unit's ``MIN_SPANS`` and is widened for two y labels at most ``max_steps``
    apart (``_tick_range``)."""
    entries = _legend_entries(members)
    units = list(dict.fromkeys(u for _, s in members for u in [signal_unit(s.entity)] if u))
    unit = "; ".join(units)
    # Of mixed units (zeta: m and m/s) the smallest least span: no component is flattened.
    min_span = min((MIN_SPANS[u] for u in units if u in MIN_SPANS), default=None)
    shown = [_rows_from(result, s, since).ravel() for result, s in members]
    window = [_rows_from(result, s, starts[result.plant]).ravel() for result, s in members]
    whole, steady = (np.concatenate(v) if v else np.empty(0) for v in (shown, window))
    whole, steady = whole[np.isfinite(whole)], steady[np.isfinite(steady)]
    options = {}
    clipped, notes = False, []  # (note, its short form)
    legend = entries <= _MAX_LEGEND_ENTRIES
    if steady.size and whole.size and clip and since is None:
        w_low, w_high = _at_least(float(steady.min()), float(steady.max()), min_span)
        w_span = max(w_high - w_low, 1e-12, 1e-3 * max(abs(w_low), abs(w_high)))
        if float(whole.max() - whole.min()) > CLIP_RATIO * 1.3 * w_span:
            clipped = True
            options["axis_y"] = rrb.ScalarAxis(range=_tick_range(w_low - 0.15 * w_span, w_high + 0.15 * w_span,
                                                                 max_steps))
            notes.append((f", peak {_signed(float(whole[np.argmax(np.abs(whole))]))} clipped", ", clipped"))
    fixed = {_FIXED_RANGES.get(s.entity) for _, s in members}
    if len(fixed) == 1 and None not in fixed:
        options["axis_y"] = rrb.ScalarAxis(range=fixed.pop())
    elif not clipped and whole.size:
        low, high = _at_least(float(whole.min()), float(whole.max()), min_span)
        span = high - low if high > low else max(abs(high), 1e-9)
        # The legend takes the top of the plot: the data stays below it.
        room = (0.1 + 0.12 * entries) * span if legend else 0.05 * span
        options["axis_y"] = rrb.ScalarAxis(range=_tick_range(low, high + room, max_steps))
    if legend:
        options["plot_legend"] = rrb.PlotLegend(corner=rrb.Corner2D.LeftTop if clipped else rrb.Corner2D.RightTop,
                                                visible=True)
    else:
        options["plot_legend"] = rrb.PlotLegend(visible=False)
        labels = members[0][1].labels
        names = ", ".join(label.split(" ", 1)[-1] for label in labels) if len(labels) <= 4 else f"{len(labels)} terms"
        notes.append((f"; shades dark to light: {names}, hover for names", "; hover for names"))
    # The unit right after the name: a narrow plot cuts its title at the end.
    head = f"{title}{f' [{unit}]' if unit else ''}{suffix}"
    title = head + "".join(long for long, _ in notes)
    if len(title) > TITLE_CHARS[width]:
        title = head + "".join(short for _, short in notes)
    # The time axis reaches a little past the end: the last tick label is not cut at the edge.
    start = 0.0 if since is None else since
    past_end = TIME_LABEL_HALF_PX / PLOT_WIDTH_PX[width] * (end_time - start)
    view_range = rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=start - 0.01 * (end_time - start)),
                               end=rrb.TimeRangeBoundary.absolute(seconds=end_time + past_end))
    options["axis_x"] = rrb.TimeAxis(view_range=view_range)
    if since is not None:
        options["time_ranges"] = rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.absolute(seconds=since),
                                                      end=rrb.TimeRangeBoundary.infinite())
    return rrb.TimeSeriesView(name=title, contents=[f"/{result.plant}/{s.entity}" for result, s in members],
                              **options)


def _signed(value: float) -> str:
    """``value`` with its sign in 3 significant digits, without an exponent from 0.001 to 99 999."""
    return f"{value:+.3g}" if not 1e3 <= abs(value) < 1e5 else f"{value:+.0f}"


def _rows_from(result: _Overview, s: _Series, start: float | None) -> np.ndarray:
    """The rows of ``s`` at or after ``start`` (all without one, and for a series not on the run's
    times: the reference weights' two rows)."""
    if start is None or len(s.values) != len(result.time):
        return s.values
    return s.values[result.time >= start]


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
