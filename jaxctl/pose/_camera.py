"""Rectified stereo camera: triangulation (eq. 1) and projection (eq. 2) of chapter 3 of seed 000.

Frames (Fig. 1 of the study): the world frame is the frame of the left camera C_1, in metres, with
``x`` to the right, ``y`` **down** and ``z`` forward along the optical axis (the image convention, so
``v`` grows with ``y`` as in eq. 2; a person's height axis is ``-y``). The right camera C_2 sits at
``(B, 0, 0)`` with a parallel optical axis. Image coordinates are pixels measured from the top-left
corner; the study's ``u, v`` are relative to the principal point ``(c_u, c_v)``, so with
``d = u_l - u_r`` (the parallax, pixels):

    x = (u_l - c_u) B / d,   y = (v_l - c_v) B / d,   z = f B / d                      (eq. 1)
    u_l = c_u + f x / z,     u_r = c_u + f (x - B) / z,   v_l = v_r = c_v + f y / z    (eq. 2)

Zed2-like defaults (Table 2): 1920 x 1080 pixels per eye, B = 120 mm, 120 degrees horizontal field of
view. The text gives no focal length; for a pinhole with horizontal FOV ``phi`` over ``W`` pixels,
``f = (W / 2) / tan(phi / 2) = 960 / tan(60 deg) = 554.3`` px, the principal point is the image centre.
At 5 m the parallax is then ``f B / z = 13.3`` px, so one pixel of parallax noise moves a joint by
about 0.4 m in depth: the Cauchy-like noise of the study.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from .._plant import pytree_dataclass, static_field

__all__ = ["StereoCamera", "focal_from_fov", "project", "triangulate", "zed2"]


@pytree_dataclass
class StereoCamera:
    """A rectified stereo pair; the floats are pytree leaves (so ``grad``/``vmap`` over them work).

    Attributes:
        f: focal length in pixels (both cameras).
        baseline: ``B``, distance between the optical centres in metres.
        cu, cv: principal point in pixels (shared by both rectified images).
        width, height: image size in pixels per eye (static metadata).
    """

    f: jax.Array
    baseline: jax.Array
    cu: jax.Array
    cv: jax.Array
    width: int = static_field(default=1920)
    height: int = static_field(default=1080)

    def replace(self, **changes) -> StereoCamera:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def focal_from_fov(width: int, fov_deg: float) -> float:
    """Pinhole focal length in pixels from the horizontal field of view: ``(W / 2) / tan(fov / 2)``."""
    if not 0 < fov_deg < 180:
        raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg}")
    if width <= 0:
        raise ValueError(f"width must be positive, got {width}")
    return (width / 2) / math.tan(math.radians(fov_deg) / 2)


def zed2(
    width: int = 1920, height: int = 1080, baseline: float = 0.12, fov_deg: float = 120.0
) -> StereoCamera:
    """The Zed2-like camera of Table 2 (defaults: 1920 x 1080 per eye, B = 0.12 m, 120 deg FOV).

    Example:
        >>> cam = zed2()
        >>> round(float(cam.f), 1), round(float(cam.baseline), 6), float(cam.cu), float(cam.cv)
        (554.3, 0.12, 959.5, 539.5)
    """
    if baseline <= 0:
        raise ValueError(f"baseline must be positive, got {baseline}")
    f = focal_from_fov(width, fov_deg)
    as_f = lambda v: jnp.asarray(v, dtype=jnp.zeros(0).dtype)  # noqa: E731
    # principal point at the pixel-centre of the image: pixel i covers [i - 0.5, i + 0.5]
    return StereoCamera(as_f(f), as_f(baseline), as_f((width - 1) / 2), as_f((height - 1) / 2), width, height)


def _cast(cam: StereoCamera, dtype) -> tuple[jax.Array, ...]:
    return tuple(jnp.asarray(a).astype(dtype) for a in (cam.f, cam.baseline, cam.cu, cam.cv))


def triangulate(cam: StereoCamera, uv_left, uv_right) -> jax.Array:
    """Eq. 1: world points from matched pixels of the left and right images.

    Args:
        cam: the rectified pair.
        uv_left, uv_right: ``(..., 2)`` pixel coordinates ``(u, v)``; the vertical coordinate is taken
            from the left image (after vertical averaging both agree).

    Returns:
        ``(..., 3)`` points ``(x, y, z)`` in metres in the left camera frame. A parallax
        ``u_l - u_r <= 0`` (a point at or behind infinity) gives non-finite or negative depths, as eq. 1
        does; mask such samples before.

    Example:
        >>> import jax.numpy as jnp
        >>> cam = zed2()
        >>> p = jnp.array([0.5, -0.2, 5.0])
        >>> bool(jnp.allclose(triangulate(cam, *project(cam, p)), p))
        True
    """
    uv_left, uv_right = jnp.asarray(uv_left), jnp.asarray(uv_right)
    if uv_left.shape[-1:] != (2,) or uv_right.shape[-1:] != (2,):
        raise ValueError(f"uv_left and uv_right must end in 2 (u, v), got {uv_left.shape}, {uv_right.shape}")
    dtype = jnp.result_type(uv_left, uv_right)
    if not jnp.issubdtype(dtype, jnp.floating):
        dtype = jnp.zeros(0).dtype
    f, B, cu, cv = _cast(cam, dtype)
    uv_left, uv_right = uv_left.astype(dtype), uv_right.astype(dtype)
    s = B / (uv_left[..., 0] - uv_right[..., 0])
    return jnp.stack([(uv_left[..., 0] - cu) * s, (uv_left[..., 1] - cv) * s, f * s], -1)


def project(cam: StereoCamera, points) -> tuple[jax.Array, jax.Array]:
    """Eq. 2: pixel coordinates of world points in the left and right images.

    Args:
        cam: the rectified pair.
        points: ``(..., 3)`` world points in metres (``z > 0``).

    Returns:
        ``(uv_left, uv_right)``, each ``(..., 2)`` pixels; ``v`` is the same in both.
    """
    points = jnp.asarray(points)
    if points.shape[-1:] != (3,):
        raise ValueError(f"points must end in 3 (x, y, z), got shape {points.shape}")
    if not jnp.issubdtype(points.dtype, jnp.floating):
        points = points.astype(jnp.zeros(0).dtype)
    f, B, cu, cv = _cast(cam, points.dtype)
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    v = cv + f * y / z
    left = jnp.stack([cu + f * x / z, v], -1)
    right = jnp.stack([cu + f * (x - B) / z, v], -1)
    return left, right
