"""Dater form of a timed event graph in (max,+): firing times as functions of holding times.

The dual of the counter form: ``d_i(k)`` is the time of the ``k``-th firing (from 0) of transition
``i``. A place from ``a`` to ``b`` with ``m`` tokens and holding time ``tau`` gives
``d_b(k) >= tau + d_a(k - m)``; firing as early as possible, and never before ``t = 0``,

    d(k) = A_0* ((+)_{m >= 1} A_m d(k - m) (+) (+)_{m >= 0} B_m w(k - m) (+) 0)      in (max,+),

with ``A_m`` holding the holding times of the places that carry ``m`` tokens, ``w(k)`` the dates of
the inputs' firings and ``d(k) = w(k) = -inf`` for ``k < 0``. The holding times are entries, so the
dates (and the cycle time read from them) are piecewise linear in them and ``jax.grad`` gives their
subgradients (at a tie, the mean over the tied terms: JAX's rule for ``max``). With integer holding
times, counters and dates describe the same run: ``x_i(t)`` is the number of ``k`` with
``d_i(k) <= t``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._internal.checks import concrete_array
from ._semiring import StarResult, matmul, star
from ._teg import TimedEventGraph

__all__ = ["simulate_daters"]


def simulate_daters(teg: TimedEventGraph, input_dates, holding=None) -> tuple[jax.Array, StarResult]:
    """The dates of the first ``K`` firings of every transition, in one ``lax.scan``.

    Args:
        teg: the graph; its markings must be concrete whole numbers (they are shifts here).
        input_dates: ``(K, m)`` the time of each input's ``k``-th firing (non-decreasing in ``k``).
        holding: ``(P,)`` holding times, real numbers >= 0 (default: the graph's); differentiate with
            respect to this argument.

    Returns:
        ``(d, star)``: ``d (K, n)`` the dates, and the :class:`~jaxctl.minplus.StarResult` of the
        zero-token part, whose status is ``ABSORBING_CIRCUIT`` when a circuit without tokens has a
        positive holding time (the graph deadlocks; the dates are then ``+inf``).

    Raises:
        ValueError: traced or fractional markings, or ``input_dates`` of the wrong shape.
    """
    marks = concrete_array(teg.marking)
    if marks is None or np.any(marks != np.round(marks)):
        raise ValueError("simulate_daters: the markings must be concrete whole numbers (shifts in k)")
    marks = marks.astype(int)
    w = jnp.asarray(input_dates)
    if w.ndim != 2 or w.shape[1] != teg.n_inputs:
        raise ValueError(f"simulate_daters: input_dates must be (K, {teg.n_inputs}), got {w.shape}")
    tau = jnp.asarray(teg.holding if holding is None else holding, w.dtype)
    n, m, D = teg.n_transitions, teg.n_inputs, int(marks.max())
    up, down = np.asarray(teg.upstream), np.asarray(teg.downstream)
    internal = up < n
    A = (
        jnp.full((D + 1, n, n), -jnp.inf, w.dtype)
        .at[marks[internal], down[internal], up[internal]]
        .max(tau[internal])
    )
    B = (
        jnp.full((D + 1, n, m), -jnp.inf, w.dtype)
        .at[marks[~internal], down[~internal], up[~internal] - n]
        .max(tau[~internal])
    )
    closure = star(A[0], "max")
    S = closure.star

    def step(hist, wk):
        xs, ws = hist  # xs: d(k-1) ... d(k-D); ws: w(k-1) ... w(k-D)
        ws = jnp.concatenate([wk[None], ws])[: D + 1]
        rhs = jnp.zeros(n, w.dtype)
        for d in range(1, D + 1):
            rhs = jnp.maximum(rhs, matmul(A[d], xs[d - 1], "max"))
        for d in range(D + 1):
            rhs = jnp.maximum(rhs, matmul(B[d], ws[d], "max"))
        x = matmul(S, rhs, "max")
        return (jnp.concatenate([x[None], xs])[:D], ws[:D]), x

    init = (jnp.full((D, n), -jnp.inf, w.dtype), jnp.full((D, m), -jnp.inf, w.dtype))
    _, d = lax.scan(step, init, w)
    return d, closure
