"""Accuracy metrics for reconstructed 3D poses against the synthetic walker's ground truth.

All take time-major poses ``(T, 15, 3)`` in metres (any leading batch axes before ``T`` work for
:func:`mpjpe` and :func:`bone_length_cv`) and are plain ``jax.numpy`` (jit/vmap/grad-able).
"""

from __future__ import annotations

import jax.numpy as jnp

from ._camera import StereoCamera, project
from ._skeleton import bone_lengths

__all__ = ["acceleration_error", "bone_length_cv", "mpjpe", "reprojection_rmse"]


def _pair(pred, truth):
    pred, truth = jnp.asarray(pred), jnp.asarray(truth)
    if pred.shape != truth.shape or pred.shape[-1:] != (3,):
        raise ValueError(f"pred and truth must have one shape (..., 3), got {pred.shape}, {truth.shape}")
    return pred, truth


def mpjpe(pred, truth) -> jnp.ndarray:
    """Mean per-joint position error: mean over frames and joints of ``||pred - truth||`` (metres)."""
    pred, truth = _pair(pred, truth)
    return jnp.mean(jnp.linalg.norm(pred - truth, axis=-1))


def bone_length_cv(poses) -> jnp.ndarray:
    """Coefficient of variation of each bone's length over time, averaged over the 14 bones.

    ``poses (..., T, 15, 3)``; returns ``(...)``: ``mean_b std_t(L_b) / mean_t(L_b)`` (0 for a rigid
    puppet).
    """
    L = bone_lengths(poses)  # (..., T, 14)
    return jnp.mean(jnp.std(L, axis=-2) / jnp.mean(L, axis=-2), axis=-1)


def acceleration_error(pred, truth, fps: float = 30.0) -> jnp.ndarray:
    """Mean norm of the difference of second differences (m/s^2), ``(T, 15, 3)`` with ``T >= 3``.

    ``a_t = (p_{t+1} - 2 p_t + p_{t-1}) fps^2``; returns ``mean ||a_pred - a_truth||`` over
    frames ``1 .. T-2`` and joints.
    """
    pred, truth = _pair(pred, truth)
    if pred.ndim < 3 or pred.shape[-3] < 3:
        raise ValueError(f"need at least 3 frames (T, J, 3), got shape {pred.shape}")

    def acc(p):
        return (p[..., 2:, :, :] - 2 * p[..., 1:-1, :, :] + p[..., :-2, :, :]) * fps**2

    return jnp.mean(jnp.linalg.norm(acc(pred) - acc(truth), axis=-1))


def reprojection_rmse(cam: StereoCamera, points, uv_left, uv_right, mask=None) -> jnp.ndarray:
    """Root-mean-square stereo reprojection error in pixels (the cost of eqs 26 and 31).

    Args:
        cam: the camera.
        points: ``(..., 3)`` world points.
        uv_left, uv_right: ``(..., 2)`` observed pixels.
        mask: optional ``(...)`` bool, True where both observations count.

    Returns:
        ``sqrt(mean of the 4 squared residuals u_l, v_l, u_r, v_r over the counted points)``.
    """
    pl, pr = project(cam, points)
    r2 = jnp.sum((pl - uv_left) ** 2 + (pr - uv_right) ** 2, -1)
    if mask is None:
        return jnp.sqrt(jnp.mean(r2) / 4)
    mask = jnp.asarray(mask, bool)
    r2 = jnp.where(mask, r2, jnp.zeros((), r2.dtype))
    return jnp.sqrt(jnp.sum(r2) / (4 * jnp.sum(mask).astype(r2.dtype)))
