"""rk4_step: fourth-order accuracy against a closed form, pytree states, validation."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxctl


def test_fourth_order_convergence_on_oscillator():
    def f(x, t):
        return jnp.array([x[1], -x[0] + jnp.cos(2.0 * t)])

    def exact(t):  # x'' + x = cos 2t, x(0) = 1, x'(0) = 0
        return np.array([4 / 3 * np.cos(t) - np.cos(2 * t) / 3, -4 / 3 * np.sin(t) + 2 * np.sin(2 * t) / 3])

    errors = []
    for substeps in (4, 8, 16):
        x = jaxctl.rk4_step(f, jnp.array([1.0, 0.0]), jnp.asarray(0.0), 2.0, substeps)
        errors.append(np.max(np.abs(np.asarray(x) - exact(2.0))))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(rates > 3.7), rates


def test_pytree_state_and_validation():
    x = jaxctl.rk4_step(lambda s, t: {"a": -s["a"]}, {"a": jnp.ones(2)}, jnp.asarray(0.0), 1.0, 20)
    np.testing.assert_allclose(x["a"], np.exp(-1.0), rtol=1e-7)
    with pytest.raises(ValueError, match="substeps"):
        jaxctl.rk4_step(lambda s, t: s, jnp.ones(1), jnp.asarray(0.0), 1.0, 0)
