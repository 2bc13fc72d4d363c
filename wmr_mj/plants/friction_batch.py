"""The friction-slip plant over a batch of cells: ``FrictionPlant.step`` elementwise over N cells in numpy (issue 20).

Each cell is built as for a single run (its ``FrictionPlant``, its payload schedule); its constants
(``wmr_mj.plants.friction.rate_constants``, the static load, the stiffest stable creep, the creep
speed, the caster) are (N,) rows, its terrain a padded table of patches, and the step is the scalar
step's expressions written over arrays of cells (numpy evaluates ``a + b * c - d`` in Python's order,
with the same IEEE operations). In the friction law's ``creep_ratio``, ``math.hypot`` and
``math.tanh`` (which numpy rounds differently: ``np.tanh`` dispatches a SIMD kernel here) are called
element by element, so each cell is its ``FrictionPlant`` bit for bit (``tests/test_analytic_batch.py``;
a change to ``creep_ratio`` must be made in ``_creep_ratios`` too, and that test fails until it is). Nothing reduces across
cells. With the extra ``[jit]`` the step is one compiled call (``_step_cells``, the same operations in the
same order, ``math.tanh`` and CPython's hypot transcribed in ``controllers.cpython_hypot``), the numpy path
its reference. Taken: a ``FrictionPlant`` (or a ``PayloadSchedule`` of one); cells must share the time step
and ``load_transfer`` (``batch_key``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from controllers import compiled, cpython_hypot
from wmr_mj.plants.base import LAYOUT
from wmr_mj.plants.cell_disturbances import CellDisturbances
from wmr_mj.plants.cells import CellObservations, ScheduledCells
from wmr_mj.plants.friction import FrictionPlant, rates_under_forces, state_rates
from wmr_mj.plants.payload import PayloadSchedule

# Batch size from which FrictionBatchPlant costs less per robot-step than each cell's FrictionPlant: on the
# numpy path its step costs ~970 us + 12 us per cell (the creep ratio cell by cell), FrictionPlant's ~65 us;
# with the compiled kernel ~7 us + 1.2 us per cell (docs/speed.md).
VECTORISED_FROM = 2 if compiled.active() and cpython_hypot.MATCHES_THIS_PYTHON else 24
_ROWS = LAYOUT["disturbance"].stop
_CONSTANTS = ("m", "c", "i_m", "i_w", "r", "b", "mc", "det", "gx", "gy", "stiffest", "wheel_load", "weight",
              "caster_ahead", "creep_speed", "inverse_creep")


def batch_key(plant) -> tuple | None:
    """What cells of ``FrictionBatchPlant`` must share, or None for a plant it does not take."""
    core = plant.plant if isinstance(plant, PayloadSchedule) else plant
    if type(core) is FrictionPlant:
        return ("friction", core.dt, core.load_transfer)
    return None


def _creep_ratios(slip: np.ndarray, lateral: np.ndarray, inverse_creep: np.ndarray) -> np.ndarray:
    """``creep_ratio`` of each cell: its ``math.hypot`` and ``math.tanh`` element by element (numpy's round
    differently), its products, quotient and branch in numpy (the same IEEE operations)."""
    n = slip.size
    speed = np.fromiter(map(math.hypot, slip.tolist(), lateral.tolist()), float, n)
    q = speed * inverse_creep
    return np.where(q > 1e-9, np.fromiter(map(math.tanh, q.tolist()), float, n) / speed, inverse_creep)



def _maximum(a, b):
    """``np.maximum`` of two floats (a NaN wins, as there)."""
    return a if a >= b or a != a else b


def _minimum(a, b):
    """``np.minimum`` of two floats (a NaN wins, as there)."""
    return a if a <= b or a != a else b


_maximum_compiled, _minimum_compiled = compiled.kernel(_maximum), compiled.kernel(_minimum)


_hypot = cpython_hypot.hypot  # a kernel calls kernels by module-level names (controllers.compiled)


def _coulomb_of(limit, inverse_creep, slip, lateral):
    """``_make_rates``' coulomb with ``creep_ratio``: (F, S), CPython's hypot (``controllers.cpython_hypot``)."""
    speed = _hypot(slip, lateral)
    q = speed * inverse_creep
    gain = limit * (math.tanh(q) / speed if q > 1e-9 else inverse_creep)
    return -gain * slip, -gain * lateral


_coulomb_compiled = compiled.kernel(_coulomb_of)


def _cell_rates(k, i, state, f_r, f_l, lim_r, lim_l, ic_r, ic_l):
    """``friction.state_rates`` of cell ``i`` (constants ``k``) at the 10 values ``state``."""
    coulomb = _coulomb_compiled
    r, b = k[4, i], k[5, i]
    th, v, u, w, nu_r, nu_l = state[2], state[3], state[4], state[5], state[8], state[9]
    fr, sr = coulomb(lim_r, ic_r, v + b * w - r * nu_r, u)
    fl, sl = coulomb(lim_l, ic_l, v - b * w - r * nu_l, u)
    return rates_under_forces(k[0, i], k[1, i], k[2, i], k[3, i], r, b, k[6, i], k[7, i], k[8, i], k[9, i],
                              math.cos(th), math.sin(th), v, u, w, nu_r, nu_l, fr, sr, fl, sl, f_r, f_l)


_cell_rates_compiled = compiled.kernel(_cell_rates)


def _surface_at(floor, patches, i, x, y):
    """``FrictionBatchPlant._surface`` of cell ``i``: the first listed patch containing (x, y), else the floor."""
    for p in range(patches.shape[0]):
        if patches[p, 0, i] <= x and x <= patches[p, 1, i] and patches[p, 2, i] <= y and y <= patches[p, 3, i]:
            return patches[p, 4, i]
    return floor[i]


_surface_compiled = compiled.kernel(_surface_at)


def _step_cells(state, loads, torque, limit, k, floor, tyres, patches, load_transfer, right, left, ids, h,
                values, steps):
    """``FrictionBatchPlant.step``'s arithmetic for the cells ``ids`` in one compiled call, each operation
    in its order: saturation, friction at the wheels, transferred loads, the RK4 step and the observation
    (``_publish``), from ``state`` and ``loads`` (written back) with tau_d in ``right``, ``left``."""
    maximum = _maximum_compiled  # one name each (a tuple of them would be numba's experimental function type)
    minimum = _minimum_compiled
    coulomb = _coulomb_compiled
    rates = _cell_rates_compiled
    surface = _surface_compiled
    s0 = np.empty(10)
    stage = np.empty(10)
    for i in ids:
        tau_r = minimum(maximum(torque[i, 0], -limit[i]), limit[i])
        tau_l = minimum(maximum(torque[i, 1], -limit[i]), limit[i])
        f_r, f_l = tau_r - right[i], tau_l - left[i]
        for j in range(10):
            s0[j] = state[j, i]
        r, b, creep, inverse_creep = k[4, i], k[5, i], k[14, i], k[15, i]
        dx, dy = -b * math.sin(s0[2]), b * math.cos(s0[2])
        mu_r = minimum(tyres[0, i], surface(floor, patches, i, s0[0] - dx, s0[1] - dy))
        mu_l = minimum(tyres[1, i], surface(floor, patches, i, s0[0] + dx, s0[1] + dy))
        load_r, load_l = loads[0, i], loads[1, i]
        if load_transfer:  # _transferred_loads
            weight = k[12, i]
            caster = maximum(0.0, (k[1, i] * weight - (f_r + f_l)) / k[13, i])
            wheels = weight - caster
            v, u, w, nu_r, nu_l = s0[3], s0[4], s0[5], s0[8], s0[9]
            lateral = (coulomb(mu_r * load_r, inverse_creep, v + b * w - r * nu_r, u)[1]
                       + coulomb(mu_l * load_l, inverse_creep, v - b * w - r * nu_l, u)[1])
            shift = -(r * lateral + w * k[3, i] * (nu_r + nu_l)) / b
            shift = minimum(maximum(shift, -wheels), wheels)
            load_r, load_l = 0.5 * (wheels - shift), 0.5 * (wheels + shift)
        lim_r, lim_l = mu_r * load_r, mu_l * load_l
        ic_r = 1.0 / maximum(creep, lim_r / k[10, i])
        ic_l = 1.0 / maximum(creep, lim_l / k[10, i])
        k1 = rates(k, i, s0, f_r, f_l, lim_r, lim_l, ic_r, ic_l)
        for j in range(10):
            stage[j] = s0[j] + 0.5 * h * k1[j]
        k2 = rates(k, i, stage, f_r, f_l, lim_r, lim_l, ic_r, ic_l)
        for j in range(10):
            stage[j] = s0[j] + 0.5 * h * k2[j]
        k3 = rates(k, i, stage, f_r, f_l, lim_r, lim_l, ic_r, ic_l)
        for j in range(10):
            stage[j] = s0[j] + h * k3[j]
        k4 = rates(k, i, stage, f_r, f_l, lim_r, lim_l, ic_r, ic_l)
        h6 = h / 6.0
        for j in range(10):
            state[j, i] = s0[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        loads[0, i], loads[1, i] = load_r, load_l
        x, y, th, v, u, w = state[0, i], state[1, i], state[2, i], state[3, i], state[4, i], state[5, i]
        nu_r, nu_l = state[8, i], state[9, i]
        c, s = math.cos(th), math.sin(th)
        row = (x, y, th, v * c - u * s, v * s + u * c, w, state[6, i], state[7, i], nu_r, nu_l, tau_r, tau_l,
               v + b * w - r * nu_r, v - b * w - r * nu_l, u, load_r, load_l)
        for j in range(17):
            values[i, j] = row[j]
        values[i, 19], values[i, 20] = right[i], left[i]
        steps[i] += 1


_STEP_KERNEL = compiled.kernel(_step_cells) if cpython_hypot.MATCHES_THIS_PYTHON else None

class FrictionBatchPlant(ScheduledCells):
    """N friction-slip plants (``batch_key``) stepped together, each cell bit for bit its ``FrictionPlant``.

    Parameters
    ----------
    plants : one plant per cell, a ``FrictionPlant`` or a ``PayloadSchedule`` of one, of one time step
        and one ``load_transfer``.

    Attributes
    ----------
    name : "analytic" (as ``FrictionPlant``).
    dt : physics step [s].
    torque_limit : (N,) each cell's symmetric wheel-torque limit [N m].
    observations : the cells' observations (``CellObservations``).
    """

    name = "analytic"

    def __init__(self, plants: Sequence) -> None:
        super().__init__(plants, batch_key, "FrictionPlant cells (or PayloadSchedule of one) of one time step "
                                            "and load_transfer")
        n = self.n
        self.load_transfer = self.cells[0].load_transfer
        self._steps = np.zeros(n, dtype=np.int64)
        self._constants = np.empty((len(_CONSTANTS), n))
        for i in range(n):
            self._load_constants(i)
        # The terrain: floor and tyre friction, and the patches padded to the most of any cell (an empty
        # patch contains no point)
        terrains = [p.terrain for p in self.cells]
        self._floor = np.array([t.floor_friction for t in terrains])
        self._tyres = np.array([t.wheel_friction for t in terrains]).T  # (2, N)
        most = max(len(t.patches) for t in terrains)
        self._patches = np.empty((most, 5, n))
        self._patches[:] = np.array([math.inf, -math.inf, math.inf, -math.inf, 0.0])[None, :, None]
        for i, terrain in enumerate(terrains):
            for k, patch in enumerate(terrain.patches):
                self._patches[k, :, i] = (*patch.x_range, *patch.y_range, patch.friction)
        self.observations = CellObservations(n)
        self._values = self.observations.values
        self._observed = self._values[:, :_ROWS].T.copy()  # the observation's rows over the cells
        self._state = np.zeros((10, n))  # x, y, theta, v, u, w, phi_R, phi_L, phi_R', phi_L' (FrictionPlant)
        self._loads = np.zeros((2, n))
        self._disturbances = CellDisturbances([p._disturbance for p in self.cells], self.observations)
        # One compiled call per step (controllers.compiled; None: the numpy path)
        self._kernel = compiled.chosen(_STEP_KERNEL)

    def _load_constants(self, i: int) -> None:
        """Cell ``i``'s column of the per-cell constants, from its plant's current parameters."""
        plant = self.cells[i]
        self._constants[:, i] = (*plant.rate_constants, plant._stiffest, plant.wheel_load,
                                 plant.params.total_mass * plant._normal_gravity, plant.caster_ahead,
                                 plant.creep_speed, 1.0 / plant.creep_speed)

    def reset(self, poses: np.ndarray) -> np.ndarray:
        """Place each cell's M at ``poses[i]`` = (x, y, theta) at rest, time 0, without its payload
        (``FrictionPlant.reset``, ``PayloadSchedule.reset``); returns the (N, SIZE) values."""
        poses = self._reset_cells("FrictionBatchPlant.reset", poses)
        self._state[:] = 0.0
        self._state[0:3] = poses.T
        wheel_load = self._constants[_CONSTANTS.index("wheel_load")]
        self._loads[:] = wheel_load
        self._steps[:] = 0
        self._observed[LAYOUT["disturbance"]] = 0.0
        self._publish(self._state, np.zeros((2, self.n)), self._observed)
        self._values[:, :_ROWS] = self._observed.T
        self.observations.set_time(0.0)
        return self._values

    def step(self, torque: np.ndarray, ids: np.ndarray) -> None:
        """Apply (N, 2) wheel torques (saturated per cell) for one ``dt`` to the cells ``ids`` (sorted, finite
        torques: the runner stops a cell before a non-finite one); the others keep their state."""
        steps, h = self._steps, self.dt
        self._add_payloads(ids)
        if self._kernel is not None:  # the state stepped in place, tau_d written first
            right, left = self._observed[LAYOUT["disturbance"]]
            self._disturbances.write(int(steps[ids[0]]) * h, ids, right, left)
            self._kernel(self._state, self._loads, torque, self.torque_limit, self._constants, self._floor,
                         self._tyres, self._patches, self.load_transfer, right, left, ids, h, self._values, steps)
            self.observations.set_times((steps * h).tolist(), ids.tolist())
            return
        limit = self.torque_limit
        tau = np.minimum(np.maximum(torque.T, -limit), limit)
        observed = self._observed.copy()
        disturbance = observed[LAYOUT["disturbance"]]
        self._disturbances.write(int(steps[ids[0]]) * h, ids, disturbance[0], disturbance[1])
        f_r, f_l = tau - disturbance
        (m, c, i_m, i_w, r, b, mc, det, gx, gy, stiffest, wheel_load, weight, caster_ahead, creep,
         inverse_creep) = self._constants
        with np.errstate(all="ignore"):  # a diverged cell's state (the runner stops it)
            mu_r, mu_l = self._friction(self._state)
            s0 = self._state
            loads = self._transferred_loads(s0, f_r + f_l, mu_r, mu_l) if self.load_transfer else self._loads
            # the friction limits mu N of the step, and their creep speeds (never stiffer than stable)
            lim_r, lim_l = mu_r * loads[0], mu_l * loads[1]
            ic_r = 1.0 / np.maximum(creep, lim_r / stiffest)
            ic_l = 1.0 / np.maximum(creep, lim_l / stiffest)
            held = (f_r, f_l, lim_r, lim_l, ic_r, ic_l)
            k1 = self._rates(s0, *held)
            k2 = self._rates(s0 + 0.5 * h * k1, *held)
            k3 = self._rates(s0 + 0.5 * h * k2, *held)
            k4 = self._rates(s0 + h * k3, *held)
            h6 = h / 6.0
            state = s0 + h6 * (k1 + 2.0 * (k2 + k3) + k4)
            self._publish(state, tau, observed, loads)
        steps[ids] += 1
        self._state[:, ids] = state[:, ids]
        self._loads[:, ids] = loads[:, ids]
        self._observed[:, ids] = observed[:, ids]
        self._values[ids, :_ROWS] = observed.T[ids]
        self.observations.set_times((steps * h).tolist(), ids.tolist())

    def _friction(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``FrictionPlant.friction``: each wheel's friction at its ground point (right, left)."""
        x, y, theta = state[0:3]
        b = self._constants[_CONSTANTS.index("b")]
        dx, dy = -b * np.sin(theta), b * np.cos(theta)  # b y_b in the floor plane
        return (np.minimum(self._tyres[0], self._surface(x - dx, y - dy)),
                np.minimum(self._tyres[1], self._surface(x + dx, y + dy)))

    def _surface(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``Terrain.surface_friction`` per cell: the first listed patch containing the point, else the floor."""
        surface = self._floor
        for x0, x1, y0, y1, friction in self._patches[::-1]:
            surface = np.where((x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1), friction, surface)
        return surface

    def _coulomb(self, limit, inverse_creep, slip, lateral) -> tuple[np.ndarray, np.ndarray]:
        """``_make_rates``' coulomb over cells."""
        gain = limit * _creep_ratios(slip, lateral, inverse_creep)
        return -gain * slip, -gain * lateral

    def _transferred_loads(self, state, net_torque, mu_r, mu_l) -> np.ndarray:
        """``FrictionPlant._transferred_loads`` over cells: (2, N) N_R, N_L."""
        (m, com_ahead, i_m, i_w, r, b, mc, det, gx, gy, stiffest, wheel_load, weight, caster_ahead, creep,
         inverse_creep) = self._constants
        caster = np.maximum(0.0, (com_ahead * weight - net_torque) / caster_ahead)
        wheels = weight - caster
        _, _, _, v, u, w, _, _, nu_r, nu_l = state
        lateral = (self._coulomb(mu_r * self._loads[0], inverse_creep, v + b * w - r * nu_r, u)[1]
                   + self._coulomb(mu_l * self._loads[1], inverse_creep, v - b * w - r * nu_l, u)[1])
        shift = -(r * lateral + w * i_w * (nu_r + nu_l)) / b  # N_L - N_R
        shift = np.minimum(np.maximum(shift, -wheels), wheels)
        return np.array([0.5 * (wheels - shift), 0.5 * (wheels + shift)])

    def _rates(self, state, f_r, f_l, lim_r, lim_l, ic_r, ic_l) -> np.ndarray:
        """``friction.state_rates`` over cells, (10, N)."""
        return np.array(state_rates(self._constants[:10], self._coulomb, np.cos, np.sin, state, f_r, f_l,
                                    lim_r, lim_l, ic_r, ic_l))

    def _publish(self, state: np.ndarray, tau: np.ndarray, observed: np.ndarray, loads: np.ndarray | None = None) -> None:
        """``FrictionPlant._publish`` into the observation rows ``observed``."""
        x, y, th, v, u, w, ph_r, ph_l, nu_r, nu_l = state
        c, s = np.cos(th), np.sin(th)
        r, b = self._constants[_CONSTANTS.index("r")], self._constants[_CONSTANTS.index("b")]
        load_r, load_l = self._loads if loads is None else loads
        observed[0:17] = (x, y, th, v * c - u * s, v * s + u * c, w, ph_r, ph_l, nu_r, nu_l, tau[0], tau[1],
                          v + b * w - r * nu_r, v - b * w - r * nu_l, u, load_r, load_l)
