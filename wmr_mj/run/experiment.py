"""One scenario, run on each of its plants: independent closed loops with identical controllers and seeds."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from controllers.wmr.irl_do import IrlDoController
from controllers.wmr.lqr_reference import learning_distances
from controllers.wmr.tracking import TrackingLayer, lumped_disturbance_along_run
from controllers.weights_io import WeightSet, weights_path
from wmr_mj.scenario import build
from wmr_mj.run import metrics, signals
from wmr_mj.run.result import Result
from wmr_mj.run.runner import simulate
from wmr_mj.scenario.definition import Scenario


@dataclass
class Outcome:
    """Everything one scenario run produced, by plant name (``weights``: the final weights of each
    plant's controller when the scenario saves them, written by ``wmr_mj.outputs.summary.write_outputs``)."""

    scenario: Scenario
    results: dict[str, Result]
    metrics: dict[str, metrics.Metrics]
    checks: dict[str, list[metrics.Check]]
    weights: dict[str, WeightSet] = field(default_factory=dict)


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
                 progress_factory: Callable[[str], Callable[[float], None]] | None = None) -> Outcome:
    """Run ``scenario`` on each plant (default: all of its plants) and check its ``expect`` bounds.

    Parameters
    ----------
    scenario : the resolved scenario.
    plants : a subset of the scenario's plants.
    progress_factory : given a plant name, returns a progress callback for its run.
    """
    results: dict[str, Result] = {}
    weights: dict[str, WeightSet] = {}
    learning: dict[str, dict[str, float]] = {}
    with signals.deferred():  # a signal reaches only the closed loops (signals.closed_loop), never the setup
        for name in plant_order(scenario, plants):
            if signals.pending():
                break  # a signal while the previous plant's run was being finished: no new run starts
            try:
                plant = build.plant(scenario, name, mujoco_result=results.get("mujoco"))
                controller = build.controller(scenario, name)
                with signals.closed_loop(progress_factory(name) if progress_factory else None) as progress:
                    results[name] = simulate(
                        plant,
                        controller,
                        build.trajectory(scenario),
                        initial_pose=scenario.initial_pose,
                        duration=_duration(scenario, name, results.get("mujoco")),
                        control_period=scenario.control_period,
                        seed=scenario.seed,
                        limits=scenario.limits,
                        progress=progress,
                    )
            except KeyboardInterrupt:  # only without signals.install (the library used from Python)
                if not results:
                    raise
                break
            core = getattr(controller, "inner", controller)  # behind its sensing loop (wmr_mj.sensing.loop)
            _add_true_lumped_disturbance(results[name], core)
            if isinstance(core, IrlDoController) and not core.settings.frozen:
                try:
                    learning[name] = learning_distances(core)
                except ValueError:  # no LQR reference to measure against (L = 0, the printed controller)
                    pass
            if getattr(scenario.controller.params, "save_weights", None) is not None:
                weights[name] = core.weight_set()
            if results[name].status == "interrupted":
                break
    bounds = {name: scenario.expect.for_plant(name) for name in results}
    measured = {name: metrics.compute(r, bounds[name].after or 0.0, results.get("mujoco"), learning.get(name))
                for name, r in results.items()}
    checks = {name: metrics.check(m, bounds[name]) for name, m in measured.items()}
    return Outcome(scenario, results, measured, checks, weights)


def _add_true_lumped_disturbance(result: Result, controller) -> None:
    """Add ``signals["d_true"]``: the lumped d of (15) the run really had, for the controller's E and Z.

    It is what the observer's ``d_hat`` estimates (``controllers.wmr.tracking.lumped_disturbance_along_run``,
    from finite differences of zeta2 along the record, at the midpoint of each step). Only for
    controllers built on the tracking layer, and runs of at least two rows.
    """
    layer = getattr(controller, "layer", None)
    if not isinstance(layer, TrackingLayer) or result.time.size < 2:
        return
    twin = TrackingLayer(layer.model, look_ahead=layer.look_ahead, lam=layer.lam, det_threshold=layer.det_threshold,
                         damping=layer.damping, singularity=layer.singularity, velocity_source=layer.velocity_source)
    reference = result.reference
    result.signals["d_true"] = lumped_disturbance_along_run(
        twin, result.time, result.pose, result.velocity, result.states[:, 5:7], reference[:, :2], reference[:, 2:4],
        result.inputs)
