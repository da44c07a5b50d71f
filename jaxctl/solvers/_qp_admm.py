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

Validity: :func:`_setup` checks the data once before the iterations (finite, symmetric matrices, a
positive semidefinite ``P`` from the eigenvalues that also give the rho estimate; per member finite
``q`` and consistent bounds). Invalid members start with the status ``INVALID_INPUT`` and neutral
data, so that they take no part in the batch's shared row classes, cost scale and rho; diverging
members leave the shared rho once their iterate is no longer finite (``NUMERICAL_ERROR``).

Phases: :func:`_setup` (validity, scaling, rho, factorisation), :func:`_iterate` (the ADMM steps of a
block), :func:`_check` and :func:`_adapt_rho` (tests, freezing, rho update), :func:`_polish`,
:func:`_finish` (unscaling, certificates, result). :func:`_drive` owns the ``while_loop``s; the
static :class:`_Config` is built once from the settings.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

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
#: With early polish, a member stops on its ADMM iterate alone only once that meets tolerances this
#: many times tighter: an iterate is only as accurate as its residuals over the curvature of ``P``
#: (2e-4 from the solution at eps 1e-6 on MPC families), a polished point is exact. At ``max_iter``
#: an iterate that meets the tolerances themselves is still a SUCCESS.
ADMM_ALONE_TOL = 1e-2
#: Float32 iterations a shared batch runs when ``float32_iterations`` is left to the solver, and
#: the largest condition number of the scaled KKT matrix for which it runs them.
AUTO_FLOAT32_ITERATIONS = 200
AUTO_FLOAT32_MAX_COND = 1e4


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


def rho_estimate(eigenvalues, fallback):
    """Initial rho ``sqrt(lambda_min * lambda_max)`` from the ascending eigenvalues (n,) of the scaled ``P``.

    The optimal ADMM step of a QP with ``A = I`` (Ghadimi et al., "Optimal parameter selection for
    the alternating direction method of multipliers (ADMM): quadratic problems", IEEE TAC 2015,
    Theorem 4). ``fallback`` (``()``) is returned when ``P`` is zero or (numerically) singular,
    with a condition number above ``1e6``, where the formula says nothing useful (LPs,
    rank-deficient costs).
    """
    lo, hi = eigenvalues[0], eigenvalues[-1]
    ok = jnp.isfinite(lo) & jnp.isfinite(hi) & (hi > 0) & (lo > 1e-6 * hi)
    return jnp.where(ok, jnp.sqrt(jnp.maximum(lo, 0.0) * hi), fallback).astype(eigenvalues.dtype)


def phase_sizes(n_b: int) -> tuple[int, ...]:
    """Static batch sizes of the compaction phases of a batch of ``n_b`` members."""
    sizes = [n_b]
    if n_b >= COMPACT_MIN:
        while sizes[-1] // COMPACT_FACTOR >= COMPACT_MIN // COMPACT_FACTOR:
            sizes.append(sizes[-1] // COMPACT_FACTOR)
    return tuple(sizes)


class _Config(NamedTuple):
    """Static configuration of one driver call: the settings and what follows from them."""

    s: QPSettings
    dtype: Any  # of the data; the checks and the state between blocks use it
    rho: float  # rho when neither a warm start nor the estimate gives one
    estimate: bool  # estimate rho from the scaled P (settings.rho is None)
    kind: str  # KKT solver: "cholesky" or "inverse"
    early: bool  # early polish (and m > 0)
    kmax: int  # most active rows an early polish handles
    first: int  # iterations of the first block (of a cold start, where first_auto)
    first_auto: bool  # first chosen by the solver: a warm-started batch checks after check_interval
    max_iter: int  # rounded up to a multiple of check_interval
    low_iters: int  # most float32 iterations before the data's precision takes over
    auto_low: bool  # low_iters chosen by the solver: run them only if the conditioning allows
    eps_it: float  # rounding level of the iterates (float32's once they have been float32)


class _Problem(NamedTuple):
    """Scaled matrices and row classes shared by the batch (one factorisation serves all)."""

    P: jax.Array
    A: jax.Array
    sc: Scaling
    free: jax.Array  # (m,) rows free in every member
    eq: jax.Array  # (m,) rows equalities in every member
    spol: Any  # shared early-polish setup, or None
    low_cap: Any  # () iterations that run in float32 (cfg.low_iters, or 0 if ill-conditioned)
    first: Any  # () iterations of the first block


class _Block(NamedTuple):
    """The iterate after a block of ADMM iterations and the deltas of its last step."""

    x: jax.Array
    z: jax.Array
    y: jax.Array
    dx: jax.Array
    dy: jax.Array
    n_it: jax.Array


def _config(s: QPSettings, dtype, n_b: int, m: int, n: int) -> _Config:
    """The static configuration of a batch of ``n_b`` problems of size ``(n, m)``."""
    kind = s.kkt_solver
    if kind == "auto":
        kind = "inverse" if n_b > 1 else "cholesky"
    early = bool((True if s.early_polish is None else s.early_polish) and m > 0)
    auto_low = s.float32_iterations is None
    # float32 iterations pay on a shared batch whose early polish finishes in float64
    f32 = (AUTO_FLOAT32_ITERATIONS if early and n_b > 1 else 0) if auto_low else s.float32_iterations
    low_iters = f32 if dtype == jnp.float64 else 0
    max_iter = -(-s.max_iter // s.check_interval) * s.check_interval
    if s.first_check is None:  # a check of a polished batch costs dozens of iterations: check late
        first = min(2 * s.check_interval if early and n_b > 1 else s.check_interval, max_iter)
    else:
        first = s.first_check or s.check_interval
    return _Config(
        s=s,
        dtype=dtype,
        rho=0.1 if s.rho is None else s.rho,
        estimate=s.rho is None,
        kind=kind,
        early=early,
        kmax=min(m, n),
        first=first,
        first_auto=s.first_check is None and first != s.check_interval,
        max_iter=max_iter,
        low_iters=low_iters,
        auto_low=auto_low and low_iters > 0,
        eps_it=float(jnp.finfo(jnp.float32 if low_iters else dtype).eps),
    )


def _setup(cfg: _Config, P, q, A, l, u, x0, z0, y0, rho0) -> tuple[_Problem, _Data, _State]:
    """Setup phase: validity, row classes, scaling, initial rho and factorisation, initial state.

    Invalid members (:func:`_qp_checks.members_valid`) get neutral data (``q = 0``, free rows) so
    that they take no part in the shared row classes, cost scale and rho, and start with the status
    ``INVALID_INPUT``; invalid shared matrices (non-finite, non-symmetric, not PSD) invalidate all.
    """
    s, dtype = cfg.s, cfg.dtype
    n_b = l.shape[0]
    mats_ok = chk.matrices_valid(P, A)
    P, A = jnp.where(mats_ok, P, 0.0), jnp.where(mats_ok, A, 0.0)
    valid = chk.members_valid(q, l, u) & mats_ok
    v2 = valid[:, None]
    q = jnp.where(v2, q, 0.0)
    l, u = jnp.where(v2, l, -jnp.inf), jnp.where(v2, u, jnp.inf)
    warm_ok = v2 & jnp.all(jnp.isfinite(x0), -1, keepdims=True)
    warm_ok = warm_ok & jnp.all(jnp.isfinite(z0) & jnp.isfinite(y0), -1, keepdims=True)
    x0, z0, y0 = (jnp.where(warm_ok, v, 0.0) for v in (x0, z0, y0))
    inf_l = l <= -INF_BOUND
    inf_u = u >= INF_BOUND
    l = jnp.where(inf_l, -jnp.inf, l)
    u = jnp.where(inf_u, jnp.inf, u)
    # Row classes shared by the batch (one factorisation): a row is free / equality only if it is
    # so in every valid member; otherwise it gets the inequality rho (any positive rho is valid).
    free = jnp.all(inf_l & inf_u, axis=0)
    eq = jnp.all(jnp.where(v2, jnp.where(inf_l | inf_u, False, (u - l) < RHO_TOL), True), axis=0) & ~free

    Ps, qs, As, sc = ruiz_scale(P, q, A, s.scaling, valid)
    ls, us = scale_bounds(l, u, sc)
    xs, zs, ys = scale_iterates(x0, z0, y0, sc)
    zs = jnp.clip(zs, ls, us)
    eigenvalues = jnp.linalg.eigvalsh(Ps)  # scaling is a congruence: same inertia as P
    valid = valid & chk.semidefinite(eigenvalues)
    rho0 = jnp.asarray(rho0, dtype)
    default = rho_estimate(eigenvalues, cfg.rho) if cfg.estimate else jnp.asarray(cfg.rho, dtype)
    rho = jnp.clip(jnp.where(jnp.isfinite(rho0) & (rho0 > 0), rho0, default), chk.RHO_MIN, chk.RHO_MAX)
    rho_vec = _rho_vector(rho, free, eq)
    factor = _factor(Ps, As, rho_vec, s.sigma, cfg.kind)
    setup_ok = jnp.all(jnp.isfinite(factor))
    spol = shared_polish_setup(Ps, As, s.polish_delta) if cfg.early else None
    low_cap = jnp.asarray(cfg.low_iters, jnp.int32)
    if cfg.auto_low:  # float32 solves of the KKT system lose ~cond * 6e-8: only if that is small
        n = Ps.shape[0]
        kkt_ev = jnp.linalg.eigvalsh(Ps + s.sigma * jnp.eye(n, dtype=dtype) + (As.T * rho_vec) @ As)
        cond = kkt_ev[-1] / jnp.maximum(kkt_ev[0], jnp.finfo(dtype).tiny)
        low_cap = jnp.where(cond <= AUTO_FLOAT32_MAX_COND, low_cap, 0)

    zero_b = jnp.zeros((n_b,), dtype)
    status0 = jnp.where(setup_ok, RUNNING, int(QPStatus.NUMERICAL_ERROR))
    status0 = jnp.where(valid, status0, int(QPStatus.INVALID_INPUT)).astype(jnp.int32)
    state = _State(
        xs, zs, ys, jnp.zeros_like(xs), jnp.zeros_like(ys), status0,
        jnp.zeros((n_b,), jnp.int32), zero_b + jnp.inf, zero_b + jnp.inf, zero_b + jnp.inf,
        rho, factor, jnp.zeros((), jnp.int32),
    )  # fmt: skip
    first = jnp.asarray(cfg.first, jnp.int32)
    if cfg.first_auto:  # warm starts are often done after a few iterations: check them early
        warm = jnp.any(valid[:, None] & ((x0 != 0).any(-1, keepdims=True) | (y0 != 0).any(-1, keepdims=True)))
        first = jnp.where(warm, s.check_interval, first)
    prob = _Problem(Ps, As, sc, free, eq, spol, low_cap, first)
    return prob, _Data(qs, ls, us, inf_l, inf_u), state


def _iterate(cfg: _Config, prob: _Problem, d: _Data, st: _State, low: bool) -> _Block:
    """Iterate phase: the ADMM steps of one block, in float32 (``low``) or the data's precision."""
    s, dtype, kind = cfg.s, cfg.dtype, cfg.kind
    rho_vec = _rho_vector(st.rho, prob.free, prob.eq)
    it_dtype = jnp.float32 if low else dtype
    rv, irv = rho_vec.astype(it_dtype), (1.0 / rho_vec).astype(it_dtype)
    factor, As_i = st.factor.astype(it_dtype), prob.A.astype(it_dtype)
    q_i, l_i, u_i = d.q.astype(it_dtype), d.l.astype(it_dtype), d.u.astype(it_dtype)
    alpha = s.alpha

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
    n_it = ci if cfg.first == ci else jnp.where(st.k == 0, prob.first, ci)
    x, z, y = lax.fori_loop(0, n_it - 1, lambda _, c: admm_iter(*c), start)
    xp_, yp_ = x, y
    x, z, y = admm_iter(x, z, y)  # the last step of the block also gives the deltas
    dx, dy = (x - xp_).astype(dtype), (y - yp_).astype(dtype)
    return _Block(x.astype(dtype), z.astype(dtype), y.astype(dtype), dx, dy, n_it)


def _early_polish(cfg: _Config, prob: _Problem, d: _Data, b: _Block, res, solved, low: bool):
    """Polish the running members' iterates; adopt those that pass where ADMM's did not."""
    s = cfg.s
    Ps, As, sc = prob.P, prob.A, prob.sc
    it_dtype = jnp.float32 if low else cfg.dtype
    x, z, y = b.x, b.z, b.y
    pol = (s.polish_delta, s.polish_refine_iter, cfg.kmax, it_dtype)
    xq, zq, yq, ok = polish_shared(Ps, d.q, As, d.l, d.u, z, y, prob.spol, *pol)
    rq = chk.residuals(Ps, d.q, As, d.l, d.u, xq, zq, yq, sc)
    # the polished point wins whenever it passes: it is exact where its active set is right
    take = ok & chk.converged(rq, s.eps_abs, s.eps_rel, s.check_dualgap)
    t2 = take[:, None]
    x, z, y = jnp.where(t2, xq, x), jnp.where(t2, zq, z), jnp.where(t2, yq, y)
    prim = jnp.where(take, rq.prim, res.prim)
    dual = jnp.where(take, rq.dual, res.dual)
    gap = jnp.where(take, rq.gap, res.gap)
    return x, z, y, prim, dual, gap, solved | take


def _check(cfg: _Config, prob: _Problem, d: _Data, st: _State, b: _Block, low: bool):
    """Check phase: residuals, termination / infeasibility tests, freezing of finished members.

    Returns the next state (rho unchanged), the residuals and the members whose iterate is adopted.
    """
    s = cfg.s
    Ps, As, sc = prob.P, prob.A, prob.sc
    running = st.status == RUNNING
    x, z, y = b.x, b.z, b.y
    k = st.k + b.n_it
    res = chk.residuals(Ps, d.q, As, d.l, d.u, x, z, y, sc)
    finite = (
        jnp.all(jnp.isfinite(x), axis=-1)
        & jnp.all(jnp.isfinite(y), axis=-1)
        & jnp.all(jnp.isfinite(z), axis=-1)
        & jnp.isfinite(res.prim) & jnp.isfinite(res.dual)
    )  # fmt: skip
    solved_eps = chk.converged(res, s.eps_abs, s.eps_rel, s.check_dualgap)
    solved10 = chk.converged(res, 10.0 * s.eps_abs, 10.0 * s.eps_rel, s.check_dualgap)
    if cfg.early:  # see ADMM_ALONE_TOL
        solved = chk.converged(res, ADMM_ALONE_TOL * s.eps_abs, ADMM_ALONE_TOL * s.eps_rel, s.check_dualgap)
    else:
        solved = solved_eps
    tols, inf = (s.eps_prim_inf, 10.0 * s.eps_prim_inf), (d.inf_l, d.inf_u)
    pinf, pinf10 = chk.primal_infeasible(As, d.l, d.u, y, b.dy, sc, tols, *inf, cfg.eps_it)
    tols = (s.eps_dual_inf, 10.0 * s.eps_dual_inf)
    dinf, dinf10 = chk.dual_infeasible(Ps, d.q, As, x, b.dx, sc, tols, *inf, cfg.eps_it)
    prim, dual, gap = res.prim, res.dual, res.gap
    if cfg.early:
        x, z, y, prim, dual, gap, solved = _early_polish(cfg, prob, d, b, res, solved, low)
    new = jnp.where(
        solved,
        int(QPStatus.SUCCESS),
        jnp.where(pinf, int(QPStatus.PRIMAL_INFEASIBLE),
                  jnp.where(dinf, int(QPStatus.DUAL_INFEASIBLE), RUNNING)),
    )  # fmt: skip
    last = jnp.where(
        solved_eps,
        int(QPStatus.SUCCESS),
        jnp.where(solved10, int(QPStatus.SOLVED_INACCURATE),
                  jnp.where(pinf10, int(QPStatus.PRIMAL_INFEASIBLE_INACCURATE),
                            jnp.where(dinf10, int(QPStatus.DUAL_INFEASIBLE_INACCURATE),
                                      int(QPStatus.MAX_ITER)))),
    )  # fmt: skip
    new = jnp.where((new == RUNNING) & (k >= cfg.max_iter), last, new)
    new = jnp.where(finite, new, int(QPStatus.NUMERICAL_ERROR)).astype(jnp.int32)
    keep = running & finite  # members whose new iterate is adopted

    def sel(a, b):
        return jnp.where(keep.reshape(keep.shape + (1,) * (a.ndim - 1)), a, b)

    nxt = _State(
        sel(x, st.x), sel(z, st.z), sel(y, st.y), sel(b.dx, st.dx), sel(b.dy, st.dy),
        jnp.where(running, new, st.status),
        jnp.where(running, k, st.iters).astype(jnp.int32),
        sel(prim, st.prim), sel(dual, st.dual), sel(gap, st.gap),
        st.rho, st.factor, k,
    )  # fmt: skip
    return nxt, res, keep


def _adapt_rho(cfg: _Config, prob: _Problem, st: _State, res, keep, n_it, low: bool) -> _State:
    """Check phase, rho part: at the end of an adaptation interval, adopt and factor a new rho."""
    s = cfg.s
    voters = (st.status == RUNNING) & keep
    if low:  # residuals at float32's rounding level carry no rho information
        floor = 100.0 * cfg.eps_it
        voters = voters & (res.prim > floor * res.prim_scale) & (res.dual > floor * res.dual_scale)
    rho_new = chk.aggregate_rho(st.rho, res.rho_estimate_ratio, voters)
    tol = s.adaptive_rho_tolerance
    change = (rho_new > st.rho * tol) | (rho_new < st.rho / tol)
    interval = s.adaptive_rho_interval
    crossed = st.k // interval > (st.k - n_it) // interval  # an interval ended
    due = crossed & jnp.any(voters) & change

    def refactor(_):
        f = _factor(prob.P, prob.A, _rho_vector(rho_new, prob.free, prob.eq), s.sigma, cfg.kind)
        ok = jnp.all(jnp.isfinite(f))
        return jnp.where(ok, rho_new, st.rho), jnp.where(ok, f, st.factor)

    rho_k, factor_k = lax.cond(due, refactor, lambda _: (st.rho, st.factor), None)
    return st._replace(rho=rho_k, factor=factor_k)


def _step(cfg: _Config, prob: _Problem, d: _Data, st: _State, low: bool) -> _State:
    """One loop body: a block of iterations, then the check (and the rho adaptation)."""
    b = _iterate(cfg, prob, d, st, low)
    nxt, res, keep = _check(cfg, prob, d, st, b, low)
    if cfg.s.adaptive_rho:
        nxt = _adapt_rho(cfg, prob, nxt, res, keep, b.n_it, low)
    return nxt


def _drive(cfg: _Config, prob: _Problem, data: _Data, state: _State) -> _State:
    """The driver: owns the ``while_loop``s, runs blocks until every member has a status.

    One loop per compaction phase (two with float32 iterations: float32 first, up to
    ``low_iters`` iterations in all); each phase after the first gathers the running members.
    """
    sizes = phase_sizes(state.status.shape[0])
    st = state
    for j, size in enumerate(sizes):
        nxt_size = sizes[j + 1] if j + 1 < len(sizes) else 0
        if j == 0:
            idx, sub, d = None, st, data
        else:  # gather the running members (all fit: at most `size` of them run)
            idx = jnp.argsort(st.status != RUNNING, stable=True)[:size]
            sub = st._replace(**{f: getattr(st, f)[idx] for f in _BATCHED})
            d = _Data(*(v[idx] for v in data))

        def cond(c, nxt_size=nxt_size, cap=None):
            more = jnp.sum(c.status == RUNNING) > nxt_size
            return more if cap is None else more & (c.k < cap)

        if cfg.low_iters:
            sub = lax.while_loop(partial(cond, cap=prob.low_cap), partial(_step, cfg, prob, d, low=True), sub)
        sub = lax.while_loop(cond, partial(_step, cfg, prob, d, low=False), sub)
        if idx is None:
            st = sub
        else:
            st = sub._replace(**{f: getattr(st, f).at[idx].set(getattr(sub, f)) for f in _BATCHED})
    return st


def _polish(cfg: _Config, prob: _Problem, data: _Data, st: _State):
    """Polish phase: the final polish of the solved members (if ``polish``), else the iterates.

    Returns ``(x, z, y, prim, dual, gap)``.
    """
    if not cfg.s.polish:
        return st.x, st.z, st.y, st.prim, st.dual, st.gap
    solved = st.status == int(QPStatus.SUCCESS)
    return polish_batch(prob.P, data.q, prob.A, data.l, data.u, st.x, st.z, st.y, prob.sc, cfg.s, solved)


def _finish(prob: _Problem, st: _State, polished) -> RawSolution:
    """Finish phase: unscaled iterates, certificates of infeasible members, the result."""
    x, z, y, prim, dual, gap = polished
    sc = prob.sc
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
    bad = (st.status == int(QPStatus.INVALID_INPUT))[:, None]
    xu, yu, zu = (jnp.where(bad, jnp.nan, v) for v in (xu, yu, zu))
    return RawSolution(xu, yu, zu, st.status, st.iters, prim, dual, gap, st.rho)


def admm_solve(P, q, A, l, u, x0, z0, y0, rho0, settings: QPSettings) -> RawSolution:
    """Solve ``B`` QPs with shared ``P`` (n, n), ``A`` (m, n).

    Args:
        P, A: shared matrices.
        q: ``(B, n)``; l, u: ``(B, m)`` (``+-inf`` allowed).
        x0, z0, y0: ``(B, n)``, ``(B, m)``, ``(B, m)`` unscaled warm starts (zeros: cold start).
        rho0: ``()`` initial rho of inequality rows (a warm start's); NaN: the settings' rule
            (``settings.rho``, or :func:`rho_estimate` of the scaled data where it is ``None``).
        settings: static :class:`QPSettings`.

    Returns:
        A :class:`RawSolution` with unscaled ``x``, ``y``, ``z``.
    """
    cfg = _config(settings, P.dtype, l.shape[0], l.shape[1], P.shape[0])
    prob, data, state = _setup(cfg, P, q, A, l, u, x0, z0, y0, rho0)
    state = _drive(cfg, prob, data, state)
    return _finish(prob, state, _polish(cfg, prob, data, state))


def scaling_of(P, q, A, passes) -> Scaling:
    """The scaling :func:`admm_solve` uses (for tests and diagnostics)."""
    return ruiz_scale(P, q, A, passes)[3]
