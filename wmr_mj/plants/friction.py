"""The analytic plant with friction-limited slip: planar rigid-body dynamics with a regularised Coulomb law.

The paper's model (eqs 1-4, ``wmr_mj.plants.analytic``) takes slip as an input. Here slip is a
consequence of friction: the body velocity (v forward, u lateral of M, w yaw) and the two wheel
spins are independent states, coupled only through the ground forces at the wheels.

Dynamics (robot frame, Newton-Euler about M; the derivation of ``wmr_mj.params``, now with the
ground forces kept): total mass m, centre of mass c = mG a / m ahead of M, yaw inertia I_M about M,
ground forces F_R, F_L (forward) and S_R, S_L (lateral) at the wheels (0, -+b):

    m (v' - w u - c w^2)          = F_R + F_L + m g_fwd
    m (u' + w v + c w')           = S_R + S_L + m g_lat
    I_M w' + m c (u' + v w)       = b (F_R - F_L) + m c g_lat
    IW phi_R,L''                  = tau_R,L - tau_d,R,L - r F_R,L

(g_fwd, g_lat: the slope's in-plane gravity in the robot frame.) Each wheel's contact point slides
at sigma = (v -+ b w - r phi', u) (right: +b w); its force is the regularised Coulomb law

    (F, S) = -mu N tanh(|sigma| / v_c) sigma / |sigma|

(the tanh regularisation of Coulomb friction, e.g. Andersson, Soderberg and Bjorklund, "Friction
models for sliding dry, boundary and mixed lubricated contacts", Tribology International 2007):
exactly mu N against the slip once |sigma| exceeds a few v_c, a stiff viscous creep
(mu N / v_c per m/s) below. mu is the friction rule of ``Terrain.pair_friction`` at the wheel's
ground point (M -+ b y_b) at the start of each step, as the MuJoCo plant does. N: the static load
m g_n (1 - c / x_c) / 2 of each wheel (caster at x_c = ``caster_ahead``, g_n = g cos(slope)), plus,
with ``load_transfer`` (default), the quasi-static transfers of the rigid robot on its three
supports, from the moment balances about the ground point under M (wheel centres and centre of mass
at height r, caster frictionless):

    pitch:  N_caster = (c m g_n - (tau_R + tau_L - tau_d,R - tau_d,L)) / x_c   (>= 0)
            (the ground forces and the wheels' spin-up cancel: only the net motor torque pitches)
    roll:   N_L - N_R = -(r (S_R + S_L) + w IW (phi_R' + phi_L')) / b
            (lateral friction at the floor below the centre of mass; gyroscopic moment of the
            spinning wheels in the yaw)

evaluated at the start of each step (the lateral forces of the state the step starts from) and held
over it. With the friction stiff and unsaturated this is the derived eq (4) model.

Integrator: classical RK4 at ``dt`` with torque, disturbance, friction coefficients and loads
held over the step. Stability needs the creep's relaxation rate mu N / (v_c m_eff) below ~2.8 / dt
(1/m_eff = r^2/IW + 1/m + b^2/I_M): the constructor rejects a ``creep_speed`` too stiff for the
static loads, and a step whose transferred load would exceed it uses the smallest stable creep
speed instead (``MAX_RELAXATION_STEP``).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from controllers import compiled
from wmr_mj.params import RobotParams
from wmr_mj.plants.base import DEFAULT_TORQUE_LIMIT, Observation, checked_pose, saturated_torque
from wmr_mj.plants.payload import TakesPayload
from wmr_mj.plants.terrain import STANDARD_GRAVITY, Terrain

# Default creep speed v_c [m/s]: a wheel transmitting half its friction limit creeps at 5.5 mm/s,
# the size of MuJoCo's rolling creep (4-5 mm/s in turns, docs/mujoco_plant.md).
DEFAULT_CREEP_SPEED = 0.01
# The caster of models/wmr.xml, 0.45 m ahead of M: it sets the static wheel loads (46.87 N).
DEFAULT_CASTER_AHEAD = 0.45
# Largest accepted relaxation rate x dt of the creep (RK4 is stable on the real axis up to 2.785).
MAX_RELAXATION_STEP = 2.0


def static_wheel_load(params: RobotParams, caster_ahead: float, normal_gravity: float) -> float:
    """Normal load of each wheel at rest [N]: moments about the caster, shared by the two wheels."""
    com_ahead = params.m_platform * params.com_offset / params.total_mass
    return 0.5 * params.total_mass * normal_gravity * (1.0 - com_ahead / caster_ahead)


class FrictionPlant(TakesPayload):
    """The analytic WMR with friction-limited slip (``slip: {type: friction}``), ``Plant`` protocol.

    Parameters
    ----------
    terrain : friction rule (floor, wheels, patches) and slope, the same object the MuJoCo plant takes.
    params : Table 1 parameters.
    dt : physics step [s].
    torque_limit : symmetric saturation of each wheel torque [N m] (inf for none).
    input_disturbance : tau_d(t) of eq (4), (right, left) [N m], sampled at the start of each step.
    creep_speed : v_c of the regularised Coulomb law [m/s] (> 0).
    caster_ahead : distance of the caster ahead of M [m], for the static loads (> centre of mass).
    load_transfer : whether the wheel loads follow the pitch and roll balances (module docstring);
        False keeps the static loads.

    Attributes
    ----------
    name : "analytic" (it replaces the analytic plant of a scenario).
    wheel_load : static normal load of each wheel [N].

    Raises
    ------
    ValueError
        On an argument out of range, or a creep too stiff for ``dt`` (the message names both).
    """

    name = "analytic"

    def __init__(
        self,
        terrain: Terrain = Terrain(),
        params: RobotParams = RobotParams(),
        dt: float = 0.001,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        input_disturbance: Callable[[float], Any] | None = None,
        creep_speed: float = DEFAULT_CREEP_SPEED,
        caster_ahead: float = DEFAULT_CASTER_AHEAD,
        load_transfer: bool = True,
    ) -> None:
        if not isinstance(params, RobotParams):
            raise ValueError(f"FrictionPlant: params = {params!r}: expected a RobotParams")
        if not isinstance(terrain, Terrain):
            raise ValueError(f"FrictionPlant: terrain = {terrain!r}: expected a wmr_mj.plants.terrain.Terrain")
        for name, value, allow_inf in (("dt", dt, False), ("torque_limit", torque_limit, True),
                                       ("creep_speed", creep_speed, False), ("caster_ahead", caster_ahead, False)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0 or (
                    math.isinf(value) and not allow_inf):
                raise ValueError(f"FrictionPlant: {name} = {value!r}: expected a positive number")
        if input_disturbance is not None and not callable(input_disturbance):
            raise ValueError(f"FrictionPlant: input_disturbance = {input_disturbance!r}: expected a callable t -> (2,) or None")
        com_ahead = params.m_platform * params.com_offset / params.total_mass
        if not caster_ahead > com_ahead:
            raise ValueError(f"FrictionPlant: caster_ahead = {caster_ahead!r}: expected > {com_ahead:.3f} m, "
                             "the centre of mass ahead of M")
        self.terrain = terrain
        self.dt = float(dt)
        self.torque_limit = float(torque_limit)
        self.creep_speed = float(creep_speed)
        self._disturbance = input_disturbance
        self.load_transfer = bool(load_transfer)
        self.caster_ahead = float(caster_ahead)
        self._normal_gravity = terrain.slope.normal_acceleration(STANDARD_GRAVITY)
        self._base_params = params
        self._set_params(params)
        highest = max([terrain.floor_friction, *(p.friction for p in terrain.patches)])
        highest = min(highest, max(terrain.wheel_friction))
        rate = highest * self.wheel_load / self.creep_speed * MAX_RELAXATION_STEP / (self._stiffest * self.dt)
        if rate * self.dt > MAX_RELAXATION_STEP:
            raise ValueError(
                f"FrictionPlant: creep_speed = {creep_speed!r}: too stiff for dt = {dt!r} (relaxation rate x dt = "
                f"{rate * self.dt:.2f}, expected <= {MAX_RELAXATION_STEP}); expected creep_speed >= "
                f"{creep_speed * rate * self.dt / MAX_RELAXATION_STEP:.3g} m/s")
        self._observation = Observation()
        self._buffer = self._observation.values
        self._pack = struct.Struct("19d").pack_into
        self._memory = memoryview(self._buffer)
        self.reset(np.zeros(3))

    def _set_params(self, params: RobotParams) -> None:
        """Every mass-dependent quantity from ``params``: static loads, stiffest stable creep, equations."""
        self.params = params
        com_ahead = params.m_platform * params.com_offset / params.total_mass
        self.wheel_load = static_wheel_load(params, self.caster_ahead, self._normal_gravity)
        m, i_m = params.total_mass, params.yaw_inertia_about_m
        r, b = params.wheel_radius, params.half_track
        # Creep relaxation of one wheel's longitudinal slip: 1/m_eff = r^2/IW + 1/m + b^2/I_M.
        self._stiffest = MAX_RELAXATION_STEP / (self.dt * (r * r / params.i_wheel_spin + 1.0 / m + b * b / i_m))  # mu N / v_c
        downhill = self.terrain.slope.downhill_acceleration(STANDARD_GRAVITY).tolist()
        self.rate_constants = rate_constants(params, com_ahead, downhill)
        self._rates, self._coulomb = _make_rates(self.rate_constants)

    def reset(self, pose: np.ndarray) -> Observation:
        """Place M at ``pose`` = (x, y, theta) at rest, time 0."""
        x, y, theta = checked_pose("FrictionPlant.reset", pose)
        self._steps = 0
        # x, y, theta, v, u, w, phi_R, phi_L, phi_R', phi_L'
        self._state = (x, y, theta, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self._loads = (self.wheel_load, self.wheel_load)
        self._buffer[19:21] = 0.0
        self._publish(0.0, 0.0)
        return self._observation

    def friction(self) -> tuple[float, float]:
        """Friction coefficient of each wheel at its ground point in the current state (right, left)."""
        x, y, theta = self._state[:3]
        b = self.params.half_track
        dx, dy = -b * math.sin(theta), b * math.cos(theta)  # b y_b in the floor plane
        return (self.terrain.pair_friction(0, x - dx, y - dy), self.terrain.pair_friction(1, x + dx, y + dy))

    def step(self, torque: np.ndarray) -> Observation:
        """Apply (right, left) wheel torque, saturated to ``torque_limit``, for one ``dt``."""
        tau_r, tau_l = saturated_torque("FrictionPlant.step", torque, self.torque_limit)
        h = self.dt
        f_r, f_l = tau_r, tau_l
        if self._disturbance is not None:
            d = self._disturbance(self._steps * h)
            d_r, d_l = float(d[0]), float(d[1])
            f_r -= d_r
            f_l -= d_l
            self._buffer[19] = d_r
            self._buffer[20] = d_l
        mu_r, mu_l = self.friction()
        s0 = self._state
        if self.load_transfer:
            self._loads = self._transferred_loads(s0, f_r + f_l, mu_r, mu_l)
        # the friction limits mu N of the step, and their creep speeds (never stiffer than stable)
        lim_r, lim_l = mu_r * self._loads[0], mu_l * self._loads[1]
        creep = self.creep_speed
        ic_r = 1.0 / max(creep, lim_r / self._stiffest)
        ic_l = 1.0 / max(creep, lim_l / self._stiffest)
        rates = self._rates
        k1 = rates(s0, f_r, f_l, lim_r, lim_l, ic_r, ic_l)
        k2 = rates(tuple(a + 0.5 * h * k for a, k in zip(s0, k1)), f_r, f_l, lim_r, lim_l, ic_r, ic_l)
        k3 = rates(tuple(a + 0.5 * h * k for a, k in zip(s0, k2)), f_r, f_l, lim_r, lim_l, ic_r, ic_l)
        k4 = rates(tuple(a + h * k for a, k in zip(s0, k3)), f_r, f_l, lim_r, lim_l, ic_r, ic_l)
        h6 = h / 6.0
        self._state = tuple(a + h6 * (p + 2.0 * (q + s) + t) for a, p, q, s, t in zip(s0, k1, k2, k3, k4))
        self._steps += 1
        self._publish(tau_r, tau_l)
        return self._observation

    def _transferred_loads(self, state: tuple[float, ...], net_torque: float, mu_r: float, mu_l: float) -> tuple[float, float]:
        """(N_R, N_L) of the pitch and roll balances at ``state`` (module docstring); >= 0 each."""
        p = self.params
        r, b = p.wheel_radius, p.half_track
        weight = p.total_mass * self._normal_gravity
        com_ahead = p.m_platform * p.com_offset / p.total_mass
        caster = max(0.0, (com_ahead * weight - net_torque) / self.caster_ahead)
        wheels = weight - caster
        _, _, _, v, u, w, _, _, nu_r, nu_l = state
        inverse_creep = 1.0 / self.creep_speed
        lateral = (self._coulomb(mu_r * self._loads[0], inverse_creep, v + b * w - r * nu_r, u)[1]
                   + self._coulomb(mu_l * self._loads[1], inverse_creep, v - b * w - r * nu_l, u)[1])
        shift = -(r * lateral + w * p.i_wheel_spin * (nu_r + nu_l)) / b  # N_L - N_R
        shift = min(max(shift, -wheels), wheels)
        return 0.5 * (wheels - shift), 0.5 * (wheels + shift)

    def _publish(self, tau_r: float, tau_l: float) -> None:
        x, y, th, v, u, w, ph_r, ph_l, nu_r, nu_l = self._state
        c, s = math.cos(th), math.sin(th)
        p = self.params
        r, b = p.wheel_radius, p.half_track
        load_r, load_l = self._loads
        self._pack(self._memory, 0, x, y, th, v * c - u * s, v * s + u * c, w, ph_r, ph_l, nu_r, nu_l,
                   tau_r, tau_l, v + b * w - r * nu_r, v - b * w - r * nu_l, u, load_r, load_l, 1.0, 1.0)
        self._observation.sensed.time = self._steps * self.dt


class RateConstants(NamedTuple):
    """The constants of ``FrictionPlant``'s state derivative from one ``RobotParams`` and slope (``_make_rates``;
    the batch plant ``wmr_mj.plants.friction_batch`` takes them per cell, so both use the same numbers)."""

    m: float  # total mass
    c: float  # centre of mass ahead of M
    i_m: float  # yaw inertia about M
    i_w: float  # wheel spin inertia
    r: float
    b: float
    mc: float
    det: float  # of [[m, m c], [m c, I_M]] (lateral and yaw rows)
    gx: float
    gy: float


def rate_constants(params: RobotParams, com_ahead: float, downhill: list[float]) -> RateConstants:
    """``RateConstants`` of ``params`` with the slope's in-plane gravity ``downhill`` (floor frame)."""
    m, c = params.total_mass, com_ahead
    i_m = params.yaw_inertia_about_m
    mc = m * c
    return RateConstants(m, c, i_m, params.i_wheel_spin, params.wheel_radius, params.half_track, mc,
                         m * i_m - mc * mc, downhill[0], downhill[1])


def creep_ratio(slip: float, lateral: float, inverse_creep: float) -> float:
    """tanh(|sigma| / v_c) / |sigma| of the regularised Coulomb law at the slide (slip, lateral); its limit
    1/v_c (the viscous creep mu N / v_c) at |sigma| -> 0 (``friction_batch._creep_ratios`` is its twin over
    cells, with these ``math`` calls element by element: numpy's tanh and hypot round differently; the
    compiled ``friction_batch._coulomb_of`` another, with CPython's hypot of ``controllers.cpython_hypot``)."""
    speed = math.hypot(slip, lateral)
    q = speed * inverse_creep
    return math.tanh(q) / speed if q > 1e-9 else inverse_creep


def state_rates(constants, coulomb, cos, sin, state, f_r, f_l, lim_r, lim_l, ic_r, ic_l) -> tuple:
    """``FrictionPlant``'s state derivative (x, y, theta, v, u, w, phi_R, phi_L, nu_R, nu_L)' for wheel
    forces ``f_r``, ``f_l`` (torque over r), friction limits and inverse creeps: pure arithmetic on floats
    (``math.cos``, ``math.sin``, one plant) or on (N,) arrays (``np.cos``, ``np.sin``, the batch plant over
    cells), the same bits; ``coulomb(limit, inverse_creep, slip, lateral) -> (F, S)`` the contact law."""
    m, c, i_m, i_w, r, b, mc, det, gx, gy = constants
    _, _, th, v, u, w, _, _, nu_r, nu_l = state
    fr, sr = coulomb(lim_r, ic_r, v + b * w - r * nu_r, u)
    fl, sl = coulomb(lim_l, ic_l, v - b * w - r * nu_l, u)
    return rates_under_forces(m, c, i_m, i_w, r, b, mc, det, gx, gy, cos(th), sin(th), v, u, w, nu_r, nu_l,
                              fr, sr, fl, sl, f_r, f_l)


@compiled.shared
def rates_under_forces(m, c, i_m, i_w, r, b, mc, det, gx, gy, cs, sn, v, u, w, nu_r, nu_l, fr, sr, fl, sl, f_r, f_l):
    """``state_rates`` once the ground forces (F, S) of each wheel are known: the rigid-body equations of the
    module's docstring, one source for Python (floats or (N,) arrays) and the batch plant's kernel."""
    g_fwd, g_lat = gx * cs + gy * sn, gy * cs - gx * sn
    v_dot = (fr + fl) / m + w * u + c * w * w + g_fwd
    lateral = sr + sl - m * w * v + m * g_lat
    yaw = b * (fr - fl) - mc * v * w + mc * g_lat
    u_dot = (i_m * lateral - mc * yaw) / det
    w_dot = (m * yaw - mc * lateral) / det
    return (v * cs - u * sn, v * sn + u * cs, w, v_dot, u_dot, w_dot, nu_r, nu_l,
            (f_r - r * fr) / i_w, (f_l - r * fl) / i_w)


def _make_rates(constants: RateConstants) -> tuple[Callable[..., tuple[float, ...]], Callable[..., tuple[float, float]]]:
    """The state derivative of ``FrictionPlant`` and its friction law, closures over plain floats."""
    def coulomb(limit: float, inv_creep: float, slip: float, lateral: float) -> tuple[float, float]:
        """(F, S) of a contact sliding at (slip, lateral), friction limit mu N = ``limit``, 1/v_c = ``inv_creep``."""
        gain = limit * creep_ratio(slip, lateral, inv_creep)
        return -gain * slip, -gain * lateral

    def rates(state: tuple[float, ...], f_r: float, f_l: float, lim_r: float, lim_l: float,
              ic_r: float, ic_l: float) -> tuple[float, ...]:
        return state_rates(constants, coulomb, math.cos, math.sin, state, f_r, f_l, lim_r, lim_l, ic_r, ic_l)

    return rates, coulomb
