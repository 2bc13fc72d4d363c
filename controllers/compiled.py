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
import inspect
import os
from typing import Callable, Iterator

try:
    import numba
    import numba.extending
except ImportError:  # the [jit] extra is not installed: every caller runs its numpy path
    numba = None

AVAILABLE = numba is not None
_active = AVAILABLE and os.environ.get("WMR_MJ_JIT", "1") != "0"


# The source files of the shared functions (``shared``) and the kernels' own functions: numba stamps a
# cached kernel with its own file only, so a kernel calling a shared function of another module would
# keep its old bits after that module changed. The kernels' cache stamp covers every shared file.
_shared_files: set[str] = set()
_kernel_functions: set = set()


def _source_stamps() -> tuple:
    stamps = []
    for path in sorted(_shared_files):
        status = os.stat(path)
        stamps.append((path, status.st_mtime_ns, status.st_size))
    return tuple(stamps)


if numba is not None:
    import numba.core.caching

    def _stamped(locator: type) -> type:
        class KernelLocator(locator):
            @classmethod
            def from_function(cls, py_func, py_file):
                return super().from_function(py_func, py_file) if py_func in _kernel_functions else None

            def get_source_stamp(self):
                return (super().get_source_stamp(), _source_stamps())

        KernelLocator.__name__ = f"Kernel{locator.__name__}"
        return KernelLocator

    numba.core.caching.CacheImpl._locator_classes[0:0] = [
        _stamped(numba.core.caching.InTreeCacheLocator), _stamped(numba.core.caching.UserWideCacheLocator)]


def kernel(function: Callable) -> Callable | None:
    """Compile ``function`` lazily as a kernel (numba ``njit``, no fastmath, cached on disk), or None
    without numba. Use as a decorator on a module-level function."""
    if numba is None:
        return None
    _kernel_functions.add(function)
    # error_model "numpy": a division by zero gives inf or nan as numpy's does, instead of raising.
    return numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")(function)


def shared(function: Callable) -> Callable:
    """``function`` itself, also callable from kernels where numba is installed (numba's
    ``register_jitable``): pure arithmetic that a kernel and Python code share, one source for both.
    A kernel's disk cache is stamped with the files of every shared function (a change to one
    recompiles the kernels)."""
    if numba is None:
        return function
    _shared_files.add(os.path.abspath(inspect.getsourcefile(function)))
    return numba.extending.register_jitable(fastmath=False, error_model="numpy")(function)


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
