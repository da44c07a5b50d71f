import jax
import jax.numpy as jnp
import numpy as np
import pytest
from pose_reference import limb_points, rotation, stereo_residual
from scipy.optimize import least_squares

from jaxctl.pose import (
    BODY,
    body_model,
    euler_rotation,
    fit_body,
    kabsch,
    puppet,
    puppet2,
    rotation_euler,
    triangulate,
    walker,
    zed2,
)
from jaxctl.solvers import LeastSquaresStatus

CAM = zed2()
F, B, CU, CV = float(CAM.f), 0.12, float(CAM.cu), float(CAM.cv)


def test_euler_eq29_and_kabsch():
    ang = jnp.array([0.3, -0.7, 1.2])
    R = euler_rotation(ang)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert float(jnp.linalg.det(R)) == pytest.approx(1.0)
    np.testing.assert_allclose(rotation_euler(R), ang, atol=1e-12)
    a, b, g = 0.3, -0.7, 1.2
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(g), -np.sin(g), 0], [np.sin(g), np.cos(g), 0], [0, 0, 1]])
    np.testing.assert_allclose(R, Rx @ Ry @ Rz, atol=1e-14)
    X = np.random.default_rng(0).normal(size=(6, 3))
    R2, s2 = kabsch(X, X @ np.asarray(R).T + np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(R2, R, atol=1e-12)
    np.testing.assert_allclose(s2, [1.0, 2.0, 3.0], atol=1e-12)


def test_noiseless_recovers_ground_truth():
    w = walker(210, noise_px=0.0, gaps=0, swaps=0, duplications=0)
    idx = np.arange(0, 210, 7)  # going, turning and returning frames
    out = puppet2(CAM, w.clean_left[idx], w.clean_right[idx])
    np.testing.assert_allclose(out.points, w.joints[idx], atol=1e-8)
    assert np.all(np.asarray(out.body.status) == LeastSquaresStatus.SUCCESS)
    assert np.all(np.asarray(out.limbs.status) == LeastSquaresStatus.SUCCESS)
    assert not bool(out.flipped.any())
    r = np.asarray(out.limbs.r)
    assert np.all((r > 0) & (r <= 1))
    Rb = np.asarray(out.body.rotation)
    np.testing.assert_allclose(Rb @ np.swapaxes(Rb, -1, -2), np.broadcast_to(np.eye(3), Rb.shape), atol=1e-12)


def _scipy_body(ol, orr, R0, s0, model):
    def res(th):
        return stereo_residual(model @ (rotation(th[:3]) @ R0).T + th[3:], ol, orr, F, B, CU, CV)

    return least_squares(res, np.concatenate([np.zeros(3), s0]), method="lm", xtol=1e-12, ftol=1e-12).cost


def test_noisy_body_cost_matches_scipy():
    w = walker(60, noise_px=1.5, gaps=0, swaps=0, duplications=0, seed=2)
    idx = np.arange(0, 60, 2)  # 30 frames, like the other tests: compiled once
    ul, ur = w.uv_left[idx], w.uv_right[idx]
    model = np.asarray(body_model(puppet()))
    ol, orr = ul[:, BODY], ur[:, BODY]
    R0, s0 = kabsch(model, triangulate(CAM, ol, orr))
    fit = fit_body(CAM, ul, ur, init=(R0, s0))
    for k in range(len(idx)):
        ref = _scipy_body(ol[k], orr[k], np.asarray(R0[k]), np.asarray(s0[k]), model)
        assert float(fit.cost[k]) <= ref * (1 + 1e-6) + 1e-9
    assert np.all(np.asarray(fit.status) == LeastSquaresStatus.SUCCESS)


def test_noisy_limbs_cost_matches_scipy():
    from jaxctl.pose._puppet2 import BEND, LIMB_NAMES, ROOT_ROWS, _limb_init, _limb_points

    w = walker(60, noise_px=1.0, gaps=0, swaps=0, duplications=0, seed=4)
    idx = np.arange(0, 60, 2)
    out = puppet2(CAM, w.uv_left[idx], w.uv_right[idx], flip_test=False)
    p = puppet()
    roots = np.asarray(out.body.points[:, ROOT_ROWS])
    limb_joints = [(3, 4), (6, 7), (10, 11), (13, 14)]
    init = jax.jit(jax.vmap(_limb_init, (None, None, None, None, 0, 0, 0)))
    for j, name in enumerate(LIMB_NAMES):
        l1, l2 = p.limb(name)
        ol = w.uv_left[idx][:, list(limb_joints[j])]
        orr = w.uv_right[idx][:, list(limb_joints[j])]
        R0s, psi0s = init(CAM, jnp.float64(l1), jnp.float64(l2), jnp.float64(BEND[j]), roots[:, j], ol, orr)
        for k in range(0, len(idx), 10):
            R0, root = np.asarray(R0s[k]), roots[k, j]
            # the NumPy reference agrees with the JAX model
            th = np.array([0.1, -0.2, 0.05, 0.3, -0.1])
            Rt = np.asarray(euler_rotation(th[:3])) @ R0
            np.testing.assert_allclose(
                limb_points(Rt, th[3:], l1, l2, BEND[j], root),
                _limb_points(jnp.asarray(Rt), jnp.asarray(th[3:]), l1, l2, BEND[j], jnp.asarray(root))[0],
                atol=1e-12,
            )

            def res(th, R0=R0, l1=l1, l2=l2, j=j, root=root, k=k, ol=ol, orr=orr):
                P = limb_points(rotation(th[:3]) @ R0, th[3:], l1, l2, BEND[j], root)
                return stereo_residual(P, ol[k], orr[k], F, B, CU, CV)

            ref = least_squares(res, np.concatenate([np.zeros(3), psi0s[k]]), method="lm")
            assert float(out.limbs.cost[k, j]) <= ref.cost * (1 + 1e-4) + 1e-8


def test_jit_batch_shapes_and_nonfinite_status():
    w = walker(30, noise_px=0.5, gaps=0, swaps=0, duplications=0)
    ul = w.uv_left.reshape(3, 10, 15, 2)
    ur = w.uv_right.reshape(3, 10, 15, 2)
    out = puppet2(CAM, ul, ur)
    assert out.points.shape == (3, 10, 15, 3) and out.limbs.r.shape == (3, 10, 4)
    flat = puppet2(CAM, w.uv_left, w.uv_right)
    np.testing.assert_allclose(out.points.reshape(30, 15, 3), flat.points, atol=1e-10)
    bad = w.uv_left.copy()
    bad[0, 8] = np.nan
    fit = fit_body(CAM, bad, w.uv_right)
    assert (
        int(fit.status[0]) == LeastSquaresStatus.NONFINITE
        and int(fit.status[1]) == LeastSquaresStatus.SUCCESS
    )
    assert "non-finite" in LeastSquaresStatus(2).message
    with pytest.raises(ValueError, match="15, 2"):
        puppet2(CAM, w.uv_left[:, :14], w.uv_right[:, :14])


def test_float32_fits_converge_and_match_float64():
    w = walker(30, CAM, noise_px=1.0, gaps=0, swaps=0, duplications=0, seed=3)
    r64 = puppet2(CAM, w.uv_left, w.uv_right)
    r32 = puppet2(CAM, w.uv_left.astype(np.float32), w.uv_right.astype(np.float32))
    assert r32.points.dtype == jnp.float32 and r32.body.cost.dtype == jnp.float32
    p32 = np.asarray(r32.points, float)
    assert np.abs(p32 - np.asarray(r64.points)).max() < 1e-2  # metres; float32 fits stop at ~3e-3 cosine
    converged = (
        np.concatenate([np.ravel(r32.body.status), np.ravel(r32.limbs.status)]) == LeastSquaresStatus.SUCCESS
    )
    assert converged.mean() > 0.95
    err32 = np.linalg.norm(p32 - w.joints, axis=-1).mean()
    err64 = np.linalg.norm(np.asarray(r64.points) - w.joints, axis=-1).mean()
    assert abs(err32 - err64) < 1e-3


def test_limbs_exact_hessian_default_converges_where_gauss_newton_crawls():
    """``fit_limbs``' default (exact-Hessian steps from iteration 8) converges every noisy limb and
    ends no higher than Gauss-Newton, which stops some at ``max_iter`` while they still descend."""
    from jaxctl.pose import fit_limbs
    from jaxctl.pose._puppet2 import ROOT_ROWS

    w = walker(120, noise_px=1.0, gaps=0, swaps=0, duplications=0, seed=0)
    body = fit_body(CAM, w.uv_left, w.uv_right)
    roots = body.points[:, ROOT_ROWS]
    new = fit_limbs(CAM, w.uv_left, w.uv_right, roots)
    gn = fit_limbs(CAM, w.uv_left, w.uv_right, roots, hessian_after=None)
    assert np.all(np.asarray(new.status) == LeastSquaresStatus.SUCCESS)
    assert np.any(np.asarray(gn.status) == LeastSquaresStatus.MAX_ITER)
    assert float(jnp.sum(new.cost)) < float(jnp.sum(gn.cost))
    assert float(jnp.max(new.cost - gn.cost)) <= 1e-6 * float(jnp.max(gn.cost))
