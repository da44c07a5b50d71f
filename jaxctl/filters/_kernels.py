"""Batch-last kernels of the Hankel low-rank filter, written as elementwise sums of slices.

Every array here carries the batch of series on its **last** axis (``z (L, B)``, ``G (m, m, B)``,
``Q (m, r, B)``), so that each operation is a vectorised elementwise loop over the batch. Sums over the
other axes are written as explicit sums of slices rather than ``jnp.sum``: XLA:CPU fuses a sum of
``n`` slices into one vectorised loop, while its reductions over a non-minor axis run several times
slower (measured on 1,000 x 300 float64 series: the 12 Gram lags take 1.2 ms of CPU time as sums of
slices against 7.9 ms as ``jnp.sum`` reductions). The converse trap is that XLA also fuses small
per-series results (``h`` below, norms) into every loop that reads them and recomputes them per
element; such values are computed by a matrix product, which XLA never fuses into its consumers.

With ``K = L - m + 1`` and the Hankel matrix ``X[k, j] = z[k + j]`` (``K x m``):

* :func:`hankel_gram` forms ``G = X^T X`` in ``O(L m)`` per series, without ``X``: the lags
  ``G[0, d] = sum_{k < K} z[k] z[k + d]`` and the recursion
  ``G[i + 1, j + 1] = G[i, j] + z[K + i] z[K + j] - z[i] z[j]``.
* :func:`hankel_project` returns ``hankel_average(X Q Q^T)`` (Cadzow's rank truncation followed by
  anti-diagonal averaging) without forming ``X``. With ``P = Q Q^T``, output sample ``n`` is
  ``(1 / c_n) sum_i sum_j z[n - i + j] P[j, i]`` over the ``c_n`` rows ``0 <= n - i < K`` of
  anti-diagonal ``n``. For the interior ``m - 1 <= n <= K - 1`` every ``i`` takes part, so the output
  is one symmetric filter of ``2 m - 1`` taps, ``x[n] = (1 / m) sum_{|d| < m} h_|d| z[n + d]`` with
  ``h_d = sum_i P[i + d, i]`` (the diagonal sums of ``P``); only the ``m - 1`` samples at each end
  are computed from ``X Q`` directly. This costs ``O(L m)`` per series whatever the rank, against
  ``O(L m r)`` for the direct ``(X Q) Q^T`` (4x fewer operations at rank 2, window 12).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["chain_sum", "dot_rows", "hankel_gram", "hankel_project", "keep", "sum_rows", "sum_rows_of"]


def sum_rows(a: jax.Array) -> jax.Array:
    """``sum(a, axis=0)`` for ``a (n, ...)`` as elementwise adds (blocks of ``~sqrt(n)`` rows)."""
    return dot_rows(a, None)


def dot_rows(a: jax.Array, b: jax.Array | None) -> jax.Array:
    """``sum(a * b, axis=0)`` for ``a, b (n, ...)`` (``b=None``: ``sum(a, 0)``), fused on XLA:CPU."""
    if b is None:
        return sum_rows_of(lambda u: u, a)
    return sum_rows_of(lambda u, v: u * v, a, b)


def sum_rows_of(f, *arrays: jax.Array) -> jax.Array:
    """``sum(f(*arrays), axis=0)`` for an elementwise ``f`` of arrays ``(n, ...)``, fused on XLA:CPU.

    The rows are summed in blocks of ``~sqrt(n)`` and the slices are taken before ``f``, so that XLA
    fuses everything into (at most) two elementwise loops instead of materialising ``f(*arrays)``.
    """
    n = arrays[0].shape[0]
    q = max(1, math.isqrt(n - 1) + 1) if n > 32 else n  # block height ~ sqrt(n)
    acc = None
    for lo in range(0, n, q):
        hi = min(lo + q, n)
        t = f(*(a[lo:hi] for a in arrays))
        if hi - lo < q:
            t = jnp.concatenate([t, jnp.zeros((q - (hi - lo),) + t.shape[1:], t.dtype)], 0)
        acc = t if acc is None else acc + t
    out = acc[0]
    for i in range(1, q):
        out = out + acc[i]
    return out


def chain_sum(terms) -> jax.Array:
    """Sum of a sequence of arrays as one chain of elementwise adds."""
    terms = iter(terms)
    acc = next(terms)
    for t in terms:
        acc = acc + t
    return acc


def keep(x: jax.Array) -> jax.Array:
    """``x (n, ...)``, computed once: an identity matrix product, which XLA never fuses into its consumers.

    Written elementwise, small per-series results (norms, inner products, ``G Q``, filter taps) are
    fused by XLA:CPU into every loop that reads them and recomputed per element; materialising them
    cuts a 9-step warm-started subspace iteration on 1,000 series at rank 2 from 5.5 to 2.2 ms (CPU
    time). :func:`hankel_project` uses it for its taps and edge rows (1.5 to 0.9 ms at rank 2 against
    the former diagonal-selector product and ``Q Q^T`` edges).
    """
    n = x.shape[0]
    eye = jnp.eye(n, dtype=x.dtype)
    return jnp.matmul(eye, x.reshape(n, -1), precision=jax.lax.Precision.HIGHEST).reshape(x.shape)


def _shift(a: jax.Array, before: int, after: int) -> jax.Array:
    """Zero-pad ``a (n, ...)`` along axis 0."""
    return jnp.pad(a, [(before, after)] + [(0, 0)] * (a.ndim - 1))


def hankel_gram(z: jax.Array, m: int) -> jax.Array:
    """``X^T X`` of the Hankel matrices of the columns of ``z (L, B)``: ``(m, m, B)``, exactly symmetric."""
    L = z.shape[0]
    K = L - m + 1
    row = jnp.stack([dot_rows(z[:K], z[d : d + K]) for d in range(m)])  # U[0, d] = G[0, d]
    if m == 1:
        return row[:, None]
    # U[i, d] = G[i, i + d] (d < m - i): U[i] = U[i - 1][: m - i] + z[K+i-1] z[K+i-1+d] - z[i-1] z[i-1+d]
    rows = [row]
    for i in range(1, m):
        n = m - i
        row = row[:n] + z[K + i - 1] * z[K + i - 1 : K + i - 1 + n] - z[i - 1] * z[i - 1 : i - 1 + n]
        rows.append(row)
    U = jnp.stack([_shift(r, m - len(r), 0) for r in rows])  # U[i, j] = G[i, j] for j >= i, else 0
    upper = np.triu(np.ones((m, m), bool))[:, :, None]
    return jnp.where(upper, U, jnp.swapaxes(U, 0, 1))


def _counts(K: int, m: int, dtype) -> np.ndarray:
    """Number of entries on each anti-diagonal of a ``K x m`` matrix ``(K + m - 1,)``."""
    return np.convolve(np.ones(K), np.ones(m)).astype(dtype)


def hankel_project(z: jax.Array, Q: jax.Array) -> jax.Array:
    """``hankel_average(hankel(z) Q Q^T)`` per column: ``z (L, B), Q (m, r, B) -> (L, B)``.

    ``Q`` need not be orthonormal for the identity to hold (it is, in the filter).
    """
    L = z.shape[0]
    m, r = Q.shape[:2]
    K = L - m + 1
    dtype = z.dtype
    inv_c = (1 / _counts(K, m, dtype)).astype(dtype)[:, None]
    if K < m + 1 or m == 1:  # short series (or m = 1): the direct (X Q) Q^T
        S = chain_sum(z[j : j + K, None] * Q[j][None] for j in range(m))  # (K, r, B)
        SQ = [chain_sum(S[:, c] * Q[j, c] for c in range(1, r)) if r > 1 else None for j in range(m)]
        out = chain_sum(_shift(S[:, 0] * Q[j, 0] + (SQ[j] if r > 1 else 0), j, m - 1 - j) for j in range(m))
        return out * inv_c
    # h_d = sum_i P[i, i + d] = sum_c sum_i Q[i, c] Q[i + d, c], materialised by `keep`: written
    # elementwise, XLA fuses it into the filter loop below and recomputes it for every sample (8x slower)
    h = keep(
        jnp.stack(
            [chain_sum(Q[i, c] * Q[i + d, c] for c in range(r) for i in range(m - d)) for d in range(m)]
        )
    )
    N, lo = K - m + 1, m - 1
    inner = h[0] * z[lo : lo + N]
    for d in range(1, m):
        inner = inner + h[d] * (z[lo + d : lo + d + N] + z[lo - d : lo - d + N])
    inner = inner * np.asarray(1 / m, dtype)
    # the m - 1 samples at each end, from the first (head) and last (tail) m - 1 rows of X Q Q^T:
    # out[n] = sum_{k + i = n} (X Q Q^T)[k, i]
    XPh, XPt = _edge_rows(z[: 2 * m - 2], Q), _edge_rows(z[K - m + 1 :], Q)  # (m - 1, m, B)
    head = chain_sum(_shift(XPh[: m - 1 - i, i], i, 0) for i in range(m - 1))  # n = k + i < m - 1
    tail = chain_sum(_shift(XPt[m - 1 - i :, i], 0, m - 1 - i) for i in range(1, m))  # n = k + i >= K
    return jnp.concatenate([head * inv_c[: m - 1], inner, tail * inv_c[K:]], 0)


def _edge_rows(zs: jax.Array, Q: jax.Array) -> jax.Array:
    """Rows of ``X Q Q^T`` for the ``m - 1`` Hankel rows held in ``zs (2 m - 2, B)``: ``(m - 1, m, B)``."""
    m, r = Q.shape[:2]
    S = keep(chain_sum(zs[j : j + m - 1, None] * Q[j][None] for j in range(m)))  # (m - 1, r, B)
    return chain_sum(S[:, None, c] * Q[None, :, c] for c in range(r))
