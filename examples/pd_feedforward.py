"""A PD controller with feed-forward for wmr-mj: the worked example of docs/own_controller.md.

The point P a distance L ahead of M follows the target T with p_P'' = a_T + kp e + kd e', e = p_T - p_P;
the wheel torques that give it come from the nominal model (eq 4 without slip): tau = M nu' + B(w) nu.
"""

import math

import numpy as np


class PdFeedForward:
    name = "pd_feedforward"
    signal_sizes = {"e_p": 2, "torque": 2}  # e_p: error of P in the robot frame [m]; torque [N m]

    def __init__(self, model, torque_limit, kp=25.0, kd=10.0, look_ahead=0.3):
        self.model, self.limit, self.kp, self.kd, self.tracking_offset = model, torque_limit, kp, kd, look_ahead
        self.fault, self.torque, self.e_p = None, np.zeros(2), (0.0, 0.0)

    def reset(self, seed):
        self.fault = None  # nothing random, no state

    def __call__(self, t, sensed, reference):
        (m11, m12), (m21, m22) = self.model.inertia
        L = self.tracking_offset
        r, b, c_b = self.model.wheel_radius, self.model.half_track, self.model.coriolis_coefficient
        x, y, th = sensed.pose.tolist()
        xd, yd, w = sensed.velocity.tolist()
        nu_r, nu_l = sensed.wheel_rate.tolist()
        c, s = math.cos(th), math.sin(th)
        v = c * xd + s * yd
        ex, ey = reference.position[0] - x - L * c, reference.position[1] - y - L * s
        edx, edy = reference.velocity[0] - xd + L * s * w, reference.velocity[1] - yd - L * c * w
        # Desired acceleration of P, less the part the current motion gives (d/dt of J(theta) [v, w]).
        ux = reference.acceleration[0] + self.kp * ex + self.kd * edx + s * w * v + L * c * w * w
        uy = reference.acceleration[1] + self.kp * ey + self.kd * edy - c * w * v + L * s * w * w
        v_dot, w_dot = c * ux + s * uy, (-s * ux + c * uy) / L
        acc_r, acc_l = (v_dot + b * w_dot) / r, (v_dot - b * w_dot) / r
        tau = (m11 * acc_r + m12 * acc_l + c_b * w * nu_l, m21 * acc_r + m22 * acc_l - c_b * w * nu_r)
        scale = max(1.0, abs(tau[0]) / self.limit, abs(tau[1]) / self.limit)  # keep the direction
        self.torque[:] = tau[0] / scale, tau[1] / scale
        self.e_p = (c * ex + s * ey, -s * ex + c * ey)
        return self.torque

    def write_signals(self, out):
        out[0:2] = self.e_p
        out[2:4] = self.torque


def make(context):
    """The factory a scenario names (``factory: pd_feedforward.py:make``); gains from ``params``."""
    return PdFeedForward(context.model, context.torque_limit, **context.params)
