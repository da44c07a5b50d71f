"""Driver of the structured low-rank approximation iterations (Cadzow 1988 and its data-weighted form).

One driver owns the loop for every linear structure (Hankel for the low-rank filter, the spatial AR
matrix for SARF). A structure supplies two pure, batched functions of the flattened signals
``z (B, n)``::

    init(z) -> Q             # basis of the dominant subspace(s) of the structured matrix of z
    step(z, Q) -> (x, Q)     # rank truncation X_r = X Q Q^T, then projection back onto the structure

and the driver iterates, per series ``b`` (Cadzow's alternating projections, with data reinsertion
``z = x + w (y - x)`` when weights ``w`` are given; ``w = 0`` everywhere is plain Cadzow)::

    x_0 = y,    x_{k+1} = step(x_k + w (y - x_k)),    stop when ||x_{k+1} - x_k|| <= tol ||x_k||.

Each series stops on its own (later iterations leave it unchanged), so a batched call returns what a
loop over the series would.

Differentiation: the forward pass is a ``lax.while_loop`` (early exit); its JVP, and hence ``grad``,
replays exactly the iterations each series took in a ``lax.scan`` of ``max_iter`` steps (unrolled
differentiation of the computation actually performed). Implicit differentiation is not offered: every
rank-``r`` structured point is a fixed point of plain Cadzow, so the limit depends on the starting
point, not on a well-posed optimality condition.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._status import Status
from ._kernels import dot_rows, sum_rows_of

__all__ = ["LowRankResult", "LowRankStatus", "iterate"]


class LowRankStatus(Status):
    """Outcome of a low-rank filter, per series (``LowRankResult.status``, ``int32``); ``MAX_ITER`` is
    usable (:func:`jaxctl.raise_if_failed` passes it unless ``strict=True``)."""

    SUCCESS = 0
    MAX_ITER = 1
    NONFINITE = 2

    @classmethod
    def _messages(cls) -> dict[int, str]:
        return {
            0: "converged: the relative change of the last iteration is at most tol",
            1: "max_iter reached before the relative change fell to tol (the result is still usable)",
            2: "the result is not finite (non-finite input not covered by mask?)",
        }

    @classmethod
    def _usable(cls) -> frozenset[int]:
        return frozenset({1})


class LowRankResult(NamedTuple):
    """Result of :func:`hankel_lowrank` and :func:`sarf`; unpacks as ``x, iterations, rel_change, status``.

    Attributes:
        x: filtered signals, same shape and dtype as the input.
        iterations: ``int32`` iterations taken per series (leading/batch shape).
        rel_change: ``||x_k - x_{k-1}|| / ||x_{k-1}||`` of the last iteration per series.
        status: ``int32`` :class:`LowRankStatus` per series.
    """

    x: jax.Array
    iterations: jax.Array
    rel_change: jax.Array
    status: jax.Array

    status_enum = LowRankStatus

    @property
    def converged(self) -> jax.Array:
        """Boolean per series: ``status == SUCCESS``."""
        return self.status == LowRankStatus.SUCCESS


class _Loop(NamedTuple):
    x: jax.Array
    Q: jax.Array
    iterations: jax.Array
    rel_change: jax.Array
    done: jax.Array


def _sq_norm(a, batch_last):
    return dot_rows(a, a) if batch_last else jnp.sum(a * a, -1)


def _sq_diff(a, b):
    d = a - b
    return d * d


def _sq_dist(a, b, batch_last):
    """``||a - b||^2`` per series; batch-last without materialising ``a - b`` (a pass over memory)."""
    return sum_rows_of(_sq_diff, a, b) if batch_last else jnp.sum(_sq_diff(a, b), -1)


def _one_step(step, y, w, x, Q, act, batch_last=False):
    """One iteration for the series where ``act (B,)`` is true (the others keep ``x, Q``)."""
    z = x if isinstance(step, _no_weights) else x + w * (y - x)
    xn, Qn = step(z, Q)
    # select before taking the change: the change then reads the new state, which the loop stores anyway;
    # taken from the step's output, XLA fuses the whole step into both and runs it twice
    xn = jnp.where(_bcast(act, xn, batch_last), xn, x)
    Qn = jnp.where(_bcast(act, Qn, batch_last), Qn, Q)
    tiny = jnp.finfo(x.dtype).tiny
    rel = jnp.sqrt(_sq_dist(xn, x, batch_last)) / jnp.maximum(jnp.sqrt(_sq_norm(x, batch_last)), tiny)
    return xn, Qn, rel


def _bcast(active, a, batch_last=False):
    if batch_last:  # (B,) against (..., B)
        return active
    return active.reshape(active.shape + (1,) * (a.ndim - active.ndim))


def _while(init, step, max_iter, tol, y, w, batch_last=False):
    B = y.shape[-1 if batch_last else 0]
    start = _Loop(y, init(y), jnp.zeros(B, jnp.int32), jnp.full(B, jnp.inf, y.dtype), jnp.zeros(B, bool))

    def cond(c):
        return jnp.any(~c.done) & (jnp.max(c.iterations, initial=0) < max_iter)

    def body(c):
        act = ~c.done
        xn, Qn, rel = _one_step(step, y, w, c.x, c.Q, act, batch_last)
        done = c.done | (rel <= tol) | ~jnp.isfinite(rel) | (c.iterations + 1 >= max_iter)
        return _Loop(
            xn,
            Qn,
            c.iterations + act.astype(jnp.int32),
            jnp.where(act, rel, c.rel_change),
            done,
        )

    out = jax.lax.while_loop(cond, body, start)
    finite = jnp.all(jnp.isfinite(out.x), 0 if batch_last else -1)
    status = jnp.where(
        ~finite,
        jnp.int32(LowRankStatus.NONFINITE),
        jnp.where(out.rel_change <= tol, jnp.int32(0), jnp.int32(LowRankStatus.MAX_ITER)),
    )
    return out.x, out.iterations, out.rel_change, status


def _replay(init, step, max_iter, batch_last, y, w, iterations):
    """The same iterations as :func:`_while`, as a fixed-length scan (differentiable in reverse)."""

    def body(c, k):
        x, Q = c
        xn, Qn, _ = _one_step(step, y, w, x, Q, k < iterations, batch_last)
        return (xn, Qn), None

    steps = jnp.arange(max_iter, dtype=jnp.int32)
    return jax.lax.scan(body, (y, init(y)), steps)[0][0]


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2, 3))
def _solve(init, step, max_iter, batch_last, tol, y, w):
    return _while(init, step, max_iter, tol, y, w, batch_last)


@_solve.defjvp
def _solve_jvp(init, step, max_iter, batch_last, primals, tangents):
    tol, y, w = primals
    out = _while(init, step, max_iter, tol, y, w, batch_last)
    iterations = jax.lax.stop_gradient(out[1])
    replay = lambda y_, w_: _replay(init, step, max_iter, batch_last, y_, w_, iterations)  # noqa: E731
    _, dx = jax.jvp(replay, (y, w), tangents[1:])
    zero_int = np.zeros(out[1].shape, jax.dtypes.float0)
    return out, (dx, zero_int, jnp.zeros_like(out[2]), zero_int)


def iterate(
    init: Callable[[jax.Array], jax.Array],
    step: Callable[[jax.Array, jax.Array], tuple[jax.Array, jax.Array]],
    y: jax.Array,
    w: jax.Array | None,
    max_iter: int,
    tol: jax.Array,
    batch_last: bool = False,
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """Run the iteration on ``y (B, n)`` with reinsertion weights ``w (B, n)`` or ``None``.

    ``tol`` may be traced (a scalar of ``y.dtype``). ``init`` and ``step`` are static to the custom
    derivative (module-level functions or ``functools.partial`` of them). With ``batch_last=True``
    every array carries the batch on its last axis instead: ``y, w (n, B)``, ``Q (..., B)``, and
    ``x (n, B)`` is returned (the layout of the fused CPU kernels in ``_kernels``).

    Returns:
        ``(x (B, n), iterations (B,), rel_change (B,), status (B,))`` (``x (n, B)`` if ``batch_last``).
    """
    if w is None:
        return _solve(init, _no_weights(step), max_iter, batch_last, tol, y, jnp.zeros((), y.dtype))
    return _solve(init, step, max_iter, batch_last, tol, y, w)


class _no_weights(NamedTuple):
    """Marker so that ``w is None`` stays static inside the custom derivative."""

    step: Callable

    def __call__(self, z, Q):
        return self.step(z, Q)
