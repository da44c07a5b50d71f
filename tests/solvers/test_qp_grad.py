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
