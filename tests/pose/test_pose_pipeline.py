import jax.numpy as jnp
import numpy as np
import pytest

from jaxctl.pose import (
    STAGES,
    bone_lengths,
    moving_average,
    mpjpe,
    puppet,
    puppet1,
    puppet2,
    reconstruct,
    stabilised_body_init,
    triangulate,
    walker,
    zed2,
)
from jaxctl.pose._puppet1 import _roots

CAM = zed2()


def test_sphere_ray_roots_hand_case():
    # ray along z, sphere of radius 1 around (0, 0, 5): depths 4 and 6; radius too small -> closest
    q, Pk = jnp.array([0.0, 0.0, 1.0]), jnp.array([0.0, 0.0, 5.0])
    np.testing.assert_allclose(_roots(q, Pk, 1.0), [4.0, 6.0])
    np.testing.assert_allclose(
        _roots(jnp.array([1.0, 0.0, 1.0]), jnp.array([0.0, 0.0, 2.0]), 0.1), [1.0, 1.0]
    )


def test_puppet1_noiseless_and_bone_lengths():
    w = walker(30, noise_px=0.0, gaps=0, swaps=0, duplications=0)
    out = puppet1(CAM, w.clean_left, w.clean_right, limb_choice="nearest")
    np.testing.assert_allclose(out.points, w.joints, atol=1e-8)
    np.testing.assert_allclose(out.u_right, w.clean_right[..., 0], atol=1e-6)
    paper = puppet1(CAM, w.clean_left, w.clean_right)  # most open limbs: bones still exact
    p = puppet()
    L = np.asarray(bone_lengths(paper.points))
    np.testing.assert_allclose(L[:, 1], p.thigh, rtol=1e-9)
    np.testing.assert_allclose(L[:, 8], p.upper_arm, rtol=1e-9)
    np.testing.assert_allclose(
        paper.points[:, [8, 9, 12, 1, 2, 5]], w.joints[:, [8, 9, 12, 1, 2, 5]], atol=1e-8
    )
    with pytest.raises(ValueError, match="limb_choice"):
        puppet1(CAM, w.clean_left, w.clean_right, limb_choice="x")


def test_moving_average_numpy_reference():
    x = np.random.default_rng(0).normal(size=(30, 2))
    got = np.asarray(moving_average(x, 5))
    ref = np.array([x[max(0, t - min(2, t, 29 - t)) : t + min(2, t, 29 - t) + 1].mean(0) for t in range(30)])
    np.testing.assert_allclose(got, ref, atol=1e-12)
    with pytest.raises(ValueError):
        moving_average(x, 4)


def test_stabilised_fit_noiseless_and_noisy():
    w = walker(30, noise_px=0.0, gaps=0, swaps=0, duplications=0)  # 30 frames: compiled once
    R, s = stabilised_body_init(CAM, w.clean_left, w.clean_right)
    assert R.shape == (30, 3, 3) and s.shape == (30, 3)
    out = puppet2(CAM, w.clean_left, w.clean_right, body_init=(R, s))
    np.testing.assert_allclose(out.points, w.joints, atol=1e-6)
    wn = walker(30, noise_px=1.0, gaps=0, swaps=0, duplications=0, seed=1)
    plain = puppet2(CAM, wn.uv_left, wn.uv_right)
    assert (
        float(mpjpe(plain.points, wn.joints))
        < float(mpjpe(triangulate(CAM, wn.uv_left, wn.uv_right), wn.joints)) / 2
    )


def test_reconstruct_stages_and_errors():
    w = walker(30, noise_px=1.0, gaps=4, swaps=0, duplications=0, seed=0)
    ml, mr = w.conf_left > 0, w.conf_right > 0
    rec = reconstruct(CAM, w.uv_left, w.uv_right, ml, mr, lrf_rank=None, lrf3d_rank=None, sarf_rank=None)
    assert tuple(rec.stages) == STAGES
    err = {k: float(mpjpe(jnp.nan_to_num(v), w.joints)) for k, v in rec.stages.items() if k != "raw"}
    assert err["puppet"] < err["completed"] / 3
    assert np.all(np.isfinite(np.asarray(rec.stages["sarf"])))
    with pytest.raises(ValueError, match="model"):
        reconstruct(CAM, w.uv_left, w.uv_right, ml, mr, model="puppet3")
    with pytest.raises(ValueError, match="masks"):
        reconstruct(CAM, w.uv_left, w.uv_right, ml[:5], mr)
