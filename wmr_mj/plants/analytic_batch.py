"""The analytic plant over a batch of cells: eqs (1)-(4) integrated by RK4 elementwise over N cells in numpy (issue 20).

``AnalyticBatchPlant`` steps N ``AnalyticPlant`` cells (each built as for a single run, its payload
schedule included) as one batch plant: every per-cell constant of the right-hand side
(``wmr_mj.plants.analytic.equation_constants``: Table 1, the variant's M and B, the slope, a payload
once added) is an (N,) row, the state an array of cells along its last axis, and each floating-point
operation of ``AnalyticPlant.step`` is one numpy call over the cells, in the same order. numpy's
elementwise +, -, *, / are IEEE operations as Python's, and its float64 ``cos`` and ``sin`` call the
same libm as ``math`` on this project's machines (x86-64 with AVX2, no AVX-512: numpy dispatches no
SIMD kernel for them; ``tests/test_analytic_batch.py`` holds a cell equal to the single run bit for
bit, at every batch size). Nothing reduces across cells, so a cell's numbers do not depend on its
batch. The terms that are zero in the cells taken (the slip terms of eq (4), which need no slip
source; the slope terms when no cell is inclined) are left out: adding a zero changes at most the sign
of a zero.

Taken: an ``AnalyticPlant`` without a slip source, or a ``PayloadSchedule`` of one (``batch_key``).
Not taken, and stepped by ``PlantCells`` one after the other: a slip source (prescribed or replayed),
the friction-slip plant (``wmr_mj.plants.friction``) and a plant behind motors (``ActuatedPlant``).
``batch_plant`` chooses. Cells with equal disturbances (frozen dataclasses of d(t)) share one call
per step; the lumped d of eq (14) reads each cell's observation and is called cell by cell.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.base import LAYOUT, checked_pose
from wmr_mj.plants.cells import CellObservations, PlantCells
from wmr_mj.plants.payload import PayloadSchedule
from wmr_mj.plants.slip import NoSlip

# Batch size from which AnalyticBatchPlant costs less per robot-step than each cell's AnalyticPlant
# (PlantCells), measured with benchmarks/analytic_batch.py (docs/speed.md).
VECTORISED_FROM = 4
# Rows of the observation the plant writes (pose to disturbance, LAYOUT); the rest stay at their defaults.
_ROWS = LAYOUT["disturbance"].stop
_POSE, _VELOCITY = LAYOUT["pose"], LAYOUT["velocity"]
_ANGLE, _RATE, _TORQUE, _DISTURBANCE = (LAYOUT[k] for k in ("wheel_angle", "wheel_rate", "applied_torque",
                                                            "disturbance"))
_THETA = 2
_INTEGRATED = slice(0, _RATE.stop)  # pose, (velocity: rewritten after the step), wheel angle, wheel rate


def batch_key(plant) -> tuple | None:
    """What cells of ``AnalyticBatchPlant`` must share (its time step), or None for a plant it does not take."""
    core = plant.plant if isinstance(plant, PayloadSchedule) else plant
    if type(core) is AnalyticPlant and isinstance(core._slip, NoSlip):
        return ("analytic", core.dt)
    return None


def batch_plant(plants: Sequence):
    """The batch plant of non-MuJoCo cells: an ``AnalyticBatchPlant`` when it takes every cell
    (one ``batch_key``) and there are at least ``VECTORISED_FROM``, else ``PlantCells``."""
    keys = {batch_key(p) for p in plants}
    if len(plants) >= VECTORISED_FROM and len(keys) == 1 and None not in keys:
        return AnalyticBatchPlant(plants)
    return PlantCells(plants)


class AnalyticBatchPlant:
    """N analytic plants (``batch_key``) stepped together, each cell bit for bit its ``AnalyticPlant``.

    Parameters
    ----------
    plants : one plant per cell, an ``AnalyticPlant`` without slip source or a ``PayloadSchedule`` of
        one, all of one time step.

    Attributes
    ----------
    name : "analytic".
    dt : physics step [s].
    torque_limit : (N,) each cell's symmetric wheel-torque limit [N m].
    observations : the cells' observations (``CellObservations``).
    """

    name = "analytic"

    def __init__(self, plants: Sequence) -> None:
        if not plants:
            raise ValueError("plants: expected at least one plant")
        keys = {batch_key(p) for p in plants}
        if None in keys or len(keys) != 1:
            raise ValueError("plants: expected AnalyticPlant cells without slip source (or PayloadSchedule of one) "
                             "of one time step")
        n = self.n = len(plants)
        self.schedules = [p if isinstance(p, PayloadSchedule) else None for p in plants]
        self.cells: list[AnalyticPlant] = [p.plant if isinstance(p, PayloadSchedule) else p for p in plants]
        self.dt = self.cells[0].dt
        self.torque_limit = np.array([p.torque_limit for p in self.cells])
        self._upper = self.torque_limit.copy()
        self._lower = -self.torque_limit
        self._payload_steps = np.array([-1 if s is None else s._step_at for s in self.schedules], dtype=np.int64)
        self._has_payload = bool(np.any(self._payload_steps >= 0))
        # The step's constants as 0-d arrays: numpy takes them faster than Python floats, with the same values.
        h = self.dt
        self._h, self._half_h, self._sixth_h, self._two = (np.array(v) for v in (h, 0.5 * h, h / 6.0, 2.0))
        # Per-cell constants (equation_constants), as rows over the cells
        self._wheel_to_body = np.empty((2, n))  # (r/2, r/2b): (beta, omega) of (nu_R + nu_L, nu_R - nu_L)
        self._coriolis = np.empty(n)
        self._inverse_right, self._inverse_left = np.empty((2, n)), np.empty((2, n))  # columns of M^-1
        self._downhill = np.empty((2, n))
        self._slope_axial = np.empty(n)
        self._slope_yaw = np.empty((2, n))  # (+, -) slope_yaw: it adds to the right wheel, subtracts from the left
        for i in range(n):
            self._load_constants(i)
        self._inclined = bool(np.any(self._downhill != 0.0))

        self.observations = CellObservations(n)
        self._values = self.observations.values
        # The state and its observation, rows of the observation's LAYOUT over the cells: the step writes
        # the next state into the other buffer, which then becomes the current one.
        defaults = self._values[:, :_ROWS].T
        self._now, self._next = defaults.copy(), defaults.copy()
        self._stages = [np.zeros((_RATE.stop, n)) for _ in range(4)]
        self._cos_sin = np.empty((2, n))
        self._sum_difference = np.empty((2, n))
        self._coriolis_rate = np.empty(n)
        self._coupling = np.empty((2, n))
        self._rhs, self._part = np.empty((2, n)), np.empty((2, n))
        self._slope = np.empty((4, n))
        self._combination = np.empty((_RATE.stop, n))
        self._steps = np.zeros(n, dtype=np.int64)

        disturbances = [p._disturbance for p in self.cells]
        shared: dict = {}
        self._own_disturbance: list[tuple[int, object]] = []
        for i, d in enumerate(disturbances):
            if d is None:
                continue
            if hasattr(d, "bind"):  # the lumped d of eq (14) reads the state each step starts from
                d.bind(self.observations.cells[i].sensed)
                self._own_disturbance.append((i, d))
            else:
                shared.setdefault(d, []).append(i)
        self._shared_disturbance = [(d, slice(None) if len(ids) == n else np.array(ids)) for d, ids in shared.items()]

    def _load_constants(self, i: int) -> None:
        """Cell ``i``'s row of every per-cell constant, from its plant's current parameters."""
        k = self.cells[i].constants
        self._wheel_to_body[:, i] = k.half_r, k.r_over_2b
        self._coriolis[i] = k.c_b
        inv11, inv12, inv21, inv22 = k.inverse
        self._inverse_right[:, i] = inv11, inv21
        self._inverse_left[:, i] = inv12, inv22
        self._downhill[:, i] = k.downhill
        self._slope_axial[i] = k.slope_axial
        self._slope_yaw[:, i] = k.slope_yaw, -k.slope_yaw

    def reset(self, poses: np.ndarray) -> np.ndarray:
        """Place each cell's M at ``poses[i]`` = (x, y, theta) with the wheels at rest, time 0, without
        its payload (``AnalyticPlant.reset``, ``PayloadSchedule.reset``); returns the (N, SIZE) values."""
        poses = np.asarray(poses, dtype=float).reshape(self.n, 3)
        for i, pose in enumerate(poses):
            checked_pose("AnalyticBatchPlant.reset", pose)
            if self.schedules[i] is not None:
                self.cells[i].remove_payload()
                self._load_constants(i)
        state = self._now
        state[:_TORQUE.stop] = 0.0
        state[_DISTURBANCE] = 0.0
        state[_POSE] = poses.T
        self._steps[:] = 0
        self._observe(state)
        self._values[:, :_ROWS] = state.T
        self.observations.set_time([0.0] * self.n, range(self.n))
        return self._values

    def step(self, torque: np.ndarray, ids: np.ndarray) -> None:
        """Apply (N, 2) wheel torques (saturated per cell) for one ``dt`` to the cells ``ids`` (sorted, finite
        torques: the runner stops a cell before a non-finite one); the others keep their state."""
        now, new, steps = self._now, self._next, self._steps
        every = len(ids) == self.n
        if self._has_payload:
            for i in np.flatnonzero(self._payload_steps[ids] == steps[ids]).tolist():
                cell = int(ids[i])
                self.cells[cell].add_payload(self.schedules[cell].payload)
                self._load_constants(cell)
        tau = new[_TORQUE]
        np.maximum(torque.T, self._lower, out=tau)
        np.minimum(tau, self._upper, out=tau)
        # tau_d(t) of eq (4) at the start of the step; the cells stepped together have taken the same
        # number of steps (ended cells are not stepped again): one t.
        t = int(steps[ids[0]]) * self.dt
        disturbance = new[_DISTURBANCE]
        for signal, cells in self._shared_disturbance:
            value = signal(t)
            disturbance[0, cells], disturbance[1, cells] = float(value[0]), float(value[1])
        if self._own_disturbance:
            active = set(ids.tolist())
            for i, signal in self._own_disturbance:
                if i in active:
                    value = signal(t)
                    disturbance[0, i], disturbance[1, i] = float(value[0]), float(value[1])
        with np.errstate(all="ignore"):  # a diverged cell's state (the runner stops it)
            self._integrate(now, new, np.subtract(tau, disturbance, out=self._part))
            self._observe(new)
        steps[ids] += 1
        if every:
            self._now, self._next = new, now
            self._values[:, :_ROWS] = new.T
        else:
            now[:, ids] = new[:, ids]
            self._values[ids, :_ROWS] = new.T[ids]
        self.observations.set_time((steps * self.dt).tolist(), ids.tolist())

    def _integrate(self, now: np.ndarray, new: np.ndarray, net_torque: np.ndarray) -> None:
        """One RK4 step of ``AnalyticPlant.step`` from ``now`` into ``new``'s integrated rows, the net
        torque tau - tau_d held. Each stage's rates are rows of the state's layout (x', y', theta'
        and, in the velocity rows, the stage's theta; phi' = the stage's nu; nu'), so that the final
        combination is one call per operation over every state."""
        k1, k2, k3, k4 = self._stages
        np.copyto(k1[_ANGLE], now[_RATE])
        self._rates(k1, now[_THETA], now[_RATE], net_torque)
        for stage, previous, step in ((k2, k1, self._half_h), (k3, k2, self._half_h), (k4, k3, self._h)):
            # th + h w, nu + h nu' of the previous stage (h / 2 for the middle stages)
            theta, rate = stage[_VELOCITY.start], stage[_ANGLE]
            np.multiply(previous[_THETA], step, out=theta)
            np.add(now[_THETA], theta, out=theta)
            np.multiply(previous[_RATE], step, out=rate)
            np.add(now[_RATE], rate, out=rate)
            self._rates(stage, theta, rate, net_torque)
        total = self._combination
        np.add(k2, k3, out=total)
        np.multiply(total, self._two, out=total)
        np.add(k1, total, out=total)
        np.add(total, k4, out=total)
        np.multiply(total, self._sixth_h, out=total)
        np.add(now[_INTEGRATED], total, out=new[_INTEGRATED])

    def _rates(self, stage: np.ndarray, theta: np.ndarray, rate: np.ndarray, net_torque: np.ndarray) -> None:
        """``_make_equations``' rates at (theta, nu) into ``stage``'s rows x', y', theta' (the pose's) and nu'."""
        cos_sin = self._kinematics(stage[0:3], theta, rate)
        omega = stage[_THETA]
        rhs = self._rhs
        if self._inclined:
            c, s = cos_sin
            gx, gy = self._downhill
            slope = self._slope
            np.multiply(gx, c, out=slope[0])
            np.multiply(gy, s, out=slope[1])
            np.add(slope[0], slope[1], out=slope[0])  # g_fwd
            np.multiply(gy, c, out=slope[2])
            np.multiply(gx, s, out=slope[3])
            np.subtract(slope[2], slope[3], out=slope[2])  # g_lat
            np.multiply(self._slope_axial, slope[0], out=slope[0])
            np.add(net_torque, slope[0], out=rhs)
            np.multiply(self._slope_yaw, slope[2], out=slope[0:2])
            net_torque = np.add(rhs, slope[0:2], out=rhs)
        # - B(w) nu: right - c_B w nu_L, left + c_B w nu_R
        coupling = self._coupling
        np.multiply(self._coriolis, omega, out=self._coriolis_rate)
        np.multiply(self._coriolis_rate, rate[::-1], out=coupling)
        np.subtract(net_torque[0], coupling[0], out=rhs[0])
        np.add(net_torque[1], coupling[1], out=rhs[1])
        acceleration = stage[_RATE]
        np.multiply(self._inverse_right, rhs[0], out=acceleration)
        np.multiply(self._inverse_left, rhs[1], out=coupling)
        np.add(acceleration, coupling, out=acceleration)

    def _kinematics(self, out: np.ndarray, theta: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """(x_M', y_M', theta') of eqs (1)-(3) into the 3 rows ``out``; returns (cos, sin) of ``theta``."""
        cos_sin, both = self._cos_sin, self._sum_difference
        np.cos(theta, out=cos_sin[0])
        np.sin(theta, out=cos_sin[1])
        np.add(rate[0], rate[1], out=both[0])
        np.subtract(rate[0], rate[1], out=both[1])
        np.multiply(self._wheel_to_body, both, out=out[1:3])  # beta (into y's row, read next), omega
        np.multiply(out[1], cos_sin, out=out[0:2])
        return cos_sin

    def _observe(self, state: np.ndarray) -> None:
        """The velocity rows of ``state`` from its pose and wheel rates (``AnalyticPlant._publish``)."""
        self._kinematics(state[_VELOCITY], state[_THETA], state[_RATE])
