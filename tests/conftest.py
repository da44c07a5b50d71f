"""Test configuration: float64 and strict dtype promotion everywhere, as diffrax's tests do."""

import jax
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")


@pytest.fixture(autouse=True, scope="module")
def _free_compiled_code():
    """Drop JAX's compiled executables after each test module.

    Each XLA:CPU executable keeps ~6 memory mappings of JIT code; the module-level jitted kernels keep
    one executable per shape and static argument. Over the whole suite in one process that passed
    Linux's default limit of 65,530 mappings per process (``vm.max_map_count``), and the next
    compilation segfaulted inside XLA.
    """
    yield
    jax.clear_caches()
