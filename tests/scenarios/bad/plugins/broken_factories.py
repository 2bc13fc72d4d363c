"""Factories that break the plug-in contract, one way each (tests/scenarios/bad/plugin_*.yaml)."""

import numpy as np

NOT_CALLABLE = 42


class Fine:
    name = "fine"
    tracking_offset = 0.0
    signal_sizes = {"torque": 2}
    fault = None

    def __init__(self, torque=(0.0, 0.0)):
        self.torque = np.array(torque, dtype=float)

    def reset(self, seed):
        pass

    def __call__(self, t, sensed, reference):
        return self.torque

    def write_signals(self, out):
        out[:2] = self.torque[:2]


def returns_a_dict(context):
    return {"name": "not a controller"}


def raises(context):
    raise RuntimeError("gain matrix not positive definite")


def nan_torque(context):
    return Fine((float("nan"), 0.0))


def three_torques(context):
    return Fine((0.0, 0.0, 0.0))


class WithoutWriteSignals:
    name = "incomplete"
    tracking_offset = 0.0
    signal_sizes = {}
    fault = None

    def reset(self, seed):
        pass

    def __call__(self, t, sensed, reference):
        return np.zeros(2)


def incomplete(context):
    return WithoutWriteSignals()


def exits(context):
    raise SystemExit(3)  # as sys.exit(3): a plug-in's exit is its failure, never the command's status


class ComplexTorque(Fine):
    def __call__(self, t, sensed, reference):
        return np.array([0.3 + 1j, 0.3])  # numpy would drop the imaginary part with a warning


def complex_torque(context):
    return ComplexTorque()


class ExitsWhenCalled(Fine):
    def __call__(self, t, sensed, reference):
        raise SystemExit(0)


def exits_when_called(context):
    return ExitsWhenCalled()
