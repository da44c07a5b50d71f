"""Static state (or output) feedback ``u = -K (y - y_ref) + N r + u_ff``."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._controller import Controller

__all__ = ["StateFeedbackState", "state_feedback"]


class StateFeedbackState(NamedTuple):
    """Stateless controller: only a sample counter (int32)."""

    count: jax.Array


def state_feedback(K, N=None, u_offset=None) -> Controller:
    """Static feedback ``u = -K y + N r + u_offset``.

    With ``y = x`` (full state measured) and ``K`` from :func:`jaxctl.lqr` this is the LQR regulator.

    Args:
        K: ``(n_u, n_y)`` feedback gain.
        N: ``(n_u, n_r)`` reference feed-forward gain (default: none, ``r`` ignored).
        u_offset: ``(n_u,)`` constant input (e.g. the equilibrium input), default zero.

    Returns:
        A :class:`~jaxctl.Controller`.
    """
    K = jnp.atleast_2d(jnp.asarray(K))
    if K.ndim != 2:
        raise ValueError(f"K must be (n_u, n_y), got shape {K.shape}")
    if N is not None:
        N = jnp.atleast_2d(jnp.asarray(N))
        if N.shape[0] != K.shape[0]:
            raise ValueError(f"N must have {K.shape[0]} rows like K, got shape {N.shape}")
    if u_offset is not None:
        u_offset = jnp.broadcast_to(jnp.asarray(u_offset), (K.shape[0],))

    def init(y0, r0):
        return StateFeedbackState(jnp.zeros((), jnp.int32))

    def step(state, y, r, t):
        u = -K @ y
        if N is not None:
            u = u + N @ r
        if u_offset is not None:
            u = u + u_offset
        return u, StateFeedbackState(state.count + 1)

    return Controller(init, step)
