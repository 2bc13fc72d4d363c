"""The closed loop: a plant, a controller and a reference stepped together, recorded, checked.

The runner owns time (it counts steps; ``t = k * dt``), the plant owns the physics, the controller
the control law. The controller is called every ``control_period`` physics steps and its torque is
held in between (the control step is a whole multiple of the physics step, as in dm_control).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from controllers.interface import Controller
from wmr_mj.plants.base import LAYOUT, SIZE, Plant
from wmr_mj.result import COMPLETED, DIVERGED, INTERRUPTED, Result
from wmr_mj.trajectories import Trajectory

# Column layout of the per-step record: the plant's observation buffer (plants.base.LAYOUT), then
# these, then the controller's signals.
_OBS = slice(0, SIZE)
_RUNNER_COLUMNS = (("commanded", 2), ("reference", 4), ("reference_acceleration", 2), ("disturbance", 2))


@dataclass(frozen=True)
class DivergenceLimits:
    """When a run is declared diverged.

    Attributes
    ----------
    max_position_error : distance of the tracked point from the target beyond which the run stops [m].
    max_saturation_time : longest continuous time any wheel torque may sit at its limit [s].
    """

    max_position_error: float = 20.0
    max_saturation_time: float = 5.0


def simulate(
    plant: Plant,
    controller: Controller,
    trajectory: Trajectory,
    initial_pose: np.ndarray,
    duration: float,
    control_period: int = 1,
    seed: int = 0,
    disturbance: Callable[[float], np.ndarray] | None = None,
    limits: DivergenceLimits = DivergenceLimits(),
    progress: Callable[[float], None] | None = None,
) -> Result:
    """Run one closed loop for ``duration`` seconds and return its record.

    Parameters
    ----------
    plant : a reset-able plant (MuJoCo or analytic).
    controller : the controller; it is ``reset(seed)`` before the run.
    trajectory : the reference, sampled at every controller call.
    initial_pose : (x, y, theta) of M at t = 0.
    duration : simulated time [s].
    control_period : physics steps per controller call (>= 1).
    seed : seed handed to the controller's reset.
    disturbance : the plant's input disturbance, if any, only to record it beside the run.
    limits : divergence criteria.
    progress : called with the completed fraction about a hundred times per run.

    Returns
    -------
    Result
        Truncated at the last step reached; ``status`` says how the run ended. A Ctrl-C during the
        run ends it with status "interrupted" and keeps what was recorded.
    """
    if control_period < 1 or int(control_period) != control_period:
        raise ValueError(f"control_period = {control_period!r}: expected a whole number >= 1")
    if not duration > 0:
        raise ValueError(f"duration = {duration!r}: expected a positive number of seconds")
    dt = plant.dt
    n_steps = int(round(duration / dt))
    slices = dict(LAYOUT)
    start = SIZE
    for name, width in _RUNNER_COLUMNS + tuple(controller.signal_sizes.items()):
        slices[name] = slice(start, start + width)
        start += width
    record = np.full((n_steps + 1, start), np.nan)
    signal_view = record[:, slices[_RUNNER_COLUMNS[-1][0]].stop:]
    s_cmd, s_dist, s_acc = slices["commanded"], slices["disturbance"], slices["reference_acceleration"]
    s_pos = slice(slices["reference"].start, slices["reference"].start + 2)
    s_vel = slice(s_pos.stop, slices["reference"].stop)

    controller.reset(seed)
    obs = plant.reset(np.asarray(initial_pose, dtype=float))
    values, sensed, pose = obs.values, obs.sensed, obs.sensed.pose
    tau = np.zeros(2)
    saturated_steps = 0
    saturation_limit = int(math.ceil(limits.max_saturation_time / dt))
    offset = controller.tracking_offset
    torque_limit = plant.torque_limit
    progress_every = max(1, n_steps // 100)

    status, cause, last = COMPLETED, "", n_steps
    k = 0
    try:
        for k in range(n_steps + 1):
            t = k * dt
            ref = trajectory.sample(t)
            if k % control_period == 0:
                tau = np.asarray(controller(t, sensed, ref), dtype=float)
            row = record[k]
            row[_OBS] = values
            row[s_pos] = ref.position
            row[s_vel] = ref.velocity
            row[s_acc] = ref.acceleration
            row[s_cmd] = tau
            if disturbance is not None:
                row[s_dist] = disturbance(t)
            controller.write_signals(signal_view[k])

            if controller.fault is not None:
                status, cause, last = DIVERGED, controller.fault, k
                break
            ex = ref.position[0] - pose[0] - offset * math.cos(pose[2])
            ey = ref.position[1] - pose[1] - offset * math.sin(pose[2])
            error = math.hypot(ex, ey)
            if not (math.isfinite(error) and math.isfinite(tau[0]) and math.isfinite(tau[1])):
                status, cause, last = DIVERGED, "non_finite", k
                break
            if error > limits.max_position_error:
                status, cause, last = DIVERGED, "position_error", k
                break
            if k == n_steps:
                break
            plant.step(tau)
            if abs(tau[0]) > torque_limit or abs(tau[1]) > torque_limit:
                saturated_steps += 1
                if saturated_steps > saturation_limit:
                    status, cause, last = DIVERGED, "saturation", k
                    break
            else:
                saturated_steps = 0
            if progress is not None and k % progress_every == 0:
                progress(k / n_steps)
    except KeyboardInterrupt:
        status, cause, last = INTERRUPTED, "interrupted", max(0, k - 1)
    if progress is not None:
        progress(1.0)

    rows = record[: last + 1]

    def cols(name: str) -> np.ndarray:
        return rows[:, slices[name]].copy()

    # Row k holds the observation at t_k, whose applied torque is that of the step before; the
    # torque held over [t_k, t_k+1] is the next row's. The last row's is the saturated command.
    applied = np.empty((last + 1, 2))
    applied[:-1] = rows[1:, slices["applied_torque"]]
    applied[-1] = np.clip(rows[-1, s_cmd], -torque_limit, torque_limit)
    return Result(
        plant=plant.name,
        controller=controller.name,
        dt=dt,
        control_period=int(control_period),
        tracking_offset=offset,
        time=np.arange(last + 1) * dt,
        states=np.hstack((cols("pose"), cols("wheel_angle"), cols("wheel_rate"))),
        inputs=applied,
        commanded=cols("commanded"),
        velocity=cols("velocity"),
        reference=cols("reference"),
        reference_acceleration=cols("reference_acceleration"),
        slip_longitudinal=cols("slip_longitudinal"),
        slip_lateral=rows[:, slices["slip_lateral"].start].copy(),
        normal_force=cols("normal_force"),
        wheel_contact=cols("wheel_contact"),
        disturbance=cols("disturbance") if disturbance is not None else np.zeros((last + 1, 2)),
        signals={name: cols(name) for name, _ in controller.signal_sizes.items()},
        status=status,
        cause=cause,
        end_time=last * dt,
    )
