"""Tests of the batch-last orthogonal iteration that finds the Hankel filter's dominant subspace."""

import jax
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
    Q, steps, done = _projector.subspace_iteration_last(jnp.asarray(G), jnp.asarray(Q0), 100)
    np.testing.assert_allclose(projector(np.asarray(Q)), projector(exact), atol=1e-13)
    np.testing.assert_allclose(
        np.einsum("irb,isb->brs", Q, Q), np.broadcast_to(np.eye(r), (2, r, r)), atol=1e-14
    )
    assert 1 < int(steps) < 100 and bool(np.all(done))
    # same subspace as LAPACK
    np.testing.assert_allclose(
        projector(np.asarray(_projector.eigh_subspace_last(jnp.asarray(G), r))), projector(exact), atol=1e-13
    )


def test_stops_at_the_rounding_floor_when_lambda1_over_lambdar_is_large():
    # lambda_1 / lambda_2 = 1e6: the per-step rounding of the second direction (~eps * 1e6) stays above
    # the 100 eps move tolerance, so only the stagnation rule ends the loop before max_iter
    lam = np.array([1e8, 1e2, 1.0, 0.5, 0.2, 0.1])
    G, V = spd_batch([lam, lam])
    exact = np.moveaxis(V[..., :2], 0, -1)
    Q, steps, _ = _projector.subspace_iteration_last(jnp.asarray(G), jnp.asarray(exact), 500)
    assert int(steps) < 50, int(steps)
    np.testing.assert_allclose(projector(np.asarray(Q)), projector(exact), atol=1e-8)


def test_stops_when_the_predicted_error_is_below_tolerance():
    # rho = lambda_3 / lambda_2 = 0.01 and a start 1e-3 off: the error after k products is ~1e-3 * 0.01^k,
    # below 100 eps after 6; predicting it from the last two moves saves the step that would confirm it
    lam = np.array([100.0, 50.0, 0.5, 0.4, 0.3, 0.1])
    G, V = spd_batch([lam, lam], seed=2)
    exact = np.moveaxis(V[..., :2], 0, -1)
    Q0 = exact + 1e-3 * np.moveaxis(V[..., 2:4], 0, -1)
    Q, steps, done = _projector.subspace_iteration_last(jnp.asarray(G), jnp.asarray(Q0), 100)
    assert int(steps) == 6 and bool(np.all(done)), int(steps)
    np.testing.assert_allclose(projector(np.asarray(Q)), projector(exact), atol=1e-14)


def test_slow_series_are_handed_to_lapack():
    # one series with lambda_3 / lambda_2 = 0.999 among fast ones: the batch stops waiting for it after a
    # few products, and LAPACK gives its subspace
    fast, slow = np.array([9.0, 5.0, 1.0, 0.5, 0.2]), np.array([9.0, 5.0, 4.995, 0.5, 0.2])
    G, V = spd_batch([fast, slow, fast, fast], seed=3)
    exact = np.moveaxis(V[..., :2], 0, -1)
    rng = np.random.default_rng(4)
    Q0 = np.moveaxis(
        np.linalg.qr(np.moveaxis(exact, -1, 0) + 0.01 * rng.standard_normal((4, 5, 2)))[0], 0, -1
    )
    G, Q0 = jnp.asarray(G), jnp.asarray(Q0)
    it = _projector.subspace_iteration_last(G, Q0, 100, spare=1)
    assert int(it.steps) < 20 and np.asarray(it.done).tolist() == [True, False, True, True]
    Q = _projector.finish_by_eigh(G, it.Q, it.done, spare=1)
    np.testing.assert_allclose(projector(np.asarray(Q)), projector(exact), atol=1e-12)
    # without a spare the loop runs to max_iter and the slow series is still off
    it0 = _projector.subspace_iteration_last(G, Q0, 100)
    assert int(it0.steps) == 100 and not bool(it0.done[1])
    assert np.abs(projector(np.asarray(it0.Q))[1] - projector(exact)[1]).max() > 1e-6
    # the filter's path (spare chosen from the batch size) agrees, and jit == eager
    top = _projector.top_subspace_last
    np.testing.assert_allclose(projector(np.asarray(top(G, Q0))), projector(exact), atol=1e-12)
    np.testing.assert_allclose(np.asarray(jax.jit(top)(G, Q0)), np.asarray(top(G, Q0)), atol=1e-14)


def test_spare_grows_with_batch_and_rank():
    assert (
        _projector._spare(1, 2) == 1 and _projector._spare(1000, 2) == 32 and _projector._spare(1000, 6) == 94
    )
