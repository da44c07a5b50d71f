"""The controller type: a pair of pure functions, like optax's ``GradientTransformation``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax

__all__ = ["Controller"]

State = Any


class Controller(NamedTuple):
    """A discrete-time controller as two pure functions.

    Attributes:
        init: ``init(y0, r0) -> state``; ``y0 (n_y,)`` is the first measurement and ``r0 (n_r,)`` the first
            reference sample. The state is a NamedTuple of arrays (counters are int32 scalars).
        step: ``step(state, y, r, t) -> (u, state)``, called once per controller sample with the measured
            output ``y (n_y,)``, reference ``r (n_r,)`` and time ``t`` (scalar); returns the input
            ``u (n_u,)`` held until the next sample.

    Controllers are built by factory functions (``jaxctl.pid(...)``, ``jaxctl.state_feedback(...)``) whose
    arguments are closed over; call the factory inside a traced function to differentiate or vmap over
    its parameters.
    """

    init: Callable[[jax.Array, jax.Array], State]
    step: Callable[[State, jax.Array, jax.Array, jax.Array], tuple[jax.Array, State]]
