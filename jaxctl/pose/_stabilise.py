"""Pose stabilisation for puppet-II (Sec. 4.3 of chapter 3 of seed 000) and the moving average.

Multi-frame stabilisation (window ``w = 24``, central window 12): when the shoulders line up with the
optical axis, front and back of the rigid body are hard to tell apart and a per-frame fit depends on
its start. For each block of 12 consecutive frames, the 24 frames around it are translated in both
images by one shift per frame (keeping the parallax, i.e. translating the person in the world) so
that the midpoint of neck and mid-hip coincides with that of the block's central (target) frame; one
rigid body is fitted to all 24 translated frames at once, and its rotation, with the shift moved back
to each frame's own neck/mid-hip midpoint, starts the per-frame fits of the 12 central frames. Blocks
tile the sequence without gaps; at the ends the window is moved inside the sequence.

:func:`moving_average`: the centred moving average of window 21 (1/3 s at 30 fps might not change a
walker's posture much, the study argues), shrinking symmetrically near the ends.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._camera import StereoCamera, triangulate
from ._puppet2 import _check_uv, _fit_body_one, kabsch
from ._skeleton import BODY, Puppet, body_model, puppet

__all__ = ["moving_average", "stabilised_body_init"]


@functools.partial(jax.jit, static_argnames="max_iter")
def _window_fits(cam, model, ol, orr, max_iter):
    """``ol, orr (N, K, 6, 2)`` shifted windows -> rotations ``(N, 3, 3)`` and shifts ``(N, 3)``."""
    tri = triangulate(cam, ol, orr)  # (N, K, 6, 3)
    N, K = ol.shape[:2]
    R0, s0 = kabsch(jnp.tile(model, (K, 1)), tri.reshape(N, K * 6, 3))
    w = jnp.ones(ol.shape[:3], ol.dtype)
    fit = jax.vmap(_fit_body_one, (None, None, 0, 0, 0, 0, 0, None))
    out = fit(cam, model, ol, orr, w, R0, s0, max_iter)
    return out.rotation, out.shift


def stabilised_body_init(
    cam: StereoCamera,
    uv_left,
    uv_right,
    p: Puppet | None = None,
    window: int = 24,
    centre: int = 12,
    max_iter: int = 100,
) -> tuple[jax.Array, jax.Array]:
    """Initial body poses from multi-frame fits (window 24, central 12) for :func:`puppet2`.

    Args:
        cam: the camera.
        uv_left, uv_right: ``(T, 15, 2)`` completed pixels.
        p: puppet lengths.
        window, centre: frames per joint fit and per block of frames it initialises
            (``1 <= centre <= window``); ``window`` is cut to ``T`` for short sequences.
        max_iter: LM iterations of each joint fit.

    Returns:
        ``(R (T, 3, 3), s (T, 3))``, pass as ``puppet2(..., body_init=(R, s))``.
    """
    uv_left, uv_right = _check_uv(uv_left, uv_right)
    if uv_left.ndim != 3:
        raise ValueError(f"need (T, 15, 2) sequences, got {uv_left.shape}")
    T = uv_left.shape[0]
    window = min(window, T)
    if not 1 <= centre <= window:
        raise ValueError(f"need 1 <= centre <= window, got centre={centre}, window={window}")
    dt = uv_left.dtype
    model = body_model(p or puppet(), dt)
    mid_l = (uv_left[:, 1] + uv_left[:, 8]) / 2  # (T, 2) neck / mid-hip midpoint, left image
    starts = np.arange(0, T, centre)
    targets = np.minimum(starts + centre // 2, T - 1)
    first = np.clip(targets - window // 2, 0, T - window)
    frames = first[:, None] + np.arange(window)  # (N, K)
    shift = mid_l[targets][:, None, :] - mid_l[frames]  # (N, K, 2), same in both images
    ol = uv_left[frames][:, :, list(BODY)] + shift[:, :, None, :]
    orr = uv_right[frames][:, :, list(BODY)] + shift[:, :, None, :]
    R_blocks, s_blocks = _window_fits(cam, model, ol, orr, max_iter)
    block = np.arange(T) // centre
    tri_mid = triangulate(cam, uv_left[:, [1, 8]], uv_right[:, [1, 8]]).mean(1)  # (T, 3)
    s = s_blocks[block] + tri_mid - tri_mid[targets[block]]
    return R_blocks[block], s


def moving_average(x, window: int = 21) -> jax.Array:
    """Centred moving average along axis 0 of ``x (T, ...)``; the window shrinks at the ends.

    Args:
        x: time-major array.
        window: odd window length (the study: 21).

    Returns:
        Same shape; sample ``t`` is the mean of ``x[t-h : t+h+1]`` with ``h = min((window-1)/2, t,
        T-1-t)``, so the ends are kept, not padded.

    Example:
        >>> import jax.numpy as jnp
        >>> moving_average(jnp.array([0.0, 1.0, 2.0, 9.0, 4.0]), 3).tolist()
        [0.0, 1.0, 4.0, 5.0, 4.0]
    """
    x = jnp.asarray(x)
    if window < 1 or window % 2 == 0:
        raise ValueError(f"window must be odd and >= 1, got {window}")
    T = x.shape[0]
    t = np.arange(T)
    h = np.minimum((window - 1) // 2, np.minimum(t, T - 1 - t))
    c = jnp.concatenate([jnp.zeros((1,) + x.shape[1:], x.dtype), jnp.cumsum(x, 0)])
    lo, hi = t - h, t + h + 1
    n = (hi - lo).astype(np.float64).reshape((T,) + (1,) * (x.ndim - 1))
    return (c[hi] - c[lo]) / jnp.asarray(n, x.dtype)
