"""The data-based initial rho (``QPSettings.rho = None``, the default) and the benchmark baselines."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from qp_data import clarabel_solve, four_tank_mpc
from test_qp import TIGHT, random_qp

from jaxctl.solvers import QPProblem, QPSettings, QPStatus, solve_qp
from jaxctl.solvers._qp_admm import rho_estimate, scaling_of

EST = TIGHT  # rho=None: the estimate


def _scaled_p(prob, passes=10):
    P, q, A = (jnp.asarray(v) for v in (prob.P, prob.q, prob.A))
    sc = scaling_of(P, q[None], A, passes)
    return np.asarray(sc.c * sc.D[:, None] * P * sc.D[None, :])


def test_rho_estimate_formula_and_fallback():
    prob = random_qp(5, n=8, m=14)
    Ps = _scaled_p(prob)
    ev = np.linalg.eigvalsh(Ps)
    est = float(rho_estimate(jnp.linalg.eigvalsh(jnp.asarray(Ps)), 0.1))
    np.testing.assert_allclose(est, np.sqrt(ev[0] * ev[-1]), rtol=1e-10)
    # singular cost (rank 3 of 8) and an LP: the fallback
    sing = _scaled_p(random_qp(5, n=8, m=14, psd_rank=3))
    assert float(rho_estimate(jnp.linalg.eigvalsh(jnp.asarray(sing)), 0.1)) == 0.1
    assert float(rho_estimate(jnp.zeros(3), 0.25)) == 0.25


@pytest.mark.parametrize("seed", [31, 32])
def test_rho_estimate_solves_to_clarabel(seed):
    prob = random_qp(seed, n=8, m=14)
    x_ref, _, status, _ = clarabel_solve(*prob)
    assert status == "Solved"
    sol = solve_qp(prob, EST)
    assert int(sol.status) == QPStatus.SUCCESS
    np.testing.assert_allclose(sol.x, x_ref, atol=1e-5)
    # jit == eager (solve_qp jits internally; call the traced function under an outer jit too)
    sol_j = jax.jit(lambda p: solve_qp(p, EST))(QPProblem(*map(jnp.asarray, prob)))
    np.testing.assert_allclose(sol_j.x, sol.x, atol=1e-12)
    assert int(sol_j.iterations) == int(sol.iterations)


def test_rho_estimate_yields_to_warm_start():
    prob = random_qp(33, n=8, m=14)
    sol = solve_qp(prob, EST)
    # a warm start carries its own rho: neither the estimate nor settings.rho replaces it
    warm = solve_qp(prob, EST, init=sol._replace(rho=jnp.asarray(0.5)))
    plain = solve_qp(prob, TIGHT._replace(rho=0.2), init=sol._replace(rho=jnp.asarray(0.5)))
    np.testing.assert_allclose(warm.x, plain.x, atol=1e-12)
    assert int(warm.iterations) == int(plain.iterations)


@pytest.mark.slow  # option mechanics, kept out of make test for time (make test-slow)
def test_rho_estimate_cuts_four_tank_iterations_and_vmap_equals_loop():
    P, A, q, l, u = four_tank_mpc(8, seed=4)
    s = QPSettings(eps_abs=1e-7, eps_rel=1e-7, early_polish=True, rho=0.1)
    prob = QPProblem(P, q, A, l, u)
    base = jax.vmap(lambda p: solve_qp(p, s), in_axes=(QPProblem(None, 0, None, 0, 0),))(prob)
    est_s = s._replace(rho=None)
    est = jax.vmap(lambda p: solve_qp(p, est_s), in_axes=(QPProblem(None, 0, None, 0, 0),))(prob)
    assert np.all(np.asarray(est.status) == QPStatus.SUCCESS)
    np.testing.assert_allclose(est.x, base.x, atol=1e-6)
    # the batch starts at the estimate (~0.005 here) instead of 0.1: fewer iterations
    assert np.mean(est.iterations) < np.mean(base.iterations)
    # member-wise vmap (own scaling and estimate per member) == a Python loop
    mw = est_s._replace(shared_batch=False)
    vm = jax.vmap(lambda p: solve_qp(p, mw), in_axes=(QPProblem(None, 0, None, 0, 0),))(prob)
    for i in range(3):
        one = solve_qp(QPProblem(P, q[i], A, l[i], u[i]), mw)
        np.testing.assert_allclose(vm.x[i], one.x, atol=1e-9)
        assert int(vm.iterations[i]) == int(one.iterations)


def test_benchmark_baseline_selection():
    import qp as bench

    assert bench.parse_baselines("all") == bench.BASELINES
    assert "jaxopt" not in bench.parse_baselines(",".join(bench.DEFAULT_BASELINES))
    assert bench.parse_baselines("qpax") == ("osqp", "qpax")  # OSQP defines the ratio
    with pytest.raises(SystemExit, match="unknown baselines"):
        bench.parse_baselines("osqp,cvxpy")
