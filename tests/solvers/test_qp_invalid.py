"""Invalid QP data: a ``ValueError`` eagerly, the status ``INVALID_INPUT`` under ``jit`` and ``vmap``.

Under ``vmap`` one bad member among 1,024 must not change the answers of the others (the shared
rho, scaling and row classes ignore it).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_qp import random_qp

import jaxctl
from jaxctl.solvers import QPProblem, QPSettings, QPStatus, solve_qp

S = QPSettings(eps_abs=1e-8, eps_rel=1e-8)
INVALID = int(QPStatus.INVALID_INPUT)
N_BATCH = 1024


def _nonconvex():
    """The issue's case: ``P = diag(1, -0.05)`` on a box; the saddle x = 0 is no minimum."""
    return QPProblem(np.diag([1.0, -0.05]), np.zeros(2), np.eye(2), -np.ones(2), np.ones(2))


# (name, change of one problem's data, the eager error message)
MEMBER_CASES = [
    ("l > u", lambda p: p._replace(l=p.l.at[3].set(p.u[3] + 2.0)), "l must be <= u"),
    ("NaN in l", lambda p: p._replace(l=p.l.at[4].set(jnp.nan)), "NaN"),
    ("NaN in u", lambda p: p._replace(u=p.u.at[4].set(jnp.nan)), "NaN"),
    ("l = +inf", lambda p: p._replace(l=p.l.at[5].set(jnp.inf), u=p.u.at[5].set(jnp.inf)), "inf"),
    ("u = -inf", lambda p: p._replace(l=p.l.at[5].set(-jnp.inf), u=p.u.at[5].set(-jnp.inf)), "inf"),
    ("NaN in q", lambda p: p._replace(q=p.q.at[0].set(jnp.nan)), "q must be finite"),
    ("inf in q", lambda p: p._replace(q=p.q.at[1].set(jnp.inf)), "q must be finite"),
]
MATRIX_CASES = [
    ("NaN in P", lambda p: p._replace(P=p.P.at[0, 0].set(jnp.nan)), "P must be finite"),
    ("inf in A", lambda p: p._replace(A=p.A.at[2, 1].set(jnp.inf)), "A must be finite"),
    ("P not symmetric", lambda p: p._replace(P=p.P.at[0, 1].add(1.0)), "symmetric"),
    ("P indefinite", lambda p: p._replace(P=p.P - 20.0 * jnp.eye(p.P.shape[0])), "semi-definite"),
]
ALL_CASES = MEMBER_CASES + MATRIX_CASES
IDS = [c[0] for c in ALL_CASES]
JIT_SOLVE = jax.jit(solve_qp)  # settings is a static argument of jit
SOLVE_OWN_MATRICES = jax.jit(jax.vmap(lambda p: solve_qp(p, S)))


def _base():
    return QPProblem(*map(jnp.asarray, random_qp(3)))


def _assert_invalid(sol):
    assert int(sol.status) == INVALID
    assert all(np.all(np.isnan(np.asarray(v))) for v in (sol.x, sol.y, sol.z))
    with pytest.raises(jaxctl.SolverError, match="INVALID_INPUT"):
        jaxctl.raise_if_failed(sol)


@pytest.mark.parametrize("name, change, message", ALL_CASES, ids=IDS)
def test_eager_raises_and_jit_reports_invalid_input(name, change, message):
    bad = change(_base())
    with pytest.raises(ValueError, match=message):
        solve_qp(bad, S)
    _assert_invalid(JIT_SOLVE(bad, S))


def test_nonconvex_box_qp_is_not_solved_at_its_saddle():
    prob = _nonconvex()
    with pytest.raises(ValueError, match="semi-definite"):
        solve_qp(prob, S)
    _assert_invalid(JIT_SOLVE(QPProblem(*map(jnp.asarray, prob)), S))
    # the same cost with a small positive curvature is a valid QP and is solved
    ok = JIT_SOLVE(QPProblem(*map(jnp.asarray, prob))._replace(P=jnp.diag(jnp.array([1.0, 0.05]))), S)
    assert int(ok.status) == QPStatus.SUCCESS
    np.testing.assert_allclose(ok.x, [0.0, 0.0], atol=1e-8)


@pytest.fixture(scope="module")
def batch():
    """1,024 QPs sharing ``P``, ``A`` (random ``q`` and bound shifts) and their solutions."""
    base = _base()
    rng = np.random.default_rng(7)
    q = base.q + jnp.asarray(rng.standard_normal((N_BATCH, base.q.shape[0])))
    shift = jnp.asarray(rng.uniform(-0.2, 0.2, (N_BATCH, 1)))
    probs = QPProblem(base.P, q, base.A, base.l + shift, base.u + shift)
    solve = jax.jit(jax.vmap(lambda p: solve_qp(p, S), in_axes=(QPProblem(None, 0, None, 0, 0),)))
    good = solve(probs)
    assert np.all(np.asarray(good.status) == QPStatus.SUCCESS)
    return probs, solve, good


def _member(probs, i):
    return QPProblem(probs.P, probs.q[i], probs.A, probs.l[i], probs.u[i])


def _set_member(probs, i, one):
    return QPProblem(probs.P, probs.q.at[i].set(one.q), probs.A, probs.l.at[i].set(one.l),
                     probs.u.at[i].set(one.u))  # fmt: skip


def _assert_others_unchanged(sol, good, i):
    status = np.asarray(sol.status)
    assert status[i] == INVALID and np.all(np.isnan(np.asarray(sol.x[i])))
    others = np.arange(N_BATCH) != i
    assert np.all(status[others] == QPStatus.SUCCESS)
    np.testing.assert_allclose(np.asarray(sol.x)[others], np.asarray(good.x)[others], atol=1e-7)


@pytest.mark.parametrize("name, change, message", MEMBER_CASES, ids=[c[0] for c in MEMBER_CASES])
def test_one_bad_member_of_a_shared_batch(batch, name, change, message):
    probs, solve, good = batch
    i = 517
    bad = _set_member(probs, i, change(_member(probs, i)))
    _assert_others_unchanged(solve(bad), good, i)


@pytest.mark.parametrize("name, change, message", MATRIX_CASES, ids=[c[0] for c in MATRIX_CASES])
def test_one_bad_matrix_in_a_batch_of_own_matrices(batch, name, change, message):
    # a batched P or A takes the member-wise path: each member checks its own matrices
    probs, _, good = batch
    i = 211
    one = change(_member(probs, i))
    P = jnp.broadcast_to(probs.P, (N_BATCH,) + probs.P.shape).at[i].set(one.P)
    A = jnp.broadcast_to(probs.A, (N_BATCH,) + probs.A.shape).at[i].set(one.A)
    sol = SOLVE_OWN_MATRICES(QPProblem(P, probs.q, A, probs.l, probs.u))
    _assert_others_unchanged(sol, good, i)


def test_a_bad_shared_matrix_invalidates_the_whole_batch(batch):
    probs, solve, _ = batch
    sol = solve(probs._replace(P=probs.P.at[1, 1].set(jnp.nan)))
    assert np.all(np.asarray(sol.status) == INVALID)


def test_warm_start_from_an_invalid_member_is_ignored(batch):
    # the NaN solution of an invalid member, used as the next warm start, starts that member cold
    probs, _, good = batch
    k, i = 8, 5
    few = QPProblem(probs.P, probs.q[:k], probs.A, probs.l[:k], probs.u[:k])
    solve = jax.vmap(lambda p, w=None: solve_qp(p, S, init=w), in_axes=(QPProblem(None, 0, None, 0, 0), 0))
    first = jax.vmap(lambda p: solve_qp(p, S), in_axes=(QPProblem(None, 0, None, 0, 0),))(
        _set_member(few, i, MEMBER_CASES[5][1](_member(few, i)))
    )
    assert int(first.status[i]) == INVALID
    warm = solve(few, first)
    assert np.all(np.asarray(warm.status) == QPStatus.SUCCESS)
    np.testing.assert_allclose(warm.x, good.x[:k], atol=1e-7)
