"""The hand-over supervisor (controllers.supervision) on scripted windows: each threshold can hold it back."""

import math

import numpy as np
import pytest

from controllers.supervision import BEHAVIOUR, FALLBACK, LEARNED, MODES, HandOverSupervisor

WEIGHTS = np.ones(9)


def supervisor(**options):
    return HandOverSupervisor(lambda x: float(x[0]), **options)


def settle(sup, windows, error=0.01, accepted=True, weights=WEIGHTS, positive_definite=True, start=0.0):
    """``windows`` windows of 0.2 s, each with one step at ``error``; returns the time after them."""
    time = start
    for _ in range(windows):
        time += 0.2
        sup.observe(np.array([error]))
        sup.window_closed(time, accepted, weights, positive_definite)
    return time


def test_hands_over_after_n_settled_windows_only():
    sup = supervisor()
    assert MODES[sup.mode] == "behaviour" and math.isnan(sup.handover_time)
    time = settle(sup, 10)
    assert sup.mode == BEHAVIOUR       # N + 1 snapshots are needed to compare weights N windows apart
    settle(sup, 1, start=time)
    assert sup.mode == LEARNED and sup.handover_time == pytest.approx(2.2)


@pytest.mark.parametrize("spoiler", ["rejected", "moving", "not_positive_definite", "error"])
def test_each_condition_holds_the_hand_over_back(spoiler):
    sup = supervisor()
    time = settle(sup, 5)
    if spoiler == "rejected":
        time = settle(sup, 1, accepted=False, start=time)
    elif spoiler == "error":
        time = settle(sup, 1, error=0.06, start=time)
    elif spoiler == "moving":
        time = settle(sup, 1, weights=1.03 * WEIGHTS, start=time)
    if spoiler == "not_positive_definite":
        settle(sup, 20, positive_definite=False, start=time)
        assert sup.mode == BEHAVIOUR
        return
    weights = 1.03 * WEIGHTS if spoiler == "moving" else WEIGHTS
    time = settle(sup, 9, weights=weights, start=time)
    assert sup.mode == BEHAVIOUR, "handed over with a spoilt window among the last 10"
    settle(sup, 1, weights=weights, start=time)
    assert sup.mode == LEARNED


def test_falls_back_when_the_error_bound_is_crossed_and_hands_over_again():
    sup = supervisor()
    time = settle(sup, 11)
    assert sup.mode == LEARNED
    sup.observe(np.array([0.29]))
    assert sup.mode == LEARNED
    sup.observe(np.array([0.31]))
    assert sup.mode == FALLBACK and sup.fallback_count == 1
    time = settle(sup, 10, start=time)
    assert sup.mode == FALLBACK
    settle(sup, 1, start=time)
    assert sup.mode == LEARNED and sup.handover_time == pytest.approx(2.2) and sup.fallback_count == 1


def test_thresholds_are_checked():
    with pytest.raises(ValueError, match="fallback_error"):
        supervisor(handover_error=0.3, fallback_error=0.2)
    with pytest.raises(ValueError, match="windows"):
        supervisor(windows=0)
    with pytest.raises(ValueError, match="actor_tolerance"):
        supervisor(actor_tolerance=0.0)
