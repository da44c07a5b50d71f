"""The plant convention and the linear state-space plant.

A plant is a frozen dataclass registered as a JAX pytree: its parameters (arrays) are pytree leaves, so
``jax.grad`` and ``jax.vmap`` over parameters work, and its sample time ``dt`` is static metadata. Every
plant provides

- ``dynamics(x, u, t, d)``: ``dx/dt`` for a continuous plant (``dt is None``), ``x[k+1]`` for a discrete one;
- ``output(x, u, t)``: the measured output ``y``;
- ``n_x``, ``n_u``, ``n_y``, ``n_d``: sizes (Python ints).

Shapes are per sample: ``x (n_x,)``, ``u (n_u,)``, ``d (n_d,)``, ``y (n_y,)``; batch with ``jax.vmap``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ._internal.checks import _is_traced

__all__ = ["Plant", "StateSpace", "pytree_dataclass", "state_space", "static_field"]


def pytree_dataclass(cls: type) -> type:
    """Make ``cls`` a frozen dataclass and register it as a pytree.

    Fields declared with ``dataclasses.field(metadata={"static": True})`` become static metadata (hashed,
    part of the compiled program); all other fields are pytree leaves.
    """
    cls = dataclasses.dataclass(frozen=True)(cls)
    fields = dataclasses.fields(cls)
    meta = [f.name for f in fields if f.metadata.get("static", False)]
    data = [f.name for f in fields if not f.metadata.get("static", False)]
    return jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=meta)


def static_field(**kwargs: Any) -> Any:
    """A dataclass field that is static pytree metadata (not traced)."""
    return dataclasses.field(metadata={"static": True}, **kwargs)


class Plant:
    """Base class documenting the plant protocol; subclasses are ``pytree_dataclass`` es."""

    dt: float | None = None

    @property
    def discrete(self) -> bool:
        """True for a discrete-time plant (``dynamics`` returns the next state)."""
        return self.dt is not None

    def dynamics(self, x: jax.Array, u: jax.Array, t: jax.Array, d: jax.Array) -> jax.Array:
        raise NotImplementedError

    def output(self, x: jax.Array, u: jax.Array, t: jax.Array) -> jax.Array:
        raise NotImplementedError


@pytree_dataclass
class StateSpace(Plant):
    """Linear time-invariant plant ``dx = A x + B u + E d``, ``y = C x + D u``.

    Continuous when ``dt is None`` (``dx`` is ``dx/dt``), discrete with sample time ``dt`` otherwise
    (``dx`` is ``x[k+1]``).

    Args:
        A: ``(n_x, n_x)`` state matrix.
        B: ``(n_x, n_u)`` input matrix.
        C: ``(n_y, n_x)`` output matrix.
        D: ``(n_y, n_u)`` feed-through matrix.
        E: ``(n_x, n_d)`` disturbance matrix (``n_d = 0`` allowed).
        dt: sample time in the plant's time unit, or ``None`` for continuous time.

    Build one with :func:`state_space`, which fills defaults and validates shapes.
    """

    A: jax.Array
    B: jax.Array
    C: jax.Array
    D: jax.Array
    E: jax.Array
    dt: float | None = static_field(default=None)

    @property
    def n_x(self) -> int:
        return self.A.shape[-1]

    @property
    def n_u(self) -> int:
        return self.B.shape[-1]

    @property
    def n_y(self) -> int:
        return self.C.shape[-2]

    @property
    def n_d(self) -> int:
        return self.E.shape[-1]

    def dynamics(self, x, u, t, d):
        dx = self.A @ x + self.B @ u
        if self.n_d:
            dx = dx + self.E @ d
        return dx

    def output(self, x, u, t):
        return self.C @ x + self.D @ u


def state_space(A, B, C=None, D=None, E=None, dt: float | None = None) -> StateSpace:
    """Validated constructor for :class:`StateSpace`.

    ``C`` defaults to the identity (full state measured), ``D`` to zeros, ``E`` to no disturbance input.
    Raises ``ValueError`` for inconsistent shapes, non-finite entries or a non-positive ``dt``.
    """
    A = jnp.asarray(A)
    B = jnp.asarray(B)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A must be square (n_x, n_x), got shape {A.shape}")
    n = A.shape[0]
    if B.ndim == 1:
        B = B[:, None]
    if B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"B must be ({n}, n_u), got shape {B.shape}")
    C = jnp.eye(n, dtype=A.dtype) if C is None else jnp.asarray(C)
    if C.ndim == 1:
        C = C[None, :]
    if C.ndim != 2 or C.shape[1] != n:
        raise ValueError(f"C must be (n_y, {n}), got shape {C.shape}")
    D = jnp.zeros((C.shape[0], B.shape[1]), A.dtype) if D is None else jnp.atleast_2d(jnp.asarray(D))
    if D.shape != (C.shape[0], B.shape[1]):
        raise ValueError(f"D must be ({C.shape[0]}, {B.shape[1]}), got shape {D.shape}")
    E = jnp.zeros((n, 0), A.dtype) if E is None else jnp.asarray(E)
    if E.ndim == 1:
        E = E[:, None]
    if E.ndim != 2 or E.shape[0] != n:
        raise ValueError(f"E must be ({n}, n_d), got shape {E.shape}")
    for name, M in (("A", A), ("B", B), ("C", C), ("D", D), ("E", E)):
        if not _is_traced(M) and not np.all(np.isfinite(np.asarray(M))):
            raise ValueError(f"{name} has non-finite entries")
    if dt is not None and not dt > 0:
        raise ValueError(f"dt must be positive or None, got {dt}")
    dtype = jnp.result_type(float, A, B, C, D, E)
    return StateSpace(*(M.astype(dtype) for M in (A, B, C, D, E)), dt=None if dt is None else float(dt))
