"""The paper's Figs. 3, 5 and 6 from both plants side by side, for the paper's controller and the completed one.

Fig. 3: the path of M against the reference (38) in the plane (x, y [m]); Fig. 5: the critic weights
W1, Fig. 6: the actor weights W2, over time [s]. Each PNG holds one controller, MuJoCo left and the
analytic plant right, drawn from the runs' kept rows (``recording.series_rate``). matplotlib (the
``[report]`` extra) is imported only through ``wmr_mj.outputs.report.require_matplotlib``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from wmr_mj.outputs.atomic import atomic_path
from wmr_mj.outputs.recording.blueprint import REFERENCE_COLOUR, component_shades, plant_colour
from wmr_mj.outputs.report import DPI, FIGURE_SIZE, require_matplotlib
from wmr_mj.run.result import Result
from wmr_mj.validate.claims import LEAST_SQUARES, PRINTED, PLANTS

# stem -> (the run key of ``wmr_mj.validate.claims``, what the figures call it)
CONTROLLERS = {
    "paper": (PRINTED.key, "the paper's controller as printed (paper_curve)"),
    "completed": (LEAST_SQUARES.key, "the completed controller learning online (paper_curve_learning, seed 0)"),
}
FIGURES = {
    "fig3": ("Fig. 3, tracking trajectory", "path"),
    "fig5": ("Fig. 5, critic NN weights W1", "critic_weights"),
    "fig6": ("Fig. 6, actor NN weights W2", "actor_weights"),
}


def _rgb(colour) -> tuple[float, ...]:
    return tuple(c / 255 for c in colour)


def _draw(axis, result: Result, quantity: str) -> None:
    if quantity == "path":
        axis.plot(result.reference[:, 0], result.reference[:, 1], color=_rgb(REFERENCE_COLOUR), label="reference (38)")
        axis.plot(result.states[:, 0], result.states[:, 1], color=_rgb(plant_colour(result.plant)), label="M")
        axis.plot(*result.states[0, :2], "o", color="black", label="start")
        axis.set_xlabel("x [m]")
        axis.set_ylabel("y [m]")
        axis.set_aspect("equal", adjustable="datalim")
        axis.legend(fontsize="small", frameon=False)
        return
    weights = result.signals.get(quantity)
    if weights is None:
        axis.text(0.5, 0.5, f"no {quantity} signal", ha="center", va="center", transform=axis.transAxes)
        return
    shades = component_shades(plant_colour(result.plant), weights.shape[1])
    for k in range(weights.shape[1]):
        axis.plot(result.time, weights[:, k], color=_rgb(shades[k]), label=f"{k + 1}")
    axis.set_xlabel("time [s]")
    axis.set_ylabel("weight")
    axis.legend(fontsize="x-small", frameon=False, ncol=3)


def write_figures(results: Mapping[str, Mapping[str, Result]], out_dir: Path) -> list[tuple[str, str]]:
    """Draw every figure whose runs were kept; returns (file name, caption) of each PNG written."""
    figure_class = require_matplotlib()
    written = []
    for controller, (key, label) in CONTROLLERS.items():
        runs = results.get(key, {})
        plants = [p for p in PLANTS if p in runs]
        if not plants:
            continue
        for stem, (title, quantity) in FIGURES.items():
            figure = figure_class(figsize=(FIGURE_SIZE[0] * 1.3, FIGURE_SIZE[1]), dpi=DPI, layout="constrained")
            axes = figure.subplots(1, len(plants), squeeze=False).ravel()
            for axis, plant in zip(axes, plants):
                result = runs[plant]
                ending = "" if result.status == "completed" else f", {result.status} ({result.cause}) at {result.end_time:.2f} s"
                axis.set_title(f"{plant}{ending}", fontsize="medium")
                _draw(axis, result, quantity)
            figure.suptitle(f"{title}: {label}")
            name = f"{stem}_{controller}.png"
            with atomic_path(out_dir / name) as temporary:
                figure.savefig(temporary, format="png")
            written.append((name, f"{title}: {label}; left to right: {', '.join(plants)}"))
    return written
