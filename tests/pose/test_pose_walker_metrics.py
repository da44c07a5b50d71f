import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctl.pose import (
    acceleration_error,
    bone_length_cv,
    bone_lengths,
    mpjpe,
    project,
    puppet,
    reprojection_rmse,
    walker,
    zed2,
)


def test_puppet_lengths():
    p = puppet(1.7)
    assert p.trunk == pytest.approx(0.4896)
    assert p.thigh + p.shank == pytest.approx(0.491 * 1.7)
    with pytest.raises(ValueError):
        puppet(0.0)


def test_walker_ground_truth():
    w = walker(210, seed=3)
    p = puppet()
    L = np.asarray(bone_lengths(w.joints))
    np.testing.assert_allclose(L.std(0), 0, atol=1e-12)  # a rigid-length puppet
    np.testing.assert_allclose(L[0, 1], p.thigh)
    z = w.joints[:, 8, 2]
    assert z[0] == pytest.approx(5.0) and z[-1] == pytest.approx(4.0)
    assert np.all(np.linalg.norm(w.heading, axis=-1) == pytest.approx(1.0))
    vel = np.linalg.norm(np.diff(w.joints[:, 8, [0, 2]], axis=0), axis=-1) * w.fps
    assert np.median(vel) == pytest.approx(1.3, rel=0.01)
    missing = (w.conf_left == 0) | (w.conf_right == 0)
    assert 0 < missing.sum() and np.all(w.uv_left[w.conf_left == 0] == 0)
    cl, _ = project(zed2(), w.joints)
    np.testing.assert_allclose(w.clean_left, cl)
    ok = w.conf_left > 0
    resid = (w.uv_left - w.clean_left)[ok & ~np.isin(np.arange(15), [9, 10, 11, 12, 13, 14])[None]]
    assert np.std(resid) == pytest.approx(1.0, rel=0.1)  # the pixel noise


def test_metrics_hand_cases():
    truth = jnp.asarray(walker(40, noise_px=0.0, gaps=0, swaps=0, duplications=0).joints)
    shift = jnp.array([0.03, 0.04, 0.0])
    assert float(mpjpe(truth + shift, truth)) == pytest.approx(0.05)
    assert float(bone_length_cv(truth)) == pytest.approx(0.0, abs=1e-12)
    drift = truth + jnp.arange(40.0)[:, None, None] * shift  # constant velocity: same acceleration
    assert float(acceleration_error(drift, truth)) == pytest.approx(0.0, abs=1e-9)
    bump = truth.at[20].add(shift)  # one frame off by 5 cm: accelerations 1, -2, 1 (x 0.05 x 30^2)
    expected = 0.05 * 900 * 4 / 38  # all 15 joints moved, mean over 38 frames x 15 joints
    assert float(acceleration_error(bump, truth)) == pytest.approx(expected)
    cam = zed2()
    left, right = project(cam, truth)
    assert float(reprojection_rmse(cam, truth, left, right)) == pytest.approx(0.0, abs=1e-9)
    assert float(reprojection_rmse(cam, truth, left + 2.0, right + 2.0)) == pytest.approx(2.0)
    mask = jnp.zeros(truth.shape[:2], bool).at[:, 0].set(True)
    assert float(reprojection_rmse(cam, truth, left.at[:, 1:].add(9.0), right, mask)) == pytest.approx(
        0.0, abs=1e-9
    )
    g = jax.grad(lambda x: mpjpe(x, truth))(truth + shift)
    assert np.all(np.isfinite(g))
    with pytest.raises(ValueError):
        mpjpe(truth, truth[:3])
