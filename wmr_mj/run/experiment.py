"""One scenario, run on each of its plants: independent closed loops with identical controllers and seeds.

Each run keeps the rows of its ``Result`` at the scenario's ``recording.series_rate``; its metrics,
the true lumped d and (through ``recording``) the Rerun recording are built from the full-rate
chunks while it runs. Of the MuJoCo run, M's path and the slip stay at every step
(``FullRateTrace``) for the gap metric and the slip replay of the analytic plant.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from controllers.wmr.irl_do import IrlDoController
from controllers.wmr.lqr_reference import learning_distances
from controllers.wmr.tracking import TrackingLayer, lumped_disturbance_along_run
from controllers.weights_io import WeightSet, weights_path
from wmr_mj.compose import build
from wmr_mj.run import metrics, signals
from wmr_mj.run.record import Chunk, Consumer, stride
from wmr_mj.run.result import FAILED, Result
from wmr_mj.run.runner import simulate
from wmr_mj.scenario.run_sections import step_count
from wmr_mj.scenario.definition import Scenario


@dataclass
class Outcome:
    """Everything one scenario run produced, by plant name (``weights``: the final weights of each
    plant's IRL+DO controller, those the scenario saves written by
    ``wmr_mj.outputs.summary.scenario_outputs``; ``learning``: how the learning stage of each plant
    ended when its initial weights come from another scenario, ``controller.initial_weights_from``)."""

    scenario: Scenario
    results: dict[str, Result]
    metrics: dict[str, metrics.Metrics]
    checks: dict[str, list[metrics.Check]]
    signals: dict[str, dict[str, dict[str, list[float]]]] = field(default_factory=dict)  # SignalSummary.to_dict
    weights: dict[str, WeightSet] = field(default_factory=dict)
    learning: dict[str, dict[str, object]] = field(default_factory=dict)


def plant_order(scenario: Scenario, plants: Sequence[str] | None = None) -> list[str]:
    """The plants to run, MuJoCo first when the analytic plant replays its slip."""
    chosen = list(plants) if plants else list(scenario.plants)
    unknown = [p for p in chosen if p not in scenario.plants]
    if unknown:
        raise ValueError(f"plants {unknown}: not in the scenario's plants {list(scenario.plants)}")
    if scenario.slip.type == "replay" and "analytic" in chosen and "mujoco" not in chosen:
        chosen.insert(0, "mujoco")
    return sorted(chosen, key=lambda p: p != "mujoco")


def weights_paths(scenario: Scenario, plants: Sequence[str] | None = None) -> dict[str, Path]:
    """The weights file of each plant's run when the controller section sets ``save_weights``
    (``_<plant>`` added to its stem, ``.npz`` its suffix), else an empty mapping."""
    target = getattr(scenario.controller.params, "save_weights", None)
    if target is None:
        return {}
    path = Path(target)
    return {name: weights_path(path.with_name(f"{path.stem}_{name}")) for name in plant_order(scenario, plants)}


def _duration(scenario: Scenario, plant: str, mujoco_result: Result | None) -> float:
    """The scenario's duration; an analytic run replaying MuJoCo's slip stops where MuJoCo's run ended."""
    if plant == "analytic" and scenario.slip.type == "replay" and mujoco_result is not None:
        return min(scenario.duration, max(mujoco_result.end_time, scenario.dt))
    return scenario.duration


def run_scenario(scenario: Scenario, plants: Sequence[str] | None = None,
                 progress_factory: Callable[[str], Callable[[float], None]] | None = None,
                 recording: Callable[[str], Consumer] | None = None) -> Outcome:
    """Run ``scenario`` on each plant (default: all of its plants) and check its ``expect`` bounds.

    Parameters
    ----------
    scenario : the resolved scenario.
    plants : a subset of the scenario's plants.
    progress_factory : given a plant name, returns a progress callback for its run.
    recording : given a plant name, returns a consumer of its run's chunks (e.g.
        ``wmr_mj.outputs.recording.writer.RecordingWriter.plant``), called as the run goes.
    """
    results: dict[str, Result] = {}
    measured: dict[str, metrics.Metrics] = {}
    summaries: dict[str, dict] = {}
    weights: dict[str, WeightSet] = {}
    learning: dict[str, dict[str, object]] = {}
    order = plant_order(scenario, plants)
    trace: FullRateTrace | None = None
    with signals.deferred():  # a signal reaches only the closed loops (signals.closed_loop), never the setup
        for name in order:
            if signals.pending():
                break  # a signal while the previous plant's run was being finished: no new run starts
            try:
                stage = build.learning_stage(scenario, name)
                initial = None
                if stage is not None:  # its initial weights are the final weights of another scenario's run
                    first = run_scenario(stage, [name], None if progress_factory is None else
                                         lambda plant: progress_factory(f"{plant} learning ({stage.name})"))
                    if name in first.results:
                        run = first.results[name]
                        learning[name] = {"scenario": stage.name, "status": run.status, "cause": run.cause,
                                          "end_time": run.end_time}
                    initial = first.weights.get(name)
                    if initial is None or signals.pending():
                        break  # interrupted (or its controller raised): this plant's run cannot start
                plant = build.plant(scenario, name, mujoco_result=trace)
                controller = build.controller(scenario, name, initial)
                core = getattr(controller, "inner", controller)  # behind its sensing loop (wmr_mj.sensing.loop)
                duration = _duration(scenario, name, results.get("mujoco"))
                rows = step_count(duration, scenario.dt) + 1
                accumulator = metrics.Accumulator(rows, scenario.expect.for_plant(name).after or 0.0,
                                                  None if trace is None else trace.position, scenario.terrain.patches)
                signal_summary = metrics.SignalSummary(accumulator.after)
                consumers: list[Consumer] = [accumulator, signal_summary]
                if name == "mujoco" and len(order) > 1:
                    trace = FullRateTrace(rows)
                    consumers.append(trace)
                if recording is not None:
                    consumers.append(recording(name))
                with signals.closed_loop(progress_factory(name) if progress_factory else None) as progress:
                    result = simulate(
                        plant,
                        controller,
                        build.trajectory(scenario),
                        initial_pose=scenario.initial_pose,
                        duration=duration,
                        control_period=scenario.control_period,
                        seed=scenario.seed,
                        limits=scenario.limits,
                        progress=progress,
                        record_stride=stride(scenario.recording.series_rate, scenario.dt),
                        derived=_derived_signals(core),
                        consumers=consumers,
                    )
            except KeyboardInterrupt:  # only without signals.install (the library used from Python)
                if not results:
                    raise
                break
            results[name] = result
            learned = None
            if isinstance(core, IrlDoController) and not core.settings.frozen:
                try:
                    learned = learning_distances(core)
                except ValueError:  # no LQR reference to measure against (L = 0, the printed controller)
                    pass
            measured[name] = accumulator.metrics(learned)
            summaries[name] = signal_summary.to_dict()
            if isinstance(core, IrlDoController) and result.status != FAILED:
                weights[name] = core.weight_set()  # not the weights of a controller that raised
            if result.status == "interrupted":
                break
    checks = {name: metrics.check(m, scenario.expect.for_plant(name)) for name, m in measured.items()}
    return Outcome(scenario, results, measured, checks, summaries, weights, learning)


class FullRateTrace:
    """M's path and the slip of a run at every step: what the runs after MuJoCo's need of it.

    A chunk consumer; ``time``, ``position`` (M, for the gap metric), ``slip_longitudinal`` and
    ``slip_lateral`` (for ``ReplayedSlip``) cover the rows so far. 40 bytes per step.
    """

    def __init__(self, capacity: int) -> None:
        self._values = np.empty((capacity, 5))
        self._rows, self._dt = 0, 0.0

    def __call__(self, chunk: Chunk) -> None:
        r, start = chunk.rows, chunk.start
        stop = start + len(r.time)
        block = self._values[start:stop]
        block[:, :2] = r.states[:, :2]
        block[:, 2:4] = r.slip_longitudinal
        block[:, 4] = r.slip_lateral
        self._rows, self._dt = stop, r.dt

    @property
    def time(self) -> np.ndarray:
        return np.arange(self._rows) * self._dt

    @property
    def position(self) -> np.ndarray:
        return self._values[:self._rows, :2]

    @property
    def slip_longitudinal(self) -> np.ndarray:
        return self._values[:self._rows, 2:4]

    @property
    def slip_lateral(self) -> np.ndarray:
        return self._values[:self._rows, 4]


def _derived_signals(controller) -> list:
    """``d_true`` for controllers built on the tracking layer; nothing for the others."""
    layer = getattr(controller, "layer", None)
    return [TrueLumpedDisturbance(layer)] if isinstance(layer, TrackingLayer) else []


class TrueLumpedDisturbance:
    """Signal ``d_true``: the lumped d of (15) the run really had, for the controller's E and Z.

    It is what the observer's ``d_hat`` estimates (``controllers.wmr.tracking.lumped_disturbance_along_run``,
    from finite differences of zeta2 at the midpoint of each step), computed chunk by chunk on a
    twin of the controller's tracking layer (a ``wmr_mj.run.record.DerivedSignal``). The run's last
    row repeats the one before; a run of one row has NaN.
    """

    name, size = "d_true", 2

    def __init__(self, layer: TrackingLayer) -> None:
        self._twin = TrackingLayer(layer.model, look_ahead=layer.look_ahead, lam=layer.lam,
                                   det_threshold=layer.det_threshold, damping=layer.damping,
                                   singularity=layer.singularity, velocity_source=layer.velocity_source)
        self._started = False

    def fill(self, span: Result, offset: int, final: bool, out: np.ndarray) -> None:
        if len(span.time) - offset >= 2:
            part = slice(offset, None)
            reference = span.reference[part]
            out[part] = lumped_disturbance_along_run(
                self._twin, span.time[part], span.pose[part], span.velocity[part], span.states[part, 5:7],
                reference[:, :2], reference[:, 2:4], span.inputs[part], reset=not self._started)
            self._started = True
        elif offset:
            out[offset:] = out[offset - 1]
