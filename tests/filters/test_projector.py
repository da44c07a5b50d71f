"""Tests of the batch-last orthogonal iteration that finds the Hankel filter's dominant subspace."""

import jax.numpy as jnp
import numpy as np
import pytest

from jaxctl.filters import _projector


def spd_batch(spectra, seed=0):
    """``G (m, m, B)`` batch-last with the given eigenvalues per series and random eigenvectors."""
    rng = np.random.default_rng(seed)
    B, m = len(spectra), len(spectra[0])
    V = np.linalg.qr(rng.standard_normal((B, m, m)))[0]
    G = V @ (np.asarray(spectra)[:, :, None] * np.swapaxes(V, -1, -2))
    return np.moveaxis((G + np.swapaxes(G, -1, -2)) / 2, 0, -1), V


def projector(Q):
    return np.einsum("irb,jrb->bij", Q, Q)


@pytest.mark.parametrize("r", [1, 2, 3])
def test_warm_started_iteration_finds_the_eigh_subspace(r):
    lam = np.array([90.0, 60.0, 40.0, 3.0, 2.0, 1.0, 0.5, 0.1])
    G, V = spd_batch([lam, 1.5 * lam])
    exact = np.moveaxis(V[..., :r], 0, -1)  # lam is sorted descending
    rng = np.random.default_rng(1)
    Q0 = np.moveaxis(np.linalg.qr(np.moveaxis(exact, -1, 0) + 0.1 * rng.standard_normal((2, 8, r)))[0], 0, -1)
    Q, steps = _projector.subspace_iteration_last(jnp.asarray(G), jnp.asarray(Q0), 100)
    np.testing.assert_allclose(projector(np.asarray(Q)), projector(exact), atol=1e-13)
    np.testing.assert_allclose(
        np.einsum("irb,isb->brs", Q, Q), np.broadcast_to(np.eye(r), (2, r, r)), atol=1e-14
    )
    assert 1 < int(steps) < 100
    # same subspace as LAPACK
    np.testing.assert_allclose(
        projector(np.asarray(_projector.eigh_subspace_last(jnp.asarray(G), r))), projector(exact), atol=1e-13
    )


def test_stops_at_the_rounding_floor_when_lambda1_over_lambdar_is_large():
    # lambda_1 / lambda_2 = 1e6: the per-step rounding of the second direction (~eps * 1e6) stays above
    # the 100 eps move tolerance, so only the stagnation rule ends the loop before max_steps
    lam = np.array([1e8, 1e2, 1.0, 0.5, 0.2, 0.1])
    G, V = spd_batch([lam, lam])
    exact = np.moveaxis(V[..., :2], 0, -1)
    Q, steps = _projector.subspace_iteration_last(jnp.asarray(G), jnp.asarray(exact), 500)
    assert int(steps) < 50, int(steps)
    np.testing.assert_allclose(projector(np.asarray(Q)), projector(exact), atol=1e-8)
