"""Reverse-mode gradients of the QP solution by implicit differentiation of the KKT conditions.

At a solution with active set ``a`` (rows at a bound, guessed as in OSQP polishing) the KKT
conditions ``P x + q + A_a' y_a = 0``, ``A_a x = b_a`` define ``(x, y)`` implicitly (Amos & Kolter,
"OptNet", 2017, sec. 3; OSQP 1.0 ``derivative.c``). For cotangents ``(g_x, g_y)`` the adjoint
system ``[[P, A_a'], [A_a, 0]] [w_x; w_y] = [g_x; g_y]`` gives

    dL/dq = -w_x,   dL/dP = -(w_x x' + x w_x') / 2,   dL/dA = -(y w_x' + w_y x'),
    dL/du_i = w_y,i (upper-active rows),   dL/dl_i = w_y,i (lower-active rows).

The adjoint system is solved regularised with iterative refinement (``_qp_polish.kkt_solve``), so
degenerate active sets give finite (least-change) gradients; problems that are not SUCCESS /
SOLVED_INACCURATE get zero gradients. Nothing is computed unless a gradient is requested.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ._qp_batch import make_core
from ._qp_polish import active_set, kkt_solve
from ._qp_types import QPSettings, QPStatus


def _adjoint(P, A, l, u, x, y, status, gx, gy, gz):
    dtype = P.dtype
    tiny = jnp.finfo(dtype).eps
    scale = jnp.maximum(1.0, jnp.maximum(jnp.max(jnp.abs(P)), jnp.max(jnp.abs(A), initial=0.0)))
    delta = jnp.sqrt(tiny) * 1e-1 * scale
    z = jnp.clip(A @ x, l, u)
    lower, upper = active_set(z, y, l, u)
    act = lower | upper
    gx = gx + A.T @ gz  # z = A x at a solution
    wx, wy = kkt_solve(P, A, act, gx, gy, delta, refine=5)
    ya = jnp.where(act, y, 0.0)
    ok = (status == int(QPStatus.SUCCESS)) | (status == int(QPStatus.SOLVED_INACCURATE))
    ok = ok & jnp.all(jnp.isfinite(wx)) & jnp.all(jnp.isfinite(wy))

    def mask(v):
        return jnp.where(ok, v, jnp.zeros_like(v))

    gP = -0.5 * (jnp.outer(wx, x) + jnp.outer(x, wx))
    gq = -wx
    gA = -(jnp.outer(ya, wx) + jnp.outer(wy, x))
    gu = jnp.where(upper, wy, 0.0)
    gl = jnp.where(lower, wy, 0.0)
    return mask(gP), mask(gq), mask(gA), mask(gl), mask(gu)


@functools.lru_cache(maxsize=64)
def make_diff_core(settings: QPSettings):
    """:func:`make_core` with a ``custom_vjp`` that differentiates x, y, z implicitly."""
    core = make_core(settings)

    @jax.custom_vjp
    def solve(P, q, A, l, u, x0, z0, y0, rho0):
        return core(P, q, A, l, u, x0, z0, y0, rho0)

    def fwd(P, q, A, l, u, x0, z0, y0, rho0):
        out = core(P, q, A, l, u, x0, z0, y0, rho0)
        return out, (P, A, l, u, out[0], out[1], out[3], x0, z0, y0, rho0)

    def bwd(res, g):
        P, A, l, u, x, y, status, x0, z0, y0, rho0 = res
        gx, gy, gz = g[0], g[1], g[2]
        gP, gq, gA, gl, gu = _adjoint(P, A, l, u, x, y, status, gx, gy, gz)
        return (
            gP, gq, gA, gl, gu,
            jnp.zeros_like(x0), jnp.zeros_like(z0), jnp.zeros_like(y0), jnp.zeros_like(rho0),
        )  # fmt: skip

    solve.defvjp(fwd, bwd)
    return solve
