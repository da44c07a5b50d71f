"""Reference and disturbance signals: pytrees that are functions of time.

Every signal is a frozen pytree dataclass whose parameters are arrays, so a batch of signals is one signal
with batched leaves and ``jax.vmap`` over a batch of PRNG keys gives a batch of random scenarios::

    keys = jax.random.split(jax.random.key(0), 1000)
    dist = jax.vmap(lambda k: smooth_random(k, n=2, amplitude=0.5, bandwidth=2.0))(keys)

Calling a signal at a scalar time ``t`` returns an array of shape ``(n,)``. Signals add: ``step(...) +
sine(...)`` is a signal. Times and frequencies are in the plant's time unit (frequencies in rad per unit).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._internal import fastmath as _fastmath
from ._internal.checks import _is_traced
from ._plant import pytree_dataclass

__all__ = [
    "Signal",
    "constant",
    "piecewise_constant",
    "pulse",
    "ramp",
    "random_steps",
    "sine",
    "smooth_random",
    "square",
    "step",
]


def _vec(a) -> jax.Array:
    a = jnp.asarray(a)
    if not jnp.issubdtype(a.dtype, jnp.floating):
        a = a.astype(float)
    return jnp.atleast_1d(a)


class Signal:
    """Base class: ``signal(t) -> (n,)``; signals add with ``+``."""

    def __call__(self, t: jax.Array) -> jax.Array:
        raise NotImplementedError

    def __add__(self, other: Signal) -> Signal:
        return SignalSum(self, other)


@pytree_dataclass
class SignalSum(Signal):
    """The sum of two signals (built by ``a + b``)."""

    first: Signal
    second: Signal

    def __call__(self, t):
        return self.first(t) + self.second(t)


@pytree_dataclass
class Step(Signal):
    """``offset + amplitude * 1[t >= t0]``."""

    t0: jax.Array
    amplitude: jax.Array
    offset: jax.Array

    def __call__(self, t):
        return self.offset + jnp.where(t >= self.t0, self.amplitude, jnp.zeros_like(self.amplitude))


@pytree_dataclass
class Ramp(Signal):
    """``offset + slope * max(t - t0, 0)``."""

    t0: jax.Array
    slope: jax.Array
    offset: jax.Array

    def __call__(self, t):
        return self.offset + self.slope * jnp.maximum(t - self.t0, 0.0)


@pytree_dataclass
class SumOfSines(Signal):
    """``offset + sum_k amplitude[k] * sin(frequency[k] * t + phase[k])`` for ``t >= start``.

    ``amplitude``, ``frequency``, ``phase``: ``(K, n)``; ``offset``: ``(n,)``; only ``offset`` before
    ``start`` (``-inf``: always on).
    """

    amplitude: jax.Array
    frequency: jax.Array
    phase: jax.Array
    offset: jax.Array
    start: jax.Array

    def __call__(self, t):
        s = jnp.sum(self.amplitude * _fastmath.sin(self.frequency * t + self.phase), axis=0)
        return self.offset + jnp.where(t >= self.start, s, jnp.zeros_like(s))


@pytree_dataclass
class Square(Signal):
    """Square wave: ``offset + amplitude`` for a fraction ``duty`` of each ``period``, else ``offset -
    amplitude``; starts at ``t0`` (``offset`` before)."""

    amplitude: jax.Array
    period: jax.Array
    duty: jax.Array
    offset: jax.Array
    t0: jax.Array

    def __call__(self, t):
        phase = jnp.mod(t - self.t0, self.period) / self.period
        wave = jnp.where(phase < self.duty, self.amplitude, -self.amplitude)
        return self.offset + jnp.where(t >= self.t0, wave, jnp.zeros_like(wave))


@pytree_dataclass
class PiecewiseConstant(Signal):
    """``values[i]`` on ``[times[i], times[i+1])``; ``values[0]`` before ``times[0]``.

    ``times``: ``(K,)`` increasing; ``values``: ``(K, n)``.
    """

    times: jax.Array
    values: jax.Array

    def __call__(self, t):
        i = jnp.clip(jnp.searchsorted(self.times, t, side="right") - 1, 0, self.times.shape[0] - 1)
        return self.values[i]


def constant(value) -> Signal:
    """A constant signal ``value`` (shape ``(n,)`` or scalar)."""
    v = _vec(value)
    return Step(jnp.zeros((), v.dtype), jnp.zeros_like(v), v)


def step(t0, amplitude, offset=0.0) -> Signal:
    """Step of ``amplitude`` at time ``t0`` on top of ``offset`` (both broadcast to ``(n,)``)."""
    a = _vec(amplitude)
    return Step(jnp.asarray(t0, a.dtype), a, jnp.broadcast_to(_vec(offset).astype(a.dtype), a.shape))


def ramp(t0, slope, offset=0.0) -> Signal:
    """Ramp of ``slope`` (units per time unit) starting at ``t0``."""
    s = _vec(slope)
    return Ramp(jnp.asarray(t0, s.dtype), s, jnp.broadcast_to(_vec(offset).astype(s.dtype), s.shape))


def pulse(t0, width, amplitude, offset=0.0) -> Signal:
    """Rectangular pulse of ``amplitude`` on ``[t0, t0 + width)``."""
    return step(t0, amplitude, offset) + step(jnp.asarray(t0) + width, -_vec(amplitude))


def sine(amplitude, frequency, phase=0.0, offset=0.0, t0=0.0) -> Signal:
    """``offset + amplitude * sin(frequency * (t - t0) + phase)``; ``frequency`` in rad per time unit."""
    a = _vec(amplitude)
    n = a.shape[-1]

    def row(v):
        return jnp.broadcast_to(_vec(v).astype(a.dtype), (n,))[None, :]

    w = row(frequency)
    t0 = jnp.asarray(t0, a.dtype)
    return SumOfSines(row(a), w, row(phase) - w * t0, row(offset)[0], t0)


def square(amplitude, period, duty=0.5, offset=0.0, t0=0.0) -> Signal:
    """Square wave of ``amplitude`` around ``offset`` with ``period`` and ``duty`` fraction high."""
    a = _vec(amplitude)
    if not _is_traced(period) and not float(period) > 0:
        raise ValueError(f"period must be positive, got {period}")
    return Square(
        a,
        jnp.asarray(period, a.dtype),
        jnp.asarray(duty, a.dtype),
        jnp.broadcast_to(_vec(offset).astype(a.dtype), a.shape),
        jnp.asarray(t0, a.dtype),
    )


def piecewise_constant(times, values) -> Signal:
    """Piecewise-constant signal: ``values[i]`` (``(K, n)`` or ``(K,)``) from ``times[i]`` on."""
    times = jnp.asarray(times, dtype=float)
    values = jnp.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if times.ndim != 1 or values.shape[0] != times.shape[0]:
        raise ValueError(f"times (K,) and values (K, n) disagree: {times.shape} vs {values.shape}")
    return PiecewiseConstant(times, values)


def smooth_random(
    key: jax.Array,
    n: int,
    amplitude=1.0,
    bandwidth=1.0,
    *,
    harmonics: int = 8,
    start=-jnp.inf,
) -> Signal:
    """A smooth random signal bounded by ``amplitude`` (per channel), from a PRNG key.

    A sum of ``harmonics`` sines per channel with frequencies uniform in ``(0, bandwidth]`` (rad per time
    unit), uniform phases and Dirichlet-like random weights that sum to one, so ``|d_i(t)| <=
    amplitude_i`` for every ``t``. ``vmap`` over keys gives a batch of scenarios.

    Args:
        key: PRNG key.
        n: number of channels.
        amplitude: bound per channel, scalar or ``(n,)``.
        bandwidth: highest frequency in rad per time unit.
        harmonics: number of sines per channel (static).
        start: time before which the signal is zero (default: always on, so it is smooth everywhere).
    """
    amp = jnp.broadcast_to(_vec(amplitude), (n,))
    kf, kp, kw = jax.random.split(key, 3)
    shape = (harmonics, n)
    freq = bandwidth * jax.random.uniform(kf, shape, amp.dtype, minval=1e-3, maxval=1.0)
    phase = jax.random.uniform(kp, shape, amp.dtype, maxval=2 * jnp.pi)
    w = jax.random.exponential(kw, shape, amp.dtype)
    w = w / jnp.sum(w, axis=0, keepdims=True)
    zero = jnp.zeros((n,), amp.dtype)
    return SumOfSines(amp * w, freq, phase, zero, jnp.asarray(start, amp.dtype))


def random_steps(key: jax.Array, n: int, t_end, changes: int, amplitude=1.0) -> Signal:
    """Piecewise-constant random signal: ``changes`` switching times uniform in ``[0, t_end)`` with levels
    uniform in ``[-amplitude, amplitude]`` (the level before the first switch is zero)."""
    amp = jnp.broadcast_to(_vec(amplitude), (n,))
    kt, kv = jax.random.split(key)
    times = jnp.sort(jax.random.uniform(kt, (changes,), amp.dtype, maxval=t_end))
    levels = amp * jax.random.uniform(kv, (changes, n), amp.dtype, minval=-1.0, maxval=1.0)
    times = jnp.concatenate([jnp.zeros((1,), amp.dtype), times])
    levels = jnp.concatenate([jnp.zeros((1, n), amp.dtype), levels])
    return PiecewiseConstant(times, levels)
