"""Compiled kernels of ``controllers.wmr.batch`` (``controllers.compiled``): one call per step for
what the numpy path does in tens of calls, cell by cell, the same bits.

Each kernel loops over the cells and writes, for cell i, the numpy path's expressions on cell i's
floats in the same order of operations (the numpy path's, which are the per-robot controllers'
up to exact rewritings such as x (-1) = -x). numba compiles them without fastmath, so nothing is
reassociated or fused, and ``math``'s sin, cos, atan2 and sqrt are the libm numpy calls here. The
observer's G_u u is a BLAS product in the per-robot code; BLAS's order (fused multiply-adds on this
machine) is not reproducible in a kernel, so the caller keeps that ``np.matmul`` between
``observer_inputs`` and ``observer_update``. Nothing reduces over cells.

Row layouts (the ``constants`` and ``state`` arrays are packed by the callers so that a call takes
few arguments: numba's dispatch costs ~0.2 us per argument):

* tracking ``constants`` (``TRACKING_CONSTANTS`` rows): r, b, L, lambda, the det threshold, the
  damping, -c_B, 0.5 r, 0.5 r / b, then M, M^-1 and M^-1 J (4 rows each, row-major entries);
* ``values``: ``controllers.wmr.batch``'s rows (zeta, e, e', xi1, kappa, kappa^-1, Z, T, Z^-1, E,
  c, s, nu, w, g);
* tracking ``inverse``: (5, N): det kappa, then the last inverse a singular cell keeps;
* observer ``state`` (``OBSERVER_ROWS``): its gains l P[i, r_i], eta, the carried G_d d_hat + F / 2,
  the estimate without the known terms;
* Kanayama ``constants`` (``KANAYAMA_CONSTANTS`` rows): r, b, c_B r / (2 b), k_x, k_y, k_theta,
  k_p, k_i, the torque limit, M (4 rows); its ``history``: the last command (2), the last wheel
  rates (2), the last reference heading.
"""

from __future__ import annotations

import math

from controllers import compiled
from controllers.wmr.kanayama import inner_loop, outer_loop

# values rows, as controllers.wmr.batch's
_ZETA, _E, _ED, _XI, _K, _KI, _Z, _T, _ZI, _EM = 0, 4, 6, 8, 10, 14, 18, 22, 26, 30
_C, _S, _NU, _W, _G = 34, 35, 36, 38, 39
# tracking constants rows
_R, _B, _L, _LAM, _THRESHOLD, _DAMPING, _NEG_CORIOLIS, _HALF_R, _HALF_R_OVER_B, _M, _M_INV, _M_INV_J = (
    0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 13, 17)
TRACKING_CONSTANTS = 21
# observer state rows
_GAIN, _ETA, _CARRIED, _ESTIMATE = 0, 2, 4, 6
OBSERVER_ROWS = 8
# the flags of ``track``
POSE_MOTION, PLAIN_INVERSE = 1, 2
KANAYAMA_CONSTANTS = 13


def _track(pose, velocity, wheel_rate, ref_position, ref_velocity, constants, values, inverse, near_steps,
           singular, flags):
    """``BatchTrackingLayer.update_unchecked``: ``values``, det kappa and the inverse a singular cell
    keeps in ``inverse``, the near-singular counts and (``PLAIN_INVERSE``) the singular cells."""
    pose_motion = (flags & POSE_MOTION) != 0
    plain = (flags & PLAIN_INVERSE) != 0
    for i in range(pose.shape[0]):
        b, L, lam = constants[_B, i], constants[_L, i], constants[_LAM, i]
        half_r = constants[_HALF_R, i]
        th = pose[i, 2]
        c, s = math.cos(th), math.sin(th)
        dx = (ref_position[i, 0] - pose[i, 0]) - L * c
        dy = (ref_position[i, 1] - pose[i, 1]) - L * s
        vxt, vyt = ref_velocity[i, 0], ref_velocity[i, 1]
        e1 = c * dx + s * dy
        e2 = (-s) * dx + c * dy
        xi1 = c * vxt + s * vyt
        xi2 = (-s) * vxt + c * vyt
        nu_r, nu_l = wheel_rate[i, 0], wheel_rate[i, 1]
        w = constants[_HALF_R_OVER_B, i] * (nu_r - nu_l)
        if pose_motion:
            wm = velocity[i, 2]
            lw = L * wm
            pdx = (vxt - velocity[i, 0]) + lw * s
            pdy = (vyt - velocity[i, 1]) - lw * c
            ed1 = (wm * e2 + c * pdx) + s * pdy
            ed2 = (-(wm * e1) + (-s) * pdx) + c * pdy
        else:
            ed1 = (w * e2 - half_r * (nu_r + nu_l)) + xi1
            ed2 = (-w) * (e1 + L) + xi2
        k11 = (e2 / b + -1.0) * half_r
        k12 = (e2 / b + 1.0) * (-half_r)
        k21 = ((e1 + L) * (-half_r)) / b
        k22 = ((e1 + L) * half_r) / b
        det = k11 * k22 - k12 * k21
        inverse[0, i] = det
        threshold = constants[_THRESHOLD, i]
        i11, i12, i21, i22 = k22 / det, (-k12) / det, (-k21) / det, k11 / det
        if abs(det) < threshold:
            near_steps[i] += 1
            if plain:
                singular[i] = True
                i11, i12, i21, i22 = inverse[1, i], inverse[2, i], inverse[3, i], inverse[4, i]
            else:
                ratio = det / threshold
                delta2 = constants[_DAMPING, i] * (1.0 - ratio * ratio)
                a11 = (k11 * k11 + k12 * k12) + delta2
                a12 = k11 * k21 + k12 * k22
                a22 = (k21 * k21 + k22 * k22) + delta2
                det_a = a11 * a22 - a12 * a12
                b11, b12, b22 = a22 / det_a, (-a12) / det_a, a11 / det_a
                i11, i12 = k11 * b11 + k21 * b12, k11 * b12 + k21 * b22
                i21, i22 = k12 * b11 + k22 * b12, k12 * b12 + k22 * b22
        if plain:
            inverse[1, i], inverse[2, i], inverse[3, i], inverse[4, i] = i11, i12, i21, i22
        values[_ZETA, i], values[_ZETA + 1, i] = e1, e2
        values[_ZETA + 2, i], values[_ZETA + 3, i] = ed1 + lam * e1, ed2 + lam * e2
        values[_E, i], values[_E + 1, i], values[_ED, i], values[_ED + 1, i] = e1, e2, ed1, ed2
        values[_XI, i], values[_XI + 1, i] = xi1, xi2
        values[_K, i], values[_K + 1, i], values[_K + 2, i], values[_K + 3, i] = k11, k12, k21, k22
        values[_KI, i], values[_KI + 1, i], values[_KI + 2, i], values[_KI + 3, i] = i11, i12, i21, i22
        # (Z | T) = kappa (M^-1 | M^-1 J), then (Z^-1 | E) = (M | g T) kappa^-1, term by term
        for block, right in ((_Z, _M_INV), (_T, _M_INV_J)):
            q11, q12, q21, q22 = (constants[right, i], constants[right + 1, i], constants[right + 2, i],
                                  constants[right + 3, i])
            values[block, i], values[block + 1, i] = k11 * q11 + k12 * q21, k11 * q12 + k12 * q22
            values[block + 2, i], values[block + 3, i] = k21 * q11 + k22 * q21, k21 * q12 + k22 * q22
        g = constants[_NEG_CORIOLIS, i] * w
        m11, m12, m21, m22 = constants[_M, i], constants[_M + 1, i], constants[_M + 2, i], constants[_M + 3, i]
        values[_ZI, i], values[_ZI + 1, i] = m11 * i11 + m12 * i21, m11 * i12 + m12 * i22
        values[_ZI + 2, i], values[_ZI + 3, i] = m21 * i11 + m22 * i21, m21 * i12 + m22 * i22
        t11, t12, t21, t22 = values[_T, i], values[_T + 1, i], values[_T + 2, i], values[_T + 3, i]
        values[_EM, i], values[_EM + 1, i] = (t11 * i11 + t12 * i21) * g, (t11 * i12 + t12 * i22) * g
        values[_EM + 2, i], values[_EM + 3, i] = (t21 * i11 + t22 * i21) * g, (t21 * i12 + t22 * i22) * g
        values[_C, i], values[_S, i] = c, s
        values[_NU, i], values[_NU + 1, i] = nu_r, nu_l
        values[_W, i], values[_G, i] = w, g


track = compiled.kernel(_track)


def _disturbance_row(values, i, row, ed_other, xi_other, sign, along, across, ed_own, axt, ayt, rb, lam):
    """Row ``row`` // 2 of d = -Z tau_d - kappa M^-1 B nu + kappa' nu + xi1' + lambda e' - E e' for cell i,
    tau_d = 0 kept for its signed zeros, the numpy path's sums term by term."""
    nu_r, nu_l = values[_NU, i], values[_NU + 1, i]
    d = -(values[_Z + row, i] * 0.0 + values[_Z + row + 1, i] * 0.0)
    d += values[_G, i] * (values[_T + row, i] * nu_r + values[_T + row + 1, i] * nu_l)
    d += ((ed_other * sign) * rb) * (nu_r - nu_l)
    d += ((values[_W, i] * xi_other) * sign + along * axt) + across * ayt
    d += lam * ed_own
    d -= values[_EM + row, i] * values[_ED, i] + values[_EM + row + 1, i] * values[_ED + 1, i]
    return d


_disturbance_row_compiled = compiled.kernel(_disturbance_row)


def _model_disturbance_cell(values, constants, ref_acceleration, i):
    """Cell i's ``BatchTrackingLayer.model_disturbance_of``: (d1, d2)."""
    ed1, ed2, xi1, xi2 = values[_ED, i], values[_ED + 1, i], values[_XI, i], values[_XI + 1, i]
    c, s = values[_C, i], values[_S, i]
    axt, ayt = ref_acceleration[i, 0], ref_acceleration[i, 1]
    rb, lam = constants[_HALF_R_OVER_B, i], constants[_LAM, i]
    # xi1' = w J xi1 + R(theta) p_T'' and kappa' nu = (e2', -e1') r/(2b) (nu_R - nu_L)
    return (_disturbance_row_compiled(values, i, 0, ed2, xi2, 1.0, c, s, ed1, axt, ayt, rb, lam),
            _disturbance_row_compiled(values, i, 2, ed1, xi1, -1.0, -s, c, ed2, axt, ayt, rb, lam))


_model_disturbance_cell_compiled = compiled.kernel(_model_disturbance_cell)


def _model_disturbance(values, constants, ref_acceleration, out):
    """``BatchTrackingLayer.model_disturbance_of`` into ``out`` (2, N)."""
    for i in range(values.shape[1]):
        out[0, i], out[1, i] = _model_disturbance_cell_compiled(values, constants, ref_acceleration, i)


model_disturbance = compiled.kernel(_model_disturbance)


def _observer_inputs(values, applied, compensation, input_pair, held, half, started, compensation_only):
    """G_u = [0; Z] into the (previous | current) block's current ``half``, and the held input of the
    step that ended (the applied torque, or u_d with ``compensation_only``) as the product's right factor."""
    for i in range(values.shape[1]):
        row = 4 * half + 2
        input_pair[i, row, 0], input_pair[i, row, 1] = values[_Z, i], values[_Z + 1, i]
        input_pair[i, row + 1, 0], input_pair[i, row + 1, 1] = values[_Z + 2, i], values[_Z + 3, i]
        if started:
            if compensation_only:
                held[i, 0, 0], held[i, 1, 0] = compensation[i, 0, 0], compensation[i, 1, 0]
            else:
                held[i, 0, 0], held[i, 1, 0] = applied[i, 0], applied[i, 1]


observer_inputs = compiled.kernel(_observer_inputs)


def _observer_update(values, constants, ref_acceleration, products, state, outputs, estimate_column, beta, h,
                     half, started, known_terms, compensation_only):
    """``_IrlDoBatch._observe`` after the G_u u product, and u_d = -Z^-1 d_hat (37): d_hat and u_d
    into ``outputs`` rows 0-1 and 4-5; with ``compensation_only`` the estimate and beta = -Z^-1 as
    the next ``np.matmul``'s factors."""
    before, now = (6, 2) if half == 0 else (2, 6)
    for i in range(values.shape[1]):
        lam = constants[_LAM, i]
        ed1 = values[_ZETA + 2, i] - lam * values[_ZETA, i]
        ed2 = values[_ZETA + 3, i] - lam * values[_ZETA + 1, i]
        drift1 = values[_EM, i] * ed1 + values[_EM + 1, i] * ed2
        drift2 = values[_EM + 2, i] * ed1 + values[_EM + 3, i] * ed2
        known1 = known2 = 0.0
        if known_terms:
            known1, known2 = _model_disturbance_cell_compiled(values, constants, ref_acceleration, i)
            drift1 += known1
            drift2 += known2
        for j, drift, known in ((0, drift1, known1), (1, drift2, known2)):
            half_drift = 0.5 * drift
            gain, zeta2 = state[_GAIN + j, i], values[_ZETA + 2 + j, i]
            if started:
                bracket = (products[i, before + j, 0] + products[i, now + j, 0]) * 0.5
                bracket += state[_CARRIED + j, i]
                bracket += half_drift
                eta = state[_ETA + j, i] - (bracket * gain) * h
                estimate = gain * zeta2 + eta
            else:
                eta = 0.0 - gain * zeta2
                estimate = 0.0
            state[_ETA + j, i] = eta
            state[_ESTIMATE + j, i] = estimate
            state[_CARRIED + j, i] = half_drift + estimate
            estimate_column[i, j, 0] = estimate
            outputs[j, i] = estimate + known if known_terms else estimate
        d1, d2 = outputs[0, i], outputs[1, i]
        zi11, zi12, zi21, zi22 = values[_ZI, i], values[_ZI + 1, i], values[_ZI + 2, i], values[_ZI + 3, i]
        outputs[4, i] = -(zi11 * d1 + zi12 * d2)
        outputs[5, i] = -(zi21 * d1 + zi22 * d2)
        if compensation_only:
            beta[i, 0, 0], beta[i, 0, 1], beta[i, 1, 0], beta[i, 1, 1] = -zi11, -zi12, -zi21, -zi22


observer_update = compiled.kernel(_observer_update)


def _frozen_actor(values, policy, outputs):
    """The frozen actor (30): g = P[2:] zeta / R, u_r = -Z^T g into ``outputs`` rows 2-3."""
    for i in range(values.shape[1]):
        z1, z2, z3, z4 = values[_ZETA, i], values[_ZETA + 1, i], values[_ZETA + 2, i], values[_ZETA + 3, i]
        g1 = ((policy[0, 0, i] * z1 + policy[0, 1, i] * z2) + policy[0, 2, i] * z3) + policy[0, 3, i] * z4
        g2 = ((policy[1, 0, i] * z1 + policy[1, 1, i] * z2) + policy[1, 2, i] * z3) + policy[1, 3, i] * z4
        outputs[2, i] = -(values[_Z, i] * g1 + values[_Z + 2, i] * g2)
        outputs[3, i] = -(values[_Z + 1, i] * g1 + values[_Z + 3, i] * g2)


frozen_actor = compiled.kernel(_frozen_actor)


def _nan_maximum(a, b):
    """``np.maximum`` of two floats: a NaN if either is one."""
    return a if (a >= b or a != a) else b


def _nan_minimum(a, b):
    """``np.minimum`` of two floats: a NaN if either is one."""
    return a if (a <= b or a != a) else b


_nan_maximum_compiled = compiled.kernel(_nan_maximum)
_nan_minimum_compiled = compiled.kernel(_nan_minimum)


def _scaled_to_limit(right, left, limit):
    """``controllers.batch.scaled_to_limit_batch`` of one cell: (right, left, saturated)."""
    peak = _nan_maximum_compiled(abs(right), abs(left))
    if peak > limit:
        scale = limit / peak
        return (_nan_minimum_compiled(_nan_maximum_compiled(right * scale, -limit), limit),
                _nan_minimum_compiled(_nan_maximum_compiled(left * scale, -limit), limit), True)
    return right, left, False


_scaled_to_limit_compiled = compiled.kernel(_scaled_to_limit)


def _irl_do_torque(outputs, limit, saturated, finite):
    """tau = u_r + u_d into ``outputs`` rows 8-9, whether it is finite, then scaled to the limit."""
    for i in range(outputs.shape[1]):
        right, left = outputs[2, i] + outputs[4, i], outputs[3, i] + outputs[5, i]
        finite[i] = math.isfinite(right) and math.isfinite(left)
        outputs[8, i], outputs[9, i], saturated[i] = _scaled_to_limit_compiled(right, left, limit[i])


irl_do_torque = compiled.kernel(_irl_do_torque)


def _kanayama(pose, wheel_rate, applied, ref_position, ref_velocity, ref_acceleration, constants, signals,
              history, saturated, torque, t, previous_time, started):
    """``KanayamaBatch._torques``: the signals' rows, the history and the torques (N, 2)."""
    integrate = started and not t <= previous_time
    h = t - previous_time
    for i in range(pose.shape[0]):
        r, b = constants[0, i], constants[1, i]
        th = pose[i, 2]
        # a reference at rest has no heading: keep the last one (the robot's at the start)
        held = history[4, i] if started else th
        theta_r, ex, ey, eth, v_c, w_c, command_r, command_l = outer_loop(
            pose[i, 0], pose[i, 1], th, ref_position[i, 0], ref_position[i, 1], ref_velocity[i, 0],
            ref_velocity[i, 1], ref_acceleration[i, 0], ref_acceleration[i, 1], held, constants[3, i],
            constants[4, i], constants[5, i], r, b)
        history[4, i] = theta_r
        rate_r, rate_l = wheel_rate[i, 0], wheel_rate[i, 1]
        acc_r = acc_l = 0.0
        if integrate:
            acc_r = (command_r - history[0, i]) / h
            acc_l = (command_l - history[1, i]) / h
            # integrate the rate error over the last period unless the last command was saturated
            if (abs(applied[i, 0] - signals[9, i]) < 1e-9 and abs(applied[i, 1] - signals[10, i]) < 1e-9
                    and not saturated[i]):
                signals[7, i] += h * (history[0, i] - history[2, i])
                signals[8, i] += h * (history[1, i] - history[3, i])
        history[0, i], history[1, i], history[2, i], history[3, i] = command_r, command_l, rate_r, rate_l
        tau_r, tau_l = inner_loop(acc_r, acc_l, command_r, command_l, rate_r, rate_l, signals[7, i], signals[8, i],
                                  constants[6, i], constants[7, i], constants[9, i], constants[10, i],
                                  constants[11, i], constants[12, i], constants[2, i])
        tau_r, tau_l, saturated[i] = _scaled_to_limit_compiled(tau_r, tau_l, constants[8, i])
        signals[0, i], signals[1, i], signals[2, i], signals[3, i], signals[4, i] = ex, ey, eth, v_c, w_c
        signals[5, i], signals[6, i], signals[9, i], signals[10, i] = command_r, command_l, tau_r, tau_l
        torque[i, 0], torque[i, 1] = tau_r, tau_l


kanayama = compiled.kernel(_kanayama)
