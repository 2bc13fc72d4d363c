"""The paper's analytic WMR model, eqs (1)-(4) with slip, as a fixed-step plant.

State: x_M, y_M, theta (eq 1), the wheel angles phi_R, phi_L and rates nu = (phi_R', phi_L').
Inputs held over a step: the saturated wheel torque tau and the input disturbance tau_d(t) of
eq (4), sampled at the start of the step (as the MuJoCo plant holds its controls). The slip signals
(``wmr_mj.plants.slip``) are functions of time sampled at the integrator's stage times. A floor slope
(``wmr_mj.plants.terrain.Slope``) adds the generalized wheel torques of the in-plane gravity acting at G
on the platform and at the wheel centres on the wheels.

Integrator: classical fourth-order Runge-Kutta at ``dt``. With the inputs held, the right-hand
side is smooth within a step (the slip sources are C1 in time), so RK4 converges at fourth order:
at dt = 1 ms its position error over 5 s is far below MuJoCo's own modelling differences
(``tests/test_analytic_plant.py`` checks it against dt/10 and the order against dt/2).

Observation: ``truth`` slip is the slip source's velocities (mu_R', mu_L', delta'); the normal
forces are NaN (the planar model of the paper has no vertical dynamics and Table 1 has no caster
position, so no load distribution to estimate); ``wheel_contact`` is 1.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from controllers import compiled
from wmr_mj.params import MODEL_VARIANTS, RobotParams, WheelDynamics, wheel_dynamics
from wmr_mj.plants import analytic_kernel
from wmr_mj.plants.base import DEFAULT_TORQUE_LIMIT, LAYOUT, Observation, checked_pose, saturated_torque
from wmr_mj.plants.payload import TakesPayload
from wmr_mj.plants.slip import ZERO_SLIP, NoSlip, SlipSample, SlipSource
from wmr_mj.plants.terrain import Slope

Rates = tuple[float, float, float, float, float]


class EquationConstants(NamedTuple):
    """The constants of eqs (1)-(4) as the right-hand side uses them (``_make_equations``; the batch
    plant ``wmr_mj.plants.analytic_batch`` takes them per cell, so both evaluate the same numbers)."""

    half_r: float  # r / 2 (eq 2)
    r_over_2b: float  # r / 2b (eq 3)
    inv_2b: float
    inverse: tuple[float, float, float, float]  # M^-1 (rows), the constant M of eq (4)
    c_b: float  # B(w) = c_B w [[0, 1], [-1, 0]]
    c_slip: float
    q: tuple[float, float, float, float]  # Q (rows)
    c_c: float
    g: tuple[float, float]
    downhill: tuple[float, float]  # the slope's in-plane gravity, floor frame
    slope_axial: float
    slope_yaw: float


def equation_constants(dynamics: WheelDynamics, params: RobotParams, slope: Slope) -> EquationConstants:
    """Every constant of the right-hand side, bound once: the 2x2 solve of (4) uses the precomputed
    inverse of the constant M."""
    r, b = params.wheel_radius, params.half_track
    (m11, m12), (m21, m22) = dynamics.inertia.tolist()
    det = m11 * m22 - m12 * m21
    (q11, q12), (q21, q22) = dynamics.slip.q.tolist()
    g_r, g_l = dynamics.slip.g.tolist()
    gx, gy = slope.downhill_acceleration().tolist()
    # Generalized wheel torques of the in-plane gravity (virtual work through eqs 2-3): the
    # platform at G = (a, 0) moves by (r/2, +-r a/(2b)) per unit phi_R,L', each wheel centre by
    # (r, 0) for its own wheel and not at all for the other's.
    return EquationConstants(
        half_r=0.5 * r, r_over_2b=r / (2.0 * b), inv_2b=1.0 / (2.0 * b),
        inverse=(m22 / det, -m12 / det, -m21 / det, m11 / det),
        c_b=dynamics.coriolis_coefficient, c_slip=dynamics.slip.slip_coriolis * dynamics.coriolis_coefficient / r,
        q=(q11, q12, q21, q22), c_c=dynamics.slip.c_coefficient, g=(g_r, g_l), downhill=(gx, gy),
        slope_axial=r * (0.5 * params.m_platform + params.m_wheel),
        slope_yaw=r * params.m_platform * params.com_offset / (2.0 * b))


def _make_equations(
    constants: EquationConstants, row1_uses_displacement: bool
) -> tuple[Callable[..., tuple[float, float, float]], Callable[..., Rates]]:
    """The kinematics (1)-(3) and the full right-hand side with (4), as closures over plain floats.

    The per-step path evaluates the right-hand side four times per step, 60,000 times per
    simulated minute: the constants are plain floats of the closures.
    """
    half_r, r_over_2b, inv_2b = constants.half_r, constants.r_over_2b, constants.inv_2b
    inv11, inv12, inv21, inv22 = constants.inverse
    c_b, c_slip, c_c = constants.c_b, constants.c_slip, constants.c_c
    q11, q12, q21, q22 = constants.q
    g_r, g_l = constants.g
    gx, gy = constants.downhill
    slope_axial, slope_yaw = constants.slope_axial, constants.slope_yaw

    def kinematics(c: float, s: float, nu_r: float, nu_l: float, slip: SlipSample) -> tuple[float, float, float]:
        """World velocity (x_M', y_M', theta') of eqs (1)-(3) at heading cos, sin = ``c``, ``s``."""
        beta = half_r * (nu_r + nu_l) + 0.5 * (slip[0] + slip[1])
        omega = r_over_2b * (nu_r - nu_l) + inv_2b * (slip[0] - slip[1])
        # Eq (1) as printed has delta in its first row where delta' belongs (second row: delta').
        lateral_row1 = slip[6] if row1_uses_displacement else slip[2]
        return beta * c - lateral_row1 * s, beta * s + slip[2] * c, omega

    def rates(theta: float, nu_r: float, nu_l: float, f_r: float, f_l: float, slip: SlipSample) -> Rates:
        """(x_M', y_M', theta', nu_R', nu_L') for net wheel torque f = tau - tau_d."""
        c, s = math.cos(theta), math.sin(theta)
        x_dot, y_dot, omega = kinematics(c, s, nu_r, nu_l, slip)
        g_fwd, g_lat = gx * c + gy * s, gy * c - gx * s
        mu_r, mu_l, delta_rate, acc_r, acc_l, delta_acc = slip[:6]
        # Eq (4) solved for nu': M nu' = tau - tau_d + tau_slope - B(w)(nu + k mu'/r)
        #                                 - Q mu'' - C(w) delta' - G delta''.
        cw = c_b * omega
        kw = c_slip * omega
        cd = c_c * omega * delta_rate
        rhs_r = (f_r + slope_axial * g_fwd + slope_yaw * g_lat - cw * nu_l - kw * mu_l
                 - q11 * acc_r - q12 * acc_l - cd - g_r * delta_acc)
        rhs_l = (f_l + slope_axial * g_fwd - slope_yaw * g_lat + cw * nu_r + kw * mu_r
                 - q21 * acc_r - q22 * acc_l - cd - g_l * delta_acc)
        return x_dot, y_dot, omega, inv11 * rhs_r + inv12 * rhs_l, inv21 * rhs_r + inv22 * rhs_l

    return kinematics, rates


def _positive(name: str, value: Any, allow_inf: bool) -> float:
    """``value`` as a float > 0 (inf only if ``allow_inf``), else ValueError naming ``name``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not number > 0.0 or (math.isinf(number) and not allow_inf):
        expected = "a positive number (inf for none)" if allow_inf else "a positive finite number"
        raise ValueError(f"AnalyticPlant: {name} = {value!r}: expected {expected}")
    return number


class AnalyticPlant(TakesPayload):
    """Eqs (1)-(4) of the paper integrated by RK4, behind the ``Plant`` protocol.

    Parameters
    ----------
    params : Table 1 parameters.
    variant : "derived" (the default: every term derived, see ``wmr_mj.params``) or "printed"
        (the paper's M, B, Q, C, G and eq (1) verbatim).
    dt : physics step [s].
    torque_limit : symmetric saturation of each wheel torque [N m] (inf for none).
    input_disturbance : tau_d(t) of eq (4), a callable returning (right, left) [N m], sampled at
        the start of each step; None for zero. Positive tau_d opposes positive torque.
    slip : a ``wmr_mj.plants.slip.SlipSource``; None for pure rolling.
    slope : floor inclination; its in-plane gravity acts on the whole robot.

    Attributes
    ----------
    name : "analytic".
    dynamics : the eq (4) terms integrated.
    """

    name = "analytic"

    def __init__(
        self,
        params: RobotParams = RobotParams(),
        variant: str = "derived",
        dt: float = 0.001,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        input_disturbance: Callable[[float], Any] | None = None,
        slip: SlipSource | None = None,
        slope: Slope = Slope(),
    ) -> None:
        if not isinstance(params, RobotParams):
            raise ValueError(f"AnalyticPlant: params = {params!r}: expected a RobotParams")
        if variant not in MODEL_VARIANTS:
            raise ValueError(f"AnalyticPlant: variant = {variant!r}: expected one of {', '.join(MODEL_VARIANTS)}")
        if input_disturbance is not None and not callable(input_disturbance):
            raise ValueError(f"AnalyticPlant: input_disturbance = {input_disturbance!r}: expected a callable t -> (2,) or None")
        if slip is not None and not callable(getattr(slip, "sample", None)):
            raise ValueError(f"AnalyticPlant: slip = {slip!r}: expected an object with sample(t) -> SlipSample, or None")
        if not isinstance(slope, Slope):
            raise ValueError(f"AnalyticPlant: slope = {slope!r}: expected a wmr_mj.plants.terrain.Slope")
        self.variant = variant
        self.dt = _positive("dt", dt, allow_inf=False)
        self.torque_limit = _positive("torque_limit", torque_limit, allow_inf=True)
        self.slope = slope
        self._disturbance = input_disturbance
        self._slip: SlipSource = slip if slip is not None else NoSlip()
        self._base_params = params
        # Without slip source, one compiled call per step (analytic_kernel; None: the scalar path below): the
        # state and its observation as the batch plant's one column, the observation's buffer its one row.
        self._kernel = compiled.chosen(analytic_kernel.STEP_KERNEL) if isinstance(self._slip, NoSlip) else None
        self._column = np.empty((len(analytic_kernel.CONSTANTS), 1))
        self._set_params(params)
        # Publishing a step is one write into the observation's flat buffer (its first 15 entries;
        # normal forces stay NaN, contact 1: this model has no vertical dynamics), by struct straight
        # into the buffer's memory: numpy's assignment from a tuple inspects each element first.
        self._observation = Observation()
        self._buffer = self._observation.values
        self._buffer_memory = memoryview(self._buffer)
        self._pack_state = struct.Struct("15d").pack_into
        self._cell, self._buffer_row = np.zeros((LAYOUT["disturbance"].stop, 1)), self._buffer[None, :]
        self._cell_torque, self._cell_limit = np.zeros((1, 2)), np.array([self.torque_limit])
        self._cell_ids, self._cell_steps = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
        self.reset(np.zeros(3))

    def _set_params(self, params: RobotParams) -> None:
        """Every mass-dependent term of eqs (1)-(4) from ``params`` (the state is kept)."""
        self.params = params
        self.dynamics = wheel_dynamics(params, self.variant)
        self.constants = equation_constants(self.dynamics, params, self.slope)
        self._kinematics, self._rates = _make_equations(self.constants, self.variant == "printed")
        self._column[:, 0] = analytic_kernel.constant_column(self.constants)
        self._inclined = self.constants.downhill != (0.0, 0.0)

    def reset(self, pose: np.ndarray) -> Observation:
        """Place M at ``pose`` = (x, y, theta) with the wheels at rest, time 0."""
        x, y, theta = checked_pose("AnalyticPlant.reset", pose)
        self._steps = 0
        self._state = (x, y, theta, 0.0, 0.0, 0.0, 0.0)
        self._slip_now = self._slip.sample(0.0)
        self._buffer[19:21] = 0.0
        self._publish(0.0, 0.0, 0.0)
        self._cell[:, 0] = self._buffer[:LAYOUT["disturbance"].stop]
        return self._observation

    def step(self, torque: np.ndarray) -> Observation:
        """Apply (right, left) wheel torque, saturated to ``torque_limit``, for one ``dt``."""
        tau_r, tau_l = saturated_torque("AnalyticPlant.step", torque, self.torque_limit)
        if self._kernel is not None:
            return self._compiled_step(tau_r, tau_l)
        h = self.dt
        t0 = self._steps * h
        t1 = (self._steps + 1) * h
        f_r, f_l = tau_r, tau_l
        if self._disturbance is not None:
            d = self._disturbance(t0)
            d_r, d_l = float(d[0]), float(d[1])
            f_r -= d_r
            f_l -= d_l
            self._buffer[19] = d_r
            self._buffer[20] = d_l
        rates = self._rates
        slip0 = self._slip_now
        slip_mid = self._slip.sample(t0 + 0.5 * h)
        slip1 = self._slip.sample(t1)
        x, y, th, ph_r, ph_l, nu_r, nu_l = self._state
        hh = 0.5 * h
        x1, y1, w1, a1r, a1l = rates(th, nu_r, nu_l, f_r, f_l, slip0)
        n2r, n2l = nu_r + hh * a1r, nu_l + hh * a1l
        x2, y2, w2, a2r, a2l = rates(th + hh * w1, n2r, n2l, f_r, f_l, slip_mid)
        n3r, n3l = nu_r + hh * a2r, nu_l + hh * a2l
        x3, y3, w3, a3r, a3l = rates(th + hh * w2, n3r, n3l, f_r, f_l, slip_mid)
        n4r, n4l = nu_r + h * a3r, nu_l + h * a3l
        x4, y4, w4, a4r, a4l = rates(th + h * w3, n4r, n4l, f_r, f_l, slip1)
        h6 = h / 6.0
        self._state = (
            x + h6 * (x1 + 2.0 * (x2 + x3) + x4),
            y + h6 * (y1 + 2.0 * (y2 + y3) + y4),
            th + h6 * (w1 + 2.0 * (w2 + w3) + w4),
            ph_r + h6 * (nu_r + 2.0 * (n2r + n3r) + n4r),
            ph_l + h6 * (nu_l + 2.0 * (n2l + n3l) + n4l),
            nu_r + h6 * (a1r + 2.0 * (a2r + a3r) + a4r),
            nu_l + h6 * (a1l + 2.0 * (a2l + a3l) + a4l),
        )
        self._steps += 1
        self._slip_now = slip1
        self._publish(t1, tau_r, tau_l)
        return self._observation

    def _compiled_step(self, tau_r: float, tau_l: float) -> Observation:
        """``step`` without slip source by the compiled kernel (``analytic_kernel``), the torque saturated."""
        cell = self._cell
        if self._disturbance is not None:
            d = self._disturbance(self._steps * self.dt)
            cell[19, 0], cell[20, 0] = float(d[0]), float(d[1])
        self._cell_torque[0, 0], self._cell_torque[0, 1] = tau_r, tau_l
        self._kernel(cell, self._cell_torque, self._cell_limit, self._column, self._cell_ids, self._inclined, self.dt,
                     self._buffer_row, self._cell_steps)
        self._steps += 1
        self._observation.sensed.time = self._steps * self.dt
        return self._observation

    def wheel_acceleration(
        self, theta: float, wheel_rate: np.ndarray, net_torque: np.ndarray, slip: SlipSample = ZERO_SLIP
    ) -> np.ndarray:
        """nu' = (phi_R'', phi_L'') of eq (4) at one instant, without saturation.

        Parameters
        ----------
        theta : heading [rad] (enters through the slope torques).
        wheel_rate : (2,) nu [rad/s].
        net_torque : (2,) tau - tau_d [N m].
        slip : slip signals at that instant.
        """
        *_, acc_r, acc_l = self._rates(float(theta), float(wheel_rate[0]), float(wheel_rate[1]),
                                       float(net_torque[0]), float(net_torque[1]), slip)
        return np.array([acc_r, acc_l])

    def _publish(self, t: float, tau_r: float, tau_l: float) -> None:
        """Write the current state into the (shared) observation."""
        x, y, th, ph_r, ph_l, nu_r, nu_l = self._state
        slip = self._slip_now
        x_dot, y_dot, omega = self._kinematics(math.cos(th), math.sin(th), nu_r, nu_l, slip)
        self._pack_state(self._buffer_memory, 0, x, y, th, x_dot, y_dot, omega, ph_r, ph_l, nu_r, nu_l,
                         tau_r, tau_l, slip[0], slip[1], slip[2])
        self._observation.sensed.time = t
