"""The robot's sensing loop: true signals in, sensor readings and an estimate out, the controller fed.

``SensingController`` wraps any controller (the ``Controller`` protocol, both ways). At every call
it reads the sensors of the scenario from the plant's true signals, advances the estimator of
``pose_source`` (``controllers.wmr.estimation``) and calls the wrapped controller with a
``Believed``: pose and velocity of the estimate, encoder angles and rates, the applied torque,
and nothing else. In every mode the wrapped controller never holds the plant's observation.

Its signals are the wrapped controller's, then ``estimated_pose`` (3) and ``estimated_velocity``
(3), what the controller read, and for the EKF ``estimate_covariance`` (6: P11 P12 P13 P22 P23 P33).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from controllers.interface import Controller, ReferenceSample, SensedSignals
from controllers.wmr.estimation import DelayedFixEkf, HeldFix, WheelOdometry
from wmr_mj.sensing.encoders import EncoderPair
from wmr_mj.sensing.fixes import FixSource
from wmr_mj.sensing.gyro import GyroSensor
from wmr_mj.sensing.section import Sensing

_NAN = math.nan


class Believed:
    """What a controller under sensing reads (``controllers.interface.SensedSignals``), and only that.

    It has no attribute through which the plant's truth could be reached: its arrays are views
    of a buffer of its own (``values``: pose, velocity, wheel angles, wheel rates, applied torque).
    """

    __slots__ = ("time", "values", "pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque")

    def __init__(self):
        self.time = 0.0
        self.values = np.zeros(12)
        values = self.values
        self.pose, self.velocity = values[0:3], values[3:6]
        self.wheel_angle, self.wheel_rate, self.applied_torque = values[6:8], values[8:10], values[10:12]


class SensingController:
    """``controller`` reading the sensors and estimator of ``sensing`` instead of the truth.

    Parameters
    ----------
    controller : the wrapped controller.
    sensing : the scenario's sensing section.
    wheel_radius, half_track : r and b the robot's software believes in [m].
    period : control period [s] (the physics step times the control period).
    """

    def __init__(self, controller: Controller, sensing: Sensing, wheel_radius: float, half_track: float,
                 period: float):
        self.inner = controller
        self.sensing = sensing
        self.name = controller.name
        self.tracking_offset = controller.tracking_offset
        self.signal_sizes = dict(controller.signal_sizes)
        self.signal_sizes.update(estimated_pose=3, estimated_velocity=3)
        source = sensing.pose_source
        if source == "ekf":
            self.signal_sizes["estimate_covariance"] = 6
        self._inner_width = sum(controller.signal_sizes.values())
        self.wheel_radius, self.half_track = wheel_radius, half_track
        self._period = period
        self._encoders = EncoderPair(sensing.encoders, period) if sensing.encoders.enabled else None
        self._gyro = GyroSensor(sensing.gyro, period) if sensing.gyro.enabled else None
        self._fixes = FixSource(sensing.fixes, period) if sensing.fixes.enabled else None
        self._use_gyro = self._gyro is not None and source in ("odometry_gyro", "ekf")
        if source in ("odometry", "odometry_gyro"):
            self._estimator = WheelOdometry(wheel_radius, half_track)
        elif source == "ekf":
            fixes = sensing.fixes
            history = int(math.ceil(fixes.latency / period - 1e-9)) + 1
            density = sensing.gyro.noise_density if self._use_gyro else 0.0
            self._estimator = DelayedFixEkf(wheel_radius, half_track, sensing.ekf, period, density, fixes.position_noise,
                                            fixes.heading_noise, history)
        elif source == "fixes":
            self._estimator = HeldFix()
        else:
            self._estimator = None
        self._held = isinstance(self._estimator, HeldFix)
        self._ekf = isinstance(self._estimator, DelayedFixEkf)
        self._predicts = self._estimator is not None and not self._held
        self._believed = Believed()
        # One write publishes what the controller reads (struct straight into the buffer's memory).
        self._believed_memory = memoryview(self._believed.values)
        self._pack_believed = struct.Struct("12d").pack_into
        self.fault = None
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Reset the wrapped controller with ``seed`` and every sensor's own stream of it."""
        self.inner.reset(seed)
        for sensor in (self._gyro, self._fixes):
            if sensor is not None:
                sensor.reset(seed)
        self._step = -1
        self._heading = 0.0
        self.fault = None

    def _start(self, sensed: SensedSignals) -> None:
        """The first call: power the encoders on, start the estimate at the known initial pose."""
        right, left = sensed.wheel_angle.tolist()
        if self._encoders is not None:
            self._encoders.reset(right, left)
            right, left = self._encoders.angle_right, self._encoders.angle_left
        estimator = self._estimator
        if self._held:
            estimator.reset(sensed.pose)
        elif estimator is not None:
            estimator.reset(sensed.pose, right, left)
        self._heading = float(sensed.pose[2])

    def __call__(self, t: float, sensed: SensedSignals, reference: ReferenceSample) -> np.ndarray:
        """Read the sensors, advance the estimate, and return the wrapped controller's torque.

        The velocity of an odometry or EKF estimate is the encoders' (no-slip) speed and yaw rate
        along the estimated heading, also with a gyro: a gyro read every period is dominated by its
        white noise (0.032 rad/s per 1 ms sample at 1e-3 rad/s/sqrt(Hz)), which the tracking layer
        would turn into e' noise of L times that; the gyro serves the heading.
        """
        self._step += 1
        step = self._step
        if step == 0:
            self._start(sensed)
        encoders, gyro, estimator = self._encoders, self._gyro, self._estimator
        x, y, theta = sensed.pose.tolist()
        if encoders is not None:
            if step:
                angle_r, angle_l = sensed.wheel_angle.tolist()
                encoders.read(angle_r, angle_l)
            angle_r, angle_l = encoders.angle_right, encoders.angle_left
            rate_r, rate_l = encoders.rate_right, encoders.rate_left
        else:
            angle_r, angle_l = sensed.wheel_angle.tolist()
            rate_r, rate_l = sensed.wheel_rate.tolist()
        increment = _NAN
        if gyro is not None and step:
            gyro.read(theta - self._heading)
            if self._use_gyro:
                increment = gyro.increment
        self._heading = theta
        if step and self._predicts:
            estimator.predict(angle_r, angle_l, increment)
        fixes = self._fixes
        if fixes is not None:
            fixes.poll(step, x, y, theta)
            if self._held:
                for fix_x, fix_y, fix_theta, taken, _ in fixes.arrived:
                    estimator.correct(fix_x, fix_y, fix_theta, taken)
            elif self._ekf:
                for fix_x, fix_y, fix_theta, _, taken_step in fixes.arrived:
                    estimator.correct(fix_x, fix_y, fix_theta, step - taken_step)
        if estimator is None:
            pose_x, pose_y, pose_theta = x, y, theta
            vx, vy, w = sensed.velocity.tolist()
        elif self._held:
            (pose_x, pose_y, pose_theta), (vx, vy, w) = estimator.estimate, estimator.rate
        else:
            pose_x, pose_y, pose_theta = estimator.estimate
            r, b = self.wheel_radius, self.half_track
            speed = 0.5 * r * (rate_r + rate_l)
            vx, vy, w = speed * math.cos(pose_theta), speed * math.sin(pose_theta), 0.5 * r / b * (rate_r - rate_l)
        tau_r, tau_l = sensed.applied_torque.tolist()
        believed = self._believed
        believed.time = sensed.time
        self._pack_believed(self._believed_memory, 0, pose_x, pose_y, pose_theta, vx, vy, w, angle_r, angle_l,
                            rate_r, rate_l, tau_r, tau_l)
        torque = self.inner(t, believed, reference)
        self.fault = self.inner.fault
        return torque

    def write_signals(self, out: np.ndarray) -> None:
        """The wrapped controller's signals, then the estimate it read (and the EKF's covariance)."""
        self.inner.write_signals(out)
        i = self._inner_width
        out[i:i + 6] = self._believed.values[:6]
        if self._ekf:
            out[i + 6:i + 12] = self._estimator.state[3:]
