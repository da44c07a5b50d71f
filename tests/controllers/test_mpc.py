"""Linear MPC: the condensed QP against an independent builder, LQR and Clarabel oracles, transformations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import qp_data
import scipy.linalg

import jaxctl
from jaxctl.controllers import condensed_mpc, linear_mpc
from jaxctl.controllers._mpc import MPC_SETTINGS
from jaxctl.solvers import QPStatus

A4, B4 = qp_data.FOUR_TANK_A, qp_data.FOUR_TANK_B
X_MIN, X_MAX, U_MAX = qp_data.FOUR_TANK_X_MIN, qp_data.FOUR_TANK_X_MAX, qp_data.FOUR_TANK_U_MAX


def _tank_mpc(N=20):
    return dict(A=A4, B=B4, Q=np.eye(4), R=0.01 * np.eye(2), N=N, u_min=-U_MAX, u_max=U_MAX,
                x_min=X_MIN, x_max=X_MAX)  # fmt: skip


def _x0s(n, seed=0):
    return np.random.default_rng(seed).uniform(X_MIN, X_MIN + 20.0, size=(n, 4))


def test_condensed_qp_equals_the_benchmark_builder():
    # qp_data.four_tank_mpc builds the same QPs with its own loops (and scipy's DARE)
    P, A, q, l, u = qp_data.four_tank_mpc(4, seed=0)
    mpc = condensed_mpc(**_tank_mpc())
    for i, x0 in enumerate(_x0s(4, seed=0)):
        prob = mpc.qp(jnp.asarray(x0), jnp.zeros(4))
        np.testing.assert_allclose(prob.P, P, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(prob.A, A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(prob.q, q[i], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(prob.l, l[i], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(prob.u, u[i], rtol=1e-12, atol=1e-9)


def test_unconstrained_first_move_is_lqr():
    rng = np.random.default_rng(1)
    r = np.array([0.2, -0.1, 0.3])
    A = rng.normal(size=(3, 3)) * 0.5
    A = A + np.outer(r - A @ r, r) / (r @ r)  # r is an equilibrium with zero input: A r = r
    B = rng.normal(size=(3, 2))
    Q, R = np.diag([1.0, 2.0, 0.5]), np.diag([0.3, 1.0])
    S = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
    ctrl = linear_mpc(A, B, Q, R, 8)
    # no bounds: with the DARE terminal weight the first move is the LQR input about r
    for x0 in rng.normal(size=(3, 3)):
        state = ctrl.init(jnp.asarray(x0), jnp.asarray(r))
        u, state = ctrl.step(state, jnp.asarray(x0), jnp.asarray(r), 0.0)
        assert int(state.solution.status) == QPStatus.SUCCESS
        np.testing.assert_allclose(u, -K @ (x0 - r), atol=1e-6)


def _closed_loop(x0, steps=12, **kw):
    plant = jaxctl.state_space(A4, B4, dt=1.0)
    ctrl = linear_mpc(**(_tank_mpc(N=10) | kw))
    return jaxctl.simulate(plant, ctrl, x0, None, None, steps=steps)


def test_closed_loop_moves_equal_clarabel():
    mpc = condensed_mpc(**_tank_mpc(N=10))
    x0 = jnp.asarray(X_MIN + np.array([18.0, 2.0, 1.0, 19.0]))
    traj = _closed_loop(x0)
    status = np.asarray(traj.controller_state.solution.status)
    assert np.all(status == QPStatus.SUCCESS)
    assert np.any(np.abs(np.asarray(traj.u)) >= U_MAX - 1e-9)  # the input bounds are active
    for xk, uk in zip(np.asarray(traj.x), np.asarray(traj.u), strict=True):
        prob = [np.asarray(v) for v in mpc.qp(jnp.asarray(xk), jnp.zeros(4))]
        x_ref, _, st, _ = qp_data.clarabel_solve(*prob, tol=1e-10)
        assert st == "Solved"
        np.testing.assert_allclose(uk, x_ref[:2], atol=1e-5)
    x = np.asarray(traj.x)
    assert np.all(x >= X_MIN - 1e-6) and np.all(x <= X_MAX + 1e-6)
    x_open = [np.asarray(x0)]  # zero input: the tanks drain by themselves, slower
    for _ in range(len(x) - 1):
        x_open.append(A4 @ x_open[-1])
    u = np.asarray(traj.u)
    assert np.sum(x**2) + 0.01 * np.sum(u**2) < np.sum(np.asarray(x_open) ** 2)


def test_vmap_equals_loop_and_jit_equals_eager():
    x0s = jnp.asarray(_x0s(3, seed=2))
    batched = jax.jit(jax.vmap(_closed_loop))(x0s)
    single = jax.jit(_closed_loop)  # compiled once for the loop
    for i, x0 in enumerate(x0s):
        one = single(x0)
        np.testing.assert_allclose(batched.u[i], one.u, atol=1e-7)
        np.testing.assert_allclose(batched.x[i], one.x, atol=1e-7)
    eager = _closed_loop(x0s[0])
    np.testing.assert_allclose(eager.u, batched.u[0], atol=1e-7)


def test_a_nan_scenario_does_not_sink_the_others():
    # one scenario's state is NaN: its QPs are INVALID_INPUT, the other closed loops are unchanged
    x0s = jnp.asarray(_x0s(6, seed=5))
    loop = jax.jit(jax.vmap(lambda x0: _closed_loop(x0, steps=4)))
    good = loop(x0s)
    bad = loop(x0s.at[2].set(jnp.nan))
    status = np.asarray(bad.controller_state.solution.status)
    assert np.all(status[2] == QPStatus.INVALID_INPUT)
    others = np.arange(6) != 2
    assert np.all(status[others] == QPStatus.SUCCESS)
    np.testing.assert_allclose(np.asarray(bad.u)[others], np.asarray(good.u)[others], atol=1e-7)
    np.testing.assert_allclose(np.asarray(bad.x)[others], np.asarray(good.x)[others], atol=1e-7)


@pytest.mark.slow  # the fast tier has the same path in test_mpc_constraints' R_delta gradient
def test_gradient_of_the_closed_loop_cost_in_the_input_weight():
    # d/d(log R scale) of sum ||x_k||^2 through every QP solve, against central differences
    x0 = jnp.asarray(X_MIN + np.array([10.0, 3.0, 8.0, 4.0]))

    def cost(log_r):
        traj = _closed_loop(x0, steps=6, R=jnp.exp(log_r) * jnp.eye(2), N=5)
        return jnp.sum(traj.x**2)

    g = jax.grad(cost)(jnp.log(0.01))
    h, cost_jit = 1e-4, jax.jit(cost)  # one compilation for both evaluations
    fd = (cost_jit(jnp.log(0.01) + h) - cost_jit(jnp.log(0.01) - h)) / (2 * h)
    assert abs(float(fd)) > 1e-3
    np.testing.assert_allclose(g, fd, rtol=2e-4)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(N=0), "N must be"),
        (dict(R=-np.eye(2)), "R must be symmetric positive definite"),
        (dict(Q=np.diag([1.0, -1.0, 1.0, 1.0])), "Q must be symmetric positive semi-definite"),
        (dict(B=np.ones((3, 2))), "B must have shape"),
        (dict(u_min=4.0), "lower bound"),
        (dict(x_max=np.ones(3)), "x_max must be"),
    ],
)
def test_bad_inputs_raise(kw, match):
    with pytest.raises(ValueError, match=match):
        condensed_mpc(**(_tank_mpc() | kw))


def _cholesky_shapes(jaxpr):
    """Operand shapes of every cholesky in ``jaxpr`` and its sub-jaxprs (scan, while, cond, custom_vjp)."""
    shapes = set()
    for e in jaxpr.eqns:
        if e.primitive.name == "cholesky":
            shapes.add(tuple(e.invars[0].aval.shape))
        for p in e.params.values():
            for sub in p if isinstance(p, (list, tuple)) else [p]:
                inner = getattr(sub, "jaxpr", None)
                if inner is not None:
                    shapes |= _cholesky_shapes(getattr(inner, "jaxpr", inner))
    return shapes


def test_vmap_over_scenarios_takes_the_shared_matrix_path():
    # one unbatched factorisation of the KKT matrix (n = 20) for the whole batch; with
    # shared_batch=False each of the 4 members factorises its own
    x0s = jnp.asarray(_x0s(4, seed=3))

    def shapes(**kw):
        batched = jax.vmap(lambda x0: _closed_loop(x0, steps=3, **kw))
        return _cholesky_shapes(jax.make_jaxpr(batched)(x0s).jaxpr)

    shared, plain = shapes(), shapes(settings=MPC_SETTINGS._replace(shared_batch=False))
    assert (20, 20) in shared and not any(len(s) == 4 for s in shared)
    assert (20, 20) not in plain and any(len(s) == 4 and s[0] == 4 for s in plain)


def test_wrong_measurement_or_reference_size_raises():
    ctrl = linear_mpc(**_tank_mpc(N=5))
    with pytest.raises(ValueError, match="needs y of shape"):
        ctrl.init(jnp.zeros(4), jnp.zeros(2))
