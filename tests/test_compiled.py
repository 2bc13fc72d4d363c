"""controllers.compiled: kernels keep numpy's bits, and the numpy path can always be chosen."""
import math
import os

import numpy as np
import pytest

from controllers import compiled

# CI sets WMR_MJ_REQUIRE_EXTRAS=...,jit (.ci/run): there the kernels' equality tests must run, not skip.
REQUIRED = "jit" in os.environ.get("WMR_MJ_REQUIRE_EXTRAS", "").split(",")
needs_numba = pytest.mark.skipif(not compiled.AVAILABLE and not REQUIRED, reason="extra [jit] (numba) not installed")


def test_the_extra_is_installed_where_ci_requires_it():
    if REQUIRED:
        assert compiled.AVAILABLE, "WMR_MJ_REQUIRE_EXTRAS names jit but numba is not importable (pip install '.[jit]')"


def _multiply_add_and_turn(a, b, c, out):
    for i in range(a.shape[0]):
        out[0, i] = a[i] * b[i] + c[i]
        out[1, i] = math.atan2(math.sin(a[i]), math.cos(b[i]))
        out[2, i] = math.sqrt(abs(c[i])) / (1.0 + a[i] * a[i])


_KERNEL = compiled.kernel(_multiply_add_and_turn)


@needs_numba
def test_a_kernel_gives_numpys_bits_no_fused_multiply_add():
    rng = np.random.default_rng(3)
    a, b, c = rng.normal(size=(3, 50_000)) * np.array([[1e3], [1e-3], [1.0]])
    out = np.empty((3, a.size))
    _KERNEL(a, b, c, out)   # the kernel itself: WMR_MJ_JIT=0 switches the callers, not this test
    assert np.array_equal(out[0], a * b + c)  # a contracted a*b+c rounds once and differs here
    assert np.array_equal(out[1], np.arctan2(np.sin(a), np.cos(b)))
    assert np.array_equal(out[2], np.sqrt(np.abs(c)) / (1.0 + a * a))


def test_numpy_only_chooses_no_kernel_and_restores_the_choice():
    before = compiled.active()
    with compiled.numpy_only():
        assert compiled.chosen(_KERNEL) is None and not compiled.active()
    assert compiled.active() == before
    assert (compiled.chosen(_KERNEL) is not None) == (before and _KERNEL is not None)


def test_numba_is_imported_only_by_a_kernels_first_use():
    import subprocess, sys
    code = "import sys, controllers.compiled, controllers.wmr.batch; print('numba' in sys.modules)"
    assert subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True).stdout.strip() == 'False'


@needs_numba
def test_a_cached_kernel_recompiles_when_a_kernel_it_calls_changes_in_another_file(tmp_path):
    import subprocess
    import sys
    import time
    inner = tmp_path / "inner_kernels.py"
    (tmp_path / "outer_kernels.py").write_text(
        "from controllers import compiled\nfrom inner_kernels import scaled\n\n\n"
        "def _twice_scaled(x):\n    return 2.0 * scaled(x)\n\n\ntwice_scaled = compiled.kernel(_twice_scaled)\n")
    run = [sys.executable, "-c", "import outer_kernels; print(outer_kernels.twice_scaled(1.5))"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.getcwd()]),
           "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    answers = []
    for factor in (3.0, 5.0, None):  # None: run again unchanged
        if factor is not None:
            inner.write_text(f"from controllers import compiled\n\n\ndef _scaled(x):\n    return {factor} * x\n\n\n"
                             "scaled = compiled.kernel(_scaled)\n")
            time.sleep(0.01)  # a new modification time even on a coarse clock
        answers.append(subprocess.run(run, capture_output=True, text=True, check=True, env=env).stdout.strip())
    assert answers == ["9.0", "15.0", "15.0"]  # the third from the cache of the second
    assert list((tmp_path / "cache").rglob("outer_kernels*.nbi"))  # NUMBA_CACHE_DIR, not beside the source
    assert not list(tmp_path.glob("__pycache__/*.nb*"))
