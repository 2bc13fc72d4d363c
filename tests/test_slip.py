"""Slip sources: each sampled acceleration is the derivative of the sampled velocity and the lateral
displacement its integral from 0; recorded series are interpolated through their samples."""

import math

import numpy as np
import pytest

from wmr_mj.plants.slip import ZERO_SLIP, NoSlip, PrescribedSlip, RateProfile, ReplayedSlip


def check_consistent(source, times: np.ndarray, step: float = 1e-6, tolerance: float = 1e-6) -> None:
    """Central differences of the rates match the accelerations; of delta match delta'."""
    for t in times:
        before, after, here = source.sample(t - step), source.sample(t + step), source.sample(t)
        for rate, accel in ((0, 3), (1, 4), (2, 5)):
            assert (after[rate] - before[rate]) / (2 * step) == pytest.approx(here[accel], abs=tolerance)
        assert (after.delta - before.delta) / (2 * step) == pytest.approx(here.delta_rate, abs=tolerance)


def test_no_slip_is_zero():
    assert NoSlip().sample(3.7) == ZERO_SLIP


def test_prescribed_profiles_are_consistent_and_start_at_zero_displacement():
    source = PrescribedSlip(RateProfile(0.1, 0.05, 2.0), RateProfile(-0.02), RateProfile(0.03, 0.02, 0.7, 0.4))
    check_consistent(source, np.linspace(0.1, 3.0, 13))
    assert source.sample(0.0).delta == 0.0
    t = 1.3
    assert source.sample(t).mu_rate_right == pytest.approx(0.1 + 0.05 * math.sin(2 * math.pi * 2.0 * t), rel=1e-14)
    assert source.sample(t).mu_accel_left == 0.0


def test_constant_phase_profile_integrates_its_constant_value():
    lateral = RateProfile(mean=0.01, amplitude=0.02, frequency=0.0, phase=math.pi / 2)
    assert PrescribedSlip(lateral=lateral).sample(2.0).delta == pytest.approx(0.06, rel=1e-14)


@pytest.mark.parametrize("kwargs", [{"mean": math.nan}, {"amplitude": math.inf}, {"frequency": -1.0}, {"phase": math.nan}])
def test_bad_profile_raises(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        RateProfile(**kwargs)


def recorded(n: int = 400, dt: float = 0.005, start: float = 0.005):
    t = start + dt * np.arange(n)
    longitudinal = np.c_[0.2 * np.sin(3 * t), 0.1 * np.cos(2 * t) - 0.05]
    lateral = 0.03 * np.sin(1.5 * t) + 0.01
    return t, longitudinal, lateral


def test_replay_passes_through_the_samples():
    t, longitudinal, lateral = recorded()
    source = ReplayedSlip(t, longitudinal, lateral)
    for k in (0, 1, 57, 200, len(t) - 1):
        sample = source.sample(t[k])
        assert sample[0:2] == pytest.approx(tuple(longitudinal[k]), abs=1e-15)
        assert sample.delta_rate == pytest.approx(lateral[k], abs=1e-15)


def test_replay_is_c1_and_consistent_between_and_at_the_samples():
    t, longitudinal, lateral = recorded()
    source = ReplayedSlip(t, longitudinal, lateral)
    # Midpoints and the knots themselves: the acceleration is continuous across a knot.
    check_consistent(source, np.r_[t[5:300:37], (t[10:300:41] + t[11:301:41]) / 2])
    knot = t[123]
    left, right = source.sample(knot - 1e-12), source.sample(knot + 1e-12)
    assert left.mu_accel_right == pytest.approx(right.mu_accel_right, abs=1e-8)


def test_replay_follows_a_smooth_signal_closely():
    t, longitudinal, lateral = recorded()
    source = ReplayedSlip(t, longitudinal, lateral)
    s = 0.5 * (t[100] + t[101])
    sample = source.sample(s)
    assert sample.mu_rate_right == pytest.approx(0.2 * math.sin(3 * s), abs=1e-7)
    assert sample.mu_accel_right == pytest.approx(0.6 * math.cos(3 * s), abs=1e-4)


def test_replay_displacement_is_the_integral_from_time_zero():
    t, longitudinal, lateral = recorded()
    source = ReplayedSlip(t, longitudinal, lateral)
    assert source.sample(0.0).delta == 0.0
    s = 1.2
    # The first sample (t = 0.005) is held back to t = 0.
    exact = 0.01 * s + 0.03 * (1 - math.cos(1.5 * s)) / 1.5
    held = lateral[0] * t[0] - (0.01 * t[0] + 0.03 * (1 - math.cos(1.5 * t[0])) / 1.5)
    assert source.sample(s).delta == pytest.approx(exact + held, abs=1e-9)


def test_replay_holds_the_end_values_outside_the_record():
    t, longitudinal, lateral = recorded()
    source = ReplayedSlip(t, longitudinal, lateral)
    late = source.sample(t[-1] + 1.0)
    assert late[0:3] == (longitudinal[-1, 0], longitudinal[-1, 1], lateral[-1])
    assert late[3:6] == (0.0, 0.0, 0.0)
    assert source.sample(t[-1] + 1.0).delta - source.sample(t[-1]).delta == pytest.approx(lateral[-1], rel=1e-12)


@pytest.mark.parametrize(
    "time, longitudinal, lateral, name",
    [
        ([0.0], [[0.0, 0.0]], [0.0], "time"),
        ([0.0, 0.0], [[0.0, 0.0]] * 2, [0.0] * 2, "time"),
        ([0.1, 0.0], [[0.0, 0.0]] * 2, [0.0] * 2, "time"),
        ([0.0, 0.1], [[0.0, 0.0]], [0.0] * 2, "longitudinal"),
        ([0.0, 0.1], [[0.0, math.nan]] * 2, [0.0] * 2, "longitudinal"),
        ([0.0, 0.1], [[0.0, 0.0]] * 2, [0.0] * 3, "lateral"),
    ],
)
def test_bad_recordings_raise(time, longitudinal, lateral, name):
    with pytest.raises(ValueError, match=name):
        ReplayedSlip(np.array(time), np.array(longitudinal), np.array(lateral))
