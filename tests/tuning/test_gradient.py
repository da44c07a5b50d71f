"""Gradient tuning and the hybrid: optimum of known costs, scenario means, divergence, transformations."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from helpers import TraceCounter, central_difference

from jaxctl.tuning import (
    bounded,
    bounded_params,
    gradient_tune,
    hybrid,
    positive_definite,
    positive_definite_params,
    positive_diagonal,
    positive_diagonal_params,
    pso,
)


def test_reaches_the_minimum_of_a_pytree_cost():
    target = {"a": jnp.array([1.0, -2.0]), "b": jnp.array(3.0)}

    def cost(p):
        return jnp.sum((p["a"] - target["a"]) ** 2) + (p["b"] - target["b"]) ** 2

    r = gradient_tune(cost, {"a": jnp.zeros(2), "b": jnp.array(0.0)}, steps=400, learning_rate=0.05)
    np.testing.assert_allclose(r.best_x["a"], target["a"], atol=1e-5)
    np.testing.assert_allclose(r.best_x["b"], 3.0, atol=1e-5)
    assert np.all(np.diff(np.asarray(r.history)) <= 0)
    assert float(r.trace[0]) == pytest.approx(14.0)  # the loss at params0
    assert int(r.evaluations) == 400 and r.swarm is None


def test_scenarios_are_averaged_and_match_a_loop():
    s = jnp.array([0.0, 1.0, 2.0, 5.0])
    r = gradient_tune(lambda p, si: (p - si) ** 2, jnp.array(0.0), s, steps=500, learning_rate=0.1)
    assert float(r.best_x) == pytest.approx(2.0, abs=1e-4)  # the mean of the scenarios
    # the loss trace is the mean over a plain loop of scenarios at the same parameters
    opt = optax.sgd(0.01)
    r = gradient_tune(lambda p, si: jnp.sin(p * si), jnp.array(0.3), s, steps=3, optimizer=opt)
    p = 0.3
    for k in range(3):
        loss = np.mean([np.sin(p * si) for si in s])
        assert float(r.trace[k]) == pytest.approx(loss, rel=1e-12)
        p -= 0.01 * np.mean([si * np.cos(p * si) for si in s])


def test_a_diverging_step_backs_off():
    # finite only for p < 1; the minimum of the finite part is at the edge: steps keep landing past it
    def cost(p):
        return jnp.where(p < 1.0, (p - 3.0) ** 2, jnp.nan)

    r = gradient_tune(cost, jnp.array(0.0), steps=60, optimizer=optax.sgd(0.4))
    assert np.isfinite(float(r.best_f)) and float(r.best_x) < 1.0
    assert np.any(np.isinf(np.asarray(r.trace)))  # some steps diverged ...
    assert float(r.best_x) > 0.99  # ... and the halved steps crept up to the edge
    assert np.all(np.isfinite(np.asarray(r.history)))


def test_project_and_jit_and_vmap():
    def cost(p):
        return jnp.sum((p - 2.0) ** 2)

    r = gradient_tune(cost, jnp.zeros(2), steps=200, project=lambda p: jnp.clip(p, -1.0, 1.0))
    np.testing.assert_allclose(r.best_x, 1.0, atol=1e-6)
    eager = gradient_tune(cost, jnp.array([0.5, -0.5]), steps=30)
    jitted = jax.jit(lambda p: gradient_tune(cost, p, steps=30))(jnp.array([0.5, -0.5]))
    np.testing.assert_allclose(jitted.trace, eager.trace, rtol=1e-14)
    starts = jnp.array([[0.0, 0.0], [5.0, -3.0], [1.0, 1.0]])
    batch = jax.vmap(lambda p: gradient_tune(cost, p, steps=30))(starts)
    for i in range(3):
        np.testing.assert_allclose(batch.trace[i], gradient_tune(cost, starts[i], steps=30).trace, rtol=1e-12)
    counted = TraceCounter(cost)
    gradient_tune(counted, jnp.zeros(2), steps=5)
    n = counted.count
    gradient_tune(counted, jnp.ones(2), steps=5)
    assert counted.count == n


def test_hybrid_improves_on_its_swarm():
    def rosen(x):
        return jnp.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2)

    lo, hi = -2 * jnp.ones(4), 2 * jnp.ones(4)
    key = jax.random.key(7)
    h = hybrid(rosen, lo, hi, key=key, particles=20, generations=30, starts=3, steps=200)
    s = pso(rosen, lo, hi, key=key, particles=20, generations=30)
    assert float(h.best_f) < 0.1 * float(s.best_f)  # the descents finish what the swarm began
    np.testing.assert_allclose(h.history[:30], s.history, rtol=1e-12)  # the same swarm first
    assert h.history.shape == (230,) and int(h.evaluations) == 20 * 31 + 3 * 200
    assert np.all(np.diff(np.asarray(h.history)) <= 0)
    assert np.all((np.asarray(h.best_x) >= -2) & (np.asarray(h.best_x) <= 2))
    assert float(h.best_f) == pytest.approx(float(rosen(h.best_x)), rel=1e-12)
    with pytest.raises(ValueError, match="starts must be"):
        hybrid(rosen, lo, hi, key=key, particles=5, starts=6)
    with pytest.raises(ValueError, match="lower must be < upper"):
        hybrid(rosen, hi, lo, key=key)


def test_gradient_bad_input():
    with pytest.raises(ValueError, match="must return a real scalar"):
        gradient_tune(lambda p: p * 2.0, jnp.zeros(3))
    with pytest.raises(ValueError, match="float arrays"):
        gradient_tune(lambda p: jnp.sum(p), jnp.zeros(3, jnp.int32))
    with pytest.raises(ValueError, match="leading batch axis"):
        gradient_tune(lambda p, s: p * s["a"], jnp.array(0.0), {"a": jnp.ones(3), "b": jnp.ones(4)})
    with pytest.raises(ValueError, match="steps must be"):
        gradient_tune(lambda p: p**2, jnp.array(1.0), steps=0)


def test_parametrisations_round_trip_and_differentiate():
    rng = np.random.default_rng(0)
    X = rng.standard_normal((3, 3))
    M = X @ X.T + 0.5 * np.eye(3)
    theta = positive_definite_params(M)
    assert theta.shape == (6,)
    np.testing.assert_allclose(positive_definite(theta), M, rtol=1e-12)
    for t in rng.standard_normal((5, 6)) * 2:  # every theta is positive definite
        assert np.linalg.eigvalsh(np.asarray(positive_definite(t))).min() > 0
    D = np.diag([0.1, 2.0, 30.0])
    np.testing.assert_allclose(positive_diagonal(positive_diagonal_params(D)), D, rtol=1e-12)
    x = jnp.array([0.2, 4.9])
    np.testing.assert_allclose(bounded(bounded_params(x, 0.0, 5.0), 0.0, 5.0), x, rtol=1e-12)
    assert float(bounded(1e3, -1.0, 1.0)) <= 1.0 and float(bounded(-1e3, -1.0, 1.0)) >= -1.0
    f = lambda t: jnp.sum(positive_definite(t) @ jnp.arange(1.0, 4.0))  # noqa: E731
    t0 = rng.standard_normal(6)
    np.testing.assert_allclose(jax.grad(f)(jnp.asarray(t0)), central_difference(f, t0), rtol=1e-6)
    with pytest.raises(ValueError, match=r"n \(n \+ 1\) / 2"):
        positive_definite(jnp.zeros(4))
    with pytest.raises(ValueError, match="must be"):
        positive_diagonal(jnp.zeros((2, 2)))
