"""The one driver of the ADMM QP solver (OSQP algorithm, Stellato et al. 2020, Algorithm 1).

The driver solves a batch of ``B`` problems that share ``P`` and ``A`` (``q``, ``l``, ``u`` and
the warm starts differ), so that one scaling and one factorisation of the reduced KKT matrix
``P + sigma I + A' diag(rho) A`` serve the batch and every iteration is a matrix-matrix product.
A single problem is the batch ``B = 1``; ``jax.vmap`` over problems with different matrices vmaps
this driver (see ``_qp_batch.py``).

Loop structure (vmap friendly): an outer ``while_loop`` whose body runs ``check_interval`` ADMM
iterations in a ``fori_loop``, then the termination / infeasibility tests, then (every
``adaptive_rho_interval`` iterations) the rho update and refactorisation. Members that finished are
frozen; the loop stops when every member has a status. rho is shared by the batch and adapted
from the geometric mean of the members' OSQP estimates (for ``B = 1`` this is OSQP's rule).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.linalg import cho_solve

from . import _qp_checks as chk
from ._qp_polish import polish_batch
from ._qp_scaling import Scaling, ruiz_scale, scale_bounds, scale_iterates, unscale_iterates
from ._qp_types import RUNNING, QPSettings, QPStatus

#: Bounds with ``|v| >= INF_BOUND`` are treated as infinite.
INF_BOUND = 1e20
RHO_EQ_OVER_RHO_INEQ = 1e3
RHO_TOL = 1e-4


class RawSolution(NamedTuple):
    """Batched driver output: ``x`` (B, n), ``y``, ``z`` (B, m), others (B,) except ``rho`` ()."""

    x: jax.Array
    y: jax.Array
    z: jax.Array
    status: jax.Array
    iterations: jax.Array
    primal_residual: jax.Array
    dual_residual: jax.Array
    duality_gap: jax.Array
    rho: jax.Array


class _State(NamedTuple):
    x: jax.Array
    z: jax.Array
    y: jax.Array
    dx: jax.Array
    dy: jax.Array
    status: jax.Array
    iters: jax.Array
    prim: jax.Array
    dual: jax.Array
    gap: jax.Array
    rho: jax.Array
    factor: jax.Array
    k: jax.Array


def _rho_vector(rho, free, eq):
    """Per-row rho ``(m,)``: tiny on free rows, ``1e3 rho`` on equality rows."""
    return jnp.where(free, chk.RHO_MIN, jnp.where(eq, RHO_EQ_OVER_RHO_INEQ * rho, rho))


def _factor(P, A, rho_vec, sigma, kind):
    """Factor ``P + sigma I + A' diag(rho_vec) A``: Cholesky factor or explicit inverse."""
    n = P.shape[0]
    K = P + sigma * jnp.eye(n, dtype=P.dtype) + (A.T * rho_vec) @ A
    L = jnp.linalg.cholesky(K)
    if kind == "inverse":
        return cho_solve((L, True), jnp.eye(n, dtype=P.dtype))
    return L


def _solve(factor, rhs, kind):
    """Solve with the factored KKT matrix for a batch of right-hand sides ``(B, n)``."""
    if kind == "inverse":
        return rhs @ factor
    return cho_solve((factor, True), rhs.T).T


def admm_solve(P, q, A, l, u, x0, z0, y0, rho0, settings: QPSettings) -> RawSolution:
    """Solve ``B`` QPs with shared ``P`` (n, n), ``A`` (m, n).

    Args:
        P, A: shared matrices.
        q: ``(B, n)``; l, u: ``(B, m)`` (``+-inf`` allowed).
        x0, z0, y0: ``(B, n)``, ``(B, m)``, ``(B, m)`` unscaled warm starts (zeros: cold start).
        rho0: ``()`` initial rho of inequality rows.
        settings: static :class:`QPSettings`.

    Returns:
        A :class:`RawSolution` with unscaled ``x``, ``y``, ``z``.
    """
    s = settings
    dtype = P.dtype
    n_b, m = l.shape
    kind = s.kkt_solver
    inf_l = l <= -INF_BOUND
    inf_u = u >= INF_BOUND
    l = jnp.where(inf_l, -jnp.inf, l)
    u = jnp.where(inf_u, jnp.inf, u)
    # Row classes shared by the batch (one factorisation): a row is free / equality only if it is
    # so in every member; otherwise it gets the inequality rho (any positive rho is valid).
    free = jnp.all(inf_l & inf_u, axis=0)
    eq = jnp.all(jnp.where(inf_l | inf_u, False, (u - l) < RHO_TOL), axis=0) & ~free

    Ps, qs, As, sc = ruiz_scale(P, q, A, s.scaling)
    ls, us = scale_bounds(l, u, sc)
    xs, zs, ys = scale_iterates(x0, z0, y0, sc)
    zs = jnp.clip(zs, ls, us)
    rho = jnp.clip(jnp.asarray(rho0, dtype), chk.RHO_MIN, chk.RHO_MAX)
    factor = _factor(Ps, As, _rho_vector(rho, free, eq), s.sigma, kind)
    setup_ok = jnp.all(jnp.isfinite(factor))

    n_blocks = -(-s.max_iter // s.check_interval)
    max_iter = n_blocks * s.check_interval
    rho_every = max(s.adaptive_rho_interval // s.check_interval, 1)
    alpha = s.alpha
    zero_b = jnp.zeros((n_b,), dtype)
    status0 = jnp.where(setup_ok, RUNNING, int(QPStatus.NUMERICAL_ERROR)).astype(jnp.int32)
    status0 = jnp.broadcast_to(status0, (n_b,))
    state = _State(
        xs, zs, ys, jnp.zeros_like(xs), jnp.zeros_like(ys), status0,
        jnp.zeros((n_b,), jnp.int32), zero_b + jnp.inf, zero_b + jnp.inf, zero_b + jnp.inf,
        rho, factor, jnp.zeros((), jnp.int32),
    )  # fmt: skip

    def admm_iter(carry, rho_vec, factor):
        x, z, y, _, _ = carry
        rhs = s.sigma * x - qs + (rho_vec * z - y) @ As
        xt = _solve(factor, rhs, kind)
        zt = xt @ As.T
        xn = alpha * xt + (1.0 - alpha) * x
        zr = alpha * zt + (1.0 - alpha) * z
        zn = jnp.clip(zr + y / rho_vec, ls, us)
        yn = y + rho_vec * (zr - zn)
        return xn, zn, yn, xn - x, yn - y

    def body(st: _State) -> _State:
        running = st.status == RUNNING
        rho_vec = _rho_vector(st.rho, free, eq)
        carry = (st.x, st.z, st.y, st.dx, st.dy)
        x, z, y, dx, dy = lax.fori_loop(
            0, s.check_interval, lambda _, c: admm_iter(c, rho_vec, st.factor), carry
        )
        k = st.k + s.check_interval
        res = chk.residuals(Ps, qs, As, ls, us, x, z, y, sc)
        finite = (
            jnp.all(jnp.isfinite(x), axis=-1)
            & jnp.all(jnp.isfinite(y), axis=-1)
            & jnp.all(jnp.isfinite(z), axis=-1)
            & jnp.isfinite(res.prim) & jnp.isfinite(res.dual)
        )  # fmt: skip

        def classify(f):
            solved = chk.converged(res, f * s.eps_abs, f * s.eps_rel, s.check_dualgap)
            pinf = chk.primal_infeasible(As, ls, us, y, dy, sc, f * s.eps_prim_inf, inf_l, inf_u)
            dinf = chk.dual_infeasible(Ps, qs, As, x, dx, sc, f * s.eps_dual_inf, inf_l, inf_u)
            return solved, pinf, dinf

        solved, pinf, dinf = classify(1.0)
        new = jnp.where(
            solved,
            int(QPStatus.SOLVED),
            jnp.where(pinf, int(QPStatus.PRIMAL_INFEASIBLE),
                      jnp.where(dinf, int(QPStatus.DUAL_INFEASIBLE), RUNNING)),
        )  # fmt: skip
        solved10, pinf10, dinf10 = classify(10.0)
        last = jnp.where(
            solved10,
            int(QPStatus.SOLVED_INACCURATE),
            jnp.where(pinf10, int(QPStatus.PRIMAL_INFEASIBLE_INACCURATE),
                      jnp.where(dinf10, int(QPStatus.DUAL_INFEASIBLE_INACCURATE),
                                int(QPStatus.MAX_ITER))),
        )  # fmt: skip
        new = jnp.where((new == RUNNING) & (k >= max_iter), last, new)
        new = jnp.where(finite, new, int(QPStatus.NUMERICAL_ERROR)).astype(jnp.int32)
        keep = running & finite  # members whose new iterate is adopted

        def sel(a, b):
            return jnp.where(keep.reshape(keep.shape + (1,) * (a.ndim - 1)), a, b)

        status = jnp.where(running, new, st.status)
        nxt = _State(
            sel(x, st.x), sel(z, st.z), sel(y, st.y), sel(dx, st.dx), sel(dy, st.dy), status,
            jnp.where(running, k, st.iters).astype(jnp.int32),
            sel(res.prim, st.prim), sel(res.dual, st.dual), sel(res.gap, st.gap),
            st.rho, st.factor, k,
        )  # fmt: skip
        if not s.adaptive_rho:
            return nxt
        still = status == RUNNING
        rho_new = chk.aggregate_rho(st.rho, res.rho_estimate_ratio, still & keep)
        change = (rho_new > st.rho * s.adaptive_rho_tolerance) | (rho_new < st.rho / s.adaptive_rho_tolerance)
        due = ((k // s.check_interval) % rho_every == 0) & jnp.any(still) & change

        def refactor(_):
            f = _factor(Ps, As, _rho_vector(rho_new, free, eq), s.sigma, kind)
            ok = jnp.all(jnp.isfinite(f))
            return jnp.where(ok, rho_new, st.rho), jnp.where(ok, f, st.factor)

        rho_k, factor_k = lax.cond(due, refactor, lambda _: (st.rho, st.factor), None)
        return nxt._replace(rho=rho_k, factor=factor_k)

    st = lax.while_loop(lambda st: jnp.any(st.status == RUNNING), body, state)

    x, z, y = st.x, st.z, st.y
    prim, dual, gap = st.prim, st.dual, st.gap
    if s.polish:
        pol = polish_batch(Ps, qs, As, ls, us, x, z, y, sc, s, st.status == int(QPStatus.SOLVED))
        x, z, y, prim, dual, gap = pol
    xu, zu, yu = unscale_iterates(x, z, y, sc)
    # Infeasible members return their certificates (unit infinity norm, unscaled).
    pcert = chk.certificate(st.dy, sc.E)
    dcert = chk.certificate(st.dx, sc.D)
    pinf = (st.status == int(QPStatus.PRIMAL_INFEASIBLE)) | (
        st.status == int(QPStatus.PRIMAL_INFEASIBLE_INACCURATE)
    )
    dinf = (st.status == int(QPStatus.DUAL_INFEASIBLE)) | (
        st.status == int(QPStatus.DUAL_INFEASIBLE_INACCURATE)
    )
    yu = jnp.where(pinf[:, None], pcert, yu)
    xu = jnp.where(dinf[:, None], dcert, xu)
    return RawSolution(xu, yu, zu, st.status, st.iters, prim, dual, gap, st.rho)


def scaling_of(P, q, A, passes) -> Scaling:
    """The scaling :func:`admm_solve` uses (for tests and diagnostics)."""
    return ruiz_scale(P, q, A, passes)[3]
