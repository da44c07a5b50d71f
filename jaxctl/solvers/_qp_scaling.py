"""Ruiz equilibration with cost scaling, as OSQP's ``scale_data`` (Stellato et al. 2020, sec. 5.1).

The scaled problem has ``P_s = c D P D``, ``q_s = c D q``, ``A_s = E A D``, ``l_s = E l``,
``u_s = E u`` with diagonal ``D`` (n,), ``E`` (m,) and scalar cost scale ``c``. Solutions map back as
``x = D x_s``, ``y = E y_s / c``, ``z = z_s / E``.

Matrices are shared by a batch of problems (leading axis ``B`` of ``q``); the cost scale uses the
median of the members' ``||q||_inf`` (OSQP's ``||q||_inf`` for one problem), so that one scaling,
hence one KKT factorisation, serves the whole batch and an outlying member does not set it.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

MIN_SCALING = 1e-4
MAX_SCALING = 1e4


class Scaling(NamedTuple):
    """Diagonal scaling of a QP.

    Attributes:
        D: ``(n,)`` variable scaling.
        E: ``(m,)`` constraint scaling.
        c: ``()`` cost scaling.
    """

    D: jax.Array
    E: jax.Array
    c: jax.Array


def _limit(v: jax.Array) -> jax.Array:
    """OSQP ``limit_scaling``: tiny norms become 1 (ignored), huge ones are clipped."""
    return jnp.where(v < MIN_SCALING, jnp.ones_like(v), jnp.minimum(v, MAX_SCALING))


def _col_inf(M: jax.Array) -> jax.Array:
    """Column-wise infinity norms of ``M`` (m, n) -> (n,), zero for ``m = 0``."""
    return jnp.max(jnp.abs(M), axis=0, initial=0.0)


def _median_norm(q: jax.Array, valid: jax.Array) -> jax.Array:
    """Median over the ``valid`` members (B,) of ``||q_i||_inf`` (q: (B, n)); 0 if none is valid."""
    norms = jnp.sort(jnp.where(valid, jnp.max(jnp.abs(q), axis=-1, initial=0.0), jnp.inf))
    count = jnp.sum(valid)
    mid = norms[jnp.maximum(count - 1, 0) // 2]
    return jnp.where(count > 0, mid, 0.0)


def ruiz_scale(
    P: jax.Array, q: jax.Array, A: jax.Array, passes: int, valid: jax.Array | None = None
) -> tuple[jax.Array, jax.Array, jax.Array, Scaling]:
    """Equilibrate ``P`` (n, n), ``A`` (m, n) and a batch of costs ``q`` (B, n).

    Args:
        P: ``(n, n)`` cost matrix.
        q: ``(B, n)`` linear costs of the batch.
        A: ``(m, n)`` constraint matrix.
        passes: number of Ruiz passes (0: identity scaling).
        valid: ``(B,)`` members whose ``q`` counts for the cost scale (default: all).

    Returns:
        ``(P_s, q_s, A_s, scaling)``.
    """
    n = P.shape[0]
    m = A.shape[0]
    dtype = P.dtype
    D = jnp.ones((n,), dtype)
    E = jnp.ones((m,), dtype)
    c = jnp.ones((), dtype)
    if passes == 0:
        return P, q, A, Scaling(D, E, c)
    valid = jnp.ones(q.shape[:1], bool) if valid is None else valid

    def one_pass(_, carry):
        P, q, A, D, E, c = carry
        d = 1.0 / jnp.sqrt(_limit(jnp.maximum(_col_inf(P), _col_inf(A))))
        e = 1.0 / jnp.sqrt(_limit(jnp.max(jnp.abs(A), axis=1, initial=0.0)))
        P = d[:, None] * P * d[None, :]
        A = e[:, None] * A * d[None, :]
        q = q * d
        D = D * d
        E = E * e
        cost = _limit(jnp.mean(_col_inf(P)))
        qn = _limit(_median_norm(q, valid))
        ct = 1.0 / _limit(jnp.maximum(cost, qn))
        return P * ct, q * ct, A, D, E, c * ct

    P, q, A, D, E, c = lax.fori_loop(0, passes, one_pass, (P, q, A, D, E, c))
    return P, q, A, Scaling(D, E, c)


def scale_bounds(l: jax.Array, u: jax.Array, scaling: Scaling) -> tuple[jax.Array, jax.Array]:
    """Scale bounds ``(B, m)``: ``E l``, ``E u`` (infinite entries stay infinite)."""
    return l * scaling.E, u * scaling.E


def scale_iterates(
    x: jax.Array, z: jax.Array, y: jax.Array, scaling: Scaling
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Map unscaled ``x`` (B, n), ``z``, ``y`` (B, m) to the scaled space (warm start)."""
    return x / scaling.D, z * scaling.E, y * (scaling.c / scaling.E)


def unscale_iterates(
    x: jax.Array, z: jax.Array, y: jax.Array, scaling: Scaling
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Map scaled ``x`` (B, n), ``z``, ``y`` (B, m) back to the original problem."""
    return x * scaling.D, z / scaling.E, y * (scaling.E / scaling.c)
