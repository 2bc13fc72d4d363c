"""The per-step arithmetic of ``MujocoBatchPlant`` as two compiled kernels over cells (issue 20).

``MujocoBatchPlant._observe_cells`` writes ``MujocoPlant._observe`` elementwise over cells in numpy,
about a hundred numpy calls a step whose cost per call, not per cell, set the plant's pace (~0.4x a
bare ``mj_step`` per robot-step at N = 64). ``observe_cells`` below is the same arithmetic cell by
cell in one compiled call (``controllers.compiled``: no fastmath, libm's functions), each line in the
numpy code's order of operations, so that every cell's observation, moments, classification state and
capped surface velocities are those of the numpy path bit for bit (``tests/test_mujoco_batch_kernel.py``
holds the two equal). ``prepare_step`` does the step's writes before the batch steps (the saturated
torques, the shared disturbances' tau_d, the reset counts). The heading, the floor-frame rotation, C's rise
rate and the support lines and their moments are ``MujocoPlant``'s own functions (``compiled.shared``); ``np.minimum`` and ``np.maximum`` are written out as numpy gives them (NaN
propagating, the second operand on a tie of signed zeros).

The state arrays are packed so that the call takes few arguments (a kernel's call costs about 0.1 us
per argument): ``MujocoBatchPlant`` holds its named attributes as views into them.
"""

from __future__ import annotations

import math

import numpy as np

from controllers import compiled
from wmr_mj.plants.base import HOPPING, ON_FLOOR, TIPPING
from wmr_mj.plants.mujoco import (CONTACT_SENSOR_SIZE, SLIP_REFERENCE_CAP, centre_rise_rate, into_floor_frame,
                                  rotation_and_heading, support_lines, support_moments)

_CAP_SQUARED = SLIP_REFERENCE_CAP * SLIP_REFERENCE_CAP
WHEEL_DOFS = (6, 7)  # the right and left wheels' joints in qvel

# Columns of the per-cell constants, (N, CONSTANTS)
HALF_TRACK, RADIUS, SPIN_INERTIA, DT = 0, 1, 2, 3
TANGENTS = 4  # 4-9: the two floor tangents t1, t2 (3 components each)
CASTER_AHEAD, CASTER_BELOW, CASTER_RADIUS = 10, 11, 12
INERTIA = 13  # 13-18: the chassis inertia's ixx, ixy, ixz, iyy, iyz, izz
RISE_INERTIA, TIPPING_MOMENT, WEIGHT, MASS = 19, 20, 21, 22
CENTRE = 23  # 23-25: the robot's centre of mass C in the base frame
SHAPE = 26  # 26-32: MujocoPlant's support_lines shape
CONSTANTS = 33
# Columns of the per-cell windows, (N, 2) integers
TIP_WINDOW, REBOUND_WINDOW = 0, 1
# Rows of the float state (7, N): heading, last wheel rates, last body rates, C's last rise rate
THETA, PREVIOUS_RATES, PREVIOUS_BODY_RATES, PREVIOUS_RISE_RATE = 0, 1, 3, 6
# Rows of the step counters (5, N): the last caster-off step, the last tip moment's and tip landing's per wheel
LAST_CASTER_OFF, LAST_TIP_MOMENT, LAST_TIP_LANDING = 0, 1, 3
# Rows of the flags (6, N) per wheel: capped, tipping, rebounding
CAPPED, TIPPING_FLAGS, REBOUNDING = 0, 2, 4
# Rows of the moments (7, N): roll, rotation per wheel, lifting per wheel, tipping threshold per wheel
ROLL, ROTATION, LIFTING, THRESHOLDS = 0, 1, 3, 5


@compiled.shared
def _minimum(a: float, b: float) -> float:
    # np.minimum's: NaN from either side, and b where the two are equal (np.minimum(-0.0, 0.0) is 0.0)
    return a if (a < b or a != a) else b


@compiled.shared
def _maximum(a: float, b: float) -> float:
    return a if (a > b or a != a) else b


def _observe_cells(qpos, qvel, contact, constants, windows, into_floor, steps, state, support, counters, flags, moments,
                   ground, surface, wheel_geoms, torque, tau_d, resets, resets_before, values):
    """``MujocoBatchPlant._observe_cells`` (and the NaN pose of a cell whose ``resets`` count differs from
    ``resets_before``) for every cell: writes ``values`` (N, SIZE), the packed ``state``, ``counters``,
    ``flags`` and ``moments`` (rows named above), ``ground`` (N, 4) and the capped wheels' ``surface``
    velocities."""
    inclined = into_floor.shape[0] == 4
    for i in range(qpos.shape[0]):
        px, py, pz = qpos[i, 0], qpos[i, 1], qpos[i, 2]
        qw, qx, qy, qz = qpos[i, 3], qpos[i, 4], qpos[i, 5], qpos[i, 6]
        phi_r, phi_l = qpos[i, 7], qpos[i, 8]
        vx, vy, vz = qvel[i, 0], qvel[i, 1], qvel[i, 2]
        bx, by, bz = qvel[i, 3], qvel[i, 4], qvel[i, 5]
        rate_r, rate_l = qvel[i, 6], qvel[i, 7]
        if inclined:
            (px, py, pz), (vx, vy, vz), (qw, qx, qy, qz) = into_floor_frame(
                (into_floor[0], into_floor[1], into_floor[2], into_floor[3]), (px, py, pz), (vx, vy, vz),
                (qw, qx, qy, qz))
        b, radius, spin_inertia = constants[i, HALF_TRACK], constants[i, RADIUS], constants[i, SPIN_INERTIA]

        theta, r00, r10, r20, r21, r22, r01, r11 = rotation_and_heading(qw, qx, qy, qz, state[THETA, i],
                                                                        math.atan2, np.rint)
        state[THETA, i] = theta
        planar = r00 * r00 + r10 * r10
        norm = math.sqrt(planar)
        yaw_rate = (r21 * by + r22 * bz) / planar
        hx, hy = r00 / norm, r10 / norm

        forward = vx * hx + vy * hy
        spin_forward = -(bz * planar + bx * r20 * r22) / norm
        turning = b * spin_forward
        slip_r = (forward - turning) - radius * rate_r
        slip_l = (forward + turning) - radius * rate_l
        lateral = vy * hx - vx * hy
        ground[i, 0], ground[i, 1] = px - b * r01, py - b * r11
        ground[i, 2], ground[i, 3] = px + b * r01, py + b * r11
        for wheel in range(2):
            slip, phi = (slip_r, phi_r) if wheel == 0 else (slip_l, phi_l)
            if slip * slip + lateral * lateral > _CAP_SQUARED or flags[CAPPED + wheel, i]:
                _cap_friction_reference(surface, i, wheel_geoms[wheel], flags, wheel, slip, lateral, hx, hy, phi,
                                        r00, r01, r10, r11, qw, qx, qy, qz)

        roll = math.atan2(r21, r22)
        pitch = math.asin(_maximum(-1.0, _minimum(1.0, -r20)))
        force_1 = contact[i, 2] + contact[i, 6]  # both wheels' forces along t1 and along t2
        force_2 = contact[i, 3] + contact[i, 7]
        force_x = force_1 * constants[i, TANGENTS] + force_2 * constants[i, TANGENTS + 3]
        force_y = force_1 * constants[i, TANGENTS + 1] + force_2 * constants[i, TANGENTS + 4]
        force_z = force_1 * constants[i, TANGENTS + 2] + force_2 * constants[i, TANGENTS + 5]
        dt = constants[i, DT]
        previous_r, previous_l = state[PREVIOUS_RATES, i], state[PREVIOUS_RATES + 1, i]
        spin = spin_inertia * (previous_r + previous_l)
        spin_acceleration = spin_inertia * ((rate_r - previous_r + rate_l - previous_l) / dt)
        state[PREVIOUS_RATES, i], state[PREVIOUS_RATES + 1, i] = rate_r, rate_l
        start = (state[PREVIOUS_BODY_RATES, i], state[PREVIOUS_BODY_RATES + 1, i], state[PREVIOUS_BODY_RATES + 2, i])
        alpha = ((bx - start[0]) / dt, (by - start[1]) / dt, (bz - start[2]) / dt)
        state[PREVIOUS_BODY_RATES, i], state[PREVIOUS_BODY_RATES + 1, i], state[PREVIOUS_BODY_RATES + 2, i] = bx, by, bz
        inertia = (constants[i, INERTIA], constants[i, INERTIA + 1], constants[i, INERTIA + 2],
                   constants[i, INERTIA + 3], constants[i, INERTIA + 4], constants[i, INERTIA + 5])
        line = support[:, i]
        moment, line_r, line_l, rotation_r, rotation_l, turn_r, turn_l = support_moments(
            line, force_x, force_y, force_z, spin, spin_acceleration, start, alpha, inertia, radius,
            constants[i, RISE_INERTIA])
        rotation = (rotation_r, rotation_l)
        rise_rate = centre_rise_rate(vz, bx, by, bz, r20, r21, r22,
                                     (constants[i, CENTRE], constants[i, CENTRE + 1], constants[i, CENTRE + 2]))
        weight = constants[i, WEIGHT] + constants[i, MASS] * ((rise_rate - state[PREVIOUS_RISE_RATE, i]) / dt)
        state[PREVIOUS_RISE_RATE, i] = rise_rate
        lifting = (_maximum(line_r, -moment), _maximum(line_l, moment))
        loaded = (line[5] * weight + turn_r, line[12] * weight + turn_l)
        moments[ROLL, i] = moment
        moments[ROTATION, i], moments[ROTATION + 1, i] = rotation
        moments[LIFTING, i], moments[LIFTING + 1, i] = lifting
        step = steps[i]
        caster_off = pz + constants[i, CASTER_AHEAD] * r20 + constants[i, CASTER_BELOW] * r22 > constants[i, CASTER_RADIUS]
        if caster_off:
            counters[LAST_CASTER_OFF, i] = step
        airborne = (not (contact[i, 0] > 0.0 and contact[i, 1] > 0.0),
                    not (contact[i, CONTACT_SENSOR_SIZE] > 0.0 and contact[i, CONTACT_SENSOR_SIZE + 1] > 0.0))

        row = values[i]
        for wheel in range(2):
            sensors = wheel * CONTACT_SENSOR_SIZE
            # the tipping moment, or with the other wheel and the caster loaded C's heave added (MujocoPlant._observe)
            tipping = constants[i, TIPPING_MOMENT]
            threshold = loaded[wheel] if not (airborne[1 - wheel] or caster_off) else tipping
            moments[THRESHOLDS + wheel, i] = threshold
            lift = _classify_lift(windows, step, counters, flags, i, wheel, airborne[wheel],
                                  lifting[wheel] + _maximum(rotation[wheel], 0.0), threshold)
            found = contact[i, sensors] > 0.0
            row[6 + wheel] = phi_r if wheel == 0 else phi_l
            row[8 + wheel] = rate_r if wheel == 0 else rate_l
            row[10 + wheel] = torque[i, wheel]
            row[12 + wheel] = slip_r if wheel == 0 else slip_l
            row[15 + wheel] = contact[i, sensors + 1]
            row[17 + wheel] = 1.0 if found else 0.0
            row[19 + wheel] = tau_d[i, wheel]
            row[23 + wheel] = lift
        lines = support_lines(qw, qx, qy, qz, r00, r10, r20, r01, r11, r21, r22, pz,
                              (constants[i, SHAPE], constants[i, SHAPE + 1], constants[i, SHAPE + 2],
                               constants[i, SHAPE + 3], constants[i, SHAPE + 4], constants[i, SHAPE + 5],
                               constants[i, SHAPE + 6]), math.sqrt)  # the next step's start state
        for k in range(len(lines)):
            support[k, i] = lines[k]
        row[0], row[1], row[2] = px, py, theta
        row[3], row[4], row[5] = vx, vy, yaw_rate
        row[14] = lateral
        row[21], row[22] = roll, pitch
        if resets[i] != resets_before[i]:  # MuJoCo reset the state: this step has no physical outcome
            row[0], row[1], row[2] = math.nan, math.nan, math.nan


@compiled.shared
def _cap_friction_reference(surface, i, geom, flags, wheel, slip, lateral, hx, hy, phi, r00, r01, r10, r11,
                            qw, qx, qy, qz):
    # mujoco_batch.cap_friction_references for one wheel of one cell
    speed = math.sqrt(slip * slip + lateral * lateral)
    capped = speed > SLIP_REFERENCE_CAP
    flags[CAPPED + wheel, i] = capped
    if not capped:
        surface[i, geom, 0], surface[i, geom, 1], surface[i, geom, 2] = 0.0, 0.0, 0.0
        return
    scale = SLIP_REFERENCE_CAP / speed - 1.0
    ux = scale * (slip * hx - lateral * hy)
    uy = scale * (slip * hy + lateral * hx)
    bx = r00 * ux + r10 * uy
    by = r01 * ux + r11 * uy
    bz = 2.0 * (qx * qz + qw * qy) * ux + 2.0 * (qy * qz - qw * qx) * uy
    c, s = math.cos(phi), math.sin(phi)
    surface[i, geom, 0], surface[i, geom, 1], surface[i, geom, 2] = c * bx - s * bz, by, s * bx + c * bz


@compiled.shared
def _classify_lift(windows, step, counters, flags, i, wheel, airborne, lifting, threshold):
    # mujoco_batch.classify_lifts for one wheel of one cell
    if lifting >= threshold:
        counters[LAST_TIP_MOMENT + wheel, i] = step
    tipping = flags[TIPPING_FLAGS + wheel, i]
    if not airborne and tipping:
        counters[LAST_TIP_LANDING + wheel, i] = step
    window = windows[i, TIP_WINDOW]
    caster_off = counters[LAST_CASTER_OFF, i]
    tipped = (step - counters[LAST_TIP_MOMENT + wheel, i] <= window) or (caster_off != step
                                                                          and step - caster_off <= window)
    rebound = not tipping and step - counters[LAST_TIP_LANDING + wheel, i] <= windows[i, REBOUND_WINDOW]
    flags[REBOUNDING + wheel, i] = airborne and not tipped and (flags[REBOUNDING + wheel, i] or rebound)
    tipping = airborne and (tipping or tipped or rebound)
    flags[TIPPING_FLAGS + wheel, i] = tipping
    if not airborne:
        return ON_FLOOR
    return TIPPING if tipping else HOPPING


def _prepare_step(torque, limits, ids, ctrl, applied, resets, resets_before, shared_group, shared_values, tau_d,
                  qfrc):
    """``MujocoBatchPlant.step`` before the batch's step: the torques of the cells ``ids`` saturated at
    ``limits`` into ``ctrl`` and ``applied``, ``resets`` copied to ``resets_before``, and each shared
    disturbance's d(t) (``shared_values``, row ``shared_group[i]`` of cell i, -1: none) as ``tau_d`` and
    the generalized force -tau_d of eq (4), for every cell of a group, stepped or not, as the numpy code's
    group-wide writes."""
    for i in ids:
        for wheel in range(2):
            value = _minimum(_maximum(torque[i, wheel], -limits[i, wheel]), limits[i, wheel])
            ctrl[i, wheel] = value
            applied[i, wheel] = value
    resets_before[:] = resets
    for i in range(shared_group.shape[0]):
        group = shared_group[i]
        if group >= 0:
            for wheel in range(2):
                tau_d[i, wheel] = shared_values[group, wheel]
                qfrc[i, WHEEL_DOFS[wheel]] = -shared_values[group, wheel]


observe_cells = compiled.kernel(_observe_cells)
prepare_step = compiled.kernel(_prepare_step)
