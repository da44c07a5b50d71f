"""Tests of the spatial AR model filter (SARF, chapter 3 eqs 20-21) against a dense NumPy reference."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference

from jaxctl.filters import sarf, spatial_matrix

RNG = np.random.default_rng(1)
T, J, D = 10, 5, 3


def sarf_numpy(poses, window, rank, iters):
    """Dense reference: eq. 21 matrix per window, SVD truncation, mean of copies, mean over windows."""
    x = np.array(poses, float)
    n_t = x.shape[0]
    keep = 1 - np.eye(J)
    for _ in range(iters):
        acc, cnt = np.zeros_like(x), np.zeros(n_t)
        for w in range(n_t - window + 1):
            S = np.asarray(spatial_matrix(x[w : w + window]))
            U, s, Vt = np.linalg.svd(S, full_matrices=False)
            Sr = ((U[:, :rank] * s[:rank]) @ Vt[:rank]).reshape(window, J, J, D)
            acc[w : w + window] += (Sr * keep[:, :, None]).sum(1) / (J - 1)
            cnt[w : w + window] += 1
        x = acc / cnt[:, None, None]
    return x


def low_rank_poses(n_t=T, noise=0.0):
    """Poses from 2 spatial modes plus a mean pose, with optional Gaussian noise."""
    t = np.arange(n_t)[:, None, None]
    base, m1, m2 = RNG.standard_normal((3, J, D))
    return base + np.sin(0.3 * t) * m1 + np.cos(0.2 * t) * m2 + noise * RNG.standard_normal((n_t, J, D))


def test_spatial_matrix_is_eq21():
    poses = RNG.standard_normal((3, J, D))
    S = np.asarray(spatial_matrix(poses))
    assert S.shape == (3 * J, J * D)
    for p in range(3):
        for j in range(J):
            row = S[p * J + j].reshape(J, D)
            np.testing.assert_array_equal(row[j], 0.0)
            np.testing.assert_array_equal(np.delete(row, j, 0), np.delete(poses[p], j, 0))


def test_equals_dense_reference():
    poses = low_rank_poses(noise=0.1)
    out = sarf(poses, window=4, rank=6, max_iter=5, tol=0.0)
    np.testing.assert_allclose(out.x, sarf_numpy(poses, 4, 6, 5), atol=1e-10)
    out = sarf(poses, window=4, rank=6, max_iter=5, tol=0.0, method="subspace")
    np.testing.assert_allclose(out.x, sarf_numpy(poses, 4, 6, 5), atol=1e-9)


def test_full_rank_is_identity_and_noise_is_reduced():
    poses = low_rank_poses(noise=0.0)
    np.testing.assert_allclose(sarf(poses, window=4, rank=J * D, max_iter=2).x, poses, atol=1e-10)
    # a slowly moving pose: each window's matrix is near rank J + 1 (the study: 15 joints, rank 16)
    t = np.arange(30)[:, None, None]
    base, mode = RNG.standard_normal((2, J, D))
    clean = base + 0.2 * np.sin(0.05 * t) * mode
    noisy = clean + 0.05 * RNG.standard_normal(clean.shape)
    out = sarf(noisy, window=7, rank=J + 1, max_iter=15, tol=0.0)
    before, after = np.linalg.norm(noisy - clean), np.linalg.norm(np.asarray(out.x) - clean)
    assert after < 0.8 * before, (before, after)  # measured: 0.97 -> 0.67


def test_batch_equals_loop_and_grad():
    poses = np.stack([low_rank_poses(noise=0.1) for _ in range(2)])
    f = lambda p: sarf(p, window=4, rank=6, max_iter=3, tol=0.0).x  # noqa: E731
    np.testing.assert_allclose(f(poses), np.stack([f(p) for p in poses]), atol=1e-12)
    c = RNG.standard_normal(poses[0].shape)
    loss = jax.jit(lambda p: jnp.sum(c * f(p)))
    g = np.asarray(jax.grad(loss)(jnp.asarray(poses[0])))
    assert np.isfinite(g).all()
    # finite differences in the coordinates of the first joint of the first frame (FD is slow)
    base = poses[0].ravel()

    def partial_loss(head):
        return loss(np.concatenate([head, base[3:]]).reshape(poses[0].shape))

    np.testing.assert_allclose(
        g.ravel()[:3], central_difference(partial_loss, base[:3]), rtol=1e-5, atol=1e-7
    )


@pytest.mark.parametrize(
    "poses, kwargs, match",
    [
        (np.zeros((10, 5)), {}, "dimension"),
        (np.zeros((10, 1, 3)), {}, "2 joints"),
        (np.zeros((10, 5, 3)), {"window": 11}, "window"),
        (np.zeros((10, 5, 3)), {"window": 4, "rank": 16}, "rank"),
        (np.zeros((10, 5, 3)), {"window": 2, "rank": 11}, "rank"),
        (np.zeros((10, 5, 3)), {"window": 4, "rank": 2, "mask": np.ones((10, 5), bool)}, "mask"),
        (np.full((10, 5, 3), np.nan), {"window": 4, "rank": 2}, "non-finite"),
    ],
)
def test_bad_inputs_raise(poses, kwargs, match):
    with pytest.raises(ValueError, match=match):
        sarf(poses, **kwargs)
