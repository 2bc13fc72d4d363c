"""controllers.cpython_hypot: the kernel's hypot is this interpreter's math.hypot bit for bit."""
import math
import sys

import numpy as np
import pytest

from controllers import compiled, cpython_hypot
from test_compiled import needs_numba


_hypot = cpython_hypot.hypot  # a kernel calls a kernel by a module-level name


def _each_hypot(x, y, out):
    for i in range(x.shape[0]):
        out[i] = _hypot(x[i], y[i])


_EACH = compiled.kernel(_each_hypot)


def arguments() -> tuple[np.ndarray, np.ndarray]:
    """~500,000 pairs in both orders: slides of a friction law (small, near-equal, one of them zero), random magnitudes over the
    whole exponent range, huge ratios, subnormals, the extremes and the non-finite values with everything."""
    rng = np.random.default_rng(20)
    n = 100_000
    slides = rng.normal(scale=0.01, size=(2, n))
    slides[1, : n // 10] = 0.0
    near = rng.uniform(0.5, 2.0, size=n)
    near_equal = np.array([near, near * (1.0 + rng.integers(-8, 9, size=n) * 2.0 ** -52)])
    wide = rng.choice([-1.0, 1.0], size=(2, n)) * 2.0 ** rng.uniform(-1074, 1024, size=(2, n))
    ratios = np.array([rng.uniform(1.0, 2.0, size=n), rng.uniform(1.0, 2.0, size=n) * 2.0 ** rng.integers(-80, 80, n)])
    tiny = rng.uniform(-1.0, 1.0, size=(2, n)) * 2.0 ** rng.integers(-1074, -1000, size=(2, n))
    special = np.array([0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308,
                        1.7976931348623157e308, -1.7976931348623157e308, 1.0, -1.0, 3.0, 4.0, 1e-300, 1e300,
                        math.inf, -math.inf, math.nan])
    grid = np.array(np.meshgrid(special, special)).reshape(2, -1)
    x, y = np.concatenate([slides, near_equal, wide, ratios, tiny, grid], axis=1)
    return np.concatenate([x, y]), np.concatenate([y, x])  # both orders


@pytest.mark.skipif(not cpython_hypot.MATCHES_THIS_PYTHON, reason=f"CPython {sys.version_info[:2]}'s hypot is another algorithm")
def test_the_transcription_is_math_hypot_in_python():
    x, y = arguments()
    x, y = x[::50].tolist(), y[::50].tolist()
    expected = list(map(math.hypot, x, y))
    assert np.array_equal(np.array(list(map(cpython_hypot._python_hypot, x, y))), np.array(expected), equal_nan=True)


@needs_numba
@pytest.mark.skipif(not cpython_hypot.MATCHES_THIS_PYTHON, reason=f"CPython {sys.version_info[:2]}'s hypot is another algorithm")
def test_the_kernel_hypot_is_math_hypot_bit_for_bit_where_libm_differs():
    x, y = arguments()
    expected = np.fromiter(map(math.hypot, x.tolist(), y.tolist()), float, x.size)
    out = np.empty_like(x)
    _EACH(x, y, out)
    assert np.array_equal(out.view(np.int64)[~np.isnan(expected)], expected.view(np.int64)[~np.isnan(expected)])
    assert np.array_equal(np.isnan(out), np.isnan(expected))
    assert np.any(np.isinf(expected)) and np.any(expected == 0.0) and np.any((expected > 0.0) & (expected < 1e-308))
    # the reason for it: numpy's (libm's) hypot rounds differently on some of these
    with np.errstate(over="ignore"):
        assert np.count_nonzero(np.hypot(x, y) != expected) > 100
