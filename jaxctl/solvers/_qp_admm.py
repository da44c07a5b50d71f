"""The one driver of the ADMM QP solver (OSQP algorithm, Stellato et al. 2020, Algorithm 1).

The driver solves a batch of ``B`` problems that share ``P`` and ``A`` (``q``, ``l``, ``u`` and
the warm starts differ), so that one scaling and one factorisation of the reduced KKT matrix
``P + sigma I + A' diag(rho) A`` serve the batch and every iteration is a matrix-matrix product.
A single problem is the batch ``B = 1``; ``jax.vmap`` over problems with different matrices vmaps
this driver (see ``_qp_batch.py``).

Loop structure (vmap friendly): an outer ``while_loop`` whose body runs ``check_interval`` ADMM
iterations (``first_check`` in the first block) in a ``fori_loop``, then the termination /
infeasibility tests (and, with ``early_polish``, a polishing attempt), then (every
``adaptive_rho_interval`` iterations) the rho update and refactorisation. Members that finished
are frozen; the loop stops when every member has a status. rho is shared by the batch and adapted
from the geometric mean of the running members' OSQP estimates (for ``B = 1`` this is OSQP's rule).

Compaction: in a batch of at least ``COMPACT_MIN`` members the slowest member would set the pace
of all. The loop therefore runs in phases of shrinking static sizes ``B, B/4, B/16, ...`` (down to
``COMPACT_MIN / 4``): a phase ends when at most the next size of members still runs, and the next
phase gathers those members (and their data) into the smaller arrays, so that the cost of the
tail is that of the members that are still running.

Precision: with ``settings.float32_iterations``, each phase first runs its blocks with float32
ADMM iterations (and a float32 early-polish factorisation) until that many iterations have run in
all, then in the data's precision. The state between blocks and every test stay float64.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax
from jax.scipy.linalg import cho_solve

from . import _qp_checks as chk
from ._qp_polish import polish_batch, polish_shared, shared_polish_setup
from ._qp_scaling import Scaling, ruiz_scale, scale_bounds, scale_iterates, unscale_iterates
from ._qp_types import RUNNING, QPSettings, QPStatus

#: Bounds with ``|v| >= INF_BOUND`` are treated as infinite.
INF_BOUND = 1e20
RHO_EQ_OVER_RHO_INEQ = 1e3
RHO_TOL = 1e-4
#: Batches of at least this size shrink to their running members (see module docstring).
COMPACT_MIN = 64
COMPACT_FACTOR = 4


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


class _Data(NamedTuple):
    """Per-member data of a (sub-)batch: scaled ``q`` (B, n), ``l``, ``u`` and infinite masks."""

    q: jax.Array
    l: jax.Array
    u: jax.Array
    inf_l: jax.Array
    inf_u: jax.Array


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
    rho: jax.Array  # shared by the (sub-)batch from here on
    factor: jax.Array
    k: jax.Array


_BATCHED = _State._fields[:10]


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
        return rhs @ factor  # the inverse is symmetric
    return cho_solve((factor, True), rhs.T).T


def rho_estimate(P, fallback):
    """Initial rho ``sqrt(lambda_min * lambda_max)`` of the scaled cost matrix ``P`` (n, n).

    The optimal ADMM step of a QP with ``A = I`` (Ghadimi et al., "Optimal parameter selection for
    the alternating direction method of multipliers (ADMM): quadratic problems", IEEE TAC 2015,
    Theorem 4). ``fallback`` (``()``) is returned when ``P`` is zero or (numerically) singular,
    with a condition number above ``1e6``, where the formula says nothing useful (LPs,
    rank-deficient costs). One ``n x n`` eigenvalue computation per solve (per batch on the shared
    path).
    """
    ev = jnp.linalg.eigvalsh(P)
    lo, hi = ev[0], ev[-1]
    ok = jnp.isfinite(lo) & jnp.isfinite(hi) & (hi > 0) & (lo > 1e-6 * hi)
    return jnp.where(ok, jnp.sqrt(jnp.maximum(lo, 0.0) * hi), fallback).astype(P.dtype)


def phase_sizes(n_b: int) -> tuple[int, ...]:
    """Static batch sizes of the compaction phases of a batch of ``n_b`` members."""
    sizes = [n_b]
    if n_b >= COMPACT_MIN:
        while sizes[-1] // COMPACT_FACTOR >= COMPACT_MIN // COMPACT_FACTOR:
            sizes.append(sizes[-1] // COMPACT_FACTOR)
    return tuple(sizes)


def admm_solve(P, q, A, l, u, x0, z0, y0, rho0, settings: QPSettings) -> RawSolution:
    """Solve ``B`` QPs with shared ``P`` (n, n), ``A`` (m, n).

    Args:
        P, A: shared matrices.
        q: ``(B, n)``; l, u: ``(B, m)`` (``+-inf`` allowed).
        x0, z0, y0: ``(B, n)``, ``(B, m)``, ``(B, m)`` unscaled warm starts (zeros: cold start).
        rho0: ``()`` initial rho of inequality rows; NaN: :func:`rho_estimate` of the scaled data
            (``settings.rho_estimate`` without a warm start).
        settings: static :class:`QPSettings`.

    Returns:
        A :class:`RawSolution` with unscaled ``x``, ``y``, ``z``.
    """
    s = settings
    dtype = P.dtype
    n_b, m = l.shape
    n = P.shape[0]
    kind = s.kkt_solver
    if kind == "auto":
        kind = "inverse" if n_b > 1 else "cholesky"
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
    rho0 = jnp.asarray(rho0, dtype)
    if s.rho_estimate:
        rho0 = jnp.where(jnp.isnan(rho0), rho_estimate(Ps, s.rho), rho0)
    rho = jnp.clip(rho0, chk.RHO_MIN, chk.RHO_MAX)
    factor = _factor(Ps, As, _rho_vector(rho, free, eq), s.sigma, kind)
    setup_ok = jnp.all(jnp.isfinite(factor))
    early = s.early_polish and m > 0
    if early:
        spol = shared_polish_setup(Ps, As, s.polish_delta)
        kmax = min(m, n)

    first = s.first_check or s.check_interval  # iterations of the first block
    n_blocks = -(-s.max_iter // s.check_interval)
    max_iter = n_blocks * s.check_interval
    alpha = s.alpha
    zero_b = jnp.zeros((n_b,), dtype)
    status0 = jnp.where(setup_ok, RUNNING, int(QPStatus.NUMERICAL_ERROR)).astype(jnp.int32)
    status0 = jnp.broadcast_to(status0, (n_b,))
    state = _State(
        xs, zs, ys, jnp.zeros_like(xs), jnp.zeros_like(ys), status0,
        jnp.zeros((n_b,), jnp.int32), zero_b + jnp.inf, zero_b + jnp.inf, zero_b + jnp.inf,
        rho, factor, jnp.zeros((), jnp.int32),
    )  # fmt: skip
    data = _Data(qs, ls, us, inf_l, inf_u)

    low_iters = s.float32_iterations if dtype == jnp.float64 else 0

    def body(d: _Data, st: _State, low: bool) -> _State:
        running = st.status == RUNNING
        rho_vec = _rho_vector(st.rho, free, eq)
        # the iterations run in float32 (`low`) or the data's precision; checks in the latter
        it_dtype = jnp.float32 if low else dtype
        rv, irv = rho_vec.astype(it_dtype), (1.0 / rho_vec).astype(it_dtype)
        factor, As_i = st.factor.astype(it_dtype), As.astype(it_dtype)
        q_i, l_i, u_i = d.q.astype(it_dtype), d.l.astype(it_dtype), d.u.astype(it_dtype)

        def admm_iter(x, z, y):
            rhs = s.sigma * x - q_i + (rv * z - y) @ As_i
            xt = _solve(factor, rhs, kind)
            zt = xt @ As_i.T
            xn = alpha * xt + (1.0 - alpha) * x
            zr = alpha * zt + (1.0 - alpha) * z
            zn = jnp.clip(zr + y * irv, l_i, u_i)
            return xn, zn, y + rv * (zr - zn)

        start = tuple(v.astype(it_dtype) for v in (st.x, st.z, st.y))
        ci = s.check_interval
        n_it = ci if first == ci else jnp.where(st.k == 0, first, ci)
        x, z, y = lax.fori_loop(0, n_it - 1, lambda _, c: admm_iter(*c), start)
        xp_, yp_ = x, y
        x, z, y = admm_iter(x, z, y)  # the last step of the block also gives the deltas
        dx, dy = (x - xp_).astype(dtype), (y - yp_).astype(dtype)
        x, z, y = x.astype(dtype), z.astype(dtype), y.astype(dtype)
        k = st.k + n_it
        res = chk.residuals(Ps, d.q, As, d.l, d.u, x, z, y, sc)
        finite = (
            jnp.all(jnp.isfinite(x), axis=-1)
            & jnp.all(jnp.isfinite(y), axis=-1)
            & jnp.all(jnp.isfinite(z), axis=-1)
            & jnp.isfinite(res.prim) & jnp.isfinite(res.dual)
        )  # fmt: skip
        solved = chk.converged(res, s.eps_abs, s.eps_rel, s.check_dualgap)
        solved10 = chk.converged(res, 10.0 * s.eps_abs, 10.0 * s.eps_rel, s.check_dualgap)
        # rounding level of the iterates: float32's once they have been float32 (it persists in
        # the float64 continuation until convergence; a transient step must not certify)
        eps_it = float(jnp.finfo(jnp.float32 if low_iters else dtype).eps)
        pinf, pinf10 = chk.primal_infeasible(
            As, d.l, d.u, y, dy, sc, (s.eps_prim_inf, 10.0 * s.eps_prim_inf), d.inf_l, d.inf_u, eps_it
        )
        dinf, dinf10 = chk.dual_infeasible(
            Ps, d.q, As, x, dx, sc, (s.eps_dual_inf, 10.0 * s.eps_dual_inf), d.inf_l, d.inf_u, eps_it
        )
        prim, dual, gap = res.prim, res.dual, res.gap
        if early:
            pol = (s.polish_delta, s.polish_refine_iter, kmax, it_dtype)
            xq, zq, yq, ok = polish_shared(Ps, d.q, As, d.l, d.u, z, y, spol, *pol)
            rq = chk.residuals(Ps, d.q, As, d.l, d.u, xq, zq, yq, sc)
            take = ok & ~solved & chk.converged(rq, s.eps_abs, s.eps_rel, s.check_dualgap)
            t2 = take[:, None]
            x, z, y = jnp.where(t2, xq, x), jnp.where(t2, zq, z), jnp.where(t2, yq, y)
            prim = jnp.where(take, rq.prim, prim)
            dual = jnp.where(take, rq.dual, dual)
            gap = jnp.where(take, rq.gap, gap)
            solved = solved | take
        new = jnp.where(
            solved,
            int(QPStatus.SUCCESS),
            jnp.where(pinf, int(QPStatus.PRIMAL_INFEASIBLE),
                      jnp.where(dinf, int(QPStatus.DUAL_INFEASIBLE), RUNNING)),
        )  # fmt: skip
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
            sel(prim, st.prim), sel(dual, st.dual), sel(gap, st.gap),
            st.rho, st.factor, k,
        )  # fmt: skip
        if not s.adaptive_rho:
            return nxt
        voters = (status == RUNNING) & keep
        if low:  # residuals at float32's rounding level carry no rho information
            floor = 100.0 * eps_it
            voters = voters & (res.prim > floor * res.prim_scale) & (res.dual > floor * res.dual_scale)
        rho_new = chk.aggregate_rho(st.rho, res.rho_estimate_ratio, voters)
        change = (rho_new > st.rho * s.adaptive_rho_tolerance) | (rho_new < st.rho / s.adaptive_rho_tolerance)
        crossed = k // s.adaptive_rho_interval > (k - n_it) // s.adaptive_rho_interval  # an interval ended
        due = crossed & jnp.any(voters) & change

        def refactor(_):
            f = _factor(Ps, As, _rho_vector(rho_new, free, eq), s.sigma, kind)
            ok = jnp.all(jnp.isfinite(f))
            return jnp.where(ok, rho_new, st.rho), jnp.where(ok, f, st.factor)

        rho_k, factor_k = lax.cond(due, refactor, lambda _: (st.rho, st.factor), None)
        return nxt._replace(rho=rho_k, factor=factor_k)

    sizes = phase_sizes(n_b)
    st = state
    for j, size in enumerate(sizes):
        nxt_size = sizes[j + 1] if j + 1 < len(sizes) else 0
        if size == n_b:
            idx, sub, d = None, st, data
        else:  # gather the running members (all fit: at most `size` of them run)
            idx = jnp.argsort(st.status != RUNNING, stable=True)[:size]
            sub = st._replace(**{f: getattr(st, f)[idx] for f in _BATCHED})
            d = _Data(*(v[idx] for v in data))

        def cond(c, nxt_size=nxt_size, cap=None):
            more = jnp.sum(c.status == RUNNING) > nxt_size
            return more if cap is None else more & (c.k < cap)

        if low_iters:  # float32 iterations first, up to `low_iters` iterations in all
            sub = lax.while_loop(partial(cond, cap=low_iters), lambda c, d=d: body(d, c, True), sub)
        sub = lax.while_loop(cond, lambda c, d=d: body(d, c, False), sub)
        if idx is None:
            st = sub
        else:
            st = sub._replace(**{f: getattr(st, f).at[idx].set(getattr(sub, f)) for f in _BATCHED})

    x, z, y = st.x, st.z, st.y
    prim, dual, gap = st.prim, st.dual, st.gap
    if s.polish:
        pol = polish_batch(Ps, qs, As, ls, us, x, z, y, sc, s, st.status == int(QPStatus.SUCCESS))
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
