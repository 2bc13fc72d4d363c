"""Estimators of the robot's software (controllers.wmr.estimation) on known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.wmr.estimation import DelayedFixEkf, EkfSettings, HeldFix, WheelOdometry

R, B = 0.15, 0.3


def test_odometry_follows_a_constant_curvature_arc_exactly():
    """Wheels at 4 and 2 rad/s: a circle of radius b (nu_R + nu_L)/(nu_R - nu_L) = 0.9 m about (0, 0.9)."""
    odometry = WheelOdometry(R, B)
    odometry.reset(np.zeros(3), 0.0, 0.0)
    h, steps = 0.01, 500
    for k in range(1, steps + 1):
        odometry.predict(4.0 * h * k, 2.0 * h * k, math.nan)
    w = 0.5 * 0.15 / 0.3 * 2.0  # yaw rate r (nu_R - nu_L) / (2b)
    t = h * steps
    expected = (0.9 * math.sin(w * t), 0.9 - 0.9 * math.cos(w * t), w * t)
    assert np.allclose(odometry.pose, expected, atol=1e-12)


def test_odometry_takes_the_gyro_heading_when_given():
    odometry = WheelOdometry(R, B)
    odometry.reset(np.zeros(3), 0.0, 0.0)
    odometry.predict(1.0, 1.0, 0.2)  # straight wheels, a gyro that says the robot turned 0.2 rad
    assert odometry.pose[2] == pytest.approx(0.2)
    assert np.hypot(*odometry.pose[:2]) == pytest.approx(0.15 * math.sin(0.1) / 0.1)


def _ekf(latency_compensation=True, history=20):
    settings = EkfSettings(distance_noise=1e-3, lateral_noise=1e-3, latency_compensation=latency_compensation)
    ekf = DelayedFixEkf(R, B, settings, 0.001, 1e-3, 0.005, 0.01, history)
    ekf.reset(np.array([0.0, 0.0, 0.3]), 0.0, 0.0)
    return ekf


def _drive(ekf, steps, start=0):
    for k in range(start + 1, start + steps + 1):
        ekf.predict(0.007 * k, 0.006 * k, 1e-4)


def test_a_late_fix_replayed_equals_the_same_fix_on_time():
    on_time, late = _ekf(), _ekf()
    _drive(on_time, 30)
    on_time.correct(0.05, 0.03, 0.31, 0)
    _drive(on_time, 12, start=30)
    _drive(late, 42)
    late.correct(0.05, 0.03, 0.31, 12)
    assert np.allclose(late.pose, on_time.pose, rtol=0, atol=1e-14)
    assert np.allclose(late.covariance, on_time.covariance, rtol=0, atol=1e-18)


def test_without_latency_compensation_the_late_fix_lands_on_the_current_state():
    on_time, late = _ekf(), _ekf(latency_compensation=False)
    _drive(on_time, 30)
    on_time.correct(0.05, 0.03, 0.31, 0)
    _drive(on_time, 12, start=30)
    _drive(late, 42)
    late.correct(0.05, 0.03, 0.31, 12)
    assert not np.allclose(late.pose, on_time.pose, atol=1e-6)


def test_a_fix_older_than_the_history_is_dropped_and_counted():
    ekf = _ekf(history=5)
    _drive(ekf, 10)
    before = ekf.pose.copy()
    ekf.correct(1.0, 1.0, 0.0, 8)
    assert ekf.late_fixes == 1 and np.array_equal(ekf.pose, before)


def test_the_update_is_the_kalman_update():
    """One fix on a known covariance: x+ = x + P (P + R)^-1 (z - x), P+ = P - P (P + R)^-1 P."""
    ekf = _ekf()
    _drive(ekf, 200)
    p11, p12, p13, p22, p23, p33 = ekf.covariance
    p = np.array([[p11, p12, p13], [p12, p22, p23], [p13, p23, p33]])
    x = ekf.pose.copy()
    z = x + np.array([0.004, -0.002, 0.01])
    ekf.correct(*z, 0)
    gain = p @ np.linalg.inv(p + np.diag([0.005**2, 0.005**2, 0.01**2]))
    assert np.allclose(ekf.pose, x + gain @ (z - x), atol=1e-15)
    after = p - gain @ p
    assert np.allclose(ekf.covariance, after[np.triu_indices(3)], atol=1e-18)


def test_held_fix_velocity_is_the_change_between_fixes():
    held = HeldFix()
    held.reset(np.zeros(3))
    held.correct(1.0, 2.0, 0.1, 0.0)
    held.correct(1.2, 2.1, 0.15, 0.1)
    assert np.allclose(held.pose, (1.2, 2.1, 0.15))
    assert np.allclose(held.velocity, (2.0, 1.0, 0.5))


def test_settings_reject_negative_noise():
    with pytest.raises(ValueError, match="distance_noise"):
        EkfSettings(distance_noise=-1.0)
