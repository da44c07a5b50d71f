"""Timed event graphs as (min,+) counter models: places, explicit state form, switching, simulation.

A transition's counter ``x_i(t)`` is the number of times it has fired up to time ``t`` (an integer time
step). A place from transition ``a`` to ``b`` with initial marking ``m`` and holding time ``tau`` gives
``x_b(t) <= m + x_a(t - tau)``; firing as early as possible (the maximal firing speed of seed 000 ch. 5)
turns the bounds into the implicit (min,+) equations

    x(t) = (+)_{d=0..L} A_d x(t - d) (+) B u(t)                                  (eqs 3-4)

and, with ``A_0*`` the Kleene star of the zero-delay part, the explicit first-order form of eq 9,
``X(t) = A X(t-1) (+) B u(t)`` on the stacked state ``X(t) = [x(t); x(t-1); ...; x(t-L+1)]``
(``A = A_0* A_1``, ``B = A_0* B`` when ``L = 1``). Counters before ``t = 0`` are 0. A conflicting TEG
switches between modes (eqs 1-2): at time ``t`` the mode ``schedule[t % len(schedule)]`` is active.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._internal.checks import concrete_array
from ._semiring import matmul, star

__all__ = [
    "CounterModel",
    "CounterTrajectory",
    "TimedEventGraph",
    "counter_model",
    "markings",
    "simulate_counters",
    "timed_event_graph",
]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TimedEventGraph:
    """A timed event graph: ``n_transitions`` internal transitions, ``n_inputs`` source (control)
    transitions and places between them.

    Place ``p`` runs from ``upstream[p]`` to ``downstream[p]`` (transition indices; an upstream index
    ``n_transitions + j`` is input ``j``) with initial marking ``marking[p]`` (tokens) and holding time
    ``holding[p]`` (time steps). ``marking`` and ``holding`` are pytree leaves, so ``vmap`` runs many
    variants of one graph; ``holding`` may not exceed ``max_holding``. Build it with
    :func:`timed_event_graph`.
    """

    marking: jax.Array
    holding: jax.Array
    upstream: tuple[int, ...] = field(metadata=dict(static=True))
    downstream: tuple[int, ...] = field(metadata=dict(static=True))
    n_transitions: int = field(metadata=dict(static=True))
    n_inputs: int = field(metadata=dict(static=True))
    max_holding: int = field(metadata=dict(static=True))

    @property
    def n_places(self) -> int:
        return len(self.upstream)

    def replace(self, **changes) -> TimedEventGraph:
        """A copy with some fields changed (``marking``, ``holding``, ...)."""
        return TimedEventGraph(**{**self.__dict__, **changes})


def _endpoint(x, n: int, n_inputs: int, what: str) -> int:
    if isinstance(x, str):
        if not (x.startswith("u") and x[1:].isdigit()) or int(x[1:]) >= n_inputs:
            raise ValueError(f"{what} {x!r}: inputs are written 'u0' ... 'u{n_inputs - 1}'")
        return n + int(x[1:])
    if int(x) != x or not 0 <= x < n:
        raise ValueError(f"{what} {x!r}: transitions are 0 ... {n - 1}")
    return int(x)


def timed_event_graph(
    places: Sequence[tuple], n_transitions: int, n_inputs: int, max_holding: int | None = None
) -> TimedEventGraph:
    """Build a :class:`TimedEventGraph` from ``(upstream, downstream, marking, holding)`` rows.

    ``upstream`` is a transition index (``0 ... n_transitions - 1``) or an input ``"u0"``, ``"u1"``, ...;
    ``downstream`` a transition index. Markings are tokens (>= 0), holding times whole time steps
    (>= 0); places fed by an input must have holding time 0 (put the delay on a place after an internal
    transition). ``max_holding`` (default: the largest holding time, at least 1) fixes the size of the
    explicit state, so that variants with longer holding times fit one compiled program.

    Raises:
        ValueError: an unknown endpoint, a negative or fractional marking or holding time, or a holding
            time above ``max_holding``.
    """
    if not places:
        raise ValueError("timed_event_graph: no places")
    up, down, mark, hold = [], [], [], []
    for row in places:
        if len(row) != 4:
            raise ValueError(f"a place is (upstream, downstream, marking, holding), got {row!r}")
        a, b, m, h = row
        up.append(_endpoint(a, n_transitions, n_inputs, "upstream"))
        down.append(_endpoint(b, n_transitions, 0, "downstream"))
        if m < 0 or h < 0 or int(h) != h:
            raise ValueError(f"place {row!r}: marking must be >= 0 and holding a whole number >= 0")
        if up[-1] >= n_transitions and h != 0:
            raise ValueError(f"place {row!r}: a place fed by an input must have holding time 0")
        mark.append(float(m))
        hold.append(int(h))
    L = max(1, max(hold)) if max_holding is None else int(max_holding)
    if max(hold) > L:
        raise ValueError(f"holding time {max(hold)} exceeds max_holding = {L}")
    return TimedEventGraph(
        jnp.asarray(mark), jnp.asarray(hold, jnp.int32), tuple(up), tuple(down), n_transitions, n_inputs, L
    )


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CounterModel:
    """The explicit (min,+) model ``X(t) = A X(t-1) (+) B u(t)`` of one graph or of a switching one.

    ``A`` is ``(N, N)`` and ``B`` ``(N, m)`` with ``N = n_transitions * max_holding`` (the stacked state;
    its first ``n_transitions`` entries are ``x(t)``), or ``(K, N, N)`` / ``(K, N, m)`` for ``K`` modes run
    in the periodic order ``schedule`` (mode indices; ``(0,)`` for a single graph).
    """

    A: jax.Array
    B: jax.Array
    n_transitions: int = field(metadata=dict(static=True))
    schedule: tuple[int, ...] = field(default=(0,), metadata=dict(static=True))

    @property
    def period(self) -> int:
        return len(self.schedule)

    def stacked(self) -> tuple[jax.Array, jax.Array, jax.Array]:
        """``(K, N, N)`` and ``(K, N, m)`` mode matrices (``K = 1`` for one graph) and the schedule as an
        int32 array."""
        As = self.A if self.A.ndim == 3 else self.A[None]
        Bs = self.B if self.B.ndim == 3 else self.B[None]
        return As, Bs, jnp.asarray(self.schedule, jnp.int32)


def _implicit(teg: TimedEventGraph):
    """``A_d`` ``(L + 1, n, n)`` over delays ``d`` and the zero-delay input matrix ``B`` ``(n, m)``."""
    n, m, L = teg.n_transitions, teg.n_inputs, teg.max_holding
    up, down = np.asarray(teg.upstream), np.asarray(teg.downstream)
    internal = up < n
    dtype = teg.marking.dtype
    A = jnp.full((L + 1, n, n), jnp.inf, dtype)
    A = A.at[teg.holding[internal], down[internal], up[internal]].min(teg.marking[internal])
    B = jnp.full((n, m), jnp.inf, dtype)
    B = B.at[down[~internal], up[~internal] - n].min(teg.marking[~internal])
    return A, B


@jax.jit
def _explicit(teg: TimedEventGraph) -> tuple[jax.Array, jax.Array]:
    """``(A, B)`` of the stacked state: ``[A_0* A_1 ... A_0* A_L]`` over a shift of the older blocks."""
    n, L = teg.n_transitions, teg.max_holding
    Ad, B0 = _implicit(teg)
    S0 = star(Ad[0]).star  # markings >= 0: the zero-delay part has no absorbing circuit
    A = jnp.concatenate([matmul(S0, Ad[d]) for d in range(1, L + 1)], axis=1)
    shift = jnp.where(jnp.eye((L - 1) * n, L * n, dtype=bool), 0.0, jnp.inf).astype(A.dtype)
    A = jnp.concatenate([A, shift], axis=0)
    B = jnp.concatenate([matmul(S0, B0), jnp.full(((L - 1) * n, teg.n_inputs), jnp.inf, A.dtype)], axis=0)
    return A, B


def counter_model(teg, schedule: Sequence[int] | None = None) -> CounterModel:
    """The explicit model of a graph, or of a conflicting graph switching between modes.

    Args:
        teg: a :class:`TimedEventGraph`, or a sequence of them (one per mode, all with the same
            transitions, inputs and ``max_holding``).
        schedule: for several modes, the periodic switching sequence ``S`` (eq 2) as mode indices, one
            per time step (repeat an index to let a mode last several steps); default ``0, 1, ..., K-1``.
    """
    if isinstance(teg, TimedEventGraph):
        if schedule not in (None, (0,), [0]):
            raise ValueError("counter_model: a schedule needs several modes")
        A, B = _explicit(teg)
        return CounterModel(A, B, teg.n_transitions)
    modes = list(teg)
    sizes = {(g.n_transitions, g.n_inputs, g.max_holding) for g in modes}
    if len(sizes) != 1:
        raise ValueError(f"counter_model: modes differ in (transitions, inputs, max_holding): {sizes}")
    schedule = tuple(range(len(modes))) if schedule is None else tuple(int(k) for k in schedule)
    if not schedule or not all(0 <= k < len(modes) for k in schedule):
        raise ValueError(f"counter_model: schedule {schedule} must index the {len(modes)} modes")
    mats = [_explicit(g) for g in modes]
    return CounterModel(jnp.stack([a for a, _ in mats]), jnp.stack([b for _, b in mats]),
                        modes[0].n_transitions, schedule)  # fmt: skip


def _apply(M, x):
    """``M (x) x`` for counter models: their entries are never ``-inf`` (markings >= 0, laws finite or
    ``eps``), so ``+inf`` needs no absorbing rule and a plain ``min(M + x)`` is exact."""
    return jnp.min(M + x[None, :], axis=1)


class CounterTrajectory(NamedTuple):
    """Time-major counters: ``x (T, n)`` transitions, ``u (T, m)`` inputs (firings up to each ``t``)."""

    x: jax.Array
    u: jax.Array


def simulate_counters(model: CounterModel, v, feedback=None, x0=None) -> CounterTrajectory:
    """Run the counters for ``T = len(v)`` steps in one ``lax.scan``.

    ``u(t) = v(t) (+) F X(t-1)``: the inputs fire as the supply ``v`` allows, limited by the state
    feedback ``F`` when one is given (a control law of :func:`~jaxctl.minplus.control_law`). A counter
    never decreases: when a newly active mode's places would allow fewer firings than have happened
    (a resource arc that appears), the transition waits, ``x(t) = max(x(t-1), A X(t-1) (+) B u(t))``;
    with one mode (or none that adds a place) this is the (min,+) recursion itself.

    Args:
        model: the :class:`CounterModel`.
        v: ``(T, m)`` supply counters (non-decreasing; ``inf`` for an unlimited supply).
        feedback: ``None`` or ``(m, N)``.
        x0: ``(N,)`` the stacked state ``X(-1)``; zeros (nothing fired) by default.
    """
    v = jnp.asarray(v)
    N = model.A.shape[-1]
    if v.ndim != 2 or v.shape[1] != model.B.shape[-1]:
        raise ValueError(f"simulate_counters: v must be (T, {model.B.shape[-1]}), got {v.shape}")
    for name, a in (("v", v), ("x0", x0), ("feedback", feedback)):
        c = concrete_array(a) if a is not None else None
        if c is not None and (np.isnan(c).any() or (c == -np.inf).any()):
            raise ValueError(f"simulate_counters: {name} holds NaN or -inf (counters are >= 0 or +inf)")
    F = None if feedback is None else jnp.asarray(feedback)
    if F is not None and F.shape != (v.shape[1], N):
        raise ValueError(f"simulate_counters: feedback must be ({v.shape[1]}, {N}), got {F.shape}")
    X = jnp.zeros(N, v.dtype) if x0 is None else jnp.asarray(x0, v.dtype)
    As, Bs, sched = model.stacked()
    n = model.n_transitions
    switching = model.period > 1

    def step(X, inputs):
        t, vt = inputs
        k = sched[t % model.period] if switching else 0
        u = vt if F is None else jnp.minimum(vt, _apply(F, X))
        new = jnp.minimum(_apply(As[k], X), _apply(Bs[k], u))
        if switching:  # a counter never decreases (one mode: the recursion is monotone already)
            new = new.at[:n].set(jnp.maximum(X[:n], new[:n]))
        return new, (new[:n], u)

    _, (x, u) = lax.scan(step, X, (jnp.arange(v.shape[0]), v))
    return CounterTrajectory(x, u)


def markings(teg: TimedEventGraph, traj: CounterTrajectory) -> jax.Array:
    """``(T, P)`` tokens in each place, ``m0 + x_upstream(t) - x_downstream(t)`` (eq 7), counting those
    still held."""
    counts = jnp.concatenate([traj.x, traj.u], axis=1)
    return teg.marking + counts[:, np.asarray(teg.upstream)] - counts[:, np.asarray(teg.downstream)]
