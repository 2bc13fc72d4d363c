"""Per-call cost of the batch controllers per cell, as ratios to a bare ``mujoco.mj_step``, in one run.

    python benchmarks/batch_controllers.py [--repeats 5] [--sizes 1 8 64 256]

For each batch size N and controller (the frozen reference, Kanayama, IRL+DO learning with the
``learning`` preset (least squares, behaviour input) and with the ``learning_gradient`` preset
(the gradient law (29))), the batch controller is called on N cells that follow
a circle with per-cell offsets, and the time per call is divided by N: what the controller adds
to one robot-step of a batched run. The per-robot controller (``single``) is timed on the same
inputs: ``batch 1 / single`` is the cost of running a single run as a batch of one. The cases take
turns in each of ``--repeats`` rounds, each built and reset anew outside the timed calls; the
median of the rounds is printed with the spread
(smallest-largest) of its ratio to the bare ``mj_step`` (models/scene.xml, constant torque) of
the same round.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # see benchmarks/step_cost.py

import argparse
import time

import mujoco
import numpy as np

from controllers.batch import BatchReference, BatchSensed
from controllers.wmr.batch import batch_of
from controllers.wmr.irl_do import IrlDoController, learning_gradient_settings, learning_settings
from controllers.wmr.kanayama import KanayamaController
from controllers.wmr.lqr_reference import reference_controller
from wmr_mj.compose.build import nominal_model
from wmr_mj.resources import model_path
from wmr_mj.scenario.definition import parse

DT = 1e-3


def _inputs(n: int, calls: int) -> list[tuple[BatchSensed, BatchReference]]:
    """``calls`` lockstep samples of n cells a few centimetres off a 2 m circle at 1 m/s."""
    rng = np.random.default_rng(0)
    offset = rng.normal(0.0, 0.05, (n, 3))
    samples = []
    for k in range(calls):
        t = k * DT
        c, s = np.cos(0.5 * t), np.sin(0.5 * t)
        sensed = BatchSensed.zeros(n)
        sensed.time = t
        sensed.pose[:] = np.array([2 * s, 2 * (1 - c), 0.5 * t]) + offset
        sensed.velocity[:] = (c, s, 0.5)
        sensed.wheel_rate[:] = (7.0, 6.3)
        sensed.applied_torque[:] = (0.4, 0.3)
        reference = BatchReference(np.tile([2 * s + 0.3 * c, 2 * (1 - c) + 0.3 * s], (n, 1)),
                                   np.tile([c, s], (n, 1)), np.tile([-0.5 * s, 0.5 * c], (n, 1)))
        samples.append((sensed, reference))
    return samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 8, 64, 256])
    parser.add_argument("--robot-steps", type=int, default=20000, help="cells x calls per case")
    parser.add_argument("--kinds", nargs="+", default=None, help="controllers to time (default: all)")
    args = parser.parse_args()

    model = nominal_model(parse({"name": "benchmark"}, "benchmark"))
    mj_model = mujoco.MjModel.from_xml_path(str(model_path()))
    data = mujoco.MjData(mj_model)
    builders = {"reference": lambda: reference_controller(model),
                "kanayama": lambda: KanayamaController(model),
                "learning": lambda: IrlDoController(model, learning_settings()),
                "learning_gradient": lambda: IrlDoController(model, learning_gradient_settings())}

    def bare():
        def run():
            mujoco.mj_resetData(mj_model, data)
            data.ctrl[:] = (1.0, 0.9)
            for _ in range(args.robot_steps):
                mujoco.mj_step(mj_model, data)
        return run, args.robot_steps

    def batched(kind: str, n: int, inputs):
        def prepare():
            controller = batch_of([builders[kind]() for _ in range(n)])
            controller.reset(list(range(n)))
            out = np.zeros((n, sum(controller.signal_sizes.values())))

            def run():
                for k, (sensed, reference) in enumerate(inputs):
                    controller(k * DT, sensed, reference)
                    controller.write_signals(out)
            return run, n * len(inputs)
        return prepare

    def single(kind: str, inputs):
        def prepare():
            controller = builders[kind]()
            out = np.zeros(sum(controller.signal_sizes.values()))
            cells = [(sensed.cell(0), reference.cell(0)) for sensed, reference in inputs]
            controller.reset(0)

            def run():
                for k, (sensed, reference) in enumerate(cells):
                    controller(k * DT, sensed, reference)
                    controller.write_signals(out)
            return run, len(cells)
        return prepare

    if args.kinds is not None:
        builders = {kind: builders[kind] for kind in args.kinds}
    cases = {"bare mj_step": bare}
    for kind in builders:
        one = _inputs(1, args.robot_steps)
        cases[f"{kind}: single"] = single(kind, one)
        for n in args.sizes:
            calls = max(400, args.robot_steps // n)   # at least two of the learners' 0.2 s windows
            cases[f"{kind}: batch {n}"] = batched(kind, n, one if n == 1 else _inputs(n, calls))
    per_step = {label: [] for label in cases}
    for _ in range(args.repeats):
        for label, prepare in cases.items():
            run, robot_steps = prepare()
            start = time.process_time()
            run()
            per_step[label].append((time.process_time() - start) / robot_steps)
    bare_times = np.array(per_step["bare mj_step"])
    print(f"bare mj_step: {np.median(bare_times) * 1e6:.2f} us per step (median of {args.repeats} rounds)")
    print(f"{'case':36s} {'us per robot-step':>18s} {'x mj_step':>10s} {'spread':>14s}")
    for label, times in per_step.items():
        ratios = np.array(times) / bare_times
        print(f"{label:36s} {np.median(times) * 1e6:18.2f} {np.median(ratios):10.2f} "
              f"{ratios.min():6.2f}-{ratios.max():<6.2f}")
    for kind in builders if 1 in args.sizes else ():
        ratio = np.array(per_step[f"{kind}: batch 1"]) / np.array(per_step[f"{kind}: single"])
        print(f"{kind}: batch of one / single = {np.median(ratio):.2f} ({ratio.min():.2f}-{ratio.max():.2f})")


if __name__ == "__main__":
    main()
