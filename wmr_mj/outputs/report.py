"""A static report of a run or a sweep: PNG figures and one HTML page that references only them.

A run's figures are drawn from its ``.rrd`` alone (``wmr_mj.outputs.recording.reader.read_all_series`` and
the static components the recording holds), so a report can be made at any later time from the file;
a sweep folder's from its robustness-map CSVs (``DIR/maps/index.json``, the format of the sweeps
engineer). matplotlib is needed (the ``[report]`` extra); it is imported only here, through its
object API (``matplotlib.figure.Figure``), so no global backend or pyplot state is touched.

Figures of a run, each left out when the recording has nothing for it (the file names are stable)::

    path.png              top view: the reference and M of every plant, start and end marked
    tracking_error.png    |p_T - p_P| on a log scale, with the RMS over the last half
    error_coordinates.png zeta (or e_p) components on a symmetric log scale
    torques.png           applied (solid) and commanded (dashed) wheel torques, tau_d
    weights.png           critic W1 and actor W2 per plant; the LQR reference weights dashed when logged
    observer.png          d_hat (solid) against the true lumped d (dashed)
    slip_contact.png      longitudinal and lateral slip, normal force, wheel contact, wheel lift, chassis tilt
"""

from __future__ import annotations

import csv
import html
import json
import math
import os
import stat
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmr_mj.checks.limits import file_kind
from wmr_mj.outputs.atomic import atomic_folder, atomic_path, write_text
from wmr_mj.outputs.recording.blueprint import (CLIP_RATIO, REFERENCE_COLOUR, REFERENCE_WEIGHTS_ENTITY, component_shades,
                                               plant_colour)
from wmr_mj.outputs.recording.reader import read_all_series
from wmr_mj.outputs.units import metric_unit, signal_unit

TRUTH_COLOUR = (120, 120, 120)  # true values (the lumped d): grey, darker than the dashboard's on white

FIGURE_SIZE = (9.0, 5.0)  # [in] at DPI: 1080 x 600 pixels
DPI = 120
PAGE_NAME = "index.html"


class ReportError(ValueError):
    """A source that cannot be reported on; ``lines`` holds one message per problem."""

    def __init__(self, lines: list[str]):
        super().__init__("\n".join(lines))
        self.lines = lines


def require_matplotlib():
    try:
        from matplotlib.figure import Figure
    except ImportError as err:  # the core install stays lean: matplotlib is the [report] extra
        raise ReportError([f"wmr-mj report: needs matplotlib ({err}); install it with pip install 'wmr-mj[report]'"]) from None
    return Figure


# ------------------------------------------------------------------ reading a run back


@dataclass
class RunRecording:
    """What a report needs of one ``.rrd``: its plants, run info, series names and series on demand."""

    path: Path
    plants: list[str]
    info: dict[str, dict[str, object]]
    names: dict[str, list[str]]
    static: dict[str, dict[str, list]] = field(default_factory=dict)
    _scalars: dict[str, tuple[np.ndarray, np.ndarray]] | None = field(default=None, repr=False)

    def has(self, entity: str) -> bool:
        return entity in self.names

    def series(self, entity: str) -> tuple[np.ndarray, np.ndarray]:
        """times (N,), values (N, k) of a Scalars entity (all of them are read in one pass, once)."""
        if self._scalars is None:
            self._scalars = read_all_series(self.path)
        return self._scalars[entity]

    def labels(self, plant: str, entity: str) -> list[str]:
        """Component names of ``/<plant>/<entity>`` without the plant prefix the viewer shows."""
        prefix = f"{plant} "
        return [n[len(prefix):] if n.startswith(prefix) else n for n in self.names[f"/{plant}/{entity}"]]


def load_run(path: str | Path) -> RunRecording:
    """Read the static part of a recording (names, run info, drawn paths) in one pass."""
    from rerun.chunk import RrdReader

    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise ReportError([f"{path}: no such file (expected a .rrd recording written by wmr-mj run)"]) from None
    except OSError as err:
        raise ReportError([f"{path}: cannot be read ({err.strerror}; expected a .rrd recording written by wmr-mj "
                           "run)"]) from None
    if not stat.S_ISREG(mode):
        raise ReportError([f"{path}: is {file_kind(mode)} (expected a .rrd recording written by wmr-mj run)"])
    try:
        chunks = RrdReader(path).stream().filter(is_static=True).to_chunks()
    except Exception as err:  # noqa: BLE001 - Rerun raises several types on a file that is not an .rrd
        raise ReportError([f"{path}: not a readable Rerun recording ({err})"]) from None
    static: dict[str, dict[str, list]] = {}
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if batch.num_rows:
            components = static.setdefault(chunk.entity_path, {})
            for name in batch.schema.names:
                components[name] = batch.column(name).to_pylist()[-1]
    names = {entity: list(c["SeriesLines:names"]) for entity, c in static.items() if "SeriesLines:names" in c}
    plants = [entity[1:] for entity, c in static.items()
              if entity.count("/") == 1 and "controller" in c and f"{entity}/tracking/position_error" in names]
    if not plants:
        raise ReportError([f"{path}: holds no wmr-mj run (expected /<plant>/tracking/position_error)"])
    info = {plant: {key: value[0] if isinstance(value, list) and len(value) == 1 else value
                    for key, value in static[f"/{plant}"].items() if ":" not in key and "." not in key}
            for plant in plants}
    return RunRecording(path, plants, info, names, static)


# ------------------------------------------------------------------ figures of a run

def _rgb(colour: Sequence[int]) -> tuple[float, ...]:
    return tuple(c / 255 for c in colour)


def _shades(plant: str, count: int) -> list[tuple[float, ...]]:
    """``count`` shades of the plant's colour (as in the dashboard): one plant's components keep its hue."""
    return [_rgb(shade) for shade in component_shades(plant_colour(plant), count)]


def _sized_figure(rows: int = 1):
    """An empty figure as tall as ``rows`` subplot rows need."""
    return require_matplotlib()(figsize=(FIGURE_SIZE[0], _figure_height(rows)), dpi=DPI, layout="constrained")


def _figure_height(rows: int) -> float:
    """Height [in] of a figure of ``rows`` subplot rows."""
    return FIGURE_SIZE[1] * (1 if rows == 1 else 0.45 * rows + 0.2)


def _fit_height(figure) -> None:
    """Resize a drawing that made its own subplots to the rows it made (slip_contact draws two panels for
    the planar plants, six for MuJoCo: sized for six, two panels would each be three rows tall)."""
    rows = max(axis.get_subplotspec().get_gridspec().nrows for axis in figure.axes if axis.get_subplotspec())
    figure.set_size_inches(FIGURE_SIZE[0], _figure_height(rows))


def _new_figure(rows: int = 1, columns: int = 1, sharex: bool = True):
    figure = _sized_figure(rows)
    axes = figure.subplots(rows, columns, sharex=sharex, squeeze=False)
    return figure, axes.ravel()


def _legend(axis, **options) -> None:
    """A legend outside the plot area, so that it never covers the curves."""
    if axis.get_legend_handles_labels()[0]:
        axis.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False, **options)


def _figure_path(run: RunRecording, figure) -> None:
    axis = figure.axes[0]
    reference_drawn = False
    for plant in run.plants:
        static = run.static
        reference = static.get(f"/{plant}/top_view/reference", {}).get("LineStrips2D:strips")
        if reference and not reference_drawn:
            points = np.asarray(reference[0], dtype=float)
            axis.plot(points[:, 0], points[:, 1], color=_rgb(REFERENCE_COLOUR), lw=2.5, alpha=0.5, label="reference")
            reference_drawn = True
        path_m = static.get(f"/{plant}/top_view/path_m", {}).get("LineStrips2D:strips")
        if path_m:
            points = np.asarray(path_m[0], dtype=float)
            colour = _rgb(plant_colour(plant))
            axis.plot(points[:, 0], points[:, 1], color=colour, lw=1.0, label=f"{plant} M")
            axis.plot(*points[0], "o", color=colour, ms=5)
            axis.plot(*points[-1], "s", color=colour, ms=5)
    axis.set_aspect("equal", adjustable="datalim")
    axis.set_xlabel("x [m]")
    axis.set_ylabel("y [m]")
    axis.set_title("path seen from above (o start, square end)")
    axis.grid(alpha=0.3)
    _legend(axis)


def _time_axes(axes, title: str | None = None) -> None:
    for axis in axes:
        axis.grid(alpha=0.3)
    axes[-1].set_xlabel("sim time [s]")
    if title:
        axes[0].set_title(title)


def _window_start(run: RunRecording, plant: str) -> float:
    """Start of the plant's evaluation window [after, end] (the run's own, logged by wmr-mj run; else
    the middle of the recorded run)."""
    times = run.series(f"/{plant}/tracking/position_error")[0]
    return float(run.info[plant].get("after", 0.5 * times[-1]))


def _window_label(run: RunRecording, plant: str) -> str:
    end = float(run.info[plant].get("end_time", run.series(f"/{plant}/tracking/position_error")[0][-1]))
    return f"[{_window_start(run, plant):g}, {end:g}] s"


def _line_style(run: RunRecording, plant: str) -> dict:
    """Later plants drawn wider and lighter underneath, the first on top: where two plants agree both
    stay visible (the first, MuJoCo, as a thin line on the second's wide one)."""
    rank = run.plants.index(plant)
    return {"lw": 1.0 + 1.4 * rank, "alpha": 1.0 if rank == 0 else 0.55, "zorder": 3 - rank}


def _plot_components(run: RunRecording, axis, entity: str, styles: dict | None = None, label: str = "{plant} {name}",
                     components: Sequence[int] | None = None, colour: Sequence[float] | None = None) -> bool:
    """Every plant's ``entity`` on ``axis`` in its shades; False if no plant logged it.

    ``label`` is formatted with ``plant`` and ``name`` (the component's name); ``colour`` replaces the
    plant's shades (a true value in grey)."""
    drawn = False
    for plant in run.plants:
        full = f"/{plant}/{entity}"
        if not run.has(full):
            continue
        times, values = run.series(full)
        names = [name.split(" ", 1)[-1] if " " in name else name for name in run.labels(plant, entity)]
        chosen = range(values.shape[1]) if components is None else components
        colours = [colour] * len(chosen) if colour is not None else _shades(plant, len(chosen))
        for shade, k in zip(colours, chosen):
            axis.plot(times, values[:, k], **{"color": shade, **_line_style(run, plant), **(styles or {})},
                      label=label.format(plant=plant, name=names[k]))
        drawn = True
    return drawn


def _steady_range(run: RunRecording, axis, entity: str, components: Sequence[int] | None = None) -> None:
    """Set the y range of ``axis`` from the plants' values over their windows [after, end] when the
    start-up (or a spike) would squash the steady state, and mark what is clipped: a triangle at the
    edge where a value leaves the range, and the peak beyond it in the corner."""
    window, whole = [], []
    for plant in run.plants:
        if not run.has(f"/{plant}/{entity}"):
            continue
        times, values = run.series(f"/{plant}/{entity}")
        values = values if components is None else values[:, list(components)]
        finite = np.isfinite(values)
        whole.append(values[finite])
        window.append(values[(times >= _window_start(run, plant))[:, None] & finite])
    window = np.concatenate(window) if window else np.empty(0)
    whole = np.concatenate(whole) if whole else np.empty(0)
    if window.size == 0 or whole.size == 0:
        return
    low, high = float(window.min()), float(window.max())
    span = max(high - low, 1e-12, 1e-3 * max(abs(low), abs(high)))
    low, high = low - 0.15 * span, high + 0.15 * span
    if float(whole.max() - whole.min()) <= CLIP_RATIO * (high - low):
        return
    axis.set_ylim(low, high)
    peaks = []
    for plant in run.plants:
        if not run.has(f"/{plant}/{entity}"):
            continue
        times, values = run.series(f"/{plant}/{entity}")
        values = values if components is None else values[:, list(components)]
        colour = _rgb(plant_colour(plant))
        for edge, beyond, marker in ((high, values > high, "^"), (low, values < low, "v")):
            rows = np.flatnonzero(beyond.any(axis=1))
            if rows.size:
                # one marker per excursion (its first row), not one per row
                starts = rows[np.insert(np.diff(rows) > 1, 0, True)]
                axis.plot(times[starts], np.full(starts.size, edge), marker, color=colour, ms=5, clip_on=False,
                          zorder=5)
        outside = values[(values > high) | (values < low)]
        if outside.size:
            peak = outside[np.argmax(np.abs(outside))]
            peaks.append(f"{plant} {peak:+.3g}")
    axis.text(0.995, 0.03, "y range from the window [after, end]; clipped: triangles, peaks " + ", ".join(peaks),
              transform=axis.transAxes, ha="right", va="bottom", fontsize="x-small", color="0.3", zorder=6,
              bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1.5})


def _figure_tracking_error(run: RunRecording, figure) -> None:
    axis = figure.axes[0]
    for plant in run.plants:
        times, error = run.series(f"/{plant}/tracking/position_error")
        error = error[:, 0]
        colour = _rgb(plant_colour(plant))
        axis.semilogy(times, np.where(error > 0, error, np.nan), color=colour, **_line_style(run, plant),
                      label=f"{plant} |p_T - p_P|")
        after = _window_start(run, plant)
        window = times >= after
        # Only a completed run has a steady state (a diverged one's window is its collapse).
        if run.info[plant].get("status") == "completed" and window.any():
            rms = float(run.info[plant]["rms_error"]) if "rms_error" in run.info[plant] else \
                float(np.sqrt(np.mean(error[window] ** 2)))
            axis.hlines(rms, after, times[-1], colors=[colour], linestyles="dashed", lw=1.2,
                        label=f"{plant} RMS over {_window_label(run, plant)}: {rms * 1e3:.3g} mm")
    axis.set_ylabel("position error of P [m] (log)")
    _time_axes([axis], "tracking error of the tracked point P")
    _legend(axis)


def _figure_error_coordinates(run: RunRecording, figure) -> None:
    """zeta1 = e [m] above zeta2 = e' + lambda e [m/s] (eq 12), or e_p [m] for a controller without zeta."""
    has_zeta = any(run.has(f"/{p}/signals/zeta") for p in run.plants)
    axes = figure.subplots(2 if has_zeta else 1, 1, sharex=True, squeeze=False)[:, 0]
    panels = ((("signals/zeta", (0, 1), "zeta1 = e (robot frame)"), ("signals/zeta", (2, 3), "zeta2 = e' + lambda e"))
              if has_zeta else (("signals/e_p", None, "e_p (robot frame)"),))
    for axis, (entity, components, title) in zip(axes, panels):
        _plot_components(run, axis, entity, components=components)
        axis.set_yscale("symlog", linthresh=1e-4)
        unit = signal_unit(entity, components[0] if components else None)
        axis.set_ylabel(f"{title}\n[{unit}] (symlog)")
        _legend(axis)
    _time_axes(list(axes), "error coordinates (symmetric log scale: linear within 1e-4)")


def _figure_torques(run: RunRecording, figure) -> None:
    axes = figure.axes
    for side, axis in zip((0, 1), axes[:2]):
        _plot_components(run, axis, "torques/applied", components=[side], label="{plant} applied {name}")
        _plot_components(run, axis, "torques/commanded", components=[side], styles={"ls": "--", "lw": 0.9},
                         label="{plant} commanded {name}")
        axis.set_ylabel(f"{('right', 'left')[side]} wheel [N m]")
        _steady_range(run, axis, "torques/applied", components=[side])
        _legend(axis)
    _plot_components(run, axes[2], "torques/disturbance", label="{plant} tau_d {name}")
    axes[2].set_ylabel("tau_d (4) [N m]")
    _legend(axes[2])
    axes[0].set_title("wheel torques: applied (solid), commanded (dashed); input disturbance tau_d (4)")
    _time_axes(axes)


def _changes(times: np.ndarray, values: np.ndarray) -> tuple[float, float] | None:
    """(first, last) time at which any weight changed from one recorded row to the next; None if never."""
    finite = np.all(np.isfinite(values), axis=1)
    times, values = times[finite], values[finite]
    moved = np.flatnonzero(np.any(np.diff(values, axis=0) != 0.0, axis=1))
    return None if moved.size == 0 else (float(times[moved[0] + 1]), float(times[moved[-1] + 1]))


def _figure_weights(run: RunRecording, figure) -> None:
    """Per plant, how far each weight is from the LQR reference W* (W - W*, symlog), W1 above W2; the
    weights themselves where the recording holds no reference (L = 0). When the weights stop changing
    (frozen, or learning off) is marked and said in the title."""
    plants = [p for p in run.plants if run.has(f"/{p}/signals/critic_weights")]
    axes = np.asarray(figure.subplots(2, len(plants), sharex=True, squeeze=False))
    for column, plant in enumerate(plants):
        reference_entity = f"/{plant}/{REFERENCE_WEIGHTS_ENTITY}"
        reference = run.series(reference_entity)[1][0] if run.has(reference_entity) else None
        for row, (entity, title) in enumerate((("signals/critic_weights", "critic W1"),
                                               ("signals/actor_weights", "actor W2"))):
            axis = axes[row, column]
            times, values = run.series(f"/{plant}/{entity}")
            terms = [label.split(" ", 1)[-1] for label in run.labels(plant, entity)]
            shown = values - reference if reference is not None and reference.shape == values.shape[1:] else values
            for colour, k in zip(_shades(plant, values.shape[1]), range(values.shape[1])):
                axis.plot(times, shown[:, k], color=colour, lw=1.2, label=terms[k])
            changes = _changes(times, values)
            if changes is None:
                state = "constant over the whole run (frozen)"
            elif changes[1] >= times[-1] - 0.01 * (times[-1] - times[0]):
                state = f"changing from {changes[0]:.3g} s to the end"
            else:
                state = f"changing {changes[0]:.3g}-{changes[1]:.3g} s, constant (frozen) after the dotted line"
                axis.axvline(changes[1], color="0.3", ls=":", lw=1.0)
            if shown is not values:
                axis.set_yscale("symlog", linthresh=1e-3)
                axis.axhline(0.0, color=_rgb(REFERENCE_COLOUR), lw=1.0, zorder=0)
                axis.set_ylabel(f"{title} - W* [cost units]\n(symlog; red: W = W*)")
                last = values[np.all(np.isfinite(values), axis=1)][-1:]
                if last.size:
                    distance = float(np.linalg.norm(last[0] - reference) / np.linalg.norm(reference))
                    state += f"; at the end {100 * distance:.3g}% from W*"
            else:
                axis.set_ylabel(f"{title} [cost units]\n(no LQR reference)")
            axis.set_title(f"{plant}: {title}\n{state}", fontsize="small")
            axis.grid(alpha=0.3)
        axes[-1, column].set_xlabel("sim time [s]")
        axes[-1, column].legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=3, fontsize="x-small",
                                frameon=False, title=f"{plant}: basis term (shade)", title_fontsize="x-small")


def _figure_observer(run: RunRecording, figure) -> None:
    axes = figure.axes
    for k, axis in enumerate(axes):
        _plot_components(run, axis, "signals/d_hat", components=[k], label="{plant} d_hat")
        for plant, dashes in zip(run.plants, ("--", ":", "-.", (0, (5, 1)))):
            if run.has(f"/{plant}/signals/d_true"):
                times, values = run.series(f"/{plant}/signals/d_true")
                axis.plot(times, values[:, k], color=_rgb(TRUTH_COLOUR), ls=dashes, lw=0.9, zorder=4,
                          label=f"{plant} d (true, grey)")
        name = run.labels(run.plants[0], "signals/d_hat")[k].split(" ", 1)[-1] if run.has(
            f"/{run.plants[0]}/signals/d_hat") else f"component {k + 1}"
        axis.set_ylabel(f"d, {name}\n[{signal_unit('signals/d_hat')}]")
        _steady_range(run, axis, "signals/d_hat", components=[k])
        _legend(axis)
    axes[0].set_title("observer: d_hat (plant colour) against the true lumped d of (14) (grey)")
    _time_axes(axes)


def _models_contact(run: RunRecording, plant: str) -> bool:
    """A plant models contact when it reports normal forces (the analytic plant reports none and a
    wheel contact that is 1 by construction)."""
    return run.has(f"/{plant}/contact/normal_force")


# Wheel lift is a level per step (wmr_mj.plants.mujoco: Truth.lift), named on its axis.
_LIFT_LEVELS = ("0 floor", "1 tipping", "2 hopping")


def _figure_slip_contact(run: RunRecording, figure) -> None:
    """Slip of every plant; normal force and contact only of the plants that model contact, and wheel
    lift and chassis tilt of those that report them (MuJoCo; the planar plants have neither)."""
    contact = [p for p in run.plants if _models_contact(run, p)]
    panels = [("slip/longitudinal", run.plants), ("slip/lateral", run.plants)]
    if contact:
        panels += [("contact/normal_force", contact), ("contact/wheel_contact", contact)]
    for entity in ("contact/lift", "contact/tilt"):
        tilting = [p for p in contact if run.has(f"/{p}/{entity}")]
        if tilting:
            panels.append((entity, tilting))
    axes = figure.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for axis, (entity, plants) in zip(axes, panels):
        shown = RunRecording(run.path, plants, run.info, run.names, run.static, run._scalars)
        if _plot_components(shown, axis, entity):
            _legend(axis)
        scale = ""
        if entity.startswith("slip/"):
            # Sliding (m/s) and the steady creep (0.1 mm/s) on one axis: linear within 1 mm/s, log beyond.
            axis.set_yscale("symlog", linthresh=1e-3)
            scale = " (symlog)"
        name = {"contact/lift": "wheel lift", "contact/tilt": "chassis tilt"}.get(entity, entity.split("/")[1])
        axis.set_ylabel(f"{name.replace('_', ' ')}\n[{signal_unit(entity) or 'level'}]{scale}")
        if entity == "contact/wheel_contact":
            axis.set_ylim(-0.1, 1.1)
        if entity == "contact/lift":
            axis.set_ylim(-0.2, 2.2)
            axis.set_yticks(range(len(_LIFT_LEVELS)), _LIFT_LEVELS)
    without = [p for p in run.plants if p not in contact]
    axes[0].set_title("slip" + (", normal force, wheel contact, lift and tilt" if contact else "")
                      + (f" (contact: {', '.join(without)} does not model it)" if without and contact else ""))
    _time_axes(list(axes))


@dataclass(frozen=True)
class RunFigure:
    """One PNG of a run report: its file stem, caption, height in subplot rows, drawing, the entities it
    needs and whether the drawing makes its own subplots (else one column of ``rows`` is given; a drawing
    that makes its own is sized for ``rows`` and then fitted to the rows it made)."""

    stem: str
    caption: str
    rows: int
    draw: Callable[[RunRecording, object], None]
    needs: tuple[str, ...]
    makes_axes: bool = False


RUN_FIGURES = (
    RunFigure("path", "Path of every plant's axle midpoint M over the reference (seen from above).", 1,
              _figure_path, ("top_view/path_m",)),
    RunFigure("tracking_error", "Position error of the tracked point on a log scale; dashed: each plant's RMS "
              "over its evaluation window [after, end] (the table's).", 1, _figure_tracking_error,
              ("tracking/position_error",)),
    RunFigure("error_coordinates", "The controller's error coordinates zeta1 = e [m] and zeta2 = e' + lambda e "
              "[m/s] (symmetric log scale: linear within 1e-4).", 2, _figure_error_coordinates,
              ("signals/zeta", "signals/e_p"), makes_axes=True),
    RunFigure("torques", "Wheel torques, right and left, and the input disturbance; y ranges from the evaluation "
              "window where the start-up would squash it (clipped excursions marked).", 3, _figure_torques,
              ("torques/applied",)),
    RunFigure("weights", "How far each critic and actor weight is from the LQR reference W* (W - W*, one shade "
              "per basis term; the weights themselves where there is no reference); when they stop changing.",
              3, _figure_weights, ("signals/critic_weights",), makes_axes=True),
    RunFigure("observer", "Disturbance estimate against the true lumped disturbance d of eq (14), y range from the "
              "evaluation window (start-up spikes clipped and marked).", 2, _figure_observer, ("signals/d_hat",)),
    RunFigure("slip_contact", "Slip velocities; normal forces, wheel contact, wheel lift (on the floor, tipping, "
              "hopping) and chassis tilt of the plants that model contact.",
              6, _figure_slip_contact, ("slip/longitudinal",), makes_axes=True),
)


def _save(figure, target: Path) -> Path:
    with atomic_path(target) as partial:
        figure.savefig(partial, format="png")
    return target


def _run_table(run: RunRecording) -> str:
    """One row per plant: how it ended, its figures over its evaluation window [after, end] (the
    summary's: at the full rate where the recording holds them, else from the recorded rows, said so),
    and the whole run's peak error apart, in a column group of its own."""
    rows, approximate = [], False
    for plant in run.plants:
        info = run.info[plant]
        times, error = run.series(f"/{plant}/tracking/position_error")
        after = _window_start(run, plant)
        window = times >= after
        completed = info.get("status") == "completed" and window.any()
        figures = []
        for metric, rows_value in (("rms_error", lambda e: np.sqrt(np.mean(e ** 2))), ("max_error", np.max)):
            approximate |= completed and metric not in info
            value = float(info[metric]) if metric in info else float(rows_value(error[window, 0]))
            figures.append(f"{value * 1e3:.4g}" if completed else "-")
        cells = [plant, info.get("controller", ""), info.get("status", ""), info.get("cause", "") or "",
                 f"{float(info.get('end_time', times[-1])):.3f}", f"{after:g}", *figures,
                 f"{float(np.nanmax(error[:, 0])) * 1e3:.4g}"]
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>")
    groups = ('<tr><th colspan="5">run</th><th colspan="3">evaluation window [after, end]</th>'
              '<th>whole run</th></tr>')
    head = "".join(f"<th>{h}</th>" for h in ("plant", "controller", "status", "cause", "end time [s]", "after [s]",
                                             "RMS error [mm]", "max error [mm]", "peak error [mm] (recorded rows)"))
    note = ("<p>RMS and max error over [after, end]: "
            + ("from the recorded (decimated) rows, the recording holds no full-rate values; the summary JSON has "
               "them.</p>" if approximate else "the run's own, at the full rate (as in the summary JSON).</p>"))
    return f"<table>{groups}<tr>{head}</tr>{''.join(rows)}</table>{note}"


def run_figures(run: RunRecording) -> Iterator[tuple[RunFigure, object]]:
    """Each figure of ``RUN_FIGURES`` the recording has data for, drawn (a matplotlib ``Figure``)."""
    for spec in RUN_FIGURES:
        if not any(run.has(f"/{plant}/{entity}") or f"/{plant}/{entity}" in run.static
                   for plant in run.plants for entity in spec.needs):
            continue
        figure = _sized_figure(spec.rows) if spec.makes_axes else _new_figure(spec.rows, sharex=spec.stem != "path")[0]
        spec.draw(run, figure)
        if spec.makes_axes:
            _fit_height(figure)
        yield spec, figure


def run_report(rrd: str | Path, out_dir: str | Path) -> list[Path]:
    """Draw the figures of one recording into ``out_dir`` and write its page; return the files written.

    Raises
    ------
    ReportError
        If ``rrd`` is not a readable wmr-mj recording or matplotlib is missing.
    """
    require_matplotlib()
    run = load_run(rrd)
    out_dir = Path(out_dir)
    written, sections = [], []
    for spec, figure in run_figures(run):
        written.append(_save(figure, out_dir / f"{spec.stem}.png"))
        sections.append((spec.stem, spec.caption))
    title = f"wmr-mj run report: {run.path.stem}"
    body = (f"<p>Recording <code>{html.escape(run.path.name)}</code>, plants "
            f"{html.escape(', '.join(run.plants))}. Open it in the viewer with <code>rerun "
            f"{html.escape(run.path.name)}</code>.</p>{_run_table(run)}")
    written.append(_write_page(out_dir, title, body, sections))
    return written


# ------------------------------------------------------------------ a sweep's robustness maps

def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def _number(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _axis_values(rows: list[dict[str, str]], column: str) -> list[str]:
    """The distinct values of ``column`` in file order (the sweep lists them benign to harsh)."""
    return list(dict.fromkeys(row[column] for row in rows))


def _groups(rows: list[dict[str, str]], group_by: Sequence[str]) -> dict[tuple[str, ...], list[dict[str, str]]]:
    groups: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for row in rows:
        groups.setdefault(tuple(row[g] for g in group_by), []).append(row)
    return groups


def _group_title(group_by: Sequence[str], key: tuple[str, ...]) -> str:
    return ", ".join(f"{g} = {v}" for g, v in zip(group_by, key)) or "all cells"


def _check_columns(path: Path, rows: list[dict[str, str]], needed: Sequence[str]) -> None:
    if not rows:
        raise ReportError([f"{path}: no rows (expected a robustness map)"])
    missing = [c for c in needed if c not in rows[0]]
    if missing:
        raise ReportError([f"{path}: missing column(s) {', '.join(missing)} (expected the maps format)"])


def _grid_figure(entry: dict, rows: list[dict[str, str]]):
    """A metric (in its unit) or the fraction of cells completed over two axes, one panel per group;
    cells without a finite value (every cell of it diverged or failed) hatched grey, with a key."""
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.patches import Patch, Rectangle

    group_by = list(entry.get("group_by", []))
    groups = _groups(rows, group_by)
    xs, ys = _axis_values(rows, entry["x"]), _axis_values(rows, entry["y"])
    figure, axes = _new_figure(1, len(groups), sharex=False)
    figure.set_size_inches(max(FIGURE_SIZE[0], 4.2 * len(groups)), FIGURE_SIZE[1])
    status = entry["metric"] == "status"
    unit, scale = ("", 1.0) if status else metric_unit(entry["metric"])
    values = [_number(row["value"]) * scale for row in rows]
    finite = [v for v in values if math.isfinite(v)]
    log_colour = not status and finite and min(finite) > 0 and max(finite) / min(finite) > 100
    low, high = (0.0, 1.0) if status else (min(finite, default=0.0), max(finite, default=1.0))
    norm = LogNorm(low, high) if log_colour else Normalize(low, high if high > low else low + 1)
    colour_map = "RdYlGn" if status else "viridis"
    image = None
    for axis, (key, members) in zip(axes, groups.items()):
        table = np.full((len(ys), len(xs)), np.nan)
        texts = {}
        for row in members:
            cell = ys.index(row[entry["y"]]), xs.index(row[entry["x"]])
            table[cell] = _number(row["value"]) * scale
            texts[cell] = (f"{row.get('completed', '?')} of {row.get('count', '?')}\ncompleted" if status
                           else f"{table[cell]:.3g}" if math.isfinite(table[cell]) else "no finite\nvalue")
        axis.set_facecolor("0.85")
        image = axis.imshow(table, origin="lower", aspect="auto", norm=norm, cmap=colour_map)
        for (i, j), text in texts.items():
            value = table[i, j]
            if math.isfinite(value):
                red, green, blue, _ = image.cmap(norm(value))
                dark = 0.299 * red + 0.587 * green + 0.114 * blue < 0.5
                axis.text(j, i, text, ha="center", va="center", fontsize="small", color="white" if dark else "black")
            else:
                axis.add_patch(Rectangle(
                    (j - 0.5, i - 0.5), 1, 1, facecolor="0.85", edgecolor="0.5", hatch="//", lw=0))
                axis.text(j, i, text, ha="center", va="center", fontsize="small", color="0.2")
        axis.set_xticks(range(len(xs)), xs, rotation=45, fontsize="small")
        axis.set_yticks(range(len(ys)), ys, fontsize="small")
        axis.set_xlabel(entry["x"] + (" (log-spaced)" if entry.get("log_x") else ""))
        axis.set_ylabel(entry["y"])
        axis.set_title(_group_title(group_by, key), fontsize="small")
    shown = f"{entry['metric']} [{unit}]" if unit else entry["metric"]
    label = "fraction of cells completed" if status else f"{shown} (median over cells)"
    figure.colorbar(image, ax=list(axes), label=label)
    if not status and any(not math.isfinite(v) for v in values):
        figure.legend(handles=[Patch(facecolor="0.85", edgecolor="0.5", hatch="//",
                                     label="no finite value: every cell diverged or failed (see the status map)")],
                      loc="outside lower left", fontsize="small", frameon=False)
    figure.suptitle(f"{shown} over {entry['x']} and {entry['y']}" if not status
                    else f"cells completed over {entry['x']} and {entry['y']}")
    return figure


def _threshold_figure(entry: dict, rows: list[dict[str, str]], swept: list[float]):
    """First failures along x per group; ``swept`` (the x values of results.csv) sets the axis span."""
    group_by = list(entry.get("group_by", []))
    figure, (axis,) = _new_figure()
    for position, row in enumerate(rows):
        median = _number(row["first_failure_median"])
        low, high = _number(row["first_failure_min"]), _number(row["first_failure_max"])
        count, never = int(_number(row["count"])), int(_number(row["never_failed"]))
        label = _group_title(group_by, tuple(row[g] for g in group_by))
        colour = _rgb(plant_colour(row["plant"])) if "plant" in row else None
        if math.isfinite(median):
            axis.errorbar([median], [position], xerr=[[median - low], [high - median]], fmt="o", capsize=4,
                          color=colour)
        axis.annotate(f"{never} of {count} never failed" if never else f"{count} replicate(s)",
                      (1.0, position), xycoords=("axes fraction", "data"), xytext=(4, 0),
                      textcoords="offset points", va="center", fontsize="small")
        axis.axhline(position, color="0.9", lw=0.5, zorder=0)
        rows[position]["_label"] = label
    axis.set_yticks(range(len(rows)), [row["_label"] for row in rows], fontsize="small")
    axis.set_ylim(-0.5, len(rows) - 0.5)
    if swept:
        low, high = min(swept), max(swept)
        if entry.get("log_x") or (low > 0 and high / low >= 10):
            axis.set_xscale("log")
        axis.set_xlim(low / 1.2 if axis.get_xscale() == "log" else low - 0.05 * (high - low),
                      high * 1.2 if axis.get_xscale() == "log" else high + 0.05 * (high - low))
        axis.set_xticks(swept, [f"{v:g}" for v in swept])
        axis.minorticks_off()
    axis.set_xlabel(f"{entry['x']} at the first failure (median, min-max over replicates)")
    axis.set_title(f"first failure: {entry.get('failure', '')}", fontsize="small")
    axis.grid(alpha=0.3, axis="x")
    return figure


def sweep_report(folder: str | Path, out_dir: str | Path) -> list[Path]:
    """Draw every robustness map of a sweep folder (``maps/index.json``) and write its page.

    Raises
    ------
    ReportError
        If the folder has no readable map index, a listed map file is missing or lacks a column.
    """
    require_matplotlib()
    folder, out_dir = Path(folder), Path(out_dir)
    index_path = folder / "maps" / "index.json"
    try:
        index = json.loads(index_path.read_text())
        maps = list(index["maps"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ReportError([f"{index_path}: cannot read the map index ({err}) (expected the file a sweep writes)"]) from None
    results = folder / "results.csv"
    results_rows = _read_csv(results) if results.is_file() else []
    written, sections, problems = [], [], []
    for number, entry in enumerate(maps):
        path = folder / "maps" / str(entry.get("file", ""))
        kind = entry.get("kind")
        if kind not in ("grid", "threshold") or not path.is_file():
            problems.append(f"{index_path}: maps[{number}]: {path.name or '(no file)'} of kind {kind!r} "
                            "(expected an existing grid or threshold CSV)")
            continue
        rows = _read_csv(path)
        group_by = list(entry.get("group_by", []))
        if kind == "grid":
            _check_columns(path, rows, [*group_by, entry["x"], entry["y"], "value"])
            figure = _grid_figure(entry, rows)
            caption = (f"{entry['metric']}: median over the cells of each ({entry['x']}, {entry['y']})"
                       + (", as the fraction of cells that completed" if entry["metric"] == "status" else ""))
        else:
            _check_columns(path, rows, [*group_by, "count", "first_failure_median", "first_failure_min",
                                        "first_failure_max", "never_failed"])
            swept = sorted({v for v in (_number(row.get(entry["x"], "")) for row in results_rows) if math.isfinite(v)})
            figure = _threshold_figure(entry, rows, swept)
            caption = f"First failure along {entry['x']} ({entry.get('failure', '')})"
        stem = Path(path.name).stem
        written.append(_save(figure, out_dir / f"{stem}.png"))
        sections.append((stem, caption))
    if problems:
        raise ReportError(problems)
    body = (f"<p>Sweep <code>{html.escape(str(index.get('sweep', folder.name)))}</code>: {len(results_rows)} result rows "
            f"in <code>results.csv</code>, {len(sections)} map(s).</p>")
    written.append(_write_page(out_dir, f"wmr-mj sweep report: {index.get('sweep', folder.name)}", body, sections))
    return written


# ------------------------------------------------------------------ the page

_STYLE = ("body{font-family:sans-serif;max-width:1120px;margin:2em auto;padding:0 1em;color:#222}"
          "img{max-width:100%;border:1px solid #ddd}table{border-collapse:collapse}"
          "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}figure{margin:1.5em 0}")


def _write_page(out_dir: Path, title: str, body: str, sections: list[tuple[str, str]]) -> Path:
    """``index.html`` beside the figures: relative image names only, the style inline, no scripts."""
    figures = "".join(f'<figure id="{html.escape(stem)}"><img src="{html.escape(stem)}.png" alt="{html.escape(caption)}">'
                      f"<figcaption>{html.escape(caption)}</figcaption></figure>" for stem, caption in sections)
    page = (f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{_STYLE}</style></head><body><h1>{html.escape(title)}</h1>{body}{figures}</body></html>\n")
    return write_text(out_dir / PAGE_NAME, page)


def write_report(source: str | Path, out_dir: str | Path) -> list[Path]:
    """``run_report`` for an ``.rrd`` file, ``sweep_report`` for a sweep folder; the files written."""
    source, out_dir = Path(source), Path(out_dir)
    if not source.is_dir() and source.suffix != ".rrd":
        raise ReportError([f"{source}: neither an .rrd recording nor a sweep folder (expected one of the two)"])
    draw = sweep_report if source.is_dir() else run_report
    with atomic_folder(out_dir) as building:  # drawn whole, or nothing is left behind
        written = draw(source, building)
    return [out_dir / path.relative_to(building) for path in written]


def default_out_dir(source: str | Path) -> Path:
    """Where a report goes without ``--out-dir``: ``NAME_report/`` beside a recording, ``report/`` in a sweep."""
    source = Path(source)
    return source / "report" if source.is_dir() else source.with_name(f"{source.stem}_report")
