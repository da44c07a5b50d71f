"""Hankel embedding and the low-rank filter (LRF) of chapter 3 of seed 000, eqs 14-19.

A series ``u = (u^0, ..., u^{L-1})`` (eq. 14) with AR length (window) ``m`` is embedded in the
``(L - m + 1) x m`` Hankel matrix ``X[k, j] = u^{k+j}`` (eqs 15-17: its rows are the regressors of the AR
model ``X A = Y``). A signal that is a sum of ``r`` complex exponentials (a damped sinusoid counts twice,
a real exponential once) gives ``rank X = r``; noise fills the other directions (eq. 18). The filter
finds a Hankel ``X_s`` of rank ``r_f`` near ``X`` (eq. 19) by Cadzow's alternating projections
(Cadzow, IEEE TASSP 36(1), 1988): truncate ``X`` to rank ``r`` (Eckart-Young, via the ``m x m`` Gram
matrix ``X^T X``), average its anti-diagonals back into a series, repeat.

LRF-2D and LRF-3D of the case study are this filter on image coordinates ``(joints, 2, T)`` per camera
and on world coordinates ``(joints, 3, T)``, with ``window=12, rank=1``; one call filters all of them::

    uv = jnp.moveaxis(image_xy, 0, -1)          # (T, cameras, joints, 2) -> (cameras, joints, 2, T)
    smooth = hankel_lowrank(uv, window=12, rank=1).x
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import as_float_array, check_int, concrete, fill_missing, mask_and_weights
from ._projector import eigh_subspace, top_subspace
from ._slra import LowRankResult, iterate

__all__ = ["hankel", "hankel_average", "hankel_lowrank"]


def hankel(x, window: int) -> jax.Array:
    """Hankel embedding (eq. 16): ``X[..., k, j] = x[..., k + j]``.

    Args:
        x: series ``(..., L)`` (last axis is time).
        window: AR length ``m``, ``1 <= m <= L``.

    Returns:
        ``(..., L - m + 1, m)``. :func:`hankel_average` is its inverse.
    """
    x = as_float_array(x)
    return _hankel_jit(x, check_int(window, "window", 1, x.shape[-1]))


@functools.partial(jax.jit, static_argnums=1)
def _hankel_jit(x, m):
    K = x.shape[-1] - m + 1
    return jnp.stack([x[..., j : j + K] for j in range(m)], -1)


def _counts(K: int, m: int, dtype) -> np.ndarray:
    """Number of entries on each anti-diagonal of a ``K x m`` matrix ``(K + m - 1,)``."""
    return np.convolve(np.ones(K), np.ones(m)).astype(dtype)


def hankel_average(X) -> jax.Array:
    """Anti-diagonal averaging: the orthogonal projection onto Hankel matrices, read back as a series.

    Args:
        X: matrices ``(..., K, m)``.

    Returns:
        ``(..., K + m - 1)`` with entry ``n`` the mean of ``X[..., k, j]`` over ``k + j = n``; for a
        Hankel ``X`` this inverts :func:`hankel` exactly.
    """
    return _average_jit(as_float_array(X, "X", 2))


@jax.jit
def _average_jit(X):
    K, m = X.shape[-2:]
    pad = [(0, 0)] * (X.ndim - 2)
    out = sum(jnp.pad(X[..., :, j], pad + [(j, m - 1 - j)]) for j in range(m))
    return out / _counts(K, m, X.dtype)


def _lags(x: jax.Array, m: int) -> jax.Array:
    """``G[0, j] = sum_{k < K} x[k] x[k + j]`` for ``j < m``: ``(B, m)``.

    Computed as the full autocorrelation by FFT minus the short tail ``k >= K`` (on CPU, XLA's
    reductions over offset slices are an order of magnitude slower than the FFT).
    """
    L = x.shape[-1]
    K = L - m + 1
    n = 1 << (L + m - 1).bit_length()
    f = jnp.fft.rfft(x, n)
    full = jnp.fft.irfft(f * jnp.conj(f), n)[:, :m]
    tail = x[:, K:]
    zero = jnp.zeros(x.shape[:1], x.dtype)
    corr = [jnp.sum(tail[:, : m - 1 - j] * tail[:, j:], -1) if j < m - 1 else zero for j in range(m)]
    return full - jnp.stack(corr, -1)


def _gram(x: jax.Array, m: int) -> jax.Array:
    """``X^T X (B, m, m)`` of the Hankel matrices of ``x (B, L)`` in O(B L log L) without forming ``X``.

    Row 0 holds the lagged products; the rest follows from
    ``G[i+1, j+1] = G[i, j] + x[K+i] x[K+j] - x[i] x[j]``.
    """
    K = x.shape[-1] - m + 1
    r0 = _lags(x, m)
    rows = [r0]
    for i in range(m - 1):
        d = x[:, K + i, None] * x[:, K : K + m - 1] - x[:, i, None] * x[:, : m - 1]
        rows.append(jnp.concatenate([r0[:, i + 1 : i + 2], rows[-1][:, :-1] + d], -1))
    G = jnp.stack(rows, -2)
    return (G + jnp.swapaxes(G, -1, -2)) / 2


def _init(z: jax.Array, window: int, rank: int) -> jax.Array:
    return eigh_subspace(_gram(z, window), rank)


def _step(z: jax.Array, Q: jax.Array, window: int, method: str):
    """Rank-truncate ``hankel(z)`` to ``range(Q)`` and average back: ``(B, L), (B, m, r)``."""
    m, L = window, z.shape[-1]
    K = L - m + 1
    Q = top_subspace(_gram(z, m), Q, method)
    S = sum(z[:, j : j + K, None] * Q[:, None, j, :] for j in range(m))  # X Q, (B, K, r)
    out = sum(jnp.pad(jnp.sum(S * Q[:, None, j, :], -1), ((0, 0), (j, m - 1 - j))) for j in range(m))
    return out / _counts(K, m, z.dtype), Q


@functools.partial(jax.jit, static_argnums=(3, 4, 5, 7))
def _filter(y, mask, w, window, rank, max_iter, tol, method):
    shape = y.shape
    y = y.reshape(-1, shape[-1])
    if mask is not None:
        y = fill_missing(y, mask.reshape(y.shape))
    if w is not None:
        w = w.reshape(y.shape)
    init = functools.partial(_init, window=window, rank=rank)
    step = functools.partial(_step, window=window, method=method)
    x, iters, rel, status = iterate(init, step, y, w, max_iter, jnp.asarray(tol, y.dtype))
    lead = shape[:-1]
    return LowRankResult(x.reshape(shape), iters.reshape(lead), rel.reshape(lead), status.reshape(lead))


def hankel_lowrank(
    x,
    window: int,
    rank: int,
    *,
    max_iter: int = 100,
    tol: float = 1e-6,
    weights=None,
    mask=None,
    method: str = "eigh",
) -> LowRankResult:
    """Low-rank filter (LRF, eqs 14-19): structured (Hankel) rank-``r`` approximation of each series.

    Filters along the **last** axis and batches over all leading axes (joints x coordinates x cameras
    in one call). Without ``weights``/``mask`` this is Cadzow's iteration
    ``x <- hankel_average(truncate_r(hankel(x)))`` from ``x_0 = x``. With them, each iteration first
    pulls the estimate towards the data, ``z = x + w (y - x)`` (data-consistent Cadzow, as in
    Oropeza & Sacchi 2011), with ``w = weights`` (default 1) on observed and ``w = 0`` on missing
    samples; missing samples start from linear interpolation (eq. 4) and are filled by the model.
    Note that ``weights=1`` everywhere is a fixed point after one pass (singular spectrum analysis),
    while ``weights=None`` is plain Cadzow.

    Each series stops when ``||x_k - x_{k-1}|| <= tol ||x_{k-1}||`` or after ``max_iter`` iterations.
    Differentiable (``grad``, ``jvp``) in ``x`` and ``weights`` by replaying the iterations taken (see
    ``_slra``); the eigenvector derivative goes through the projector onto the kept subspace, so it
    stays finite for repeated singular values (e.g. a noiseless rank-``r`` input).

    Args:
        x: series ``(..., L)``, float32 or float64 (integers are cast to the default float).
        window: AR length ``m`` (the case study uses 12): the Hankel matrix is ``(L - m + 1) x m``.
        rank: model rank ``r``, ``1 <= r <= min(m, L - m + 1)``; a real exponential needs 1, a
            damped sinusoid 2.
        max_iter: iteration cap (>= 1).
        tol: relative-change tolerance (>= 0).
        weights: optional reinsertion weights in ``[0, 1]``, broadcastable to ``x.shape``.
        mask: optional boolean, broadcastable to ``x.shape``, **True where the sample is observed**;
            samples where it is false may hold NaN.
        method: ``"eigh"`` (Gram eigendecomposition each iteration) or ``"subspace"`` (orthogonal
            iteration warm-started from the previous subspace; faster for small ``r``, same result
            to ~1e-12 when the rank-``r`` gap is not tiny).

    Returns:
        :class:`LowRankResult` ``(x (..., L), iterations (...), rel_change (...), status (...))``.

    Raises:
        ValueError: bad window/rank/max_iter/tol, mask/weights of the wrong shape or dtype, weights
            outside ``[0, 1]``, or non-finite ``x`` where ``mask`` does not mark it missing.

    Example:
        >>> import jax.numpy as jnp
        >>> t = jnp.arange(60.0)
        >>> clean = jnp.exp(-0.02 * t) * jnp.cos(0.3 * t)
        >>> out = hankel_lowrank(clean, window=12, rank=2)
        >>> bool(jnp.max(jnp.abs(out.x - clean)) < 1e-5), int(out.status)
        (True, 0)
    """
    x = as_float_array(x)
    L = x.shape[-1]
    m = check_int(window, "window", 1, L)
    r = check_int(rank, "rank", 1, min(m, L - m + 1))
    max_iter = check_int(max_iter, "max_iter", 1)
    tol_c = concrete(tol)
    if tol_c is None or tol_c.ndim or not np.isfinite(tol_c) or tol_c < 0:
        raise ValueError(f"tol must be a finite Python number >= 0, got {tol!r}")
    if method not in ("eigh", "subspace"):
        raise ValueError(f"method must be 'eigh' or 'subspace', got {method!r}")
    mask, w = mask_and_weights(x, mask, weights)
    if math.prod(x.shape) == 0:
        lead = x.shape[:-1]
        return LowRankResult(
            x, jnp.zeros(lead, jnp.int32), jnp.zeros(lead, x.dtype), jnp.zeros(lead, jnp.int32)
        )
    return _filter(x, mask, w, m, r, max_iter, float(tol_c), method)
