"""Signals: values against NumPy formulas, bounds of random signals, batching over keys."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctl import signals

T = np.linspace(-1.0, 10.0, 111)


def values(sig):
    return np.asarray(jax.vmap(sig)(jnp.asarray(T)))


def test_deterministic_signals():
    np.testing.assert_allclose(
        values(signals.step(2.0, [1.0, -3.0], 0.5)), np.where(T[:, None] >= 2.0, [1.5, -2.5], 0.5)
    )
    np.testing.assert_allclose(values(signals.ramp(1.0, 2.0))[:, 0], 2.0 * np.maximum(T - 1.0, 0))
    np.testing.assert_allclose(
        values(signals.pulse(1.0, 2.0, 4.0))[:, 0], np.where((T >= 1.0) & (T < 3.0), 4.0, 0.0)
    )
    np.testing.assert_allclose(
        values(signals.sine(2.0, 3.0, 0.5, 1.0))[:, 0],
        np.where(T >= 0, 1.0 + 2.0 * np.sin(3.0 * T + 0.5), 1.0),
        atol=1e-12,
    )
    sq = values(signals.square(1.0, 2.0, duty=0.25))[:, 0]
    phase = np.mod(T, 2.0) / 2.0
    np.testing.assert_allclose(sq, np.where(T >= 0, np.where(phase < 0.25, 1.0, -1.0), 0.0))
    pc = values(signals.piecewise_constant([0.0, 2.0, 5.0], [1.0, -1.0, 3.0]))[:, 0]
    np.testing.assert_allclose(pc, np.where(T < 2.0, 1.0, np.where(T < 5.0, -1.0, 3.0)))
    np.testing.assert_allclose(values(signals.constant([1.0, 2.0])), np.tile([1.0, 2.0], (111, 1)))


def test_sum_of_signals():
    s = signals.step(0.0, 1.0) + signals.ramp(0.0, 1.0)
    np.testing.assert_allclose(values(s)[:, 0], np.where(T >= 0, 1.0 + T, 0.0))


def test_smooth_random_bounded_batched_and_reproducible():
    keys = jax.random.split(jax.random.key(3), 64)
    make = jax.jit(jax.vmap(lambda k: signals.smooth_random(k, 2, [0.5, 2.0], bandwidth=4.0)))
    batch = make(keys)
    v = np.asarray(jax.vmap(lambda s: jax.vmap(s)(jnp.asarray(T)))(batch))
    assert v.shape == (64, 111, 2)
    assert np.all(np.abs(v[..., 0]) <= 0.5 + 1e-12) and np.all(np.abs(v[..., 1]) <= 2.0 + 1e-12)
    assert np.max(np.abs(v[..., 1])) > 1.0  # not trivially small
    assert np.std(v[:, -1, 0]) > 0.05  # scenarios differ
    one = signals.smooth_random(keys[5], 2, [0.5, 2.0], bandwidth=4.0)
    np.testing.assert_allclose(values(one), v[5], atol=1e-12)
    # Smooth: the slope is bounded by amplitude * bandwidth.
    dv = np.diff(v[..., 1], axis=1) / np.diff(T)[None, :]
    assert np.max(np.abs(dv)) <= 2.0 * 4.0 + 1e-9


def test_random_steps():
    sig = signals.random_steps(jax.random.key(0), 1, 10.0, changes=4, amplitude=2.0)
    v = values(sig)[:, 0]
    assert np.all(np.abs(v) <= 2.0) and v[0] == 0.0
    assert len(np.unique(v)) == 5


def test_bad_arguments():
    with pytest.raises(ValueError, match="period"):
        signals.square(1.0, 0.0)
    with pytest.raises(ValueError, match="disagree"):
        signals.piecewise_constant([0.0, 1.0], [1.0, 2.0, 3.0])
