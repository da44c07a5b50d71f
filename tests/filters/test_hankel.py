"""Tests of the Hankel low-rank filter (LRF, chapter 3 eqs 14-19) against a plain NumPy Cadzow."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cadzow_reference import cadzow_numpy
from helpers import TraceCounter, central_difference
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxctl.filters import LowRankStatus, _hankel, _kernels, hankel, hankel_average, hankel_lowrank


def damped(L, params):
    """Sum of damped sinusoids ``a exp(-d t) cos(f t + p)``: Hankel rank 2 per term."""
    t = np.arange(L)
    return sum(a * np.exp(-d * t) * np.cos(f * t + p) for a, d, f, p in params)


CLEAN = damped(80, [(1.0, 0.01, 0.25, 0.3), (0.6, 0.02, 0.9, 1.0)])  # rank 4
RNG = np.random.default_rng(0)


def snr_db(est, clean):
    return 10 * np.log10(np.sum(clean**2, -1) / np.sum((est - clean) ** 2, -1))


def test_exact_recovery_of_damped_sinusoids():
    out = hankel_lowrank(CLEAN, 12, 4, max_iter=15, tol=1e-12)
    np.testing.assert_allclose(out.x, CLEAN, atol=1e-10)
    assert int(out.status) == LowRankStatus.SUCCESS and bool(out.converged)
    expo = 2.0 * np.exp(-0.05 * np.arange(50))
    np.testing.assert_allclose(hankel_lowrank(expo, 12, 1, max_iter=15).x, expo, atol=1e-10)


@pytest.mark.parametrize("method", ["eigh", "subspace"])
@pytest.mark.parametrize("noise", ["gauss", "cauchy"])
def test_equals_numpy_reference_and_improves_snr(method, noise):
    draw = RNG.standard_normal if noise == "gauss" else RNG.standard_cauchy
    y = CLEAN + 0.05 * draw((6, 80))
    out = hankel_lowrank(y, 12, 4, max_iter=15, tol=0.0, method=method)
    ref = np.stack([cadzow_numpy(v, 12, 4, 15) for v in y])
    np.testing.assert_allclose(out.x, ref, rtol=0, atol=1e-10)
    assert np.all(np.asarray(out.iterations) == 15) and np.all(out.status == LowRankStatus.MAX_ITER)
    gain = np.median(snr_db(np.asarray(out.x), CLEAN) - snr_db(y, CLEAN))
    # measured medians over 3 draws: 9.1-10.5 dB (Gaussian), 6.6-9.8 dB (Cauchy)
    assert gain > 5.0, gain


def test_round_trip_and_hankel_structure():
    x = RNG.standard_normal((3, 20))
    H = hankel(x, 6)
    assert H.shape == (3, 15, 6)
    np.testing.assert_array_equal(H[1, 4, 2], x[1, 6])
    np.testing.assert_allclose(hankel_average(H), x, atol=1e-15)
    G = jnp.moveaxis(_kernels.hankel_gram(jnp.asarray(x.T), 6), -1, 0)  # kernels are batch-last
    np.testing.assert_allclose(G, np.swapaxes(H, -1, -2) @ H, atol=1e-12)


@pytest.mark.parametrize("L, m, r", [(40, 12, 2), (20, 6, 1), (20, 6, 3), (10, 8, 2), (9, 9, 1), (7, 1, 1)])
def test_projection_kernel_equals_dense_truncation_and_averaging(L, m, r):
    # the filter's step: hankel_average(X Q Q^T) as a (2m-1)-tap filter plus edge terms, no X formed
    z = RNG.standard_normal((3, L))
    Q = np.linalg.qr(RNG.standard_normal((3, m, r)))[0]
    dense = hankel_average(hankel(z, m) @ Q @ np.swapaxes(Q, -1, -2))
    fast = _kernels.hankel_project(jnp.asarray(z.T), jnp.asarray(np.moveaxis(Q, 0, -1))).T
    np.testing.assert_allclose(fast, dense, atol=1e-13)
    np.testing.assert_allclose(_kernels.sum_rows(jnp.asarray(z.T)), z.sum(-1), atol=1e-13)


@settings(max_examples=10, deadline=None)
@given(L=st.integers(2, 40), frac=st.floats(0.0, 1.0))
def test_round_trip_property(L, frac):
    m = max(1, int(round(frac * L)))
    x = np.random.default_rng(L).standard_normal(L)
    np.testing.assert_allclose(hankel_average(hankel(x, m)), x, atol=1e-13)


def test_missing_samples_are_filled_by_the_model():
    y = CLEAN.copy()
    mask = np.ones(80, bool)
    mask[[5, 17, 18, 19, 40, 63, 64]] = False
    y[~mask] = np.nan
    out = hankel_lowrank(y, 12, 4, mask=mask, max_iter=400, tol=1e-12)
    assert np.isfinite(out.x).all()
    np.testing.assert_allclose(out.x, CLEAN, atol=1e-6)
    # linear interpolation alone is far worse
    assert np.abs(np.interp(np.arange(80), np.flatnonzero(mask), CLEAN[mask]) - CLEAN).max() > 1e-2


def test_weights_one_is_a_single_ssa_pass():
    y = CLEAN + 0.1 * RNG.standard_normal(80)
    out = hankel_lowrank(y, 12, 4, weights=np.ones(80), max_iter=15, tol=1e-12)
    np.testing.assert_allclose(out.x, cadzow_numpy(y, 12, 4, 1), atol=1e-10)
    assert int(out.iterations) == 2  # the second pass changes nothing


@pytest.mark.parametrize("method", ["eigh", "subspace"])
def test_batch_vmap_jit_eager_agree(method):
    y = CLEAN + 0.1 * RNG.standard_normal((2, 2, 80))
    f = lambda v: hankel_lowrank(v, 12, 4, max_iter=15, tol=1e-8, method=method)  # noqa: E731
    batched = f(y)
    assert batched.x.shape == y.shape and batched.iterations.shape == (2, 2)
    single = [[f(y[i, j]) for j in range(2)] for i in range(2)]
    loop = np.array([[np.asarray(o.x) for o in row] for row in single])
    np.testing.assert_allclose(batched.x, loop, atol=1e-12)
    np.testing.assert_array_equal(batched.iterations, [[int(o.iterations) for o in r] for r in single])
    np.testing.assert_allclose(jax.vmap(jax.vmap(f))(y).x, loop, atol=1e-12)
    np.testing.assert_allclose(jax.jit(f)(y[0, 0]).x, loop[0, 0], atol=1e-12)


def test_grad_matches_central_differences():
    y = damped(16, [(1.0, 0.05, 0.5, 0.2)]) + 0.1 * RNG.standard_normal(16)
    c = RNG.standard_normal(16)

    @jax.jit
    def loss(v):
        return jnp.sum(c * hankel_lowrank(v, 5, 2, max_iter=4, tol=0.0).x)

    g = jax.grad(loss)(jnp.asarray(y))
    np.testing.assert_allclose(g, central_difference(loss, y), rtol=1e-5, atol=1e-7)
    # forward mode agrees with reverse mode
    e = np.zeros(16)
    e[3] = 1.0
    np.testing.assert_allclose(jax.jvp(loss, (y,), (e,))[1], g[3], rtol=1e-10)


def test_grad_is_finite_for_repeated_singular_values():
    # noiseless rank-2 input: the discarded Gram eigenvalues are all zero (repeated)
    y = jnp.asarray(damped(30, [(1.0, 0.02, 0.4, 0.0)]))

    def loss(v, w):
        return jnp.sum(hankel_lowrank(v, 8, 2, weights=w, max_iter=3, method="subspace").x ** 2)

    gy, gw = jax.grad(loss, argnums=(0, 1))(y, jnp.full(30, 0.5))
    assert np.isfinite(np.asarray(gy)).all() and np.isfinite(np.asarray(gw)).all()
    assert np.abs(np.asarray(gy)).max() > 0


@pytest.mark.parametrize("method", ["eigh", "subspace"])
def test_second_call_compiles_nothing(method):
    y = CLEAN + 0.1 * RNG.standard_normal(80)
    hankel_lowrank(y, 12, 4, max_iter=15, tol=0.0, method=method)
    before = _hankel._filter._cache_size()
    hankel_lowrank(y + 1.0, 12, 4, max_iter=15, tol=0.0, method=method)
    assert _hankel._filter._cache_size() == before
    counter = TraceCounter(lambda v: hankel_lowrank(v, 12, 4, max_iter=15, tol=0.0, method=method).x)
    jf = jax.jit(counter)
    jf(y)
    jf(2 * y)
    assert counter.count == 1


@pytest.mark.parametrize("method", ["subspace", "eigh"])
def test_float32_in_float32_out_with_float32_accuracy(method):
    y = (CLEAN + 0.05 * RNG.standard_normal((3, 80))).astype(np.float32)
    out = hankel_lowrank(y, 12, 4, max_iter=15, tol=0.0, method=method)
    assert out.x.dtype == jnp.float32 and out.rel_change.dtype == jnp.float32
    assert out.iterations.dtype == jnp.int32 and out.status.dtype == jnp.int32
    ref = np.stack([cadzow_numpy(v, 12, 4, 15) for v in y])  # float64 SVD of the float32 data
    err = np.abs(np.asarray(out.x, np.float64) - ref).max() / np.abs(ref).max()
    # measured 5e-7 (subspace) and 1.7e-6 (eigh): 4-14 float32 eps after 15 iterations
    assert err < 100 * np.finfo(np.float32).eps, err


@pytest.mark.parametrize("rank, chosen, other", [(2, "subspace", "eigh"), (4, "eigh", "subspace")])
def test_auto_method_is_subspace_at_low_rank_and_eigh_above(rank, chosen, other):
    y = CLEAN + 0.05 * RNG.standard_normal((3, 80))
    run = lambda method: np.asarray(hankel_lowrank(y, 12, rank, max_iter=15, tol=0.0, method=method).x)  # noqa: E731
    auto = np.asarray(hankel_lowrank(y, 12, rank, max_iter=15, tol=0.0).x)
    np.testing.assert_array_equal(auto, run(chosen))
    assert not np.array_equal(auto, run(other))  # the two methods differ in the last bits
    np.testing.assert_allclose(auto, run(other), atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"window": 0}, "window"),
        ({"window": 81}, "window"),
        ({"rank": 0}, "rank"),
        ({"rank": 13}, "rank"),
        ({"window": 75, "rank": 7}, "rank"),
        ({"max_iter": 0}, "max_iter"),
        ({"tol": -1.0}, "tol"),
        ({"mask": np.ones(79, bool)}, "mask"),
        ({"mask": np.ones(80)}, "boolean"),
        ({"weights": np.ones((2, 80))}, "weights"),
        ({"weights": np.full(80, 2.0)}, r"\[0, 1\]"),
        ({"method": "svd"}, "method"),
    ],
)
def test_bad_inputs_raise(kwargs, match):
    args = {"window": 12, "rank": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        hankel_lowrank(CLEAN, **args)


def test_nonfinite_input_must_be_masked():
    y = CLEAN.copy()
    y[7] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        hankel_lowrank(y, 12, 2)
    mask = np.isfinite(y)
    mask[30] = False  # covering more than the NaN is fine
    assert np.isfinite(hankel_lowrank(y, 12, 4, mask=mask).x).all()
    with pytest.raises(ValueError, match="no observed"):
        hankel_lowrank(np.stack([CLEAN, CLEAN]), 12, 2, mask=np.stack([mask, np.zeros(80, bool)]))
    with pytest.raises(ValueError, match="real"):
        hankel_lowrank(CLEAN + 0j, 12, 2)
