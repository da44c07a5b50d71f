"""Metrics against closed forms and NumPy, batched and differentiated."""

import jax
import jax.numpy as jnp
import numpy as np

from jaxctl import metrics

DT = 1e-3
T = np.arange(0.0, 20.0, DT)


def test_integral_errors_of_exponential():
    e = jnp.asarray(np.exp(-T))
    # Left-rectangle sums of e^-t: closed forms plus O(dt) terms.
    np.testing.assert_allclose(metrics.iae(e, DT), 1.0, rtol=1e-3)
    np.testing.assert_allclose(metrics.ise(e, DT), 0.5, rtol=2e-3)
    np.testing.assert_allclose(metrics.itae(e, DT), 1.0, rtol=1e-3)
    np.testing.assert_allclose(metrics.iae(-e, DT), 1.0, rtol=1e-3)


def test_step_metrics_first_and_second_order():
    tau = 0.5
    y = jnp.asarray(1.0 - np.exp(-T / tau))
    np.testing.assert_allclose(metrics.rise_time(y, DT, final=1.0), tau * np.log(9.0), atol=2 * DT)
    np.testing.assert_allclose(metrics.settling_time(y, DT, final=1.0), tau * np.log(50.0), atol=2 * DT)
    assert float(metrics.overshoot(y, final=1.0)) == 0.0
    zeta, wn = 0.3, 2.0
    wd = wn * np.sqrt(1 - zeta**2)
    y2 = 1 - np.exp(-zeta * wn * T) * (np.cos(wd * T) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * T))
    np.testing.assert_allclose(
        metrics.overshoot(jnp.asarray(y2), final=1.0),
        100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2)),
        rtol=1e-4,
    )
    # Never reaching the target: rise and settling time are infinite.
    half = jnp.asarray(0.5 * (1 - np.exp(-T)))
    assert np.isinf(metrics.rise_time(half, DT, final=1.0))
    assert np.isinf(metrics.settling_time(half, DT, final=1.0))


def test_channels_and_vmap():
    y = jnp.asarray(np.stack([1 - np.exp(-T), 1 - np.exp(-2 * T)], axis=1))
    st = metrics.settling_time(y, DT, final=jnp.ones(2))
    np.testing.assert_allclose(st, [np.log(50), np.log(50) / 2], atol=2 * DT)
    batch = jnp.stack([y, 2 * y])
    np.testing.assert_allclose(
        jax.vmap(lambda b: metrics.iae(1.0 - b, DT))(batch),
        [metrics.iae(1.0 - b, DT) for b in batch],
        rtol=1e-12,
    )


def test_high_frequency_energy_separates_frequencies():
    t = np.arange(0.0, 2 * np.pi * 10, 2 * np.pi / 1000)  # 10 periods of the slow wave, exactly
    dt = t[1] - t[0]
    u = np.sin(t) + 0.1 * np.sin(40 * t)
    hf = metrics.high_frequency_energy(jnp.asarray(u), dt, cutoff=10.0)
    np.testing.assert_allclose(hf, 0.1**2 / 2 * t.size * dt, rtol=1e-6)
    total = metrics.high_frequency_energy(jnp.asarray(u), dt, cutoff=0.0)
    np.testing.assert_allclose(total, np.sum((u - u.mean()) ** 2) * dt, rtol=1e-10)


def test_isre_quadratic_cost_and_effort():
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=(30, 4)), rng.normal(size=(30, 2))
    blocks = [[0, 1], [2, 3]]
    want = sum(np.sum(np.linalg.norm(x[:, b], axis=1)) * 0.1 for b in blocks)
    np.testing.assert_allclose(metrics.isre(jnp.asarray(x), 0.1, blocks), want, rtol=1e-12)
    Q, R = np.diag([1.0, 2, 3, 4]), np.diag([0.5, 0.1])
    want = sum(xk @ Q @ xk + uk @ R @ uk for xk, uk in zip(x, u))
    np.testing.assert_allclose(metrics.quadratic_cost(jnp.asarray(x), jnp.asarray(u), Q, R), want)
    np.testing.assert_allclose(metrics.control_effort(jnp.asarray(u), 0.1), np.sum(u**2, 0) * 0.1)
    np.testing.assert_allclose(metrics.steady_state_error(jnp.asarray(x), 0.1), np.mean(np.abs(x[-3:]), 0))


def test_gradients_finite_at_zero():
    x = jnp.zeros((10, 2)).at[5:, 0].set(1.0)
    g = jax.grad(lambda z: metrics.isre(z, 0.1))(x)
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g[5:, 0], 0.1)
