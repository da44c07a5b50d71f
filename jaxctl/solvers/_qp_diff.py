"""Derivatives of the QP solution by implicit differentiation of the KKT conditions: one JVP rule.

At a solution with active set ``a`` (rows at a bound, guessed as in OSQP polishing) the KKT
conditions ``P x + q + A_a' y_a = 0``, ``A_a x = b_a`` define ``(x, y)`` implicitly (Amos & Kolter,
"OptNet", 2017, sec. 3; OSQP 1.0 ``derivative.c``). The ``custom_jvp`` rule solves the system
linearised at the solution,

    [[P, A_a'], [A_a, 0]] [dx; dy_a] = [-(dP_s x + dq + dA' y_a); db_a - dA_a x],

with ``dP_s = (dP + dP') / 2`` (``P`` is symmetric), ``db_a = du`` on upper-active rows and ``dl``
on lower-active rows, ``dy = 0`` on inactive rows and, from ``z = clip(A x, l, u)``, ``dz = db``
on active rows and ``A dx + dA x`` on the others. The solve is a ``jax.lax.custom_linear_solve``
of a symmetric matrix (its own transpose), so JAX transposes the tangent map for ``jax.grad`` and
``jacrev``; there is no separate VJP. For cotangents ``(g_x, g_y, g_z)`` the transpose solves
``[[P, A_a'], [A_a, 0]] [w_x; w_y] = [g_x + A_i' g_z,i; g_y]`` (``i``: inactive rows) and gives

    dL/dq = -w_x,   dL/dP = -(w_x x' + x w_x') / 2,   dL/dA = -(y_a w_x' + w_y x') + g_z,i x',
    dL/du = w_y + g_z on upper-active rows,   dL/dl = w_y + g_z on lower-active rows.

The system is solved regularised with iterative refinement (``_qp_polish.kkt_solve``), so
degenerate active sets give finite (least-change) derivatives; problems that are not SUCCESS /
SOLVED_INACCURATE, or whose solution is not finite, get zero derivatives. Nothing is computed
unless a derivative is requested: without tangents the rule does not run, and with tangents on the
warm start ``(x0, z0, y0, rho0)`` only, whose derivatives are zero, it returns symbolic zeros;
the terms of data that is not perturbed are skipped. The other outputs (status, iterations,
residuals, rho) have symbolic zero tangents (``float0`` for the integer ones). Second derivatives
(``jax.hessian``) are not supported.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero, zero_from_primal

from ._qp_batch import make_core
from ._qp_polish import active_set, kkt_solve
from ._qp_types import QPSettings, QPStatus


def _given(t) -> bool:
    return type(t) is not SymbolicZero


def _tangents(P, A, l, u, x, y, status, dP, dq, dA, dl, du):
    """``(dx, dy, dz)`` of one problem at its solution ``(x, y)`` (tangents may be symbolic zeros)."""
    n, m = x.shape[0], y.shape[0]
    dtype = P.dtype
    ok = (status == int(QPStatus.SUCCESS)) | (status == int(QPStatus.SOLVED_INACCURATE))
    ok = ok & jnp.all(jnp.isfinite(x)) & jnp.all(jnp.isfinite(y))
    x = jnp.where(ok, x, 0.0)  # a failed member's iterate must not reach (even masked) products
    y = jnp.where(ok, y, 0.0)
    tiny = jnp.finfo(dtype).eps
    scale = jnp.maximum(1.0, jnp.maximum(jnp.max(jnp.abs(P)), jnp.max(jnp.abs(A), initial=0.0)))
    delta = jnp.sqrt(tiny) * 1e-1 * scale
    z = jnp.clip(A @ x, l, u)
    lower, upper = active_set(z, y, l, u)
    act = lower | upper
    a = act.astype(dtype)
    Aa = A * a[:, None]
    ya = jnp.where(act, y, 0.0)

    # right-hand side from the perturbed data only; one vector, so that it is linear in the
    # tangents as a whole (custom_linear_solve transposes only a right-hand side of tangents)
    rx = jnp.zeros((n,), dtype)
    dAx = jnp.zeros((m,), dtype)
    if _given(dq):
        rx = rx - dq
    if _given(dP):
        rx = rx - 0.5 * ((dP + dP.T) @ x)
    if _given(dA):
        rx = rx - dA.T @ ya
        dAx = dA @ x
    db = jnp.zeros((m,), dtype)
    if _given(du):
        db = jnp.where(upper, du, db)
    if _given(dl):
        db = jnp.where(lower, dl, db)
    ry = jnp.where(act, db - dAx, 0.0)
    rhs = jnp.where(ok, jnp.concatenate([rx, ry]), 0.0)

    def matvec(w):  # the masked KKT matrix of kkt_solve (inactive rows: -I)
        wx, wy = w[:n], w[n:]
        return jnp.concatenate([P @ wx + Aa.T @ wy, Aa @ wx - (1.0 - a) * wy])

    def solve(_, b):
        wx, wy = kkt_solve(P, A, act, b[:n], b[n:], delta, refine=5)
        return jnp.concatenate([wx, wy])

    w = jax.lax.custom_linear_solve(matvec, rhs, solve, symmetric=True)
    dx = jnp.where(ok, w[:n], 0.0)
    dy = jnp.where(ok & act, w[n:], 0.0)
    dz = jnp.where(ok, jnp.where(act, db, A @ dx + dAx), 0.0)
    return dx, dy, dz


@functools.lru_cache(maxsize=64)
def make_diff_core(settings: QPSettings):
    """:func:`make_core` with a ``custom_jvp`` that differentiates x, y, z implicitly."""
    core = make_core(settings)

    @jax.custom_jvp
    def solve(P, q, A, l, u, x0, z0, y0, rho0):
        return core(P, q, A, l, u, x0, z0, y0, rho0)

    def solve_jvp(primals, tangents):
        P, q, A, l, u = primals[:5]
        out = core(*primals)
        zeros = tuple(zero_from_primal(v, symbolic_zeros=True) for v in out)
        data = tangents[:5]  # the warm start (x0, z0, y0, rho0) has zero derivatives
        if not any(_given(t) for t in data):
            return out, zeros
        x, y, status = out[0], out[1], out[3]
        dxyz = _tangents(P, A, l, u, x, y, status, *data)
        return out, dxyz + zeros[3:]

    solve.defjvp(solve_jvp, symbolic_zeros=True)
    return solve
