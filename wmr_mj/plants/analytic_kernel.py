"""The compiled step of eqs (1)-(4) without slip over cells: ``AnalyticBatchPlant``'s arithmetic in one call (issue 20).

``AnalyticBatchPlant`` (``wmr_mj.plants.analytic_batch``) and a single ``AnalyticPlant`` without slip source
call ``STEP_KERNEL`` (``controllers.compiled``: numba without fastmath, ``math``'s libm functions) when kernels
are on: per cell the saturation, the four stages of RK4 with the precomputed inverse of M, the combination
and the kinematics of the new state, each operation in the order of the batch plant's numpy path
(``tests/test_batch_plant_kernels.py`` holds them equal bit for bit). Like that path it leaves out the slip
terms of eq (4), zero without a slip source: a result may differ from ``AnalyticPlant``'s scalar path in the
sign of a zero, never otherwise. The per-cell constants are the rows ``CONSTANTS`` of an (11, N) array.
"""

from __future__ import annotations

import math

from controllers import compiled

CONSTANTS = ("half_r", "r_over_2b", "c_b", "inv11", "inv12", "inv21", "inv22", "gx", "gy", "slope_axial", "slope_yaw")


def constant_column(k) -> tuple[float, ...]:
    """The ``CONSTANTS`` of one cell from its ``wmr_mj.plants.analytic.EquationConstants`` ``k``."""
    inv11, inv12, inv21, inv22 = k.inverse
    gx, gy = k.downhill
    return (k.half_r, k.r_over_2b, k.c_b, inv11, inv12, inv21, inv22, gx, gy, k.slope_axial, k.slope_yaw)


def _cell_rates(k, i, inclined, theta, rate_right, rate_left, net_right, net_left):
    """``AnalyticBatchPlant._rates`` of cell ``i`` (constants ``k``, (11, N)): (x', y', theta', nu_R', nu_L'),
    each operation in the numpy path's order."""
    c, s = math.cos(theta), math.sin(theta)
    beta = k[0, i] * (rate_right + rate_left)
    omega = k[1, i] * (rate_right - rate_left)
    if inclined:
        axial = k[9, i] * (k[7, i] * c + k[8, i] * s)
        yaw = k[10, i] * (k[8, i] * c - k[7, i] * s)
        net_right = net_right + axial + yaw
        net_left = net_left + axial - yaw
    coriolis_rate = k[2, i] * omega
    rhs_right = net_right - coriolis_rate * rate_left
    rhs_left = net_left + coriolis_rate * rate_right
    return (beta * c, beta * s, omega, k[3, i] * rhs_right + k[4, i] * rhs_left,
            k[5, i] * rhs_right + k[6, i] * rhs_left)


_cell_rates_compiled = compiled.kernel(_cell_rates)


def _step_cells(state, torque, limit, k, ids, inclined, h, values, steps):
    """``AnalyticBatchPlant.step``'s arithmetic for the cells ``ids`` in one compiled call: saturation, the RK4
    step of ``_integrate`` from ``state`` (rows of ``LAYOUT``, the disturbance rows written), the kinematics
    of the new state; writes ``state``'s columns, ``values``' rows and ``steps``."""
    rates = _cell_rates_compiled
    half_h, sixth_h = 0.5 * h, h / 6.0
    for i in ids:
        tau_right = min(max(torque[i, 0], -limit[i]), limit[i])
        tau_left = min(max(torque[i, 1], -limit[i]), limit[i])
        net_right, net_left = tau_right - state[19, i], tau_left - state[20, i]
        x, y, theta = state[0, i], state[1, i], state[2, i]
        nu_r, nu_l = state[8, i], state[9, i]
        x1, y1, w1, a1r, a1l = rates(k, i, inclined, theta, nu_r, nu_l, net_right, net_left)
        n2r, n2l = nu_r + a1r * half_h, nu_l + a1l * half_h
        x2, y2, w2, a2r, a2l = rates(k, i, inclined, theta + w1 * half_h, n2r, n2l, net_right, net_left)
        n3r, n3l = nu_r + a2r * half_h, nu_l + a2l * half_h
        x3, y3, w3, a3r, a3l = rates(k, i, inclined, theta + w2 * half_h, n3r, n3l, net_right, net_left)
        n4r, n4l = nu_r + a3r * h, nu_l + a3l * h
        x4, y4, w4, a4r, a4l = rates(k, i, inclined, theta + w3 * h, n4r, n4l, net_right, net_left)
        x = x + (x1 + (x2 + x3) * 2.0 + x4) * sixth_h
        y = y + (y1 + (y2 + y3) * 2.0 + y4) * sixth_h
        theta = theta + (w1 + (w2 + w3) * 2.0 + w4) * sixth_h
        phi_r = state[6, i] + (nu_r + (n2r + n3r) * 2.0 + n4r) * sixth_h
        phi_l = state[7, i] + (nu_l + (n2l + n3l) * 2.0 + n4l) * sixth_h
        nu_r = nu_r + (a1r + (a2r + a3r) * 2.0 + a4r) * sixth_h
        nu_l = nu_l + (a1l + (a2l + a3l) * 2.0 + a4l) * sixth_h
        c, s = math.cos(theta), math.sin(theta)
        beta = k[0, i] * (nu_r + nu_l)
        row = (x, y, theta, beta * c, beta * s, k[1, i] * (nu_r - nu_l), phi_r, phi_l, nu_r, nu_l,
               tau_right, tau_left)
        for j in range(12):
            state[j, i] = row[j]
            values[i, j] = row[j]
        values[i, 19], values[i, 20] = state[19, i], state[20, i]
        steps[i] += 1


STEP_KERNEL = compiled.kernel(_step_cells)
