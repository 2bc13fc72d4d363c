"""The closed loop: a plant, a controller and a reference stepped together, recorded, checked.

The runner owns time (it counts steps; ``t = k * dt``), the plant owns the physics, the controller
the control law. The controller is called every ``control_period`` physics steps and its torque is
held in between (the control step is a whole multiple of the physics step, as in dm_control).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Callable, Generator

import numpy as np

from controllers.interface import Controller
from wmr_mj.plants.base import LAYOUT, SIZE, Plant
from wmr_mj.run.result import COMPLETED, DIVERGED, INTERRUPTED, Result
from wmr_mj.scenario.schema import check_fields
from wmr_mj.trajectories import Trajectory, sample_views

# Column layout of the per-step record: the plant's observation buffer (plants.base.LAYOUT), then
# these, then the controller's signals.
_OBS = slice(0, SIZE)
_RUNNER_COLUMNS = (("commanded", 2), ("reference", 6))
# Observation entries that describe the step just taken: row k+1 holds what acted from t_k to t_k+1.
_PER_STEP = ("applied_torque", "normal_force", "wheel_contact", "disturbance")
MAX_STEPS = 2_000_000  # a record of ~100 columns: ~1.6 GB


@dataclass(frozen=True)
class DivergenceLimits:
    """When a run is declared diverged.

    Attributes
    ----------
    max_position_error : distance of the tracked point from the target beyond which the run stops [m].
    max_saturation_time : longest continuous time any wheel torque may sit at its limit [s].
    """

    max_position_error: float = 20.0
    max_saturation_time: float = 10.0

    def __post_init__(self) -> None:
        check_fields([(name, getattr(self, name) > 0, f"got {getattr(self, name)} (expected > 0)")
                      for name in ("max_position_error", "max_saturation_time")])


def step_count(duration: float, dt: float) -> int:
    """Number of physics steps in ``duration``; raises ValueError unless it is a whole multiple of ``dt``."""
    if not (duration > 0 and dt > 0):
        raise ValueError(f"duration = {duration!r}, dt = {dt!r}: expected positive numbers of seconds")
    steps = round(duration / dt)
    if abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration = {duration!r}: expected a whole multiple of dt = {dt!r} s")
    if steps > MAX_STEPS:
        raise ValueError(f"duration = {duration!r}: expected at most {MAX_STEPS} steps of {dt!r} s (a run's record), "
                         f"got {steps}")
    return int(steps)


def simulate(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    initial_pose: np.ndarray,
    duration: float,
    control_period: int = 1,
    seed: int = 0,
    limits: DivergenceLimits = DivergenceLimits(),
    progress: Callable[[float], None] | None = None,
) -> Result:
    """Run one closed loop for ``duration`` seconds and return its record.

    Parameters
    ----------
    plant : a reset-able plant (MuJoCo or analytic).
    controller : the controller; it is ``reset(seed)`` before the run.
    trajectory : the reference, sampled at every step (and given to every controller call).
    initial_pose : (x, y, theta) of M at t = 0.
    duration : simulated time [s], a whole multiple of ``plant.dt``.
    control_period : physics steps per controller call (>= 1).
    seed : seed handed to the controller's reset.
    limits : divergence criteria: runaway position error of the tracked point, saturation of the
        applied torque for longer than allowed, a non-finite state or command, a controller fault.
    progress : called with the completed fraction about a hundred times per run.

    Returns
    -------
    Result
        Truncated at the last complete row; ``status`` says how the run ended. A Ctrl-C during the
        run ends it with status "interrupted" and keeps what was recorded.
    """
    controller.reset(seed)
    loop = ClosedLoop(plant, trajectory, initial_pose, duration, control_period, controller.tracking_offset, limits,
                      controller.signal_sizes, progress)
    sensed, reference, signals, dt = loop.sensed, loop.reference, loop.signals, plant.dt
    write_signals = controller.write_signals
    steps = loop.steps()
    send = steps.send
    try:
        k = next(steps)
        while True:
            tau = controller(k * dt, sensed, reference)
            write_signals(signals[k])
            fault = controller.fault
            k = send(tau if fault is None else fault)
    except StopIteration:
        pass
    except KeyboardInterrupt:
        loop.interrupt(steps)
    return loop.result(controller.name)


class ClosedLoop:
    """The physics side of one closed loop, stepped by whoever computes the torque.

    ``steps()`` is a generator that records every physics step, checks the divergence criteria
    and yields the index k of each control instant t_k = k dt; the caller sends back the torque to
    hold for the next ``control_period`` steps (or a fault string, which stops the run). The runner
    sends a controller's torque, ``wmr_mj.gym.TrackingEnv`` an agent's action: one stepping code
    for both. The generator ends when the run stops; ``result()`` then sorts the record.

    Parameters
    ----------
    plant, trajectory, initial_pose, duration, control_period, limits : as for ``simulate``.
    tracking_offset : L of the tracked point whose error the divergence criteria watch [m].
    signal_sizes : controller signal columns of the record (``signals`` is their view).
    progress : as for ``simulate``.

    Attributes
    ----------
    sensed, reference : what a controller reads at the yielded instant (updated in place).
    signals : (N + 1, width) view of the record where the caller writes its signals at row k;
        the generator holds them over the steps between control instants.
    status, cause : how the run ended (set when the generator ends).
    """

    def __init__(self, plant: Plant, trajectory: Trajectory, initial_pose: np.ndarray, duration: float,
                 control_period: int = 1, tracking_offset: float = 0.0, limits: DivergenceLimits = DivergenceLimits(),
                 signal_sizes: dict[str, int] | None = None, progress: Callable[[float], None] | None = None):
        if control_period < 1 or int(control_period) != control_period:
            raise ValueError(f"control_period = {control_period!r}: expected a whole number >= 1")
        self.plant, self.trajectory, self.limits, self.progress = plant, trajectory, limits, progress
        self.control_period = int(control_period)
        self.tracking_offset = float(tracking_offset)
        self.signal_sizes = dict(signal_sizes or {})
        self.n_steps = step_count(duration, plant.dt)
        self.slices = dict(LAYOUT)
        width = SIZE
        for name, size in _RUNNER_COLUMNS + tuple(self.signal_sizes.items()):
            self.slices[name] = slice(width, width + size)
            width += size
        self.record = np.full((self.n_steps + 1, width), np.nan)
        self.signals = self.record[:, SIZE + sum(size for _, size in _RUNNER_COLUMNS):]
        self._reference_buffer = np.zeros(6)
        self.reference = sample_views(self._reference_buffer)
        self.observation = plant.reset(np.asarray(initial_pose, dtype=float))
        self.sensed = self.observation.sensed
        self.status, self.cause = INTERRUPTED, "interrupted"
        self.last_row = 0

    def steps(self) -> Generator[int, np.ndarray | str, None]:
        """Record and step the loop; yield each control index k, receive the torque to hold (or a fault).

        One generator per ``ClosedLoop`` (the plant was reset for it at construction).
        """
        plant, record, dt, control_period = self.plant, self.record, self.plant.dt, self.control_period
        n_steps, signal_view, progress = self.n_steps, self.signals, self.progress
        s_cmd, s_ref = self.slices["commanded"], self.slices["reference"]
        reference_buffer = self._reference_buffer
        sample_into = self.trajectory.sample_into
        values = self.observation.values
        # Scalars read through memoryviews come out as Python floats (numpy indexing makes numpy
        # scalars, whose arithmetic in the checks below is several times slower)
        observed, referenced = memoryview(values), memoryview(reference_buffer)
        applied_right = LAYOUT["applied_torque"].start
        tau = np.zeros(2)
        saturated_steps = 0
        saturation_limit = int(math.ceil(self.limits.max_saturation_time / dt - 1e-9))
        at_limit = plant.torque_limit * (1.0 - 1e-12)
        offset = self.tracking_offset
        max_error = self.limits.max_position_error
        progress_every = max(1, n_steps // 100)

        status, cause = COMPLETED, ""
        complete = -1  # last row whose observation, reference and command are all written
        try:
            for k in range(n_steps + 1):
                t = k * dt
                row = record[k]
                row[_OBS] = values
                sample_into(t, reference_buffer)
                row[s_ref] = reference_buffer
                x, y, theta = observed[0], observed[1], observed[2]
                ex = referenced[0] - x - offset * math.cos(theta)
                ey = referenced[1] - y - offset * math.sin(theta)
                error = math.hypot(ex, ey)
                if not math.isfinite(error):
                    status, cause = DIVERGED, "non_finite"
                    complete = k
                    break
                if error > max_error:
                    status, cause = DIVERGED, "position_error"
                    complete = k
                    break
                if k == n_steps:
                    complete = k
                    break
                if k % control_period == 0:
                    command = yield k
                    if command.__class__ is str:
                        status, cause = DIVERGED, command
                        complete = k
                        break
                    tau = np.asarray(command, dtype=float)
                else:
                    signal_view[k] = signal_view[k - 1]
                row[s_cmd] = tau
                if not (math.isfinite(tau[0]) and math.isfinite(tau[1])):
                    status, cause = DIVERGED, "non_finite"
                    complete = k
                    break
                complete = k
                plant.step(tau)
                if abs(observed[applied_right]) >= at_limit or abs(observed[applied_right + 1]) >= at_limit:
                    saturated_steps += 1
                    if saturated_steps > saturation_limit:
                        status, cause = DIVERGED, "saturation"
                        record[k + 1, _OBS] = values
                        sample_into(t + dt, reference_buffer)
                        record[k + 1, s_ref] = reference_buffer
                        complete = k + 1
                        break
                else:
                    saturated_steps = 0
                if progress is not None and k % progress_every == 0:
                    progress(k / n_steps)
        except (KeyboardInterrupt, GeneratorExit):
            status, cause = INTERRUPTED, "interrupted"
        self.status, self.cause, self.last_row = status, cause, max(complete, 0)
        if progress is not None:
            progress(1.0)

    def interrupt(self, steps: Generator) -> None:
        """End ``steps`` as interrupted (a Ctrl-C that reached the caller, e.g. inside its controller)."""
        with contextlib.suppress(StopIteration, KeyboardInterrupt):
            steps.throw(KeyboardInterrupt())

    def result(self, controller_name: str, last_row: int | None = None) -> Result:
        """The record up to the last complete row (or ``last_row`` of a loop still running, whose status
        is "interrupted"), sorted into a ``Result``."""
        last = self.last_row if last_row is None else last_row
        return _result(self.plant, controller_name, self.tracking_offset, self.signal_sizes, self.record, self.slices,
                       last, self.control_period, self.status, self.cause)


def _result(plant: Plant, controller_name: str, tracking_offset: float, signal_sizes: dict[str, int],
            record: np.ndarray, slices: dict[str, slice], last: int, control_period: int, status: str,
            cause: str) -> Result:
    """Cut the record at row ``last`` and sort it into a ``Result``."""
    rows = record[: last + 1]
    # The observation at t_k reports what acted over the step before; shift those entries so that
    # row k describes the step from t_k to t_k+1 (NaN for the last row: no step followed it).
    shifted = {}
    for name in _PER_STEP:
        column = np.full((last + 1, slices[name].stop - slices[name].start), np.nan)
        column[:-1] = rows[1:, slices[name]]
        shifted[name] = column

    def cols(name: str) -> np.ndarray:
        return rows[:, slices[name]].copy()

    dt = plant.dt
    return Result(
        plant=plant.name,
        controller=controller_name,
        dt=dt,
        control_period=int(control_period),
        tracking_offset=tracking_offset,
        torque_limit=plant.torque_limit,
        time=np.arange(last + 1) * dt,
        states=np.hstack((cols("pose"), cols("wheel_angle"), cols("wheel_rate"))),
        inputs=shifted["applied_torque"],
        commanded=cols("commanded"),
        velocity=cols("velocity"),
        reference=rows[:, slices["reference"].start:slices["reference"].start + 4].copy(),
        reference_acceleration=rows[:, slices["reference"].start + 4:slices["reference"].stop].copy(),
        slip_longitudinal=cols("slip_longitudinal"),
        slip_lateral=rows[:, slices["slip_lateral"].start].copy(),
        normal_force=shifted["normal_force"],
        wheel_contact=shifted["wheel_contact"],
        disturbance=shifted["disturbance"],
        signals={name: cols(name) for name in signal_sizes},
        status=status,
        cause=cause,
        end_time=last * dt,
    )
