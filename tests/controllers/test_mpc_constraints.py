"""Linear MPC's move weight, rate bounds, soft state bounds, terminal set and safe action.

The oracle is an independent per-sample QP in the sparse form (inputs, states and slacks all
variables, the dynamics as equality rows), built here from the model and solved by Clarabel.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import qp_data

import jaxctl
from jaxctl.controllers import condensed_mpc, linear_mpc
from jaxctl.solvers import QPStatus

A4, B4 = qp_data.FOUR_TANK_A, qp_data.FOUR_TANK_B
X_MIN, X_MAX, U_MAX = qp_data.FOUR_TANK_X_MIN, qp_data.FOUR_TANK_X_MAX, qp_data.FOUR_TANK_U_MAX
N = 8
BASE = dict(A=A4, B=B4, Q=np.eye(4), R=0.01 * np.eye(2), N=N, u_min=-U_MAX, u_max=U_MAX,
            x_min=X_MIN, x_max=X_MAX)  # fmt: skip
RATES = dict(R_delta=0.5 * np.eye(2), du_min=-0.4, du_max=0.4)
BOX = (np.vstack([np.eye(4), -np.eye(4)]), np.concatenate([X_MAX - 5.0, -(X_MIN + 1.0)]))


def sparse_mpc_qp(x0, u_prev, *, A, B, Q, R, N, u_min, u_max, x_min, x_max, P_f,
                  R_delta=None, du_min=None, du_max=None, soft=None, terminal=None):  # fmt: skip
    """The same MPC problem with ``w = (u_0..u_{N-1}, x_1..x_N, s)`` (``s``: one slack per state for
    the horizon); ``(P, q, G, l, u, n_u)``."""
    n_x, n_u = B.shape
    nU, nX, nS = N * n_u, N * n_x, n_x if soft else 0
    n = nU + nX + nS
    iu = lambda k: slice(k * n_u, (k + 1) * n_u)  # noqa: E731
    ix = lambda k: slice(nU + k * n_x, nU + (k + 1) * n_x)  # noqa: E731
    i_s = slice(nU + nX, n)
    P, q = np.zeros((n, n)), np.zeros(n)
    for k in range(N):
        P[iu(k), iu(k)] += 2 * R
        P[ix(k), ix(k)] += 2 * (P_f if k == N - 1 else Q)
    if R_delta is not None:
        for k in range(N):
            P[iu(k), iu(k)] += 2 * R_delta
            if k:
                P[iu(k), iu(k - 1)] -= 2 * R_delta
                P[iu(k - 1), iu(k)] -= 2 * R_delta
                P[iu(k - 1), iu(k - 1)] += 2 * R_delta
        q[iu(0)] -= 2 * R_delta @ u_prev
    rows, lo, hi = [], [], []

    def row(coef, l, u):
        G = np.zeros((len(l), n))
        for M, sl in coef:
            G[:, sl] += M
        rows.append(G), lo.append(np.asarray(l, float)), hi.append(np.asarray(u, float))

    for k in range(N):  # dynamics x_{k+1} = A x_k + B u_k
        coef = [(np.eye(n_x), ix(k)), (-B, iu(k))] + ([(-A, ix(k - 1))] if k else [])
        rhs = A @ x0 if k == 0 else np.zeros(n_x)
        row(coef, rhs, rhs)
    for k in range(N):
        row([(np.eye(n_u), iu(k))], np.full(n_u, u_min), np.full(n_u, u_max))
        if du_min is not None:
            coef = [(np.eye(n_u), iu(k))] + ([(-np.eye(n_u), iu(k - 1))] if k else [])
            shift = u_prev if k == 0 else 0.0
            row(coef, np.full(n_u, du_min) + shift, np.full(n_u, du_max) + shift)
        if soft:
            inf = np.full(n_x, np.inf)
            row([(np.eye(n_x), ix(k)), (-np.eye(n_x), i_s)], -inf, x_max)
            row([(np.eye(n_x), ix(k)), (np.eye(n_x), i_s)], x_min, inf)
        else:
            row([(np.eye(n_x), ix(k))], x_min, x_max)
    if soft:
        l1, quad = soft
        row([(np.eye(n_x), i_s)], np.zeros(n_x), np.full(n_x, np.inf))
        P[i_s, i_s] += 2 * quad * np.eye(nS)
        q[i_s] += 2 * l1
    if terminal is not None:
        F, f = terminal
        row([(F, ix(N - 1))], np.full(len(f), -np.inf), f)
    return P / 2, q / 2, np.vstack(rows), np.concatenate(lo), np.concatenate(hi), n_u


def _closed_loop(x0, steps, **kw):
    plant = jaxctl.state_space(A4, B4, dt=1.0)
    return jaxctl.simulate(plant, linear_mpc(**(BASE | kw)), x0, None, None, steps=steps)


def _check_against_sparse(traj, **kw):
    P_f = np.asarray(condensed_mpc(**BASE).Qb[-4:, -4:])
    u_prev = np.zeros(2)
    for xk, uk in zip(np.asarray(traj.x), np.asarray(traj.u), strict=True):
        P, q, G, l, u, n_u = sparse_mpc_qp(xk, u_prev, **(BASE | kw), P_f=P_f)
        w, _, st, _ = qp_data.clarabel_solve(P, q, G, l, u, tol=1e-10)
        assert st == "Solved"
        np.testing.assert_allclose(uk, w[:n_u], atol=1e-6)
        u_prev = uk


def test_move_weight_rate_bounds_and_terminal_box_equal_the_sparse_qp():
    x0 = jnp.asarray(X_MIN + np.array([18.0, 2.0, 1.0, 19.0]))
    kw = RATES | dict(terminal=BOX)
    traj = _closed_loop(x0, 10, **kw)
    assert np.all(np.asarray(traj.controller_state.solution.status) == QPStatus.SUCCESS)
    moves = np.abs(np.diff(np.vstack([np.zeros(2), np.asarray(traj.u)]), axis=0))
    assert np.all(moves <= 0.4 + 1e-7) and np.any(moves >= 0.4 - 1e-7)  # the rate bounds are active
    _check_against_sparse(traj, **kw)


def test_soft_bounds_keep_the_qp_feasible_where_hard_ones_fail():
    # every tank starts 3 below its lower bound, further than the inputs can lift it in one sample:
    # with hard bounds the first QPs are infeasible; with soft ones every QP is solved, the inputs
    # lift the levels as fast as they can, the violation shrinks every sample, and each move
    # equals the sparse soft QP's
    x0 = jnp.asarray(X_MIN - 3.0)
    hard = _closed_loop(x0, 10)
    status = np.asarray(hard.controller_state.solution.status)
    assert status[0] == QPStatus.PRIMAL_INFEASIBLE
    assert int(hard.controller_state.failures[-1]) == np.sum(status != QPStatus.SUCCESS) > 0
    soft = dict(soft=(1e3, 1.0))
    traj = _closed_loop(x0, 10, **soft)
    assert np.all(np.asarray(traj.controller_state.solution.status) == QPStatus.SUCCESS)
    below = np.maximum(X_MIN - np.asarray(traj.x), 0.0).max(axis=1)
    assert below[0] > 2.0 and np.all(np.diff(below) < 0)
    np.testing.assert_allclose(np.asarray(traj.u), U_MAX, atol=1e-7)
    _check_against_sparse(traj, **soft)


def test_soft_bounds_are_exact_where_the_hard_problem_is_feasible():
    mpc_hard, mpc_soft = condensed_mpc(**BASE), condensed_mpc(**BASE, soft=(1e3, 1.0))
    for x0 in np.random.default_rng(0).uniform(X_MIN, X_MIN + 20.0, size=(3, 4)):
        x_h, *_ = qp_data.clarabel_solve(*(np.asarray(v) for v in mpc_hard.qp(jnp.asarray(x0), jnp.zeros(4))))
        x_s, *_ = qp_data.clarabel_solve(*(np.asarray(v) for v in mpc_soft.qp(jnp.asarray(x0), jnp.zeros(4))))
        np.testing.assert_allclose(x_s[: 2 * N], x_h, atol=1e-6)
        assert x_s.size == 2 * N + 4 and np.all(x_s[2 * N :] <= 1e-7)  # no slack used


def test_safe_action_follows_the_last_plan_then_the_unconstrained_move():
    ctrl = linear_mpc(**BASE)
    mpc = condensed_mpc(**BASE)
    x_ok, x_bad, r = jnp.asarray(X_MIN + 5.0), jnp.asarray(X_MIN - 3.0), jnp.zeros(4)
    state = ctrl.init(x_ok, r)
    u, state = ctrl.step(state, x_ok, r, 0.0)
    plan = np.asarray(state.plan)
    assert int(state.solution.status) == QPStatus.SUCCESS and int(state.age) == 0
    for k in range(1, N + 2):
        u, state = ctrl.step(state, x_bad, r, float(k))
        assert int(state.solution.status) == QPStatus.PRIMAL_INFEASIBLE
        assert int(state.failures) == k
        if k < N:
            np.testing.assert_allclose(u, plan[k], atol=1e-12)
        else:  # plan used up: the unconstrained optimum's first move, on the input box
            prob = mpc.qp(x_bad, r)
            u_free = -np.linalg.solve(np.asarray(prob.P), np.asarray(prob.q))[:2]
            np.testing.assert_allclose(u, np.clip(u_free, -U_MAX, U_MAX), atol=1e-9)
    u, state = ctrl.step(state, x_ok, r, 0.0)  # a success resets the plan
    assert int(state.solution.status) == QPStatus.SUCCESS and int(state.age) == 0


def test_shifted_warm_start_moves_every_block_one_sample():
    mpc = condensed_mpc(**(BASE | RATES), soft=(10.0, 1.0), terminal=BOX)
    sol = jaxctl.solvers.solve_qp(mpc.qp(jnp.asarray(X_MIN + 5.0), jnp.zeros(4)))
    moved = mpc.shift(sol)
    U = np.asarray(sol.x[: 2 * N]).reshape(N, 2)
    np.testing.assert_array_equal(np.asarray(moved.x[: 2 * N]).reshape(N, 2), np.vstack([U[1:], U[-1:]]))
    np.testing.assert_array_equal(moved.x[2 * N :], sol.x[2 * N :])  # the horizon's slacks stay
    y = np.asarray(sol.y)
    sizes = [2 * N, 2 * N, 4 * N, 4 * N, 4, 8]  # inputs, rates, soft upper, soft lower, s >= 0, box
    assert sum(sizes) == y.size
    edges = np.cumsum([0] + sizes)
    for (a, b), width in zip(zip(edges[:-1], edges[1:]), [2, 2, 4, 4, 4, 8], strict=True):
        blk, out = y[a:b].reshape(-1, width), np.asarray(moved.y[a:b]).reshape(-1, width)
        want = blk if len(blk) == 1 else np.vstack([blk[1:], blk[-1:]])
        np.testing.assert_array_equal(out, want)


def test_gradient_in_the_move_weight_matches_central_differences():
    x0 = jnp.asarray(X_MIN + np.array([10.0, 3.0, 8.0, 4.0]))

    def cost(log_rd):
        traj = _closed_loop(x0, 6, N=5, R_delta=jnp.exp(log_rd) * jnp.eye(2), du_min=-0.5, du_max=0.5)
        return jnp.sum(traj.x**2)

    g = jax.grad(cost)(jnp.log(0.5))
    h, cost_jit = 1e-4, jax.jit(cost)
    fd = (cost_jit(jnp.log(0.5) + h) - cost_jit(jnp.log(0.5) - h)) / (2 * h)
    assert abs(float(fd)) > 1e-3
    np.testing.assert_allclose(g, fd, rtol=2e-4)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(R_delta=-np.eye(2)), "R_delta must be symmetric positive semi-definite"),
        (dict(du_min=1.0, du_max=0.5), "lower bound"),
        (dict(soft=(1.0,)), "soft must be None or a pair"),
        (dict(soft=(0.0, 0.0)), "not both 0"),
        (dict(soft=(-1.0, 1.0)), ">= 0"),
        (dict(x_min=None, x_max=None, soft=(1.0, 1.0)), "give x_min/x_max"),
        (dict(terminal=(np.eye(3), np.ones(3))), "terminal F must have shape"),
        (dict(terminal=(np.eye(4), np.ones(3))), "terminal f must have shape"),
    ],
)
def test_bad_inputs_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        condensed_mpc(**(BASE | kw))
