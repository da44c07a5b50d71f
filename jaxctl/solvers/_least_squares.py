"""Batched nonlinear least squares: Levenberg-Marquardt on a manifold, with implicit derivatives.

The pose fits (:mod:`jaxctl.pose`, eqs 26 and 31 of seed 000 ch. 3) are its first users.

One problem is ``min_x 1/2 ||res(x)||^2`` with ``x`` a pytree (a rotation matrix and a few numbers)
and a ``retract(x, delta)`` map from an ``n``-vector step to a new point; ``retract(x, 0) = x``. Each
iteration linearises at ``delta = 0`` (``J = d res(retract(x, delta)) / d delta`` by forward mode), so
rotations are updated multiplicatively, ``R <- R(alpha, beta, gamma) R``, and the Euler angles of
eq. 29 stay small: there is no gimbal lock. The damped step solves
``(J^T J + lam diag(J^T J)) delta = -J^T r`` (Marquardt's scaling); ``lam`` follows Nielsen's rule
(shrink by ``max(1/3, 1 - (2 rho - 1)^3)`` with ``rho`` the gain ratio on success, grow by ``nu``,
doubling, on failure), kept at least ``1e-9`` so that a gauge direction of ``J`` stays harmless.
One ``lax.while_loop`` per problem; ``jax.vmap`` it over frames (a batched loop runs until its last
member stops; finished members are left unchanged), or use :func:`levenberg_marquardt_batch`, whose
work follows the number of problems still iterating. Optionally (``hessian_after``) the damped step
uses the exact Hessian of the cost, which converges where Gauss-Newton crawls because the residuals
stay large at the minimum (stereo depth: a weak ``J^T J`` direction next to a strong curvature term).

Differentiation: the data the residuals depend on are passed as ``args`` (a pytree), and the
solution is differentiable with respect to them by the implicit function theorem, not by unrolling
the loop: at a minimum the tangent gradient ``F(args) = d/d delta 1/2 ||res(retract(x*, delta),
args)||^2 |_{delta=0}`` vanishes, so ``d delta* = -H^+ (dF/d args) d args`` with ``H`` the exact
``n x n`` Hessian of the cost in the tangent coordinates (``H^+``: pseudo-inverse, eigenvalues below
``100 n eps max|lambda|`` dropped, so a gauge direction gets no derivative), and ``dx* = d retract(x*,
delta)/d delta . d delta*``. Both ``jax.jvp`` and ``jax.grad`` work; nothing extra runs unless a
derivative is asked for. The derivative is that of the minimum found: exact when the fit converged,
an approximation when it stopped at ``max_iter``. The starting point gets no derivative.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .._status import Status

__all__ = [
    "LeastSquaresStatus",
    "LeastSquaresResult",
    "levenberg_marquardt",
    "levenberg_marquardt_batch",
]


class LeastSquaresStatus(Status):
    """Outcome of a least-squares fit, per problem (``int32``); ``MAX_ITER`` and ``STALLED`` return the
    best point found and are usable (:func:`jaxctl.raise_if_failed` passes them unless ``strict=True``)."""

    SUCCESS = 0
    MAX_ITER = 1
    NONFINITE = 2
    STALLED = 3

    @classmethod
    def _usable(cls) -> frozenset[int]:
        return frozenset({1, 3})

    @classmethod
    def _messages(cls) -> dict[int, str]:
        return {
            0: "converged: gradient or relative cost decrease below tolerance",
            1: "max_iter reached (the result is the best point found)",
            2: "non-finite residuals at the starting point (bad observations or initial pose)",
            3: "no decrease possible at the damping limit (a stationary point to rounding)",
        }


class LeastSquaresResult(NamedTuple):
    """``x`` (the solution pytree), ``cost = 1/2 ||r||^2``, ``iterations`` (int32), ``status``."""

    x: Any
    cost: jax.Array
    iterations: jax.Array
    status: jax.Array

    status_enum = LeastSquaresStatus


def _implicit_solution(residual, retract, n: int, x, args):
    """``x`` (a minimum of ``1/2 ||residual(., args)||^2``) with its implicit derivative in ``args``."""

    @jax.custom_jvp
    def attach(x, args):
        return x

    @attach.defjvp
    def attach_jvp(primals, tangents):
        x, args = primals
        dargs = tangents[1]
        zero = jnp.zeros(n, jax.tree_util.tree_leaves(x)[0].dtype)

        def cost(d, args):
            return 0.5 * jnp.sum(residual(retract(x, d), args) ** 2)

        H = jax.hessian(cost)(zero, args)
        lam, V = jnp.linalg.eigh(0.5 * (H + H.T))
        keep = jnp.abs(lam) > 100 * n * jnp.finfo(zero.dtype).eps * jnp.max(jnp.abs(lam))
        inv = jnp.where(keep, 1 / jnp.where(keep, lam, 1), 0)
        _, dF = jax.jvp(lambda a: jax.grad(cost)(zero, a), (args,), (dargs,))
        ddelta = -(V @ (inv * (V.T @ dF)))
        _, dx = jax.jvp(lambda d: retract(x, d), (zero,), (ddelta,))
        return x, dx

    return attach(jax.lax.stop_gradient(x), args)


class _State(NamedTuple):
    x: Any
    cost: jax.Array
    lam: jax.Array
    iterations: jax.Array
    nu: jax.Array
    status: jax.Array


def _half_sq(r):
    return 0.5 * jnp.sum(r * r)


def _tolerances(dtype, m: int, ftol: float, gtol: float):
    """``(ftol, gtol, ctol)`` for ``m`` residuals of ``dtype`` (float32 floors, zero-residual cost)."""
    eps = float(jnp.finfo(dtype).eps)
    if eps > 1e-10:  # float32 (or less): tolerances its rounding can reach, else fits end STALLED
        ftol, gtol = max(ftol, 100 * eps), max(gtol, 10 * eps**0.5)
    return ftol, gtol, 0.5 * m * (1e4 * eps) ** 2  # residuals ~1e-12 px in float64


def _init(residual, x0, data, lam0) -> _State:
    c0 = _half_sq(residual(x0, data))
    dtype = c0.dtype
    status = jnp.where(jnp.isfinite(c0), LeastSquaresStatus.MAX_ITER, LeastSquaresStatus.NONFINITE).astype(
        jnp.int32
    )
    lam = jnp.asarray(lam0, dtype)
    return _State(x0, c0, lam, jnp.zeros((), jnp.int32), jnp.asarray(2.0, dtype), status)


def _active(s: _State, max_iter: int) -> jax.Array:
    return (s.iterations < max_iter) & (s.status == LeastSquaresStatus.MAX_ITER)


def _cholesky_solve(M, b):
    """``M^{-1} b`` for a small ``(n, n)`` matrix, written out; ``ok`` False unless ``M`` is positive
    definite (then ``x`` is garbage)."""
    n = b.shape[0]
    L = [[None] * n for _ in range(n)]
    ok = jnp.asarray(True)
    for j in range(n):
        d = M[j, j] - sum(L[j][k] ** 2 for k in range(j))
        ok = ok & (d > 0)
        L[j][j] = jnp.sqrt(jnp.where(d > 0, d, 1))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum(L[i][k] * L[j][k] for k in range(j))) / L[j][j]
    y = []
    for i in range(n):
        y.append((b[i] - sum(L[i][k] * y[k] for k in range(i))) / L[i][i])
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))) / L[i][i]
    return jnp.stack(x), ok


def _step(residual, retract, n: int, tol, hessian_after, s: _State, data) -> _State:
    """One damped (Gauss-)Newton trial step of one problem (module docstring); ``hessian_after``:
    ``None`` (Gauss-Newton) or the iteration from which the exact Hessian is tried."""
    ftol, gtol, ctol = tol
    dtype = s.cost.dtype
    zero = jnp.zeros(n, dtype)

    def res(x):
        return residual(x, data)

    def pulled(d):
        return res(retract(s.x, d))

    r, J = res(s.x), jax.jacfwd(pulled)(zero)
    g, A = J.T @ r, J.T @ J
    D = jnp.maximum(jnp.diagonal(A), jnp.asarray(1e-12, dtype) * (1 + jnp.max(jnp.diagonal(A))))
    delta, _ = _cholesky_solve(A + s.lam * jnp.diag(D), -g)
    B = A
    if hessian_after is not None:  # Newton's model where it is positive definite and no bolder
        H = A + jax.hessian(lambda d: jnp.dot(r, pulled(d)))(zero)
        newton, pd = _cholesky_solve(H + s.lam * jnp.diag(D), -g)
        pd = pd & (jnp.sum(D * newton**2) <= jnp.sum(D * delta**2)) & (s.iterations >= hessian_after)
        delta, B = jnp.where(pd, newton, delta), jnp.where(pd, H, A)
    x_new = retract(s.x, delta)
    c, c_new = s.cost, _half_sq(res(x_new))
    predicted = -(g @ delta + 0.5 * delta @ (B @ delta))
    ok = jnp.isfinite(c_new) & (c_new < c)
    gain = (c - c_new) / jnp.maximum(predicted, jnp.finfo(dtype).tiny)
    x = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), x_new, s.x)
    # Nielsen's damping update (Madsen, Nielsen & Tingleff 2004, eq. 2.21)
    shrink = jnp.maximum(1 / 3, 1 - (2 * gain - 1) ** 3)
    lam_new = jnp.where(ok, jnp.maximum(s.lam * shrink, 1e-9), s.lam * s.nu)
    nu_new = jnp.where(ok, 2.0, 2 * s.nu).astype(dtype)
    cosine = jnp.abs(g) / jnp.sqrt(jnp.maximum(jnp.diagonal(A) * 2 * c, jnp.finfo(dtype).tiny))
    small_g = jnp.max(cosine) <= gtol  # MINPACK's scaled gradient (angle between r and J_i)
    small_f = ok & (c - c_new <= ftol * c) & (s.lam <= 1e-2)  # a near (Gauss-)Newton step
    small_g = small_g | (jnp.minimum(c, c_new) <= ctol)  # an exact fit (zero residual)
    stalled = lam_new > 1e12
    status = jnp.where(
        small_g | small_f,
        LeastSquaresStatus.SUCCESS,
        jnp.where(stalled, LeastSquaresStatus.STALLED, LeastSquaresStatus.MAX_ITER),
    ).astype(jnp.int32)
    return _State(x, jnp.where(ok, c_new, c), lam_new, s.iterations + 1, nu_new, status)


def _result(residual, retract, n: int, s: _State, args) -> LeastSquaresResult:
    x = _implicit_solution(residual, retract, n, s.x, args)
    c = jnp.where(
        s.status == LeastSquaresStatus.NONFINITE, s.cost, _half_sq(residual(x, args))
    )  # differentiable
    return LeastSquaresResult(x, c, s.iterations, s.status)


def levenberg_marquardt(
    residual: Callable[[Any, Any], jax.Array],
    retract: Callable[[Any, jax.Array], Any],
    x0: Any,
    n: int,
    args: Any = (),
    max_iter: int = 100,
    ftol: float = 1e-8,
    gtol: float = 1e-7,
    lam0: float = 1e-3,
    hessian_after: int | None = None,
) -> LeastSquaresResult:
    """Minimise ``1/2 ||residual(x, args)||^2`` from ``x0`` (one problem; ``vmap`` for many, or
    :func:`levenberg_marquardt_batch`).

    In float32 ``ftol`` and ``gtol`` are raised to at least ``100 eps`` and ``10 sqrt(eps)`` (1.2e-5,
    3.5e-3): below that, rounding stops the fit first and it would end ``STALLED``.

    Args:
        residual: ``(x, args) -> (m,)`` residuals.
        retract: ``(x, delta (n,)) -> x``, with ``retract(x, 0) == x``.
        x0: starting point (pytree).
        n: tangent dimension.
        args: the data (pytree); the solution is differentiable in them (module docstring).
        max_iter: iteration cap (each iteration is one Jacobian and one trial step).
        ftol: stop when an accepted, nearly undamped (``lam <= 0.01``) step lowers the cost by at
            most ``ftol * cost`` (a heavily damped step may gain little far from the minimum).
        gtol: stop when ``max_i |J_i^T r| / (||J_i|| ||r||) <= gtol`` (MINPACK's scaled gradient).
        lam0: initial damping.
        hessian_after: from this iteration on, damp the exact Hessian of the cost (``J^T J +
            sum_i r_i d^2 r_i``) instead of ``J^T J`` where that is positive definite and its step
            is no longer (in the ``D`` norm) than Gauss-Newton's: quadratic convergence on problems
            whose residuals stay large at the minimum, where Gauss-Newton crawls. ``None``:
            Gauss-Newton throughout.

    Returns:
        :class:`LeastSquaresResult`; a zero-residual fit (rms below ``1e4 eps``) counts as converged.
    """
    data = jax.lax.stop_gradient(args)
    s0 = _init(residual, jax.lax.stop_gradient(x0), data, lam0)
    tol = _tolerances(s0.cost.dtype, residual(s0.x, data).size, ftol, gtol)
    gn = functools.partial(_step, residual, retract, n, tol, None)
    newton = functools.partial(_step, residual, retract, n, tol, hessian_after)

    def body(s):
        if hessian_after is None:
            return gn(s, data)
        return jax.lax.cond(s.iterations >= hessian_after, newton, gn, s, data)

    s = jax.lax.while_loop(lambda s: _active(s, max_iter), body, s0)
    return _result(residual, retract, n, s, args)


def _take(tree, idx):
    return jax.tree_util.tree_map(lambda a: a[idx], tree)


def _sweeps(gn, newton, after, s: _State, data, max_iter: int, chunk: int) -> _State:
    """Iterate a batch (``N``, a multiple of ``chunk``) until no problem is active. Each sweep steps
    every active problem once, ``chunk`` at a time with the active ones gathered first, so that the
    work follows the number of active problems, not the batch size: a few slow problems cost little.
    Each problem's iterates are those of its own loop. The Hessian step (``newton``) is compiled
    once and run only on chunks holding a problem at iteration ``after`` or later."""

    def step(c, carry):
        s, order = carry
        idx = jax.lax.dynamic_slice_in_dim(order, c * chunk, chunk)
        sub, d = _take(s, idx), _take(data, idx)
        act = _active(sub, max_iter)
        if after is None:
            new = jax.vmap(gn)(sub, d)
        else:
            late = jnp.any(act & (sub.iterations >= after))
            new = jax.lax.cond(late, jax.vmap(newton), jax.vmap(gn), sub, d)
        new = jax.tree_util.tree_map(
            lambda a, b: jnp.where(act.reshape(act.shape + (1,) * (a.ndim - 1)), a, b), new, sub
        )
        return jax.tree_util.tree_map(lambda a, b: a.at[idx].set(b), s, new), order

    def sweep(s):
        act = _active(s, max_iter)
        order = jnp.argsort(~act, stable=True)  # the active ones first
        chunks = (jnp.sum(act) + chunk - 1) // chunk
        return jax.lax.fori_loop(0, chunks, step, (s, order))[0]

    return jax.lax.while_loop(lambda s: jnp.any(_active(s, max_iter)), sweep, s)


def _pad(tree, size: int):
    """Pad every leaf's leading axis to ``size`` with copies of its first row."""
    return jax.tree_util.tree_map(
        lambda a: jnp.concatenate([a, jnp.broadcast_to(a[:1], (size - a.shape[0],) + a.shape[1:])]), tree
    )


def levenberg_marquardt_batch(
    residual: Callable[[Any, Any], jax.Array],
    retract: Callable[[Any, jax.Array], Any],
    x0: Any,
    n: int,
    args: Any,
    shared: Any = (),
    max_iter: int = 100,
    ftol: float = 1e-8,
    gtol: float = 1e-7,
    lam0: float = 1e-3,
    hessian_after: int | None = None,
    chunk: int = 256,
) -> LeastSquaresResult:
    """:func:`levenberg_marquardt` over a batch: ``residual(x, (shared, args_i))`` for problem ``i``.

    Equal to ``vmap`` of :func:`levenberg_marquardt` (same iterates per problem), but the work
    follows the number of problems still iterating (``chunk`` at a time), not the batch size, so a
    few stragglers cost little (a vmapped loop runs the whole batch until its last member stops).

    Args:
        residual, retract, n, max_iter, ftol, gtol, lam0, hessian_after: as :func:`levenberg_marquardt`.
        x0: starting points, every leaf ``(N, ...)``.
        args: per-problem data, every leaf ``(N, ...)``.
        shared: data common to all problems (unbatched pytree).
        chunk: problems per vectorised step.

    Returns:
        :class:`LeastSquaresResult` with leading shape ``(N,)``.
    """
    data = jax.lax.stop_gradient((shared, args))
    x0 = jax.lax.stop_gradient(x0)
    s0 = jax.vmap(lambda x, a: _init(residual, x, (data[0], a), lam0))(x0, data[1])
    m = jax.eval_shape(residual, _take(x0, 0), (shared, _take(args, 0))).size
    tol = _tolerances(s0.cost.dtype, m, ftol, gtol)
    gn, newton = (functools.partial(_step, residual, retract, n, tol, h) for h in (None, hessian_after))
    size = s0.cost.shape[0]
    chunk = min(chunk, size)
    padded = -(-size // chunk) * chunk
    s = _pad(s0, padded)
    s = s._replace(iterations=jnp.where(jnp.arange(padded) < size, s.iterations, max_iter))  # idle pads
    s = _sweeps(
        lambda s, a: gn(s, (data[0], a)),
        lambda s, a: newton(s, (data[0], a)),
        hessian_after,
        s,
        _pad(data[1], padded),
        max_iter,
        chunk,
    )
    s = _take(s, slice(0, size))
    return jax.vmap(lambda s, a: _result(residual, retract, n, s, (shared, a)))(s, args)
