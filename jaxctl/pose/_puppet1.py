"""Puppet-I (eqs 22-25 of chapter 3 of seed 000): bone-by-bone adjustment of the right-image parallax.

From the reference joint (mid-hip, triangulated by eq. 1) outwards along :data:`~jaxctl.pose.BONES`,
each joint ``i`` keeps its left-image position and moves along its left viewing ray: with
``Delta u^r`` added to the parallax (eqs 23-25), ``P_i = z_i q_i``, ``q_i = ((u_l - c_u) / f,
(v_l - c_v) / f, 1)`` and ``z_i = f B / (u_l - u_r + Delta u^r)``. Eq. 22 asks for
``| ||P_i - P_k|| - L_ik |`` minimal: on the ray this is the sphere-line intersection

    |q|^2 z^2 - 2 (q . P_k) z + ||P_k||^2 - L^2 = 0,

solved in closed form (the "quadratic-like curve" of Fig. 4). Two roots: the study picks the
combination that makes both shoulders (and both hips) farthest apart and the elbows and knees the
most open (here: the largest shoulder-wrist and hip-ankle distance over the 2 x 2 candidates); for
the neck and the nose, not specified, the root nearest the measured depth is kept. No root: the
closest point of the ray, ``z = q . P_k / |q|^2`` (the minimum of Fig. 4, right).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._camera import StereoCamera
from ._skeleton import Puppet, puppet

__all__ = ["Puppet1Result", "puppet1"]


class Puppet1Result(NamedTuple):
    """``points (T, 15, 3)`` world joints and ``u_right (T, 15)``, the adjusted right-image ``u``."""

    points: jax.Array
    u_right: jax.Array


def _roots(q, Pk, L):
    """Depths ``(2,)`` on the ray ``z q`` at distance ``L`` from ``Pk`` (both the closest point if none)."""
    a = q @ q
    b = q @ Pk
    disc = b**2 - a * (Pk @ Pk - L**2)
    s = jnp.sqrt(jnp.maximum(disc, 0))
    return jnp.stack([b - s, b + s]) / a


def _frame(Q, zm, lengths, paper):
    """Puppet-I for one frame: rays ``Q (15, 3)``, measured depths ``zm (15,)``."""
    trunk, half_sh, half_hip, l_arm, l_fore, l_thigh, l_shank, l_nose = lengths
    P = jnp.zeros((15, 3), Q.dtype).at[8].set(zm[8] * Q[8])

    def nearest(i, Pk, L):
        z = _roots(Q[i], Pk, L)
        return z[jnp.argmin(jnp.abs(z - zm[i]))] * Q[i]

    def widest(i, j, Pk, L):
        zi, zj = _roots(Q[i], Pk, L), _roots(Q[j], Pk, L)
        Pi, Pj = zi[:, None] * Q[i], zj[:, None] * Q[j]  # (2, 3)
        d = jnp.linalg.norm(Pi[:, None] - Pj[None], axis=-1).ravel()
        k = jnp.argmax(d)
        return Pi[k // 2], Pj[k % 2]

    def chain(mid, end, root, l1, l2):
        Pm = _roots(Q[mid], root, l1)[:, None] * Q[mid]  # (2, 3)
        Pe = jax.vmap(lambda pm: _roots(Q[end], pm, l2))(Pm)[..., None] * Q[end]  # (2, 2, 3)
        if paper:  # the most open elbow / knee
            k = jnp.argmax(jnp.linalg.norm(Pe - root, axis=-1).ravel())
        else:  # the candidates nearest the measured depths
            zc = jnp.stack([Pm[:, None, 2].repeat(2, 1), Pe[..., 2]], -1)  # (2, 2, 2)
            k = jnp.argmin(jnp.sum(jnp.abs(zc - jnp.stack([zm[mid], zm[end]])), -1).ravel())
        return Pm[k // 2], Pe[k // 2, k % 2]

    p9, p12 = widest(9, 12, P[8], half_hip)
    P = P.at[9].set(p9).at[12].set(p12)
    P = P.at[1].set(nearest(1, P[8], trunk))
    p2, p5 = widest(2, 5, P[1], half_sh)
    P = P.at[2].set(p2).at[5].set(p5).at[0].set(nearest(0, P[1], l_nose))
    for mid, end, root, l1, l2 in (
        (10, 11, 9, l_thigh, l_shank),
        (13, 14, 12, l_thigh, l_shank),
        (3, 4, 2, l_arm, l_fore),
        (6, 7, 5, l_arm, l_fore),
    ):
        pm, pe = chain(mid, end, P[root], l1, l2)
        P = P.at[mid].set(pm).at[end].set(pe)
    return P


@functools.partial(jax.jit, static_argnums=7)
def _puppet1(f, B, cu, cv, uv_left, uv_right, lengths, paper):
    ones = jnp.ones(uv_left.shape[:-1], uv_left.dtype)
    Q = jnp.stack([(uv_left[..., 0] - cu) / f, (uv_left[..., 1] - cv) / f, ones], -1)
    zm = f * B / (uv_left[..., 0] - uv_right[..., 0])
    P = jax.vmap(_frame, (0, 0, None, None))(Q, zm, lengths, paper)
    u_right = uv_left[..., 0] - f * B / P[..., 2]
    return P, u_right


def puppet1(
    cam: StereoCamera, uv_left, uv_right, p: Puppet | None = None, limb_choice: str = "open"
) -> Puppet1Result:
    """Puppet-I (eqs 22-25) for every frame.

    Args:
        cam: the camera.
        uv_left, uv_right: ``(T, 15, 2)`` completed pixels (vertically averaged: only the left ``v``
            is used).
        p: puppet lengths (default 1.7 m adult).
        limb_choice: ``"open"`` (the study: the most open elbow/knee of the 2 x 2 candidates) or
            ``"nearest"`` (the candidates nearest the measured depths; exact on noiseless data,
            where the true limb need not be the most open one).

    Returns:
        :class:`Puppet1Result`; every bone along :data:`~jaxctl.pose.BONES` has its model length
        wherever the ray reaches the sphere.

    Example:
        >>> from jaxctl.pose import walker, zed2
        >>> w = walker(frames=30, noise_px=0.0, gaps=0, swaps=0, duplications=0)
        >>> out = puppet1(zed2(), w.clean_left, w.clean_right, limb_choice="nearest")
        >>> bool(abs(out.points - w.joints).max() < 1e-2)  # metres; below 1e-6 in float64
        True
    """
    uv_left, uv_right = jnp.asarray(uv_left), jnp.asarray(uv_right)
    if uv_left.shape != uv_right.shape or uv_left.ndim != 3 or uv_left.shape[1:] != (15, 2):
        raise ValueError(f"need uv_left, uv_right of shape (T, 15, 2), got {uv_left.shape}, {uv_right.shape}")
    dt = jnp.result_type(uv_left, uv_right)
    dt = dt if jnp.issubdtype(dt, jnp.floating) else jnp.zeros(0).dtype
    if limb_choice not in ("open", "nearest"):
        raise ValueError(f"limb_choice must be 'open' or 'nearest', got {limb_choice!r}")
    p = p or puppet()
    lengths = np.array(
        [
            p.trunk,
            p.shoulder_width / 2,
            p.hip_width / 2,
            p.upper_arm,
            p.forearm,
            p.thigh,
            p.shank,
            float(np.hypot(p.nose_up, p.nose_forward)),
        ]
    )
    f, B, cu, cv = (jnp.asarray(a).astype(dt) for a in (cam.f, cam.baseline, cam.cu, cam.cv))
    P, ur = _puppet1(
        f, B, cu, cv, uv_left.astype(dt), uv_right.astype(dt), jnp.asarray(lengths, dt), limb_choice == "open"
    )
    return Puppet1Result(P, ur)
