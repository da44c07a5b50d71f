"""Euler-angle rotations of the puppet models (eq. 29 of seed 000 ch. 3)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["euler_rotation", "rotation_euler"]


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
