"""Compiled kernels for the batch paths, with the optional extra ``[jit]`` (numba).

A batch step over N cells in numpy pays about 0.5-1 us per numpy call whatever N is (docs/speed.md),
and a step makes a few hundred calls; a kernel does the same arithmetic in one compiled call. A kernel
is a plain Python function over numpy arrays and floats, written in the same order of operations as
the numpy code beside it, and compiled without fastmath: no reassociation and no FMA contraction, and
``math``'s functions are libm's, so its results equal the numpy path bit for bit (each kernel's tests
say so with ``==``). Without numba, or with ``WMR_MJ_JIT=0`` in the environment, or inside
``numpy_only()``, ``chosen`` gives None and the caller keeps its numpy path.

A kernel calls another kernel (or ``fused_multiply_add``) by a module-level name bound to it
(``_hypot = cpython_hypot.hypot``), not as a module's attribute: the name is what is swapped for the
compiled one when the caller compiles.

Choose at construction (``self._kernel = compiled.chosen(_step_kernel)``), not per step: the choice
then costs a step nothing, and a test builds the same object twice, once in ``numpy_only()``.
"""
from __future__ import annotations

import contextlib
import importlib.util
import inspect
import os
import types
from typing import Callable, Iterator

# Whether numba is installed, without importing it: the import costs ~0.4 s (more on a loaded
# machine), paid only by a process that builds an object with a kernel.
AVAILABLE = importlib.util.find_spec("numba") is not None
_active = AVAILABLE and os.environ.get("WMR_MJ_JIT", "1") != "0"


class _Lazy:
    """A numba object built at its first use: its builder is called once, after numba is imported."""

    __slots__ = ("_build", "_built")

    def __init__(self, build: Callable) -> None:
        self._build = build
        self._built = None

    def compiled(self):
        if self._built is None:
            self._built = self._build()
        return self._built


class Kernel(_Lazy):
    """A function to compile with numba at its first use (``chosen`` or a call)."""

    __slots__ = ("function",)

    def __init__(self, function: Callable) -> None:
        super().__init__(self._compile)
        self.function = function

    def _compile(self) -> Callable:
        import numba
        # A kernel that calls another kernel (or the fma) sees that one's numba object in its place.
        function = self.function
        names = {name: value.compiled() for name, value in function.__globals__.items()
                 if isinstance(value, _Lazy) and name in function.__code__.co_names}
        if names:
            function = types.FunctionType(function.__code__, {**function.__globals__, **names},
                                          function.__name__, function.__defaults__, function.__closure__)
        _prepare_numba()
        _dependencies[function] = tuple(sorted(_source_files(self.function, set())))
        # No fastmath: IEEE order, no FMA contraction. error_model "numpy": a division by zero gives
        # inf or nan as numpy's does, instead of raising. cache: compiled once per machine (_prepare_numba).
        return numba.njit(cache=True, fastmath=False, nogil=True, error_model="numpy")(function)

    def __call__(self, *args):
        return self.compiled()(*args)


# Functions a kernel and Python code share (``shared``), and for each function handed to numba the
# source files whose change must recompile it: numba stamps a cached kernel with its own file only, so
# a kernel calling a kernel or shared function of another module would keep its old bits after that
# module changed. The files are the kernel's calls followed transitively (the same in every process,
# whatever it imported: a stamp that differed between processes would recompile at every start).
_shared_functions: list[Callable] = []
_registered: set = set()
_dependencies: dict = {}


def _source_files(function: Callable, seen: set) -> set:
    """The file of ``function`` and of every kernel, shared function and lazy numba object it calls."""
    files = {os.path.abspath(inspect.getsourcefile(function))}
    for name in function.__code__.co_names:
        value = function.__globals__.get(name)
        if isinstance(value, Kernel):
            value = value.function
        elif isinstance(value, _Lazy):
            files.add(os.path.abspath(__file__))
            continue
        elif not any(value is f for f in _shared_functions):
            continue
        if value not in seen:
            seen.add(value)
            files |= _source_files(value, seen)
    return files


def shared(function: Callable) -> Callable:
    """``function`` itself, also callable from kernels (registered with numba's ``register_jitable`` when
    the first kernel compiles): pure arithmetic that a kernel and Python code share, one source for
    both. The disk cache of a kernel that calls it is stamped with its file (a change to it recompiles
    that kernel)."""
    if AVAILABLE:
        _shared_functions.append(function)
    return function


def _prepare_numba() -> None:
    """Register the shared functions with numba and, once, the kernels' cache locators."""
    import numba.core.caching
    import numba.extending

    for function in _shared_functions:
        if function not in _registered:
            numba.extending.register_jitable(fastmath=False, error_model="numpy")(function)
            _registered.add(function)
    locators = numba.core.caching.CacheImpl._locator_classes
    if getattr(locators[0], "stamps_shared_files", False):
        return

    def stamped(locator: type) -> type:
        class KernelLocator(locator):
            stamps_shared_files = True

            @classmethod
            def from_function(cls, py_func, py_file):
                files = _dependencies.get(py_func)
                located = None if files is None else super().from_function(py_func, py_file)
                if located is not None:
                    located.dependency_files = files
                return located

            def get_source_stamp(self):
                stamps = tuple((path, os.stat(path).st_mtime_ns, os.stat(path).st_size) for path in self.dependency_files)
                return (super().get_source_stamp(), stamps)

        KernelLocator.__name__ = f"Kernel{locator.__name__}"
        return KernelLocator

    # NUMBA_CACHE_DIR, else the user's cache (~/.cache/numba): never the installation's folders, which a
    # run must leave as they were (tests/test_run_contract.py); in the source tree only where neither is writable.
    caching = numba.core.caching
    locators[0:0] = [stamped(caching.UserProvidedCacheLocator), stamped(caching.UserWideCacheLocator),
                     stamped(caching.InTreeCacheLocator)]


def kernel(function: Callable) -> Kernel | None:
    """``function`` as a kernel (numba ``njit``, no fastmath, cached on disk, compiled lazily), or None
    without numba. Use as a decorator on a module-level function."""
    return Kernel(function) if AVAILABLE else None


def chosen(compiled: Kernel | None) -> Callable | None:
    """The compiled ``compiled`` where kernels are on (numba installed, ``WMR_MJ_JIT`` not 0, not
    inside ``numpy_only``), else None: the caller's numpy path."""
    return compiled.compiled() if _active and compiled is not None else None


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


def _fused_multiply_add():
    import numba
    from llvmlite import ir

    @numba.extending.intrinsic
    def fused_multiply_add(typingctx, a, b, c):
        double = numba.types.float64

        def codegen(context, builder, sig, args):
            llvm_double = ir.DoubleType()
            function = builder.module.declare_intrinsic(
                "llvm.fma", [llvm_double], ir.FunctionType(llvm_double, [llvm_double] * 3))
            return builder.call(function, [context.cast(builder, v, t, double) for v, t in zip(args, sig.args)])
        return double(double, double, double), codegen
    return fused_multiply_add


# a b + c rounded once (LLVM's fma: the instruction, or libm's fma without one), inside a kernel (bind it
# to a module-level name there): the sums of OpenBLAS's dgemm microkernels are chains of these, which a
# plain a * b + c (rounded twice, never contracted here) does not reproduce.
fused_multiply_add = _Lazy(_fused_multiply_add) if AVAILABLE else None
