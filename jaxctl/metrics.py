"""Closed-loop performance metrics on time-major trajectories.

Every metric takes arrays whose axis 0 is time (``(T,)`` or ``(T, n)``, as ``simulate`` returns them), the
sample time ``dt``, and returns one value per channel (shape ``(n,)`` or scalar for ``(T,)`` input).
Integrals are left-rectangle sums ``sum_k f(t_k) dt``, consistent with a zero-order-held input. For a
batch, ``jax.vmap`` any metric over the leading axis; all are jit/vmap/grad friendly.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = [
    "control_effort",
    "high_frequency_energy",
    "iae",
    "ise",
    "isre",
    "itae",
    "overshoot",
    "quadratic_cost",
    "rise_time",
    "settling_time",
    "steady_state_error",
]


def _times(n: int, dt: float, dtype) -> jax.Array:
    return jnp.arange(n, dtype=dtype) * dt


def iae(e: jax.Array, dt: float) -> jax.Array:
    """Integral of absolute error ``int |e| dt``."""
    return jnp.sum(jnp.abs(e), axis=0) * dt


def ise(e: jax.Array, dt: float) -> jax.Array:
    """Integral of squared error ``int e^2 dt``."""
    return jnp.sum(e**2, axis=0) * dt


def itae(e: jax.Array, dt: float, t0: float = 0.0) -> jax.Array:
    """Integral of time-weighted absolute error ``int (t - t0) |e| dt``, ``t_k = k dt``."""
    t = _times(e.shape[0], dt, e.dtype) - t0
    t = t.reshape((-1,) + (1,) * (e.ndim - 1))
    return jnp.sum(jnp.maximum(t, 0.0) * jnp.abs(e), axis=0) * dt


def isre(x: jax.Array, dt: float, blocks=None) -> jax.Array:
    """Integral of the square-root error, seed 002 eq 20: ``sum_i int sqrt(x_i' x_i) dt``.

    Args:
        x: ``(T, n)`` state (deviation) trajectory.
        dt: sample time.
        blocks: subsystem partition of the state indices (a sequence of index sequences); default one
            block holding every state.

    Returns:
        Scalar ISRE.
    """
    if blocks is None:
        blocks = [list(range(x.shape[-1]))]
    total = jnp.zeros((), x.dtype)
    for idx in blocks:
        xi = x[:, jnp.asarray(idx)]
        # sqrt is not differentiable at 0: guard with a where so gradients stay finite.
        sq = jnp.sum(xi**2, axis=-1)
        safe = jnp.where(sq > 0, sq, 1.0)
        total = total + jnp.sum(jnp.where(sq > 0, jnp.sqrt(safe), 0.0)) * dt
    return total


def quadratic_cost(x: jax.Array, u: jax.Array, Q: jax.Array, R: jax.Array) -> jax.Array:
    """Quadratic cost of seed 002 eq 21: ``sum_k x_k' Q x_k + u_k' R u_k`` (a sum, not an integral).

    ``x (T, n_x)``, ``u (T, n_u)``, ``Q (n_x, n_x)``, ``R (n_u, n_u)``; for subsystems pass the
    block-diagonal Q and R.
    """
    return jnp.einsum("ti,ij,tj->", x, Q, x) + jnp.einsum("ti,ij,tj->", u, R, u)


def control_effort(u: jax.Array, dt: float) -> jax.Array:
    """Control energy ``int u^2 dt`` per channel."""
    return ise(u, dt)


def high_frequency_energy(u: jax.Array, dt: float, cutoff: float) -> jax.Array:
    """Energy of ``u`` above the angular frequency ``cutoff`` (rad per time unit), per channel.

    Computed from the discrete Fourier transform by Parseval, ``(dt / T) sum_{|w_k| > cutoff} |U_k|^2``,
    so that with ``cutoff = 0`` (and the mean removed) it equals ``int (u - mean u)^2 dt``. The mean is
    removed first. Used as the oscillation index for the MRAC claims (chattering shows up here and not in
    the slow part of the control signal).
    """
    n = u.shape[0]
    uc = u - jnp.mean(u, axis=0)
    U = jnp.fft.fft(uc, axis=0)
    w = 2 * jnp.pi * jnp.fft.fftfreq(n, d=dt)
    mask = (jnp.abs(w) > cutoff).astype(u.dtype).reshape((-1,) + (1,) * (u.ndim - 1))
    return jnp.sum(mask * jnp.abs(U) ** 2, axis=0) * dt / n


def steady_state_error(e: jax.Array, fraction: float = 0.1) -> jax.Array:
    """Mean absolute error over the last ``fraction`` of the samples (at least one sample)."""
    k = max(1, int(round(fraction * e.shape[0])))
    return jnp.mean(jnp.abs(e[-k:]), axis=0)


def _step_frame(y, initial, final):
    y0 = y[0] if initial is None else jnp.asarray(initial, y.dtype)
    yf = y[-1] if final is None else jnp.asarray(final, y.dtype)
    span = yf - y0
    safe = jnp.where(span != 0, span, 1.0)
    return (y - y0) / safe, span


def _first_index(mask: jax.Array) -> jax.Array:
    """Index of the first True along axis 0 (``T`` where there is none)."""
    n = mask.shape[0]
    return jnp.where(jnp.any(mask, axis=0), jnp.argmax(mask, axis=0), n)


def rise_time(y, dt, *, initial=None, final=None, low=0.1, high=0.9) -> jax.Array:
    """Time from ``low`` to ``high`` fraction of the step from ``initial`` (default ``y[0]``) to
    ``final`` (default ``y[-1]``); ``inf`` if the response never gets there."""
    z, _ = _step_frame(y, initial, final)
    i_lo = _first_index(z >= low)
    i_hi = _first_index(z >= high)
    never = i_hi >= y.shape[0]
    return jnp.where(never, jnp.inf, (i_hi - i_lo).astype(y.dtype) * dt)


def settling_time(y, dt, *, initial=None, final=None, tolerance=0.02) -> jax.Array:
    """First time after which ``|y - final|`` stays within ``tolerance`` of the step size; ``inf`` if
    the last sample is still outside."""
    z, _ = _step_frame(y, initial, final)
    outside = jnp.abs(z - 1.0) > tolerance
    n = y.shape[0]
    last_outside = n - 1 - _first_index(outside[::-1])
    t = (last_outside + 1).astype(y.dtype) * dt
    return jnp.where(outside[-1], jnp.inf, jnp.where(jnp.any(outside, axis=0), t, 0.0))


def overshoot(y, *, initial=None, final=None) -> jax.Array:
    """Peak overshoot in percent of the step size (0 when the response never passes ``final``)."""
    z, _ = _step_frame(y, initial, final)
    return 100.0 * jnp.maximum(jnp.max(z, axis=0) - 1.0, 0.0)
