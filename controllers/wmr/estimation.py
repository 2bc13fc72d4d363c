"""Pose estimation on the robot: wheel odometry, odometry with gyro heading, and an EKF with delayed fixes.

Plant-agnostic robot software (numpy only): each estimator reads what the robot's sensors report
(wheel angles in counts, a gyro's heading increment, localisation fixes stamped with the time they
were taken) and keeps an estimate of the pose (x_M, y_M, theta) of the axle midpoint M.

Odometry integrates the differential-drive kinematics (eqs 1-3 without slip) exactly over each
encoder increment: with the wheel angles moving by d_phi_R, d_phi_L over a step, M travels the
arc of length ds = r (d_phi_R + d_phi_L) / 2 while the heading turns by
d_theta = r (d_phi_R - d_phi_L) / (2 b) (or by the gyro's increment). The exact displacement along
that arc is the chord ds * sinc(d_theta / 2) in the direction theta + d_theta / 2, so the estimate
equals the true pose whenever the wheels roll without slip and the curvature is constant over a
step (to second order in the step otherwise).

The EKF (``DelayedFixEkf``) predicts with the same arc and fuses fixes (x, y, theta with Gaussian
noise). A fix taken ``n`` steps before it arrives (latency) is applied at the step it was taken:
the filter keeps the state, covariance and odometry input of the last steps, rewinds, corrects
and replays the later steps (latency compensation; switched off it applies the old fix to the
current state). Everything on the per-step path is scalar arithmetic written out for the 3x3
covariance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_TWO_PI = 2.0 * math.pi


def _wrap(angle: float) -> float:
    """``angle`` in (-pi, pi]."""
    return angle - _TWO_PI * math.floor((angle + math.pi) / _TWO_PI)


def _chord_factor(half_turn: float) -> float:
    """sin(h)/h, the chord of an arc per unit arc length at half-turn h (series near 0)."""
    if abs(half_turn) < 1e-4:
        return 1.0 - half_turn * half_turn / 6.0
    return math.sin(half_turn) / half_turn


def _positive_lengths(wheel_radius: float, half_track: float) -> tuple[float, float]:
    if not (math.isfinite(wheel_radius) and wheel_radius > 0.0 and math.isfinite(half_track) and half_track > 0.0):
        raise ValueError(f"wheel_radius, half_track = {wheel_radius!r}, {half_track!r}: expected positive finite lengths [m]")
    return float(wheel_radius), float(half_track)


class WheelOdometry:
    """Dead reckoning from the wheel angles, optionally with the heading from a gyro.

    Parameters
    ----------
    wheel_radius, half_track : r and b [m].

    Attributes
    ----------
    estimate : (x, y [m], theta [rad]) as floats (theta continuous, not wrapped).
    """

    def __init__(self, wheel_radius: float, half_track: float):
        self.wheel_radius, self.half_track = _positive_lengths(wheel_radius, half_track)
        self.estimate = (0.0, 0.0, 0.0)
        self._angles = (0.0, 0.0)

    @property
    def pose(self) -> np.ndarray:
        """The estimate as a new (3,) array."""
        return np.array(self.estimate)

    def reset(self, pose: np.ndarray, wheel_angle_right: float, wheel_angle_left: float) -> None:
        """Start from ``pose`` with the encoders at the given angles [rad]."""
        self.estimate = tuple(float(v) for v in pose)
        self._angles = (float(wheel_angle_right), float(wheel_angle_left))

    def predict(self, wheel_angle_right: float, wheel_angle_left: float, heading_increment: float) -> None:
        """Advance over one step to the new encoder angles; ``heading_increment`` is the gyro's
        turn over the step [rad], or NaN to take the turn from the encoders."""
        previous_r, previous_l = self._angles
        d_r, d_l = wheel_angle_right - previous_r, wheel_angle_left - previous_l
        self._angles = (wheel_angle_right, wheel_angle_left)
        r, b = self.wheel_radius, self.half_track
        ds = 0.5 * r * (d_r + d_l)
        turn = heading_increment if heading_increment == heading_increment else 0.5 * r / b * (d_r - d_l)
        x, y, theta = self.estimate
        middle = theta + 0.5 * turn
        chord = ds * _chord_factor(0.5 * turn)
        self.estimate = (x + chord * math.cos(middle), y + chord * math.sin(middle), theta + turn)


@dataclass(frozen=True)
class EkfSettings:
    """Noise model and options of the EKF (what the filter assumes, not what the sensors do).

    Attributes
    ----------
    distance_noise : standard deviation of the odometry's along-track distance error per square
        root of distance travelled [m/sqrt(m)] (wheel slip, tyre radius).
    lateral_noise : the same across the track (side slip, contact creep) [m/sqrt(m)].
    heading_noise : heading random walk of encoder odometry per square root of distance
        [rad/sqrt(m)] (used without a gyro; with one, the gyro's noise density sets it).
    initial_position_std, initial_heading_std : standard deviation of the initial pose [m], [rad].
    latency_compensation : apply a late fix at the step it was taken and replay the later steps
        (true), or apply it to the current state on arrival (false).
    """

    distance_noise: float = 1e-3
    lateral_noise: float = 1e-3
    heading_noise: float = 1e-3
    initial_position_std: float = 1e-4
    initial_heading_std: float = 1e-4
    latency_compensation: bool = True

    def __post_init__(self) -> None:
        for name in ("distance_noise", "lateral_noise", "heading_noise", "initial_position_std",
                     "initial_heading_std"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"EkfSettings.{name} = {value!r}: expected a finite number >= 0")


class DelayedFixEkf:
    """Extended Kalman filter on (x, y, theta): odometry (and gyro) predict, delayed fixes correct.

    Parameters
    ----------
    wheel_radius, half_track : r and b [m].
    settings : the filter's noise model and latency option.
    step : the period of ``predict`` calls [s] (the gyro's noise grows with time, not distance).
    gyro_noise_density : white-noise density of the gyro the filter is given [rad/s/sqrt(Hz)]
        (used when ``predict`` receives a gyro increment).
    fix_position_std, fix_heading_std : noise of a fix [m], [rad] (both > 0).
    history : how many steps back a fix may have been taken (>= its latency in steps).

    Attributes
    ----------
    estimate : (x, y, theta) as floats; state : the estimate then P11, P12, P13, P22, P23, P33 of
        its covariance (9 floats).
    late_fixes : fixes that arrived older than ``history`` steps and were dropped.
    """

    def __init__(self, wheel_radius: float, half_track: float, settings: EkfSettings, step: float,
                 gyro_noise_density: float, fix_position_std: float, fix_heading_std: float, history: int):
        if not (fix_position_std > 0.0 and fix_heading_std > 0.0):
            raise ValueError(f"fix_position_std, fix_heading_std = {fix_position_std!r}, {fix_heading_std!r}: "
                             "expected positive numbers (a perfect fix has no covariance to invert)")
        if not (step > 0.0 and gyro_noise_density >= 0.0 and history >= 0):
            raise ValueError(f"step, gyro_noise_density, history = {step!r}, {gyro_noise_density!r}, {history!r}: "
                             "expected step > 0, density >= 0, history >= 0")
        self.wheel_radius, self.half_track = _positive_lengths(wheel_radius, half_track)
        self.settings = settings
        self._var_distance = settings.distance_noise ** 2
        self._var_lateral = settings.lateral_noise ** 2
        self._var_heading_distance = settings.heading_noise ** 2
        self._var_gyro_step = gyro_noise_density ** 2 * step
        self._r_position = fix_position_std ** 2
        self._r_heading = fix_heading_std ** 2
        self._capacity = int(history) + 1
        self.late_fixes = 0
        self.state = (0.0,) * 9  # x, y, theta, P11, P12, P13, P22, P23, P33
        self.estimate = (0.0, 0.0, 0.0)
        self._angles = (0.0, 0.0)
        # Ring buffers of the last steps: the filter after each step, and that step's odometry input.
        self._after: list[tuple] = [self.state] * self._capacity
        self._inputs: list[tuple[float, float, float]] = [(0.0, 0.0, 0.0)] * self._capacity
        self._steps = 0

    def reset(self, pose: np.ndarray, wheel_angle_right: float, wheel_angle_left: float) -> None:
        """Start at ``pose`` with the initial covariance of the settings, the encoders at the given angles."""
        x, y, theta = (float(v) for v in pose)
        pp, ph = self.settings.initial_position_std ** 2, self.settings.initial_heading_std ** 2
        self.state = (x, y, theta, pp, 0.0, 0.0, pp, 0.0, ph)
        self._angles = (float(wheel_angle_right), float(wheel_angle_left))
        self._after = [self.state] * self._capacity
        self._inputs = [(0.0, 0.0, 0.0)] * self._capacity
        self._steps = 0
        self.late_fixes = 0
        self._publish()

    def _propagate(self, state: tuple, ds: float, turn: float, var_turn: float) -> tuple:
        """The filter after one odometry step of arc length ``ds`` and turn ``turn`` (variance ``var_turn``)."""
        x, y, theta, p11, p12, p13, p22, p23, p33 = state
        middle = theta + 0.5 * turn
        c, s = math.cos(middle), math.sin(middle)
        chord = ds * _chord_factor(0.5 * turn)
        # F = I + [[0, 0, a], [0, 0, b], [0, 0, 0]]: the chord rotates with theta.
        a, b = -chord * s, chord * c
        r13, r23 = p13 + a * p33, p23 + b * p33
        n11 = p11 + a * p13 + a * r13
        n12 = p12 + a * p23 + b * r13
        n22 = p22 + b * p23 + b * r23
        travelled = abs(ds)
        v_along, v_across = self._var_distance * travelled, self._var_lateral * travelled
        return (x + chord * c, y + chord * s, theta + turn,
                n11 + v_along * c * c + v_across * s * s, n12 + (v_along - v_across) * c * s, r13,
                n22 + v_along * s * s + v_across * c * c, r23, p33 + var_turn)

    def predict(self, wheel_angle_right: float, wheel_angle_left: float, heading_increment: float) -> None:
        """One step to the new encoder angles; ``heading_increment`` from the gyro [rad] or NaN (encoders)."""
        previous_r, previous_l = self._angles
        d_r, d_l = wheel_angle_right - previous_r, wheel_angle_left - previous_l
        self._angles = (wheel_angle_right, wheel_angle_left)
        r, b = self.wheel_radius, self.half_track
        ds = 0.5 * r * (d_r + d_l)
        if heading_increment == heading_increment:
            turn, var_turn = heading_increment, self._var_gyro_step
        else:
            turn, var_turn = 0.5 * r / b * (d_r - d_l), self._var_heading_distance * abs(ds)
        self.state = self._propagate(self.state, ds, turn, var_turn)
        self._steps += 1
        slot = self._steps % self._capacity
        self._after[slot] = self.state
        self._inputs[slot] = (ds, turn, var_turn)
        self._publish()

    def _corrected(self, state: tuple, fx: float, fy: float, ftheta: float) -> tuple:
        """The filter after the fix (fx, fy, ftheta), H = I, R = diag(r_p, r_p, r_theta)."""
        x, y, theta, p11, p12, p13, p22, p23, p33 = state
        s11, s22, s33 = p11 + self._r_position, p22 + self._r_position, p33 + self._r_heading
        # S^-1 (symmetric 3x3) by cofactors.
        c11 = s22 * s33 - p23 * p23
        c12 = p13 * p23 - p12 * s33
        c13 = p12 * p23 - p13 * s22
        c22 = s11 * s33 - p13 * p13
        c23 = p12 * p13 - s11 * p23
        c33 = s11 * s22 - p12 * p12
        inv_det = 1.0 / (s11 * c11 + p12 * c12 + p13 * c13)
        i11, i12, i13, i22, i23, i33 = (c11 * inv_det, c12 * inv_det, c13 * inv_det, c22 * inv_det,
                                        c23 * inv_det, c33 * inv_det)
        # K = P S^-1 (rows of P times S^-1).
        k11 = p11 * i11 + p12 * i12 + p13 * i13
        k12 = p11 * i12 + p12 * i22 + p13 * i23
        k13 = p11 * i13 + p12 * i23 + p13 * i33
        k21 = p12 * i11 + p22 * i12 + p23 * i13
        k22 = p12 * i12 + p22 * i22 + p23 * i23
        k23 = p12 * i13 + p22 * i23 + p23 * i33
        k31 = p13 * i11 + p23 * i12 + p33 * i13
        k32 = p13 * i12 + p23 * i22 + p33 * i23
        k33 = p13 * i13 + p23 * i23 + p33 * i33
        v1, v2, v3 = fx - x, fy - y, _wrap(ftheta - theta)
        # P+ = P - K P (symmetric: K P = P S^-1 P).
        return (x + k11 * v1 + k12 * v2 + k13 * v3,
                y + k21 * v1 + k22 * v2 + k23 * v3,
                theta + k31 * v1 + k32 * v2 + k33 * v3,
                p11 - (k11 * p11 + k12 * p12 + k13 * p13),
                p12 - (k11 * p12 + k12 * p22 + k13 * p23),
                p13 - (k11 * p13 + k12 * p23 + k13 * p33),
                p22 - (k21 * p12 + k22 * p22 + k23 * p23),
                p23 - (k21 * p13 + k22 * p23 + k23 * p33),
                p33 - (k31 * p13 + k32 * p23 + k33 * p33))

    def correct(self, x: float, y: float, theta: float, steps_ago: int) -> None:
        """Fuse a fix taken ``steps_ago`` predict steps before now (0: at the current step)."""
        if not self.settings.latency_compensation or steps_ago <= 0:
            self.state = self._corrected(self.state, x, y, theta)
        elif steps_ago >= self._capacity or steps_ago > self._steps:
            self.late_fixes += 1
            return
        else:
            capacity, after, inputs = self._capacity, self._after, self._inputs
            taken = self._steps - steps_ago
            state = self._corrected(after[taken % capacity], x, y, theta)
            after[taken % capacity] = state
            for step in range(taken + 1, self._steps + 1):
                slot = step % capacity
                state = self._propagate(state, *inputs[slot])
                after[slot] = state
            self.state = state
        self._after[self._steps % self._capacity] = self.state
        self._publish()

    def _publish(self) -> None:
        self.estimate = self.state[:3]

    @property
    def pose(self) -> np.ndarray:
        """The estimate as a new (3,) array."""
        return np.array(self.estimate)

    @property
    def covariance(self) -> np.ndarray:
        """P11, P12, P13, P22, P23, P33 of the estimate's covariance as a new (6,) array."""
        return np.array(self.state[3:])


class HeldFix:
    """The latest fix as the pose, held until the next; velocity from the last two fixes.

    Attributes
    ----------
    estimate : (x, y, theta) of the last fix received; rate : its change since the fix before, per
        second of the fixes' time stamps (zero until two have arrived).
    """

    def __init__(self):
        self.estimate = self.rate = (0.0, 0.0, 0.0)
        self._last: tuple[float, float, float, float] | None = None

    @property
    def pose(self) -> np.ndarray:
        """The estimate as a new (3,) array."""
        return np.array(self.estimate)

    @property
    def velocity(self) -> np.ndarray:
        """The rate as a new (3,) array."""
        return np.array(self.rate)

    def reset(self, pose: np.ndarray) -> None:
        """Hold ``pose`` (the known start) until the first fix arrives."""
        self.estimate = tuple(float(v) for v in pose)
        self.rate = (0.0, 0.0, 0.0)
        self._last = None

    def correct(self, x: float, y: float, theta: float, stamp: float) -> None:
        """Receive a fix taken at time ``stamp`` [s]."""
        if self._last is not None and stamp > self._last[3]:
            px, py, ptheta, pstamp = self._last
            span = stamp - pstamp
            self.rate = ((x - px) / span, (y - py) / span, _wrap(theta - ptheta) / span)
        self._last = (x, y, theta, stamp)
        self.estimate = (x, y, theta)
