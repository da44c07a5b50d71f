"""Particle swarm: a NumPy loop of eqs 17-18 on the same random numbers, transformations, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import TraceCounter

from jaxctl.tuning import pso


def sphere(x):
    return jnp.sum((x - 0.3) ** 2)


def rosenbrock(x):
    return jnp.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2)


def numpy_pso(f, lower, upper, key, particles, generations, w, c1, c2, max_velocity, bounds):
    """Eqs 17-18 as a plain loop, drawing the same uniforms as :func:`pso` (same key splits)."""
    lower, upper = np.asarray(lower), np.asarray(upper)
    width = upper - lower
    vmax = max_velocity * width
    k_x, k_v, k_run = jax.random.split(key, 3)
    d = lower.shape[0]
    x = lower + width * np.asarray(jax.random.uniform(k_x, (particles, d), jnp.float64))
    v = vmax * np.asarray(jax.random.uniform(k_v, (particles, d), jnp.float64, -1.0, 1.0))
    fx = np.array([float(f(xi)) for xi in x])
    fx[~np.isfinite(fx)] = np.inf
    pb, pf = x.copy(), fx.copy()
    history = []
    for k, key_k in enumerate(jax.random.split(k_run, generations)):
        k1, k2 = jax.random.split(key_k)
        r1 = np.asarray(jax.random.uniform(k1, x.shape, jnp.float64))
        r2 = np.asarray(jax.random.uniform(k2, x.shape, jnp.float64))
        g = pb[np.argmin(pf)]
        wk = w if np.ndim(w) == 0 else w[0] + (w[1] - w[0]) * k / (generations - 1)
        v = np.clip(wk * v + c1 * r1 * (pb - x) + c2 * r2 * (g - x), -vmax, vmax)
        x = x + v
        for i in range(particles):
            for j in range(d):
                if x[i, j] < lower[j] or x[i, j] > upper[j]:
                    if bounds == "reflect":
                        wall = lower[j] if x[i, j] < lower[j] else upper[j]
                        x[i, j], v[i, j] = 2 * wall - x[i, j], -v[i, j]
                    else:
                        v[i, j] = 0.0
                    x[i, j] = min(max(x[i, j], lower[j]), upper[j])
        fx = np.array([float(f(xi)) for xi in x])
        fx[~np.isfinite(fx)] = np.inf
        better = fx < pf
        pb[better], pf[better] = x[better], fx[better]
        history.append(pf.min())
    return pb[np.argmin(pf)], pf.min(), np.array(history), x


@pytest.mark.parametrize("bounds", ["reflect", "clip"])
@pytest.mark.parametrize("w", [0.7, (0.9, 0.4)])
def test_equals_a_numpy_loop_of_eqs_17_18(bounds, w):
    lo, hi = jnp.array([-2.0, -1.0, 0.0]), jnp.array([2.0, 3.0, 1.0])
    key = jax.random.key(3)
    args = dict(particles=12, generations=15, inertia=w, c1=1.5, c2=1.7, max_velocity=0.6, bounds=bounds)
    r = pso(rosenbrock, lo, hi, key=key, **args)
    bx, bf, hist, x = numpy_pso(
        rosenbrock, lo, hi, key, 12, 15, w, 1.5, 1.7, 0.6, bounds
    )  # a large clamp, so that walls are hit
    np.testing.assert_allclose(r.history, hist, rtol=1e-12)
    np.testing.assert_allclose(r.best_x, bx, rtol=1e-12)
    np.testing.assert_allclose(r.swarm.x, x, rtol=1e-12, atol=1e-14)
    assert float(r.best_f) == pytest.approx(bf, rel=1e-12)
    assert int(r.evaluations) == 12 * 16


def test_converges_on_sphere_and_rosenbrock():
    r = pso(sphere, -jnp.ones(3), jnp.ones(3), key=jax.random.key(0))
    np.testing.assert_allclose(r.best_x, 0.3, atol=1e-4)
    r = pso(rosenbrock, -2 * jnp.ones(2), 2 * jnp.ones(2), key=jax.random.key(0), generations=300)
    np.testing.assert_allclose(r.best_x, 1.0, atol=1e-3)
    assert np.all(np.diff(np.asarray(r.history)) <= 0)  # a global best never gets worse
    assert float(r.best_f) == float(r.history[-1]) == float(jnp.min(r.swarm.best_f))


@pytest.mark.parametrize("bounds", ["reflect", "clip"])
def test_every_point_stays_in_the_box(bounds):
    lo, hi = jnp.zeros(2), jnp.ones(2)
    seen = []

    def f(x):  # the optimum lies outside the box: particles push at the walls
        jax.debug.callback(lambda v: seen.append(np.asarray(v)), x)
        return jnp.sum((x - 3.0) ** 2)

    r = pso(f, lo, hi, key=jax.random.key(1), particles=8, generations=10, max_velocity=5.0, bounds=bounds)
    pts = np.concatenate([p.reshape(-1, 2) for p in seen])
    assert pts.min() >= 0.0 and pts.max() <= 1.0
    np.testing.assert_allclose(r.best_x, [1.0, 1.0])


def test_non_finite_costs_are_never_best():
    def f(x):  # NaN on the left half, +inf in a strip, -inf (a "diverged" sentinel) at the far right
        c = jnp.sum((x - 0.2) ** 2)
        c = jnp.where(x[0] < 0.0, jnp.nan, c)
        c = jnp.where((x[0] > 0.5) & (x[0] < 0.6), jnp.inf, c)
        return jnp.where(x[0] > 0.9, -jnp.inf, c)

    r = pso(f, -jnp.ones(2), jnp.ones(2), key=jax.random.key(2))
    assert np.isfinite(float(r.best_f)) and 0.0 <= float(r.best_x[0]) <= 0.9
    np.testing.assert_allclose(r.best_x, 0.2, atol=1e-3)
    assert np.all(np.isfinite(r.swarm.best_f) | np.isinf(r.swarm.best_f))
    # a cost that is never finite: +inf, not NaN
    r = pso(lambda x: jnp.nan * jnp.sum(x), -jnp.ones(2), jnp.ones(2), key=jax.random.key(2), generations=3)
    assert float(r.best_f) == np.inf and np.all(np.isfinite(r.best_x))


def test_init_seeds_the_swarm():
    r = pso(
        sphere, -jnp.ones(2), jnp.ones(2), key=jax.random.key(4), generations=1, init=jnp.array([[0.3, 0.3]])
    )
    assert float(r.history[0]) == 0.0
    np.testing.assert_allclose(r.best_x, [0.3, 0.3])


def test_jit_vmap_and_no_recompilation():
    lo, hi = -jnp.ones(2), jnp.ones(2)
    eager = pso(sphere, lo, hi, key=jax.random.key(5), particles=10, generations=20)
    jitted = jax.jit(lambda k, lo, hi: pso(sphere, lo, hi, key=k, particles=10, generations=20))
    np.testing.assert_allclose(jitted(jax.random.key(5), lo, hi).history, eager.history, rtol=1e-14)
    again = pso(sphere, lo, hi, key=jax.random.key(5), particles=10, generations=20)
    np.testing.assert_array_equal(again.best_x, eager.best_x)  # deterministic for a key
    keys = jax.random.split(jax.random.key(6), 3)
    batch = jax.vmap(lambda k: pso(sphere, lo, hi, key=k, particles=10, generations=20))(keys)
    for i in range(3):
        one = pso(sphere, lo, hi, key=keys[i], particles=10, generations=20)
        np.testing.assert_allclose(batch.history[i], one.history, rtol=1e-12)
    assert not np.allclose(batch.history[0], batch.history[1])  # different keys, different swarms
    # vmap over the coefficients: a sweep of swarms
    c1s = jnp.array([0.5, 1.5, 2.5])
    sw = jax.vmap(lambda c: pso(sphere, lo, hi, key=keys[0], particles=10, generations=20, c1=c))(c1s)
    one = pso(sphere, lo, hi, key=keys[0], particles=10, generations=20, c1=2.5)
    np.testing.assert_allclose(sw.best_f[2], one.best_f, rtol=1e-12)
    counted = TraceCounter(sphere)
    pso(counted, lo, hi, key=keys[0], particles=10, generations=5)
    n = counted.count
    pso(counted, 2 * lo, 3 * hi, key=keys[1], particles=10, generations=5, c2=1.0, inertia=0.5)
    assert counted.count == n  # new values, same f and sizes: nothing traced again


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lower=jnp.ones(2), upper=jnp.ones(2)), "lower must be < upper"),
        (dict(lower=jnp.array([0.0, 2.0]), upper=jnp.array([1.0, 1.0])), "lower must be < upper"),
        (dict(lower=jnp.array([0.0, -jnp.inf]), upper=jnp.ones(2)), "lower must be finite"),
        (dict(upper=jnp.array([1.0, jnp.nan])), "upper must be finite"),
        (dict(upper=jnp.ones(3)), r"\(d,\)"),
        (dict(f=lambda x: x**2), "must return a real scalar"),
        (dict(f=lambda x: x @ jnp.ones(3)), "could not be evaluated"),
        (dict(bounds="wrap"), "bounds must be one of"),
        (dict(init=jnp.zeros((2, 3))), "init must be"),
        (dict(particles=0), "particles must be"),
        (dict(max_velocity=-1.0), "max_velocity"),
        (dict(inertia=(0.9, 0.5, 0.4)), "inertia must be"),
    ],
)
def test_bad_input_raises(kwargs, match):
    args = dict(f=sphere, lower=-jnp.ones(2), upper=jnp.ones(2))
    args.update(kwargs)
    f, lo, hi = args.pop("f"), args.pop("lower"), args.pop("upper")
    with pytest.raises(ValueError, match=match):
        pso(f, lo, hi, key=jax.random.key(0), generations=2, **args)
