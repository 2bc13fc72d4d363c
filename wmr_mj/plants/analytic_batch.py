"""The analytic plant over a batch of cells: eqs (1)-(4) integrated by RK4 elementwise over N cells in numpy (issue 20).

``AnalyticBatchPlant`` steps N ``AnalyticPlant`` cells (each built as for a single run, its payload
schedule included) as one batch plant: every per-cell constant of the right-hand side
(``wmr_mj.plants.analytic.equation_constants``: Table 1, the variant's M and B, the slope, a payload
once added) is an (N,) row, the state an array of cells along its last axis, and each floating-point
operation of ``AnalyticPlant.step`` is one numpy call over the cells, in the same order. numpy's
elementwise +, -, *, / are IEEE operations as Python's, and its float64 ``cos`` and ``sin`` call the
same libm as ``math`` on this project's machine (x86-64 with AVX2, no AVX-512: numpy dispatches no
SIMD kernel for them; ``tests/test_analytic_batch.py`` holds a cell equal to the single run bit for
bit, at every batch size). Nothing reduces across cells, so a cell's numbers do not depend on its
batch. The terms that are zero in the cells taken (the slip terms of eq (4), which need no slip
source; the slope terms when no cell is inclined) are left out: adding a zero changes at most the sign
of a zero.

With the extra ``[jit]`` the step is one compiled call instead (``wmr_mj.plants.analytic_kernel``, the same
operations in the same order; ``controllers.compiled`` chooses at construction), the numpy path below its
reference.

Taken: an ``AnalyticPlant`` without a slip source, or a ``PayloadSchedule`` of one (``batch_key``).
Not taken: a slip source (prescribed or replayed) and a plant behind motors (``ActuatedPlant``),
stepped by ``PlantCells`` one after the other; the friction-slip plant has its own
(``wmr_mj.plants.friction_batch``); ``wmr_mj.plants.batching.batch_plant`` chooses. The disturbances
are sampled by ``wmr_mj.plants.cell_disturbances``.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from controllers import compiled
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.analytic_kernel import CONSTANTS, STEP_KERNEL, constant_column
from wmr_mj.plants.base import LAYOUT
from wmr_mj.plants.cell_disturbances import CellDisturbances
from wmr_mj.plants.cells import CellObservations, PlantCells, ScheduledCells
from wmr_mj.plants.payload import PayloadSchedule
from wmr_mj.plants.slip import NoSlip

# Batch size from which AnalyticBatchPlant costs less per robot-step than each cell's AnalyticPlant
# (PlantCells), measured with benchmarks/analytic_batch.py (docs/speed.md): 8 on the numpy path, 2 with
# the compiled kernels (3.0 against 5.6 us per robot-step at 2 cells).
VECTORISED_FROM = 2 if compiled.active() else 8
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


class AnalyticBatchPlant(ScheduledCells):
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
        super().__init__(plants, batch_key, "AnalyticPlant cells without slip source (or PayloadSchedule of one) "
                                            "of one time step")
        n = self.n
        self._upper = np.array([self.torque_limit] * 2)  # (2, N): a numpy call on equal shapes costs less
        self._lower = -self._upper
        self._steps = np.zeros(n, dtype=np.int64)
        # The step's constants as 0-d arrays: numpy takes them faster than Python floats, with the same values.
        h = self.dt
        self._h, self._half_h, self._sixth_h, self._two = (np.array(v) for v in (h, 0.5 * h, h / 6.0, 2.0))
        # Per-cell constants (equation_constants), one row over the cells each (CONSTANTS)
        self._constants = np.empty((len(CONSTANTS), n))
        for i in range(n):
            self._load_constants(i)
        self._inclined = bool(np.any(self._constants[CONSTANTS.index("gx"):CONSTANTS.index("gy") + 1] != 0.0))
        self._rows = tuple(self._constants)

        self.observations = CellObservations(n)
        self._values = self.observations.values
        # The state and its observation, rows of the observation's LAYOUT over the cells: the step writes
        # the next state into the other buffer, which then becomes the current one.
        defaults = self._values[:, :_ROWS].T
        self._now, self._next = defaults.copy(), defaults.copy()
        self._stages = [np.zeros((_RATE.stop, n)) for _ in range(4)]
        self._combination = np.empty((_RATE.stop, n))
        # Every row the step reads or writes, as views made once (a view costs about a third of a
        # numpy call on 64 cells, and a call broadcasting a row over two costs four: the calls are on rows).
        self._scratch = tuple(np.empty(n) for _ in range(10))
        self._net = np.empty((2, n))
        self._state_views = {id(b): self._views_of(b) for b in (self._now, self._next)}
        self._stage_views = [self._views_of_stage(k) for k in self._stages]

        self._disturbances = CellDisturbances([p._disturbance for p in self.cells], self.observations)
        # One compiled call per step instead of ~110 numpy calls (controllers.compiled; None: the numpy path)
        self._kernel = compiled.chosen(STEP_KERNEL)

    @staticmethod
    def _views_of(state: np.ndarray) -> tuple:
        """(rates inputs, velocity outputs, rows of the step) of a state buffer: theta, nu_R, nu_L; beta (in
        y's row, read before y' is written), x', y', theta' (no nu'); the rows the step writes."""
        v, rate = _VELOCITY.start, _RATE.start
        inputs = (state[_THETA], state[rate], state[rate + 1])
        outputs = (state[v + 1], state[v], state[v + 1], state[v + 2], None, None)
        d = _DISTURBANCE.start
        return inputs, outputs, (state[_RATE], state[_TORQUE], state[_DISTURBANCE], state[_INTEGRATED],
                                 state[d], state[d + 1])

    @staticmethod
    def _views_of_stage(stage: np.ndarray) -> tuple:
        """(rates inputs, rates outputs, stage state) of one stage buffer: its theta (in the first velocity
        row) and nu (in the wheel-angle rows: phi' = nu); beta (in y's row), x', y', theta', nu'; its
        theta and nu rows."""
        a, rate = _ANGLE.start, _RATE.start
        inputs = (stage[_VELOCITY.start], stage[a], stage[a + 1])
        outputs = (stage[1], stage[0], stage[1], stage[_THETA], stage[rate], stage[rate + 1])
        return inputs, outputs, (stage[_VELOCITY.start], stage[_ANGLE], stage[_RATE])

    def _load_constants(self, i: int) -> None:
        """Cell ``i``'s column of the per-cell constants, from its plant's current parameters."""
        self._constants[:, i] = constant_column(self.cells[i].constants)

    def reset(self, poses: np.ndarray) -> np.ndarray:
        """Place each cell's M at ``poses[i]`` = (x, y, theta) with the wheels at rest, time 0, without
        its payload (``AnalyticPlant.reset``, ``PayloadSchedule.reset``); returns the (N, SIZE) values."""
        poses = self._reset_cells("AnalyticBatchPlant.reset", poses)
        state = self._now
        state[:_TORQUE.stop] = 0.0
        state[_DISTURBANCE] = 0.0
        state[_POSE] = poses.T
        self._steps[:] = 0
        inputs, outputs, _ = self._state_views[id(state)]
        self._rates(inputs, outputs, None, None)
        self._values[:, :_ROWS] = state.T
        self.observations.set_time(0.0)
        return self._values

    def step(self, torque: np.ndarray, ids: np.ndarray) -> None:
        """Apply (N, 2) wheel torques (saturated per cell) for one ``dt`` to the cells ``ids`` (sorted, finite
        torques: the runner stops a cell before a non-finite one); the others keep their state."""
        now, new, steps = self._now, self._next, self._steps
        self._add_payloads(ids)
        if self._kernel is not None:  # the state stepped in place, its disturbance rows written first
            t = int(steps[ids[0]]) * self.dt
            self._disturbances.write(t, ids, now[_DISTURBANCE.start], now[_DISTURBANCE.start + 1])
            self._kernel(now, torque, self.torque_limit, self._constants, ids, self._inclined, self.dt,
                         self._values, steps)
            self.observations.set_times((steps * self.dt).tolist(), ids.tolist())
            return
        every = len(ids) == self.n
        now_views, new_views = self._state_views[id(now)], self._state_views[id(new)]
        _, tau, disturbance, _, right, left = new_views[2]
        np.maximum(torque.T, self._lower, out=tau)
        np.minimum(tau, self._upper, out=tau)
        # tau_d(t) of eq (4) at the start of the step; the cells stepped together have taken the same
        # number of steps (ended cells are not stepped again): one t.
        self._disturbances.write(int(steps[ids[0]]) * self.dt, ids, right, left)
        net = np.subtract(tau, disturbance, out=self._net)
        with np.errstate(all="ignore"):  # a diverged cell's state (the runner stops it)
            self._integrate(now_views, new_views[2][3], net)
            self._rates(new_views[0], new_views[1], None, None)
        if every:
            steps += 1
            self._now, self._next = new, now
            self._values[:, :_ROWS] = new.T
        else:
            steps[ids] += 1
            now[:, ids] = new[:, ids]
            self._values[ids, :_ROWS] = new.T[ids]
        self.observations.set_times((steps * self.dt).tolist(), ids.tolist())

    def _integrate(self, now_views: tuple, new_integrated: np.ndarray, net: np.ndarray) -> None:
        """One RK4 step of ``AnalyticPlant.step`` from the state of ``now_views`` into ``new_integrated``, the
        net torque tau - tau_d held. Each stage's rates are rows of the state's layout (x', y', theta'; phi' =
        the stage's nu; nu'), so that the final combination is one call per operation over every state."""
        k1, k2, k3, k4 = self._stages
        views = self._stage_views
        state_inputs, _, (state_rate, _, _, state_integrated, _, _) = now_views
        theta = state_inputs[0]
        np.copyto(views[0][2][1], state_rate)
        net_right, net_left = net
        self._rates(state_inputs, views[0][1], net_right, net_left)
        for (inputs, outputs, (stage_theta, stage_rate, _)), (_, previous, (_, _, previous_rates)), step in zip(
                views[1:], views[:3], (self._half_h, self._half_h, self._h)):
            # th + h w, nu + h nu' of the previous stage (h / 2 for the middle stages)
            np.multiply(previous[3], step, out=stage_theta)
            np.add(theta, stage_theta, out=stage_theta)
            np.multiply(previous_rates, step, out=stage_rate)
            np.add(state_rate, stage_rate, out=stage_rate)
            self._rates(inputs, outputs, net_right, net_left)
        total = self._combination
        np.add(k2, k3, out=total)
        np.multiply(total, self._two, out=total)
        np.add(k1, total, out=total)
        np.add(total, k4, out=total)
        np.multiply(total, self._sixth_h, out=total)
        np.add(state_integrated, total, out=new_integrated)

    def _rates(self, inputs: tuple, outputs: tuple, net_right, net_left) -> None:
        """``_make_equations``' rates at (theta, nu) of ``inputs`` into the rows ``outputs``, the net torque
        held; with ``net_right`` None the kinematics alone (``AnalyticPlant._publish``)."""
        theta, rate_right, rate_left = inputs
        beta, x_dot, y_dot, omega, acc_right, acc_left = outputs
        c, s, wheel_sum, wheel_difference, coriolis_rate, coupling, rhs_right, rhs_left, first, second = self._scratch
        half_r, r_over_2b, c_b, inv11, inv12, inv21, inv22, gx, gy, slope_axial, slope_yaw = self._rows
        np.cos(theta, out=c)
        np.sin(theta, out=s)
        np.add(rate_right, rate_left, out=wheel_sum)
        np.multiply(half_r, wheel_sum, out=beta)
        np.subtract(rate_right, rate_left, out=wheel_difference)
        np.multiply(r_over_2b, wheel_difference, out=omega)
        np.multiply(beta, c, out=x_dot)
        np.multiply(beta, s, out=y_dot)  # y_dot is beta's row
        if net_right is None:
            return
        if self._inclined:
            np.multiply(gx, c, out=first)
            np.multiply(gy, s, out=second)
            np.add(first, second, out=first)  # g_fwd
            np.multiply(slope_axial, first, out=first)
            np.add(net_right, first, out=rhs_right)
            np.add(net_left, first, out=rhs_left)
            np.multiply(gy, c, out=first)
            np.multiply(gx, s, out=second)
            np.subtract(first, second, out=first)  # g_lat
            np.multiply(slope_yaw, first, out=first)
            np.add(rhs_right, first, out=rhs_right)
            np.subtract(rhs_left, first, out=rhs_left)
            net_right, net_left = rhs_right, rhs_left
        # - B(w) nu: right - c_B w nu_L, left + c_B w nu_R
        np.multiply(c_b, omega, out=coriolis_rate)
        np.multiply(coriolis_rate, rate_left, out=coupling)
        np.subtract(net_right, coupling, out=rhs_right)
        np.multiply(coriolis_rate, rate_right, out=coupling)
        np.add(net_left, coupling, out=rhs_left)
        np.multiply(inv11, rhs_right, out=acc_right)
        np.multiply(inv12, rhs_left, out=coupling)
        np.add(acc_right, coupling, out=acc_right)
        np.multiply(inv21, rhs_right, out=acc_left)
        np.multiply(inv22, rhs_left, out=coupling)
        np.add(acc_left, coupling, out=acc_left)
