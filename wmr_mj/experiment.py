"""One scenario, run on each of its plants: independent closed loops with identical controllers and seeds."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from controllers.weights_io import save_weights
from wmr_mj import build, metrics
from wmr_mj.result import Result
from wmr_mj.runner import simulate
from wmr_mj.scenario import Scenario


@dataclass
class Outcome:
    """Everything one scenario run produced, by plant name."""

    scenario: Scenario
    results: dict[str, Result]
    metrics: dict[str, metrics.Metrics]
    checks: dict[str, list[metrics.Check]]


def plant_order(scenario: Scenario, plants: Sequence[str] | None = None) -> list[str]:
    """The plants to run, MuJoCo first when the analytic plant replays its slip."""
    chosen = list(plants) if plants else list(scenario.plants)
    unknown = [p for p in chosen if p not in scenario.plants]
    if unknown:
        raise ValueError(f"plants {unknown}: not in the scenario's plants {list(scenario.plants)}")
    if scenario.slip.type == "replay" and "analytic" in chosen and "mujoco" not in chosen:
        chosen.insert(0, "mujoco")
    return sorted(chosen, key=lambda p: p != "mujoco")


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
    for name in plant_order(scenario, plants):
        plant = build.plant(scenario, name, mujoco_result=results.get("mujoco"))
        controller = build.controller(scenario)
        result = simulate(
            plant,
            controller,
            build.trajectory(scenario),
            initial_pose=scenario.initial_pose,
            duration=scenario.duration,
            control_period=scenario.control_period,
            seed=scenario.seed,
            limits=scenario.limits,
            progress=progress_factory(name) if progress_factory else None,
        )
        results[name] = result
        target = getattr(scenario.controller.params, "save_weights", None)
        if target is not None:
            path = Path(target)
            save_weights(path.with_name(f"{path.stem}_{name}.npz"), controller.weight_set())
        if result.status == "interrupted":
            break
    bounds = {name: scenario.expect.for_plant(name) for name in results}
    measured = {name: metrics.compute(r, bounds[name].after) for name, r in results.items()}
    checks = {name: metrics.check(m, bounds[name]) for name, m in measured.items()}
    return Outcome(scenario, results, measured, checks)
