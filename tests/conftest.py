"""Test configuration: float64 and strict dtype promotion everywhere, as diffrax's tests do.

Tests marked ``@pytest.mark.slow`` (full-size reproductions) run only with ``JAXCTL_SLOW=1``
(``make test-slow``); ``make test`` skips them.
"""

import os

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")


#: Notebooks in the slow tier: each runs a study that ``tests/studies`` already runs at the same
#: quick sizes (about 100 s each).
SLOW_NOTEBOOKS = {"pso_lqr.ipynb", "mrmrac_plasma_spray.ipynb", "gas_sweetening.ipynb", "teg_minplus.ipynb"}


@pytest.fixture(autouse=True, scope="module")
def _free_compiled_code():
    """Drop JAX's compiled executables after each test module.

    Each XLA:CPU executable keeps ~6 memory mappings of JIT code; the module-level jitted kernels keep
    one executable per shape and static argument. Without this, the whole suite in one process grew
    towards Linux's limit of 65,530 mappings per process (``vm.max_map_count``; 23,700 after 128 of
    447 tests), and with linear MPC's tests added a compilation late in the run segfaulted inside XLA.
    The same crash follows from a limit lowered to 4,000 (LLVM: "Cannot allocate memory"). With it,
    the peak is ~9,500.
    """
    yield
    jax.clear_caches()


@pytest.hookimpl(tryfirst=True)  # mark the notebooks before ``-m slow`` selects
def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SLOW_NOTEBOOKS:
            item.add_marker(pytest.mark.slow)
    if os.environ.get("JAXCTL_SLOW"):
        return
    skip = pytest.mark.skip(reason="slow tier: run with JAXCTL_SLOW=1 (make test-slow)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
