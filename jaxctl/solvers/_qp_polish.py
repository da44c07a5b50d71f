"""Active-set KKT solves: OSQP solution polishing and the linear system of implicit derivatives.

At a solution, rows are guessed active as in OSQP's ``polish.c``: lower-active when
``z - l < -y``, upper-active when ``u - z < y`` (equality rows are always active). With ``a`` the
``(m,)`` 0/1 active mask, the dense symmetric system (fixed shape, inactive rows pinned to zero)

    [ P + delta I      A' diag(a)             ] [x]   [r_x]
    [ diag(a) A     -delta diag(a) - (I - a)  ] [y] = [r_y]

is quasi-definite, hence always solvable; iterative refinement against ``delta = 0`` removes the
regularisation bias where the unregularised system is nonsingular and stays bounded where it is
singular (degenerate active sets), so it never produces NaN from finite data.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import _qp_checks as chk
from ._qp_scaling import Scaling


def active_set(z, y, l, u):
    """Active masks ``(lower, upper)`` of rows, each shaped like ``y`` (OSQP polish rule)."""
    lower = (z - l) < -y
    upper = (u - z) < y
    return lower & ~upper, upper


def kkt_solve(P, A, active, r_x, r_y, delta, refine):
    """Solve the masked KKT system above for one problem.

    Args:
        P: ``(n, n)``; A: ``(m, n)``; active: ``(m,)`` bool.
        r_x: ``(n,)``; r_y: ``(m,)`` right-hand side (``r_y`` is zeroed on inactive rows).
        delta: regularisation (> 0).
        refine: number of iterative refinement steps.

    Returns:
        ``(x, y)`` with ``y = 0`` on inactive rows.
    """
    n = P.shape[0]
    m = A.shape[0]
    dtype = P.dtype
    a = active.astype(dtype)
    Aa = A * a[:, None]
    top = jnp.concatenate([P, Aa.T], axis=1)
    bot = jnp.concatenate([Aa, -jnp.diag(1.0 - a)], axis=1)
    M0 = jnp.concatenate([top, bot], axis=0)
    reg = jnp.concatenate([jnp.full((n,), delta, dtype), -delta * a])
    Md = M0 + jnp.diag(reg)
    rhs = jnp.concatenate([r_x, jnp.where(active, r_y, 0.0)])
    lu = jax.scipy.linalg.lu_factor(Md)
    w = jax.scipy.linalg.lu_solve(lu, rhs)
    for _ in range(refine):
        w = w + jax.scipy.linalg.lu_solve(lu, rhs - M0 @ w)
    x = w[:n]
    y = jnp.where(active, w[n : n + m], 0.0)
    return x, y


def _polish_one(P, q, A, l, u, z, y, delta, refine):
    lower, upper = active_set(z, y, l, u)
    act = lower | upper
    b = jnp.where(upper, u, jnp.where(lower, l, 0.0))
    return kkt_solve(P, A, act, -q, b, delta, refine)


def polish_batch(P, q, A, l, u, x, z, y, scaling: Scaling, settings, mask):
    """Polish solved members of a scaled batch; keep a polished member only if it is better.

    Args:
        P, A: scaled shared matrices; q ``(B, n)``, l, u, z, y ``(B, m)``, x ``(B, n)`` scaled.
        scaling: the :class:`Scaling` of the batch.
        settings: :class:`QPSettings` (``polish_delta``, ``polish_refine_iter``).
        mask: ``(B,)`` members to try (those solved).

    Returns:
        ``(x, z, y, prim, dual, gap)``: scaled iterates and unscaled residuals of the kept ones.
    """
    xp, yp = jax.vmap(
        lambda qi, li, ui, zi, yi: _polish_one(
            P, qi, A, li, ui, zi, yi, settings.polish_delta, settings.polish_refine_iter
        )
    )(q, l, u, z, y)
    zp = jnp.clip(xp @ A.T, l, u)
    r0 = chk.residuals(P, q, A, l, u, x, z, y, scaling)
    r1 = chk.residuals(P, q, A, l, u, xp, zp, yp, scaling)
    tiny = 1e-10
    better = ((r1.prim < r0.prim) & (r1.dual < r0.dual)) | (
        ((r1.prim < r0.prim) & (r0.dual < tiny)) | ((r1.dual < r0.dual) & (r0.prim < tiny))
    )
    finite = jnp.all(jnp.isfinite(xp), axis=-1) & jnp.all(jnp.isfinite(yp), axis=-1)
    # A wrong active-set guess (a dual of the wrong sign) still gives tiny residuals; the duality
    # gap exposes it, so the polished point must not increase the gap either.
    take = mask & better & finite & (r1.gap <= r0.gap)
    t2 = take[:, None]
    return (
        jnp.where(t2, xp, x),
        jnp.where(t2, zp, z),
        jnp.where(t2, yp, y),
        jnp.where(take, r1.prim, r0.prim),
        jnp.where(take, r1.dual, r0.dual),
        jnp.where(take, r1.gap, r0.gap),
    )


class SharedPolish(NamedTuple):
    """Matrices of :func:`polish_shared`, computed once per batch with shared ``P``, ``A``.

    Attributes:
        H: ``(n, n)`` inverse of ``P + delta I``.
        AH: ``(m, n)`` the product ``A H``.
        G: ``(m, m)`` the Schur complement ``A H A'`` of all rows.
    """

    H: jax.Array
    AH: jax.Array
    G: jax.Array


def shared_polish_setup(P, A, delta) -> SharedPolish:
    """Factor ``P + delta I`` once for :func:`polish_shared` (NaN entries if it is not PD)."""
    n = P.shape[0]
    L = jnp.linalg.cholesky(P + delta * jnp.eye(n, dtype=P.dtype))
    H = jax.scipy.linalg.cho_solve((L, True), jnp.eye(n, dtype=P.dtype))
    AH = A @ H
    G = AH @ A.T
    return SharedPolish(H, AH, 0.5 * (G + G.T))  # exactly symmetric: its blocks skip symmetrising


def polish_shared(P, q, A, l, u, z, y, sp: SharedPolish, delta, refine, kmax, factor_dtype=None):
    """Polish a batch with shared ``P`` (n, n), ``A`` (m, n) by a Schur complement in ``y``.

    The regularised KKT system of the module docstring, restricted to the (at most ``kmax``)
    active rows, is solved as ``(A_a H A_a' + delta I) y_a = A_a H r_x - r_y``,
    ``x = H (r_x - A_a' y_a)`` with the shared ``H = (P + delta I)^-1``: one ``kmax x kmax``
    Cholesky factorisation per member instead of an ``(n + m)`` LU. Iterative refinement against
    ``delta = 0`` follows, with residuals in the data's precision; the duals are projected on the
    signs of their active bounds.

    Args:
        P, A: scaled shared matrices; q ``(B, n)``; l, u, z, y ``(B, m)`` scaled.
        sp: :func:`shared_polish_setup` of ``P``, ``A``.
        delta: regularisation; refine: refinement steps; kmax: static row budget.
        factor_dtype: precision of the Schur factorisation and its solves (default: the data's);
            float32 halves their cost, and the refinement restores the accuracy (each step gains
            about ``cond(S) * 6e-8``).

    Returns:
        ``(x, z, y, ok)``: polished iterates ``(B, n)``, ``(B, m)``, ``(B, m)`` and ``(B,)``
        whether the member had at most ``kmax`` active rows and a finite result.
    """
    dtype = P.dtype
    fdt = dtype if factor_dtype is None else factor_dtype
    lower, upper = active_set(z, y, l, u)
    act = lower | upper
    count = jnp.sum(act, axis=-1)
    n_b, m = act.shape
    rows = jnp.arange(n_b)[:, None]
    # slot of each active row (a scatter: much cheaper than a batched argsort); free slots -> row 0
    slot = jnp.where(act, jnp.cumsum(act, axis=-1) - 1, kmax)
    idx = (
        jnp.zeros((n_b, kmax), jnp.int32)
        .at[rows, slot]
        .set(jnp.broadcast_to(jnp.arange(m, dtype=jnp.int32), (n_b, m)), mode="drop")
    )
    pm = jnp.arange(kmax) < count[:, None]
    pf = pm.astype(fdt)
    bound = jnp.where(upper, u, jnp.where(lower, l, 0.0))
    b_k = jnp.where(pm, jnp.take_along_axis(bound, idx, axis=-1), 0.0)
    # one gather of the kmax x kmax blocks (indices are in range by construction): a row gather
    # followed by a column gather first writes a (B, kmax, m) array, the largest cost of a polish
    G_k = sp.G.astype(fdt).reshape(-1).at[idx[:, :, None] * m + idx[:, None, :]].get(mode="promise_in_bounds")
    S = G_k * (pf[:, :, None] * pf[:, None, :]) + jax.vmap(jnp.diag)(delta * pf + (1.0 - pf))
    Lc = jax.lax.linalg.cholesky(S, symmetrize_input=False)  # S is symmetric: skip (S + S^T) / 2

    def spread(v_k):  # (B, kmax) on the active slots -> (B, m)
        return jnp.zeros(l.shape, dtype).at[rows, idx].add(jnp.where(pm, v_k, 0.0))

    def solve(r_x, r_y):
        rhs = jnp.take_along_axis(r_x @ sp.AH.T, idx, axis=-1) - r_y
        rhs = jnp.where(pm, rhs, 0.0).astype(fdt)[..., None]
        w = jax.scipy.linalg.cho_solve((Lc, True), rhs)[..., 0].astype(dtype)
        w = jnp.where(pm, w, 0.0)
        return r_x @ sp.H - spread(w) @ sp.AH, w

    x, y_k = solve(-q, b_k)
    for _ in range(refine):
        r_x = -q - x @ P - spread(y_k) @ A
        r_y = jnp.where(pm, b_k - jnp.take_along_axis(x @ A.T, idx, axis=-1), 0.0)
        dx, dy = solve(r_x, r_y)
        x, y_k = x + dx, y_k + dy
    yp = spread(y_k)
    yp = jnp.where(upper, jnp.maximum(yp, 0.0), jnp.where(lower, jnp.minimum(yp, 0.0), 0.0))
    zp = jnp.clip(x @ A.T, l, u)
    ok = (count <= kmax) & jnp.all(jnp.isfinite(x), axis=-1) & jnp.all(jnp.isfinite(yp), axis=-1)
    return x, zp, yp, ok
