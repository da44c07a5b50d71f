"""Linear MPC with outputs: output weights and bounds through C, previews, steady-state targets and
the offset-free output-feedback controller (disturbance model + stationary Kalman filter).

The QP oracle is an independent sparse-form problem (inputs, states and slacks as variables, the
dynamics with the known disturbance as equality rows, the target from ``numpy.linalg.solve``),
solved by Clarabel.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import qp_data
import scipy.linalg

import jaxctl
from jaxctl.controllers import condensed_mpc, linear_mpc
from jaxctl.solvers import QPSettings, QPStatus, solve_qp

N = 6
RNG = np.random.default_rng(3)
A3 = np.array([[0.9, 0.2, 0.0], [0.0, 0.7, 0.1], [0.05, 0.0, 0.8]])
B3 = np.array([[1.0, 0.0], [0.3, 0.5], [0.0, 1.0]])
C3 = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, -0.4]])
E3 = np.array([[0.2], [0.0], [0.5]])
Q2, R2 = np.diag([2.0, 1.0]), 0.1 * np.eye(2)
MODEL = dict(A=A3, B=B3, C=C3, Q=Q2, R=R2, N=N)


def sparse_output_qp(x0, u_prev, r, w, d, *, P_f, R_delta, u_max, y_max, soft):
    """``w = (u_0..u_{N-1}, x_1..x_N, s_y)``; cost and rows of :class:`CondensedMPC`'s docstring,
    written out in the sparse form. Returns ``(P, q, G, l, u)``."""
    n_x, n_u = B3.shape
    n_y = C3.shape[0]
    nU, nX = N * n_u, N * n_x
    n = nU + nX + n_y
    iu = lambda k: slice(k * n_u, (k + 1) * n_u)  # noqa: E731
    ix = lambda k: slice(nU + k * n_x, nU + (k + 1) * n_x)  # noqa: E731
    i_s = slice(nU + nX, n)
    M = np.block([[np.eye(n_x) - A3, -B3], [C3, np.zeros((n_y, n_u))]])
    xs_us = np.linalg.solve(M, np.concatenate([E3 @ w[-1], r[-1] - d]))
    x_s, u_s = xs_us[:n_x], xs_us[n_x:]
    P, q = np.zeros((n, n)), np.zeros(n)
    for k in range(N):
        P[iu(k), iu(k)] += R2 + R_delta
        q[iu(k)] -= R2 @ u_s
        if k:
            P[iu(k), iu(k - 1)] -= R_delta
            P[iu(k - 1), iu(k)] -= R_delta
            P[iu(k - 1), iu(k - 1)] += R_delta
        if k < N - 1:  # (C x + d - r)' Q (C x + d - r)
            P[ix(k), ix(k)] += C3.T @ Q2 @ C3
            q[ix(k)] += C3.T @ Q2 @ (d - r[k])
        else:
            P[ix(k), ix(k)] += P_f
            q[ix(k)] -= P_f @ x_s
    q[iu(0)] -= R_delta @ u_prev
    l1, quad = soft
    P[i_s, i_s] += quad * np.eye(n_y)
    q[i_s] += l1
    rows, lo, hi = [], [], []

    def row(coef, a, b):
        G = np.zeros((len(a), n))
        for Mk, sl in coef:
            G[:, sl] += Mk
        rows.append(G), lo.append(np.asarray(a, float)), hi.append(np.asarray(b, float))

    inf = np.full(n_y, np.inf)
    for k in range(N):
        coef = [(np.eye(n_x), ix(k)), (-B3, iu(k))] + ([(-A3, ix(k - 1))] if k else [])
        rhs = E3 @ w[k] + (A3 @ x0 if k == 0 else 0.0)
        row(coef, rhs, rhs)
        row([(np.eye(n_u), iu(k))], np.full(n_u, -u_max), np.full(n_u, u_max))
        row([(C3, ix(k)), (-np.eye(n_y), i_s)], -inf, y_max - d)
    row([(np.eye(n_y), i_s)], np.zeros(n_y), inf)
    return P, q, np.vstack(rows), np.concatenate(lo), np.concatenate(hi)


def test_output_weights_bounds_preview_and_disturbance_equal_the_sparse_qp():
    kw = dict(R_delta=0.3 * np.eye(2), u_min=-1.5, u_max=1.5, y_max=np.array([0.3, 0.2]), soft=(5.0, 1.0))
    mpc = condensed_mpc(**MODEL, **kw, E=E3)
    P_f = np.asarray(mpc.Qb[-3:, -3:])
    np.testing.assert_allclose(P_f, scipy.linalg.solve_discrete_are(A3, B3, C3.T @ Q2 @ C3, R2), rtol=1e-9)
    active = []
    for _ in range(3):
        x0, u_prev, d = RNG.normal(size=3), RNG.normal(size=2), 0.2 * RNG.normal(size=2)
        r = np.cumsum(0.3 * RNG.normal(size=(N, 2)), axis=0)  # a preview that moves over the horizon
        w = RNG.normal(size=(N, 1))
        prob = mpc.qp(jnp.asarray(x0), jnp.asarray(r), jnp.asarray(u_prev), jnp.asarray(w), jnp.asarray(d))
        sol = solve_qp(prob, QPSettings(eps_abs=1e-10, eps_rel=1e-10))
        assert int(sol.status) == QPStatus.SUCCESS
        P, q, G, lo, hi = sparse_output_qp(x0, u_prev, r, w, d, P_f=P_f, R_delta=kw["R_delta"],
                                           u_max=1.5, y_max=kw["y_max"], soft=kw["soft"])  # fmt: skip
        ref, _, st, _ = qp_data.clarabel_solve(P, q, G, lo, hi, tol=1e-10)
        assert st == "Solved"
        np.testing.assert_allclose(sol.x[: 2 * N], ref[: 2 * N], atol=1e-6)
        np.testing.assert_allclose(sol.x[2 * N :], ref[-2:], atol=1e-6)  # the output slacks
        y = np.asarray(mpc.Sx @ x0 + mpc.Su @ sol.x + mpc.Sw @ w.ravel()).reshape(N, 3) @ C3.T + d
        active.append(np.any(y >= kw["y_max"] - 1e-6) or np.any(np.abs(ref[: 2 * N]) >= 1.5 - 1e-6))
    assert any(active)  # the output or input bounds bind in some trial


def test_unconstrained_output_mpc_is_lqr_about_the_target():
    mpc = condensed_mpc(**MODEL)
    r, x0 = np.array([1.0, -0.5]), np.array([0.3, -0.2, 0.4])
    x_s, u_s = (np.asarray(v) for v in mpc.target(jnp.asarray(r)))
    np.testing.assert_allclose(C3 @ x_s, r, atol=1e-12)
    np.testing.assert_allclose(A3 @ x_s + B3 @ u_s, x_s, atol=1e-12)
    S = scipy.linalg.solve_discrete_are(A3, B3, C3.T @ Q2 @ C3, R2)
    K = np.linalg.solve(R2 + B3.T @ S @ B3, B3.T @ S @ A3)
    prob = mpc.qp(jnp.asarray(x0), jnp.asarray(r))
    U = -np.linalg.solve(np.asarray(prob.P), np.asarray(prob.q))
    # the stage weight on y differs from the terminal DARE weight only on the target, so the first move
    # of an N-step problem with P_f = DARE is the LQR move about (x_s, u_s)
    np.testing.assert_allclose(U[:2], u_s - K @ (x0 - x_s), atol=1e-9)


def _mismatched_plant():
    """The 'true' plant: gains 20 % higher and one pole slower than the model; same sizes."""
    A = A3.copy()
    A[1, 1] = 0.78
    return jaxctl.state_space(A, 1.2 * B3, C3, E=E3, dt=1.0)


def _output_loop(ctrl, steps=60, x0=None, d_at=20, plant=None):
    plant = _mismatched_plant() if plant is None else plant
    x0 = jnp.zeros(3) if x0 is None else x0
    ref = jnp.broadcast_to(jnp.array([0.5, -0.3]), (steps, 2))
    dist = jnp.where(jnp.arange(steps)[:, None] >= d_at, 0.4, 0.0)  # an unmeasured step
    return jaxctl.simulate(plant, ctrl, x0, ref, dist, steps=steps)


def test_output_feedback_tracks_without_offset_under_mismatch_and_a_step_disturbance():
    # the output-disturbance model rejects a state disturbance at the plant's own pace (DMC-like):
    # long runs, so that the offset left is the test's tolerance, not the transient
    traj = _output_loop(linear_mpc(**MODEL, u_min=-3.0, u_max=3.0), steps=300, d_at=150)
    err = np.abs(np.asarray(traj.y) - np.array([0.5, -0.3])).max(axis=1)
    assert err[149] < 1e-5 and err[150:160].max() > 1e-2  # settled, then knocked off by the step
    assert err[-1] < 1e-4  # 300 samples: the offset left decays with the slowest plant pole
    assert np.all(np.asarray(traj.controller_state.solution.status) == QPStatus.SUCCESS)
    # full state feedback on the model's state target (no disturbance model) keeps an offset
    x_s, _ = condensed_mpc(**MODEL).target(jnp.array([0.5, -0.3]))
    full = linear_mpc(A3, B3, C3.T @ Q2 @ C3, R2, N, u_min=-3.0, u_max=3.0)
    true = _mismatched_plant()
    plant = jaxctl.state_space(true.A, true.B, E=E3, dt=1.0)
    steps = 300
    dist = jnp.where(jnp.arange(steps)[:, None] >= 150, 0.4, 0.0)
    x = jaxctl.simulate(plant, full, jnp.zeros(3), jnp.broadcast_to(x_s, (steps, 3)), dist, steps=steps).x
    assert np.abs(C3 @ np.asarray(x[-1]) - np.array([0.5, -0.3])).max() > 1e-2


def test_output_bounds_hold_in_closed_loop_and_soft_ones_survive_an_infeasible_start():
    y_max = np.array([0.55, 0.5])
    traj = _output_loop(linear_mpc(**MODEL, u_min=-3.0, u_max=3.0, y_max=y_max, soft=(100.0, 1.0)),
                        x0=jnp.array([1.5, 0.0, 0.0]))  # fmt: skip
    y = np.asarray(traj.y)
    assert y[0, 0] > y_max[0]  # starts outside its bound: hard bounds would be infeasible
    assert np.all(np.asarray(traj.controller_state.solution.status) == QPStatus.SUCCESS)
    assert np.all(y[5:19] <= y_max + 1e-3)


def test_output_feedback_jit_equals_eager_and_vmap_equals_a_loop():
    ctrl = linear_mpc(**MODEL, u_min=-3.0, u_max=3.0, R_delta=0.1 * np.eye(2))
    x0s = jnp.asarray(RNG.normal(size=(3, 3)))
    run = lambda x0: _output_loop(ctrl, steps=25, x0=x0).u  # noqa: E731
    batch = jax.jit(jax.vmap(run))(x0s)
    for i in range(3):
        np.testing.assert_allclose(batch[i], run(x0s[i]), atol=1e-7)


def test_gradient_in_the_observer_gain_and_output_weight_matches_central_differences():
    def cost(theta):
        gain = jnp.concatenate([0.5 * jnp.eye(3, 2), jnp.exp(theta[0]) * jnp.eye(2)])
        ctrl = linear_mpc(A3, B3, jnp.diag(jnp.exp(theta[1:])), R2, N, C=C3, u_min=-3.0, u_max=3.0,
                          observer_gain=gain)  # fmt: skip
        tr = _output_loop(ctrl, steps=30)
        return jnp.sum((tr.y - jnp.array([0.5, -0.3])) ** 2)

    theta = jnp.array([np.log(0.7), np.log(2.0), 0.0])
    g = jax.grad(cost)(theta)
    f = jax.jit(cost)
    h = 1e-5
    fd = np.array([(f(theta.at[i].add(h)) - f(theta.at[i].add(-h))) / (2 * h) for i in range(3)])
    assert np.all(np.abs(fd) > 1e-4)
    np.testing.assert_allclose(g, fd, rtol=1e-4)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(C=None, y_max=1.0), "give C as well"),
        (dict(Q=np.eye(3)), "Q must have shape"),
        (dict(C=np.ones((2, 4))), "C must have shape"),
        (dict(A=np.diag([1.0, 0.5, 0.5]), B=np.eye(3, 2)[::-1], C=np.eye(3)[1:]), "target is not unique"),
        (dict(y_min=1.0, y_max=0.0), "lower bound"),
    ],
)
def test_bad_output_inputs_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        condensed_mpc(**(MODEL | kw))


def test_bad_observer_inputs_raise():
    with pytest.raises(ValueError, match="give C"):
        linear_mpc(A3, B3, np.eye(3), R2, N, noise=(np.eye(3), np.eye(3)))
    with pytest.raises(ValueError, match="disturbance must be 'output' or 'input'"):
        linear_mpc(**MODEL, disturbance="state")
    with pytest.raises(ValueError, match="observer_gain must have shape"):
        linear_mpc(**MODEL, observer_gain=np.ones((3, 2)))
    with pytest.raises(ValueError, match="preview"):
        ctrl = linear_mpc(**MODEL)
        ctrl.init(jnp.zeros(2), jnp.zeros(3))
