"""Fixed-step integration of ``dx/dt = f(x, t)`` (classic fourth-order Runge-Kutta)."""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

__all__ = ["rk4_step"]

_UNROLL = 4


def rk4_step(
    f: Callable[[jax.Array, jax.Array], jax.Array],
    x: jax.Array,
    t: jax.Array,
    dt: float,
    substeps: int = 1,
) -> jax.Array:
    """Advance ``x`` from ``t`` to ``t + dt`` with ``substeps`` classic RK4 steps.

    Args:
        f: vector field ``f(x, t) -> dx/dt`` (any pytree ``x``).
        x: state at ``t``.
        t: scalar start time.
        dt: step length (same time unit as ``f``).
        substeps: number of equal RK4 sub-steps (static int >= 1).

    Returns:
        The state at ``t + dt``; the local error is O((dt/substeps)^5).
    """
    if substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    h = dt / substeps

    def axpy(a, dx, y):
        return jax.tree.map(lambda yi, di: yi + a * di, y, dx)

    def one(i, x):
        s = t + jnp.asarray(i, dtype=jnp.result_type(t)) * h
        k1 = f(x, s)
        k2 = f(axpy(h / 2, k1, x), s + h / 2)
        k3 = f(axpy(h / 2, k2, x), s + h / 2)
        k4 = f(axpy(h, k3, x), s + h)
        incr = jax.tree.map(lambda a, b, c, d: (a + 2 * b + 2 * c + d) / 6, k1, k2, k3, k4)
        return axpy(h, incr, x)

    if substeps <= _UNROLL:  # a few sub-steps unrolled: XLA fuses them, no loop overhead per sample
        for i in range(substeps):
            x = one(i, x)
        return x
    return jax.lax.fori_loop(0, substeps, one, x)
