"""Parametrisations that keep tuned weights valid: unconstrained values in, valid weights out.

Each map has its inverse (``*_params``), to start a tuning run from a known design. Tune the
unconstrained values (by gradient or by a box search) and build the weights inside the cost.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from .._internal.checks import as_float_array


def positive_diagonal(theta) -> jax.Array:
    """``diag(exp(theta))``: ``(n,)`` log-weights to an ``(n, n)`` positive definite diagonal matrix."""
    theta = as_float_array(theta, "theta")
    if theta.ndim != 1:
        raise ValueError(f"theta must be (n,), got shape {theta.shape}")
    return jnp.diag(jnp.exp(theta))


def positive_diagonal_params(M) -> jax.Array:
    """Inverse of :func:`positive_diagonal`: ``log(diag(M))`` ``(n,)`` (``M``'s diagonal must be > 0)."""
    return jnp.log(jnp.diagonal(as_float_array(M, "M", min_ndim=2)))


def _triangle_size(k: int) -> int:
    n = (math.isqrt(8 * k + 1) - 1) // 2
    if n * (n + 1) // 2 != k or n == 0:
        raise ValueError(f"theta must hold n (n + 1) / 2 values for some n >= 1, got {k}")
    return n


def positive_definite(theta) -> jax.Array:
    """``L L'`` from the ``n (n + 1) / 2`` entries of a lower-triangular ``L`` with log-diagonal.

    ``theta`` ``(n (n + 1) / 2,)`` fills ``L`` row by row (``L[0, 0], L[1, 0], L[1, 1], ...``), the
    diagonal entries as their logarithms, so every ``theta`` gives an ``(n, n)`` positive definite
    matrix and the map is smooth.
    """
    theta = as_float_array(theta, "theta")
    if theta.ndim != 1:
        raise ValueError(f"theta must be 1-D, got shape {theta.shape}")
    n = _triangle_size(theta.shape[0])
    rows, cols = jnp.tril_indices(n)
    vals = jnp.where(rows == cols, jnp.exp(theta), theta)
    L = jnp.zeros((n, n), theta.dtype).at[rows, cols].set(vals)
    return L @ L.T


def positive_definite_params(M) -> jax.Array:
    """Inverse of :func:`positive_definite` for a symmetric positive definite ``M`` ``(n, n)``."""
    M = as_float_array(M, "M", min_ndim=2)
    L = jnp.linalg.cholesky(M)
    rows, cols = jnp.tril_indices(M.shape[0])
    vals = L[rows, cols]
    return jnp.where(rows == cols, jnp.log(vals), vals)


def bounded(theta, lower, upper) -> jax.Array:
    """``lower + (upper - lower) * sigmoid(theta)``: any real to the open interval ``(lower, upper)``."""
    theta = as_float_array(theta, "theta", min_ndim=0)
    return lower + (upper - lower) * jax.nn.sigmoid(theta)


def bounded_params(x, lower, upper) -> jax.Array:
    """Inverse of :func:`bounded` for ``lower < x < upper``."""
    x = as_float_array(x, "x", min_ndim=0)
    s = (x - lower) / (upper - lower)
    return jnp.log(s) - jnp.log1p(-s)
