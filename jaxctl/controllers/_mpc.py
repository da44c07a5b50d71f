"""Linear MPC of a discrete LTI plant: the condensed QP and a controller that solves it each sample."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._controller import Controller
from .._internal.checks import _check_symmetric, _concrete, _float_dtype, _input_matrix, _mat, _square
from ..lti import dlqr
from ..solvers import QPProblem, QPSettings, QPSolution, QPStatus, solve_qp

__all__ = ["CondensedMPC", "MPCState", "condensed_mpc", "linear_mpc"]

#: Default QP settings of :func:`linear_mpc`: tight tolerances, the rest chosen by the solver (early
#: polish, so that a SUCCESS is the exact active-set solution up to rounding).
MPC_SETTINGS = QPSettings(eps_abs=1e-7, eps_rel=1e-7)


class CondensedMPC(NamedTuple):
    """The condensed MPC QP in ``z = (U, s)``: the inputs ``U = (u_0, ..., u_{N-1})`` and, with soft
    state bounds, one slack per state ``s (n_x,) >= 0`` for the whole horizon (``n = N n_u (+ n_x)``).

    Cost ``J = sum_{k=1..N} (x_k - r)' Q_k (x_k - r) + sum_{k=0..N-1} u_k' R u_k
    + (u_k - u_{k-1})' R_delta (u_k - u_{k-1}) + 2 l1 sum(s) + quad s's`` (``Q_N = P_f``, ``u_{-1}``
    the last applied input), halved: ``1/2 z' H z + q' z``. Constraint rows ``G z``, in this order:
    input boxes (``N n_u``), rate boxes on ``u_k - u_{k-1}`` (``N n_u``, if any), state boxes on
    ``x_1 .. x_N`` (``N n_x``; soft: ``x_k - s <= x_max`` then ``x_k + s >= x_min``, then
    ``s >= 0``), terminal polytope ``F x_N <= f`` (if any).

    Attributes:
        H: ``(n, n)`` Hessian; ``G``: ``(m, n)`` constraint matrix.
        Sx: ``(N n_x, n_x)`` free response; ``Su``: ``(N n_x, n)`` forced response (zero on slacks).
        Qb: ``(N n_x, N n_x)`` block-diagonal state weights ``(Q, ..., Q, P_f)``.
        q_delta: ``(n, n_u)``: the linear term's part ``q_delta u_{-1}`` (``R_delta``).
        q_soft: ``(n,)``: the linear term's constant part (``l1`` on the slacks).
        lo, hi: ``(m,)`` bounds for ``x_0 = 0``, ``u_{-1} = 0`` (``+-inf`` where a bound is absent).
        shift_x: ``(m, n_x)``, shift_u: ``(m, n_u)``: bounds are ``lo - shift_x x_0 + shift_u u_{-1}``.
        n_u: number of plant inputs (static).
        var_blocks, row_blocks: ``((width, steps), ...)`` of ``z`` and of the rows (static): the
            per-step layout that :meth:`shift` moves by one sample.
    """

    H: jax.Array
    G: jax.Array
    Sx: jax.Array
    Su: jax.Array
    Qb: jax.Array
    q_delta: jax.Array
    q_soft: jax.Array
    lo: jax.Array
    hi: jax.Array
    shift_x: jax.Array
    shift_u: jax.Array
    n_u: int
    var_blocks: tuple
    row_blocks: tuple

    def qp(self, x0: jax.Array, r: jax.Array, u_prev: jax.Array | None = None) -> QPProblem:
        """The QP for the state ``x0 (n_x,)``, the state reference ``r (n_x,)`` and the last applied
        input ``u_prev (n_u,)`` (default zero; it matters only with ``R_delta`` or rate bounds)."""
        if u_prev is None:
            u_prev = jnp.zeros(self.n_u, self.H.dtype)
        free = self.Sx @ x0
        q = self.Su.T @ (self.Qb @ (free - jnp.tile(r, self.Sx.shape[0] // r.shape[0])))
        q = q + self.q_delta @ u_prev + self.q_soft
        shift = self.shift_x @ x0 - self.shift_u @ u_prev
        return QPProblem(self.H, q, self.G, self.lo - shift, self.hi - shift)

    def shift(self, sol: QPSolution) -> QPSolution:
        """``sol`` moved one sample ahead (each per-step block drops its first step and repeats its
        last): the warm start of the next sample's QP."""
        return sol._replace(x=_shift(sol.x, self.var_blocks), y=_shift(sol.y, self.row_blocks),
                            z=_shift(sol.z, self.row_blocks))  # fmt: skip


def _shift(v, blocks):
    parts, start = [], 0
    for width, steps in blocks:
        seg = v[start : start + width * steps]
        if steps > 1:
            seg = jnp.concatenate([seg[width:], seg[-width:]])
        parts.append(seg)
        start += width * steps
    return jnp.concatenate(parts)


def _box(name, v, size, dtype, default):
    if v is None:
        return jnp.full(size, default, dtype)
    v = jnp.broadcast_to(jnp.asarray(v, dtype), (size,)) if np.ndim(v) == 0 else jnp.asarray(v, dtype)
    if v.shape != (size,):
        raise ValueError(f"{name} must be a scalar or have shape ({size},), got {v.shape}")
    return v


def _soft_weights(soft, dtype):
    try:
        l1, quad = (float(w) for w in soft)
    except (TypeError, ValueError):
        raise ValueError(f"soft must be None or a pair (l1, quad) of weights, got {soft!r}") from None
    if not (np.isfinite(l1) and np.isfinite(quad) and l1 >= 0 and quad >= 0 and l1 + quad > 0):
        raise ValueError(f"soft weights (l1, quad) must be finite, >= 0 and not both 0, got {soft!r}")
    return jnp.asarray(l1, dtype), jnp.asarray(quad, dtype)


def condensed_mpc(A, B, Q, R, N: int, P_f=None, u_min=None, u_max=None, x_min=None, x_max=None, *,
                  R_delta=None, du_min=None, du_max=None, soft=None,
                  terminal=None) -> CondensedMPC:  # fmt: skip
    """Build the condensed MPC QP of ``x_{k+1} = A x_k + B u_k`` (see :class:`CondensedMPC`).

    Args:
        A: ``(n_x, n_x)``; B: ``(n_x, n_u)`` discrete-time model.
        Q: ``(n_x, n_x)`` symmetric positive semi-definite state weight; R: ``(n_u, n_u)`` symmetric
            positive definite input weight.
        N: horizon (static int >= 1).
        P_f: ``(n_x, n_x)`` terminal weight; default the DARE solution of ``(A, B, Q, R)``, so that
            without active constraints (and ``R_delta = 0``) the first move is the LQR input
            ``-K (x_0 - r)`` (for ``r`` an equilibrium with zero input).
        u_min, u_max: input bounds ``(n_u,)`` or scalars; x_min, x_max: state bounds ``(n_x,)`` or
            scalars, on ``x_1 .. x_N``; ``None``: none (``+-inf``).
        R_delta: ``(n_u, n_u)`` symmetric positive semi-definite weight on the moves
            ``u_k - u_{k-1}`` (``u_{-1}``: the last applied input); default none.
        du_min, du_max: bounds on the moves ``u_k - u_{k-1}`` (``(n_u,)`` or scalars, per sample).
        soft: ``None`` (state bounds hard) or ``(l1, quad)``: state bounds soft. Each state has
            one slack ``s_i >= 0``, its largest violation over the horizon, costing
            ``2 l1 s_i + quad s_i^2`` in ``J``. With ``l1`` above the sum of the multipliers of that
            state's bounds in the hard problem, the penalty is exact (the hard solution whenever
            one exists); ``quad`` keeps the slack's cost strictly convex. Raise ``l1`` if soft
            solutions violate bounds that could be met.
        terminal: ``None`` or ``(F, f)``: the hard terminal constraint ``F x_N <= f``
            (``F (n_f, n_x)``, ``f (n_f,)``); a terminal box is ``F = [I; -I]``.

    Raises:
        ValueError: for wrong shapes, non-finite model or weights, asymmetric or indefinite weights,
            ``N < 1``, a lower bound above its upper bound, or bad ``soft`` weights.
    """
    if not isinstance(N, (int, np.integer)) or N < 1:
        raise ValueError(f"N must be an integer >= 1, got {N!r}")
    A = _square("A", A)
    n_x = A.shape[0]
    B = _input_matrix(B, n_x)
    n_u = B.shape[1]
    dt = _float_dtype(A, B, Q, R, P_f, R_delta)
    A, B = _mat("A", A, (n_x, n_x), dt), _mat("B", B, (n_x, n_u), dt)
    Q, R = _mat("Q", Q, (n_x, n_x), dt), _mat("R", R, (n_u, n_u), dt)
    _check_symmetric("R", R, positive=True)
    _check_symmetric("Q", Q, semidefinite=True)
    P_f = dlqr(A, B, Q, R).S if P_f is None else _mat("P_f", P_f, (n_x, n_x), dt)
    _check_symmetric("P_f", P_f, semidefinite=True)
    Rd = None if R_delta is None else _mat("R_delta", R_delta, (n_u, n_u), dt)
    if Rd is not None:
        _check_symmetric("R_delta", Rd, semidefinite=True)
    bounds = [_box(name, v, size, dt, d) for name, v, size, d in (
        ("u_min", u_min, n_u, -jnp.inf), ("u_max", u_max, n_u, jnp.inf),
        ("x_min", x_min, n_x, -jnp.inf), ("x_max", x_max, n_x, jnp.inf),
        ("du_min", du_min, n_u, -jnp.inf), ("du_max", du_max, n_u, jnp.inf))]  # fmt: skip
    if _concrete(*bounds) and any(np.any(bounds[i] > bounds[i + 1]) for i in (0, 2, 4)):
        raise ValueError("every lower bound must be <= its upper bound")
    has_rate = du_min is not None or du_max is not None
    has_state = x_min is not None or x_max is not None
    if soft is not None and not has_state:
        raise ValueError("soft= softens the state bounds: give x_min or x_max as well")
    n_U = N * n_u

    powers = [jnp.eye(n_x, dtype=dt)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    Sx = jnp.concatenate(powers[1:], axis=0)
    blocks = [powers[k] @ B for k in range(N)]  # response of x_{j+1+k} to u_j
    zero = jnp.zeros((n_x, n_u), dt)
    Su = jnp.block([[blocks[i - j] if j <= i else zero for j in range(N)] for i in range(N)])
    Qb = jax.scipy.linalg.block_diag(*([Q] * (N - 1) + [P_f]))
    H = Su.T @ Qb @ Su + jnp.kron(jnp.eye(N, dtype=dt), R)
    D = jnp.eye(n_U, dtype=dt) - jnp.eye(n_U, k=-n_u, dtype=dt)  # U -> (u_k - u_{k-1}), u_{-1} = 0
    E = jnp.zeros((n_U, n_u), dt).at[:n_u].set(jnp.eye(n_u, dtype=dt))  # u_{-1} -> its place in D U
    q_delta = jnp.zeros((n_U, n_u), dt)
    if Rd is not None:
        Rdb = jnp.kron(jnp.eye(N, dtype=dt), Rd)
        H = H + D.T @ Rdb @ D
        q_delta = -D.T @ Rdb @ E

    n_s = n_x if soft is not None else 0
    pad = lambda M: jnp.concatenate([M, jnp.zeros((M.shape[0], n_s), dt)], axis=1)  # noqa: E731
    Su_z = pad(Su)
    rows = [pad(jnp.eye(n_U, dtype=dt))]
    lo, hi = [jnp.tile(bounds[0], N)], [jnp.tile(bounds[1], N)]
    sx, su = [jnp.zeros((n_U, n_x), dt)], [jnp.zeros((n_U, n_u), dt)]
    row_blocks = [(n_u, N)]
    if has_rate:
        rows.append(pad(D))
        lo.append(jnp.tile(bounds[4], N))
        hi.append(jnp.tile(bounds[5], N))
        sx.append(jnp.zeros((n_U, n_x), dt))
        su.append(E)
        row_blocks.append((n_u, N))
    if has_state and soft is None:
        rows.append(Su_z)
        lo.append(jnp.tile(bounds[2], N))
        hi.append(jnp.tile(bounds[3], N))
        sx.append(Sx)
        su.append(jnp.zeros((N * n_x, n_u), dt))
        row_blocks.append((n_x, N))
    if soft is not None:
        E_s, inf = jnp.tile(jnp.eye(n_x, dtype=dt), (N, 1)), jnp.full(N * n_x, jnp.inf, dt)
        rows += [jnp.concatenate([Su, -E_s], 1), jnp.concatenate([Su, E_s], 1),
                 jnp.concatenate([jnp.zeros((n_x, n_U), dt), jnp.eye(n_x, dtype=dt)], 1)]  # fmt: skip
        lo += [-inf, jnp.tile(bounds[2], N), jnp.zeros(n_x, dt)]
        hi += [jnp.tile(bounds[3], N), inf, jnp.full(n_x, jnp.inf, dt)]
        sx += [Sx, Sx, jnp.zeros((n_x, n_x), dt)]
        su += [jnp.zeros((N * n_x, n_u), dt)] * 2 + [jnp.zeros((n_x, n_u), dt)]
        row_blocks += [(n_x, N), (n_x, N), (n_x, 1)]
    if terminal is not None:
        F, f = terminal
        F = _mat("terminal F", F, (np.shape(F)[0] if np.ndim(F) == 2 else -1, n_x), dt)
        f = _mat("terminal f", f, (F.shape[0], 1), dt).ravel()
        rows.append(F @ Su_z[-n_x:])
        lo.append(jnp.full(F.shape[0], -jnp.inf, dt))
        hi.append(f)
        sx.append(F @ Sx[-n_x:])
        su.append(jnp.zeros((F.shape[0], n_u), dt))
        row_blocks.append((F.shape[0], 1))

    q_soft = jnp.zeros(n_U, dt)
    var_blocks = ((n_u, N),)
    if soft is not None:
        l1, quad = _soft_weights(soft, dt)
        H = jax.scipy.linalg.block_diag(H, quad * jnp.eye(n_s, dtype=dt))
        q_delta = jnp.concatenate([q_delta, jnp.zeros((n_s, n_u), dt)])
        q_soft = jnp.concatenate([q_soft, jnp.full(n_s, l1, dt)])
        var_blocks += ((n_x, 1),)
    cat = lambda xs: jnp.concatenate(xs, axis=0)  # noqa: E731
    return CondensedMPC(0.5 * (H + H.T), cat(rows), Sx, Su_z, Qb, q_delta, q_soft, cat(lo), cat(hi),
                        cat(sx), cat(su), int(n_u), var_blocks, tuple(row_blocks))  # fmt: skip


class MPCState(NamedTuple):
    """State of :func:`linear_mpc`.

    Attributes:
        solution: the last QP solution (warm start; its ``status`` and ``iterations`` per sample).
        count: samples taken (int32).
        u_prev: ``(n_u,)`` the input applied at the last sample (``u_{-1}`` of the next QP).
        plan: ``(N, n_u)`` the inputs of the last successful QP; age: samples since it was solved
            (``N``: no plan).
        failures: samples whose QP did not succeed (int32).
    """

    solution: QPSolution
    count: jax.Array
    u_prev: jax.Array
    plan: jax.Array
    age: jax.Array
    failures: jax.Array


def linear_mpc(A, B, Q, R, N: int, *, P_f=None, u_min=None, u_max=None, x_min=None, x_max=None,
               R_delta=None, du_min=None, du_max=None, soft=None, terminal=None, u_prev=None,
               settings: QPSettings = MPC_SETTINGS) -> Controller:  # fmt: skip
    """Linear MPC with full state measurement: each sample solves :func:`condensed_mpc`'s QP for the
    measured state ``y = x (n_x,)``, the state reference ``r (n_x,)`` and the last applied input,
    and applies ``u_0``.

    ``init`` solves the first QP from a cold start, and the first ``step`` starts from its solution;
    every later QP is warm-started from the previous sample's solution shifted one sample ahead
    (:meth:`CondensedMPC.shift`). Its matrices are built
    once and closed over, so ``jax.vmap`` over scenarios (initial states, references, disturbances)
    leaves ``P`` and ``A`` of the QP unbatched and :func:`~jaxctl.solvers.solve_qp` takes its
    shared-matrix batch path (one factorisation, matrix-matrix iterations). Arguments are those of
    :func:`condensed_mpc`, plus ``u_prev`` (``(n_u,)``, default zero: the input in effect before the
    first sample, for ``R_delta`` and the rate bounds) and ``settings`` for the QP solver (default:
    eps 1e-7, every other option the solver's choice). The input cost is on ``u`` itself: a state
    reference that needs a non-zero steady input is reached with an offset, so work in deviation
    coordinates of the equilibrium to track.

    Safe action: when a QP does not succeed (any status but SUCCESS, e.g. PRIMAL_INFEASIBLE hard
    state bounds after a disturbance), the controller applies the next input of the last successful
    plan, shifted by the samples since it was solved; once that plan is used up (or before the first
    success), the first move of the unconstrained optimum. Either is projected on the input and rate
    bounds. ``state.failures`` counts such samples; ``state.solution.status`` says which.
    """
    mpc = condensed_mpc(A, B, Q, R, N, P_f, u_min, u_max, x_min, x_max, R_delta=R_delta,
                        du_min=du_min, du_max=du_max, soft=soft, terminal=terminal)  # fmt: skip
    n_u = mpc.n_u
    n_U, n_x = N * n_u, mpc.Sx.shape[1]
    dt = mpc.H.dtype
    u_lo, u_hi = mpc.lo[:n_u], mpc.hi[:n_u]
    du_lo, du_hi = (_box(k, v, n_u, dt, d) for k, v, d in (("du_min", du_min, -jnp.inf),
                                                            ("du_max", du_max, jnp.inf)))  # fmt: skip
    u_first = _box("u_prev", u_prev, n_u, dt, 0.0)
    # first move of the unconstrained optimum -H_UU^{-1} q_U (slacks decouple from U in H)
    first_row = -jnp.linalg.solve(mpc.H[:n_U, :n_U], jnp.eye(n_U, dtype=dt)[:, :n_u]).T

    def qp(y, r, u_last):
        if y.shape != (n_x,) or r.shape != (n_x,):
            raise ValueError(f"linear_mpc needs y = x and r of shape ({n_x},), got {y.shape} and {r.shape}")
        return mpc.qp(y, r, u_last)

    def init(y0, r0):
        sol = solve_qp(qp(y0, r0, u_first), settings)
        zero = jnp.zeros((), jnp.int32)
        return MPCState(sol, zero, u_first, jnp.zeros((N, n_u), dt), jnp.asarray(N, jnp.int32), zero)

    def step(state, y, r, t):
        prob = qp(y, r, state.u_prev)
        # init's QP was this same sample's: only later solutions are a sample behind
        warm = jax.tree.map(lambda a, b: jnp.where(state.count > 0, a, b), mpc.shift(state.solution),
                            state.solution)  # fmt: skip
        sol = solve_qp(prob, settings, init=warm)
        ok = sol.status == QPStatus.SUCCESS
        next_age = state.age + 1
        fallback = jnp.where(next_age < N, state.plan[jnp.minimum(next_age, N - 1)],
                             first_row @ prob.q[:n_U])  # fmt: skip
        u = jnp.where(ok, sol.x[:n_u], fallback)
        u = jnp.clip(jnp.clip(u, state.u_prev + du_lo, state.u_prev + du_hi), u_lo, u_hi)
        plan = jnp.where(ok, sol.x[:n_U].reshape(N, n_u), state.plan)
        age = jnp.where(ok, 0, jnp.minimum(next_age, N)).astype(jnp.int32)
        return u, MPCState(sol, state.count + 1, u, plan, age, state.failures + (~ok).astype(jnp.int32))

    return Controller(init, step)
