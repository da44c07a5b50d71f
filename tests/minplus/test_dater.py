"""The (max,+) dater form: dual to the counters on the same runs, and differentiable in the holding
times (finite differences), under jit/vmap, with its errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_event_graph import EQ3, random_places, supply

from jaxctl import minplus as mp


def input_dates(v, K):
    """``w_j(k)``: the first step at which supply ``j`` offers its ``(k+1)``-th part (``inf`` if never)."""
    T, m = v.shape
    w = np.full((K, m), np.inf)
    for j in range(m):
        for k in range(K):
            hit = np.nonzero(v[:, j] >= k + 1)[0]
            if hit.size:
                w[k, j] = hit[0]
    return w


@pytest.mark.parametrize("seed", range(6))
def test_dates_count_the_same_firings_as_the_counters(seed):
    rng = np.random.default_rng(seed)
    places = random_places(rng)
    teg = mp.timed_event_graph(places, 6, 2)
    T = 30
    v = supply(T, rng.uniform(0.3, 2.0, 2))
    x = np.asarray(mp.simulate_counters(mp.counter_model(teg), v).x)
    K = int(v[-1].max() + np.asarray(teg.marking).sum() + 2)
    d, closure = mp.simulate_daters(teg, input_dates(v, K))
    assert int(closure.status) == 0
    counted = (np.asarray(d)[None, :, :] <= np.arange(T)[:, None, None]).sum(axis=1)
    np.testing.assert_array_equal(counted, x)


def test_grad_in_the_holding_times_equals_finite_differences():
    rng = np.random.default_rng(7)
    places = random_places(rng)
    teg = mp.timed_event_graph(places, 6, 2)
    w = jnp.asarray(input_dates(supply(40, [0.8, 1.2]), 20))
    w = jnp.where(jnp.isinf(w), 100.0, w)
    hold = jnp.asarray(rng.uniform(0.1, 2.0, teg.n_places))  # real, tie-free holding times
    weights = jnp.asarray(rng.uniform(0.5, 1.5, (20, 6)))

    def f(h):
        return jnp.sum(weights * mp.simulate_daters(teg, w, h)[0])

    g = np.asarray(jax.jit(jax.grad(f))(hold))
    eps = 1e-6
    fd = [(f(hold.at[p].add(eps)) - f(hold.at[p].add(-eps))) / (2 * eps) for p in range(teg.n_places)]
    np.testing.assert_allclose(g, np.asarray(fd), atol=1e-5)
    assert np.abs(g).sum() > 0
    # the cycle time of G_1's circuit in eq 3 is its holding time over its tokens: (1 + 1) / 2
    eq3 = mp.timed_event_graph(EQ3, 8, 3)
    d = np.asarray(mp.simulate_daters(eq3, jnp.zeros((40, 3)))[0])
    assert (d[-1, 0] - d[-21, 0]) / 20 == pytest.approx(1.0)


def test_vmap_over_holding_times_equals_a_loop_and_deadlock_is_reported():
    teg = mp.timed_event_graph(EQ3, 8, 3)
    hs = jnp.asarray(np.random.default_rng(0).uniform(0.0, 3.0, (4, teg.n_places)))
    w = jnp.tile(jnp.arange(10.0)[:, None], (1, 3))
    batched = jax.vmap(lambda h: mp.simulate_daters(teg, w, h)[0])(hs)
    for k in range(4):
        np.testing.assert_array_equal(
            np.asarray(batched[k]), np.asarray(mp.simulate_daters(teg, w, hs[k])[0])
        )
    dead = mp.timed_event_graph([("u0", 0, 0, 0), (0, 1, 0, 1), (1, 0, 0, 1)], 2, 1)  # no token, delay 2
    d, closure = mp.simulate_daters(dead, jnp.zeros((3, 1)))
    assert int(closure.status) == mp.StarStatus.ABSORBING_CIRCUIT and np.isinf(np.asarray(d)).all()


def test_bad_arguments():
    teg = mp.timed_event_graph(EQ3, 8, 3)
    with pytest.raises(ValueError, match="whole numbers"):
        mp.simulate_daters(teg.replace(marking=teg.marking + 0.5), jnp.zeros((3, 3)))
    with pytest.raises(ValueError, match="input_dates"):
        mp.simulate_daters(teg, jnp.zeros((3, 2)))
