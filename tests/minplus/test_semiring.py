"""The (min,+)/(max,+) kernels against plain Python loops, under jit/vmap/grad, and their errors."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctl import minplus as mp
from jaxctl import raise_if_failed

INF = np.inf


def ref_matmul(A, B, semiring):
    """Plain loops; ``eps`` absorbs."""
    zero = INF if semiring == "min" else -INF
    pick = min if semiring == "min" else max
    A, B = np.asarray(A), np.asarray(B)
    C = np.full((A.shape[0], B.shape[1]), zero)
    for i, j in itertools.product(range(A.shape[0]), range(B.shape[1])):
        terms = [zero if zero in (A[i, k], B[k, j]) else A[i, k] + B[k, j] for k in range(A.shape[1])]
        C[i, j] = pick([zero, *terms])
    return C


def random_matrix(rng, shape, semiring, fill=0.4, low=-3.0, high=5.0):
    zero = INF if semiring == "min" else -INF
    M = rng.integers(low, high, shape).astype(float) + rng.choice([0.0, 0.5], shape)
    return np.where(rng.random(shape) < fill, zero, M)


@pytest.mark.parametrize("semiring", ["min", "max"])
def test_matmul_equals_loops_with_eps_and_top(semiring):
    rng = np.random.default_rng(0)
    A = random_matrix(rng, (5, 7), semiring)
    B = random_matrix(rng, (7, 4), semiring)
    A[0, 0] = -INF if semiring == "min" else INF  # the top element: eps still absorbs it
    B[0, :] = INF if semiring == "min" else -INF
    C = np.asarray(mp.matmul(A, B, semiring))
    np.testing.assert_array_equal(C, ref_matmul(A, B, semiring))
    assert not np.isnan(C).any()
    np.testing.assert_array_equal(
        np.asarray(mp.matmul(A, B[:, 1], semiring)), ref_matmul(A, B, semiring)[:, 1]
    )


def test_blocked_matmul_equals_broadcast(monkeypatch):
    rng = np.random.default_rng(1)
    A, B = random_matrix(rng, (30, 45), "min"), random_matrix(rng, (45, 20), "min")
    full = np.asarray(mp.matmul(A, B))
    monkeypatch.setattr("jaxctl.minplus._semiring._BROADCAST_LIMIT", 30 * 20 * 7)  # blocks of 7 (45 = 6*7+3)
    np.testing.assert_array_equal(np.asarray(mp.matmul(A, B)), full)
    np.testing.assert_array_equal(full, ref_matmul(A, B, "min"))


@pytest.mark.parametrize("semiring", ["min", "max"])
def test_powers_and_matrix_power(semiring):
    rng = np.random.default_rng(2)
    A = random_matrix(rng, (4, 4), semiring)
    P = np.asarray(mp.identity(4, semiring))
    stack = np.asarray(mp.powers(A, 6, semiring))
    for k in range(7):
        np.testing.assert_array_equal(stack[k], P)
        np.testing.assert_array_equal(np.asarray(mp.matrix_power(A, k, semiring)), P)
        P = ref_matmul(A, P, semiring)


def ref_star(A, semiring):
    """``I (+) A (+) ... (+) A^(3n)``; entries still changing between ``2n`` and ``3n`` -> top."""
    n = A.shape[0]
    zero = INF if semiring == "min" else -INF
    pick = np.minimum if semiring == "min" else np.maximum
    I = np.where(np.eye(n, dtype=bool), 0.0, zero)
    S, P, mid = I.copy(), I.copy(), None
    for k in range(1, 3 * n + 1):
        P = ref_matmul(A, P, semiring)
        S = pick(S, P)
        if k == 2 * n:
            mid = S.copy()
    return np.where(S != mid, -zero, S), bool((S != mid).any())


@pytest.mark.parametrize("semiring", ["min", "max"])
@pytest.mark.parametrize("seed", range(12))
def test_star_against_the_series(semiring, seed):
    rng = np.random.default_rng(seed)
    sign = 1.0 if semiring == "min" else -1.0
    # even seeds: weights of one sign only (no absorbing circuit); odd seeds: mixed signs (often one)
    low = 0.0 if seed % 2 == 0 else -2.0
    A = random_matrix(rng, (5, 5), semiring, fill=0.55, low=low, high=4.0)
    A = np.where(np.isinf(A), A, sign * A)
    want, absorbing = ref_star(A, semiring)
    res = mp.star(A, semiring)
    np.testing.assert_array_equal(np.asarray(res.star), want)
    assert int(res.status) == int(absorbing)


def test_star_status_raises_and_solves_the_fixed_point():
    A = np.array([[INF, 1.0, INF], [INF, INF, 2.0], [0.5, INF, INF]])
    b = np.array([3.0, INF, 0.0])
    x = np.asarray(mp.matmul(mp.star(A).star, b))  # least fixed point of x = A x (+) b
    np.testing.assert_array_equal(x, np.minimum(ref_matmul(A, x[:, None], "min")[:, 0], b))
    bad = mp.star(np.array([[INF, -1.0], [0.5, INF]]))
    with pytest.raises(Exception, match="ABSORBING_CIRCUIT"):
        raise_if_failed(bad)
    with pytest.raises(ValueError, match="square"):
        mp.star(np.zeros((2, 3)))


@pytest.mark.parametrize("semiring", ["min", "max"])
def test_residuation_is_the_greatest_subsolution(semiring):
    rng = np.random.default_rng(3)
    A = random_matrix(rng, (6, 4), semiring, fill=0.3)
    A[:, 3] = INF if semiring == "min" else -INF  # a column that no row constrains
    b = rng.integers(0, 8, 6).astype(float)
    x = np.asarray(mp.residuate(A, b, semiring))
    Ax = ref_matmul(A, x[:, None], semiring)[:, 0]
    below = (Ax >= b) if semiring == "min" else (Ax <= b)
    assert below.all()
    assert x[3] == (-INF if semiring == "min" else INF)
    for j in range(3):  # one step further in the semiring's order breaks it
        y = x.copy()
        y[j] += -0.25 if semiring == "min" else 0.25
        Ay = ref_matmul(A, y[:, None], semiring)[:, 0]
        assert not ((Ay >= b) if semiring == "min" else (Ay <= b)).all()
    X = np.asarray(mp.residuate(A, np.stack([b, b + 1], 1), semiring))
    np.testing.assert_array_equal(X[:, 0], x)


def test_jit_and_vmap_equal_eager_and_loops():
    rng = np.random.default_rng(4)
    As = np.stack([random_matrix(rng, (4, 4), "min", low=0.0) for _ in range(5)])
    eager = [np.asarray(mp.star(a).star) for a in As]
    batched = jax.jit(jax.vmap(lambda a: mp.star(a).star))(As)
    np.testing.assert_array_equal(np.asarray(batched), np.stack(eager))
    prod = jax.jit(jax.vmap(mp.matmul))(As, As)
    np.testing.assert_array_equal(np.asarray(prod), np.stack([ref_matmul(a, a, "min") for a in As]))


def test_grad_equals_finite_differences_away_from_ties():
    rng = np.random.default_rng(5)
    A = rng.uniform(0.0, 3.0, (4, 4))
    A[rng.random((4, 4)) < 0.3] = INF
    b = rng.uniform(0.0, 2.0, 4)

    def f(a, bb):  # a weighted sum of the star's finite entries times b: piecewise linear
        x = mp.matmul(mp.star(a).star, bb)
        return jnp.sum(jnp.arange(1.0, 5.0) * x)

    ga, gb = jax.grad(f, argnums=(0, 1))(jnp.asarray(A), jnp.asarray(b))
    h = 1e-6
    for i, j in itertools.product(range(4), range(4)):
        if np.isinf(A[i, j]):
            continue
        d = np.zeros_like(A)
        d[i, j] = h
        fd = (f(A + d, b) - f(A - d, b)) / (2 * h)
        assert float(ga[i, j]) == pytest.approx(float(fd), abs=1e-6)
    for i in range(4):
        d = np.zeros(4)
        d[i] = h
        assert float(gb[i]) == pytest.approx(float((f(A, b + d) - f(A, b - d)) / (2 * h)), abs=1e-6)
    assert np.isfinite(np.asarray(ga)).all()


def test_tie_rule_is_the_mean_of_the_tied_terms():
    g = jax.grad(lambda a: mp.matmul(a[None, :], jnp.zeros((2, 1)))[0, 0])(jnp.array([1.0, 1.0]))
    np.testing.assert_allclose(np.asarray(g), [0.5, 0.5])


def test_bad_arguments():
    with pytest.raises(ValueError, match="semiring"):
        mp.matmul(np.zeros((2, 2)), np.zeros((2, 2)), "plus")
    with pytest.raises(ValueError, match="chain"):
        mp.matmul(np.zeros((2, 3)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="integer"):
        mp.matrix_power(np.zeros((2, 2)), -1)
