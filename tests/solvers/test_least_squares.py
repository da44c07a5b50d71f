"""Batched Levenberg-Marquardt (jaxctl.solvers.levenberg_marquardt): implicit derivatives against
central differences, a gauge direction without derivative, and the batched driver equal to vmap."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import directional_difference

from jaxctl.solvers import levenberg_marquardt, levenberg_marquardt_batch

T = np.linspace(0.0, 2.0, 9)


def _exp_residual(x, y):
    a, b = x
    return a * jnp.exp(b * T) - y


def _add(x, d):
    return x[0] + d[0], x[1] + d[1]


@jax.jit
def _exp_fit(y):
    """Fit ``y ~ a exp(b t)`` from ``(1, -0.5)``; ``x = (a, b)`` (a pytree of two scalars)."""
    x0 = (jnp.asarray(1.0), jnp.asarray(-0.5))
    return levenberg_marquardt(_exp_residual, _add, x0, 2, y, max_iter=200, ftol=1e-15, gtol=1e-14)


def test_lm_implicit_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    y = 2.0 * np.exp(-0.8 * T) + 0.05 * rng.normal(size=T.size)  # non-zero residual at the optimum

    def f(y):
        a, b = _exp_fit(jnp.asarray(y)).x
        return a + 3 * b

    g = jax.grad(f)(jnp.asarray(y))
    for _ in range(3):
        d = rng.normal(size=T.size)
        # a perturbed fit may stop STALLED, ~1e-9 from its optimum (no step lowers a cost that flat),
        # depending on the rounding of the compiled code: the difference quotient is good to ~1e-9 / h
        assert float(g @ d) == pytest.approx(directional_difference(f, y, d, 1e-4), rel=5e-5)
    # forward mode gives the same derivative
    d = jnp.asarray(rng.normal(size=T.size))
    _, tangent = jax.jvp(f, (jnp.asarray(y),), (d,))
    assert float(tangent) == pytest.approx(float(g @ d), rel=1e-10)
    # the cost's derivative is the envelope theorem's: d/dy 1/2 ||r||^2 = -r at the optimum
    res = _exp_fit(jnp.asarray(y))
    a, b = res.x
    gc = jax.grad(lambda y: _exp_fit(y).cost)(jnp.asarray(y))
    np.testing.assert_allclose(gc, -(a * jnp.exp(b * T) - y), atol=1e-10)
    # jit == eager
    np.testing.assert_allclose(jax.jit(jax.grad(f))(jnp.asarray(y)), g, rtol=1e-12)


def test_lm_gauge_direction_gets_no_derivative_and_no_nan():
    """``res = a + b - y`` fixes only ``a + b``: the pseudo-inverse splits the change evenly."""

    def residual(x, y):
        return jnp.stack([x[0] + x[1] - y])

    def solve(y):
        x0 = (jnp.asarray(0.0), jnp.asarray(0.0))
        return levenberg_marquardt(residual, _add, x0, 2, y).x

    ga, gb = jax.jit(jax.jacrev(solve))(jnp.asarray(1.5))
    assert np.isfinite([ga, gb]).all()
    assert float(ga) == pytest.approx(0.5) and float(gb) == pytest.approx(0.5)


def test_lm_batch_equals_vmap_and_hessian_option():
    """The batch driver (chunks of 4, padded) gives each problem its own loop's iterates; the exact
    Hessian option reaches the same minimum in fewer iterations."""
    rng = np.random.default_rng(1)
    a = rng.uniform(0.5, 3.0, 10)
    y = a[:, None] * np.exp(-rng.uniform(0.2, 2.0, 10)[:, None] * T) + 0.05 * rng.normal(size=(10, T.size))
    y = jnp.asarray(y)
    x0 = (jnp.ones(10), -0.5 * jnp.ones(10))
    ref = jax.vmap(lambda x, y: levenberg_marquardt(_exp_residual, _add, x, 2, y))(x0, y)
    out = jax.jit(
        lambda x, y: levenberg_marquardt_batch(lambda x, a: _exp_residual(x, a[1]), _add, x, 2, y, chunk=4)
    )(x0, y)
    np.testing.assert_array_equal(out.iterations, ref.iterations)
    np.testing.assert_allclose(out.x[0], ref.x[0], rtol=1e-12)
    np.testing.assert_allclose(out.cost, ref.cost, rtol=1e-12)
    newton = jax.vmap(lambda x, y: levenberg_marquardt(_exp_residual, _add, x, 2, y, hessian_after=0))(x0, y)
    np.testing.assert_allclose(newton.cost, ref.cost, rtol=1e-6)
    assert np.all(np.asarray(newton.status) == 0) and int(jnp.sum(newton.iterations)) <= int(
        jnp.sum(ref.iterations)
    )
