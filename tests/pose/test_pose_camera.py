import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import TraceCounter, central_difference

from jaxctl.pose import StereoCamera, focal_from_fov, project, triangulate, zed2


def small_cam():
    f64 = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731
    return StereoCamera(f64(500.0), f64(0.1), f64(0.0), f64(0.0), 640, 480)


def test_zed2_focal_from_fov():
    cam = zed2()
    assert float(cam.f) == pytest.approx(960 / np.tan(np.pi / 3))
    assert float(cam.f) == pytest.approx(554.2563, abs=1e-4)
    assert (cam.width, cam.height, float(cam.baseline)) == (1920, 1080, 0.12)
    assert focal_from_fov(1000, 90.0) == pytest.approx(500.0)
    with pytest.raises(ValueError):
        focal_from_fov(1000, 180.0)
    with pytest.raises(ValueError):
        zed2(baseline=0.0)


def test_hand_case_eqs_1_2():
    cam = small_cam()
    left, right = project(cam, jnp.array([1.0, 0.5, 5.0]))
    np.testing.assert_allclose(left, [100.0, 50.0])  # f x / z, f y / z
    np.testing.assert_allclose(right, [90.0, 50.0])  # f (x - B) / z
    # eq. 1: parallax 10 px -> z = f B / d = 5
    np.testing.assert_allclose(triangulate(cam, left, right), [1.0, 0.5, 5.0])


def test_roundtrip_and_numpy_reference():
    cam = zed2()
    rng = np.random.default_rng(0)
    pts = np.stack([rng.uniform(-3, 3, 50), rng.uniform(-1, 1, 50), rng.uniform(2, 8, 50)], -1)
    left, right = project(cam, pts)
    f, B, cu, cv = 960 / np.tan(np.pi / 3), 0.12, 959.5, 539.5
    np.testing.assert_allclose(left[:, 0], cu + f * pts[:, 0] / pts[:, 2])
    np.testing.assert_allclose(right[:, 0], cu + f * (pts[:, 0] - B) / pts[:, 2])
    np.testing.assert_allclose(left[:, 1], cv + f * pts[:, 1] / pts[:, 2])
    np.testing.assert_allclose(triangulate(cam, left, right), pts, rtol=1e-12)


def test_jit_vmap_grad():
    cam = zed2()
    uvl, uvr = jnp.array([1000.0, 500.0]), jnp.array([985.0, 500.0])
    np.testing.assert_allclose(jax.jit(triangulate)(cam, uvl, uvr), triangulate(cam, uvl, uvr))
    cams = jax.tree_util.tree_map(lambda a: jnp.stack([a, 1.1 * a]), cam)
    batched = jax.vmap(triangulate, (0, None, None))(cams, uvl, uvr)
    for k, scale in enumerate((1.0, 1.1)):
        c = jax.tree_util.tree_map(lambda a, scale=scale: scale * a, cam)
        np.testing.assert_allclose(batched[k], triangulate(c, uvl, uvr))
    g = jax.grad(lambda u: triangulate(cam, u[:2], u[2:])[2])(jnp.concatenate([uvl, uvr]))
    fd = central_difference(lambda u: triangulate(cam, u[:2], u[2:])[2], np.concatenate([uvl, uvr]))
    np.testing.assert_allclose(g, fd, rtol=1e-6)
    gf = jax.grad(lambda f: project(cam.replace(f=f), jnp.array([0.5, 0.1, 4.0]))[1][0])(cam.f)
    assert float(gf) == pytest.approx((0.5 - 0.12) / 4.0)


def test_no_recompile_for_new_camera_values():
    counter = TraceCounter(triangulate)
    fn = jax.jit(counter)
    uvl, uvr = jnp.array([1000.0, 500.0]), jnp.array([985.0, 500.0])
    fn(zed2(), uvl, uvr)
    fn(zed2(baseline=0.2, fov_deg=100.0), uvl, uvr)
    assert counter.count == 1


def test_float32_and_errors():
    cam = zed2()
    out = triangulate(cam, jnp.array([1000.0, 500.0], jnp.float32), jnp.array([985.0, 500.0], jnp.float32))
    assert out.dtype == jnp.float32
    with pytest.raises(ValueError, match="end in 2"):
        triangulate(cam, jnp.zeros(3), jnp.zeros(3))
    with pytest.raises(ValueError, match="end in 3"):
        project(cam, jnp.zeros(2))
