"""A classical baseline on the same interface: Kanayama kinematic tracking with an inner wheel-rate loop.

Outer loop (Kanayama et al. 1990, "A stable tracking control method for an autonomous mobile
robot"): with the reference pose (p_T, theta_r = atan2 of p_T'), v_r = |p_T'| and
w_r = (x' y'' - y' x'') / |p_T'|^2, the error in the robot frame e = R(theta)(p_T - p_M),
e_theta = theta_r - theta, and

    v_c = v_r cos(e_theta) + k_x e_x,
    w_c = w_r + v_r (k_y e_y + k_theta sin(e_theta)).

Linearised about the reference, the lateral error obeys e_y'' + v_r k_theta e_y' + v_r^2 k_y e_y = 0,
so k_y sets the natural frequency v_r sqrt(k_y) and k_theta / (2 sqrt(k_y)) the damping ratio.

Inner loop: computed torque on the nominal eq (4) with a PI on the wheel-rate error,

    tau = M (nu_c' + k_p (nu_c - nu) + k_i integral (nu_c - nu)) + B(w) nu,

where nu_c are the wheel rates of (v_c, w_c) (eqs 2-3 without slip) and nu_c' their backward
difference over the control period. The integral rejects tau_d; it is frozen while the torque is
saturated (here, by scaling the vector onto ``torque_limit`` as the composite does, or by the
plant: the applied torque differs from the command), so it does not wind up.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from controllers import compiled
from controllers.interface import ReferenceSample, SensedSignals
from controllers.wmr.irl_do import scale_to_limit
from controllers.wmr.tracking import NominalModel


class KanayamaController:
    """Kanayama tracking of M with a computed-torque PI wheel-rate loop (module docstring).

    Parameters
    ----------
    model : nominal model (r, b, M, c_B).
    k_x : longitudinal gain [1/s].
    k_y : lateral gain [1/m^2].
    k_theta : heading gain [1/m].
    k_p : wheel-rate proportional gain [1/s].
    k_i : wheel-rate integral gain [1/s^2].
    torque_limit : |tau| per wheel [N m], enforced by scaling the torque vector (inf: none).

    The defaults give the lateral loop a natural frequency of 2 v_r rad/s at damping 0.7 (about
    2.2-2.8 rad/s on the paper's curve, v_r = 1.1-1.4 m/s) and a rate-error loop
    s^2 + k_p s + k_i = (s + 10)^2, about four times faster.
    """

    name = "kanayama"
    tracking_offset = 0.0

    def __init__(self, model: NominalModel, k_x: float = 2.0, k_y: float = 4.0, k_theta: float = 2.8,
                 k_p: float = 20.0, k_i: float = 100.0, torque_limit: float = 5.0):
        if not isinstance(model, NominalModel):
            raise ValueError(f"model = {model!r}: expected a NominalModel")
        for name, value in (("k_x", k_x), ("k_y", k_y), ("k_theta", k_theta), ("k_p", k_p)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} = {value!r}: expected a positive finite gain")
        if not (math.isfinite(k_i) and k_i >= 0.0):
            raise ValueError(f"k_i = {k_i!r}: expected a finite gain >= 0")
        if not torque_limit > 0.0:
            raise ValueError(f"torque_limit = {torque_limit!r}: expected a positive torque [N m] (inf for none)")
        self.torque_limit = float(torque_limit)
        self.model = model
        self.k_x, self.k_y, self.k_theta, self.k_p, self.k_i = k_x, k_y, k_theta, k_p, k_i
        (m11, m12), (m21, m22) = model.inertia
        self._m = (m11, m12, m21, m22)
        self._coriolis_rate = model.coriolis_coefficient * 0.5 * model.wheel_radius / model.half_track
        self.signal_sizes: dict[str, int] = OrderedDict(
            (("e_p", 2), ("heading_error", 1), ("velocity_command", 2), ("wheel_rate_command", 2),
             ("rate_integral", 2), ("torque", 2)))
        self.fault: str | None = None
        self._torque = np.zeros(2)
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Zero the integrator and the command history (the controller draws no random numbers)."""
        self.fault = None
        self._integral = [0.0, 0.0]
        self._previous_command: tuple[float, float] | None = None
        self._previous_time = 0.0
        self._last_torque = (0.0, 0.0)
        self._saturated = False
        self._heading_ref = None
        self._signals = [0.0] * 11
        self._torque[:] = 0.0

    def __call__(self, t: float, sensed: SensedSignals, reference: ReferenceSample) -> np.ndarray:
        """Wheel torques (right, left) [N m] for the period starting at ``t``."""
        r, b = self.model.wheel_radius, self.model.half_track
        x, y, th = sensed.pose.tolist()
        nu_r, nu_l = sensed.wheel_rate.tolist()
        xt, yt = reference.position.tolist()
        vxt, vyt = reference.velocity.tolist()
        axt, ayt = reference.acceleration.tolist()
        # a reference at rest has no heading: keep the last one (or the robot's at the start)
        held = th if self._heading_ref is None else self._heading_ref
        theta_r, ex, ey, eth, v_c, w_c, nu_cr, nu_cl = outer_loop(x, y, th, xt, yt, vxt, vyt, axt, ayt, held,
                                                                  self.k_x, self.k_y, self.k_theta, r, b)
        self._heading_ref = theta_r
        if self._previous_command is None or t <= self._previous_time:
            acc_r = acc_l = 0.0
        else:
            h = t - self._previous_time
            acc_r = (nu_cr - self._previous_command[0]) / h
            acc_l = (nu_cl - self._previous_command[1]) / h
            applied_r, applied_l = sensed.applied_torque.tolist()
            # Integrate the rate error over the last period unless the last command was saturated.
            if (not self._saturated and abs(applied_r - self._last_torque[0]) < 1e-9
                    and abs(applied_l - self._last_torque[1]) < 1e-9):
                self._integral[0] += h * (self._previous_command[0] - self._previous_rate[0])
                self._integral[1] += h * (self._previous_command[1] - self._previous_rate[1])
        self._previous_command = (nu_cr, nu_cl)
        self._previous_rate = (nu_r, nu_l)
        self._previous_time = t
        tau_r, tau_l = inner_loop(acc_r, acc_l, nu_cr, nu_cl, nu_r, nu_l, self._integral[0], self._integral[1],
                                  self.k_p, self.k_i, *self._m, self._coriolis_rate)
        self._torque[0] = tau_r
        self._torque[1] = tau_l
        self._saturated = scale_to_limit(self._torque, self.torque_limit)
        tau_r, tau_l = self._torque.tolist()
        self._last_torque = (tau_r, tau_l)
        self._signals = [ex, ey, eth, v_c, w_c, nu_cr, nu_cl, self._integral[0], self._integral[1], tau_r, tau_l]
        return self._torque

    def write_signals(self, out: np.ndarray) -> None:
        """Write e_p, heading error, (v_c, w_c), nu_c, the rate integral and the torque into ``out``."""
        out[:11] = self._signals


@compiled.shared
def outer_loop(x, y, th, xt, yt, vx, vy, ax, ay, held_heading, k_x, k_y, k_theta, r, b):
    """Kanayama's law (module docstring) at one instant: (theta_r, e_x, e_y, e_theta, v_c, w_c, nu_c,R,
    nu_c,L); a reference at rest has no heading and keeps ``held_heading``. One source for the controller
    and the batch's kernel (``controllers.wmr.batch_kernels``)."""
    speed2 = vx * vx + vy * vy
    v_r = math.sqrt(speed2)
    if v_r > 1e-6:
        theta_r = math.atan2(vy, vx)
        w_r = (vx * ay - vy * ax) / speed2
    else:
        theta_r = held_heading
        w_r = 0.0
    c, s = math.cos(th), math.sin(th)
    dx, dy = xt - x, yt - y
    ex = c * dx + s * dy
    ey = c * dy - s * dx
    turn = theta_r - th
    eth = math.atan2(math.sin(turn), math.cos(turn))
    v_c = v_r * math.cos(eth) + k_x * ex
    w_c = w_r + v_r * (k_y * ey + k_theta * math.sin(eth))
    # eqs (2)-(3) inverted without slip
    return theta_r, ex, ey, eth, v_c, w_c, (v_c + b * w_c) / r, (v_c - b * w_c) / r


@compiled.shared
def inner_loop(acc_r, acc_l, command_r, command_l, rate_r, rate_l, integral_r, integral_l, k_p, k_i,
               m11, m12, m21, m22, coriolis_rate):
    """The computed torque M (nu_c' + k_p (nu_c - nu) + k_i integral) + B(w) nu (module docstring), B(w) nu =
    c_B w [nu_l, -nu_r] with w = ``coriolis_rate`` / c_B (nu_r - nu_l) from the measured wheel rates (eq 3)."""
    a_r = acc_r + k_p * (command_r - rate_r) + k_i * integral_r
    a_l = acc_l + k_p * (command_l - rate_l) + k_i * integral_l
    cw = coriolis_rate * (rate_r - rate_l)
    return m11 * a_r + m12 * a_l + cw * rate_l, m21 * a_r + m22 * a_l - cw * rate_r
