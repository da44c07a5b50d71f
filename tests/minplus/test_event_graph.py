"""Timed event graphs: the explicit counter model against a direct simulation of the places, the
paper's example (seed 000 ch. 5, eqs 3-6), markings, switching, jit/vmap/grad and errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctl import minplus as mp

INF = np.inf
#: Eq 3: theta_1 ... theta_8 as transitions 0 ... 7, u_1 ... u_3 as "u0" ... "u2".
EQ3 = [(1, 0, 2, 1), ("u0", 0, 0, 0), (0, 1, 0, 1), ("u1", 2, 1, 0), (2, 3, 0, 1), (7, 3, 1, 0),
       (3, 4, 1, 0), ("u2", 5, 0, 0), (5, 6, 0, 1), (6, 7, 1, 1)]  # fmt: skip


def direct_simulation(places, n, v, feedback=None, L=None):
    """Fire every transition as early as its places allow, one time step at a time (Gauss-Seidel on
    the implicit equations from ``+inf``); counters before ``t = 0`` are 0. Plain Python."""
    T, m = v.shape
    L = L or max(1, max(p[3] for p in places))
    x = np.zeros((T, n))
    u = np.zeros((T, m))
    past = lambda s, i: 0.0 if s < 0 else x[s, i]  # noqa: E731
    for t in range(T):
        u[t] = v[t]
        if feedback is not None:
            F = feedback
            X = np.concatenate([[past(t - 1 - d, i) for i in range(n)] for d in range(L)])
            u[t] = np.minimum(u[t], np.min(F + X[None, :], axis=1))
        cur = np.full(n, INF)
        for _ in range(n + 1):
            for b in range(n):
                terms = []
                for a, bb, mk, h in places:
                    if bb != b:
                        continue
                    if isinstance(a, str):
                        terms.append(mk + u[t, int(a[1:])])
                    else:
                        terms.append(mk + (cur[a] if h == 0 else past(t - h, a)))
                cur[b] = min(terms) if terms else INF
        x[t] = cur
    return x, u


def random_places(rng, n=6, m=2, extra=7, max_hold=3):
    """A random graph: every transition fed by an input or by an earlier transition, plus extra places
    (some backwards, closing circuits) with random markings and holding times."""
    places = []
    for b in range(n):
        if b < m or rng.random() < 0.2:
            places.append((f"u{b % m}", b, int(rng.integers(0, 2)), 0))
        if b > 0:
            places.append(
                (int(rng.integers(0, b)), b, int(rng.integers(0, 2)), int(rng.integers(0, max_hold + 1)))
            )
    for _ in range(extra):
        a, b = rng.integers(0, n, 2)
        places.append((int(a), int(b), int(rng.integers(1, 3)), int(rng.integers(1, max_hold + 1))))
    return places


def supply(T, rates):
    t = np.arange(1, T + 1)[:, None]
    return np.floor(np.asarray(rates)[None, :] * t)


def test_paper_example_explicit_rows_match_eq6():
    model = mp.counter_model(mp.timed_event_graph(EQ3, 8, 3))
    A = np.asarray(model.A)
    # rows 1, 4, 5, 8 of eq 6: the explicit form A = A0* A1 of eq 3's zero-delay places
    assert A[0, 1] == 2 and A[3, 6] == 2 and A[4, 2] == 1 and A[7, 6] == 1
    assert A[3, 2] == 0 and A[4, 6] == 3  # theta_4 <- theta_3(t-1); theta_5 = 1 theta_4(t)
    np.testing.assert_array_equal(
        np.asarray(model.B)[[0, 2, 5]], [[0, INF, INF], [INF, 1, INF], [INF, INF, 0]]
    )


@pytest.mark.parametrize("seed", range(8))
def test_counters_equal_a_direct_simulation_of_the_places(seed):
    rng = np.random.default_rng(seed)
    places = random_places(rng)
    teg = mp.timed_event_graph(places, 6, 2)
    v = supply(40, rng.uniform(0.3, 2.0, 2))
    traj = mp.simulate_counters(mp.counter_model(teg), v)
    x, u = direct_simulation(places, 6, v)
    np.testing.assert_array_equal(np.asarray(traj.x), x)
    np.testing.assert_array_equal(np.asarray(traj.u), u)
    M = np.asarray(mp.markings(teg, traj))
    counts = np.concatenate([x, u], 1)
    for p, (a, b, mk, _) in enumerate(places):
        ia = 6 + int(a[1:]) if isinstance(a, str) else a
        np.testing.assert_array_equal(M[:, p], mk + counts[:, ia] - counts[:, b])
    assert (M >= 0).all()  # a place never holds fewer than zero tokens


def test_switching_model_runs_the_modes_in_schedule_order():
    g1 = mp.timed_event_graph(EQ3[:5] + EQ3[6:] + [(1, 5, 1, 0)], 8, 3)  # M1: resource G1 -> G3
    g2 = mp.timed_event_graph(EQ3, 8, 3)  # M2: resource G3 -> G2 (eq 3's 1.theta_8(t))
    model = mp.counter_model([g1, g2], schedule=(0, 0, 1))
    v = supply(30, [1.0, 1.5, 0.5])
    traj = mp.simulate_counters(model, v)
    # step by step with the mode of each time: the single-mode models, one step each, from the same state
    m1, m2 = mp.counter_model(g1), mp.counter_model(g2)
    X = np.zeros(8)
    for t in range(30):
        A, B = (m1.A, m1.B) if t % 3 < 2 else (m2.A, m2.B)
        new = np.minimum(np.min(np.asarray(A) + X[None], 1), np.min(np.asarray(B) + v[t][None], 1))
        X = np.maximum(X, new)  # counters never decrease (one block of state: max_holding 1)
        np.testing.assert_array_equal(np.asarray(traj.x[t]), X)


def test_jit_vmap_over_holding_variants_equal_a_loop():
    rng = np.random.default_rng(9)
    places = random_places(rng)
    teg = mp.timed_event_graph(places, 6, 2, max_holding=4)
    internal = np.array([not isinstance(p[0], str) for p in places])
    holds = np.where(internal, rng.integers(0, 5, (6, len(places))), 0)
    v = supply(25, [1.0, 0.7])

    def run(h):
        return mp.simulate_counters(mp.counter_model(teg.replace(holding=h)), v).x

    batched = np.asarray(jax.jit(jax.vmap(run))(jnp.asarray(holds, jnp.int32)))
    for k, h in enumerate(holds):
        rows = [(a, b, mk, int(hh)) for (a, b, mk, _), hh in zip(places, h, strict=True)]
        np.testing.assert_array_equal(batched[k], direct_simulation(rows, 6, v, L=4)[0])
        np.testing.assert_array_equal(batched[k], np.asarray(run(jnp.asarray(h, jnp.int32))))


def test_grad_of_counters_wrt_markings_equals_finite_differences():
    rng = np.random.default_rng(10)
    places = random_places(rng)
    teg = mp.timed_event_graph(places, 6, 2)
    v = supply(20, [0.8, 1.3]) + 0.25  # fractional supply: no ties between integer terms
    weights = jnp.asarray(rng.uniform(0.5, 1.5, (20, 6)))

    def f(mk):
        return jnp.sum(weights * mp.simulate_counters(mp.counter_model(teg.replace(marking=mk)), v).x)

    mk = teg.marking + jnp.asarray(rng.uniform(0.01, 0.2, teg.n_places))  # break ties between places
    g = np.asarray(jax.grad(f)(mk))
    h = 1e-6
    fd = [(f(mk.at[p].add(h)) - f(mk.at[p].add(-h))) / (2 * h) for p in range(teg.n_places)]
    np.testing.assert_allclose(g, np.asarray(fd), atol=1e-5)
    assert np.abs(g).sum() > 0


def test_bad_graphs():
    with pytest.raises(ValueError, match="inputs are written"):
        mp.timed_event_graph([("x0", 0, 0, 0)], 1, 1)
    with pytest.raises(ValueError, match="transitions are"):
        mp.timed_event_graph([("u0", 3, 0, 0)], 2, 1)
    with pytest.raises(ValueError, match="holding time 0"):
        mp.timed_event_graph([("u0", 0, 0, 1)], 1, 1)
    with pytest.raises(ValueError, match=">= 0"):
        mp.timed_event_graph([("u0", 0, -1, 0)], 1, 1)
    with pytest.raises(ValueError, match="max_holding"):
        mp.timed_event_graph([("u0", 0, 0, 0), (0, 0, 1, 3)], 1, 1, max_holding=2)
    g = mp.timed_event_graph(EQ3, 8, 3)
    with pytest.raises(ValueError, match="schedule"):
        mp.counter_model([g, g], schedule=(0, 2))
    with pytest.raises(ValueError, match=r"v must be"):
        mp.simulate_counters(mp.counter_model(g), np.zeros((5, 2)))
    with pytest.raises(ValueError, match="-inf"):
        mp.simulate_counters(mp.counter_model(g), np.full((5, 3), -np.inf))
