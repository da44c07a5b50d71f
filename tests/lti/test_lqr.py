"""lqr/dlqr/lqe/dlqe/place/ctrb/obsv against python-control and scipy; jit/vmap/grad; compiles; errors."""

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal as ss
from helpers import TraceCounter, central_difference

import jaxctl
from jaxctl.lti import ctrb, dlqe, dlqr, lqe, lqr, obsv, place

RNG = np.random.default_rng(7)
A = RNG.normal(size=(4, 4))
B = RNG.normal(size=(4, 2))
B1 = B[:, :1]
C = RNG.normal(size=(2, 4))
G = RNG.normal(size=(4, 3))
Q = np.diag([1.0, 2.0, 0.5, 1.0])
R = np.array([[1.0, 0.2], [0.2, 0.5]])
N = 0.1 * RNG.normal(size=(4, 2))
AD = 0.9 * A / np.max(np.abs(np.linalg.eigvals(A))) + 0.2 * np.eye(4)  # discrete, some unstable modes
POLES = np.array([-1.0, -2.0, -1.5 + 1.0j, -1.5 - 1.0j])


def _rel(a, b):
    return np.max(np.abs(np.asarray(a) - b)) / max(1.0, np.max(np.abs(b)))


def _match_poles(got, want, tol):
    got, want = list(np.asarray(got)), list(want)
    for w in want:  # greedy matching, robust to ordering and rounding
        i = int(np.argmin([abs(g - w) for g in got]))
        assert abs(got.pop(i) - w) < tol * (1 + abs(w)), (got, w)


def test_lqr_dlqr_against_python_control():
    for ours, theirs, a in ((lqr, control.lqr, A), (dlqr, control.dlqr, AD)):
        K, S, E = ours(a, B, Q, R, N)
        Kc, Sc, Ec = theirs(a, B, Q, R, N)
        assert _rel(K, Kc) < 1e-10 and _rel(S, Sc) < 1e-10
        _match_poles(E, Ec, 1e-8)
    sys_c = jaxctl.state_space(A, B)
    sys_d = jaxctl.state_space(AD, B, dt=0.1)
    np.testing.assert_allclose(lqr(sys_c, Q, R).K, lqr(A, B, Q, R).K, rtol=1e-12)
    np.testing.assert_allclose(lqr(sys_d, Q, R).K, dlqr(AD, B, Q, R).K, rtol=1e-12)  # routed to dlqr
    np.testing.assert_allclose(dlqr(sys_d, Q, R, N).S, dlqr(AD, B, Q, R, N).S, rtol=1e-12)


def test_lqe_dlqe_against_python_control():
    QN, RN = np.diag([1.0, 0.5, 2.0]), np.array([[0.3, 0.05], [0.05, 0.2]])
    for ours, theirs, a in ((lqe, control.lqe, A), (dlqe, control.dlqe, AD)):
        L, P, E = ours(a, G, C, QN, RN)
        Lc, Pc, Ec = theirs(a, G, C, QN, RN)
        assert _rel(L, Lc) < 1e-10 and _rel(P, Pc) < 1e-10
        _match_poles(E, Ec, 1e-8)
    # cross-covariance NN (python-control does not implement it): check the defining equations
    NN = 0.05 * RNG.normal(size=(3, 2))
    L, P, _ = dlqe(AD, G, C, QN, RN, NN)
    W = G @ NN
    np.testing.assert_allclose(L, (AD @ P @ C.T + W) @ np.linalg.inv(C @ P @ C.T + RN), atol=1e-10)
    res = AD @ P @ AD.T - P - L @ (C @ P @ AD.T + W.T) + G @ QN @ G.T
    np.testing.assert_allclose(res, 0, atol=1e-10)
    L, P, _ = lqe(A, G, C, QN, RN, NN)
    np.testing.assert_allclose(L, (P @ C.T + W) @ np.linalg.inv(RN), atol=1e-10)
    sys_d = jaxctl.state_space(AD, G, C, dt=0.1)
    np.testing.assert_allclose(lqe(sys_d, QN, RN).L, dlqe(AD, G, C, QN, RN).L, rtol=1e-12)


def test_ctrb_obsv():
    np.testing.assert_allclose(ctrb(A, B), control.ctrb(A, B), rtol=1e-12)
    np.testing.assert_allclose(obsv(A, C), control.obsv(A, C), rtol=1e-12)
    assert ctrb(A, B[:, 0]).shape == (4, 4)


def test_place_siso_matches_python_control_and_ackermann():
    K = place(A, B1, POLES)
    assert _rel(K, control.place(A, B1, POLES)) < 1e-9
    _match_poles(np.linalg.eigvals(A - B1 @ np.asarray(K)), POLES, 1e-9)
    # Ackermann: K = e_n^T ctrb^{-1} p(A)
    coeffs = np.real(np.poly(POLES))
    pA = sum(c * np.linalg.matrix_power(A, 4 - i) for i, c in enumerate(coeffs))
    np.testing.assert_allclose(K, np.linalg.solve(control.ctrb(A, B1), pA)[-1:], rtol=1e-8)


@pytest.mark.parametrize(
    "poles",
    [POLES, np.array([-1.0, -1.0, -2.0, -2.0]), np.array([-1 + 2j, -1 - 2j, -1 + 1j, -1 - 1j])],
)
def test_place_mimo_closed_loop_matches_scipy(poles):
    K = np.asarray(place(A, B, poles))
    assert K.dtype == np.float64
    scipy_poles = ss.place_poles(A, B, poles).computed_poles
    _match_poles(np.linalg.eigvals(A - B @ K), scipy_poles, 1e-7)
    _match_poles(np.linalg.eigvals(A - B @ K), poles, 1e-7)


def test_place_at_open_loop_eigenvalue():
    a, b = np.diag([-1.0, -2.0, 0.0]), np.ones((3, 1))
    K = place(a, b, [-1.0, -2.0, -3.0])
    _match_poles(np.linalg.eigvals(a - b @ np.asarray(K)), [-1.0, -2.0, -3.0], 1e-10)


def _designs(a, p):
    return lqr(a, B, Q, R, N), dlqr(0.3 * a, B, Q, R), place(a, B, p)


def test_jit_vmap_equal_eager_loop_and_no_recompile():
    """jit(vmap(...)) over different plants and poles == an eager loop; new values compile nothing."""
    counter = TraceCounter(jax.vmap(_designs))
    f = jax.jit(counter)
    for shift in (0.0, 0.5):
        As = np.stack([A, A + 0.2, A - 0.3 * np.eye(4)]) + shift
        Ps = np.stack([POLES, POLES - 1.0, np.array([-1.0, -2.0, -3.0, -4.0])]) - shift
        got = jax.tree_util.tree_leaves(f(As, Ps))
        for i in range(3):
            for g, w in zip(got, jax.tree_util.tree_leaves(_designs(As[i], Ps[i]))):
                np.testing.assert_allclose(g[i], w, rtol=1e-8, atol=1e-10)
    assert counter.count == 1 and f._cache_size() == 1


def _check_grads(f, args):
    """grad of scalar ``f`` vs central differences; value and gradient share one compile."""
    value_and_grad = jax.jit(jax.value_and_grad(f, argnums=tuple(range(len(args)))))
    grads = value_and_grad(*args)[1]
    for i, x in enumerate(args):
        fd = central_difference(lambda xi, i=i: value_and_grad(*args[:i], xi, *args[i + 1 :])[0], x)
        assert np.max(np.abs(grads[i] - fd)) < 1e-6 * max(1.0, np.max(np.abs(fd))), i


def _lq_cost(design):
    def f(a, b, q, r):  # closed-loop cost trace(S) plus gain size
        K, S, _ = design(a, b, q, r)
        return jnp.trace(S) + 0.1 * jnp.sum(K**2)

    return f


def test_lqr_gradients_match_finite_differences():
    _check_grads(_lq_cost(lqr), (A[:3, :3], B[:3], Q[:3, :3], R))


def test_dlqr_gradients_match_finite_differences():
    _check_grads(_lq_cost(dlqr), (0.5 * A[:3, :3], B[:3], Q[:3, :3], R))


def test_place_gradients_match_finite_differences():
    def f(a, b, s):
        s = s.astype(jnp.complex128)  # strict promotion: cast real parameters explicitly
        return jnp.sum(place(a, b, jnp.stack([s, -2.0 + 1.0j * s, -2.0 - 1.0j * s])) ** 2)

    _check_grads(f, (A[:3, :3], B[:3], np.array(-1.0)))


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match="B must"):
        lqr(A, B[:3], Q, R)
    with pytest.raises(ValueError, match="weights"):
        lqr(A, B, Q)
    with pytest.raises(ValueError, match="continuous"):
        dlqr(jaxctl.state_space(A, B), Q, R)
    with pytest.raises(ValueError, match="Riccati"):
        lqr(np.diag([1.0, 2.0]), np.array([[1.0], [0.0]]), np.eye(2), np.eye(1))  # unstabilisable
    with pytest.raises(ValueError, match="controllable"):
        place(np.diag([1.0, 2.0]), np.array([[1.0], [0.0]]), [-1.0, -2.0])
    with pytest.raises(ValueError, match="conjugate"):
        place(A, B, np.array([-1.0, -2.0, -1 + 1j, -3.0]))
    with pytest.raises(ValueError, match="repeated"):
        place(A, B1, np.array([-1.0, -1.0, -2.0, -3.0]))
    with pytest.raises(ValueError, match="poles must have shape"):
        place(A, B, POLES[:3])
    with pytest.raises(ValueError, match="QN must"):
        lqe(A, G, C, np.eye(2), np.eye(2))
