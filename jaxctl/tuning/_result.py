"""The result every tuner returns, and the cost wrapper they share."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp


class Swarm(NamedTuple):
    """A particle swarm: positions and velocities ``(particles, d)``, personal bests and their costs.

    ``best_f`` ``(particles,)`` is ``+inf`` for a particle that has not yet seen a finite cost.
    """

    x: jax.Array
    v: jax.Array
    best_x: jax.Array
    best_f: jax.Array


class TuningResult(NamedTuple):
    """What :func:`pso`, :func:`gradient_tune` and :func:`hybrid` return.

    Attributes:
        best_x: the best parameters found (``(d,)`` for the box tuners, the params pytree for
            :func:`gradient_tune`).
        best_f: ``()`` their cost; ``+inf`` if no evaluated point had a finite cost.
        history: ``(G,)`` the best cost found up to and including each generation / step.
        trace: ``(G,)`` the cost of that generation's own points: the swarm's best current
            position (PSO), the loss at the step's parameters (gradient).
        evaluations: ``()`` int32, cost evaluations used (a gradient step counts as one).
        swarm: the final :class:`Swarm` (PSO and hybrid), else ``None``.
    """

    best_x: Any
    best_f: jax.Array
    history: jax.Array
    trace: jax.Array
    evaluations: jax.Array
    swarm: Swarm | None = None


def finite_or_inf(c):
    """A cost with NaN and ``+-inf`` replaced by ``+inf``: a diverging closed loop is never a best."""
    return jnp.where(jnp.isfinite(c), c, jnp.inf)


def check_scalar_cost(f, *example, name: str = "f") -> None:
    """Raise ``ValueError`` unless ``f(*example)`` is a real scalar (checked by tracing shapes only)."""
    try:
        out = jax.eval_shape(f, *example)
    except Exception as e:  # a cost that cannot take the example is a user error worth naming
        raise ValueError(f"{name} could not be evaluated on an example of the parameters: {e}") from e
    leaves = jax.tree_util.tree_leaves(out)
    if len(leaves) != 1 or leaves[0].shape != () or not jnp.issubdtype(leaves[0].dtype, jnp.floating):
        shapes = jax.tree_util.tree_map(lambda v: (v.shape, str(v.dtype)), out)
        raise ValueError(f"{name} must return a real scalar, got {shapes}")
