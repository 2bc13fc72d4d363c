"""How much memory a scenario's run will need, estimated before anything is allocated, and the budget.

``estimate_run_bytes`` is the one place this is computed (calibrated against the peak-RSS rise of
shipped scenarios by ``benchmarks/memory_estimate.py``, which prints both; re-calibrate there
when the record or the recording changes). It counts what grows with the run:

- the kept rows of each plant's ``Result`` (every ``recording.series_rate`` sample, ``width``
  float64 each: the plant observation, the runner's columns and the controller's signals);
  finished plants stay in memory (a run that its ``expect.diverges`` says stops early keeps rows
  up to that window's end);
- the full-rate state of the running plant: the runner's chunk buffer (``CHUNK_STEPS`` rows), the
  online metrics' per-step arrays and, of a MuJoCo run that another plant follows, M's path and
  the slip at every step (``FullRateTrace``, kept while the later plants run);
- the recording, streamed to its file as the runs go: Rerun's buffers, in proportion to the kept rows;
- the seeded-noise grid of each plant, ``duration / grid_step`` samples of two wheels;
- a constant for the interpreter's working set beyond what is loaded before the run.

``estimate_batch_bytes`` adds up the cells of a batch (``wmr_mj.run.experiment.run_batch``): each
cell's kept rows, per-step metrics and trace as alone, one buffer of ``batch_chunk_steps(N)`` rows
per cell instead of each run's own, a plant and a controller per cell, one constant.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

from wmr_mj.plants.base import SIZE
from wmr_mj.run.record import CHUNK_STEPS, stride

# Calibration (benchmarks/memory_estimate.py on circle, paper_curve and ice_patch after the streaming
# recording of issue 12, rerun-sdk 0.41, numpy 2.4): the recording takes RECORDING_FACTOR bytes per
# byte of kept rows (Rerun's Arrow buffers before they reach the file), and CONSTANT_BYTES is what
# the first run adds beyond the loaded modules and plants (Rerun's and pyarrow's import and
# buffers, MuJoCo's work arrays).
RECORDING_FACTOR = 0.3
CONSTANT_BYTES = 91e6
METRICS_BYTES_PER_STEP = 4 * 8  # wmr_mj.run.metrics.Accumulator: error, axle, integrand, feedback
TRACE_BYTES_PER_STEP = 5 * 8  # wmr_mj.run.experiment.FullRateTrace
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
    recording : the rest of the peak: the running plant's full-rate state and the recording's buffers.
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
        from wmr_mj.compose.build import controller

        signal_width = sum(controller(scenario, chosen[0]).signal_sizes.values())
    row_bytes = 8 * (SIZE + _RUNNER_COLUMNS + signal_width)
    rows = math.floor(scenario.duration / scenario.dt + 0.5) + 1
    keep_every = stride(scenario.recording.series_rate, scenario.dt)
    # A run expected to stop early (expect.diverges) keeps rows up to the latest time it may stop.
    ends = [min(rows, math.floor(_expected_end(scenario, plant) / scenario.dt + 0.5) + 1) for plant in chosen]
    kept = [(math.ceil(end / keep_every) + 1) * row_bytes for end in ends]
    buffer = (min(rows, CHUNK_STEPS + 2) + 3) * row_bytes
    trace = TRACE_BYTES_PER_STEP * rows if chosen[0] == "mujoco" and len(chosen) > 1 else 0
    full_rate = buffer + METRICS_BYTES_PER_STEP * rows + trace  # the trace stays while the later plants run
    record = float(sum(kept))
    recorded = full_rate + (RECORDING_FACTOR * record if recording else 0.0)
    noise = 0.0
    drivers = [f"duration = {scenario.duration:g} s", f"dt = {scenario.dt:g} s", f"plants = {'+'.join(chosen)}"]
    grid_step = getattr(scenario.disturbance.params, "grid_step", None)
    if grid_step is not None:
        noise = NOISE_BYTES_PER_SAMPLE * len(chosen) * (math.ceil(scenario.duration / grid_step) + 2)
        drivers.append(f"disturbance.grid_step = {grid_step:g} s")
    return Estimate(record, float(recorded), noise, CONSTANT_BYTES, tuple(drivers))


# Per cell of a batch beyond its rows: its MujocoPlant (MjModel, MjData, the batch's state row and
# views), its controller and its consumers' fixed parts (benchmarks/memory_estimate.py --batch).
CELL_BYTES = 1.0e6


def estimate_batch_bytes(scenarios: Sequence, signal_width: int | None = None) -> Estimate:
    """Estimate the peak-RSS rise of running ``scenarios`` as one batch without recordings (``run_batch``).

    Parameters
    ----------
    scenarios : resolved ``Scenario`` s of one batch (the outcomes of all of them are kept).
    signal_width : controller signal columns, if known (else the widest of the scenarios' controllers:
        the columns every cell of a batch of mixed controllers keeps, ``wmr_mj.run.sub_batches``).
    """
    from wmr_mj.run.batch import batch_chunk_steps

    if not scenarios:
        return Estimate(0.0, 0.0, 0.0, CONSTANT_BYTES, ())
    n = len(scenarios)
    if signal_width is None:
        from wmr_mj.compose.build import controller
        from wmr_mj.run.experiment import plant_order

        widths: dict[str, int] = {}
        for scenario in scenarios:
            widths.setdefault(repr(scenario.controller), sum(
                controller(scenario, plant_order(scenario)[0]).signal_sizes.values()))
        signal_width = max(widths.values())
    row_bytes = 8 * (SIZE + _RUNNER_COLUMNS + signal_width)
    record = recorded = noise = 0.0
    longest = 0
    for scenario in scenarios:
        alone = estimate_run_bytes(scenario, recording=False, signal_width=signal_width)
        rows = math.floor(scenario.duration / scenario.dt + 0.5) + 1
        longest = max(longest, rows)
        record += alone.record
        recorded += alone.recording - (min(rows, CHUNK_STEPS + 2) + 3) * row_bytes  # its own buffer: not in a batch
        noise += alone.noise
    buffer = n * (min(longest, batch_chunk_steps(n) + 2) + 3) * row_bytes
    drivers = (f"{n} cells", f"duration up to {(longest - 1) * scenarios[0].dt:g} s", f"dt = {scenarios[0].dt:g} s")
    return Estimate(record, recorded + buffer + CELL_BYTES * n, noise, CONSTANT_BYTES, drivers)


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
