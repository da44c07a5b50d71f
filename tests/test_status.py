"""One status protocol: SUCCESS = 0 everywhere, ``jaxctl.raise_if_failed`` for every result type, and
statuses of the LQR/Riccati family inside ``jit``."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctl
from jaxctl.filters import LowRankStatus, hankel_lowrank
from jaxctl.solvers import LeastSquaresStatus, QPProblem, QPStatus, levenberg_marquardt, solve_qp

UNSTABILISABLE = (np.diag([1.0, 2.0]), np.array([[1.0], [0.0]]))  # the mode at 2 is not controllable
STABILISABLE = (np.array([[0.0, 1.0], [2.0, -1.0]]), np.array([[0.0], [1.0]]))


@pytest.mark.parametrize("enum_type", [QPStatus, jaxctl.RiccatiStatus, LowRankStatus, LeastSquaresStatus])
def test_every_status_enum_spells_success_once(enum_type):
    assert issubclass(enum_type, jaxctl.Status)
    assert enum_type.SUCCESS == 0 and enum_type(0).name == "SUCCESS"
    assert all(isinstance(member.message, str) and member.message for member in enum_type)


@pytest.mark.parametrize(
    "fn, discrete", [(jaxctl.lqr, False), (jaxctl.dlqr, True), (jaxctl.care, False), (jaxctl.dare, True)]
)
def test_lqr_family_reports_an_unstabilisable_pair_inside_jit(fn, discrete):
    A, B = UNSTABILISABLE
    A = 0.5 * A if discrete else A  # discrete: eigenvalues 0.5 and 1 (on the unit circle, uncontrollable)
    Q, R = np.eye(2), np.eye(1)
    bad = jax.jit(lambda A, B: fn(A, B, Q, R))(A, B)
    assert int(bad.status) != jaxctl.RiccatiStatus.SUCCESS
    with pytest.raises(jaxctl.SolverError, match="Riccati solve"):
        jaxctl.raise_if_failed(bad)
    with pytest.raises(ValueError, match="Riccati solve"):  # eagerly: the ValueError stays
        fn(A, B, Q, R)
    good = jax.jit(lambda A, B: fn(A, B, Q, R))(*STABILISABLE)
    assert int(good.status) == jaxctl.RiccatiStatus.SUCCESS
    assert jaxctl.raise_if_failed(good) is good


def test_lqr_result_unpacks_like_python_control_and_carries_its_status():
    res = jaxctl.lqr(*STABILISABLE, np.eye(2), np.eye(1))
    K, S, E = res
    assert len(res) == 3 and res[0] is K and res.K is K and res.S is S and res.E is E
    np.testing.assert_allclose(K, res.K)
    assert int(res.status) == 0
    batch = jax.vmap(lambda q: jaxctl.lqr(*STABILISABLE, q * jnp.eye(2), jnp.eye(1)))(jnp.array([1.0, 2.0]))
    assert batch.K.shape == (2, 1, 2) and batch.status.shape == (2,)
    L, P, E = jaxctl.lqe(STABILISABLE[0], np.eye(2), np.array([[1.0, 0.0]]), np.eye(2), np.eye(1))
    assert L.shape == (2, 1)


def test_lqe_status_inside_jit_for_an_undetectable_pair():
    A = np.diag([1.0, 2.0])
    C = np.array([[1.0, 0.0]])  # the mode at 2 is not observable
    res = jax.jit(lambda A: jaxctl.lqe(A, np.eye(2), C, np.eye(2), np.eye(1)))(A)
    assert int(res.status) != 0


def test_raise_if_failed_on_qp_batches_and_traced_results():
    P, q = np.eye(2), np.array([1.0, -1.0])
    A, l, u = np.eye(2), np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    good = solve_qp(QPProblem(*map(jnp.asarray, (P, q, A, l, u))))
    assert jaxctl.raise_if_failed(good) is good
    infeasible = solve_qp(
        QPProblem(*map(jnp.asarray, (P, q, np.ones((2, 2)), np.array([2.0, -1.0]), np.array([3.0, -0.5]))))
    )
    assert int(infeasible.status) == QPStatus.PRIMAL_INFEASIBLE
    with pytest.raises(jaxctl.SolverError, match="PRIMAL_INFEASIBLE"):
        jaxctl.raise_if_failed(infeasible)
    with pytest.raises(RuntimeError):  # SolverError is also a RuntimeError (solve_qp's earlier error)
        jaxctl.raise_if_failed(infeasible)
    with pytest.raises(TypeError, match="concrete"):
        jax.jit(jaxctl.raise_if_failed)(good)
    with pytest.raises(TypeError, match="no status"):
        jaxctl.raise_if_failed((1, 2))


def test_usable_codes_pass_unless_strict():
    y = jnp.asarray(np.sin(0.3 * np.arange(40.0)) + 0.1 * np.random.default_rng(0).standard_normal(40))
    res = hankel_lowrank(y, window=8, rank=2, max_iter=1, tol=0.0)
    assert int(res.status) == LowRankStatus.MAX_ITER
    assert jaxctl.raise_if_failed(res) is res
    with pytest.raises(jaxctl.SolverError, match="MAX_ITER"):
        jaxctl.raise_if_failed(res, strict=True)


def test_least_squares_failure_is_reported():
    res = levenberg_marquardt(
        lambda x, a: x - a, lambda x, d: x + d, jnp.array([jnp.nan]), 1, jnp.array([1.0])
    )
    assert int(res.status) == LeastSquaresStatus.NONFINITE
    with pytest.raises(jaxctl.SolverError, match="NONFINITE"):
        jaxctl.raise_if_failed(res)
