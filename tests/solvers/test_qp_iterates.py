"""Invariants of the ADMM driver's phases: block lengths, batch paths against single solves."""

import jax
import jax.numpy as jnp
import numpy as np
from qp_data import four_tank_mpc

from jaxctl.solvers import QPProblem, QPSettings, QPStatus, solve_qp

IN_AXES = (QPProblem(None, 0, None, 0, 0),)
TIGHT = dict(eps_abs=1e-7, eps_rel=1e-7)


def _tank(n_qp=4):
    P, A, q, l, u = four_tank_mpc(n_qp, N=5, seed=1)
    return tuple(jnp.asarray(v) for v in (P, A, q, l, u))


def _loop(s, P, A, q, l, u):
    sols = [solve_qp(QPProblem(P, q[i], A, l[i], u[i]), s) for i in range(q.shape[0])]
    return jax.tree.map(lambda *v: jnp.stack(v), *sols)


def test_member_wise_vmap_matches_loop():
    # without the shared batch every member runs its own driver: same iterates as one by one
    P, A, q, l, u = _tank()
    s = QPSettings(shared_batch=False, **TIGHT)
    vm = jax.vmap(lambda p: solve_qp(p, s), in_axes=IN_AXES)(QPProblem(P, q, A, l, u))
    lp = _loop(s, P, A, q, l, u)
    np.testing.assert_array_equal(vm.status, lp.status)
    np.testing.assert_array_equal(vm.iterations, lp.iterations)
    np.testing.assert_allclose(vm.x, lp.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(vm.rho, lp.rho, rtol=1e-6)


def test_shared_batch_of_one_matches_single():
    P, A, q, l, u = _tank(1)
    s = QPSettings(early_polish=True, **TIGHT)
    vm = jax.vmap(lambda p: solve_qp(p, s), in_axes=IN_AXES)(QPProblem(P, q, A, l, u))
    one = solve_qp(QPProblem(P, q[0], A, l[0], u[0]), s)
    assert int(vm.status[0]) == int(one.status) == int(QPStatus.SUCCESS)
    assert int(vm.iterations[0]) == int(one.iterations)
    np.testing.assert_allclose(vm.x[0], one.x, rtol=0, atol=1e-12)


def test_block_lengths_first_check_and_float32():
    # iteration counts are the first block plus whole check intervals; float32 iterations keep
    # the float64 status meaning (SUCCESS at the same tolerances)
    P, A, q, l, u = _tank()
    s = QPSettings(first_check=60, float32_iterations=100, **TIGHT)
    sol = jax.vmap(lambda p: solve_qp(p, s), in_axes=IN_AXES)(QPProblem(P, q, A, l, u))
    it = np.asarray(sol.iterations)
    assert np.all(it >= 60) and np.all((it - 60) % s.check_interval == 0)
    assert np.all(np.asarray(sol.status) == int(QPStatus.SUCCESS))
    assert np.all(np.asarray(sol.primal_residual) <= 1e-6)
