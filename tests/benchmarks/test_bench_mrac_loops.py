import jax
import jax.numpy as jnp
import numpy as np
from mrac_loops import BLOCKS, block_final_states, blocks, continuous_final_state

from jaxctl.studies.mrmrac import sweep as S

STEPS = 150


def _members():
    theta = S.log_theta(np.array([1.0, 20.0, 5.0]), np.array([1e4, 1e6, 1e8]), np.array([1e-4, 1e-2, 1.0]))
    return {"theta": jnp.asarray(theta), "scenario": jnp.array([1, 7, 30])}


def test_batch_last_loops_equal_vmapped_loops():
    m = _members()
    ref = np.asarray(jax.jit(jax.vmap(lambda mem: continuous_final_state(mem, STEPS)))(m))
    assert ref.shape == (3, 34) and np.all(np.isfinite(ref))
    fast = jax.jit(lambda b: block_final_states(b, STEPS))  # the vectorisable float64 sin
    libm = jax.jit(lambda b: block_final_states(b, STEPS, sin_fn=jnp.sin))
    for got in (np.asarray(fast(m)), np.asarray(libm(m))):
        for name, (i, j) in BLOCKS.items():
            scale = np.max(np.abs(ref[:, i:j]))
            assert np.max(np.abs(got[:, i:j] - ref[:, i:j])) <= 1e-12 * scale, name
    early = np.asarray(continuous_final_state({"theta": m["theta"][0], "scenario": 1}, 1))
    assert np.abs(ref[0] - early).max() > 1e-6  # the loops actually evolved over the horizon


def test_blocks_pad_with_the_last_member():
    b = {"theta": np.arange(15.0).reshape(5, 3), "scenario": np.arange(1, 6)}
    out = blocks(b, 2)
    assert out["theta"].shape == (3, 2, 3)
    np.testing.assert_array_equal(out["scenario"], [[1, 2], [3, 4], [5, 5]])
