"""lyap/dlyap/care/dare: scipy and python-control oracles, benchmarks, jit/vmap/grad, compiles, errors."""

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl
from helpers import TraceCounter, central_difference
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxctl
from jaxctl import (
    RiccatiStatus,
    care,
    dare,
    dlyap,
    lyap,
    solve_care,
    solve_dare,
)


def _system(seed, n=4, m=2, discrete=False):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    if discrete:
        A = A / (1.2 * np.max(np.abs(np.linalg.eigvals(A)))) + 0.3 * np.eye(n)  # some unstable modes
    B = rng.normal(size=(n, m))
    F = rng.normal(size=(n, n))
    Q = F @ F.T / n + 0.1 * np.eye(n)
    H = rng.normal(size=(m, m))
    R = H @ H.T + np.eye(m)
    S = 0.1 * rng.normal(size=(n, m))
    return A, B, Q, R, S


def _stable(seed, n=4, discrete=False):
    A = np.random.default_rng(seed).normal(size=(n, n))
    if discrete:
        return 0.9 * A / np.max(np.abs(np.linalg.eigvals(A)))
    return A - (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)


# Benchmarks in the style of CAREX / DAREX (Benner, Laub & Mehrmann 1995/1996): (A, B, Q, R).
CAREX = {
    # Laub 1979 ex. 1, double integrator; X = [[2, 1], [1, 2]].
    "laub1": ([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0], [0.0, 2.0]], [[1.0]]),
    # Laub 1979 ex. 2; X = (1 + sqrt 2) Q.
    "laub2": ([[4.0, 3.0], [-4.5, -3.5]], [[1.0], [-1.0]], [[9.0, 6.0], [6.0, 4.0]], [[1.0]]),
    # CAREX 2.2-style: R nearly singular (cond ~ 1e7), Q = c^T c rank one.
    "ill_R": (
        [[-0.1, 0.0], [0.0, -0.02]],
        [[0.1, 0.0], [0.001, 0.01]],
        [[100.0, 1000.0], [1000.0, 10000.0]],
        [[1.0 + 1e-6, 1.0], [1.0, 1.0]],
    ),
    # Double integrator with tiny state weight: closed-loop poles close to the imaginary axis.
    "tiny_Q": ([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1e-8, 0.0], [0.0, 1e-8]], [[1.0]]),
}
DAREX = {
    # DAREX 1.1-style (same data as Laub ex. 2, discrete).
    "darex1": ([[4.0, 3.0], [-4.5, -3.5]], [[1.0], [-1.0]], [[9.0, 6.0], [6.0, 4.0]], [[1.0]]),
    # Discretised double integrator (poles at 1) with a tiny state weight: slow, near-marginal.
    "near_marginal": ([[1.0, 0.1], [0.0, 1.0]], [[0.005], [0.1]], [[1e-10, 0.0], [0.0, 1e-10]], [[1.0]]),
    # Nilpotent chain, rank-deficient Q.
    "chain": (
        np.eye(4, k=1).tolist(),
        [[0.0], [0.0], [0.0], [1.0]],
        np.diag([1.0, 0, 0, 0]).tolist(),
        [[1.0]],
    ),
}


def _rel(a, b):
    return np.max(np.abs(np.asarray(a) - b)) / max(1.0, np.max(np.abs(b)))


def test_lyap_and_sylvester_against_scipy():
    A, Q = _stable(0), _system(0)[2]
    assert _rel(lyap(A, Q), sl.solve_continuous_lyapunov(A, -Q)) < 1e-12
    assert _rel(lyap(A, Q), control.lyap(A, Q)) < 1e-12
    Qs, C = np.random.default_rng(1).normal(size=(2, 3, 3)), np.ones((4, 3))
    assert _rel(lyap(A, Qs[0], C), sl.solve_sylvester(A, Qs[0], -C)) < 1e-12


def test_dlyap_and_stein_against_scipy():
    A, Q = _stable(0, discrete=True), _system(0)[2]
    assert _rel(dlyap(A, Q), sl.solve_discrete_lyapunov(A, Q)) < 1e-12
    assert _rel(dlyap(A, Q), control.dlyap(A, Q)) < 1e-12
    Qm, C = 0.5 * np.eye(3) + 0.1, np.arange(12.0).reshape(4, 3)
    X = np.asarray(dlyap(A, Qm, C))
    np.testing.assert_allclose(A @ X @ Qm.T - X + C, 0, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_care_dare_random_against_scipy_and_control(seed):
    A, B, Q, R, S = _system(seed)
    X, L, G = care(A, B, Q, R, S)
    Xs = sl.solve_continuous_are(A, B, Q, R, s=S)
    assert _rel(X, Xs) < 1e-11
    np.testing.assert_allclose(G, np.linalg.solve(R, B.T @ Xs + S.T), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(L), np.sort_complex(np.linalg.eigvals(A - B @ G)), atol=1e-9)
    Xc, _, Gc = control.care(A, B, Q, R)
    assert _rel(care(A, B, Q, R).X, Xc) < 1e-11 and _rel(care(A, B, Q, R).G, Gc) < 1e-11

    A, B, Q, R, S = _system(seed, discrete=True)
    X, L, G = dare(A, B, Q, R, S)
    Xs = sl.solve_discrete_are(A, B, Q, R, s=S)
    assert _rel(X, Xs) < 1e-11
    np.testing.assert_allclose(G, np.linalg.solve(B.T @ Xs @ B + R, B.T @ Xs @ A + S.T), atol=1e-10)
    assert np.all(np.abs(L) < 1)
    Xc, _, Gc = control.dare(A, B, Q, R)
    assert _rel(dare(A, B, Q, R).X, Xc) < 1e-11 and _rel(dare(A, B, Q, R).G, Gc) < 1e-11


@pytest.mark.parametrize("name", list(CAREX))
def test_carex_benchmarks(name):
    A, B, Q, R = (np.array(M) for M in CAREX[name])
    sol = solve_care(A, B, Q, R)
    assert int(sol.status) == RiccatiStatus.SUCCESS and float(sol.residual) < 1e-12
    assert _rel(sol.X, sl.solve_continuous_are(A, B, Q, R)) < (1e-8 if name == "ill_R" else 1e-11)
    if name == "laub1":
        np.testing.assert_allclose(sol.X, [[2.0, 1.0], [1.0, 2.0]], rtol=1e-13)
    if name == "laub2":
        np.testing.assert_allclose(sol.X, (1 + np.sqrt(2)) * Q, rtol=1e-13)


@pytest.mark.parametrize("name", list(DAREX))
def test_darex_benchmarks(name):
    A, B, Q, R = (np.array(M) for M in DAREX[name])
    sol = solve_dare(A, B, Q, R)
    assert int(sol.status) == RiccatiStatus.SUCCESS and float(sol.residual) < 1e-12
    assert _rel(sol.X, sl.solve_discrete_are(A, B, Q, R)) < 1e-8


def _kernels(A, B, Q, R, S):
    return care(A, B, Q, R, S), dare(0.3 * A, B, Q, R, S), lyap(A - 5.0 * jnp.eye(4), Q), dlyap(0.1 * A, Q)


def test_jit_vmap_equal_eager_loop_and_no_recompile():
    """jit(vmap(kernels)) over a batch of different systems == an eager Python loop; new values reuse
    the compiled program (one trace, one cache entry)."""
    counter = TraceCounter(jax.vmap(_kernels))
    f = jax.jit(counter)
    for batch in ([0, 1, 2], [3, 4, 5]):
        systems = [_system(s) for s in batch]
        got = jax.tree_util.tree_leaves(f(*(np.stack(M) for M in zip(*systems))))
        for i, system in enumerate(systems):
            for g, w in zip(got, jax.tree_util.tree_leaves(_kernels(*system))):
                np.testing.assert_allclose(g[i], w, rtol=1e-11, atol=1e-12)
    assert counter.count == 1 and f._cache_size() == 1


def _check_grads(f, args, forward=False, rtol=1e-6):
    """grad (and optionally jacfwd) of scalar ``f`` vs central differences, one compile for value+grad."""
    argnums = tuple(range(len(args)))
    value_and_grad = jax.jit(jax.value_and_grad(f, argnums=argnums))
    grads = value_and_grad(*args)[1]
    for i, x in enumerate(args):
        fd = central_difference(lambda xi, i=i: value_and_grad(*args[:i], xi, *args[i + 1 :])[0], x)
        assert np.max(np.abs(grads[i] - fd)) < rtol * max(1.0, np.max(np.abs(fd))), i
    if forward:
        for g, fw in zip(grads, jax.jit(jax.jacfwd(f, argnums=argnums))(*args)):
            np.testing.assert_allclose(fw, g, rtol=1e-10, atol=1e-10)


def _cost(solver):
    def f(A, B, Q, R, S):  # a scalar of the solution and of the gain
        X, _, G = solver(A, B, Q, R, S)
        return jnp.trace(X) + jnp.sum(G**2)

    return f


def test_care_gradients_match_finite_differences():
    A, B, Q, R, S = _system(3, n=3, m=2)
    _check_grads(_cost(care), (A, B, Q, R, S), forward=True)


def test_dare_gradients_match_finite_differences():
    A, B, Q, R, S = _system(3, n=3, m=2, discrete=True)
    _check_grads(_cost(dare), (A, B, Q, R, S))


def test_lyapunov_gradients_match_finite_differences():
    A, Q = _stable(4, n=3), _system(4, n=3)[2]
    C = np.arange(6.0).reshape(3, 2)
    Qs = np.array([[-1.0, 0.3], [0.0, -2.0]])

    def f(A, Q):
        return (
            jnp.sum(lyap(A, Q) ** 2)
            + jnp.sum(lyap(A, Qs, C))
            + jnp.sum(dlyap(0.3 * A, Q) ** 2)
            + jnp.sum(dlyap(0.3 * A, 0.5 * Qs, C))
        )

    _check_grads(f, (A, Q))


def test_failures_are_reported():
    A, B = np.diag([1.0, 2.0]), np.array([[1.0], [0.0]])  # mode at 2 is not controllable
    for solve, fn in ((solve_care, care), (solve_dare, dare)):
        sol = solve(A, B, np.eye(2))
        assert int(sol.status) != RiccatiStatus.SUCCESS
        with pytest.raises(ValueError, match="Riccati"):
            fn(A, B, np.eye(2))
        with pytest.raises(ValueError):
            jaxctl.raise_if_failed(sol)
        fn(A, B, np.eye(2), check=False)  # no raise
    status = jax.jit(lambda A, B: solve_care(A, B, jnp.eye(2)).status)(A, B)  # reported inside jit
    assert int(status) == RiccatiStatus.NOT_STABILISING
    assert "stabilisable" in RiccatiStatus.NOT_STABILISING.message


def test_bad_inputs_raise():
    A, B, Q, R, _ = _system(0)
    with pytest.raises(ValueError, match="B must"):
        care(A, B[:3], Q, R)
    with pytest.raises(ValueError, match="R must"):
        care(A, B, Q, np.eye(3))
    with pytest.raises(ValueError, match="square"):
        care(A[:3], B, Q, R)
    with pytest.raises(ValueError, match="non-finite"):
        dare(A, B, Q * np.nan, R)
    with pytest.raises(ValueError, match="positive definite"):
        care(A, B, Q, -R)
    with pytest.raises(ValueError, match="symmetric"):
        dare(A, B, Q + np.triu(np.ones((4, 4)), 1), R)
    with pytest.raises(ValueError, match="Q must"):
        lyap(A, np.eye(3))
    with pytest.raises(ValueError, match="C must"):
        dlyap(A, np.eye(3), np.ones((3, 3)))


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([(2, 1), (4, 2)]))  # shapes compiled elsewhere
def test_random_care_dare_property(seed, nm):
    A, B, Q, R, S = _system(seed, *nm)
    X, _, _ = care(A, B, Q, R, S)
    assert _rel(X, sl.solve_continuous_are(A, B, Q, R, s=S)) < 1e-9
    A, B, Q, R, S = _system(seed, *nm, discrete=True)
    X, _, _ = dare(A, B, Q, R, S)
    assert _rel(X, sl.solve_discrete_are(A, B, Q, R, s=S)) < 1e-9


def test_float32_is_supported():
    A, B, Q, R, S = (M.astype(np.float32) for M in _system(0, n=2, m=1))
    sol = solve_care(A, B, Q, R, S)
    assert sol.X.dtype == np.float32 and int(sol.status) == RiccatiStatus.SUCCESS
    Xs = sl.solve_continuous_are(*(M.astype(float) for M in (A, B, Q, R)), s=S.astype(float))
    assert _rel(sol.X, Xs) < 1e-4
    assert lyap(A - 3.0 * np.eye(2, dtype=np.float32), Q).dtype == np.float32
