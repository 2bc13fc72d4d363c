"""CPython's ``math.hypot(x, y)`` bit for bit, as a function a compiled kernel can call.

CPython does not call the C library's ``hypot``: since 3.10 it computes the norm itself (``vector_norm``
in ``Modules/mathmodule.c``) with a power-of-two scaling, Veltkamp-Dekker splitting of the scaled
coordinates, a compensated (Neumaier) sum of their squares and one differential correction of the
square root. numba's ``math.hypot`` is libm's, which rounds differently in about 1 of 200 cases, so a
kernel that must equal a scalar plant calling ``math.hypot`` calls ``hypot`` here instead. This is the
3.10 and 3.11 algorithm transcribed operation for operation (C's left-to-right evaluation kept; numba
contracts no FMA); CPython 3.12 changed it (an ``fma`` product and a different compensation), so
``MATCHES_THIS_PYTHON`` says whether this interpreter's ``math.hypot`` is the one reproduced
(``tests/test_cpython_hypot.py`` holds the two equal on random, extreme, subnormal and non-finite
arguments).
"""
from __future__ import annotations

import math
import sys

from controllers import compiled

MATCHES_THIS_PYTHON = sys.version_info[:2] in ((3, 10), (3, 11))
_VELTKAMP = 134217729.0  # 2 ** 27 + 1: splits a double into two halves of 26 bits
_SMALLEST_NORMAL = 2.2250738585072014e-308


def _python_hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` of CPython 3.10-3.11 (``vector_norm`` with n = 2)."""
    a, b = abs(x), abs(y)
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if math.isnan(a) or math.isnan(b):
        return math.nan
    largest = a if a > b else b
    if largest == 0.0:
        return largest
    exponent = math.frexp(largest)[1]
    if exponent < -1023:  # a subnormal largest: ldexp(1, -exponent) would overflow, divide by it instead
        total, fraction = 1.0, 0.0
        for value in (a, b):
            value = value / largest
            value = value * value
            before = total
            total += value
            fraction += (before - total) + value
        return largest * math.sqrt(total - 1.0 + fraction)
    scale = math.ldexp(1.0, -exponent)
    total, fraction1, fraction2, fraction3 = 1.0, 0.0, 0.0, 0.0
    for value in (a, b):
        value = value * scale
        t = value * _VELTKAMP
        hi = t - (t - value)
        lo = value - hi
        value = hi * hi
        before = total
        total += value
        fraction1 += (before - total) + value
        value = 2.0 * hi * lo
        before = total
        total += value
        fraction2 += (before - total) + value
        fraction3 += lo * lo
    h = math.sqrt(total - 1.0 + (fraction1 + fraction2 + fraction3))
    t = h * _VELTKAMP
    hi = t - (t - h)
    lo = h - hi
    value = -hi * hi
    before = total
    total += value
    fraction1 += (before - total) + value
    value = -2.0 * hi * lo
    before = total
    total += value
    fraction2 += (before - total) + value
    value = -lo * lo
    before = total
    total += value
    fraction3 += (before - total) + value
    value = total - 1.0 + (fraction1 + fraction2 + fraction3)
    return (h + value / (2.0 * h)) / scale


# The compiled function kernels call (None without numba); its Python original is the reference of its test.
hypot = compiled.kernel(_python_hypot)
