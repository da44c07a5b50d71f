import jax
import jax.numpy as jnp
import numpy as np

from jaxctl._internal.fastmath import sin


def test_sin_matches_numpy_to_a_few_eps():
    rng = np.random.default_rng(0)
    x = np.concatenate(
        [
            rng.uniform(-1e5, 1e5, 20_000),
            rng.uniform(-10, 10, 20_000),
            np.arange(-50, 51) * np.pi,
            np.arange(-50, 51) * np.pi + np.pi / 2,
            [0.0, 1e-300, -1e-300, 5e-324, 1e-8],
        ]
    )
    got = np.asarray(jax.jit(sin)(x))
    assert np.max(np.abs(got - np.sin(x))) <= 4 * np.finfo(float).eps
    assert got[-5] == 0.0 and got[-1] == np.sin(1e-8)  # tiny arguments exact


def test_sin_grad_vmap_and_float32():
    x = jnp.linspace(-20.0, 20.0, 101)
    np.testing.assert_allclose(jax.vmap(jax.grad(sin))(x), np.cos(np.asarray(x)), atol=1e-14)
    np.testing.assert_array_equal(jax.vmap(sin)(x), sin(x))
    x32 = x.astype(jnp.float32)
    assert sin(x32).dtype == jnp.float32
    np.testing.assert_array_equal(sin(x32), jnp.sin(x32))  # float32 keeps XLA's vectorised sin
