"""Masks, weights and missing-sample filling of the low-rank filters (checked before tracing)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._internal.checks import concrete_array as concrete

__all__ = ["fill_missing", "mask_and_weights"]


def _broadcast(a, shape, name: str) -> jax.Array:
    a = jnp.asarray(a)
    try:
        out = np.broadcast_shapes(a.shape, shape)
    except ValueError:
        out = None
    if out != tuple(shape):
        raise ValueError(f"{name} of shape {a.shape} does not broadcast to the input shape {shape}")
    return jnp.broadcast_to(a, shape)


def mask_and_weights(x: jax.Array, mask, weights, series_axes: int = 1):
    """Check ``mask``/``weights`` against ``x`` and return ``(mask, w)`` (``None`` when not given).

    ``w`` is the per-sample reinsertion weight: ``weights`` (default 1) where ``mask`` is true and 0
    where it is false. Non-finite ``x`` must be covered by ``mask == False`` (checked when concrete).
    ``series_axes`` is the number of trailing axes that make up one series.
    """
    if mask is not None:
        mask = _broadcast(mask, x.shape, "mask")
        if mask.dtype != bool:
            raise ValueError(f"mask must be boolean (True = observed), got dtype {mask.dtype}")
    if weights is not None:
        weights = _broadcast(weights, x.shape, "weights")
        if not jnp.issubdtype(weights.dtype, jnp.floating):
            weights = weights.astype(x.dtype)
        if weights.dtype != x.dtype:
            raise ValueError(f"weights dtype {weights.dtype} differs from the input dtype {x.dtype}")
        wc = concrete(weights)
        if wc is not None and not (np.all(np.isfinite(wc)) and np.all((wc >= 0) & (wc <= 1))):
            raise ValueError("weights must be finite and in [0, 1]")
    xc, mc = concrete(x), None if mask is None else concrete(mask)
    if xc is not None and (mask is None or mc is not None):
        bad = ~np.isfinite(xc) if mc is None else ~np.isfinite(xc) & mc
        if bad.any():
            where = tuple(int(i[0]) for i in np.nonzero(bad))
            raise ValueError(
                f"x has {int(bad.sum())} non-finite sample(s) not covered by mask (first at index "
                f"{where}); pass mask=jnp.isfinite(x) to treat them as missing"
            )
        if mc is not None:
            axes = tuple(range(mc.ndim - series_axes, mc.ndim))
            empty = ~mc.any(axis=axes)
            if empty.any():
                raise ValueError(f"{int(empty.sum())} series have no observed sample (mask all False)")
    if mask is None and weights is None:
        return None, None
    w = jnp.ones(x.shape, x.dtype) if weights is None else weights
    if mask is not None:
        w = jnp.where(mask, w, jnp.zeros((), x.dtype))
    return mask, w


def fill_missing(x: jax.Array, mask: jax.Array) -> jax.Array:
    """Linear interpolation of the samples where ``mask`` is false along the last axis, ends held.

    This is the missing-value completion of the case study (chapter 3, eq. 4) and the starting point of
    the masked low-rank iteration. ``x, mask (..., L)``; differentiable in the observed samples.
    """
    L = x.shape[-1]
    t = jnp.arange(L, dtype=jnp.int32)
    x0 = jnp.where(mask, x, jnp.zeros((), x.dtype))
    prev = jax.lax.cummax(jnp.where(mask, t, -1), axis=x.ndim - 1)
    nxt = jax.lax.cummin(jnp.where(mask, t, L), axis=x.ndim - 1, reverse=True)
    xp = jnp.take_along_axis(x0, jnp.clip(prev, 0, L - 1), -1)
    xn = jnp.take_along_axis(x0, jnp.clip(nxt, 0, L - 1), -1)
    span = jnp.where(nxt > prev, nxt - prev, 1).astype(x.dtype)
    frac = (t - prev).astype(x.dtype) / span
    mid = xp + frac * (xn - xp)
    filled = jnp.where(prev < 0, xn, jnp.where(nxt >= L, xp, mid))
    return jnp.where(mask, x0, filled)
