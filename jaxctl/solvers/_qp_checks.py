"""Termination tests, infeasibility certificates and the rho estimate of the ADMM QP solver.

All functions act on a batch of scaled iterates (leading axis ``B``) with shared scaled matrices
and follow OSQP (Stellato et al. 2020, sec. 3.4 and 5.2; OSQP 1.0 ``auxil.c``): residuals are
measured on the unscaled problem, infinity norms throughout.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ._qp_scaling import Scaling

#: Guard of every division (OSQP_DIVISION_TOL).
DIVISION_TOL = 1e-30
RHO_MIN = 1e-6
RHO_MAX = 1e6


def _amax(v: jax.Array) -> jax.Array:
    """Row-wise infinity norm of ``v`` (B, k) -> (B,), zero when ``k = 0``."""
    return jnp.max(jnp.abs(v), axis=-1, initial=0.0)


def _support(y: jax.Array, l: jax.Array, u: jax.Array) -> jax.Array:
    """Support function ``sum(u max(y, 0) + l min(y, 0))`` of the box.

    Components of ``y`` that point into an infinite bound are rounding noise of the ADMM update
    (exactly zero in exact arithmetic) and are ignored, which also avoids ``inf * 0``.
    """
    up = jnp.where((y > 0) & jnp.isfinite(u), u * y, 0.0)
    lo = jnp.where((y < 0) & jnp.isfinite(l), l * y, 0.0)
    return jnp.sum(up + lo, axis=-1)


def matrices_valid(P: jax.Array, A: jax.Array) -> jax.Array:
    """``()`` bool: ``P`` (n, n) and ``A`` (m, n) are finite and ``P`` is symmetric.

    Symmetric means ``max |P - P'| <= sqrt(eps) max |P|``, the tolerance of the eager check.
    Positive semidefiniteness is tested on the scaled ``P`` (:func:`semidefinite`).
    """
    finite = jnp.all(jnp.isfinite(P)) & jnp.all(jnp.isfinite(A))
    tol = jnp.sqrt(jnp.finfo(P.dtype).eps) * jnp.max(jnp.abs(P))
    return finite & (jnp.max(jnp.abs(P - P.T)) <= tol)


def members_valid(q: jax.Array, l: jax.Array, u: jax.Array) -> jax.Array:
    """``(B,)`` bool: finite ``q`` (B, n); bounds (B, m) without NaN, ``l <= u``, ``l < +inf``, ``u > -inf``.

    Comparisons with NaN are false, so ``l <= u`` also rejects NaN bounds.
    """
    rows_ok = (l <= u) & (l < jnp.inf) & (u > -jnp.inf)
    return jnp.all(jnp.isfinite(q), axis=-1) & jnp.all(rows_ok, axis=-1)


def semidefinite(eigenvalues: jax.Array) -> jax.Array:
    """``()`` bool: ascending eigenvalues (n,) of a symmetric matrix are those of a PSD matrix.

    ``lambda_min >= -sqrt(eps) max(lambda_max, 0)``: rounding of a singular PSD matrix passes, a
    negative curvature (a non-convex QP) fails.
    """
    tol = jnp.sqrt(jnp.finfo(eigenvalues.dtype).eps)
    lo, hi = eigenvalues[0], eigenvalues[-1]
    return jnp.isfinite(lo) & (lo >= -tol * jnp.maximum(hi, 0.0))


class Residuals(NamedTuple):
    """Unscaled residuals and their tolerance scales, each ``(B,)``."""

    prim: jax.Array
    prim_scale: jax.Array
    dual: jax.Array
    dual_scale: jax.Array
    gap: jax.Array
    gap_scale: jax.Array
    rho_estimate_ratio: jax.Array


def residuals(P, q, A, l, u, x, z, y, scaling: Scaling) -> Residuals:
    """Residuals of scaled iterates ``x`` (B, n), ``z``, ``y`` (B, m) on the unscaled problem.

    Also returns ``sqrt(prim_rel / dual_rel)`` of OSQP's rho estimate (scaled residuals).
    """
    Einv = 1.0 / scaling.E
    Dinv = 1.0 / scaling.D
    cinv = 1.0 / scaling.c
    Ax = x @ A.T
    Px = x @ P
    Aty = y @ A
    r_prim = Ax - z
    r_dual = Px + q + Aty
    prim = _amax(Einv * r_prim)
    prim_scale = jnp.maximum(_amax(Einv * Ax), _amax(Einv * z))
    dual = cinv * _amax(Dinv * r_dual)
    dual_scale = cinv * jnp.maximum(jnp.maximum(_amax(Dinv * Px), _amax(Dinv * Aty)), _amax(Dinv * q))
    xPx = jnp.sum(x * Px, axis=-1)
    qx = jnp.sum(q * x, axis=-1)
    supp = _support(y, l, u)
    gap = cinv * jnp.abs(xPx + qx + supp)
    gap_scale = cinv * jnp.maximum(jnp.maximum(jnp.abs(xPx), jnp.abs(qx)), jnp.abs(supp))
    # OSQP compute_rho_estimate, on scaled quantities.
    pri_rel = _amax(r_prim) / (jnp.maximum(_amax(Ax), _amax(z)) + DIVISION_TOL)
    dua_rel = _amax(r_dual) / (jnp.maximum(jnp.maximum(_amax(q), _amax(Aty)), _amax(Px)) + DIVISION_TOL)
    ratio = jnp.sqrt(pri_rel / (dua_rel + DIVISION_TOL))
    return Residuals(prim, prim_scale, dual, dual_scale, gap, gap_scale, ratio)


def converged(res: Residuals, eps_abs: float, eps_rel: float, check_gap: bool) -> jax.Array:
    """OSQP termination test ``(B,)`` bool with the given tolerances."""
    ok = res.prim <= eps_abs + eps_rel * res.prim_scale
    ok = ok & (res.dual <= eps_abs + eps_rel * res.dual_scale)
    if check_gap:
        ok = ok & (res.gap <= eps_abs + eps_rel * res.gap_scale)
    return ok


def primal_infeasible(A, l, u, y, dy, scaling: Scaling, eps, inf_l, inf_u, rounding):
    """Primal infeasibility certificate test on the last dual step ``dy`` (B, m) -> (B,) bool.

    ``dy`` certifies infeasibility when ``A' dy = 0`` and ``u' dy+ + l' dy- < 0`` (rel. to
    ``||E dy||``). Components pushing into an infinite bound are projected out first. A step at
    the rounding level of ``y`` (a converged iterate) certifies nothing; ``rounding`` is the unit
    roundoff of the iterations (float32's if they ran in float32). ``eps`` may be a tuple of
    tolerances: the measures are computed once and a tuple of results is returned.
    """
    norm = _amax(scaling.E * dy)
    noise = 100.0 * rounding * _amax(scaling.E * y)
    dy = jnp.where(inf_u, jnp.minimum(dy, 0.0), dy)
    dy = jnp.where(inf_l, jnp.maximum(dy, 0.0), dy)
    supp = _support(dy, l, u)
    atdy = _amax((dy @ A) / scaling.D)
    base = (norm > DIVISION_TOL) & (norm > noise)

    def test(e):
        return base & (supp < -e * norm) & (atdy < e * norm)

    return tuple(test(e) for e in eps) if isinstance(eps, tuple) else test(eps)


def dual_infeasible(P, q, A, x, dx, scaling: Scaling, eps, inf_l, inf_u, rounding):
    """Dual infeasibility certificate test on the last primal step ``dx`` (B, n) -> (B,) bool.

    ``dx`` certifies unboundedness when ``P dx = 0``, ``q' dx < 0`` and ``A dx`` lies in the
    recession cone of ``[l, u]`` (relative to ``||D dx||``). ``eps`` and ``rounding`` as in
    :func:`primal_infeasible`.
    """
    norm = _amax(scaling.D * dx)
    noise = 100.0 * rounding * _amax(scaling.D * x)
    cinv = 1.0 / scaling.c
    qdx = cinv * jnp.sum(q * dx, axis=-1)
    pdx = cinv * _amax((dx @ P) / scaling.D)
    adx = (dx @ A.T) / scaling.E
    # how far A dx leaves the recession cone of [l, u]: its largest component on a finite side
    out = jnp.maximum(
        jnp.max(jnp.where(inf_u, -jnp.inf, adx), axis=-1, initial=-jnp.inf),
        jnp.max(jnp.where(inf_l, -jnp.inf, -adx), axis=-1, initial=-jnp.inf),
    )
    base = (norm > DIVISION_TOL) & (norm > noise)

    def test(e):
        tol = e * norm
        return base & (qdx < -tol) & (pdx < tol) & ~(out > tol)

    return tuple(test(e) for e in eps) if isinstance(eps, tuple) else test(eps)


def certificate(v: jax.Array, scale: jax.Array) -> jax.Array:
    """Unscaled direction ``scale * v`` normalised to unit infinity norm (zero stays zero)."""
    w = scale * v
    nrm = _amax(w)
    return w / jnp.where(nrm > DIVISION_TOL, nrm, 1.0)[..., None]


def aggregate_rho(rho: jax.Array, ratio: jax.Array, active: jax.Array) -> jax.Array:
    """Batch rho estimate: geometric mean over ``active`` members of ``rho * ratio``, clipped."""
    est = jnp.clip(rho * ratio, RHO_MIN, RHO_MAX)
    est = jnp.where(jnp.isfinite(est), est, rho)
    cnt = jnp.sum(active.astype(rho.dtype))
    logs = jnp.sum(jnp.where(active, jnp.log(est), 0.0))
    return jnp.exp(logs / jnp.maximum(cnt, 1.0))
