"""Spatial AR model filter (SARF) of chapter 3 of seed 000, eqs 20-21.

For a window of ``P`` consecutive poses ``x^t`` with ``J`` joints of ``D`` coordinates each
(``x_j^t = (x, y, z)``, eq. 20), eq. 21 stacks, for every pose ``p`` and every joint ``j``, the row
``(x_0^p, ..., x_{j-1}^p, 0, x_{j+1}^p, ..., x_{J-1}^p)`` (the pose with joint ``j`` zeroed) into the
spatial matrix ``S`` of shape ``(P J, J D)``; each joint is regressed on all the others
(``S A = Y``). "The filtering is achieved by decreasing the rank of the left-side matrix": the study
reduces the rank from ``J D = 45`` (15 joints x 3) to 16 over 7 poses.

As for the low-rank filter this is a structured low-rank approximation solved by Cadzow's iteration,
here with one spatial matrix per window of ``P`` consecutive frames (windows slide by one frame):
truncate each window's ``S`` to rank ``r``, read every coordinate back as the mean of its ``J - 1``
copies (the projection onto the structure of eq. 21), average each frame over the windows that contain
it, repeat. ``S`` is never formed: with ``P_r`` the projector onto the top-``r`` right singular subspace,

    S^T S = C * sum_p x_p x_p^T,       C[a, b] = J - 1 if a, b are coordinates of one joint else J - 2,
    xhat_p = ((J - 2) x_p P_r + x_p blockdiag_D(P_r)) / (J - 1).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._internal.checks import as_float_array, check_int
from .._internal.checks import concrete_array as concrete
from ._missing import fill_missing, mask_and_weights
from ._projector import eigh_subspace, top_subspace
from ._slra import LowRankResult, iterate

__all__ = ["sarf", "spatial_matrix"]


def spatial_matrix(poses) -> jax.Array:
    """The left-side matrix of eq. 21 for a window of poses (dense; for checks and small examples).

    Args:
        poses: ``(..., P, J, D)`` consecutive poses.

    Returns:
        ``(..., P * J, J * D)``: row ``p * J + j`` is pose ``p`` flattened with joint ``j`` zeroed.
    """
    poses = as_float_array(poses, "poses", 3)
    *lead, P, J, D = poses.shape
    keep = 1 - jnp.eye(J, dtype=poses.dtype)  # (j, k): 0 where k == j
    S = poses[..., :, None, :, :] * keep[:, :, None]  # (..., P, j, k, D)
    return S.reshape(*lead, P * J, J * D)


def _windows(X: jax.Array, P: int) -> jax.Array:
    """``X (B, T, n) -> (B, W, P, n)`` with ``W = T - P + 1`` sliding windows."""
    W = X.shape[1] - P + 1
    return jnp.stack([X[:, p : p + W] for p in range(P)], 2)


def _gram(Xw: jax.Array, J: int, D: int) -> jax.Array:
    same = np.kron(np.eye(J), np.ones((D, D)))
    C = (J - 2 + same).astype(Xw.dtype)
    return jnp.einsum("bwpa,bwpc->bwac", Xw, Xw) * C


def _init(z, shape, window, rank):
    T, J, D = shape
    Xw = _windows(z.reshape(-1, T, J * D), window)
    return eigh_subspace(_gram(Xw, J, D), rank)


def _step(z, Q, shape, window, method):
    T, J, D = shape
    P = window
    B, W = z.shape[0], T - P + 1
    Xw = _windows(z.reshape(B, T, J * D), P)  # (B, W, P, JD)
    Q = top_subspace(_gram(Xw, J, D), Q, method)
    Pr = Q @ jnp.swapaxes(Q, -1, -2)  # (B, W, JD, JD)
    full = jnp.einsum("bwpa,bwac->bwpc", Xw, Pr)
    blocks = jnp.diagonal(Pr.reshape(B, W, J, D, J, D), axis1=2, axis2=4)  # (B, W, D, D, J)
    diag = jnp.einsum("bwpjd,bwdej->bwpje", Xw.reshape(B, W, P, J, D), blocks)
    xhat = ((J - 2) * full + diag.reshape(full.shape)) / (J - 1)  # (B, W, P, JD)
    # each frame t = w + p: mean over the windows that contain it
    out = sum(jnp.pad(xhat[:, :, p], ((0, 0), (p, P - 1 - p), (0, 0))) for p in range(P))
    counts = np.convolve(np.ones(W), np.ones(P)).astype(z.dtype)
    return (out / counts[:, None]).reshape(B, -1), Q


@functools.partial(jax.jit, static_argnums=(3, 4, 5, 7))
def _filter(poses, mask, w, window, rank, max_iter, tol, method):
    shape = poses.shape
    T, J, D = shape[-3:]
    y = poses.reshape(-1, T, J * D)
    if mask is not None:  # interpolate along time: time must be the last axis for fill_missing
        m = mask.reshape(y.shape)
        y = jnp.swapaxes(fill_missing(jnp.swapaxes(y, 1, 2), jnp.swapaxes(m, 1, 2)), 1, 2)
    y = y.reshape(y.shape[0], -1)
    if w is not None:
        w = w.reshape(y.shape)
    init = functools.partial(_init, shape=(T, J, D), window=window, rank=rank)
    step = functools.partial(_step, shape=(T, J, D), window=window, method=method)
    x, iters, rel, status = iterate(init, step, y, w, max_iter, jnp.asarray(tol, y.dtype))
    lead = shape[:-3]
    return LowRankResult(x.reshape(shape), iters.reshape(lead), rel.reshape(lead), status.reshape(lead))


def sarf(
    poses,
    window: int = 7,
    rank: int = 16,
    *,
    max_iter: int = 100,
    tol: float = 1e-6,
    weights=None,
    mask=None,
    method: str = "eigh",
) -> LowRankResult:
    """Spatial AR model filter (SARF, eqs 20-21) over sliding windows of consecutive poses.

    Args:
        poses: ``(..., T, J, D)``: time-major poses of ``J >= 2`` joints with ``D`` coordinates
            (``D = 3`` for world coordinates; the study uses ``J = 15``), batched over leading axes.
        window: poses per spatial matrix ``P``, ``1 <= P <= T`` (the study uses 7; eq. 21 shows 3).
        rank: rank ``r`` of each ``(P J) x (J D)`` spatial matrix, ``1 <= r <= min(J D, P J)``
            (the study: 45 -> 16).
        max_iter, tol: as :func:`hankel_lowrank` (relative change of all poses of one sequence).
        weights, mask: as :func:`hankel_lowrank`, broadcastable to ``poses.shape``; ``mask`` is True
            where a coordinate is observed, missing ones start from linear interpolation in time.
        method: ``"eigh"`` or ``"subspace"`` (see :func:`hankel_lowrank`).

    Returns:
        :class:`LowRankResult` with ``x`` of the shape of ``poses`` and per-sequence
        ``iterations``, ``rel_change``, ``status`` of shape ``poses.shape[:-3]``.

    Raises:
        ValueError: fewer than 3 dimensions, ``J < 2``, bad window/rank/max_iter/tol, bad
            mask/weights, non-finite poses not covered by ``mask``.

    Example:
        >>> import jax.numpy as jnp
        >>> poses = jnp.ones((20, 15, 3)) * jnp.arange(15.0)[:, None]
        >>> out = sarf(poses, window=7, rank=16)
        >>> out.x.shape, bool(jnp.max(jnp.abs(out.x - poses)) < 1e-3)  # a still pose is kept
        ((20, 15, 3), True)
    """
    poses = as_float_array(poses, "poses", 3)
    T, J, D = poses.shape[-3:]
    if J < 2:
        raise ValueError(f"sarf needs at least 2 joints (axis -2), got shape {poses.shape}")
    P = check_int(window, "window", 1, T)
    r = check_int(rank, "rank", 1, min(J * D, P * J))
    max_iter = check_int(max_iter, "max_iter", 1)
    tol_c = concrete(tol)
    if tol_c is None or tol_c.ndim or not np.isfinite(tol_c) or tol_c < 0:
        raise ValueError(f"tol must be a finite Python number >= 0, got {tol!r}")
    if method not in ("eigh", "subspace"):
        raise ValueError(f"method must be 'eigh' or 'subspace', got {method!r}")
    mask, w = mask_and_weights(poses, mask, weights, series_axes=3)
    if math.prod(poses.shape) == 0:
        lead = poses.shape[:-3]
        zeros = jnp.zeros(lead, jnp.int32)
        return LowRankResult(poses, zeros, jnp.zeros(lead, poses.dtype), zeros)
    return _filter(poses, mask, w, P, r, max_iter, float(tol_c), method)
