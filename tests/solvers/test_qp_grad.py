"""Implicit-differentiation gradients of the QP solver against central finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
from test_qp import random_qp

from jaxctl.solvers import QPProblem, QPSettings, QPStatus, solve_qp

S = QPSettings(eps_abs=1e-11, eps_rel=1e-11, max_iter=40000)


def loss(prob, w, v):
    sol = solve_qp(prob, S)
    return jnp.dot(w, sol.x) + 0.3 * jnp.dot(v, sol.y) + sol.objective


def _fd(prob, w, v, direction, h=1e-6):
    plus = QPProblem(*(a + h * d for a, d in zip(prob, direction, strict=True)))
    minus = QPProblem(*(a - h * d for a, d in zip(prob, direction, strict=True)))
    return (float(loss(plus, w, v)) - float(loss(minus, w, v))) / (2 * h)


def test_grad_matches_finite_differences():
    prob = QPProblem(*map(jnp.asarray, random_qp(11, n=5, m=8)))
    sol = solve_qp(prob, S)
    assert int(sol.status) == QPStatus.SUCCESS
    n, m = 5, 8
    rng = np.random.default_rng(0)
    w, v = jnp.asarray(rng.standard_normal(n)), jnp.asarray(rng.standard_normal(m))
    g = jax.grad(loss)(prob, w, v)
    assert all(bool(jnp.all(jnp.isfinite(t))) for t in g)
    # finite bounds only (an infinite bound has no derivative direction)
    lf = np.isfinite(np.asarray(prob.l))
    eq = np.asarray(prob.l == prob.u)
    for k in range(4):
        dP = rng.standard_normal((n, n))
        dl = rng.standard_normal(m) * lf
        du = np.where(eq, dl, rng.standard_normal(m))  # keep equality rows equalities
        d = QPProblem(
            jnp.asarray(dP + dP.T), jnp.asarray(rng.standard_normal(n)),
            jnp.asarray(rng.standard_normal((m, n))), jnp.asarray(dl), jnp.asarray(du),
        )  # fmt: skip
        fd = _fd(prob, w, v, d)
        ad = sum(float(jnp.sum(a * b)) for a, b in zip(g, d, strict=True))
        np.testing.assert_allclose(ad, fd, rtol=1e-4, atol=1e-6, err_msg=f"direction {k}")


def test_grad_safe_at_degenerate_point():
    # the same active constraint twice (linearly dependent active set) and a zero dual
    P = jnp.eye(2)
    q = jnp.array([-2.0, -2.0])
    A = jnp.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    l = jnp.array([-jnp.inf, -jnp.inf, -jnp.inf])
    u = jnp.array([1.0, 1.0, 2.0])  # x2 = 2 exactly at its bound with zero multiplier
    prob = QPProblem(P, q, A, l, u)
    g = jax.grad(lambda p: jnp.sum(solve_qp(p, S).x))(prob)
    for t in g:
        assert bool(jnp.all(jnp.isfinite(t)))
    # x1 = u1 (= u2): d(x1)/d(u1) + d(x1)/d(u2) = 1
    np.testing.assert_allclose(float(g.u[0] + g.u[1]), 1.0, atol=1e-6)


def test_vmap_of_grad_with_shared_matrices():
    base = QPProblem(*map(jnp.asarray, random_qp(12, n=5, m=8)))
    qs = jnp.asarray(np.random.default_rng(1).standard_normal((3, 5)))

    def f(q):
        return jnp.sum(solve_qp(base._replace(q=q), S).x ** 2)

    batched = jax.vmap(jax.grad(f))(qs)
    for i in range(3):
        np.testing.assert_allclose(batched[i], jax.grad(f)(qs[i]), atol=1e-7)


# Forward mode (jacfwd, jvp) and reverse mode through the same JVP rule. The tests share compiled
# programs (the same functions at the same shapes) to keep the file fast. At this point 4 of the 5
# variables are pinned by active rows (1 lower, 2 upper, 1 equality): x depends on all the data.
FWD = QPProblem(*map(jnp.asarray, random_qp(3, n=5, m=8)))


def _xyz(prob):
    sol = solve_qp(prob, S)
    return sol.x, sol.y, sol.z


def _direction(rng):
    """A random perturbation of FWD that keeps P symmetric, infinite bounds and equality rows."""
    n, m = FWD.q.shape[0], FWD.l.shape[0]
    dP = rng.standard_normal((n, n))
    dl = rng.standard_normal(m) * np.isfinite(np.asarray(FWD.l))
    du = np.where(np.asarray(FWD.l == FWD.u), dl, rng.standard_normal(m))
    return QPProblem(
        jnp.asarray(dP + dP.T), jnp.asarray(rng.standard_normal(n)),
        jnp.asarray(rng.standard_normal((m, n))), jnp.asarray(dl), jnp.asarray(du),
    )  # fmt: skip


def _contract(jac, d):
    """Directional derivative ``J d`` from the Jacobian blocks ``jac`` (a QPProblem) of one output."""
    return sum(jnp.tensordot(j, t, axes=t.ndim) for j, t in zip(jac, d, strict=True))


def _jvp(prob, init, d, dx0):
    """``jax.jvp`` of the solution warm-started at ``init``, also perturbing the warm start's x."""
    return jax.jvp(lambda p, x: solve_qp(p, S, init=init._replace(x=x)), (prob, init.x), (d, dx0))


def test_jacfwd_matches_jacrev_and_finite_differences():
    sol = solve_qp(FWD, S)
    assert int(sol.status) == QPStatus.SUCCESS
    jf = jax.jacfwd(_xyz)(FWD)
    jr = jax.jacrev(_xyz)(FWD)
    for out in range(3):  # x, y, z
        for name, a, b in zip(QPProblem._fields, jf[out], jr[out], strict=True):
            assert bool(jnp.all(jnp.isfinite(a))), name
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=f"output {out}, {name}")
    for name, a in zip(QPProblem._fields, jf[0], strict=True):  # no block of dx is trivially zero
        assert float(jnp.max(jnp.abs(a))) > 1e-3, name
    rng = np.random.default_rng(2)
    h = 1e-6
    for k in range(3):
        d = _direction(rng)
        plus = _xyz(QPProblem(*(a + h * t for a, t in zip(FWD, d, strict=True))))
        minus = _xyz(QPProblem(*(a - h * t for a, t in zip(FWD, d, strict=True))))
        _, tan = _jvp(FWD, sol, d, jnp.zeros(5))
        for out, (p, m) in enumerate(zip(plus, minus, strict=True)):
            jd = _contract(jf[out], d)
            np.testing.assert_allclose(jd, (p - m) / (2 * h), rtol=1e-4, atol=1e-5, err_msg=f"dir. {k}")
            np.testing.assert_allclose(tan[out], jd, atol=1e-8, err_msg=f"direction {k}")  # jax.jvp


def test_jvp_under_jit_equals_eager_and_only_the_solution_has_tangents():
    init = solve_qp(FWD, S)
    d = _direction(np.random.default_rng(3))
    dx0 = jnp.asarray(np.random.default_rng(4).standard_normal(5))
    sol, tan = _jvp(FWD, init, d, dx0)
    sol_j, tan_j = jax.jit(_jvp)(FWD, init, d, dx0)
    np.testing.assert_allclose(sol_j.x, sol.x, atol=1e-12)
    for out in range(3):
        assert float(jnp.max(jnp.abs(tan[out]))) > 1e-3
        np.testing.assert_allclose(tan_j[out], tan[out], rtol=1e-10, atol=1e-12)
    # status and iterations are integers (float0 tangents); residuals and rho are not differentiated
    assert tan.status.dtype == jax.dtypes.float0 and tan.iterations.dtype == jax.dtypes.float0
    for t in (tan.primal_residual, tan.dual_residual, tan.duality_gap, tan.rho):
        assert float(t) == 0.0
    x, dx = sol.x, tan.x
    dobj = jnp.dot(x, FWD.P @ dx) + jnp.dot(FWD.q, dx) + 0.5 * jnp.dot(x, d.P @ x) + jnp.dot(d.q, x)
    np.testing.assert_allclose(tan.objective, dobj, rtol=1e-9)
    # the warm start has zero derivatives
    zero = QPProblem(*map(jnp.zeros_like, d))
    _, tan0 = _jvp(FWD, init, zero, dx0)
    for out in range(3):
        np.testing.assert_array_equal(tan0[out], 0.0)


def test_vmap_of_jacfwd_with_shared_matrices_and_a_failing_member():
    # members: two perturbed q, and one whose equality row lies out of reach of the box rows
    rng = np.random.default_rng(5)
    qs = FWD.q + 0.1 * jnp.asarray(rng.standard_normal((3, 5)))
    ls = jnp.broadcast_to(FWD.l, (3, 8)).at[2, 0].set(1e3)
    us = jnp.broadcast_to(FWD.u, (3, 8)).at[2, 0].set(1e3)

    def x(q, l, u):
        sol = solve_qp(FWD._replace(q=q, l=l, u=u), S)
        return sol.x, sol.status

    batched, status = jax.vmap(jax.jacfwd(x, argnums=(0, 1, 2), has_aux=True))(qs, ls, us)
    assert [int(s) for s in status] == [QPStatus.SUCCESS, QPStatus.SUCCESS, QPStatus.PRIMAL_INFEASIBLE]
    for i in range(3):
        prob = FWD._replace(q=qs[i], l=ls[i], u=us[i])
        fwd = jax.jacfwd(_xyz)(prob)[0]  # the programs of the first test
        rev = jax.jacrev(_xyz)(prob)[0]
        for a, b, c in zip(batched, (fwd.q, fwd.l, fwd.u), (rev.q, rev.l, rev.u), strict=True):
            if i == 2:  # the failing member: zero derivatives in every mode
                for j in (a[i], b, c):
                    np.testing.assert_array_equal(j, 0.0)
            else:
                np.testing.assert_allclose(a[i], b, atol=1e-7)
                np.testing.assert_allclose(c, b, atol=1e-9)
        if i < 2:
            assert float(jnp.max(jnp.abs(fwd.q))) > 1e-3


def test_jacfwd_safe_at_degenerate_point():
    # FWD with its inactive box row of x1 (row 3) replaced by a copy of the upper-active box row of
    # x4 (row 6): the same solution, a linearly dependent active set (the shapes of FWD: the
    # programs of the first test)
    A, l, u = FWD.A.at[3].set(FWD.A[6]), FWD.l.at[3].set(FWD.l[6]), FWD.u.at[3].set(FWD.u[6])
    deg = FWD._replace(A=A, l=l, u=u)
    assert int(solve_qp(deg, S).status) == QPStatus.SUCCESS
    jf, jr = jax.jacfwd(_xyz)(deg), jax.jacrev(_xyz)(deg)
    j0 = jax.jacfwd(_xyz)(FWD)
    for out in range(3):
        for a, b in zip(jf[out], jr[out], strict=True):
            assert bool(jnp.all(jnp.isfinite(a))) and bool(jnp.all(jnp.isfinite(b)))
    for a, b in zip((jf[0], jr[0]), (j0[0], j0[0]), strict=True):  # x
        np.testing.assert_allclose(a.q, b.q, atol=1e-6)  # x moves with q as without the copy
        # moving both copies of the bound moves x as moving the single bound did
        np.testing.assert_allclose(a.u[:, 3] + a.u[:, 6], b.u[:, 6], atol=1e-6)
