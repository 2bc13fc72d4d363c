"""How much memory a scenario's run will need, estimated before anything is allocated, and the budget.

``estimate_run_bytes`` is the one place this is computed (calibrated against the peak-RSS rise of
every shipped scenario by ``benchmarks/memory_estimate.py``, which prints both; re-calibrate there
when the record or the recording changes). It counts what grows with the run:

- the per-step record of the runner, ``(steps + 1) x width`` float64 per plant, where the width is
  the plant observation, the runner's columns and the controller's signals; while a plant's run is
  cut into its ``Result`` the whole record and the kept rows coexist, and finished plants stay in
  memory (a run that its ``expect.diverges`` says stops early keeps rows up to that window's end);
- the Rerun recording, built in memory from every plant's series before it reaches the file;
  the peak is the larger of the two phases (running the last plant, recording all of them);
- the seeded-noise grid of each plant, ``duration / grid_step`` samples of two wheels;
- a constant for the interpreter's working set beyond what is loaded before the run.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

from wmr_mj.plants.base import SIZE

# Calibration (benchmarks/memory_estimate.py over the shipped scenarios, rerun-sdk 0.41, numpy 2.4):
# the in-memory recording takes RECORDING_FACTOR bytes per byte of kept record (it holds the same
# series as Arrow columns plus the 3D poses), and CONSTANT_BYTES is what the first run adds beyond
# the loaded modules and plants (Rerun's and pyarrow's import and buffers, MuJoCo's work arrays).
RECORDING_FACTOR = 1.85
CONSTANT_BYTES = 70e6
NOISE_BYTES_PER_SAMPLE = 2 * 2 * 8  # the grid and its shocks, two wheels, float64
_RUNNER_COLUMNS = 8  # commanded torque (2) and reference sample (6), wmr_mj.run.runner

DEFAULT_BUDGET = 4 * 2**30
BUDGET_VARIABLE = "WMR_MJ_MEMORY_BUDGET"


@dataclass(frozen=True)
class Estimate:
    """The memory a run needs, by part [bytes].

    Attributes
    ----------
    record : the kept results of all plants (their record rows).
    recording : the rest of the peak: the in-memory Rerun recording, or the record of the plant
        being run beside the results already kept, whichever is larger.
    noise : seeded-noise grids.
    constant : the working set that does not grow with the run.
    drivers : the scenario fields that set the size, as ``field = value`` texts.
    """

    record: float
    recording: float
    noise: float
    constant: float
    drivers: tuple[str, ...]

    @property
    def total(self) -> float:
        """Everything [bytes]."""
        return self.record + self.recording + self.noise + self.constant


def estimate_run_bytes(scenario, plants: Sequence[str] | None = None, recording: bool = True,
                       signal_width: int | None = None) -> Estimate:
    """Estimate the peak-RSS rise of running ``scenario`` on ``plants`` (default: all of its plants).

    Parameters
    ----------
    scenario : a resolved ``Scenario`` (nothing of it is built here except, when ``signal_width`` is
        None, its controller, to count its signals).
    plants : the plants that will run.
    recording : whether a Rerun recording is written.
    signal_width : number of controller signal columns, if already known.
    """
    from wmr_mj.run.experiment import plant_order

    chosen = plant_order(scenario, [p for p in plants or () if p in scenario.plants] or None)
    if signal_width is None:
        from wmr_mj.scenario.build import controller

        signal_width = sum(controller(scenario, chosen[0]).signal_sizes.values())
    row_bytes = 8 * (SIZE + _RUNNER_COLUMNS + signal_width)
    allocated = (math.floor(scenario.duration / scenario.dt + 0.5) + 1) * row_bytes
    # A run expected to stop early (expect.diverges) keeps rows up to the latest time it may stop;
    # its record is still allocated (and touched) for the whole duration while it runs.
    kept = [min(allocated, (math.floor(_expected_end(scenario, plant) / scenario.dt + 0.5) + 1) * row_bytes)
            for plant in chosen]
    while_running = max(sum(kept[:j]) + allocated + kept[j] for j in range(len(chosen)))
    while_recording = sum(kept) * (1.0 + (RECORDING_FACTOR if recording else 0.0))
    record = min(while_running, sum(kept))
    recorded = max(while_running, while_recording) - record
    noise = 0.0
    drivers = [f"duration = {scenario.duration:g} s", f"dt = {scenario.dt:g} s", f"plants = {'+'.join(chosen)}"]
    grid_step = getattr(scenario.disturbance.params, "grid_step", None)
    if grid_step is not None:
        noise = NOISE_BYTES_PER_SAMPLE * len(chosen) * (math.ceil(scenario.duration / grid_step) + 2)
        drivers.append(f"disturbance.grid_step = {grid_step:g} s")
    return Estimate(record, recorded, noise, CONSTANT_BYTES, tuple(drivers))


def _expected_end(scenario, plant: str) -> float:
    diverges = scenario.expect.for_plant(plant).diverges
    return scenario.duration if diverges is None else min(scenario.duration, diverges.between[1])


def budget_from_environment() -> float:
    """The budget [bytes]: ``WMR_MJ_MEMORY_BUDGET`` (e.g. ``8G``, ``500M``, bytes) or ``DEFAULT_BUDGET``.

    Raises
    ------
    ValueError
        If the variable is set to something that is not a size.
    """
    text = os.environ.get(BUDGET_VARIABLE, "").strip()
    return parse_size(text) if text else float(DEFAULT_BUDGET)


def parse_size(text: str) -> float:
    """Bytes of a size such as ``4G``, ``500M``, ``64K`` or ``123456`` (powers of 1024)."""
    units = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
    cleaned = text.strip().upper().removesuffix("B").removesuffix("I")
    scale = units.get(cleaned[-1:], 1) if cleaned else 1
    number = cleaned[:-1] if cleaned[-1:] in units else cleaned
    try:
        value = float(number) * scale
    except ValueError:
        raise ValueError(f"{text!r}: expected a size such as 4G, 500M or a number of bytes") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{text!r}: expected a positive size such as 4G, 500M or a number of bytes")
    return value


def over_budget(estimate: Estimate, budget: float) -> str | None:
    """A message naming the fields that drive ``estimate`` if it exceeds ``budget``, else None."""
    if estimate.total <= budget:
        return None
    gib = 2**30
    parts = ", ".join(f"{name} {value / gib:.2f}" for name, value in
                      (("record", estimate.record), ("recording", estimate.recording), ("noise", estimate.noise))
                      if value > 0)
    larger = "dt or disturbance.grid_step" if estimate.noise > 0.1 * estimate.total else "dt"
    return (f"the run needs about {estimate.total / gib:.2f} GiB ({parts}) for {', '.join(estimate.drivers)}, "
            f"above the budget of {budget / gib:.2f} GiB (expected a shorter duration, a larger {larger}, "
            f"fewer plants, --no-rrd, or a larger --memory-budget)")
