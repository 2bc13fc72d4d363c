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
    slip_contact.png      longitudinal and lateral slip, normal force, wheel contact
"""

from __future__ import annotations

import csv
import html
import json
import math
import os
import stat
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wmr_mj.checks.limits import file_kind
from wmr_mj.outputs.atomic import atomic_folder, atomic_path, write_text
from wmr_mj.outputs.recording.blueprint import REFERENCE_COLOUR, REFERENCE_WEIGHTS_ENTITY, component_shades, plant_colour
from wmr_mj.outputs.recording.reader import read_all_series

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


def _new_figure(rows: int = 1, columns: int = 1, sharex: bool = True):
    figure = require_matplotlib()(figsize=(FIGURE_SIZE[0], FIGURE_SIZE[1] * (1 if rows == 1 else 0.45 * rows + 0.2)),
                           dpi=DPI, layout="constrained")
    axes = figure.subplots(rows, columns, sharex=sharex, squeeze=False)
    return figure, axes.ravel()


def _blank_figure():
    """A figure whose drawing function makes its own subplots."""
    return require_matplotlib()(figsize=(FIGURE_SIZE[0] * 1.2, FIGURE_SIZE[1] * 1.1), dpi=DPI, layout="constrained")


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


def _plot_components(run: RunRecording, axis, entity: str, styles: dict | None = None, prefix: str = "",
                     components: Sequence[int] | None = None, transform: Callable | None = None) -> bool:
    """Every plant's ``entity`` on ``axis`` in its shades; False if no plant logged it."""
    drawn = False
    for plant in run.plants:
        full = f"/{plant}/{entity}"
        if not run.has(full):
            continue
        times, values = run.series(full)
        labels = run.labels(plant, entity)
        chosen = range(values.shape[1]) if components is None else components
        colours = _shades(plant, len(chosen))
        for colour, k in zip(colours, chosen):
            data = values[:, k] if transform is None else transform(values[:, k])
            axis.plot(times, data, **{"color": colour, "lw": 1.0, **(styles or {})}, label=f"{plant} {prefix}{labels[k]}")
        drawn = True
    return drawn


def _figure_tracking_error(run: RunRecording, figure) -> None:
    axis = figure.axes[0]
    for plant in run.plants:
        times, error = run.series(f"/{plant}/tracking/position_error")
        error = error[:, 0]
        colour = _rgb(plant_colour(plant))
        axis.semilogy(times, np.where(error > 0, error, np.nan), color=colour, lw=1.0, label=f"{plant} |p_T - p_P|")
        last_half = times >= 0.5 * times[-1]
        # Only a completed run has a steady state (a diverged one's "last half" is its collapse).
        if run.info[plant].get("status") == "completed" and last_half.any() and np.isfinite(error[last_half]).all():
            rms = float(np.sqrt(np.mean(error[last_half] ** 2)))
            axis.hlines(rms, times[last_half][0], times[-1], colors=[colour], linestyles="dashed", lw=1.0,
                        label=f"{plant} RMS last half {rms * 1e3:.3g} mm")
    axis.set_ylabel("position error [m] (log)")
    _time_axes([axis], "tracking error of the tracked point P")
    _legend(axis)


def _figure_error_coordinates(run: RunRecording, figure) -> None:
    axis = figure.axes[0]
    entity = "signals/zeta" if any(run.has(f"/{p}/signals/zeta") for p in run.plants) else "signals/e_p"
    _plot_components(run, axis, entity)
    axis.set_yscale("symlog", linthresh=1e-4)
    axis.set_ylabel("error coordinates (symlog)")
    _time_axes([axis], "error coordinates zeta = (e, e' + lambda e)" if entity.endswith("zeta") else "e_p")
    _legend(axis)


def _figure_torques(run: RunRecording, figure) -> None:
    axes = figure.axes
    for side, axis in zip((0, 1), axes[:2]):
        _plot_components(run, axis, "torques/applied", components=[side])
        _plot_components(run, axis, "torques/commanded", components=[side], styles={"ls": "--", "alpha": 0.7})
        axis.set_ylabel("[N m]")
        _legend(axis)
    _plot_components(run, axes[2], "torques/disturbance")
    axes[2].set_ylabel("tau_d [N m]")
    _legend(axes[2])
    axes[0].set_title("wheel torques: applied (solid), commanded (dashed); input disturbance tau_d (4)")
    _time_axes(axes)


def _figure_weights(run: RunRecording, figure) -> None:
    """One column per plant (its shades, dark to light in basis order), W1 above W2; LQR W* dashed."""
    plants = [p for p in run.plants if run.has(f"/{p}/signals/critic_weights")]
    axes = np.asarray(figure.subplots(2, len(plants), sharex=True, squeeze=False))
    for column, plant in enumerate(plants):
        for row, (entity, title) in enumerate((("signals/critic_weights", "critic weights W1"),
                                               ("signals/actor_weights", "actor weights W2"))):
            axis = axes[row, column]
            times, values = run.series(f"/{plant}/{entity}")
            terms = [label.split(" ", 1)[-1] for label in run.labels(plant, entity)]
            for colour, k in zip(_shades(plant, values.shape[1]), range(values.shape[1])):
                axis.plot(times, values[:, k], color=colour, lw=1.0, label=terms[k])
            reference = f"/{plant}/{REFERENCE_WEIGHTS_ENTITY}"
            if run.has(reference):
                ref_times, ref_values = run.series(reference)
                for colour, k in zip(_shades(plant, ref_values.shape[1]), range(ref_values.shape[1])):
                    axis.plot(ref_times, ref_values[:, k], color=colour, lw=0.8, ls="--",
                              label="LQR W* (dashed)" if k == 0 else None)
            axis.set_title(f"{plant}: {title}", fontsize="medium")
            axis.grid(alpha=0.3)
        axes[-1, column].set_xlabel("sim time [s]")
    _legend(axes[0, -1])


def _figure_observer(run: RunRecording, figure) -> None:
    axes = figure.axes
    for k, axis in enumerate(axes):
        _plot_components(run, axis, "signals/d_hat", components=[k], prefix="d_hat ")
        _plot_components(run, axis, "signals/d_true", components=[k], prefix="d ", styles={"ls": "--"})
        axis.set_ylabel(f"component {k + 1}")
        _legend(axis)
    axes[0].set_title("observer: d_hat (solid) against the true lumped d of (15) (dashed)")
    _time_axes(axes)


def _figure_slip_contact(run: RunRecording, figure) -> None:
    axes = figure.axes
    for axis, entity, unit in zip(axes, ("slip/longitudinal", "slip/lateral", "contact/normal_force",
                                         "contact/wheel_contact"), ("[m/s]", "[m/s]", "[N]", "1 = touching")):
        if _plot_components(run, axis, entity):
            _legend(axis)
        axis.set_ylabel(f"{entity.split('/')[1].replace('_', ' ')}\n{unit}")
    axes[0].set_title("slip, normal force and contact (a plant that does not model one logs none)")
    _time_axes(axes)


@dataclass(frozen=True)
class RunFigure:
    """One PNG of a run report: its file stem, caption, subplot rows (0: the drawing makes its own),
    drawing and the entities it needs."""

    stem: str
    caption: str
    rows: int
    draw: Callable[[RunRecording, object], None]
    needs: tuple[str, ...]


RUN_FIGURES = (
    RunFigure("path", "Path of every plant's axle midpoint M over the reference (seen from above).", 1,
              _figure_path, ("top_view/path_m",)),
    RunFigure("tracking_error", "Position error of the tracked point on a log scale; dashed: the RMS over the "
              "last half of the run.", 1, _figure_tracking_error, ("tracking/position_error",)),
    RunFigure("error_coordinates", "The controller's error coordinates (symmetric log scale: linear within "
              "0.1 mm).", 1, _figure_error_coordinates, ("signals/zeta", "signals/e_p")),
    RunFigure("torques", "Wheel torques, right and left, and the input disturbance.", 3, _figure_torques,
              ("torques/applied",)),
    RunFigure("weights", "Critic and actor weights, one shade per basis term; the LQR reference weights "
              "dashed where the recording holds them.", 0, _figure_weights, ("signals/critic_weights",)),
    RunFigure("observer", "Disturbance estimate against the true lumped disturbance.", 2, _figure_observer,
              ("signals/d_hat",)),
    RunFigure("slip_contact", "Slip velocities, normal forces and wheel contact.", 4, _figure_slip_contact,
              ("slip/longitudinal",)),
)


def _save(figure, target: Path) -> Path:
    with atomic_path(target) as partial:
        figure.savefig(partial, format="png")
    return target


def _run_table(run: RunRecording) -> str:
    rows = []
    for plant in run.plants:
        info = run.info[plant]
        times, error = run.series(f"/{plant}/tracking/position_error")
        # The run's own RMS over [after, end] at the full rate when the recording holds it (wmr-mj run
        # writes it), else the RMS of the recorded (possibly decimated) rows over the last half.
        after = float(info.get("after", 0.5 * times[-1]))
        window = times >= after
        completed = info.get("status") == "completed" and window.any()
        rms = (float(info["rms_error"]) if "rms_error" in info else float(np.sqrt(np.mean(error[window, 0] ** 2))))
        rms = f"{rms * 1e3:.4g}" if completed else "-"
        cells = [plant, info.get("controller", ""), info.get("status", ""), info.get("cause", "") or "",
                 f"{float(info.get('end_time', times[-1])):.3f}", f"{after:.3g}", rms,
                 f"{float(np.nanmax(error[:, 0])) * 1e3:.4g}"]
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>")
    head = "".join(f"<th>{h}</th>" for h in ("plant", "controller", "status", "cause", "end time [s]",
                                             "after [s]", "RMS error over [after, end] [mm]", "max error [mm]"))
    return f"<table><tr>{head}</tr>{''.join(rows)}</table>"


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
    for spec in RUN_FIGURES:
        if not any(run.has(f"/{plant}/{entity}") or f"/{plant}/{entity}" in run.static
                   for plant in run.plants for entity in spec.needs):
            continue
        figure = _new_figure(spec.rows, sharex=spec.stem != "path")[0] if spec.rows else _blank_figure()
        spec.draw(run, figure)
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
    group_by = list(entry.get("group_by", []))
    groups = _groups(rows, group_by)
    xs, ys = _axis_values(rows, entry["x"]), _axis_values(rows, entry["y"])
    figure, axes = _new_figure(1, len(groups), sharex=False)
    figure.set_size_inches(max(FIGURE_SIZE[0], 4.2 * len(groups)), FIGURE_SIZE[1])
    status = entry["metric"] == "status"
    values = [_number(row["value"]) for row in rows]
    finite = [v for v in values if math.isfinite(v)]
    log_colour = not status and finite and min(finite) > 0 and max(finite) / min(finite) > 100
    low, high = (0.0, 1.0) if status else (min(finite, default=0.0), max(finite, default=1.0))
    from matplotlib.colors import LogNorm, Normalize

    norm = LogNorm(low, high) if log_colour else Normalize(low, high if high > low else low + 1)
    image = None
    for axis, (key, members) in zip(axes, groups.items()):
        table = np.full((len(ys), len(xs)), np.nan)
        for row in members:
            table[ys.index(row[entry["y"]]), xs.index(row[entry["x"]])] = _number(row["value"])
        image = axis.imshow(table, origin="lower", aspect="auto", norm=norm,
                            cmap="RdYlGn" if status else "viridis")
        for (i, j), value in np.ndenumerate(table):
            if math.isfinite(value):
                axis.text(j, i, f"{value:.3g}", ha="center", va="center", fontsize="x-small", color="white"
                          if not status else "black")
        axis.set_xticks(range(len(xs)), xs, rotation=45, fontsize="small")
        axis.set_yticks(range(len(ys)), ys, fontsize="small")
        axis.set_xlabel(entry["x"] + (" (log-spaced)" if entry.get("log_x") else ""))
        axis.set_ylabel(entry["y"])
        axis.set_title(_group_title(group_by, key), fontsize="small")
    label = "fraction completed" if status else f"{entry['metric']} (median over cells)"
    figure.colorbar(image, ax=list(axes), label=label)
    figure.suptitle(f"{entry['metric']} over {entry['x']} and {entry['y']}")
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
