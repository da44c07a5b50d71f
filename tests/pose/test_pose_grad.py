"""Implicit derivatives of the puppet fits (through jaxctl.solvers.levenberg_marquardt) vs central
differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import directional_difference

from jaxctl.pose import fit_body, fit_limbs, puppet, walker, zed2

CAM = zed2()


def _frames(noise_px, seed=3, frames=(2, 3)):
    w = walker(30, CAM, noise_px=noise_px, gaps=0, swaps=0, duplications=0, seed=seed)
    sel = list(frames)
    return jnp.asarray(w.uv_left[sel]), jnp.asarray(w.uv_right[sel]), w.joints[sel]


def test_body_fit_gradient_in_pixels_camera_and_lengths():
    ul, ur, _ = _frames(1.0)
    rng = np.random.default_rng(1)
    weights = jnp.asarray(rng.normal(size=(2, 6, 3)))

    p = puppet()

    def f(ul, focal=CAM.f, trunk=p.trunk):
        fit = fit_body(CAM.replace(f=focal), ul, ur, p._replace(trunk=trunk), max_iter=200)
        return jnp.sum(weights * fit.points)

    gu, gf, gt = jax.grad(f, (0, 1, 2))(ul, CAM.f, jnp.asarray(p.trunk))  # one compilation
    d = rng.normal(size=ul.shape)
    assert float(jnp.sum(gu * d)) == pytest.approx(directional_difference(f, ul, d, 1e-3), rel=1e-5)
    fd = directional_difference(lambda fl: f(ul, focal=fl), CAM.f, 1.0, 1e-2)
    assert float(gf) == pytest.approx(fd, rel=1e-5)
    fd = directional_difference(lambda t: f(ul, trunk=t), p.trunk, 1.0, 1e-5)
    assert float(gt) == pytest.approx(fd, rel=1e-5)


def test_limb_fit_gradient_in_pixels_and_roots():
    """Noiseless, bent limbs: the fits are exact, so finite differences are clean."""
    ul, ur, joints = _frames(0.0)
    roots = jnp.asarray(joints[:, [2, 5, 9, 12]])
    rng = np.random.default_rng(2)
    weights = jnp.asarray(rng.normal(size=(2, 4, 2, 3)))

    def f(ul, roots):
        return jnp.sum(weights * fit_limbs(CAM, ul, ur, roots, max_iter=200).points)

    gu, gr = jax.grad(f, (0, 1))(ul, roots)
    assert np.isfinite(gu).all() and np.isfinite(gr).all()
    d = rng.normal(size=ul.shape)
    assert float(jnp.sum(gu * d)) == pytest.approx(
        directional_difference(lambda u: f(u, roots), ul, d, 1e-3), rel=1e-4
    )
    dr = rng.normal(size=roots.shape) * 1e-2
    fd = directional_difference(lambda r: f(ul, r), roots, dr, 1e-3)
    assert float(jnp.sum(gr * dr)) == pytest.approx(fd, rel=1e-4)


def test_fit_cost_gradient_in_limb_length_is_the_envelope():
    """d(min cost)/d(thigh) by the implicit solution equals finite differences (length calibration)."""
    ul, ur, joints = _frames(1.0)
    roots = jnp.asarray(joints[:, [2, 5, 9, 12]])
    p = puppet()

    def cost(thigh):
        return jnp.sum(fit_limbs(CAM, ul, ur, roots, p._replace(thigh=thigh), max_iter=300).cost)

    g = jax.grad(cost)(jnp.asarray(p.thigh))
    assert float(g) == pytest.approx(directional_difference(cost, p.thigh, 1.0, 1e-6), rel=1e-4)
