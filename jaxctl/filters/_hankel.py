"""Hankel embedding and the low-rank filter (LRF) of chapter 3 of seed 000, eqs 14-19.

A series ``u = (u^0, ..., u^{L-1})`` (eq. 14) with AR length (window) ``m`` is embedded in the
``(L - m + 1) x m`` Hankel matrix ``X[k, j] = u^{k+j}`` (eqs 15-17: its rows are the regressors of the AR
model ``X A = Y``). A signal that is a sum of ``r`` complex exponentials (a damped sinusoid counts twice,
a real exponential once) gives ``rank X = r``; noise fills the other directions (eq. 18). The filter
finds a Hankel ``X_s`` of rank ``r_f`` near ``X`` (eq. 19) by Cadzow's alternating projections
(Cadzow, IEEE TASSP 36(1), 1988): truncate ``X`` to rank ``r`` (Eckart-Young, via the ``m x m`` Gram
matrix ``X^T X``), average its anti-diagonals back into a series, repeat.

No ``(L - m + 1) x m`` matrix is formed: the iteration runs batch-last on ``(L, B)`` series with the
fused kernels of ``_kernels`` (Gram matrix from sliding sums, truncation + averaging as one
``2 m - 1``-tap filter plus edge terms) and the dominant subspace from ``_projector`` (warm-started
orthogonal iteration, or LAPACK ``eigh``). ``benchmarks/lowrank.py`` times it against a NumPy SVD loop.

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

from .._internal.checks import as_float_array, check_int
from .._internal.checks import concrete_array as concrete
from ._kernels import hankel_gram, hankel_project
from ._missing import fill_missing, mask_and_weights
from ._projector import eigh_subspace_last, top_subspace_last
from ._slra import LowRankResult, iterate

__all__ = ["hankel", "hankel_average", "hankel_lowrank"]

SUBSPACE_MAX_RANK = 2
"""Largest rank for which ``method="auto"`` uses the subspace iteration (see :func:`hankel_lowrank`)."""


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


def _init(z: jax.Array, window: int, rank: int) -> jax.Array:
    """Top-``rank`` basis ``(m, r, B)`` of the Gram matrices of ``z (L, B)``, by LAPACK ``eigh``.

    (A cold-started orthogonal iteration is cheaper, but on raw noisy data the rank-``r`` gap can be
    tiny, ``lambda_{r+1} / lambda_r = 0.97`` in the Cauchy-noise test, and 500 steps then leave the
    subspace 1e-6 off; later iterations are warm-started from this exact basis.)
    """
    return eigh_subspace_last(hankel_gram(z, window), rank)


def _step(z: jax.Array, Q: jax.Array, window: int, method: str):
    """Rank-truncate ``hankel(z)`` to the top subspace and average back: ``(L, B), (m, r, B)``.

    ``Q`` is the previous iteration's basis (the warm start of ``method="subspace"``).
    """
    Q = top_subspace_last(hankel_gram(z, window), Q, method)
    return hankel_project(z, Q), Q


@functools.partial(jax.jit, static_argnums=(3, 4, 5, 7))
def _filter(y, mask, w, window, rank, max_iter, tol, method):
    shape = y.shape
    y = y.reshape(-1, shape[-1])
    if mask is not None:
        y = fill_missing(y, mask.reshape(y.shape))
    y = y.T  # batch-last: (L, B)
    if w is not None:
        w = w.reshape(-1, shape[-1]).T
    init = functools.partial(_init, window=window, rank=rank)
    step = functools.partial(_step, window=window, method=method)
    tol = jnp.asarray(tol, y.dtype)
    x, iters, rel, status = iterate(init, step, y, w, max_iter, tol, batch_last=True)
    lead = shape[:-1]
    return LowRankResult(x.T.reshape(shape), iters.reshape(lead), rel.reshape(lead), status.reshape(lead))


def hankel_lowrank(
    x,
    window: int,
    rank: int,
    *,
    max_iter: int = 100,
    tol: float = 1e-6,
    weights=None,
    mask=None,
    method: str = "auto",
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
        method: how the top-``r`` subspace of the ``m x m`` Gram matrix is found each iteration.
            ``"subspace"``: orthogonal iteration warm-started from the previous iteration's subspace
            (the first from LAPACK ``eigh``), run per series until its predicted error is ``100 eps``
            (at most 100 products); elementwise, so it fuses on CPU. The loop stops once only
            ``ceil(B r / 64)`` of the ``B`` series are left, and hands those to LAPACK, so that a few
            series with ``lambda_{r+1} / lambda_r ~ 1`` (slow to converge) do not hold up the batch;
            when many series are like that, ``"eigh"`` is cheaper. ``"eigh"``: a batched LAPACK
            eigendecomposition every iteration. ``"auto"`` (default): ``"subspace"`` for
            ``rank <= 2``, ``"eigh"`` above, where a product costs ``O(m r^2)`` and more of them are
            needed (``benchmarks/lowrank.py``, 20 iterations on 1,000 x 300 samples, window 12:
            ``"subspace"`` is 2x faster than ``"eigh"`` at rank 2, 2.3x slower at rank 4 and 2.6x
            slower at rank 6). The default is 17.9x (rank 1), 15.8x (rank 2) and 6.9x (rank 6)
            faster than a NumPy SVD loop with both pinned to one core (``--cores 1``), and 13.7x,
            8.8x and 5.4x with both cores of a quiet 2-core CPU, where both sides run slower
            (timed in turn, same run). Rank 6 is bound by LAPACK ``eigh``, ~10 us per 12 x 12
            matrix. Both methods agree with an SVD reference to ~1e-13 (float64) when
            ``lambda_{r+1} / lambda_r`` is not close to 1.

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
    if method not in ("auto", "eigh", "subspace"):
        raise ValueError(f"method must be 'auto', 'eigh' or 'subspace', got {method!r}")
    if method == "auto":
        method = "subspace" if r <= SUBSPACE_MAX_RANK else "eigh"
    mask, w = mask_and_weights(x, mask, weights)
    if math.prod(x.shape) == 0:
        lead = x.shape[:-1]
        return LowRankResult(
            x, jnp.zeros(lead, jnp.int32), jnp.zeros(lead, x.dtype), jnp.zeros(lead, jnp.int32)
        )
    return _filter(x, mask, w, m, r, max_iter, float(tol_c), method)
