"""The shared-matrix batch path: explicit-inverse KKT solves, compaction and early polishing."""

import functools

import jax
import numpy as np
import pytest
from qp_data import clarabel_solve, four_tank_mpc, reference_solve
from test_qp import random_qp

from jaxctl.solvers import QPProblem, QPSettings, QPStatus, solve_qp
from jaxctl.solvers._qp_admm import COMPACT_MIN, phase_sizes

IN_AXES = (QPProblem(None, 0, None, 0, 0),)
N_TANK = COMPACT_MIN  # large enough to run the compaction phases


@functools.lru_cache(maxsize=1)
def _tank():
    P, A, q, l, u = four_tank_mpc(N_TANK, seed=3)
    refs = [reference_solve(P, q[i], A, l[i], u[i]) for i in range(N_TANK)]
    assert all(r[2] == "Solved" and r[3] for r in refs)
    return (P, A, q, l, u), np.stack([r[0] for r in refs])


def _vsolve(s, P, A, q, l, u):
    f = jax.vmap(lambda p: solve_qp(p, s), in_axes=IN_AXES)
    return f(QPProblem(P, q, A, l, u))


def test_phase_sizes():
    assert phase_sizes(1) == (1,)
    assert phase_sizes(COMPACT_MIN - 1) == (COMPACT_MIN - 1,)
    assert phase_sizes(1024) == (1024, 256, 64, 16)


def test_reference_refinement_beats_clarabel():
    # Clarabel's gap test leaves x ~1e-4 off on these QPs; the refined point satisfies the KKT
    # conditions to 1e-9, and a tight ADMM solve agrees with it.
    (P, A, q, l, u), x_ref = _tank()
    i = 0
    x_cl = clarabel_solve(P, q[i], A, l[i], u[i])[0]
    s = QPSettings(eps_abs=1e-10, eps_rel=0.0, max_iter=20000)
    sol = solve_qp(QPProblem(P, q[i], A, l[i], u[i]), s)
    assert int(sol.status) == QPStatus.SUCCESS
    assert np.abs(np.asarray(sol.x) - x_ref[i]).max() < 1e-7
    assert np.abs(np.asarray(sol.x) - x_ref[i]).max() <= np.abs(x_cl - x_ref[i]).max()


@pytest.mark.slow  # option mechanics, kept out of make test for time (make test-slow)
def test_inverse_equals_cholesky_on_shared_batch():
    (P, A, q, l, u), _ = _tank()
    k = 8  # below COMPACT_MIN: one phase, the same iterations up to rounding
    base = QPSettings(eps_abs=1e-8, eps_rel=1e-8)
    inv = _vsolve(base._replace(kkt_solver="inverse"), P, A, q[:k], l[:k], u[:k])
    cho = _vsolve(base._replace(kkt_solver="cholesky"), P, A, q[:k], l[:k], u[:k])
    assert np.all(np.asarray(inv.status) == QPStatus.SUCCESS)
    assert np.all(np.asarray(cho.status) == QPStatus.SUCCESS)
    np.testing.assert_allclose(inv.x, cho.x, atol=1e-6)
    it_i, it_c = np.asarray(inv.iterations), np.asarray(cho.iterations)
    assert np.abs(it_i - it_c).max() <= 25  # at most one check apart


def test_four_tank_batch_tight_accuracy():
    # the goal on a smaller batch: max |x - x_ref| <= 1e-5, with compaction phases
    (P, A, q, l, u), x_ref = _tank()
    s = QPSettings(eps_abs=1e-7, eps_rel=1e-7, early_polish=True)
    sol = _vsolve(s, P, A, q, l, u)
    assert np.all(np.asarray(sol.status) == QPStatus.SUCCESS)
    assert np.abs(np.asarray(sol.x) - x_ref).max() <= 1e-5
    # polishing finishes most members long before the ADMM iterate meets eps 1e-7 (~250 its)
    assert np.median(sol.iterations) <= 125


@pytest.mark.parametrize("seed", [21, 22])
def test_early_polish_single_problem(seed):
    prob = random_qp(seed, n=8, m=14)
    x_ref, _, status, _ = clarabel_solve(*prob)
    x_ref, _, _, refined = reference_solve(*prob)
    assert status == "Solved"
    s = QPSettings(eps_abs=1e-9, eps_rel=1e-9, max_iter=20000)
    plain = solve_qp(prob, s._replace(early_polish=False))
    early = solve_qp(prob, s)  # early polish is the default
    assert int(early.status) == QPStatus.SUCCESS
    assert int(early.iterations) <= int(plain.iterations)
    np.testing.assert_allclose(early.x, x_ref if refined else plain.x, atol=1e-6)


@pytest.mark.slow  # option mechanics, kept out of make test for time (make test-slow)
def test_float32_iterations_keep_float64_accuracy():
    # float32 ADMM iterations find the active set; the float64 tests and polish decide the rest
    (P, A, q, l, u), x_ref = _tank()
    s = QPSettings(eps_abs=1e-7, eps_rel=1e-7, early_polish=True, rho=0.003)
    plain = _vsolve(s, P, A, q, l, u)
    mixed = _vsolve(s._replace(float32_iterations=200), P, A, q, l, u)
    assert mixed.x.dtype == np.float64
    assert np.all(np.asarray(mixed.status) == QPStatus.SUCCESS)
    assert np.abs(np.asarray(mixed.x) - x_ref).max() <= 1e-8
    assert np.abs(np.asarray(mixed.x) - np.asarray(plain.x)).max() <= 1e-8
    assert np.mean(mixed.iterations) <= np.mean(plain.iterations) + 5.0
    assert np.all(np.asarray(mixed.primal_residual) <= 1e-7 * (1.0 + np.abs(np.asarray(mixed.z)).max()))


def test_first_check_delays_only_the_first_test():
    # first test after 60 iterations, then every 25: the same solutions; problems that the
    # default settings finish sooner wait for it
    (P, A, q, l, u), x_ref = _tank()
    s = QPSettings(eps_abs=1e-7, eps_rel=1e-7, early_polish=True, rho=0.003, float32_iterations=200)
    plain = _vsolve(s, P, A, q, l, u)
    late = _vsolve(s._replace(first_check=60), P, A, q, l, u)
    its = np.asarray(late.iterations)
    assert np.any(np.asarray(plain.iterations) < 60)
    assert np.all(np.asarray(late.status) == QPStatus.SUCCESS)
    assert np.all(its >= 60) and np.all((its - 60) % s.check_interval == 0)
    assert np.abs(np.asarray(late.x) - x_ref).max() <= 1e-8


def test_first_check_on_the_plain_vmap_path():
    # shared_batch=False: vmap of the single-problem solver, which takes the same schedule
    (P, A, q, l, u), x_ref = _tank()
    s = QPSettings(eps_abs=1e-7, eps_rel=1e-7, shared_batch=False, first_check=60)
    sol = _vsolve(s, P, A, q[:8], l[:8], u[:8])
    its = np.asarray(sol.iterations)
    assert np.all(np.asarray(sol.status) == QPStatus.SUCCESS)
    assert np.all(its >= 60) and np.all((its - 60) % s.check_interval == 0)
    assert np.abs(np.asarray(sol.x) - x_ref[:8]).max() <= 1e-5


def test_first_check_keeps_rho_adaptation():
    # from OSQP's rho = 0.1, the adaptation still finds a smaller rho when the first block is long
    (P, A, q, l, u), x_ref = _tank()
    late = _vsolve(QPSettings(eps_abs=1e-7, eps_rel=1e-7, first_check=60), P, A, q, l, u)
    assert np.all(np.asarray(late.status) == QPStatus.SUCCESS)
    assert float(np.asarray(late.rho).max()) < 0.05
    assert np.abs(np.asarray(late.x) - x_ref).max() <= 1e-5


def test_float32_iterations_hand_over_to_float64():
    # without polishing, float32 iterates cannot meet eps 1e-9: float64 takes over after 50
    (P, A, q, l, u), x_ref = _tank()
    k = 8
    s = QPSettings(eps_abs=1e-9, eps_rel=0.0, max_iter=20000, rho=0.003, early_polish=False)
    plain = _vsolve(s, P, A, q[:k], l[:k], u[:k])
    mixed = _vsolve(s._replace(float32_iterations=50), P, A, q[:k], l[:k], u[:k])
    assert np.all(np.asarray(mixed.status) == QPStatus.SUCCESS)
    assert np.all(np.asarray(mixed.iterations) > 50)
    assert np.all(np.asarray(mixed.dual_residual) <= 1e-9)
    np.testing.assert_allclose(mixed.x, plain.x, atol=1e-7)
    np.testing.assert_allclose(mixed.x, x_ref[:k], atol=1e-6)


def test_float32_iterations_ignored_for_float32_data():
    (P, A, q, l, u), _ = _tank()
    k = 4
    data = [np.asarray(v, np.float32) for v in (P, A, q[:k], l[:k], u[:k])]
    s = QPSettings(eps_abs=1e-4, eps_rel=1e-4)
    a = _vsolve(s, *data)
    b = _vsolve(s._replace(float32_iterations=100), *data)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.iterations, b.iterations)
