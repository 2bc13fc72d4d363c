"""Cost per simulated step of each layer, as ratios to a bare ``mujoco.mj_step``, measured in one run.

    python benchmarks/step_cost.py [--seconds 5] [--controller irl_do] [--preset learning] [--profile]
    python benchmarks/step_cost.py --batch [--sizes 1 8 64 256] [--threads 1 2] [--robot-steps 32000]

Every case simulates the same number of 1 ms steps. Each is timed ``--repeats`` times, the cases
taking turns (so that a slow spell of a shared machine spreads over all of them); the median of
each case's rounds is printed with the spread (smallest-largest) of its ratio to the bare
``mj_step`` of the same round: compare the ratios of one run, not absolute times. The Gymnasium
environment (with the extra ``[gym]``) is timed against the runner driving a constant-torque
controller: their difference is the environment's own per-step overhead. Building a plant and a controller
(MuJoCo compiles and settles its model, the reference controller solves an LQR problem) is left
out of the timed part; building and reading the ``Result`` is in it. One closed loop is the
MuJoCo one as a scenario run has it: online metrics and the true lumped d from the full-rate
chunks, the Result at the scenario's ``recording.series_rate``. ``--profile`` adds the top
entries of a cProfile of the MuJoCo closed loop.

The sensing cases (``docs/sensing.md``) run the robot's sensing loop with the EKF (4096-count
encoders, gyro, 10 Hz fixes 50 ms late, replayed): once alone, fed the recorded MuJoCo closed loop
row by row around a constant-torque controller (the feeding included), and once in the MuJoCo
closed loop.

``--batch`` times the batched runs instead (``wmr_mj.run.batch``, issue 20): per robot-step at each
batch size N and thread count, as a ratio to a bare ``mj_step`` re-measured in every round, with
``--robot-steps`` robot-steps per case (N cells of robot-steps / N steps each). Cases: the bare
``mujoco.batch`` step, the batched loop with a constant torque (runner and plant alone), the frozen
reference controller, Kanayama and the learning IRL+DO controller on their batched forms
(``controllers.wmr.batch.batch_of``, as ``run_batch`` builds them), the reference controller driven
cell by cell (``wmr_mj.run.batch.per_cell``) for comparison, and the analytic plant's batched
reference loop. ``--kinds`` picks the controller cases.
``--vector N`` times the Gymnasium vector environment (``wmr_mj.gym.vector``, N sub-environments on
one batch plant, MuJoCo) against N separate ``TrackingEnv`` s stepped in turn, constant actions,
``--seconds`` of episode each: sub-environment steps per second and their ratio, per round.
``--clock cpu`` (the default) counts this process's CPU time, steady on a shared machine but the sum
of both threads with t=2; ``--clock wall`` the elapsed time, which shows what a second thread gains.
"""

from __future__ import annotations

import os

# The per-step numpy calls are far too small for BLAS threads, but OpenBLAS's idle workers spin
# for ~0.1 s after any larger call (the LQR solve of a controller's setup), taking a second core
# and making the timings of a loaded machine noisy. Set before numpy is imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import cProfile
import io
import pstats
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from wmr_mj.compose import build
from wmr_mj.resources import model_path
from wmr_mj.outputs.recording.writer import write_recording
from wmr_mj.run import experiment, metrics
from wmr_mj.run.record import stride
from wmr_mj.run.runner import simulate
from wmr_mj.scenario.definition import parse
from wmr_mj.sensing.loop import SensingController

SENSING = {"pose_source": "ekf", "encoders": {"enabled": True}, "gyro": {"enabled": True},
           "fixes": {"enabled": True, "rate": 10.0, "latency": 0.05}}


CLOCKS = {"cpu": time.process_time, "wall": time.perf_counter}


def round_times(repeats: int, cases: dict, clock=time.process_time) -> dict[str, list[float]]:
    """Time of each case on ``clock`` in each of ``repeats`` rounds in which every case runs once.

    ``cases`` maps a label to a function that builds what the case needs and returns the
    function to time. The process's CPU time (the default) leaves out the time other processes
    of a shared machine hold the core; the wall clock counts it.
    """
    times: dict[str, list[float]] = {label: [] for label in cases}
    for _ in range(repeats):
        for label, prepare in cases.items():
            run = prepare()
            start = clock()
            run()
            times[label].append(clock() - start)
    return times


class ConstantTorque:
    """The cheapest controller: the runner's own cost per step, beside the Gymnasium environment's."""

    name, tracking_offset, signal_sizes, fault = "constant", 0.3, {}, None

    def __init__(self):
        self.torque = np.array([1.0, 0.9])

    def reset(self, seed):
        pass

    def __call__(self, t, sensed, reference):
        return self.torque

    def write_signals(self, out):
        pass


class ConstantTorqueBatch:
    """``ConstantTorque`` for N cells as one batch controller: the batched loop and plant alone."""

    name, signal_sizes = "constant", {}

    def __init__(self, n: int):
        self.size, self.tracking_offset = n, np.full(n, ConstantTorque.tracking_offset)
        self.torque = np.tile(ConstantTorque().torque, (n, 1))
        self.faults, self.errors, self.active = [None] * n, [None] * n, np.ones(n, dtype=bool)

    def reset(self, seeds):
        pass

    def __call__(self, t, sensed, reference):
        return self.torque

    def write_signals(self, out):
        pass

    def retire(self, cells):
        self.active[cells] = False


class _Replayed:
    """Rows of a recorded run presented as a plant's sensed signals."""

    def __init__(self, result):
        self.time = 0.0
        self.applied_torque = np.zeros(2)
        self.rows = [(t, pose, velocity, states[3:5], states[5:7]) for t, pose, velocity, states in
                     zip(result.time, result.pose, result.velocity, result.states)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per case")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--controller", default="irl_do", help="controller type of the closed loops")
    parser.add_argument("--preset", default=None,
                        help="preset of an IRL+DO controller type (completed, paper, learning); default its own")
    parser.add_argument("--profile", action="store_true", help="print a cProfile of the MuJoCo closed loop")
    parser.add_argument("--clock", choices=tuple(CLOCKS), default="cpu",
                        help="cpu: this process's CPU time (default; steady on a shared machine); wall: elapsed time")
    parser.add_argument("--batch", action="store_true", help="time the batched runs (issue 20) instead")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 64, 256], help="batch sizes N (--batch)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="threads of the MuJoCo batch (--batch)")
    parser.add_argument("--robot-steps", type=int, default=32000, help="robot-steps per case (--batch)")
    parser.add_argument("--kinds", nargs="+", default=["reference", "kanayama", "learning"],
                        choices=["reference", "kanayama", "learning"], help="controller cases (--batch)")
    parser.add_argument("--vector", type=int, default=None, metavar="N",
                        help="time the vector environment of N sub-environments against N single ones instead")
    args = parser.parse_args()
    if args.vector is not None:
        vector_table(args)
        return
    if args.batch:
        batched_table(args)
        return

    controller = {"type": args.controller}
    if args.preset is not None:
        controller["preset"] = args.preset
    scenario = parse({"name": "benchmark", "duration": args.seconds, "controller": controller,
                      "expect": {"after": 0.0}}, "benchmark")
    steps = int(round(args.seconds / scenario.dt))
    loop_label = args.controller if args.preset is None else f"{args.controller}, {args.preset}"

    model = mujoco.MjModel.from_xml_path(str(model_path()))
    data = mujoco.MjData(model)

    def bare():
        def run() -> None:
            mujoco.mj_resetData(model, data)
            data.ctrl[:] = (1.0, 0.9)
            for _ in range(steps):
                mujoco.mj_step(model, data)
        return run

    def plant_only(name: str):
        plant = build.plant(scenario, name)
        torque = np.array([1.0, 0.9])

        def prepare():
            def run() -> None:
                plant.reset(np.array(scenario.initial_pose))
                for _ in range(steps):
                    plant.step(torque)
            return run
        return prepare

    results = {}

    def closed_loop(name: str):
        def prepare():
            plant, control, trajectory = build.plant(scenario, name), build.controller(scenario, name), build.trajectory(scenario)

            def run() -> None:
                results[name] = simulate(plant, control, trajectory, scenario.initial_pose, args.seconds,
                                         seed=scenario.seed)
            return run
        return prepare

    def scenario_loop():
        # What a scenario run adds to the loop: the Result at recording.series_rate, the metrics
        # and the true lumped d from the full-rate chunks (no recording file).
        plant, control = build.plant(scenario, "mujoco"), build.controller(scenario, "mujoco")
        trajectory = build.trajectory(scenario)
        online = metrics.Accumulator(steps + 1, scenario.expect.after)

        def run() -> None:
            results["mujoco, scenario run"] = simulate(
                plant, control, trajectory, scenario.initial_pose, args.seconds, seed=scenario.seed,
                record_stride=stride(scenario.recording.series_rate, scenario.dt),
                derived=experiment._derived_signals(control), consumers=[online])
        return run

    def constant_loop():
        plant, trajectory = build.plant(scenario, "mujoco"), build.trajectory(scenario)
        return lambda: simulate(plant, ConstantTorque(), trajectory, scenario.initial_pose, args.seconds)

    sensing_scenario = parse({"name": "benchmark_sensing", "duration": args.seconds, "controller": controller,
                              "sensing": SENSING, "expect": {"after": 0.0}}, "benchmark")

    def sensed_closed_loop():
        plant = build.plant(sensing_scenario, "mujoco")
        control, trajectory = build.controller(sensing_scenario), build.trajectory(sensing_scenario)

        def run() -> None:
            results["sensing"] = simulate(plant, control, trajectory, scenario.initial_pose, args.seconds,
                                          seed=scenario.seed)
        return run

    def sensing_alone():
        model = build.nominal_model(sensing_scenario)
        loop = SensingController(ConstantTorque(), sensing_scenario.sensing, model.wheel_radius, model.half_track,
                                 scenario.dt)
        replayed = _Replayed(results["mujoco"])
        reference = build.trajectory(scenario).sample(0.0)

        def run() -> None:
            loop.reset(0)
            for replayed.time, replayed.pose, replayed.velocity, replayed.wheel_angle, replayed.wheel_rate in \
                    replayed.rows[:steps]:
                loop(replayed.time, replayed, reference)
        return run

    cases = {
        "bare mj_step": bare,
        "MujocoPlant.step": plant_only("mujoco"),
        "AnalyticPlant.step": plant_only("analytic"),
        f"MuJoCo closed loop ({loop_label})": closed_loop("mujoco"),
        f"analytic closed loop ({loop_label})": closed_loop("analytic"),
        "MuJoCo, + metrics, d_true, Result at 100 Hz": scenario_loop,
        "MuJoCo runner, constant torque": constant_loop,
        f"MuJoCo closed loop + EKF sensing ({loop_label})": sensed_closed_loop,
        "EKF sensing loop alone (replayed rows)": sensing_alone,  # after the MuJoCo loop it replays
    }
    try:
        from wmr_mj.gym import TrackingEnv

        environment = TrackingEnv(scenario, plant="mujoco")

        def env_steps():
            action = np.array([1.0, 0.9])
            environment.reset(seed=scenario.seed)
            step = environment.step

            def run() -> None:
                for _ in range(steps):
                    step(action)
            return run

        cases["TrackingEnv.step, constant action (MuJoCo)"] = env_steps
    except ImportError:
        print("(gymnasium not installed: the environment is not timed; pip install 'wmr-mj[gym]')")
    clock = CLOCKS[args.clock]
    rounds = round_times(args.repeats, cases, clock)
    for name, result in results.items():
        # a run that stopped early would be timed over fewer steps than it is divided by
        if result.status != "completed":
            raise SystemExit(f"the {name} closed loop ended {result.status} ({result.cause}) at "
                             f"{result.end_time:g} s: its cost per step would be wrong")
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / "bench.rrd"
        both = [results["mujoco"], results["analytic"]]  # full-rate Results
        logging = round_times(args.repeats, {"log": lambda: lambda: write_recording(target, both)}, clock)
        rounds["Rerun logging (both plants, per plant-step)"] = [t / 2 for t in logging["log"]]

    bare_rounds = np.array(rounds["bare mj_step"])
    if "TrackingEnv.step, constant action (MuJoCo)" in rounds:
        rounds["TrackingEnv overhead over the runner"] = list(
            np.array(rounds["TrackingEnv.step, constant action (MuJoCo)"]) - np.array(rounds["MuJoCo runner, constant torque"]))
    print(f"{steps} steps of {scenario.dt * 1e3:g} ms per case, median of {args.repeats} interleaved rounds "
          f"({args.clock} time)")
    print(f"{'case':<52} {'us/step':>9} {'x bare mj_step':>15} {'spread':>15}")
    for label, seconds in rounds.items():
        ratios = np.array(seconds) / bare_rounds
        print(f"{label:<52} {np.median(seconds) / steps * 1e6:9.2f} {np.median(ratios):15.2f} "
              f"{ratios.min():7.2f}-{ratios.max():<7.2f}")

    if args.profile:
        profiler = cProfile.Profile()
        profiler.runcall(closed_loop("mujoco")())
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(12)
        print(out.getvalue())


def batched_table(args) -> None:
    """Per robot-step cost of the batched loop at each N and thread count (``--batch``)."""
    from wmr_mj.plants.batching import batch_plant
    from controllers.wmr.batch import batch_of
    from wmr_mj.run.batch import per_cell, simulate_batch

    import mujoco.batch

    def scenario_of(kind: str, seconds: float):
        # "constant": the reference scenario driven by a constant torque, far from its path
        controller = {"learning": {"type": "irl_do", "preset": "learning"},
                      "constant": {"type": "reference"}}.get(kind, {"type": kind})
        limits = {"max_position_error": 1e6} if kind == "constant" else {}
        return parse({"name": "benchmark", "duration": seconds, "controller": controller, "limits": limits,
                      "expect": {"after": 0.0}}, "benchmark")

    model = mujoco.MjModel.from_xml_path(str(model_path()))
    data = mujoco.MjData(model)
    bare_steps = args.robot_steps

    def bare():
        def run() -> None:
            mujoco.mj_resetData(model, data)
            data.ctrl[:] = (1.0, 0.9)
            for _ in range(bare_steps):
                mujoco.mj_step(model, data)
        return run

    def batch_step(n: int, threads: int):
        steps = max(1, args.robot_steps // n)

        def prepare():
            plant = build.plant(scenario_of("reference", 1.0), "mujoco")
            batch = mujoco.batch.Batch(plant.model, n, threads)

            def run() -> None:
                batch.reset()
                batch.ctrl = (1.0, 0.9)
                for _ in range(steps):
                    batch.step()
            return run
        return prepare

    def loop(n: int, threads: int, kind: str, plant_name: str = "mujoco", batched: bool = True):
        steps = max(1, args.robot_steps // n)
        scenario = scenario_of(kind, steps * 0.001)

        def prepare():
            # The batch plant run_batch takes for these cells (MujocoCells below VECTORISED_FROM cells,
            # AnalyticBatchPlant from its own)
            plant = batch_plant([build.plant(scenario, plant_name) for _ in range(n)], threads)
            if kind == "constant":
                controller = ConstantTorqueBatch(n)
            else:
                controllers = [build.controller(scenario, plant_name) for _ in range(n)]
                controller = batch_of(controllers) if batched else per_cell(controllers)
            trajectory = build.trajectory(scenario)

            def run() -> None:
                results = simulate_batch(plant, controller, [trajectory] * n, np.array([scenario.initial_pose] * n),
                                         [scenario.duration] * n, seeds=[scenario.seed] * n,
                                         limits=[scenario.limits] * n)
                if results[0].status != "completed":
                    raise SystemExit(f"{kind} N={n}: the cell ended {results[0].status} ({results[0].cause})")
            return run
        return prepare

    cases = {"bare mj_step": bare}
    for n in args.sizes:
        for threads in args.threads:
            cases[f"N={n:<3} t={threads} mujoco.batch step"] = batch_step(n, threads)
            cases[f"N={n:<3} t={threads} constant torque"] = loop(n, threads, "constant")
            for kind in args.kinds:
                cases[f"N={n:<3} t={threads} {kind}"] = loop(n, threads, kind)
            if "reference" in args.kinds:
                cases[f"N={n:<3} t={threads} reference per cell"] = loop(n, threads, "reference", batched=False)
        if "reference" in args.kinds:
            cases[f"N={n:<3} analytic reference"] = loop(n, 1, "reference", "analytic")
    rounds = round_times(args.repeats, cases, CLOCKS[args.clock])
    bare_rounds = np.array(rounds["bare mj_step"]) / bare_steps
    print(f"{args.robot_steps} robot-steps of 1 ms per case, median of {args.repeats} interleaved rounds "
          f"({args.clock} time{'; with t=2 the CPU time of both threads' if args.clock == 'cpu' else ''}); "
          f"bare mj_step {np.median(bare_rounds) * 1e6:.2f} us/step")
    print(f"{'case':<36} {'us/robot-step':>14} {'x bare mj_step':>15} {'spread':>15}")
    for label, seconds in rounds.items():
        n = int(label.split("=")[1].split()[0]) if label.startswith("N=") else 1
        per_step = np.array(seconds) / (max(1, args.robot_steps // n) * n)
        ratios = per_step / bare_rounds
        print(f"{label:<36} {np.median(per_step) * 1e6:14.2f} {np.median(ratios):15.2f} "
              f"{ratios.min():7.2f}-{ratios.max():<7.2f}")


def vector_table(args) -> None:
    """Sub-environment steps per second of the vector environment and of N single ones (``--vector N``)."""
    from wmr_mj.gym import TrackingEnv
    from wmr_mj.gym.vector import TrackingVectorEnv

    n = args.vector
    scenario = parse({"name": "benchmark", "duration": args.seconds, "expect": {"after": 0.0}}, "benchmark")
    steps = int(round(args.seconds / scenario.dt / scenario.control_period))
    action = np.array([1.0, 0.9])
    vector, singles = TrackingVectorEnv(n, scenario), [TrackingEnv(scenario) for _ in range(n)]

    def vector_steps():
        vector.reset(seed=scenario.seed)
        actions = np.tile(action, (n, 1))

        def run() -> None:
            for _ in range(steps):
                vector.step(actions)
        return run

    def single_steps():
        for env in singles:
            env.reset(seed=scenario.seed)

        def run() -> None:
            for _ in range(steps):
                for env in singles:
                    env.step(action)
        return run

    rounds = round_times(args.repeats, {"vector": vector_steps, "single": single_steps}, CLOCKS[args.clock])
    vector_rate, single_rate = (n * steps / np.array(rounds[name]) for name in ("vector", "single"))
    ratios = vector_rate / single_rate
    print(f"{n} sub-environments x {steps} steps of {scenario.dt * 1e3:g} ms (MuJoCo, constant action), median of "
          f"{args.repeats} interleaved rounds ({args.clock} time)")
    print(f"{'case':<44} {'sub-env steps/s':>16}")
    print(f"{f'TrackingVectorEnv, num_envs={n}':<44} {np.median(vector_rate):16.0f}")
    print(f"{f'{n} x TrackingEnv':<44} {np.median(single_rate):16.0f}")
    print(f"vector / single: {np.median(ratios):.2f} (spread {ratios.min():.2f}-{ratios.max():.2f})")


if __name__ == "__main__":
    main()
