"""Tests of the ADMM QP solver: oracles (Clarabel, OSQP), statuses, warm start, transforms."""

import functools

import hypothesis.strategies as st
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from qp_data import clarabel_solve

from jaxctl.solvers import QPProblem, QPSettings, QPSolution, QPStatus, solve_qp
from jaxctl.solvers._qp_solve import _jitted

TIGHT = QPSettings(eps_abs=1e-9, eps_rel=1e-9, max_iter=20000)
#: ADMM alone (no early polish), for tests of the iterations themselves
ADMM = TIGHT._replace(early_polish=False)


def random_qp(seed, n=6, m=9, eq=1, psd_rank=None):
    """A random feasible QP (bounded: every variable appears in a box row)."""
    rng = np.random.default_rng(seed)
    k = n if psd_rank is None else psd_rank
    M = rng.standard_normal((k, n))
    P = M.T @ M + (1e-2 * np.eye(n) if psd_rank is None else 0.0)
    q = rng.standard_normal(n)
    A = np.vstack([rng.standard_normal((m - n, n)), np.eye(n)])
    x_f = rng.standard_normal(n)
    Ax = A @ x_f
    l = Ax - rng.uniform(0.0, 1.0, m)
    u = Ax + rng.uniform(0.0, 1.0, m)
    l[: m - n][rng.uniform(size=m - n) < 0.3] = -np.inf
    l[:eq] = u[:eq] = Ax[:eq]
    return QPProblem(P, q, A, l, u)


def test_box_qp_analytic():
    prob = QPProblem(np.eye(2), np.array([1.0, -1.0]), np.eye(2), np.zeros(2), np.ones(2))
    sol = solve_qp(prob, TIGHT)
    assert int(sol.status) == QPStatus.SUCCESS
    np.testing.assert_allclose(sol.x, [0.0, 1.0], atol=1e-8)
    np.testing.assert_allclose(sol.y, [-1.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(sol.objective, -0.5, atol=1e-8)
    assert sol.x.dtype == jnp.float64 and sol.status.dtype == jnp.int32


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), degenerate=st.booleans())
def test_random_qps_match_clarabel(seed, degenerate):
    prob = random_qp(seed, psd_rank=3 if degenerate else None)
    x_ref, _, status_ref, obj_ref = clarabel_solve(*prob)
    assert status_ref == "Solved"
    sol = solve_qp(prob, TIGHT)
    assert int(sol.status) == QPStatus.SUCCESS
    x = np.asarray(sol.x)
    _, _, A, l, u = prob
    assert np.all(A @ x >= l - 1e-7) and np.all(A @ x <= u + 1e-7)
    assert abs(float(sol.objective) - obj_ref) <= 1e-6 * max(1.0, abs(obj_ref))
    if not degenerate:  # unique minimiser
        np.testing.assert_allclose(x, x_ref, atol=1e-5)


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_float32_iterations_single_problem(seed):
    # 100 float32 iterations, then float64 to eps 1e-9: Clarabel's objective, float64 residuals
    prob = random_qp(seed, n=8, m=14)
    _, _, status_ref, obj_ref = clarabel_solve(*prob)
    assert status_ref == "Solved"
    sol = solve_qp(prob, ADMM._replace(float32_iterations=100))
    assert int(sol.status) == QPStatus.SUCCESS and int(sol.iterations) > 100
    assert abs(float(sol.objective) - obj_ref) <= 1e-7 * max(1.0, abs(obj_ref))
    np.testing.assert_allclose(sol.x, solve_qp(prob, ADMM).x, atol=1e-6)


def test_first_check_single_problem():
    # the first termination test after 40 iterations, then every 25
    prob = random_qp(5, n=8, m=14)
    _, _, status_ref, obj_ref = clarabel_solve(*prob)
    assert status_ref == "Solved"
    sol = solve_qp(prob, TIGHT._replace(first_check=40))
    its = int(sol.iterations)
    assert int(sol.status) == QPStatus.SUCCESS and its >= 40 and (its - 40) % TIGHT.check_interval == 0
    assert abs(float(sol.objective) - obj_ref) <= 1e-7 * max(1.0, abs(obj_ref))


def test_unconstrained_and_equality_only():
    rng = np.random.default_rng(1)
    M = rng.standard_normal((4, 4))
    P = M @ M.T + np.eye(4)
    q = rng.standard_normal(4)
    sol = solve_qp(QPProblem(P, q, np.zeros((0, 4)), np.zeros(0), np.zeros(0)), TIGHT)
    assert int(sol.status) == QPStatus.SUCCESS
    np.testing.assert_allclose(sol.x, -np.linalg.solve(P, q), atol=1e-7)
    A = rng.standard_normal((2, 4))
    b = rng.standard_normal(2)
    sol = solve_qp(QPProblem(P, q, A, b, b), TIGHT)
    K = np.block([[P, A.T], [A, np.zeros((2, 2))]])
    ref = np.linalg.solve(K, np.concatenate([-q, b]))
    np.testing.assert_allclose(sol.x, ref[:4], atol=1e-7)
    np.testing.assert_allclose(sol.y, ref[4:], atol=1e-6)


@pytest.mark.parametrize("f32_its", [0, 4000])
def test_primal_infeasible(f32_its):
    # x >= 1 and x <= 0 (two rows), plus x2 free (also certified from float32 iterations)
    A = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    prob = QPProblem(np.eye(2), np.zeros(2), A, np.array([1.0, -np.inf, -1.0]),
                     np.array([np.inf, 0.0, 1.0]))  # fmt: skip
    sol = solve_qp(prob, QPSettings(float32_iterations=f32_its))
    assert int(sol.status) == QPStatus.PRIMAL_INFEASIBLE
    y = np.asarray(sol.y)
    assert np.all(np.isfinite(y)) and np.abs(A.T @ y).max() < 1e-3
    assert float(sol.objective) == np.inf


@pytest.mark.parametrize("f32_its", [0, 4000])
def test_dual_infeasible(f32_its):
    # min -x1 with x1 >= 0 only: unbounded (also certified from float32 iterations)
    P = np.diag([0.0, 1.0])
    A = np.array([[1.0, 0.0], [0.0, 1.0]])
    prob = QPProblem(P, np.array([-1.0, 0.0]), A, np.array([0.0, -1.0]), np.array([np.inf, 1.0]))
    sol = solve_qp(prob, QPSettings(float32_iterations=f32_its))
    assert int(sol.status) == QPStatus.DUAL_INFEASIBLE
    x = np.asarray(sol.x)
    assert x[0] > 0.99 and abs(x[1]) < 1e-3 and float(sol.objective) == -np.inf


def test_warm_start_cuts_iterations():
    prob = random_qp(3, n=8, m=14)
    s = QPSettings(eps_abs=1e-7, eps_rel=1e-7)
    sol = solve_qp(prob, s)
    rng = np.random.default_rng(0)
    prob2 = prob._replace(q=prob.q + 1e-3 * rng.standard_normal(8))
    cold = solve_qp(prob2, s)
    warm = solve_qp(prob2, s, init=sol)
    assert int(warm.status) == int(cold.status) == QPStatus.SUCCESS
    assert int(warm.iterations) < int(cold.iterations)
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-5)


def _batch(n_b, n=6, m=9, shared=True):
    probs = [random_qp(100 + i, n, m) for i in range(n_b)]
    if shared:  # same P, A; vary q and the bounds
        base = probs[0]
        rng = np.random.default_rng(7)
        probs = [
            base._replace(q=rng.standard_normal(n), l=base.l - 0.1 * i, u=base.u + 0.1 * i)
            for i in range(n_b)
        ]
    return probs, QPProblem(*(np.stack(v) for v in zip(*probs, strict=True)))


@pytest.mark.parametrize("shared_batch", [True, False])
def test_vmap_shared_matrices_equals_loop(shared_batch):
    probs, stacked = _batch(5)
    s = TIGHT._replace(shared_batch=shared_batch)
    in_axes = (QPProblem(None, 0, None, 0, 0),)
    batched = jax.vmap(lambda p: solve_qp(p, s), in_axes=in_axes)(
        stacked._replace(P=stacked.P[0], A=stacked.A[0])
    )
    for i, p in enumerate(probs):
        ref = solve_qp(p, s)
        assert int(batched.status[i]) == int(ref.status) == QPStatus.SUCCESS
        np.testing.assert_allclose(batched.x[i], ref.x, atol=1e-6)
        np.testing.assert_allclose(batched.objective[i], ref.objective, rtol=1e-7, atol=1e-8)
        if not shared_batch:  # the same computation, member by member
            assert int(batched.iterations[i]) == int(ref.iterations)


def test_vmap_batched_matrices_equals_loop():
    probs, stacked = _batch(4, shared=False)
    batched = jax.vmap(lambda p: solve_qp(p, TIGHT))(stacked)
    for i, p in enumerate(probs):
        ref = solve_qp(p, TIGHT)
        np.testing.assert_allclose(batched.x[i], ref.x, atol=1e-9)
        assert int(batched.iterations[i]) == int(ref.iterations)


def test_jit_equals_eager_and_no_recompile():
    prob = random_qp(5)
    s = QPSettings(eps_abs=1e-8, eps_rel=1e-8)
    eager = solve_qp(prob, s)
    jitted = jax.jit(functools.partial(solve_qp, settings=s))(QPProblem(*map(jnp.asarray, prob)))
    np.testing.assert_allclose(jitted.x, eager.x, atol=1e-12)
    assert int(jitted.iterations) == int(eager.iterations)
    fn = _jitted(s)
    before = fn._cache_size()
    for seed in (6, 7):
        solve_qp(random_qp(seed), s)  # same shapes, new data
        solve_qp(random_qp(seed), s, init=eager)  # warm start: same signature
    assert fn._cache_size() == before


def test_float32():
    prob = QPProblem(*(np.asarray(v, np.float32) for v in random_qp(8)))
    sol = solve_qp(prob, QPSettings(eps_abs=1e-4, eps_rel=1e-4))
    assert sol.x.dtype == jnp.float32
    assert int(sol.status) == QPStatus.SUCCESS
    x_ref, _, _, _ = clarabel_solve(*(np.asarray(v, np.float64) for v in prob))
    np.testing.assert_allclose(sol.x, x_ref, atol=5e-3)


def test_polish_reaches_high_accuracy():
    prob = random_qp(9, n=8, m=14)
    x_ref, _, _, _ = clarabel_solve(*prob)
    for s, ok in ((QPSettings.osqp(), False), (QPSettings.osqp(eps_abs=1e-5, eps_rel=1e-5), True)):
        plain = solve_qp(prob, s)
        polished = solve_qp(prob, s._replace(polish=True))
        assert int(polished.status) == QPStatus.SUCCESS
        err_plain = np.abs(np.asarray(plain.x) - x_ref).max()
        err_pol = np.abs(np.asarray(polished.x) - x_ref).max()
        # at eps 1e-3 the active-set guess is wrong and polishing is (rightly) rejected
        assert err_pol <= err_plain
        assert (err_pol < 1e-7) == ok


@pytest.mark.parametrize(
    "change, match",
    [
        (lambda p: p._replace(P=p.P + np.triu(np.ones_like(p.P), 1)), "symmetric"),
        (lambda p: p._replace(P=-np.eye(p.P.shape[0])), "semi-definite"),
        (lambda p: p._replace(l=p.u + 1.0), "l must be <= u"),
        (lambda p: p._replace(q=np.full_like(p.q, np.nan)), "q must be finite"),
        (lambda p: p._replace(A=p.A[:, :-1]), "A must have shape"),
        (lambda p: p._replace(u=p.u[:-1]), "u must have shape"),
        (lambda p: p._replace(l=np.full_like(p.l, np.inf), u=np.full_like(p.u, np.inf)), "inf"),
        (lambda p: p._replace(q=p.q.astype(complex)), "real"),
    ],
)
def test_bad_inputs_raise(change, match):
    with pytest.raises(ValueError, match=match):
        solve_qp(change(random_qp(0)))


@pytest.mark.parametrize(
    "bad",
    [dict(alpha=2.0), dict(rho=0.0), dict(max_iter=0), dict(adaptive_rho_interval=30),
     dict(kkt_solver="lu"), dict(scaling=-1), dict(float32_iterations=-1), dict(first_check=-1),
     dict(first_check=2.5), dict(first_check=5000), dict(early_polish=1), dict(rho=float("nan"))],
)  # fmt: skip
def test_bad_settings_raise(bad):
    with pytest.raises(ValueError, match="settings"):
        solve_qp(random_qp(0), QPSettings(**bad))


def test_call_forms_and_jit_with_settings():
    # QPProblem or OSQP-style arrays; settings as a (static) jit argument; OSQP's preset
    prob = QPProblem(*map(jnp.asarray, random_qp(4)))
    s = QPSettings(eps_abs=1e-8, eps_rel=1e-8)
    ref = solve_qp(prob, s)
    assert int(ref.status) == QPStatus.SUCCESS
    for sol in (solve_qp(*prob, settings=s), solve_qp(prob, settings=s), jax.jit(solve_qp)(prob, s),
                jax.jit(solve_qp, static_argnames="settings")(*prob, settings=s)):  # fmt: skip
        np.testing.assert_allclose(sol.x, ref.x, atol=1e-12)
    osqp = QPSettings.osqp(eps_abs=1e-8, eps_rel=1e-8)
    assert (osqp.rho, osqp.early_polish, osqp.first_check, osqp.float32_iterations) == (0.1, False, 0, 0)
    np.testing.assert_allclose(solve_qp(prob, osqp).x, ref.x, atol=1e-6)
    assert s.replace(rho=0.5) == s._replace(rho=0.5) and hash(s) == hash(
        QPSettings(eps_abs=1e-8, eps_rel=1e-8)
    )
    with pytest.raises(ValueError, match="positional"):
        solve_qp(prob.P, prob.q)
    with pytest.raises(ValueError, match="twice"):
        solve_qp(prob, s, settings=s)


def test_bad_init_raises():
    prob = random_qp(0)
    sol = solve_qp(prob)
    wrong = QPSolution(*(v[:-1] if v.ndim else v for v in sol))
    with pytest.raises(ValueError, match="init"):
        solve_qp(prob, init=wrong)
