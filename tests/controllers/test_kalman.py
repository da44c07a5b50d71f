"""Kalman filter against a NumPy transcription and dlqe; LQG closed loops; jit/vmap/grad; errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import TraceCounter, central_difference

import jaxctl
from jaxctl.controllers._kalman import (
    KalmanState,
    LQGState,
    kalman_filter,
    kalman_init,
    kalman_predict,
    kalman_update,
    lqg,
)
from jaxctl.lti import dlqe, dlqr

A = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [-0.05, 0.0, 0.98]])
B = np.array([[0.0], [0.005], [0.1]])
C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
D = np.array([[0.0], [0.2]])
Q = np.diag([1e-3, 2e-3, 1e-2])
R = np.diag([0.05, 0.1])
X0, P0 = np.array([0.5, 0.0, -0.2]), 0.5 * np.eye(3)
T = 100


def _simulate_data(seed):
    rng = np.random.default_rng(seed)
    x, xs, ys = rng.multivariate_normal(X0, P0), [], []
    us = np.sin(0.3 * np.arange(T))[:, None]
    for k in range(T):
        xs.append(x)
        ys.append(C @ x + D @ us[k] + rng.multivariate_normal(np.zeros(2), R))
        x = A @ x + B @ us[k] + rng.multivariate_normal(np.zeros(3), Q)
    return np.array(xs), np.array(ys), us


def numpy_kalman(ys, us):
    """Plain transcription of the documented update-then-predict recursion."""
    x, P, ll, means, covs = X0.copy(), P0.copy(), 0.0, [], []
    for y, u in zip(ys, us):
        e = y - C @ x - D @ u
        S = C @ P @ C.T + R
        ll -= 0.5 * (e @ np.linalg.solve(S, e) + np.log(np.linalg.det(S)) + len(y) * np.log(2 * np.pi))
        M = P @ C.T @ np.linalg.inv(S)
        x = x + M @ e
        P = (np.eye(3) - M @ C) @ P
        means.append(x)
        covs.append(P)
        x, P = A @ x + B @ u, A @ P @ A.T + Q
    return np.array(means), np.array(covs), ll


def _filter(ys, us, q=1.0):
    return kalman_filter(A, C, q * Q, R, X0, P0, ys, B=B, D=D, us=us)


def test_filter_matches_numpy_and_dlqe():
    xs, ys, us = _simulate_data(0)
    res = _filter(ys, us)
    means, covs, ll = numpy_kalman(ys, us)
    np.testing.assert_allclose(res.means, means, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res.covariances, covs, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.log_likelihood, ll, rtol=1e-10)
    # the estimate beats the raw measurements on the measured states
    assert np.mean((res.means[:, [0, 2]] - xs[:, [0, 2]]) ** 2) < np.mean((ys - xs[:, [0, 2]]) ** 2)
    # the covariance converges to the stationary filter of dlqe (a-priori P, filtered P - M C P)
    _, Pss, _ = dlqe(A, np.eye(3), C, Q, R)
    Pss = np.asarray(Pss)
    Pf = Pss - Pss @ C.T @ np.linalg.solve(C @ Pss @ C.T + R, C @ Pss)
    np.testing.assert_allclose(res.covariances[-1], Pf, rtol=1e-6, atol=1e-10)


def test_single_steps():
    st = kalman_init(X0, P0)
    assert isinstance(st, KalmanState)
    y, u = np.array([0.3, -0.1]), np.array([0.5])
    up = kalman_update(st, y, C, R, D, u)
    M = P0 @ C.T @ np.linalg.inv(C @ P0 @ C.T + R)
    np.testing.assert_allclose(up.x, X0 + M @ (y - C @ X0 - D @ u), rtol=1e-12)
    np.testing.assert_allclose(up.P, (np.eye(3) - M @ C) @ P0, rtol=1e-10, atol=1e-14)
    pr = kalman_predict(up, A, Q, B, u)
    np.testing.assert_allclose(pr.x, A @ up.x + B @ u, rtol=1e-12)
    np.testing.assert_allclose(pr.P, A @ up.P @ A.T + Q, rtol=1e-12)


def test_jit_vmap_grad_and_no_recompile():
    data = [_simulate_data(s) for s in range(3)]
    ys, us = np.stack([d[1] for d in data]), np.stack([d[2] for d in data])
    counter = TraceCounter(jax.vmap(_filter))
    f = jax.jit(counter)  # jit(vmap(filter)) == eager loop; a second batch compiles nothing
    for batch in (slice(0, 2), slice(1, 3)):
        got = f(ys[batch], us[batch])
        for i, k in enumerate(range(3)[batch]):
            for g, w in zip(got, _filter(ys[k], us[k])):
                np.testing.assert_allclose(g[i], w, rtol=1e-11, atol=1e-13)
    assert counter.count == 1 and f._cache_size() == 1
    # gradient of the log-likelihood w.r.t. the process-noise scale
    nll = jax.jit(jax.value_and_grad(lambda q: -_filter(ys[0], us[0], q).log_likelihood))
    fd = central_difference(lambda q: nll(q)[0], np.array(1.3))
    np.testing.assert_allclose(nll(np.array(1.3))[1], fd, rtol=1e-6)  # same signature: no recompile


def _closed_loop(ctrl, a, b, c, d, x0, r, steps=150):
    """Plant x+ = A x + B u, measured y = C x + D u_last (as jaxctl.simulate measures)."""
    u0 = jnp.zeros(b.shape[1])

    def body(carry, t):
        x, cstate, u_last = carry
        y = c @ x + d @ u_last
        u, cstate = ctrl.step(cstate, y, r, t)
        return (a @ x + b @ u, cstate, u), (x, y, cstate.x_hat)

    init = (jnp.asarray(x0), ctrl.init(c @ x0, r), u0)
    return jax.lax.scan(body, init, 0.1 * jnp.arange(steps, dtype=jnp.float64))[1]


A2 = np.array([[1.1, 0.1], [0.0, 0.95]])  # open-loop unstable
B2 = np.array([[0.0], [0.1]])
C2 = np.array([[1.0, 0.0]])


@pytest.mark.parametrize("stationary", [True, False])
@pytest.mark.parametrize("feedthrough", [0.0, 0.3])
def test_lqg_stabilises_and_tracks(stationary, feedthrough):
    D2 = np.array([[feedthrough]])
    plant = jaxctl.state_space(A2, B2, C2, D2, dt=0.1)
    K = dlqr(plant, np.eye(2), np.eye(1)).K
    if stationary:
        ctrl = lqg(plant, K, dlqe(A2, np.eye(2), C2, 0.01 * np.eye(2), 0.1 * np.eye(1)).L)
    else:
        ctrl = lqg((A2, B2, C2, D2), K, Q=0.01 * np.eye(2), R=0.1 * np.eye(1))
    loop = jax.jit(lambda x0, r: _closed_loop(ctrl, A2, B2, C2, D2, x0, r))
    xs, ys, xh = loop(np.array([1.0, -1.0]), np.zeros(1))  # regulation from a wrong initial estimate
    assert np.max(np.abs(xs[-1])) < 1e-3 and np.max(np.abs(xh[-1] - xs[-1])) < 1e-3
    xs, ys, _ = loop(np.zeros(2), np.ones(1))  # step reference; default N gives unit DC gain
    np.testing.assert_allclose(ys[-1], [1.0], atol=1e-3)
    assert isinstance(ctrl.init(ys[0], jnp.ones(1)), LQGState)


def test_lqg_bad_inputs():
    K = np.ones((1, 2))
    with pytest.raises(ValueError, match="discrete"):
        lqg(jaxctl.state_space(A2, B2, C2), K, np.ones((2, 1)))
    with pytest.raises(ValueError, match="K must"):
        lqg((A2, B2, C2), np.ones((2, 2)), np.ones((2, 1)))
    with pytest.raises(ValueError, match="L must"):
        lqg((A2, B2, C2), K, np.ones((1, 2)))
    with pytest.raises(ValueError, match="needs Q and R"):
        lqg((A2, B2, C2), K)
    with pytest.raises(ValueError, match="pass N"):
        lqg((A2, B2, np.eye(2)), K, np.ones((2, 2)))
    with pytest.raises(ValueError, match="x0 must"):
        kalman_init(np.zeros((2, 1)), np.eye(2))
    with pytest.raises(ValueError, match="ys must"):
        kalman_filter(A, C, Q, R, X0, P0, np.zeros((5, 3)))
