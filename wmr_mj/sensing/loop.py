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

import numpy as np

from controllers.interface import Controller, ReferenceSample, SensedSignals
from controllers.wmr.estimation import DelayedFixEkf, HeldFix, WheelGeometry, WheelOdometry
from wmr_mj.sensing.encoders import EncoderPair
from wmr_mj.sensing.fixes import FixSource
from wmr_mj.sensing.gyro import GyroSensor
from wmr_mj.sensing.section import Sensing

_NAN = math.nan


class Believed:
    """What a controller under sensing reads (``controllers.interface.SensedSignals``), and only that.

    It has no attribute through which the plant's truth could be reached: its arrays are its own.
    """

    __slots__ = ("time", "pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque")

    def __init__(self):
        self.time = 0.0
        self.pose, self.velocity = np.zeros(3), np.zeros(3)
        self.wheel_angle, self.wheel_rate, self.applied_torque = np.zeros(2), np.zeros(2), np.zeros(2)


class SensingController:
    """``controller`` reading the sensors and estimator of ``sensing`` instead of the truth.

    Parameters
    ----------
    controller : the wrapped controller.
    sensing : the scenario's sensing section.
    geometry : r and b the robot's software believes in.
    period : control period [s] (the physics step times the control period).
    """

    def __init__(self, controller: Controller, sensing: Sensing, geometry: WheelGeometry, period: float):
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
        self.geometry = geometry
        self._period = period
        self._encoders = EncoderPair(sensing.encoders, period) if sensing.encoders.enabled else None
        self._gyro = GyroSensor(sensing.gyro, period) if sensing.gyro.enabled else None
        self._fixes = FixSource(sensing.fixes, period) if sensing.fixes.enabled else None
        self._use_gyro = self._gyro is not None and source in ("odometry_gyro", "ekf")
        if source in ("odometry", "odometry_gyro"):
            self._estimator = WheelOdometry(geometry)
        elif source == "ekf":
            fixes = sensing.fixes
            history = int(math.ceil(fixes.latency / period - 1e-9)) + 1
            density = sensing.gyro.noise_density if self._use_gyro else 0.0
            self._estimator = DelayedFixEkf(geometry, sensing.ekf, period, density, fixes.position_noise,
                                            fixes.heading_noise, history)
        elif source == "fixes":
            self._estimator = HeldFix()
        else:
            self._estimator = None
        self._believed = Believed()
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
        if isinstance(estimator, HeldFix):
            estimator.reset(sensed.pose)
        elif estimator is not None:
            estimator.reset(sensed.pose, right, left)
        self._heading = float(sensed.pose[2])

    def __call__(self, t: float, sensed: SensedSignals, reference: ReferenceSample) -> np.ndarray:
        """Read the sensors, advance the estimate, and return the wrapped controller's torque."""
        self._step += 1
        step = self._step
        believed = self._believed
        if step == 0:
            self._start(sensed)
        encoders, gyro, estimator = self._encoders, self._gyro, self._estimator
        wheel_angle, wheel_rate = believed.wheel_angle, believed.wheel_rate
        if encoders is not None:
            if step:
                encoders.read(float(sensed.wheel_angle[0]), float(sensed.wheel_angle[1]))
            wheel_angle[0], wheel_angle[1] = encoders.angle_right, encoders.angle_left
            wheel_rate[0], wheel_rate[1] = encoders.rate_right, encoders.rate_left
        else:
            wheel_angle[:] = sensed.wheel_angle
            wheel_rate[:] = sensed.wheel_rate
        true_heading = float(sensed.pose[2])
        increment = _NAN
        if gyro is not None and step:
            gyro.read(true_heading - self._heading)
            if self._use_gyro:
                increment = gyro.increment
        self._heading = true_heading
        if step and estimator is not None and not isinstance(estimator, HeldFix):
            estimator.predict(float(wheel_angle[0]), float(wheel_angle[1]), increment)
        fixes = self._fixes
        if fixes is not None:
            fixes.poll(step, float(sensed.pose[0]), float(sensed.pose[1]), true_heading)
            if isinstance(estimator, HeldFix):
                for x, y, theta, taken, _ in fixes.arrived:
                    estimator.correct(x, y, theta, taken)
            elif isinstance(estimator, DelayedFixEkf):
                for x, y, theta, _, taken_step in fixes.arrived:
                    estimator.correct(x, y, theta, step - taken_step)
        self._believe(sensed)
        torque = self.inner(t, believed, reference)
        self.fault = self.inner.fault
        return torque

    def _believe(self, sensed: SensedSignals) -> None:
        """Fill the pose and velocity the controller reads.

        The velocity of an odometry or EKF estimate is the encoders' (no-slip) speed and yaw rate
        along the estimated heading, also with a gyro: a gyro read every period is dominated by its
        white noise (0.032 rad/s per 1 ms sample at 1e-3 rad/s/sqrt(Hz)), which the tracking layer
        would turn into e' noise of L times that; the gyro serves the heading.
        """
        believed, estimator = self._believed, self._estimator
        believed.time = sensed.time
        believed.applied_torque[:] = sensed.applied_torque
        if estimator is None:
            believed.pose[:] = sensed.pose
            believed.velocity[:] = sensed.velocity
            return
        believed.pose[:] = estimator.pose
        if isinstance(estimator, HeldFix):
            believed.velocity[:] = estimator.velocity
            return
        r, b = self.geometry.wheel_radius, self.geometry.half_track
        rate_r, rate_l = believed.wheel_rate.tolist()
        speed = 0.5 * r * (rate_r + rate_l)
        yaw_rate = 0.5 * r / b * (rate_r - rate_l)
        theta = float(estimator.pose[2])
        velocity = believed.velocity
        velocity[0], velocity[1], velocity[2] = speed * math.cos(theta), speed * math.sin(theta), yaw_rate

    def write_signals(self, out: np.ndarray) -> None:
        """The wrapped controller's signals, then the estimate it read (and the EKF's covariance)."""
        self.inner.write_signals(out)
        i = self._inner_width
        out[i:i + 3] = self._believed.pose
        out[i + 3:i + 6] = self._believed.velocity
        if isinstance(self._estimator, DelayedFixEkf):
            out[i + 6:i + 12] = self._estimator.covariance
