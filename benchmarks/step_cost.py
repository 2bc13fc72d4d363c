"""Cost per simulated step of each layer, as ratios to a bare ``mujoco.mj_step``, measured in one run.

    python benchmarks/step_cost.py [--seconds 5] [--controller irl_do] [--profile]

Every case simulates the same number of 1 ms steps; each is timed as the best of ``--repeats``
runs (these machines are shared and noisy: compare the ratios of one run, not absolute times).
``--profile`` adds the top entries of a cProfile of the MuJoCo closed loop.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from wmr_mj import build
from wmr_mj.resources import model_path
from wmr_mj.rerun_log import write_recording
from wmr_mj.runner import simulate
from wmr_mj.scenario import parse


def best_of(repeats: int, fn) -> float:
    """Smallest wall time of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per case")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--controller", default="irl_do", help="controller type of the closed loops")
    parser.add_argument("--profile", action="store_true", help="print a cProfile of the MuJoCo closed loop")
    args = parser.parse_args()

    scenario = parse({"name": "benchmark", "duration": args.seconds, "controller": {"type": args.controller},
                      "expect": {"after": 0.0}}, "benchmark")
    steps = int(round(args.seconds / scenario.dt))

    model = mujoco.MjModel.from_xml_path(str(model_path()))
    data = mujoco.MjData(model)

    def bare() -> None:
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = (1.0, 0.9)
        for _ in range(steps):
            mujoco.mj_step(model, data)

    def plant_only(name: str):
        plant = build.plant(scenario, name)
        torque = np.array([1.0, 0.9])

        def run() -> None:
            plant.reset(np.array(scenario.initial_pose))
            for _ in range(steps):
                plant.step(torque)
        return run

    results = {}

    def closed_loop(name: str):
        def run() -> None:
            results[name] = simulate(build.plant(scenario, name), build.controller(scenario), build.trajectory(scenario),
                                     scenario.initial_pose, args.seconds, seed=scenario.seed)
        return run

    cases = [
        ("bare mj_step", bare),
        ("MujocoPlant.step", plant_only("mujoco")),
        ("AnalyticPlant.step", plant_only("analytic")),
        (f"MuJoCo closed loop ({args.controller})", closed_loop("mujoco")),
        (f"analytic closed loop ({args.controller})", closed_loop("analytic")),
    ]
    timings = {label: best_of(args.repeats, fn) for label, fn in cases}
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / "bench.rrd"
        both = [results["mujoco"], results["analytic"]]
        timings["Rerun logging (both plants, per plant-step)"] = best_of(
            args.repeats, lambda: write_recording(target, both)) / 2

    base = timings["bare mj_step"] / steps
    print(f"{steps} steps of {scenario.dt * 1e3:g} ms per case, best of {args.repeats}")
    print(f"{'case':<48} {'us/step':>9} {'x bare mj_step':>15}")
    for label, seconds in timings.items():
        per_step = seconds / steps
        print(f"{label:<48} {per_step * 1e6:9.2f} {per_step / base:15.2f}")

    if args.profile:
        profiler = cProfile.Profile()
        profiler.runcall(closed_loop("mujoco"))
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(12)
        print(out.getvalue())


if __name__ == "__main__":
    main()
