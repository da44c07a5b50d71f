"""Control laws ``u(t) = F x(t-1)`` that keep places of a (switching) timed event graph within capacity
and time constraints (seed 000 ch. 5, Theorems 1-6).

A place ``p`` from ``i`` to ``j`` with initial marking ``m0`` may be under

- a capacity constraint (eq 8 / 24): at most ``b`` tokens, ``x_i(t) <= (b - m0) + x_j(t)``;
- a time constraint (eq 21 / 32): no token stays longer than ``tau_max`` steps,
  ``x_j(t) >= m0 + x_i(t - tau_max)``;

or both (a mixed constraint, eqs 29-33 / 39-40). The control input ``c`` reaches ``i`` through a path
``alpha`` of delay ``tau_alpha`` and marking ``m_alpha`` (``x_i(t) <= m_alpha + u_c(t - tau_alpha)``, eq 11 /
26 / 36). Both constraints then hold for every ``t`` past the first ``phi - 1`` steps if

    capacity (phi_y = tau_alpha + 1):
        u_c(s) <= (b - m0 - m_alpha) + [Phi(s + tau_alpha, s - 1) X(s - 1)]_j
    time (phi_x = tau_alpha + tau_max + 1):
        u_c(s) <= [Phi(s + tau_alpha + tau_max, s - 1) X(s - 1)]_j - m0 - m_alpha

(``Phi(t, r)`` is the product of the mode matrices from ``r + 1`` to ``t``; for one mode it is
``A^(t - r)``, and the laws are those of Theorems 1, 4.1 and 4), provided that the inputs between ``s`` and
the checked instant cannot push ``x_j`` below the bound (eqs 18, 28, 38, 42):
``m_alpha <= (b - m0) + [Phi B]_{j c}`` and ``m0 + m_alpha <= [Phi B]_{j c}`` over that window, no other
input reaching ``j`` within it, and ``F >= e`` (so that ``u(0) >= 0`` from empty counters). Several
constraints combine by ``(+)`` (``min``, Theorems 2, 3, 5, 6). The law is causal by construction: it
reads ``X(t-1)`` only. With switching modes each phase of the schedule has its own ``Phi``; the law is
the ``(+)`` of all phases' laws, so that the input counters never decrease (which the derivation
needs), and the constrained places and the paths ``alpha`` must be present in every mode.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from .._internal.checks import _is_traced
from .._status import Status
from ._semiring import matmul
from ._teg import CounterModel, CounterTrajectory, TimedEventGraph, markings

__all__ = ["Capacity", "ControlLaw", "LawStatus", "MaxSojourn", "check_constraints", "control_law"]


class Capacity(NamedTuple):
    """At most ``bound`` tokens in place ``place`` (an index into the graph's places)."""

    place: int
    bound: float


class MaxSojourn(NamedTuple):
    """No token stays longer than ``tau_max`` steps in place ``place``."""

    place: int
    tau_max: int


class LawStatus(Status):
    """Outcome of :func:`control_law`, per constraint."""

    SUCCESS = 0
    NO_PATH = 1
    CONDITION = 2
    OTHER_INPUT = 3
    NEGATIVE_FEEDBACK = 4
    BELOW_HOLDING = 5

    @classmethod
    def _messages(cls) -> dict[int, str]:
        return {
            0: "success",
            1: "control_law: no input reaches the constrained place's upstream transition within max_lead",
            2: "control_law: m_alpha exceeds what the downstream transition allows over the window "
            "(eq 18 / 28 / 38 fails): the law cannot guarantee the constraint",
            3: "control_law: another input reaches the downstream transition within the window, so "
            "limiting the chosen input cannot guarantee the constraint",
            4: "control_law: F >= e fails (the bound is below m0 + m_alpha): even no firing at all breaks "
            "the constraint",
            5: "control_law: tau_max is below the place's holding time: only an empty place meets the "
            "time constraint, so the law never lets a token in (the graph stops)",
        }


class ControlLaw(NamedTuple):
    """A state feedback ``u(t) = v(t) (+) F X(t-1)`` and how it was built.

    Attributes:
        F: ``(m, N)`` the combined feedback: the ``(+)`` of every constraint's law at every phase of the
            schedule, so that ``u`` never decreases (a law that changed with the phase could demand
            fewer firings than have happened).
        status: ``(Z,)`` int32 :class:`LawStatus` per constraint (``Capacity`` and ``MaxSojourn`` entries
            in the order given; the worst phase).
        input: ``(Z,)`` the input each constraint limits.
        tau_alpha: ``(Z, P)`` delay of the path from that input to the upstream transition, per phase
            (``P = 1`` for one mode).
        m_alpha: ``(Z, P)`` marking along that path.
    """

    F: jax.Array
    status: jax.Array
    input: jax.Array
    tau_alpha: jax.Array
    m_alpha: jax.Array

    status_enum = LawStatus


def _lead(model: CounterModel, phase: int, up: int, max_lead: int):
    """First delay ``tau`` with a finite ``[Phi(s+tau, s) B(s)]_{up, c}`` for each input ``c``, and that
    marking; ``(m,)`` each (delay ``max_lead + 1`` where none is found)."""
    As, Bs, sched = model.stacked()
    B0 = Bs[sched[phase % model.period]]

    def step(G, j):
        G = matmul(As[sched[(phase + j) % model.period]], G)
        return G, G[up]

    _, rows = lax.scan(step, B0, jnp.arange(1, max_lead + 1))
    rows = jnp.concatenate([B0[up][None], rows])  # (max_lead + 1, m)
    finite = jnp.isfinite(rows)
    tau = jnp.where(jnp.any(finite, axis=0), jnp.argmax(finite, axis=0), max_lead + 1)
    m_alpha = jnp.take_along_axis(rows, jnp.minimum(tau, max_lead)[None], axis=0)[0]
    return tau, m_alpha


def _window(model: CounterModel, phase: int, down: int, length, horizon: int):
    """Row ``down`` of ``Phi(s + length, s - 1)`` and ``[Phi(s + length, s + j) B(s + j)]_{down, :}`` for
    ``j = 0 ... horizon`` (``eps`` for ``j > length``), by one backward sweep; ``length`` may be traced."""
    As, Bs, sched = model.stacked()
    N = As.shape[-1]
    unit = jnp.where(jnp.arange(N) == down, 0.0, jnp.inf).astype(As.dtype)

    def step(w, j):  # w = row `down` of Phi(s + length, s + j) (eps while j > length)
        k = sched[(phase + j) % model.period]
        term = matmul(Bs[k].T, w)
        return jnp.where(j - 1 == length, unit, matmul(As[k].T, w)), term

    w0 = jnp.where(horizon == length, unit, jnp.inf)
    w, terms = lax.scan(step, w0, jnp.arange(horizon, -1, -1))
    return w, terms[::-1]


def _one(model, teg: TimedEventGraph, constraint, phase: int, max_lead: int, tau_max_cap: int):
    n, m = model.n_transitions, model.B.shape[-1]
    p = int(constraint.place)
    up, down = teg.upstream[p], teg.downstream[p]
    m0 = teg.marking[p]
    if up >= n:  # the place is fed by an input: x_i = u_c exactly
        c = up - n
        tau, m_alpha, found = jnp.asarray(0), jnp.asarray(0.0, m0.dtype), jnp.asarray(True)
    else:
        taus, ms = _lead(model, phase, up, max_lead)
        c = jnp.argmin(taus)
        tau, m_alpha, found = taus[c], ms[c], taus[c] <= max_lead
    capacity = isinstance(constraint, Capacity)
    length = tau if capacity else tau + int(constraint.tau_max)
    horizon = max_lead + (0 if capacity else tau_max_cap)
    row, terms = _window(model, phase, down, length, horizon)
    if capacity:
        offset = constraint.bound - m0 - m_alpha
        allowed = (constraint.bound - m0) + terms  # (horizon + 1, m)
        need = m_alpha
    else:
        offset = -m0 - m_alpha
        allowed = terms
        need = m0 + m_alpha
    law = offset + row
    mine = jnp.arange(m) == c
    cond_ok = jnp.all(jnp.where(mine[None], need <= allowed, True))
    other_ok = jnp.all(jnp.where(mine[None], True, jnp.isinf(terms)))
    finite = jnp.isfinite(law)
    positive = jnp.all(jnp.where(finite, law >= 0, True))
    feasible = True if capacity else int(constraint.tau_max) >= teg.holding[p]
    status = jnp.select([~found, ~cond_ok, ~other_ok, ~positive, ~jnp.asarray(feasible)], [1, 2, 3, 4, 5], 0)
    F = jnp.where(mine[:, None], law[None, :], jnp.inf)
    return F, status.astype(jnp.int32), c, tau, m_alpha


def control_law(
    model: CounterModel,
    teg: TimedEventGraph,
    constraints: Sequence[Capacity | MaxSojourn],
    max_lead: int | None = None,
) -> ControlLaw:
    """The combined control law of ``constraints`` (Theorems 1-6; see the module docstring).

    Args:
        model: the explicit model (:func:`~jaxctl.minplus.counter_model`), one mode or switching.
        teg: the graph whose places the constraints index (for a switching model, the first mode: the
            constrained places must be common to every mode).
        constraints: :class:`Capacity` and :class:`MaxSojourn` entries; a mixed constraint is one of
            each on the same place.
        max_lead: longest path delay from an input that is searched (default: the state size times the
            schedule's period).

    Returns:
        :class:`ControlLaw`; inside ``jit`` read its ``status``, outside call
        ``jaxctl.raise_if_failed(law)``. Its ``F`` goes to :func:`~jaxctl.minplus.simulate_counters`.

    Raises:
        ValueError: no constraints, a place index out of range, a bound or ``tau_max`` below 0.
    """
    if not constraints:
        raise ValueError("control_law: no constraints")
    for c in constraints:
        if not isinstance(c, Capacity | MaxSojourn):
            raise ValueError(f"control_law: constraints are Capacity or MaxSojourn, got {c!r}")
        if not 0 <= int(c.place) < teg.n_places:
            raise ValueError(f"control_law: place {c.place} out of range 0 ... {teg.n_places - 1}")
        if isinstance(c, MaxSojourn) and (int(c.tau_max) != c.tau_max or c.tau_max < 0):
            raise ValueError(f"control_law: tau_max must be a whole number >= 0, got {c.tau_max!r}")
        if isinstance(c, Capacity) and not _is_traced(c.bound) and c.bound < 0:
            raise ValueError(f"control_law: a capacity bound must be >= 0, got {c.bound!r}")
    N = model.A.shape[-1]
    max_lead = N * model.period if max_lead is None else int(max_lead)
    kinds = tuple(
        (type(c), int(c.place), 0 if isinstance(c, Capacity) else int(c.tau_max)) for c in constraints
    )
    bounds = jnp.asarray([c.bound if isinstance(c, Capacity) else 0.0 for c in constraints], model.A.dtype)
    return _control_law(model, teg, bounds, kinds, max_lead)


@partial(jax.jit, static_argnums=(3, 4))
def _control_law(model, teg, bounds, kinds, max_lead) -> ControlLaw:
    constraints = [Capacity(p, bounds[z]) if kind is Capacity else MaxSojourn(p, tau)
                   for z, (kind, p, tau) in enumerate(kinds)]  # fmt: skip
    cap = max((int(c.tau_max) for c in constraints if isinstance(c, MaxSojourn)), default=0)
    per_phase = [[_one(model, teg, c, ph, max_lead, cap) for c in constraints] for ph in range(model.period)]
    F = jnp.min(jnp.stack([r[0] for rows in per_phase for r in rows]), axis=0)

    def per_constraint(k):  # (Z, P): entry k of every (constraint, phase)
        return jnp.stack([jnp.stack([r[k] for r in rows]) for rows in per_phase], axis=1)

    return ControlLaw(F, jnp.max(per_constraint(1), axis=1), per_constraint(2)[:, 0], per_constraint(3),
                      per_constraint(4))  # fmt: skip


def check_constraints(teg: TimedEventGraph, traj: CounterTrajectory, constraints) -> jax.Array:
    """``(T, Z)`` whether each constraint holds at each step of a simulated trajectory.

    Capacity: the marking (eq 7) is at most the bound. Time: ``x_j(t) >= m0 + x_i(t - tau_max)``, with
    counters 0 before ``t = 0``.
    """
    M = markings(teg, traj)
    counts = jnp.concatenate([traj.x, traj.u], axis=1)
    T = counts.shape[0]
    out = []
    for c in constraints:
        p = int(c.place)
        if isinstance(c, Capacity):
            out.append(M[:, p] <= c.bound)
        else:
            up = counts[:, teg.upstream[p]]
            k = int(c.tau_max)
            past = jnp.concatenate([jnp.zeros(min(k, T), up.dtype), up[: max(T - k, 0)]])
            out.append(counts[:, teg.downstream[p]] >= teg.marking[p] + past)
    return jnp.stack(out, axis=1)
