"""Compiled kernels for the batch paths, with the optional extra ``[jit]`` (numba).

A batch step over N cells in numpy pays about 0.5-1 us per numpy call whatever N is (docs/speed.md),
and a step makes a few hundred calls; a kernel does the same arithmetic in one compiled call. A kernel
is a plain Python function over numpy arrays and floats, written in the same order of operations as
the numpy code beside it, and compiled without fastmath: no reassociation and no FMA contraction, and
``math``'s functions are libm's, so its results equal the numpy path bit for bit (each kernel's tests
say so with ``==``). Without numba, or with ``WMR_MJ_JIT=0`` in the environment, or inside
``numpy_only()``, ``chosen`` gives None and the caller keeps its numpy path.

Choose at construction (``self._kernel = compiled.chosen(_step_kernel)``), not per step: the choice
then costs a step nothing, and a test builds the same object twice, once in ``numpy_only()``.
"""
from __future__ import annotations

import contextlib
import os
from typing import Callable, Iterator

try:
    import numba
except ImportError:  # the [jit] extra is not installed: every caller runs its numpy path
    numba = None

AVAILABLE = numba is not None
_active = AVAILABLE and os.environ.get("WMR_MJ_JIT", "1") != "0"


def kernel(function: Callable) -> Callable | None:
    """Compile ``function`` lazily as a kernel (numba ``njit``, no fastmath, cached on disk), or None
    without numba. Use as a decorator on a module-level function."""
    if numba is None:
        return None
    # error_model "numpy": a division by zero gives inf or nan as numpy's does, instead of raising.
    return numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")(function)


def chosen(compiled: Callable | None) -> Callable | None:
    """``compiled`` where kernels are on (numba installed, ``WMR_MJ_JIT`` not 0, not inside
    ``numpy_only``), else None: the caller's numpy path."""
    return compiled if _active else None


def active() -> bool:
    """True where ``chosen`` gives kernels."""
    return _active


@contextlib.contextmanager
def numpy_only() -> Iterator[None]:
    """Objects built inside this block choose their numpy paths (the reference a kernel's test holds
    it equal to)."""
    global _active
    before = _active
    _active = False
    try:
        yield
    finally:
        _active = before


if numba is not None:
    from llvmlite import ir as _ir

    @numba.extending.intrinsic
    def fused_multiply_add(typingctx, a, b, c):
        """a b + c rounded once (LLVM's fma: the instruction, or libm's fma without one), inside a kernel:
        the sums of OpenBLAS's dgemm microkernels are chains of these, which a plain a * b + c (rounded
        twice, never contracted here) does not reproduce."""
        double = numba.types.float64
        signature = double(double, double, double)

        def codegen(context, builder, sig, args):
            llvm_double = _ir.DoubleType()
            function = builder.module.declare_intrinsic(
                "llvm.fma", [llvm_double], _ir.FunctionType(llvm_double, [llvm_double] * 3))
            return builder.call(function, [context.cast(builder, v, t, double)
                                           for v, t in zip(args, sig.args)])
        return signature, codegen
else:
    fused_multiply_add = None
