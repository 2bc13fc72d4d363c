"""One scenario, run on each of its plants: independent closed loops with identical controllers and seeds.

Each run keeps the rows of its ``Result`` at the scenario's ``recording.series_rate``; its metrics,
the true lumped d and (through ``recording``) the Rerun recording are built from the full-rate
chunks while it runs. Of the MuJoCo run, M's path and the slip stay at every step
(``FullRateTrace``) for the gap metric and the slip replay of the analytic plant.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from controllers.wmr.batch import batch_key as controller_batch_key
from controllers.wmr.irl_do import IrlDoController
from controllers.wmr.lqr_reference import learning_distances
from controllers.wmr.along_run import lumped_disturbance_along_run
from controllers.wmr.tracking import TrackingLayer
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
                cell = _Cell(scenario, name, order, trace, initial, results.get("mujoco"), recording)
                trace = cell.trace if cell.trace is not None else trace
                with signals.closed_loop(progress_factory(name) if progress_factory else None) as progress:
                    result = simulate(
                        cell.plant,
                        cell.controller,
                        build.trajectory(scenario),
                        initial_pose=scenario.initial_pose,
                        duration=cell.duration,
                        control_period=scenario.control_period,
                        seed=scenario.seed,
                        limits=scenario.limits,
                        progress=progress,
                        record_stride=cell.record_stride,
                        derived=cell.derived,
                        consumers=cell.consumers,
                    )
            except KeyboardInterrupt:  # only without signals.install (the library used from Python)
                if not results:
                    raise
                break
            results[name] = result
            measured[name], summaries[name], learned_weights = cell.conclude(result)
            if learned_weights is not None:
                weights[name] = learned_weights
            if result.status == "interrupted":
                break
    checks = {name: metrics.check(m, scenario.expect.for_plant(name)) for name, m in measured.items()}
    return Outcome(scenario, results, measured, checks, summaries, weights, learning)


class _Cell:
    """One closed loop of a scenario on one plant, built for a run: its plant, controller, duration and
    the consumers of its chunks (metrics, signal summary, the MuJoCo run's full-rate trace when the
    analytic run needs it, a recording); ``conclude`` turns its ``Result`` into what ``Outcome`` holds."""

    def __init__(self, scenario: Scenario, name: str, order: Sequence[str], trace: "FullRateTrace | None",
                 initial: WeightSet | None, mujoco_result: Result | None,
                 recording: Callable[[str], Consumer] | None) -> None:
        self.scenario, self.name, self.initial = scenario, name, initial
        self.plant = build.plant(scenario, name, mujoco_result=trace)
        self.controller = build.controller(scenario, name, initial)
        self.core = getattr(self.controller, "inner", self.controller)  # behind its sensing loop (wmr_mj.sensing.loop)
        self.duration = _duration(scenario, name, mujoco_result)
        rows = step_count(self.duration, scenario.dt) + 1
        self.accumulator = metrics.Accumulator(rows, scenario.expect.for_plant(name).after or 0.0,
                                               None if trace is None else trace.position, scenario.terrain.patches)
        self.signal_summary = metrics.SignalSummary(self.accumulator.after)
        self.consumers: list[Consumer] = [self.accumulator, self.signal_summary]
        self.trace: FullRateTrace | None = None
        if name == "mujoco" and len(order) > 1:
            self.trace = FullRateTrace(rows)
            self.consumers.append(self.trace)
        if recording is not None:
            self.consumers.append(recording(name))
        self.record_stride = stride(scenario.recording.series_rate, scenario.dt)
        self.derived = _derived_signals(self.core)

    def conclude(self, result: Result) -> tuple[metrics.Metrics, dict, WeightSet | None]:
        """The run's metrics, signal summary and final weights (those of an IRL+DO controller that did not fail)."""
        core = self.core
        learned = None
        if isinstance(core, IrlDoController) and not core.settings.frozen:
            try:
                learned = learning_distances(core)
            except ValueError:  # no LQR reference to measure against (L = 0, the printed controller)
                pass
        final = core.weight_set() if isinstance(core, IrlDoController) and result.status != FAILED else None
        return self.accumulator.metrics(learned), self.signal_summary.to_dict(), final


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
    """Signal ``d_true``: the lumped d of (14) the run really had, for the controller's E and Z.

    It is what the observer's ``d_hat`` estimates (``controllers.wmr.along_run.lumped_disturbance_along_run``,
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


def run_batch(scenarios: Sequence[Scenario], batch_size: int | None = None, nthread: int = 1) -> list[Outcome]:
    """Run each scenario on each of its plants as ``run_scenario`` does, the closed loops of many scenarios
    stepped together in batches (``wmr_mj.run.batch``); one ``Outcome`` per scenario, in order.

    Cells (a scenario on one plant) share a batch when they share what must be equal: the plant kind
    and its compiled model (``wmr_mj.plants.mujoco_batch.batch_key``), the time step and the control
    period. The MuJoCo cells run on ``mujoco.batch``; the analytic ones (and MuJoCo cells behind
    motors, ``actuation``) step their single plants cell by cell inside the batch. Within a batch the
    cells of one controller kind (type, name, signals, ``controllers.wmr.batch.batch_key``) are one
    sub-batch of the controllers (``wmr_mj.run.sub_batches.SubBatches`` when there are several): a
    kind that its type's registered ``batch_factory`` can take runs on that one batch controller (the
    built-in reference, Kanayama and IRL+DO, frozen or learning: vectorised over the cells); the others
    (plug-ins without one, sensing on, initial weights from a learning stage) call each cell's own
    controller (``wmr_mj.run.batch.per_cell``). The MuJoCo runs come first (an analytic run may replay
    their slip and measures its gap to them); learning stages (``controller.initial_weights_from``)
    run as a batch of their own before.

    Parameters
    ----------
    scenarios : resolved scenarios.
    batch_size : most cells per batch (default: all cells of a group in one batch).
    nthread : threads of each MuJoCo batch.
    """
    n = len(scenarios)
    orders = [plant_order(s) for s in scenarios]
    results: list[dict[str, Result]] = [{} for _ in range(n)]
    measured: list[dict[str, metrics.Metrics]] = [{} for _ in range(n)]
    summaries: list[dict[str, dict]] = [{} for _ in range(n)]
    weights: list[dict[str, WeightSet]] = [{} for _ in range(n)]
    learning: list[dict[str, dict[str, object]]] = [{} for _ in range(n)]
    traces: list[FullRateTrace | None] = [None] * n
    stopped = [False] * n  # a learning stage that ended without weights stops the scenario's later plants
    for name in ("mujoco", "analytic"):
        members = [i for i in range(n) if name in orders[i] and not stopped[i]]
        initial: dict[int, WeightSet] = {}
        stages = [(i, build.learning_stage(scenarios[i], name)) for i in members]
        stages = [(i, stage) for i, stage in stages if stage is not None]
        if stages:
            for (i, stage), first in zip(stages, run_batch([stage for _, stage in stages], batch_size, nthread)):
                if name in first.results:
                    run = first.results[name]
                    learning[i][name] = {"scenario": stage.name, "status": run.status, "cause": run.cause,
                                         "end_time": run.end_time}
                if first.weights.get(name) is None:
                    stopped[i] = True
                else:
                    initial[i] = first.weights[name]
            members = [i for i in members if not stopped[i]]
        cells = {i: _Cell(scenarios[i], name, orders[i], traces[i], initial.get(i), results[i].get("mujoco"), None)
                 for i in members}
        for i, cell in cells.items():
            if cell.trace is not None:
                traces[i] = cell.trace
        groups: dict[tuple, list[int]] = {}
        for i, cell in cells.items():
            groups.setdefault(_plant_group(cell), []).append(i)
        kinds = list(dict.fromkeys(_controller_group(cell) for cell in cells.values()))
        for ids in groups.values():
            ids.sort(key=lambda i: kinds.index(_controller_group(cells[i])))  # each kind's cells together
            size = batch_size or len(ids)
            for start in range(0, len(ids), size):
                part = ids[start:start + size]
                for i, result in zip(part, _run_cells([cells[i] for i in part], nthread)):
                    results[i][name] = result
                    measured[i][name], summaries[i][name], final = cells[i].conclude(result)
                    if final is not None:
                        weights[i][name] = final
    outcomes = []
    for i, scenario in enumerate(scenarios):
        checks = {name: metrics.check(m, scenario.expect.for_plant(name)) for name, m in measured[i].items()}
        outcomes.append(Outcome(scenario, results[i], measured[i], checks, summaries[i], weights[i], learning[i]))
    return outcomes


def _plant_group(cell: _Cell) -> tuple:
    """What cells must share to run in one batch (``run_batch``): the plant's kind and model, the time
    step and the control period."""
    from wmr_mj.plants.batching import group_key

    scenario = cell.scenario
    return cell.name, scenario.dt, scenario.control_period, group_key(cell.plant)


def _controller_group(cell: _Cell) -> tuple:
    """What the cells of one sub-batch of the controllers (``wmr_mj.run.sub_batches``) must share:
    the controller's type, name, signals and batched form."""
    scenario = cell.scenario
    return (scenario.controller.type, cell.controller.name, tuple(cell.controller.signal_sizes.items()),
            _batchable(cell), controller_batch_key(cell.controller))


def _batchable(cell: _Cell) -> bool:
    """Whether the type's ``batch_factory`` may take the cell: not with sensing on (the sensing loop is
    per robot) or initial weights from a learning stage (handed to the per-cell factory as a file). A
    learning IRL+DO cell is concluded from the per-robot controller its batch was built from, which
    gets the final weights and the least-squares record back as the cell ends
    (``controllers.wmr.batch.LearningIrlDoBatch.hand_back``)."""
    return not (cell.scenario.sensing.active or cell.initial is not None)


def _batch_controller(cells: Sequence[_Cell]):
    """The batch controller of one group: its type's ``batch_factory`` over the cells' contexts where
    ``_batchable`` (each cell's ``core`` becomes the per-robot controller the batch was built from,
    for ``conclude``), else each cell's own controller called cell by cell."""
    from wmr_mj.run.batch import per_cell
    from wmr_mj.scenario.registry import CONTROLLERS

    entry = CONTROLLERS.entry(cells[0].scenario.controller.type)
    if entry.batch_factory is None or not _batchable(cells[0]):
        return per_cell([c.controller for c in cells])
    batch = entry.batch_factory([build.controller_context(c.scenario, c.name) for c in cells])
    built = getattr(batch, "cells", None)
    if built is not None and len(built) == len(cells):
        for cell, controller in zip(cells, built):
            cell.core = controller
    return batch


def _run_cells(cells: Sequence[_Cell], nthread: int) -> list[Result]:
    """The closed loops of ``cells`` (one batch group) stepped together; their Results in order."""
    from wmr_mj.plants.batching import batch_plant
    from wmr_mj.run.batch import simulate_batch
    from wmr_mj.run.sub_batches import SubBatches

    plant = batch_plant([c.plant for c in cells], nthread)
    scenarios = [c.scenario for c in cells]
    parts = [_batch_controller(list(kind)) for _, kind in itertools.groupby(cells, key=_controller_group)]
    controller = parts[0] if len(parts) == 1 else SubBatches(parts)
    return simulate_batch(
        plant, controller, [build.trajectory(s) for s in scenarios], np.array([s.initial_pose for s in scenarios]),
        [c.duration for c in cells], control_period=scenarios[0].control_period, seeds=[s.seed for s in scenarios],
        limits=[s.limits for s in scenarios], record_strides=[c.record_stride for c in cells],
        derived=[c.derived for c in cells], consumers=[c.consumers for c in cells])
