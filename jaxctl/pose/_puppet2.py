"""Puppet-II (eqs 26-33, Table 1 of chapter 3 of seed 000): a rigid body and four bending limbs fitted
to the stereo keypoints by minimising the reprojection error in both images.

Body (eqs 26-30): the six joints of :data:`~jaxctl.pose.BODY` (mid-hip, hips, neck, shoulders) are
rigid in the model frame (:func:`~jaxctl.pose.body_model`); a pose is ``P_j = R X_j + s`` (eq. 28)
with ``R = R(alpha, beta, gamma)`` (eq. 29) and shift ``s``; the cost is the sum over the six joints of
``(u_l^o - u_l^p)^2 + (v_l^o - v_l^p)^2 + (u_r^o - u_r^p)^2 + (v_r^o - v_r^p)^2`` with the predictions
of eq. 30 (:func:`~jaxctl.pose.project`).

Limbs (eqs 31-33): shoulder-elbow-wrist and hip-knee-ankle, with upper and lower lengths ``l1, l2``.
A bending coefficient ``r`` sets the root-to-end distance ``d = r (l1 + l2)``; the middle joint sits
at height ``h = 2 S / d`` (eq. 32, ``S`` by Heron's formula) above the root-end line, at the signed
distance ``a = (l1^2 + d^2 - l2^2) / (2 d)`` along it (Table 1 writes ``sqrt(l1^2 - h^2)``, equal to
``|a|``; the signed form is exact also when the angle at the root is obtuse). In the limb frame the
limb hangs along ``+y`` (down) and bends in ``z``: elbows backwards, knees forwards, so that a zero
rotation is a natural standing pose (Table 1 bends in ``x``; the two differ by a fixed rotation about
``y``, absorbed by the limb's own rotation). The limb is rotated by its own ``R`` and attached to the
fitted root joint (eq. 33); its cost is eq. 31 over the middle and end joints.

Solver: :func:`~jaxctl.solvers.levenberg_marquardt_batch` with multiplicative rotation updates, over
all frames (and limbs) at once. The paper's ``(alpha, beta, gamma, r)`` is singular at the
straight limb ``r = 1`` (a frequent optimum under noise): there the spin about the root-end axis is
undetermined and the bend acts like a polar radius, and Gauss-Newton crawls. The limb is therefore
solved with a rotation and a 2-vector ``psi`` giving the bend direction and size,
``1 - r = (1 - r_min) |psi|^2 / (1 + |psi|^2)``, ``r_min = |l1 - l2| / (l1 + l2) + 0.02``: smooth at
``r = 1``, with one redundant (gauge) direction that the damping handles. The result is reported in
the paper's form: ``r`` and the rotation that puts the bend along the limb frame's ``z`` (eq. 33).
Initial poses: the Kabsch (orthogonal Procrustes) alignment of the model to the triangulated joints
(eq. 1).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..solvers import levenberg_marquardt, levenberg_marquardt_batch
from ._camera import StereoCamera, project, triangulate
from ._rotation import euler_rotation
from ._skeleton import BODY, LIMBS, Puppet, body_model, nose_model, puppet

__all__ = ["BodyFit", "LimbFit", "Puppet2Result", "fit_body", "fit_limbs", "kabsch", "puppet2"]

LIMB_NAMES = tuple(LIMBS)
LIMB_ROOTS = np.array([LIMBS[k][0] for k in LIMB_NAMES])  # 2, 5, 9, 12
ROOT_ROWS = np.array([BODY.index(j) for j in LIMB_ROOTS])  # rows of the roots in BodyFit.points
BEND = np.array([1.0, 1.0, -1.0, -1.0])  # elbows back (+z), knees forward (-z) in the limb frame


class BodyFit(NamedTuple):
    """Rigid-body fit per frame. ``rotation (..., 3, 3)`` and ``shift (..., 3)`` map the model frame to
    the world (eq. 28); ``points (..., 6, 3)`` are the fitted body joints in :data:`BODY` order;
    ``cost`` is half the squared reprojection error (px^2); ``iterations``, ``status``
    (:class:`~jaxctl.solvers.LeastSquaresStatus`)."""

    rotation: jax.Array
    shift: jax.Array
    points: jax.Array
    cost: jax.Array
    iterations: jax.Array
    status: jax.Array


class LimbFit(NamedTuple):
    """Limb fits per frame, limbs in the order r_arm, l_arm, r_leg, l_leg: ``rotation (..., 4, 3, 3)``,
    bending ``r (..., 4)``, ``points (..., 4, 2, 3)`` (middle and end joints), ``cost``, ``iterations``,
    ``status`` ``(..., 4)``."""

    rotation: jax.Array
    r: jax.Array
    points: jax.Array
    cost: jax.Array
    iterations: jax.Array
    status: jax.Array


class Puppet2Result(NamedTuple):
    """``points (..., 15, 3)`` world joints (nose rigid with the body), plus the ``body`` and ``limbs``
    fits and ``flipped (...)``, True where the flip test turned the body round."""

    points: jax.Array
    body: BodyFit
    limbs: LimbFit
    flipped: jax.Array


def kabsch(model, target, weights=None) -> tuple[jax.Array, jax.Array]:
    """Best rotation and shift with ``target ~ R model + s`` (least squares, ``det R = +1``).

    Args:
        model, target: ``(..., N, 3)``.
        weights: optional ``(..., N)`` non-negative weights.

    Returns:
        ``R (..., 3, 3)``, ``s (..., 3)``.
    """
    model, target = jnp.asarray(model), jnp.asarray(target)
    w = jnp.ones(model.shape[:-1], model.dtype) if weights is None else jnp.asarray(weights)
    w = w / jnp.sum(w, -1, keepdims=True)
    mc = jnp.sum(w[..., None] * model, -2)
    tc = jnp.sum(w[..., None] * target, -2)
    R = _rotation_fit(model - mc[..., None, :], target - tc[..., None, :], w)
    return R, tc - jnp.einsum("...ij,...j->...i", R, mc)


def _rotation_fit(a, b, w):
    """Rotation ``R`` minimising ``sum w ||b - R a||^2`` (no centring)."""
    H = jnp.einsum("...n,...ni,...nj->...ij", w, a, b)
    U, _, Vt = jnp.linalg.svd(H)
    d = jnp.sign(jnp.linalg.det(jnp.swapaxes(Vt, -1, -2) @ jnp.swapaxes(U, -1, -2)))
    E = jnp.ones(H.shape[:-1], H.dtype).at[..., -1].set(d)
    return jnp.swapaxes(Vt, -1, -2) @ (E[..., :, None] * jnp.swapaxes(U, -1, -2))


def _stereo_residual(cam, points, obs_l, obs_r, w):
    pl, pr = project(cam, points)
    return (w[..., None, None] * jnp.stack([pl - obs_l, pr - obs_r], -2)).ravel()


def _retract_body(x, d):
    R, s = x
    return euler_rotation(d[:3]) @ R, s + d[3:]


def _body_residual(x, args):
    """Stereo residuals ``(4 K 6,)`` px of the body pose ``x = (R, s)``; ``args = ((cam, model), (obs_l,
    obs_r, w))`` with observations ``(K, 6, 2)`` and weights ``(K, 6)``."""
    R, s = x
    (cam, model), (obs_l, obs_r, w) = args
    return _stereo_residual(cam, model @ R.T + s, obs_l, obs_r, w)


def _fit_body_one(cam, model, obs_l, obs_r, w, R0, s0, max_iter):
    """One rigid fit to ``K`` frames of observations ``(K, 6, 2)`` (``K = 1``: one frame)."""
    args = ((cam, model), (obs_l, obs_r, w))
    res = levenberg_marquardt(_body_residual, _retract_body, (R0, s0), 6, args, max_iter)
    R, s = res.x
    return BodyFit(R, s, model @ R.T + s, res.cost, res.iterations, res.status)


@functools.partial(jax.jit, static_argnames="max_iter")
def _fit_body_batch(cam, model, obs_l, obs_r, w, R0, s0, max_iter):
    """Body fits of ``N`` frames ``(N, 6, 2)`` (``points`` left ``None``)."""
    args = (obs_l[:, None], obs_r[:, None], w[:, None])
    res = levenberg_marquardt_batch(_body_residual, _retract_body, (R0, s0), 6, args, (cam, model), max_iter)
    return BodyFit(*res.x, None, res.cost, res.iterations, res.status)


def _dtype_of(*arrays):
    dt = jnp.result_type(*arrays)
    return dt if jnp.issubdtype(dt, jnp.floating) else jnp.zeros(0).dtype


def _check_uv(uv_left, uv_right):
    uv_left, uv_right = jnp.asarray(uv_left), jnp.asarray(uv_right)
    if uv_left.shape != uv_right.shape or uv_left.shape[-2:] != (15, 2):
        raise ValueError(
            f"uv_left, uv_right must be one shape (..., 15, 2), got {uv_left.shape}, {uv_right.shape}"
        )
    dt = _dtype_of(uv_left, uv_right)
    return uv_left.astype(dt), uv_right.astype(dt)


def fit_body(
    cam: StereoCamera, uv_left, uv_right, p: Puppet | None = None, *, init=None, max_iter: int = 100
) -> BodyFit:
    """Eqs 26-30: fit the rigid body to every frame (batched LM).

    Args:
        cam: the camera.
        uv_left, uv_right: ``(..., 15, 2)`` completed pixels (no NaN).
        p: puppet lengths (default :func:`~jaxctl.pose.puppet` ``(1.7)``).
        init: optional ``(R (..., 3, 3), s (..., 3))``; default Kabsch on the triangulated body.
        max_iter: LM iterations per frame.

    Returns:
        :class:`BodyFit` with leading shape ``...``.
    """
    uv_left, uv_right = _check_uv(uv_left, uv_right)
    dt = uv_left.dtype
    model = body_model(p or puppet(), dt)
    lead = uv_left.shape[:-2]
    ol = uv_left[..., BODY, :].reshape(-1, 6, 2)
    orr = uv_right[..., BODY, :].reshape(-1, 6, 2)
    if init is None:
        R0, s0 = kabsch(model, triangulate(cam, ol, orr))
    else:
        R0 = jnp.asarray(init[0], dt).reshape(-1, 3, 3)
        s0 = jnp.asarray(init[1], dt).reshape(-1, 3)
    w = jnp.ones(ol.shape[:2], dt)
    out = _fit_body_batch(cam, model, ol, orr, w, R0, s0, max_iter)
    pts = model @ jnp.swapaxes(out.rotation, -1, -2) + out.shift[:, None, :]
    out = out._replace(points=pts)
    return BodyFit(*(a.reshape(lead + a.shape[1:]) for a in out))


def _r_min(l1, l2):
    return jnp.abs(l1 - l2) / (l1 + l2) + 0.02


def _limb_points(R, psi, l1, l2, bend, root):
    """Middle and end joints ``(2, 3)``, ``r`` and the paper's rotation for the bend vector ``psi (2,)``.

    ``1 - r = (1 - r_min) |psi|^2 / (1 + |psi|^2)``; the middle joint's offset from the root-end line
    has length ``h`` (eq. 32) and points along ``(psi_x, 0, psi_z)`` in the limb frame.
    """
    lo = _r_min(l1, l2)
    n2 = jnp.sum(psi**2)
    r = 1 - (1 - lo) * n2 / (1 + n2)
    d = r * (l1 + l2)
    # eq. 32 with Heron's formula 16 S^2 = (l1+l2+d)(-l1+l2+d)(l1-l2+d)(l1+l2-d); the last factor,
    # (l1 + l2)(1 - r), is written through psi so that h * direction is smooth at the straight limb
    scale = jnp.sqrt((l1 + l2 + d) * (-l1 + l2 + d) * (l1 - l2 + d) * (l1 + l2) * (1 - lo) / (1 + n2))
    hvec = scale / (2 * d) * psi  # h (psi_x, psi_z) / |psi|, h = 2 S / d
    a = (l1**2 + d**2 - l2**2) / (2 * d)
    zero = jnp.zeros_like(d)
    local = jnp.stack([jnp.stack([hvec[0], a, hvec[1]]), jnp.stack([zero, d, zero])])  # (2, 3)
    theta = jnp.arctan2(bend * psi[0], bend * psi[1])  # spin taking (0, 0, bend) to the bend direction
    c, s_ = jnp.cos(theta), jnp.sin(theta)
    one = jnp.ones_like(c)
    spin = jnp.stack([jnp.stack([c, zero, s_]), jnp.stack([zero, one, zero]), jnp.stack([-s_, zero, c])])
    return local @ R.T + root, r, R @ spin


def _limb_residual(x, args):
    """Stereo residuals ``(8,)`` px of the limb ``x = (R, psi)``; ``args = (cam, (l1, l2, bend, root,
    obs_l, obs_r))`` with observations ``(2, 2)`` of the middle and end joints."""
    cam, (l1, l2, bend, root, obs_l, obs_r) = args
    pts = _limb_points(x[0], x[1], l1, l2, bend, root)[0]
    return _stereo_residual(cam, pts, obs_l, obs_r, jnp.ones(2, pts.dtype))


def _retract_limb(x, d):
    return euler_rotation(d[:3]) @ x[0], x[1] + d[3:]


def _limb_init(cam, l1, l2, bend, root, obs_l, obs_r):
    tri = triangulate(cam, obs_l, obs_r)  # (2, 3) middle, end
    lo = _r_min(l1, l2)
    r0 = jnp.clip(jnp.linalg.norm(tri[1] - root) / (l1 + l2), lo + 1e-3, 0.995)
    q = (1 - r0) / (1 - lo)
    psi0 = jnp.stack([jnp.zeros_like(q), bend * jnp.sqrt(q / (1 - q))])
    local = _limb_points(jnp.eye(3, dtype=root.dtype), psi0, l1, l2, bend, jnp.zeros_like(root))[0]
    R0 = _rotation_fit(local, tri - root, jnp.ones(2, root.dtype))
    return R0, psi0


@functools.partial(jax.jit, static_argnames=("max_iter", "hessian_after"))
def _fit_limbs_batch(cam, l1, l2, bend, roots, obs_l, obs_r, max_iter, hessian_after):
    """Limb fits of ``N`` frames: ``l1, l2, bend (4,)``, ``roots (N, 4, 3)``, ``obs (N, 4, 2, 2)``."""
    N = roots.shape[0]
    per_limb = tuple(jnp.tile(a, N) for a in (l1, l2, bend))
    args = per_limb + tuple(a.reshape((4 * N,) + a.shape[2:]) for a in (roots, obs_l, obs_r))
    x0 = jax.vmap(_limb_init, (None, 0, 0, 0, 0, 0, 0))(cam, *args)
    res = levenberg_marquardt_batch(
        _limb_residual, _retract_limb, x0, 5, args, cam, max_iter, hessian_after=hessian_after
    )
    pts, r, R = jax.vmap(_limb_points)(*res.x, *args[:4])
    out = (R, r, pts, res.cost, res.iterations, res.status)
    return tuple(a.reshape((N, 4) + a.shape[1:]) for a in out)


def fit_limbs(
    cam: StereoCamera,
    uv_left,
    uv_right,
    roots,
    p: Puppet | None = None,
    *,
    max_iter: int = 100,
    hessian_after: int | None = 8,
) -> LimbFit:
    """Eqs 31-33: fit the four limbs, attached at ``roots``, in every frame (batched LM).

    Args:
        cam: the camera.
        uv_left, uv_right: ``(..., 15, 2)`` completed pixels.
        roots: ``(..., 4, 3)`` world positions of the right/left shoulder and right/left hip (from
            :func:`fit_body`).
        p: puppet lengths.
        max_iter: LM iterations per limb.
        hessian_after: from this LM iteration on, try exact-Hessian (damped Newton) steps
            (:func:`~jaxctl.solvers.levenberg_marquardt`); ``None``: Gauss-Newton throughout. The
            residuals stay large at a limb's minimum along its weak depth direction, where
            Gauss-Newton crawls: on 4,000 noisy limbs (``benchmarks/pose.py``) 357 of them stopped
            at 100 iterations while still descending; from iteration 8 all converge (mean 10.3).

    Returns:
        :class:`LimbFit` with leading shape ``...``.
    """
    uv_left, uv_right = _check_uv(uv_left, uv_right)
    dt = uv_left.dtype
    p = p or puppet()
    lead = uv_left.shape[:-2]
    roots = jnp.asarray(roots, dt)
    if roots.shape != lead + (4, 3):
        raise ValueError(f"roots must be {lead + (4, 3)}, got {roots.shape}")
    l1 = jnp.stack([jnp.asarray(p.limb(k)[0], dt) for k in LIMB_NAMES])
    l2 = jnp.stack([jnp.asarray(p.limb(k)[1], dt) for k in LIMB_NAMES])
    idx = np.array([LIMBS[k][1:] for k in LIMB_NAMES])  # (4, 2)
    ol = uv_left[..., idx, :].reshape(-1, 4, 2, 2)
    orr = uv_right[..., idx, :].reshape(-1, 4, 2, 2)
    bend = jnp.asarray(BEND, dt)
    out = _fit_limbs_batch(cam, l1, l2, bend, roots.reshape(-1, 4, 3), ol, orr, max_iter, hessian_after)
    return LimbFit(*(a.reshape(lead + a.shape[1:]) for a in out))


def assemble(body: BodyFit, limbs: LimbFit, p: Puppet) -> jax.Array:
    """The 15 joints ``(..., 15, 3)`` from a body and a limb fit (nose rigid with the body)."""
    dt = body.shift.dtype
    nose = jnp.einsum("...ij,j->...i", body.rotation, nose_model(p, dt)) + body.shift
    out = jnp.zeros(body.shift.shape[:-1] + (15, 3), dt)
    out = out.at[..., np.array(BODY), :].set(body.points).at[..., 0, :].set(nose)
    mids = np.array([LIMBS[k][1] for k in LIMB_NAMES])
    ends = np.array([LIMBS[k][2] for k in LIMB_NAMES])
    return out.at[..., mids, :].set(limbs.points[..., 0, :]).at[..., ends, :].set(limbs.points[..., 1, :])


def flip_needed(cam: StereoCamera, body: BodyFit, uv_left, uv_right, p: Puppet) -> jax.Array:
    """The inverted test: True where the body turned round (a half turn about its vertical axis)
    puts the nose nearer its observations in both images than the fitted body does.

    This is the study's comparison of the model's and the measured neck-to-nose directions, done in
    the images: the measured direction's depth component is too noisy to compare in 3D (one pixel of
    parallax is ~0.4 m at 5 m).
    """
    dt = body.shift.dtype
    nose = nose_model(p, dt)
    err = []
    for R in (body.rotation, body.rotation @ jnp.asarray(FLIP, dt)):
        pl, pr = project(cam, jnp.einsum("...ij,j->...i", R, nose) + body.shift)
        err.append(jnp.sum((pl - uv_left[..., 0, :]) ** 2 + (pr - uv_right[..., 0, :]) ** 2, -1))
    return err[1] < err[0]


FLIP = np.diag([-1.0, 1.0, -1.0])  # half turn about the model's vertical (y) axis


def puppet2(
    cam: StereoCamera,
    uv_left,
    uv_right,
    p: Puppet | None = None,
    *,
    body_init=None,
    flip_test: bool = True,
    max_iter: int = 100,
) -> Puppet2Result:
    """Puppet-II for every frame: body fit, optional inverted (flip) test and refit, then the limbs.

    Args:
        cam: the camera.
        uv_left, uv_right: ``(..., 15, 2)`` completed (interpolated, vertically averaged) pixels.
        p: puppet lengths (default 1.7 m adult).
        body_init: optional ``(R, s)`` initial body poses (e.g. from multi-frame stabilisation).
        flip_test: turn the body round (half turn about its vertical axis) and refit where its
            neck-to-nose direction opposes the measured one.
        max_iter: LM iterations per fit.

    Returns:
        :class:`Puppet2Result`.

    Example:
        >>> import jax.numpy as jnp
        >>> from jaxctl.pose import walker, zed2
        >>> w = walker(frames=30, noise_px=0.0, gaps=0, swaps=0, duplications=0)
        >>> out = puppet2(zed2(), w.clean_left, w.clean_right)
        >>> bool(jnp.max(jnp.abs(out.points - w.joints)) < 1e-3)  # metres; below 1e-6 in float64
        True
    """
    p = p or puppet()
    uv_left, uv_right = _check_uv(uv_left, uv_right)
    body = fit_body(cam, uv_left, uv_right, p, init=body_init, max_iter=max_iter)
    flipped = jnp.zeros(body.cost.shape, bool)
    if flip_test:
        flipped = flip_needed(cam, body, uv_left, uv_right, p)
        R = jnp.where(
            flipped[..., None, None], body.rotation @ jnp.asarray(FLIP, body.rotation.dtype), body.rotation
        )
        refit = fit_body(cam, uv_left, uv_right, p, init=(R, body.shift), max_iter=max_iter)
        body = jax.tree_util.tree_map(
            lambda a, b: jnp.where(flipped.reshape(flipped.shape + (1,) * (a.ndim - flipped.ndim)), a, b),
            refit,
            body,
        )
    roots = body.points[..., ROOT_ROWS, :]
    limbs = fit_limbs(cam, uv_left, uv_right, roots, p, max_iter=max_iter)
    return Puppet2Result(assemble(body, limbs, p), body, limbs, flipped)
