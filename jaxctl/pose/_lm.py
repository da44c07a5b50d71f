"""A small Levenberg-Marquardt driver on a manifold, for the puppet fits (eqs 26 and 31).

One problem is ``min_x 1/2 ||res(x)||^2`` with ``x`` a pytree (a rotation matrix and a few numbers)
and a ``retract(x, delta)`` map from an ``n``-vector step to a new point; ``retract(x, 0) = x``. Each
iteration linearises at ``delta = 0`` (``J = d res(retract(x, delta)) / d delta`` by forward mode), so
rotations are updated multiplicatively, ``R <- R(alpha, beta, gamma) R``, and the Euler angles of
eq. 29 stay small: there is no gimbal lock. The damped step solves
``(J^T J + lam diag(J^T J)) delta = -J^T r`` (Marquardt's scaling); ``lam`` follows Nielsen's rule
(shrink by ``max(1/3, 1 - (2 rho - 1)^3)`` with ``rho`` the gain ratio on success, grow by ``nu``,
doubling, on failure), kept at least ``1e-9`` so that a gauge direction of ``J`` stays harmless.
One ``lax.while_loop`` per problem; ``jax.vmap`` it over frames (a batched loop runs until its last
member stops; finished members are left unchanged).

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

import enum
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

__all__ = ["FitStatus", "LMResult", "euler_rotation", "levenberg_marquardt", "rotation_euler"]


class FitStatus(enum.IntEnum):
    """Outcome of a puppet fit, per problem (``int32``)."""

    CONVERGED = 0
    MAX_ITER = 1
    NONFINITE = 2
    STALLED = 3

    @property
    def message(self) -> str:
        """One-line explanation of the status."""
        return {
            0: "converged: gradient or relative cost decrease below tolerance",
            1: "max_iter reached (the result is the best point found)",
            2: "non-finite residuals at the starting point (bad observations or initial pose)",
            3: "no decrease possible at the damping limit (a stationary point to rounding)",
        }[int(self)]


class LMResult(NamedTuple):
    """``x`` (the solution pytree), ``cost = 1/2 ||r||^2``, ``iterations`` (int32), ``status``."""

    x: Any
    cost: jax.Array
    iterations: jax.Array
    status: jax.Array


def euler_rotation(angles) -> jax.Array:
    """Eq. 29: ``R(alpha, beta, gamma) = R_x(alpha) R_y(beta) R_z(gamma)``, ``(..., 3) -> (..., 3, 3)``.

    The printed ``R_y`` has ``-sin(beta)`` in both off-diagonal entries, which is not a rotation
    (its determinant is ``cos 2 beta``); the proper ``R_y = [[c, 0, s], [0, 1, 0], [-s, 0, c]]`` is used.
    """
    angles = jnp.asarray(angles)
    ca, cb, cg = (jnp.cos(angles[..., k]) for k in range(3))
    sa, sb, sg = (jnp.sin(angles[..., k]) for k in range(3))
    one, zero = jnp.ones_like(ca), jnp.zeros_like(ca)

    def mat(rows):
        return jnp.stack([jnp.stack(r, -1) for r in rows], -2)

    Rx = mat([[one, zero, zero], [zero, ca, -sa], [zero, sa, ca]])
    Ry = mat([[cb, zero, sb], [zero, one, zero], [-sb, zero, cb]])
    Rz = mat([[cg, -sg, zero], [sg, cg, zero], [zero, zero, one]])
    return Rx @ Ry @ Rz


def rotation_euler(R) -> jax.Array:
    """Inverse of :func:`euler_rotation` (``beta`` in ``[-pi/2, pi/2]``): ``(..., 3, 3) -> (..., 3)``."""
    R = jnp.asarray(R)
    beta = jnp.arcsin(jnp.clip(R[..., 0, 2], -1, 1))
    alpha = jnp.arctan2(-R[..., 1, 2], R[..., 2, 2])
    gamma = jnp.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return jnp.stack([alpha, beta, gamma], -1)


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
) -> LMResult:
    """Minimise ``1/2 ||residual(x, args)||^2`` from ``x0`` (one problem; ``vmap`` for many).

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

    Returns:
        :class:`LMResult`; a zero-residual fit (rms below ``1e4 eps``) counts as converged.
    """
    data = jax.lax.stop_gradient(args)
    x0 = jax.lax.stop_gradient(x0)

    def res(x):
        return residual(x, data)

    r0 = res(x0)
    dtype = r0.dtype
    eps = float(jnp.finfo(dtype).eps)
    if eps > 1e-10:  # float32 (or less): tolerances its rounding can reach, else fits end STALLED
        ftol, gtol = max(ftol, 100 * eps), max(gtol, 10 * eps**0.5)
    zero = jnp.zeros(n, dtype)
    ctol = 0.5 * r0.size * (1e4 * jnp.finfo(dtype).eps) ** 2  # residuals ~1e-12 px in float64

    def cost(r):
        return 0.5 * jnp.sum(r * r)

    c0 = cost(r0)
    status0 = jnp.where(jnp.isfinite(c0), FitStatus.MAX_ITER, FitStatus.NONFINITE).astype(jnp.int32)

    def cond(s):
        return (s[3] < max_iter) & (s[5] == FitStatus.MAX_ITER)

    def body(s):
        x, c, lam, it, nu, status = s
        r = res(x)
        J = jax.jacfwd(lambda d: res(retract(x, d)))(zero)
        g = J.T @ r
        A = J.T @ J
        D = jnp.maximum(jnp.diagonal(A), jnp.asarray(1e-12, dtype) * (1 + jnp.max(jnp.diagonal(A))))
        delta = jnp.linalg.solve(A + lam * jnp.diag(D), -g)
        x_new = retract(x, delta)
        c_new = cost(res(x_new))
        predicted = -(g @ delta + 0.5 * delta @ (A @ delta))
        ok = jnp.isfinite(c_new) & (c_new < c)
        gain = (c - c_new) / jnp.maximum(predicted, jnp.finfo(dtype).tiny)
        x = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), x_new, x)
        # Nielsen's damping update (Madsen, Nielsen & Tingleff 2004, eq. 2.21)
        shrink = jnp.maximum(1 / 3, 1 - (2 * gain - 1) ** 3)
        lam_new = jnp.where(ok, jnp.maximum(lam * shrink, 1e-9), lam * nu)
        nu_new = jnp.where(ok, 2.0, 2 * nu).astype(dtype)
        cosine = jnp.abs(g) / jnp.sqrt(jnp.maximum(jnp.diagonal(A) * 2 * c, jnp.finfo(dtype).tiny))
        small_g = jnp.max(cosine) <= gtol  # MINPACK's scaled gradient (angle between r and J_i)
        small_f = ok & (c - c_new <= ftol * c) & (lam <= 1e-2)  # a near Gauss-Newton step
        small_g = small_g | (jnp.minimum(c, c_new) <= ctol)  # an exact fit (zero residual)
        stalled = lam_new > 1e12
        status = jnp.where(
            small_g | small_f,
            FitStatus.CONVERGED,
            jnp.where(stalled, FitStatus.STALLED, FitStatus.MAX_ITER),
        ).astype(jnp.int32)
        return x, jnp.where(ok, c_new, c), lam_new, it + 1, nu_new, status

    two = jnp.asarray(2.0, dtype)
    init = (x0, c0, jnp.asarray(lam0, dtype), jnp.zeros((), jnp.int32), two, status0)
    x, c, _, it, _, status = jax.lax.while_loop(cond, body, init)
    x = _implicit_solution(residual, retract, n, x, args)
    c = jnp.where(status == FitStatus.NONFINITE, c, cost(residual(x, args)))  # differentiable in args
    return LMResult(x, c, it, status)
