"""Particle swarm optimisation over a box, as one compiled program (seed 001, eqs 17-18).

Global-best PSO (Kennedy & Eberhart 1995; inertia weight of Shi & Eberhart 1998): each generation
evaluates the whole swarm with one ``jax.vmap`` of the cost, and the generations run in one
``lax.scan``, so a closed-loop cost (a whole :func:`jaxctl.simulate` inside ``f``) for 40 particles
and 100 generations is a single XLA program.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._internal.checks import as_float_array, check_int, concrete_array
from ._result import Swarm, TuningResult, check_scalar_cost, finite_or_inf

BOUNDS = ("reflect", "clip")


def check_box(lower, upper) -> tuple[jax.Array, jax.Array]:
    """``(lower, upper)`` as ``(d,)`` float arrays; ``ValueError`` unless finite with ``lower < upper``."""
    lower = as_float_array(lower, "lower")
    upper = as_float_array(upper, "upper")
    if lower.ndim != 1 or lower.shape != upper.shape or lower.shape[0] == 0:
        raise ValueError(f"lower and upper must be (d,) with d >= 1, got {lower.shape} and {upper.shape}")
    dtype = jnp.result_type(lower, upper)
    lo, hi = concrete_array(lower), concrete_array(upper)
    if lo is not None and not np.all(np.isfinite(lo)):
        raise ValueError(f"lower must be finite, got {lo}")
    if hi is not None and not np.all(np.isfinite(hi)):
        raise ValueError(f"upper must be finite, got {hi}")
    if lo is not None and hi is not None and not np.all(lo < hi):
        raise ValueError(f"lower must be < upper in every coordinate, got {lo} and {hi}")
    return lower.astype(dtype), upper.astype(dtype)


def _inertia_schedule(inertia, generations: int, dtype):
    """``(generations,)`` inertia weights: a constant, or ``(start, end)`` varied linearly."""
    w = jnp.asarray(inertia, dtype)
    if w.ndim == 0:
        return jnp.full((generations,), w)
    if w.shape != (2,):
        raise ValueError(f"inertia must be a scalar or (start, end), got shape {w.shape}")
    frac = jnp.arange(generations, dtype=dtype) / max(generations - 1, 1)
    return w[0] + (w[1] - w[0]) * frac


def _keep_in_box(x, v, lower, upper, bounds: str):
    """Positions and velocities after a move that may have left the box."""
    out_lo, out_hi = x < lower, x > upper
    if bounds == "reflect":  # mirror at the wall, reverse the velocity; clip what overshoots twice
        x = jnp.where(out_lo, 2.0 * lower - x, jnp.where(out_hi, 2.0 * upper - x, x))
        v = jnp.where(out_lo | out_hi, -v, v)
    else:  # absorb at the wall: stop the velocity component that hit it
        v = jnp.where(out_lo | out_hi, 0.0, v)
    return jnp.clip(x, lower, upper), v


def _generation(cost, lower, upper, vmax, c1, c2, bounds, carry, inputs):
    """One generation: eq 17 (velocity), eq 18 (position), the swarm's evaluation, the bests."""
    swarm, g_x, g_f = carry
    key, w = inputs
    k1, k2 = jax.random.split(key)
    r1 = jax.random.uniform(k1, swarm.x.shape, swarm.x.dtype)
    r2 = jax.random.uniform(k2, swarm.x.shape, swarm.x.dtype)
    v = w * swarm.v + c1 * r1 * (swarm.best_x - swarm.x) + c2 * r2 * (g_x - swarm.x)
    v = jnp.clip(v, -vmax, vmax)
    x, v = _keep_in_box(swarm.x + v, v, lower, upper, bounds)
    f = jax.vmap(cost)(x)
    better = f < swarm.best_f
    best_x = jnp.where(better[:, None], x, swarm.best_x)
    best_f = jnp.where(better, f, swarm.best_f)
    i = jnp.argmin(best_f)  # ties: the lowest particle index
    g_x, g_f = best_x[i], best_f[i]
    return (Swarm(x, v, best_x, best_f), g_x, g_f), (g_f, jnp.min(f))


@functools.partial(jax.jit, static_argnames=("f", "particles", "generations", "bounds"))
def _pso(f, lower, upper, key, init, inertia, c1, c2, max_velocity, *, particles, generations, bounds):
    dtype = lower.dtype
    check_scalar_cost(f, lower)  # while tracing: once per compilation
    cost = lambda x: finite_or_inf(f(x))  # noqa: E731
    width = upper - lower
    vmax = max_velocity * width
    k_x, k_v, k_run = jax.random.split(key, 3)
    x = lower + width * jax.random.uniform(k_x, (particles, lower.shape[0]), dtype)
    if init is not None:
        x = x.at[: init.shape[0]].set(jnp.clip(init, lower, upper))
    v = vmax * jax.random.uniform(k_v, x.shape, dtype, -1.0, 1.0)
    f0 = jax.vmap(cost)(x)
    i = jnp.argmin(f0)
    carry = (Swarm(x, v, x, f0), x[i], f0[i])
    ws = _inertia_schedule(inertia, generations, dtype)
    keys = jax.random.split(k_run, generations)
    step = functools.partial(_generation, cost, lower, upper, vmax, c1, c2, bounds)
    (swarm, g_x, g_f), (history, trace) = lax.scan(step, carry, (keys, ws))
    evaluations = jnp.asarray(particles * (generations + 1), jnp.int32)
    return TuningResult(g_x, g_f, history, trace, evaluations, swarm)


def pso(
    f: Callable,
    lower,
    upper,
    *,
    key: jax.Array,
    particles: int = 40,
    generations: int = 100,
    inertia=0.7,
    c1: float = 1.5,
    c2: float = 1.5,
    max_velocity: float = 0.2,
    bounds: str = "reflect",
    init=None,
) -> TuningResult:
    r"""Minimise ``f`` over the box ``[lower, upper]`` by global-best particle swarm optimisation.

    Each generation ``k`` moves every particle ``i`` by seed 001's eqs 17-18,

    .. math::
        v_i^{k+1} = w_k v_i^k + c_1 r_1 (p_i - x_i^k) + c_2 r_2 (g - x_i^k),\qquad
        x_i^{k+1} = x_i^k + v_i^{k+1},

    with ``r_1, r_2`` uniform on ``[0, 1]`` per particle and coordinate, ``p_i`` the particle's best
    point and ``g`` the swarm's; each velocity coordinate is clamped to ``max_velocity`` times the
    box width. Then the swarm is evaluated (one ``vmap`` of ``f``) and the bests are updated. Costs
    that are NaN or infinite (a diverging closed loop) count as ``+inf``, so they are never a best.

    Args:
        f: cost ``(d,) -> ()``, traceable (jit/vmap); typically a whole closed-loop simulation.
        lower, upper: ``(d,)`` finite box, ``lower < upper``; the initial swarm is uniform in it.
        key: a ``jax.random`` key; the run is deterministic for a key.
        particles: swarm size (static). generations: number of moves (static).
        inertia: ``w``; a scalar, or ``(start, end)`` varied linearly over the generations (the
            source's "factor that changes iteratively"; ``(0.9, 0.4)`` is Shi and Eberhart's).
        c1, c2: cognitive and social coefficients.
        max_velocity: velocity clamp as a fraction of the box width (per coordinate).
        bounds: ``"reflect"`` (a particle that leaves the box is mirrored back at the wall and its
            velocity component reversed) or ``"clip"`` (it stops at the wall: position clipped,
            velocity component zeroed). Either way every evaluated point lies in the box.
        init: optional ``(k, d)`` points (``k <= particles``, clipped to the box) that replace the
            first ``k`` random particles, e.g. a known design to improve on.

    Returns:
        :class:`TuningResult` with ``best_x (d,)``, ``best_f``, ``history (generations,)`` (global
        best after each generation), ``trace`` (best cost of each generation's positions),
        ``evaluations = particles * (generations + 1)`` and the final ``swarm``.

    ``jax.jit`` and ``jax.vmap`` (over keys, bounds or coefficients) go through; ``f`` is static, so a
    second call with the same ``f`` and new values compiles nothing.

    Example:
        >>> import jax, jax.numpy as jnp
        >>> from jaxctl.tuning import pso
        >>> r = pso(lambda x: jnp.sum((x - 0.3) ** 2), -jnp.ones(2), jnp.ones(2), key=jax.random.key(0))
        >>> bool(r.best_f < 1e-6)
        True
    """
    particles = check_int(particles, "particles", 1)
    generations = check_int(generations, "generations", 1)
    if bounds not in BOUNDS:
        raise ValueError(f"bounds must be one of {BOUNDS}, got {bounds!r}")
    lower, upper = check_box(lower, upper)
    dtype = lower.dtype
    mv = concrete_array(max_velocity)
    if mv is not None and (mv.shape != () or not mv > 0):
        raise ValueError(f"max_velocity must be a positive scalar, got {max_velocity!r}")
    if init is not None:
        init = as_float_array(init, "init", min_ndim=2).astype(dtype)
        if init.ndim != 2 or init.shape[1] != lower.shape[0] or init.shape[0] > particles:
            raise ValueError(f"init must be (k, {lower.shape[0]}) with k <= {particles}, got {init.shape}")
    _inertia_schedule(inertia, generations, dtype)  # shape check before tracing
    return _pso(
        f, lower, upper, key, init,
        jnp.asarray(inertia, dtype), jnp.asarray(c1, dtype), jnp.asarray(c2, dtype),
        jnp.asarray(max_velocity, dtype),
        particles=particles, generations=generations, bounds=bounds,
    )  # fmt: skip
