"""The condensed MPC QP of a discrete LTI model: built once, then one ``(q, l, u)`` per sample."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._internal.checks import (
    _check_symmetric,
    _concrete,
    _float_dtype,
    _input_matrix,
    _mat,
    _output_matrix,
    _square,
)
from ..lti import dlqr
from ..solvers import QPProblem, QPSolution

__all__ = ["CondensedMPC", "condensed_mpc"]


class CondensedMPC(NamedTuple):
    """The condensed MPC QP in ``z = (U, s)``: the inputs ``U = (u_0, ..., u_{N-1})`` and, with soft
    bounds, one slack ``s_i >= 0`` per bounded state and output for the whole horizon.

    Model ``x_{k+1} = A x_k + B u_k + E w_k``, ``y_k = C x_k + d`` (``w``: known disturbances over
    the horizon, ``d``: a constant output offset such as an observer's disturbance estimate). Cost,
    halved as ``1/2 z' H z + q' z``::

        J = sum_{k=1..N-1} (y_k - r_k)' Q (y_k - r_k) + (x_N - x_s)' P_f (x_N - x_s)
            + sum_{k=0..N-1} (u_k - u_s)' R (u_k - u_s) + (u_k - u_{k-1})' R_delta (u_k - u_{k-1})
            + sum_i (2 l1 s_i + quad s_i^2)

    Without ``C``, ``y = x`` (``d = 0``), ``x_s = r_N`` and ``u_s = 0``. With ``C``, ``(x_s, u_s)`` is
    the steady-state target of ``r_N`` (:meth:`target`). Constraint rows ``G z``, in this order:
    input boxes (``N n_u``), rate boxes (``N n_u``, if any), state boxes on ``x_1 .. x_N`` (``N n_x``;
    soft: upper rows ``x_k - s <= x_max`` then lower rows ``x_k + s >= x_min``), output boxes on
    ``y_1 .. y_N`` (likewise), ``s >= 0`` (soft), terminal polytope ``F x_N <= f`` (if any).

    Attributes:
        H: ``(n, n)`` Hessian; ``G``: ``(m, n)`` constraint matrix.
        Sx: ``(N n_x, n_x)`` free response of ``x_0``; ``Su``: ``(N n_x, n)`` forced response (zero
            on slacks); ``Sw``: ``(N n_x, N n_w)`` response to ``w_0 .. w_{N-1}``.
        Qb: block-diagonal weights ``(Q, ..., Q, P_f)`` of ``(y_1 .. y_{N-1}, x_N)``.
        q_delta: ``(n, n_u)``: the linear term's part ``q_delta u_{-1}`` (``R_delta``).
        q_soft: ``(n,)``: the linear term's constant part (``l1`` on the slacks).
        lo, hi: ``(m,)`` bounds for ``x_0 = 0``, ``u_{-1} = 0``, ``w = 0``, ``d = 0`` (``+-inf``
            where absent); ``qp`` subtracts ``shift_x x_0 + shift_free Sw w + shift_d d
            - shift_u u_{-1}``.
        shift_x: ``(m, n_x)``; shift_free: ``(m, N n_x)`` (rows' dependence on the predicted states);
            shift_d: ``(m, n_y)``; shift_u: ``(m, n_u)``.
        R: ``(n_u, n_u)``; C: ``(n_y, n_x)`` or ``None``; target_map: ``(n_x + n_u, n_x + n_y)``
            (see :meth:`target`) or ``None`` without ``C``.
        n_u: number of plant inputs (static).
        var_blocks, row_blocks: ``((width, steps), ...)`` of ``z`` and of the rows (static): the
            per-step layout that :meth:`shift` moves by one sample.
    """

    H: jax.Array
    G: jax.Array
    Sx: jax.Array
    Su: jax.Array
    Sw: jax.Array
    Qb: jax.Array
    q_delta: jax.Array
    q_soft: jax.Array
    lo: jax.Array
    hi: jax.Array
    shift_x: jax.Array
    shift_free: jax.Array
    shift_d: jax.Array
    shift_u: jax.Array
    R: jax.Array
    C: jax.Array | None
    target_map: jax.Array | None
    n_u: int
    var_blocks: tuple
    row_blocks: tuple

    @property
    def horizon(self) -> int:
        return self.Sx.shape[0] // self.Sx.shape[1]

    def target(self, r: jax.Array, w: jax.Array | None = None, d: jax.Array | None = None):
        """Steady-state target ``(x_s (n_x,), u_s (n_u,))`` with ``x_s = A x_s + B u_s + E w`` and
        ``C x_s + d = r`` (``r (n_y,)``); least squares (minimum norm) when ``n_u != n_y``. Needs ``C``.
        """
        if self.C is None:
            raise ValueError("target() needs a model with outputs: build with C=")
        n_x = self.Sx.shape[1]
        ew = jnp.zeros(n_x, self.H.dtype) if w is None else self.Sw[:n_x, : w.shape[0]] @ w
        rhs = jnp.concatenate([ew, r if d is None else r - d])
        xu = self.target_map @ rhs
        return xu[:n_x], xu[n_x:]

    def qp(self, x0, r, u_prev=None, w=None, d=None) -> QPProblem:
        """The QP of one sample.

        Args:
            x0: ``(n_x,)`` current state (estimate).
            r: reference of ``x`` (no ``C``: ``(n_x,)``) or of ``y`` (``(n_y,)``), constant over the
                horizon, or a preview ``(N, n_r)`` (row ``k-1`` for step ``k``).
            u_prev: ``(n_u,)`` last applied input (default zero; it matters only with ``R_delta`` or
                rate bounds).
            w: known disturbance ``(n_w,)`` held over the horizon or a preview ``(N, n_w)``
                (default zero; needs ``E``).
            d: ``(n_y,)`` output offset, e.g. an estimated disturbance (default zero; needs ``C``).
        """
        N, n_x = self.horizon, self.Sx.shape[1]
        dt = self.H.dtype
        if u_prev is None:
            u_prev = jnp.zeros(self.n_u, dt)
        n_r = n_x if self.C is None else self.C.shape[0]
        r = _preview("r", r, N, n_r)
        free = self.Sx @ x0
        shift = self.shift_x @ x0 - self.shift_u @ u_prev
        w_last = None
        if w is not None:
            n_w = self.Sw.shape[1] // N
            w = _preview("w", w, N, n_w)
            w_last = w[-1]
            forced = self.Sw @ w.ravel()
            free, shift = free + forced, shift + self.shift_free @ forced
        if self.C is None:
            if d is not None:
                raise ValueError("d (an output offset) needs a model with outputs: build with C=")
            e = free - r.ravel()
            q = self.Su.T @ (self.Qb @ e)
        else:
            d = jnp.zeros(self.C.shape[0], dt) if d is None else d
            x_s, u_s = self.target(r[-1], w_last, d)
            stage = free[:-n_x].reshape(N - 1, n_x) @ self.C.T + d - r[:-1]
            we = self.Qb @ jnp.concatenate([stage.ravel(), free[-n_x:] - x_s])
            n_st = (N - 1) * self.C.shape[0]
            back = jnp.concatenate([(we[:n_st].reshape(N - 1, -1) @ self.C).ravel(), we[n_st:]])
            q = self.Su.T @ back
            q = q.at[: N * self.n_u].add(-jnp.tile(self.R @ u_s, N))
            shift = shift + self.shift_d @ d
        q = q + self.q_delta @ u_prev + self.q_soft
        return QPProblem(self.H, q, self.G, self.lo - shift, self.hi - shift)

    def shift(self, sol: QPSolution) -> QPSolution:
        """``sol`` moved one sample ahead (each per-step block drops its first step and repeats its
        last): the warm start of the next sample's QP."""
        return sol._replace(x=_shift(sol.x, self.var_blocks), y=_shift(sol.y, self.row_blocks),
                            z=_shift(sol.z, self.row_blocks))  # fmt: skip


def _preview(name, v, N, n):
    v = jnp.asarray(v)
    if v.shape == (n,):
        return jnp.broadcast_to(v, (N, n))
    if v.shape in ((N, n), (N * n,)):
        return v.reshape(N, n)
    raise ValueError(f"{name} must have shape ({n},) or a preview ({N}, {n}), got {v.shape}")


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


class _Rows:
    """Constraint rows of ``z``, block by block: matrix, bounds and what shifts the bounds."""

    def __init__(self, n_z, N, n_x, n_u, n_y, dtype):
        self.n_z, self.N, self.n_x, self.n_u, self.n_y, self.dt = n_z, N, n_x, n_u, n_y, dtype
        self.G, self.lo, self.hi, self.free, self.d, self.u, self.blocks = ([] for _ in range(7))

    def add(self, G, lo, hi, block, free=None, d=None, u=None):
        m = G.shape[0]
        zeros = lambda k: jnp.zeros((m, k), self.dt)  # noqa: E731
        self.G.append(jnp.concatenate([G, zeros(self.n_z - G.shape[1])], axis=1))
        self.lo.append(lo)
        self.hi.append(hi)
        self.free.append(zeros(self.N * self.n_x) if free is None else free)
        self.d.append(zeros(self.n_y) if d is None else d)
        self.u.append(zeros(self.n_u) if u is None else u)
        self.blocks.append(block)

    def stack(self):
        parts = (self.G, self.lo, self.hi, self.free, self.d, self.u)
        return tuple(jnp.concatenate(v, axis=0) for v in parts), tuple(self.blocks)


def _target_map(A, B, C, dt):
    """``pinv([[I - A, -B], [C, 0]])``: the steady-state target's linear map (see ``CondensedMPC.target``)."""
    n_x, n_u, n_y = A.shape[0], B.shape[1], C.shape[0]
    M = jnp.block([[jnp.eye(n_x, dtype=dt) - A, -B], [C, jnp.zeros((n_y, n_u), dt)]])
    if _concrete(M):
        rank = np.linalg.matrix_rank(np.asarray(M))
        if rank < min(M.shape):
            raise ValueError(
                "the steady-state target is not unique: [[I - A, -B], [C, 0]] has rank "
                f"{rank} < {min(M.shape)} (an integrator or a zero at z = 1)"
            )
    return jnp.linalg.pinv(M)


def condensed_mpc(A, B, Q, R, N: int, P_f=None, u_min=None, u_max=None, x_min=None, x_max=None, *,
                  R_delta=None, du_min=None, du_max=None, soft=None, terminal=None, C=None,
                  y_min=None, y_max=None, E=None) -> CondensedMPC:  # fmt: skip
    """Build the condensed MPC QP of ``x_{k+1} = A x_k + B u_k (+ E w_k)`` (see :class:`CondensedMPC`).

    Args:
        A: ``(n_x, n_x)``; B: ``(n_x, n_u)`` discrete-time model.
        Q: symmetric positive semi-definite weight of ``x`` (``(n_x, n_x)``) or, with ``C``, of
            ``y`` (``(n_y, n_y)``); R: ``(n_u, n_u)`` symmetric positive definite input weight.
        N: horizon (static int >= 1).
        P_f: ``(n_x, n_x)`` terminal weight; default the DARE solution of ``(A, B, C' Q C, R)``, so
            that without active constraints (and ``R_delta = 0``) the first move is the LQR input
            about the target (without ``C``: ``-K (x_0 - r)`` for ``r`` an equilibrium with zero input).
        u_min, u_max: input bounds ``(n_u,)`` or scalars; x_min, x_max: state bounds ``(n_x,)`` or
            scalars, on ``x_1 .. x_N``; ``None``: none (``+-inf``).
        R_delta: ``(n_u, n_u)`` symmetric positive semi-definite weight on the moves
            ``u_k - u_{k-1}`` (``u_{-1}``: the last applied input); default none.
        du_min, du_max: bounds on the moves ``u_k - u_{k-1}`` (``(n_u,)`` or scalars, per sample).
        soft: ``None`` (state and output bounds hard) or ``(l1, quad)``: those bounds soft. Each
            bounded state and output has one slack ``s_i >= 0``, its largest violation over the
            horizon, costing ``2 l1 s_i + quad s_i^2`` in ``J``. With ``l1`` above the sum of the
            multipliers of its bounds in the hard problem, the penalty is exact (the hard solution
            whenever one exists); ``quad`` keeps the cost strictly convex. Raise ``l1`` if soft
            solutions violate bounds that could be met.
        terminal: ``None`` or ``(F, f)``: the hard terminal constraint ``F x_N <= f``
            (``F (n_f, n_x)``, ``f (n_f,)``); a terminal box is ``F = [I; -I]``.
        C: ``(n_y, n_x)`` output matrix: ``Q`` weights ``y = C x + d`` and ``y_min``/``y_max`` bound
            it; the terminal weight and the input cost act about the steady-state target.
        y_min, y_max: output bounds ``(n_y,)`` or scalars on ``y_1 .. y_N`` (need ``C``).
        E: ``(n_x, n_w)`` input matrix of known disturbances ``w`` (previewed in :meth:`~CondensedMPC.qp`).

    Raises:
        ValueError: for wrong shapes, non-finite model or weights, asymmetric or indefinite weights,
            ``N < 1``, a lower bound above its upper bound, bad ``soft`` weights, output bounds without
            ``C``, or (with ``C``) a steady-state target that is not unique.
    """
    if not isinstance(N, (int, np.integer)) or N < 1:
        raise ValueError(f"N must be an integer >= 1, got {N!r}")
    A = _square("A", A)
    n_x = A.shape[0]
    B = _input_matrix(B, n_x)
    n_u = B.shape[1]
    dt = _float_dtype(A, B, Q, R, P_f, R_delta, C, E)
    A, B = _mat("A", A, (n_x, n_x), dt), _mat("B", B, (n_x, n_u), dt)
    if C is None and (y_min is not None or y_max is not None):
        raise ValueError("y_min/y_max bound the outputs y = C x: give C as well")
    Cm = None if C is None else _output_matrix(C, n_x)
    Cm = None if C is None else _mat("C", Cm, Cm.shape, dt)
    n_y = n_x if Cm is None else Cm.shape[0]
    Ew = np.zeros((n_x, 0)) if E is None else _input_matrix(E, n_x, "E")
    Ew = _mat("E", Ew, Ew.shape, dt)
    Q, R = _mat("Q", Q, (n_y, n_y), dt), _mat("R", R, (n_u, n_u), dt)
    _check_symmetric("R", R, positive=True)
    _check_symmetric("Q", Q, semidefinite=True)
    target_map = None if Cm is None else _target_map(A, B, Cm, dt)
    Qx = Q if Cm is None else Cm.T @ Q @ Cm
    P_f = dlqr(A, B, Qx, R).S if P_f is None else _mat("P_f", P_f, (n_x, n_x), dt)
    _check_symmetric("P_f", P_f, semidefinite=True)
    Rd = None if R_delta is None else _mat("R_delta", R_delta, (n_u, n_u), dt)
    if Rd is not None:
        _check_symmetric("R_delta", Rd, semidefinite=True)
    bounds = [_box(name, v, size, dt, d) for name, v, size, d in (
        ("u_min", u_min, n_u, -jnp.inf), ("u_max", u_max, n_u, jnp.inf),
        ("x_min", x_min, n_x, -jnp.inf), ("x_max", x_max, n_x, jnp.inf),
        ("du_min", du_min, n_u, -jnp.inf), ("du_max", du_max, n_u, jnp.inf),
        ("y_min", y_min, n_y, -jnp.inf), ("y_max", y_max, n_y, jnp.inf))]  # fmt: skip
    if _concrete(*bounds) and any(np.any(bounds[i] > bounds[i + 1]) for i in (0, 2, 4, 6)):
        raise ValueError("every lower bound must be <= its upper bound")
    has_rate = du_min is not None or du_max is not None
    has_state = x_min is not None or x_max is not None
    has_output = y_min is not None or y_max is not None
    if soft is not None and not (has_state or has_output):
        raise ValueError("soft= softens the state and output bounds: give x_min/x_max or y_min/y_max")
    n_U = N * n_u

    powers = [jnp.eye(n_x, dtype=dt)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    Sx = jnp.concatenate(powers[1:], axis=0)

    def toeplitz(M):  # response of x_1 .. x_N to an input sequence through M
        zero = jnp.zeros((n_x, M.shape[1]), dt)
        return jnp.block([[powers[i - j] @ M if j <= i else zero for j in range(N)] for i in range(N)])

    Su, Sw = toeplitz(B), toeplitz(Ew)
    Qb = jax.scipy.linalg.block_diag(*([Q] * (N - 1) + [P_f]))
    if Cm is None:
        H = Su.T @ Qb @ Su
    else:  # weights of (y_1 .. y_{N-1}, x_N) pulled back to x_1 .. x_N
        Mb = jax.scipy.linalg.block_diag(*([Cm] * (N - 1) + [jnp.eye(n_x, dtype=dt)]))
        H = Su.T @ (Mb.T @ Qb @ Mb) @ Su
    H = H + jnp.kron(jnp.eye(N, dtype=dt), R)
    D = jnp.eye(n_U, dtype=dt) - jnp.eye(n_U, k=-n_u, dtype=dt)  # U -> (u_k - u_{k-1}), u_{-1} = 0
    Eu = jnp.zeros((n_U, n_u), dt).at[:n_u].set(jnp.eye(n_u, dtype=dt))  # u_{-1} -> its place in D U
    q_delta = jnp.zeros((n_U, n_u), dt)
    if Rd is not None:
        Rdb = jnp.kron(jnp.eye(N, dtype=dt), Rd)
        H = H + D.T @ Rdb @ D
        q_delta = -D.T @ Rdb @ Eu

    soft_on = soft is not None
    n_sx, n_sy = (n_x if soft_on and has_state else 0), (n_y if soft_on and has_output else 0)
    n_s = n_sx + n_sy
    n_z = n_U + n_s
    rows = _Rows(n_z, N, n_x, n_u, n_y, dt)
    tile = lambda v: jnp.tile(v, N)  # noqa: E731
    inf = lambda k: jnp.full(k, jnp.inf, dt)  # noqa: E731
    rows.add(jnp.eye(n_U, dtype=dt), tile(bounds[0]), tile(bounds[1]), (n_u, N))
    if has_rate:
        rows.add(D, tile(bounds[4]), tile(bounds[5]), (n_u, N), u=Eu)
    Cb = jnp.eye(N * n_x, dtype=dt) if Cm is None else jnp.kron(jnp.eye(N, dtype=dt), Cm)
    for on, M, lo_b, hi_b, width, col, d_map in (
        (has_state, jnp.eye(N * n_x, dtype=dt), bounds[2], bounds[3], n_x, n_U, None),
        (has_output, Cb, bounds[6], bounds[7], n_y, n_U + n_sx,
         None if Cm is None else jnp.tile(jnp.eye(n_y, dtype=dt), (N, 1))),
    ):  # fmt: skip
        if not on:
            continue
        G = M @ Su
        if not soft_on:
            rows.add(G, tile(lo_b), tile(hi_b), (width, N), free=M, d=d_map)
            continue
        Es = jnp.zeros((N * width, n_z), dt)
        Es = Es.at[:, col : col + width].set(jnp.tile(jnp.eye(width, dtype=dt), (N, 1)))
        G = jnp.concatenate([G, jnp.zeros((G.shape[0], n_s), dt)], axis=1)
        rows.add(G - Es, -inf(N * width), tile(hi_b), (width, N), free=M, d=d_map)
        rows.add(G + Es, tile(lo_b), inf(N * width), (width, N), free=M, d=d_map)
    if n_s:
        rows.add(jnp.eye(n_z, dtype=dt)[n_U:], jnp.zeros(n_s, dt), inf(n_s), (n_s, 1))
    if terminal is not None:
        F, f = terminal
        F = _mat("terminal F", F, (np.shape(F)[0] if np.ndim(F) == 2 else -1, n_x), dt)
        f = _mat("terminal f", f, (F.shape[0], 1), dt).ravel()
        last = jnp.zeros((F.shape[0], N * n_x), dt).at[:, -n_x:].set(F)
        rows.add(last @ Su, -inf(F.shape[0]), f, (F.shape[0], 1), free=last)
    (G, lo, hi, free, shift_d, shift_u), row_blocks = rows.stack()

    q_soft = jnp.zeros(n_U, dt)
    var_blocks = ((n_u, N),)
    if n_s:
        l1, quad = _soft_weights(soft, dt)
        H = jax.scipy.linalg.block_diag(H, quad * jnp.eye(n_s, dtype=dt))
        q_delta = jnp.concatenate([q_delta, jnp.zeros((n_s, n_u), dt)])
        q_soft = jnp.concatenate([q_soft, jnp.full(n_s, l1, dt)])
        var_blocks += ((n_s, 1),)
    Su_z = jnp.concatenate([Su, jnp.zeros((N * n_x, n_s), dt)], axis=1)
    return CondensedMPC(0.5 * (H + H.T), G, Sx, Su_z, Sw, Qb, q_delta, q_soft, lo, hi, free @ Sx, free,
                        shift_d, shift_u, R, Cm, target_map, int(n_u), var_blocks, row_blocks)  # fmt: skip
