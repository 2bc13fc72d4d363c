"""Cost per robot-step of the analytic plant over a batch, as ratios to a bare ``mujoco.mj_step``, measured in one run.

    python benchmarks/analytic_batch.py [--sizes 1 2 4 8 16 64 256] [--robot-steps 32000] [--repeats 7]
    python benchmarks/analytic_batch.py --profile 64
    python benchmarks/analytic_batch.py --friction [--sizes 8 16 32 64 256]

The plant alone, driven with a fixed torque sequence (the scenario's default: the paper's sinusoidal
disturbance, 5 N m limit): each cell's ``AnalyticPlant`` one after the other (``PlantCells``) against
the plant elementwise over cells (``AnalyticBatchPlant``), at each batch size N, ``--robot-steps``
robot-steps per case (N cells of robot-steps / N steps each); and the batched reference loop on
``AnalyticBatchPlant`` (``wmr_mj.run.batch.simulate_batch`` with the batched reference controller),
the case ``benchmarks/step_cost.py --batch`` times on ``PlantCells``. Rounds interleave the cases
(``step_cost.round_times``); the median of each case is printed with the spread (smallest-largest)
of its ratio to the bare ``mj_step`` of the same round. ``--profile N`` prints the top entries of a
cProfile of the batched reference loop at N cells instead: the plant's share of the loop. ``--friction``
times the friction-slip plant alone instead (``slip: {type: friction}``; ``FrictionBatchPlant`` against
``PlantCells``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as step_cost.py: no spinning BLAS workers

import argparse
import cProfile
import io
import pstats

import numpy as np

from step_cost import CLOCKS, round_times
from controllers.wmr.batch import batch_of
from wmr_mj.compose import build
from wmr_mj.plants.analytic_batch import AnalyticBatchPlant
from wmr_mj.plants.cells import PlantCells
from wmr_mj.plants.friction_batch import FrictionBatchPlant
from wmr_mj.run.batch import simulate_batch
from wmr_mj.scenario.definition import parse


def scenario_of(seconds: float, friction: bool = False):
    return parse({"name": "benchmark", "duration": seconds, "controller": {"type": "reference"},
                  "expect": {"after": 0.0}, **({"slip": {"type": "friction"}} if friction else {})}, "benchmark")


def plant_case(kind, n: int, robot_steps: int, friction: bool = False):
    """``kind`` (``PlantCells``, ``AnalyticBatchPlant`` or ``FrictionBatchPlant``) of n cells stepped
    robot_steps / n times (the friction-slip plant with ``friction``)."""
    steps = max(1, robot_steps // n)
    scenario = scenario_of(steps * 0.001, friction)
    torques = np.random.default_rng(0).uniform(-6.0, 6.0, size=(64, n, 2))

    def prepare():
        plant = kind([build.plant(scenario, "analytic") for _ in range(n)])
        ids = np.arange(n)

        def run() -> None:
            plant.reset(np.array([scenario.initial_pose] * n))
            for k in range(steps):
                plant.step(torques[k % 64], ids)
        return run
    return prepare


def loop_case(n: int, robot_steps: int):
    """The batched reference loop of n cells on ``AnalyticBatchPlant``, robot_steps / n steps each."""
    steps = max(1, robot_steps // n)
    scenario = scenario_of(steps * 0.001)

    def prepare():
        plant = AnalyticBatchPlant([build.plant(scenario, "analytic") for _ in range(n)])
        controller = batch_of([build.controller(scenario, "analytic") for _ in range(n)])
        trajectory = build.trajectory(scenario)

        def run() -> None:
            results = simulate_batch(plant, controller, [trajectory] * n, np.array([scenario.initial_pose] * n),
                                     [scenario.duration] * n, seeds=[scenario.seed] * n)
            if results[0].status != "completed":
                raise SystemExit(f"N={n}: the cell ended {results[0].status} ({results[0].cause})")
        return run
    return prepare


def bare_case(robot_steps: int):
    import mujoco

    from wmr_mj.resources import model_path

    model = mujoco.MjModel.from_xml_path(str(model_path()))
    data = mujoco.MjData(model)

    def prepare():
        def run() -> None:
            mujoco.mj_resetData(model, data)
            data.ctrl[:] = (1.0, 0.9)
            for _ in range(robot_steps):
                mujoco.mj_step(model, data)
        return run
    return prepare


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4, 8, 16, 64, 256])
    parser.add_argument("--robot-steps", type=int, default=32000)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="cpu")
    parser.add_argument("--profile", type=int, metavar="N", help="profile the batched reference loop of N cells")
    parser.add_argument("--friction", action="store_true",
                        help="the friction-slip plant instead (PlantCells against FrictionBatchPlant, no loop)")
    args = parser.parse_args()
    if args.profile:
        profiler = cProfile.Profile()
        profiler.runcall(loop_case(args.profile, args.robot_steps)())
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(14)
        print(out.getvalue())
        return
    cases = {"bare mj_step": bare_case(args.robot_steps)}
    for n in args.sizes:
        if args.friction:
            cases[f"N={n:<3} PlantCells (FrictionPlant each)"] = plant_case(PlantCells, n, args.robot_steps, True)
            cases[f"N={n:<3} FrictionBatchPlant"] = plant_case(FrictionBatchPlant, n, args.robot_steps, True)
            continue
        cases[f"N={n:<3} PlantCells (AnalyticPlant each)"] = plant_case(PlantCells, n, args.robot_steps)
        cases[f"N={n:<3} AnalyticBatchPlant"] = plant_case(AnalyticBatchPlant, n, args.robot_steps)
        cases[f"N={n:<3} reference loop, AnalyticBatchPlant"] = loop_case(n, args.robot_steps)
    rounds = round_times(args.repeats, cases, CLOCKS[args.clock])
    bare = np.array(rounds["bare mj_step"]) / args.robot_steps
    print(f"{args.robot_steps} robot-steps of 1 ms per case, median of {args.repeats} interleaved rounds "
          f"({args.clock} time); bare mj_step {np.median(bare) * 1e6:.2f} us/step")
    print(f"{'case':<44} {'us/robot-step':>14} {'x bare mj_step':>15} {'spread':>15}")
    for label, seconds in rounds.items():
        n = int(label.split("=")[1].split()[0]) if label.startswith("N=") else 1
        per_step = np.array(seconds) / (max(1, args.robot_steps // n) * n)
        ratios = per_step / bare
        print(f"{label:<44} {np.median(per_step) * 1e6:14.2f} {np.median(ratios):15.2f} "
              f"{ratios.min():7.2f}-{ratios.max():<7.2f}")


if __name__ == "__main__":
    main()
