"""Gradient tuning over optax, and the hybrid: a particle swarm, then gradient steps from its best.

:func:`gradient_tune` minimises a cost (the mean over a batch of scenarios, one ``vmap``) with
respect to any pytree of parameters, all steps in one ``lax.scan``. Keep the parameters valid by
tuning unconstrained values through :mod:`jaxctl.tuning`'s parametrisations (log-diagonal,
Cholesky factor, bounded scalars). :func:`hybrid` runs :func:`pso` for the global search and then
gradient steps from the best particles, in one compiled program.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax
from jax import lax

from .._internal.checks import check_int
from ._pso import check_box, pso
from ._result import TuningResult, check_scalar_cost, finite_or_inf


def _all_finite(tree) -> jax.Array:
    leaves = jax.tree_util.tree_leaves(tree)
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(v)) for v in leaves])) if leaves else jnp.array(True)


def _descend(loss: Callable, params0, optimizer, steps: int, project):
    """The scan of :func:`gradient_tune`: ``(best params, best loss, history, trace)``.

    A step whose loss or gradient is not finite goes back to the best parameters so far and halves
    the step (``scale``) from then on, so a tuner that steps into a diverging closed loop backs off.
    """
    check_scalar_cost(loss, params0, name="cost")
    value_and_grad = jax.value_and_grad(loss)
    tree_map = jax.tree_util.tree_map

    def step(carry, _):
        params, opt_state, scale, best_p, best_f = carry
        f, g = value_and_grad(params)
        ok = jnp.isfinite(f) & _all_finite(g)
        f = jnp.where(ok, f, jnp.inf)
        better = f < best_f
        best_p = tree_map(lambda a, b: jnp.where(better, a, b), params, best_p)
        best_f = jnp.minimum(f, best_f)
        g = tree_map(lambda v: jnp.where(ok, v, 0.0), g)
        with jax.numpy_dtype_promotion("standard"):  # optax's bias correction mixes float ** int32
            updates, new_state = optimizer.update(g, opt_state, params)
        moved = project(optax.apply_updates(params, tree_map(lambda v: scale * v, updates)))
        params = tree_map(lambda a, b: jnp.where(ok, a, b), moved, best_p)
        opt_state = tree_map(lambda a, b: jnp.where(ok, a, b), new_state, opt_state)
        scale = jnp.where(ok, scale, 0.5 * scale)
        return (params, opt_state, scale, best_p, best_f), (best_f, f)

    dtype = jnp.result_type(*jax.tree_util.tree_leaves(params0))
    inf = jnp.asarray(jnp.inf, dtype)
    carry = (params0, optimizer.init(params0), jnp.ones((), dtype), params0, inf)
    (_, _, _, best_p, best_f), (history, trace) = lax.scan(step, carry, None, length=steps)
    return best_p, best_f, history, trace


def _loss(cost: Callable, scenarios) -> Callable:
    """``params -> ()``: ``cost`` itself, or its mean over the batch of ``scenarios`` (one vmap)."""
    if scenarios is None:
        return cost
    return lambda p: jnp.mean(jax.vmap(lambda s: cost(p, s))(scenarios))


@functools.partial(jax.jit, static_argnames=("cost", "optimizer", "steps", "project"))
def _gradient_tune(cost, params0, scenarios, *, optimizer, steps, project):
    loss = _loss(cost, scenarios)
    best_p, best_f, history, trace = _descend(loss, params0, optimizer, steps, project)
    return TuningResult(best_p, best_f, history, trace, jnp.asarray(steps, jnp.int32))


def gradient_tune(
    cost: Callable,
    params0: Any,
    scenarios: Any = None,
    *,
    steps: int = 100,
    learning_rate: float = 0.05,
    optimizer: optax.GradientTransformation | None = None,
    project: Callable | None = None,
) -> TuningResult:
    """Minimise a closed-loop cost by gradient steps (optax), over any pytree of parameters.

    Args:
        cost: ``cost(params) -> ()``, or ``cost(params, scenario) -> ()`` when ``scenarios`` is
            given; traceable and differentiable (e.g. :func:`jaxctl.simulate` of a controller built
            from ``params`` through :func:`jaxctl.lqr`, :func:`jaxctl.solve_qp` or a PID).
        params0: initial parameters, a pytree of float arrays (unconstrained values: map them to
            valid weights inside ``cost`` with :func:`positive_diagonal`, :func:`positive_definite`
            or :func:`bounded`).
        scenarios: optional pytree with a leading batch axis; the loss is the mean of ``cost`` over
            it (one ``jax.vmap``).
        steps: gradient steps (static), all in one ``lax.scan``.
        learning_rate: of the default optimizer, ``optax.adam(learning_rate)``.
        optimizer: any ``optax.GradientTransformation`` (then ``learning_rate`` is ignored), e.g.
            ``optax.chain(optax.clip_by_global_norm(1.0), optax.adam(1e-2))``.
        project: optional ``params -> params`` applied after each step (e.g. a clip to a box).

    A step whose loss or gradient is not finite (a diverging closed loop) counts as ``+inf``; the
    parameters go back to the best so far and every later step is halved (again at each failure).

    Returns:
        :class:`TuningResult`: ``best_x`` the parameters with the lowest loss seen, ``best_f`` that
        loss, ``history (steps,)`` the best loss so far, ``trace (steps,)`` the loss at each step's
        parameters (before its update), ``evaluations = steps``. ``cost``, ``optimizer`` and
        ``project`` are static: a second call with the same objects compiles nothing.

    Example:
        >>> import jax.numpy as jnp
        >>> from jaxctl.tuning import gradient_tune
        >>> r = gradient_tune(lambda p: jnp.sum((p["k"] - 2.0) ** 2), {"k": jnp.zeros(3)}, steps=300)
        >>> bool(r.best_f < 1e-4)
        True
    """
    steps = check_int(steps, "steps", 1)
    leaves = jax.tree_util.tree_leaves(params0)
    if not leaves or not all(jnp.issubdtype(jnp.asarray(v).dtype, jnp.floating) for v in leaves):
        raise ValueError("params0 must be a non-empty pytree of float arrays")
    params0 = jax.tree_util.tree_map(jnp.asarray, params0)
    if scenarios is not None:
        sizes = {jnp.shape(v)[0] if jnp.ndim(v) else None for v in jax.tree_util.tree_leaves(scenarios)}
        if len(sizes) != 1 or None in sizes or 0 in sizes:
            raise ValueError(f"scenarios must share one leading batch axis of size >= 1, got sizes {sizes}")
    if optimizer is None:
        optimizer = _adam(float(learning_rate))
    project = project or _identity
    return _gradient_tune(cost, params0, scenarios, optimizer=optimizer, steps=steps, project=project)


def _identity(p):
    return p


@functools.lru_cache(maxsize=32)
def _adam(learning_rate: float) -> optax.GradientTransformation:
    """``optax.adam`` cached per rate, so that repeated calls reuse the compiled program."""
    return optax.adam(learning_rate)


@functools.partial(jax.jit, static_argnames=("f", "particles", "generations", "starts", "steps", "bounds"))
def _hybrid(f, lower, upper, key, learning_rate, *, particles, generations, starts, steps, bounds):
    swarm = pso(f, lower, upper, key=key, particles=particles, generations=generations, bounds=bounds)
    width = upper - lower
    # gradient steps in box-normalised coordinates s = (x - lower) / width in [0, 1]
    cost = lambda s: finite_or_inf(f(lower + width * s))  # noqa: E731
    project = lambda s: jnp.clip(s, 0.0, 1.0)  # noqa: E731
    order = jnp.argsort(swarm.swarm.best_f)[:starts]
    s0 = (swarm.swarm.best_x[order] - lower) / width
    opt = optax.adam(learning_rate)
    s_best, f_best, hist, trace = jax.vmap(lambda s: _descend(cost, s, opt, steps, project))(s0)
    j = jnp.argmin(f_best)
    use_grad = f_best[j] < swarm.best_f
    best_x = jnp.where(use_grad, lower + width * s_best[j], swarm.best_x)
    best_f = jnp.minimum(f_best[j], swarm.best_f)
    history = jnp.concatenate([swarm.history, jnp.minimum(jnp.min(hist, axis=0), swarm.best_f)])
    trace = jnp.concatenate([swarm.trace, jnp.min(trace, axis=0)])
    evaluations = swarm.evaluations + starts * steps
    return TuningResult(best_x, best_f, history, trace, evaluations, swarm.swarm)


def hybrid(
    f: Callable,
    lower,
    upper,
    *,
    key: jax.Array,
    particles: int = 40,
    generations: int = 50,
    starts: int = 4,
    steps: int = 50,
    learning_rate: float = 0.01,
    bounds: str = "reflect",
) -> TuningResult:
    """Global search by :func:`pso`, then gradient steps from its ``starts`` best particles.

    The swarm (default coefficients of :func:`pso`) runs ``generations``; then ``starts`` adam
    descents (``jax.vmap``-ed) start from the swarm's best personal bests, in coordinates scaled to
    the box (``learning_rate`` is a fraction of the box width per step) and clipped to it. The
    result is the better of the swarm's best and the descents' best; one compiled program.

    Args:
        f, lower, upper, key, particles, bounds: as :func:`pso`; ``f`` must be differentiable.
        generations: PSO generations. starts: descents (``<= particles``). steps: steps of each.
        learning_rate: adam's rate in box-scaled coordinates.

    Returns:
        :class:`TuningResult` whose ``history`` and ``trace`` hold the ``generations`` PSO entries
        followed by ``steps`` entries of the best descent; ``evaluations`` counts both phases
        (``particles * (generations + 1) + starts * steps``).

    Example:
        >>> import jax, jax.numpy as jnp
        >>> from jaxctl.tuning import hybrid
        >>> r = hybrid(lambda x: jnp.sum((x - 0.3) ** 2), -jnp.ones(2), jnp.ones(2), key=jax.random.key(0),
        ...            generations=10)
        >>> bool(r.best_f < 1e-6)
        True
    """
    particles = check_int(particles, "particles", 1)
    generations = check_int(generations, "generations", 1)
    starts = check_int(starts, "starts", 1, particles)
    steps = check_int(steps, "steps", 1)
    lower, upper = check_box(lower, upper)
    lr = jnp.asarray(learning_rate, lower.dtype)
    return _hybrid(
        f, lower, upper, key, lr,
        particles=particles, generations=generations, starts=starts, steps=steps, bounds=bounds,
    )  # fmt: skip
