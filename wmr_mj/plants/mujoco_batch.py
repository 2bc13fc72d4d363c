"""The MuJoCo plant over a batch of cells: N robots of one compiled model stepped together on
``mujoco.batch.Batch`` (issue 20).

Each cell is built as a ``MujocoPlant`` (its checks, settling, the recompilation with wheel spheres
of r + sag / 2 and its tipping moment are those of a single run); the batch steps the first cell's
recompiled model with per-cell values of the fields the cells may differ in (``expand``): the wheel
contacts' friction (``pair_friction``, or the wheel geoms' ``geom_friction`` in a model without
wheel-floor pairs) and surface velocity (the per-step contact treatment), the motors' control range (torque limit) and the base body's mass,
centre and inertia (a payload). Everything else of the compiled model must be equal
(``batch_key``). MuJoCo's batch is bit-identical to a loop over one MjData per cell at any thread
count, and the per-step code below is the scalar code of ``MujocoPlant`` written elementwise over
cells (no reduction across cells), so a cell's numbers do not depend on the batch it runs in.

Per-wheel contact forces come from the model's contact sensors (``wheel_*_contact``: found, normal,
two tangent forces), as in ``MujocoPlant``: ``sensordata`` is bound as a live (N, nsensordata)
array that the batch refreshes after every step, one substep behind the state as with ``mj_step``.

The contact treatment per step (``cap_friction_references``, ``classify_lifts``) is kept in
separate functions, the vectorised twins of ``MujocoPlant._cap_friction_reference`` and
``_classify_lift``: a change there must be made here too
(``tests/test_batch.py`` holds both to the same numbers), and in the compiled kernels that do the
per-step arithmetic where numba is installed (``mujoco_batch_kernel``: the observation, the contact
treatment, the saturated torques and the shared disturbances' writes, one call each side of the
batch's step; ``tests/test_mujoco_batch_kernel.py`` holds them to this numpy code and to each cell's
``MujocoPlant`` bit for bit).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import mujoco
import mujoco.batch
import numpy as np

from controllers import compiled
from wmr_mj.plants import mujoco_batch_kernel as kernel
from wmr_mj.plants.base import HOPPING, ON_FLOOR, SIZE, TIPPING
from wmr_mj.plants.cells import CellObservations
from wmr_mj.plants.mujoco import (CONTACT_SENSOR_SIZE, CONTACT_SENSORS, SLIP_REFERENCE_CAP, MujocoPlant, _conjugate,
                                  _quaternion_product, _rotate, _yaw_quaternion, centre_rise_rate, into_floor_frame,
                                  platform_with_payload, rotation_and_heading, support_lines, support_moments)
from wmr_mj.plants.payload import Payload, PayloadSchedule

_RIGHT_DOF, _LEFT_DOF = kernel.WHEEL_DOFS
# Batch size from which the per-step code elementwise over cells (``MujocoBatchPlant``) costs no more
# than each cell's own (``MujocoCells``): in numpy, measured on the constant-torque loop of
# benchmarks/step_cost.py --batch with either plant, a tie at 16 cells and 0.75x at 32; compiled, the
# plant's own Python costs less than MujocoCells' from one cell on (1.5x against 1.9x a bare mj_step at
# N = 1, 0.19x against 1.7x at 8: docs/speed.md), and a batch of one keeps the single plant's code.
VECTORISED_FROM = 2 if compiled.active() else 16
_CAP_SQUARED = SLIP_REFERENCE_CAP * SLIP_REFERENCE_CAP
# Model fields that must be equal in every cell of a batch (the rest of the structure follows from
# the scene file, which is part of the key): compared at construction.
_SHARED_FIELDS = ("body_pos", "body_mass", "body_ipos", "body_inertia", "geom_size", "geom_pos",
                  "geom_quat", "geom_solref", "opt.timestep", "opt.gravity")


def batch_key(plant: MujocoPlant) -> tuple:
    """What must be equal for MuJoCo plants to share a batch: the scene, Table 1, the slope, dt, the
    number of friction patches (each adds a visual geom) and whether the torque is limited."""
    terrain = plant.terrain
    return ("mujoco", plant.params, terrain.slope, plant.dt, len(terrain.patches), math.isfinite(plant.torque_limit),
            plant.model.ngeom)


class MujocoCells:
    """N ``MujocoPlant`` cells, each running its own per-step code, their MuJoCo states stepped together
    on one ``mujoco.batch.Batch`` (each simulation on its cell's own model, ``Batch.set_models``).

    Each plant's ``step`` is split around ``mj_step`` (``prepare_step``, ``finish_step``): the
    batch steps every cell's state between the two, in C (on ``nthread`` threads), and the plant's
    own code reads and writes the batch's rows (state, sensors, warnings) and its own model, which
    the batch reads. A cell's numbers are those of the single run by construction; the Python per
    cell is that of ``MujocoPlant.step``, so this is the batch plant of small batches (below
    ``VECTORISED_FROM`` cells), where ``MujocoBatchPlant``'s numpy calls cost more than it saves.

    Parameters
    ----------
    plants : one plant per cell, a ``MujocoPlant`` or a ``PayloadSchedule`` of one.
    nthread : threads of the batch.
    """

    name = "mujoco"

    def __init__(self, plants: Sequence, nthread: int = 1) -> None:
        if not plants:
            raise ValueError("plants: expected at least one plant")
        self.schedules = [p if isinstance(p, PayloadSchedule) else None for p in plants]
        self.cells = [p.plant if isinstance(p, PayloadSchedule) else p for p in plants]
        if not all(isinstance(p, MujocoPlant) for p in self.cells):
            raise ValueError("plants: expected MujocoPlant cells (or PayloadSchedule of one)")
        if len({batch_key(p) for p in self.cells}) != 1:
            raise ValueError("plants: expected plants that share one batch_key")
        self.n = len(self.cells)
        self.dt = self.cells[0].dt
        self.torque_limit = np.array([p.torque_limit for p in self.cells])
        self.observations = CellObservations(self.n)
        self._models = [p.model for p in self.cells]
        self.batch = mujoco.batch.Batch(self._models[0], self.n, nthread)
        self.batch.set_models(self._models)
        self._own_views = [(p._qpos, p._qvel, p._ctrl, p._qfrc_applied, p._contact_block, p._warning_counts)
                           for p in self.cells]
        qpos, qvel = self.batch.bind("qpos"), self.batch.bind("qvel")
        ctrl, qfrc = self.batch.bind("ctrl"), self.batch.bind("qfrc_applied")
        sensors, warnings = self.batch.bind("sensordata"), self.batch.warning
        start = int(self._models[0].sensor(CONTACT_SENSORS[0]).adr[0])
        block = slice(start, start + 2 * CONTACT_SENSOR_SIZE)
        self._batch_views = [(qpos[i], qvel[i], memoryview(ctrl[i]), memoryview(qfrc[i]), sensors[i, block],
                              warnings[i, :, 1]) for i in range(self.n)]
        self._integration = int(mujoco.mjtState.mjSTATE_INTEGRATION)

    @staticmethod
    def _point(plant: MujocoPlant, views) -> None:
        plant._qpos, plant._qvel, plant._ctrl, plant._qfrc_applied, plant._contact_block, plant._warning_counts = views

    def reset(self, poses: np.ndarray) -> np.ndarray:
        """Reset each plant on its own MjData (``MujocoPlant.reset``, or its ``PayloadSchedule``'s) and
        load that state into its simulation of the batch; returns the (N, SIZE) observation values."""
        poses = np.asarray(poses, dtype=float).reshape(self.n, 3)
        state = self.batch.state
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        for i, plant in enumerate(self.cells):
            self._point(plant, self._own_views[i])
            (self.schedules[i] or plant).reset(poses[i])
            mujoco.mj_getState(plant.model, plant.data, state[i], self._integration)
            self._point(plant, self._batch_views[i])
        self.batch.set_models(self._models)  # after any mj_setConst of a reset payload
        self._copy(range(self.n))
        return self.observations.values

    def step(self, torque: np.ndarray, ids: np.ndarray) -> None:
        """Step the cells ``ids`` (sorted) with their rows of ``torque``."""
        cells, schedules = self.cells, self.schedules
        resets = []
        edited = False
        for i in ids.tolist():
            schedule = schedules[i]
            if schedule is not None:  # PayloadSchedule.step, around the batch's step
                if schedule._steps == schedule._step_at:
                    schedule.plant.add_payload(schedule.payload)
                    edited = True
                schedule._steps += 1
            resets.append(cells[i].prepare_step(torque[i]))
        if edited:
            self.batch.set_models(self._models)  # the payload's mj_setConst changed a model
        self.batch.step(None if len(ids) == self.n else ids)
        for i, count in zip(ids.tolist(), resets):
            cells[i].finish_step(count)
        self._copy(ids.tolist())

    def _copy(self, ids) -> None:
        values, observations, cells = self.observations.values, self.observations.cells, self.cells
        for i in ids:
            own = cells[i].observation
            values[i] = own.values
            observations[i].sensed.time = own.sensed.time


class MujocoBatchPlant:
    """N ``MujocoPlant`` cells stepped together on one ``mujoco.batch.Batch``.

    Parameters
    ----------
    cells : the cells' plants, built as for a single run (``wmr_mj.compose.build.plant``'s
        MujocoPlant); they must share ``batch_key``. Their models are not stepped.
    payloads : per cell, the payload added at its time (``PayloadSchedule``) or None.
    nthread : threads of the batch (1: the caller's only).

    Attributes
    ----------
    name, dt : "mujoco" and the common time step.
    torque_limit : (N,) per-cell limits [N m].
    observations : the cells' observations (``values`` (N, SIZE) and one ``Observation`` per cell).
    """

    name = "mujoco"

    def __init__(self, cells: Sequence[MujocoPlant], payloads: Sequence[Payload | None] | None = None,
                 nthread: int = 1) -> None:
        if not cells:
            raise ValueError("cells: expected at least one MujocoPlant")
        keys = {batch_key(p) for p in cells}
        if len(keys) != 1:
            raise ValueError(f"cells: {len(keys)} different batch keys (expected plants that share the compiled model)")
        first = cells[0]
        for p in cells[1:]:
            for field in _SHARED_FIELDS:
                a = getattr(first.model.opt, field[4:]) if field.startswith("opt.") else getattr(first.model, field)
                b = getattr(p.model.opt, field[4:]) if field.startswith("opt.") else getattr(p.model, field)
                if field == "geom_size" or field == "geom_pos" or field == "geom_quat":
                    a, b = a[:self._collision_geoms(first)], b[:self._collision_geoms(first)]
                if not np.array_equal(a, b):
                    raise ValueError(f"cells: model field {field} differs (expected one compiled model)")
        n = len(cells)
        self.cells = list(cells)
        self.n = n
        self.dt = first.dt
        self.torque_limit = np.array([p.torque_limit for p in cells])
        self._limits = np.repeat(self.torque_limit[:, None], 2, axis=1)  # (N, 2) as the torques: no broadcast
        self._negative_limits = -self._limits
        self._payloads = list(payloads) if payloads is not None else [None] * n
        self._payload_steps = np.array([-1 if pl is None or pl.mass <= 0.0 else
                                        int(math.ceil(pl.time / first.dt - 1e-9)) for pl in self._payloads])
        self._arrivals: dict[int, list[int]] = {}  # step -> the cells whose payload arrives before it
        for i, at in enumerate(self._payload_steps.tolist()):
            if at >= 0:
                self._arrivals.setdefault(at, []).append(i)
        model = first.model  # flg_surfacevel is set on it (MujocoPlant): the batch copies it now
        self.batch = mujoco.batch.Batch(model, n, nthread)
        batch = self.batch
        self._qpos, self._qvel = batch.bind("qpos"), batch.bind("qvel")
        self._ctrl, self._qfrc = batch.bind("ctrl"), batch.bind("qfrc_applied")
        adr = int(model.sensor(CONTACT_SENSORS[0]).adr[0])
        self._contact = batch.bind("sensordata")[:, adr:adr + 2 * CONTACT_SENSOR_SIZE]
        # MuJoCo's count of state resets per cell (mjWARN_BADQACC), and its value before the step
        self._resets = batch.warning[:, int(mujoco.mjtWarning.mjWARN_BADQACC), 1]
        self._resets_before = self._resets.copy()
        self._wheel_geoms = first._wheel_geoms
        # The friction rule's target per wheel (MujocoPlant._set_friction): its pair's friction (both
        # tangent directions) or, without a wheel-floor pair, its geom's
        self._wheel_pairs = first._wheel_pairs
        self._pair_table = batch.expand("pair_friction") if model.npair else None
        self._geom_table = batch.expand("geom_friction")
        self._surface = batch.expand("geom_surfacevel")
        ctrlrange = batch.expand("actuator_ctrlrange")
        for i, p in enumerate(cells):
            ctrlrange[i] = p.model.actuator_ctrlrange
            self._geom_table[i] = p.model.geom_friction
            if self._pair_table is not None:
                self._pair_table[i] = p.model.pair_friction
        inert = np.flatnonzero((model.geom_contype == 0) & (model.geom_conaffinity == 0))
        self._flag_geom = int(inert[0]) if inert.size else -1  # a visual geom (``_set_platform``)
        if (self._payload_steps >= 0).any():
            self._body_mass = batch.expand("body_mass")
            self._body_ipos = batch.expand("body_ipos")
            self._body_inertia = batch.expand("body_inertia")

        # Per-cell constants of the single plants, as (N,) arrays
        def per_cell(get) -> np.ndarray:
            return np.array([get(p) for p in cells], dtype=float)

        self._half_track = per_cell(lambda p: p._half_track)
        self._radius = per_cell(lambda p: p._radius)
        self._spin_inertia = per_cell(lambda p: p._spin_inertia)
        self._tipping_moment = per_cell(lambda p: p.tipping_moment)
        self._caster_place = np.array([p._caster_place for p in cells])
        self._tangents = np.array([p._tangents for p in cells])  # (N, 2, 3)
        self._tip_window = np.array([p._tip_window for p in cells])
        self._rebound_window = np.array([p._rebound_window for p in cells])
        inertia = np.array([p._chassis_inertia for p in cells])  # (N, 6): ixx, ixy, ixz, iyy, iyz, izz
        self._chassis_inertia = tuple(inertia[:, k].copy() for k in range(6))
        self._rise_inertia = per_cell(lambda p: p._rise_inertia)
        self._weight = per_cell(lambda p: p._weight)
        self._mass = per_cell(lambda p: p._mass)
        self._centre = tuple(per_cell(lambda p: p._centre[k]) for k in range(3))
        shape = np.array([p._support_shape for p in cells])  # (N, 7)
        self._support_shape = tuple(shape[:, k].copy() for k in range(shape.shape[1]))
        self._rest_support = np.array([p._rest_support for p in cells]).T.copy()  # (17, N)
        self._support = self._rest_support.copy()  # the support lines of the state each cell's next step starts from
        self._settled = [(p._settled_height, p._settled_tilt) for p in cells]
        self._floor = first._floor
        self._into_floor = _conjugate(self._floor)
        self._inclined = first._inclined
        self._has_patches = first._has_patches
        self._terrains = [p.terrain for p in cells]
        self._disturbances: list[Callable[[float], np.ndarray] | None] = [p._disturbance for p in cells]
        # Cells with equal disturbances (frozen dataclasses of d(t)) share one call per step; the others
        # (the lumped d of eq 14 reads each cell's state) are called cell by cell.
        shared: dict = {}
        self._own_disturbance = []
        for i, d in enumerate(self._disturbances):
            if d is None:
                continue
            if hasattr(d, "bind"):
                self._own_disturbance.append(i)
            else:
                shared.setdefault(d, []).append(i)
        # (a group of every cell as a slice: a view, not the copies of an index array)
        self._shared_disturbance = [(d, slice(None) if len(ids) == n else np.array(ids)) for d, ids in shared.items()]
        # the same for the compiled step: each cell's group (-1: none) and the groups' values of d(t)
        self._shared_group = np.full(n, -1, dtype=np.int64)
        for g, ids in enumerate(shared.values()):
            self._shared_group[ids] = g
        self._shared_values = np.zeros((len(shared), 2))

        self.observations = CellObservations(n)
        for disturbance, cell in zip(self._disturbances, self.observations.cells):
            if hasattr(disturbance, "bind"):  # the lumped d of eq (14) reads the state each step starts from
                disturbance.bind(cell.sensed)
        self._values = self.observations.values
        # Per-cell state of the observation and the contact treatment (MujocoPlant's scalars), as views
        # into the few packed arrays the compiled observation takes (wmr_mj/plants/mujoco_batch_kernel.py)
        self._steps = np.zeros(n, dtype=np.int64)
        self._torque = np.zeros((n, 2))
        self._tau_d = np.zeros((n, 2))
        self._ground = np.zeros((n, 4))
        self._friction = np.array([p.wheel_friction() for p in cells])  # NaN with patches: the rule sets it
        self._float_state = np.zeros((7, n))
        self._theta = self._float_state[kernel.THETA]
        self._previous_rates = self._float_state[kernel.PREVIOUS_RATES:kernel.PREVIOUS_RATES + 2]
        self._previous_body_rates = self._float_state[kernel.PREVIOUS_BODY_RATES:kernel.PREVIOUS_BODY_RATES + 3]
        self._previous_rise_rate = self._float_state[kernel.PREVIOUS_RISE_RATE]
        self._counters = np.zeros((5, n), dtype=np.int64)
        self._last_caster_off = self._counters[kernel.LAST_CASTER_OFF]
        self._last_tip_moment = self._counters[kernel.LAST_TIP_MOMENT:kernel.LAST_TIP_MOMENT + 2]
        self._last_tip_landing = self._counters[kernel.LAST_TIP_LANDING:kernel.LAST_TIP_LANDING + 2]
        self._flags = np.zeros((6, n), dtype=bool)
        self._capped = self._flags[kernel.CAPPED:kernel.CAPPED + 2]
        self._tipping = self._flags[kernel.TIPPING_FLAGS:kernel.TIPPING_FLAGS + 2]
        self.rebounding = self._flags[kernel.REBOUNDING:kernel.REBOUNDING + 2]
        self._moments = np.zeros((7, n))
        self.roll_moment = self._moments[kernel.ROLL]
        self.rotation_moments = self._moments[kernel.ROTATION:kernel.ROTATION + 2].T
        self.lifting_moments = self._moments[kernel.LIFTING:kernel.LIFTING + 2].T
        self.tipping_thresholds = self._moments[kernel.THRESHOLDS:kernel.THRESHOLDS + 2].T
        self.tipping_thresholds[:] = self._tipping_moment[:, None]
        # The per-cell constants as contiguous (N,) rows; the wheels' states as (2, N)
        self._ones, self._minus_ones = np.ones(n), -np.ones(n)
        self._dt = np.full(n, self.dt)
        self._tangent_rows = self._tangents.transpose(2, 1, 0).copy()  # (3, 2, N): component, tangent axis, cell
        self._caster_ahead, self._caster_below, self._caster_radius = (self._caster_place[:, k].copy() for k in range(3))
        self._wheel_geom_list = list(self._wheel_geoms)
        self._rows = np.empty((SIZE, n))
        self._state = np.empty((9 + 8 + 2 * CONTACT_SENSOR_SIZE, n))  # qpos, qvel, contact sensors as rows
        # The compiled observation (None: the numpy code below) and its per-cell constants, (N, ...)
        self._observe_kernel = compiled.chosen(kernel.observe_cells)
        self._prepare_kernel = compiled.chosen(kernel.prepare_step)
        constants = np.empty((n, kernel.CONSTANTS))
        constants[:, kernel.HALF_TRACK], constants[:, kernel.RADIUS] = self._half_track, self._radius
        constants[:, kernel.SPIN_INERTIA], constants[:, kernel.DT] = self._spin_inertia, self.dt
        constants[:, kernel.TANGENTS:kernel.TANGENTS + 6] = self._tangents.reshape(n, 6)
        constants[:, kernel.CASTER_AHEAD:kernel.CASTER_RADIUS + 1] = self._caster_place[:, 0:3]
        constants[:, kernel.INERTIA:kernel.INERTIA + 6] = inertia
        constants[:, kernel.RISE_INERTIA], constants[:, kernel.TIPPING_MOMENT] = self._rise_inertia, self._tipping_moment
        constants[:, kernel.WEIGHT], constants[:, kernel.MASS] = self._weight, self._mass
        for k in range(3):
            constants[:, kernel.CENTRE + k] = self._centre[k]
        constants[:, kernel.SHAPE:kernel.SHAPE + shape.shape[1]] = shape
        self._constants = constants
        self._windows = np.stack((self._tip_window, self._rebound_window), axis=1).astype(np.int64)
        self._into_floor_array = np.array(self._into_floor if self._inclined else (), dtype=float)
        self._wheel_geom_array = np.array(self._wheel_geom_list, dtype=np.int64)

    @staticmethod
    def _collision_geoms(plant: MujocoPlant) -> int:
        """Geoms of the scene before the patches' visual boxes (added last, per cell)."""
        return plant.model.ngeom - len(plant.terrain.patches)

    # ------------------------------------------------------------------ Plant interface over cells

    def reset(self, poses: np.ndarray) -> np.ndarray:
        """Place each cell's M at ``poses[i]`` = (x, y, theta) at rest, time 0 (``MujocoPlant.reset``);
        returns the (N, SIZE) observation values."""
        poses = np.asarray(poses, dtype=float).reshape(self.n, 3)
        if not np.all(np.isfinite(poses)):
            raise ValueError("poses: expected finite (x, y, theta) per cell")
        batch = self.batch
        batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        for i, (x, y, theta) in enumerate(poses.tolist()):
            height, tilt = self._settled[i]
            self._qpos[i, 0:3] = _rotate(self._floor, (x, y, height))
            self._qpos[i, 3:7] = _quaternion_product(self._floor, _quaternion_product(_yaw_quaternion(theta), tilt))
            if self._payload_steps[i] >= 0:
                self._set_platform(i, None)
        self._steps[:] = 0
        self._previous_rates[:] = 0.0
        self._previous_body_rates[:] = 0.0
        self._previous_rise_rate[:] = 0.0
        self._support[:] = self._rest_support
        self._last_tip_moment[:] = -self._tip_window - 1
        self._tipping[:] = False
        self._last_caster_off[:] = -self._tip_window - 1
        self._last_tip_landing[:] = -self._rebound_window - 1
        self.rebounding[:] = False
        self._theta[:] = poses[:, 2]
        self._torque[:] = 0.0
        self._tau_d[:] = 0.0
        self._qfrc[:] = 0.0
        self._ctrl[:] = 0.0
        contact = np.zeros((self.n, 2 * CONTACT_SENSOR_SIZE))  # zero after mj_resetData, as the sensors
        self._observe(contact)
        if self._has_patches:
            self._update_friction(np.arange(self.n))
        batch.forward()
        self._observe(self._contact)
        self.observations.set_time(0.0)
        return self._values

    def step(self, torque: np.ndarray, ids: np.ndarray) -> None:
        """Apply (N, 2) wheel torques (saturated per cell) for one ``dt`` to the cells ``ids`` (sorted);
        the others keep their state. Updates ``observations``."""
        every = len(ids) == self.n
        cells = slice(None) if every else ids  # while every cell runs: views, not the copies of an index array
        resets, before = self._resets, self._resets_before
        steps, dt = self._steps, self.dt
        qfrc, tau_d = self._qfrc, self._tau_d
        # eq (4): M nu' + ... + tau_d = tau, so tau_d acts as the generalized force -tau_d. The cells
        # stepped together have taken the same number of steps (ended cells are not stepped): one t.
        step = int(steps[ids[0]])
        t = step * dt
        if self._prepare_kernel is not None:
            shared = self._shared_values
            for g, (disturbance, _) in enumerate(self._shared_disturbance):
                shared[g] = disturbance(t)
            self._prepare_kernel(torque, self._limits, ids, self._ctrl, self._torque, resets, before,
                                 self._shared_group, shared, tau_d, qfrc)
        else:
            tau = np.minimum(np.maximum(torque[cells], self._negative_limits[cells]), self._limits[cells])
            self._ctrl[cells] = tau
            self._torque[cells] = tau
            before[:] = resets
            for disturbance, group in self._shared_disturbance:
                value = disturbance(t)
                d_r, d_l = float(value[0]), float(value[1])
                tau_d[group] = (d_r, d_l)
                qfrc[group, _RIGHT_DOF:_LEFT_DOF + 1] = (-d_r, -d_l)
        if self._own_disturbance:
            active = set(ids.tolist())
            disturbances = self._disturbances
            for i in self._own_disturbance:
                if i in active:
                    value = disturbances[i](t)
                    d_r, d_l = float(value[0]), float(value[1])
                    qfrc[i, _RIGHT_DOF] = -d_r
                    qfrc[i, _LEFT_DOF] = -d_l
                    tau_d[i, 0], tau_d[i, 1] = d_r, d_l
        arriving = self._arrivals.get(step)
        if arriving:
            active = set(ids.tolist())
            for i in arriving:
                if i in active:
                    self._set_platform(i, self._payloads[i])
        if self._has_patches:
            self._update_friction(ids)
        self.batch.step(None if every else ids)
        steps[cells] += 1
        self._observe(self._contact, before)
        self.observations.set_time((step + 1) * dt, None if every else ids.tolist())

    # ------------------------------------------------------------------ per-cell parts of the model

    def _set_platform(self, i: int, payload: Payload | None) -> None:
        """The base body of cell ``i`` with ``payload`` (None: without), as ``MujocoPlant.add_payload``."""
        plant = self.cells[i]
        base = plant._base
        mass, centre, inertia = plant._platform if payload is None else platform_with_payload(plant.params, payload)
        self._body_mass[i, base] = mass
        self._body_ipos[i, base] = centre
        self._body_inertia[i, base] = inertia
        # mj_setConst sets flg_surfacevel from the surface velocities, zero unless capped, and a batch's
        # flag is not expandable: a visual geom (it never collides) holds a nonzero one across the call,
        # so that the flag stays set as MujocoPlant._set_platform sets it.
        if self._flag_geom < 0:
            raise ValueError("model: a payload on the batch needs a visual geom (contype and conaffinity 0)")
        marker = self._surface[i, self._flag_geom]
        marker[0] = 1e-300
        self.batch.set_const([i])
        marker[0] = 0.0

    def _update_friction(self, ids: np.ndarray) -> None:
        """The friction rule at each wheel's ground point (``MujocoPlant._update_friction``), per cell."""
        ground, terrains = self._ground, self._terrains
        for i in ids.tolist():
            xr, yr, xl, yl = ground[i].tolist()
            terrain = terrains[i]
            self._set_friction(i, 0, terrain.pair_friction(0, xr, yr))
            self._set_friction(i, 1, terrain.pair_friction(1, xl, yl))

    def _set_friction(self, i: int, wheel: int, value: float) -> None:
        """``MujocoPlant._set_friction`` of cell ``i``: its pair's sliding friction (both tangent
        directions) or, without a pair, its geom's."""
        if value != self._friction[i, wheel]:
            pair = self._wheel_pairs[wheel]
            if pair >= 0:
                self._pair_table[i, pair, 0:2] = value
            else:
                self._geom_table[i, self._wheel_geoms[wheel], 0] = value
            self._friction[i, wheel] = value

    # ------------------------------------------------------------------ observation

    def _observe(self, contact: np.ndarray, resets_before: np.ndarray | None = None) -> None:
        """``MujocoPlant._observe`` elementwise over the cells (each line its scalar twin), compiled
        (``mujoco_batch_kernel.observe_cells``) or in numpy. A cell whose count of MuJoCo's state resets
        differs from ``resets_before`` (after a step) gets NaN poses: that step has no physical outcome."""
        resets = self._resets
        before = resets if resets_before is None else resets_before
        if self._observe_kernel is not None:
            self._observe_kernel(self._qpos, self._qvel, contact, self._constants, self._windows, self._into_floor_array,
                                 self._steps, self._float_state, self._support, self._counters, self._flags, self._moments,
                                 self._ground, self._surface, self._wheel_geom_array, self._torque, self._tau_d,
                                 resets, before, self._values)
            return
        with np.errstate(all="ignore"):  # a diverged cell's NaN state; the runner stops it
            self._observe_cells(contact)
        if np.count_nonzero(resets != before):
            self._values[resets != before, 0:3] = math.nan

    def _observe_cells(self, contact: np.ndarray) -> None:
        # Numpy's cost per call, not per cell, sets the pace here (about 0.5 us at N = 64, measured): one
        # contiguous copy of the state read (a call on a strided column costs twice one on a row), views
        # by index (unpacking an array iterates it), operands of equal shape (a broadcast or a Python
        # float operand costs up to twice), np.count_nonzero for "any" (ndarray.any: 4x).
        state = self._state
        state[0:9] = self._qpos.T
        state[9:17] = self._qvel.T
        state[17:] = contact.T
        px, py, pz, qw, qx, qy, qz = state[0], state[1], state[2], state[3], state[4], state[5], state[6]
        vx, vy, vz, bx, by, bz = state[9], state[10], state[11], state[12], state[13], state[14]
        phi, rates, rate_r, rate_l = state[7:9], state[15:17], state[15], state[16]
        sensed = state[17:]
        if self._inclined:
            (px, py, pz), (vx, vy, vz), (qw, qx, qy, qz) = into_floor_frame(
                self._into_floor, (px, py, pz), (vx, vy, vz), (qw, qx, qy, qz))
        b, radius, spin_inertia = self._half_track, self._radius, self._spin_inertia
        rows = self._rows  # the observation as rows (some written by the ufuncs), copied into the cells' values at once

        theta, r00, r10, r20, r21, r22, r01, r11 = rotation_and_heading(qw, qx, qy, qz, self._theta, np.arctan2, np.rint)
        self._theta = theta
        planar = r00 * r00 + r10 * r10
        norm = np.sqrt(planar)
        yaw_rate = np.divide(r21 * by + r22 * bz, planar, out=rows[5])
        hx, hy = r00 / norm, r10 / norm

        forward = vx * hx + vy * hy
        spin_forward = -(bz * planar + bx * r20 * r22) / norm
        turning = b * spin_forward
        slip = rows[12:14]
        np.subtract(forward - turning, radius * rate_r, out=rows[12])
        np.subtract(forward + turning, radius * rate_l, out=rows[13])
        lateral = np.subtract(vy * hx, vx * hy, out=rows[14])
        if self._has_patches:
            self._ground = np.stack((px - b * r01, py - b * r11, px + b * r01, py + b * r11), axis=1)
        over = slip * slip + lateral * lateral > _CAP_SQUARED
        if np.count_nonzero(over) or np.count_nonzero(self._capped):
            cap_friction_references(self, slip, lateral, hx, hy, phi, r00, r01, r10, r11, qw, qx, qy, qz,
                                    self._capped | over)

        np.arctan2(r21, r22, out=rows[21])  # roll
        np.arcsin(np.maximum(self._minus_ones, np.minimum(self._ones, -r20)), out=rows[22])  # pitch
        # The wheels' summed friction in the floor frame, (3, N), as t1_sum t1 + t2_sum t2
        tangent_forces = sensed[2:4] + sensed[6:8]
        force = tangent_forces[0] * self._tangent_rows[:, 0] + tangent_forces[1] * self._tangent_rows[:, 1]
        previous, dt, spin_inertia = self._previous_rates, self._dt, self._spin_inertia
        spin = spin_inertia * (previous[0] + previous[1])
        spin_acceleration = spin_inertia * ((rate_r - previous[0] + rate_l - previous[1]) / dt)
        previous[:] = rates
        previous = self._previous_body_rates
        alpha = ((bx - previous[0]) / dt, (by - previous[1]) / dt, (bz - previous[2]) / dt)
        line = self._support
        moment, line_r, line_l, rotation_r, rotation_l, turn_r, turn_l = support_moments(
            line, force[0], force[1], force[2], spin, spin_acceleration, previous, alpha, self._chassis_inertia,
            radius, self._rise_inertia)
        previous[0], previous[1], previous[2] = bx, by, bz
        self.roll_moment = moment
        rotation = np.empty((2, self.n))
        rotation[0], rotation[1] = rotation_r, rotation_l
        self.rotation_moments = rotation.T
        rise_rate = centre_rise_rate(vz, bx, by, bz, r20, r21, r22, self._centre)
        weight = self._weight + self._mass * ((rise_rate - self._previous_rise_rate) / dt)
        self._previous_rise_rate = rise_rate
        lifting = np.empty((2, self.n))
        np.maximum(line_r, -moment, out=lifting[0])
        np.maximum(line_l, moment, out=lifting[1])
        self.lifting_moments = lifting.T
        caster_off = pz + self._caster_ahead * r20 + self._caster_below * r22 > self._caster_radius
        self._last_caster_off = np.where(caster_off, self._steps, self._last_caster_off)
        positive = sensed > 0.0
        found = positive[0::CONTACT_SENSOR_SIZE]
        airborne = ~(found & positive[1::CONTACT_SENSOR_SIZE])
        tipping = self._tipping_moment
        loaded = np.empty((2, self.n))
        loaded[0], loaded[1] = line[5] * weight + turn_r, line[12] * weight + turn_l
        threshold = np.where(~(airborne[::-1] | caster_off), loaded, tipping)
        line[:] = support_lines(qw, qx, qy, qz, r00, r10, r20, r01, r11, r21, r22, pz, self._support_shape,
                                np.sqrt)  # the next step's start state
        self.tipping_thresholds = threshold.T
        lift = classify_lifts(self, airborne, lifting + np.maximum(rotation, 0.0), threshold)

        rows[0], rows[1], rows[2] = px, py, theta
        rows[3], rows[4] = vx, vy
        rows[6:8] = phi
        rows[8:10] = rates
        rows[10:12] = self._torque.T
        rows[15:17] = sensed[1::CONTACT_SENSOR_SIZE]
        rows[17:19] = found
        rows[19:21] = self._tau_d.T
        rows[23:25] = lift
        self._values[:] = rows.T


# ---------------------------------------------------------------------- contact treatment per step
# The vectorised twins of MujocoPlant._cap_friction_reference and _classify_lift, over
# (2, N) arrays of both wheels of every cell (each line the scalar code's, in the same order of
# operations). Each computes every wheel and writes only where the scalar code would run (``where``).

def cap_friction_references(plant: MujocoBatchPlant, slip, lateral, hx, hy, phi, r00, r01, r10, r11,
                            qw, qx, qy, qz, where: np.ndarray) -> None:
    """``MujocoPlant._cap_friction_reference`` of the wheels ``where`` (some): each wheel geom's surface velocity
    that caps its contact's slip at ``SLIP_REFERENCE_CAP`` (zero below it). ``slip``, ``phi`` (2, N),
    the rest (N,)."""
    speed = np.sqrt(slip * slip + lateral * lateral)
    capped = speed > SLIP_REFERENCE_CAP
    scale = SLIP_REFERENCE_CAP / speed - 1.0
    ux = scale * (slip * hx - lateral * hy)
    uy = scale * (slip * hy + lateral * hx)
    bx = r00 * ux + r10 * uy
    by = r01 * ux + r11 * uy
    bz = 2.0 * (qx * qz + qw * qy) * ux + 2.0 * (qy * qz - qw * qx) * uy
    c, s = np.cos(phi), np.sin(phi)
    surface = np.empty((3, 2, plant.n))
    surface[0] = c * bx - s * bz
    surface[1] = by
    surface[2] = s * bx + c * bz
    geoms = plant._wheel_geom_list
    current = plant._surface[:, geoms, 0:3].transpose(2, 1, 0)
    plant._surface[:, geoms, 0:3] = np.where(where, np.where(capped, surface, 0.0), current).transpose(2, 1, 0)
    plant._capped = np.where(where, capped, plant._capped)


def classify_lifts(plant: MujocoBatchPlant, airborne: np.ndarray, lifting: np.ndarray,
                   threshold: np.ndarray) -> np.ndarray:
    """``MujocoPlant._classify_lift`` for both wheels of every cell: (2, N) ON_FLOOR, TIPPING or HOPPING
    (and ``rebounding``), a lift a tip where ``lifting`` reaches ``threshold`` (2, N)."""
    steps = plant._steps
    plant._last_tip_moment = np.where(lifting >= threshold, steps, plant._last_tip_moment)
    plant._last_tip_landing = np.where(~airborne & plant._tipping, steps, plant._last_tip_landing)
    window = plant._tip_window
    caster_off = plant._last_caster_off
    tipped = (steps - plant._last_tip_moment <= window) | ((caster_off != steps) & (steps - caster_off <= window))
    rebound = ~plant._tipping & (steps - plant._last_tip_landing <= plant._rebound_window)
    plant.rebounding = airborne & ~tipped & (plant.rebounding | rebound)
    plant._tipping = airborne & (plant._tipping | tipped | rebound)
    return np.where(airborne, np.where(plant._tipping, TIPPING, HOPPING), ON_FLOOR)
