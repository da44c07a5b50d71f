"""Linear MPC of a discrete LTI plant: the condensed QP and a controller that solves it each sample."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._controller import Controller
from .._internal.checks import _check_symmetric, _concrete, _float_dtype, _input_matrix, _mat, _square
from ..lti import dlqr
from ..solvers import QPProblem, QPSettings, QPSolution, solve_qp

__all__ = ["CondensedMPC", "MPCState", "condensed_mpc", "linear_mpc"]

#: Default QP settings of :func:`linear_mpc`: tight tolerances, the rest chosen by the solver (early
#: polish, so that a SUCCESS is the exact active-set solution up to rounding).
MPC_SETTINGS = QPSettings(eps_abs=1e-7, eps_rel=1e-7)


class CondensedMPC(NamedTuple):
    """The condensed MPC QP in the inputs ``U = (u_0, ..., u_{N-1})`` (``n = N n_u``).

    Cost ``sum_{k=1..N} (x_k - r)' Q_k (x_k - r) + sum_{k=0..N-1} u_k' R u_k`` (``Q_N = P_f``), halved:
    ``1/2 U' H U + q' U`` with ``q = S_u' Q_b (S_x x_0 - 1 (x) r)``. Rows ``G U``: the input boxes
    (``N n_u``) and then the state boxes of ``x_1 .. x_N`` (``N n_x``), bounds shifted by the free
    response ``S_x x_0``.

    Attributes:
        H: ``(n, n)`` Hessian; ``G``: ``(m, n)`` constraint matrix ``[I; S_u]``.
        Sx: ``(N n_x, n_x)`` free response; ``Su``: ``(N n_x, n)`` forced response.
        Qb: ``(N n_x, N n_x)`` block-diagonal state weights ``(Q, ..., Q, P_f)``.
        lo, hi: ``(m,)`` bounds for ``x_0 = 0``, ``r = 0`` (``+-inf`` where a bound is absent).
        n_u: number of plant inputs (static).
    """

    H: jax.Array
    G: jax.Array
    Sx: jax.Array
    Su: jax.Array
    Qb: jax.Array
    lo: jax.Array
    hi: jax.Array
    n_u: int

    def qp(self, x0: jax.Array, r: jax.Array) -> QPProblem:
        """The QP for the state ``x0 (n_x,)`` and the state reference ``r (n_x,)``."""
        free = self.Sx @ x0
        q = self.Su.T @ (self.Qb @ (free - jnp.tile(r, self.Sx.shape[0] // r.shape[0])))
        n_in = self.G.shape[0] - free.shape[0]
        shift = jnp.concatenate([jnp.zeros(n_in, free.dtype), free])
        return QPProblem(self.H, q, self.G, self.lo - shift, self.hi - shift)


def _box(name, v, size, dtype, default):
    if v is None:
        return jnp.full(size, default, dtype)
    v = jnp.broadcast_to(jnp.asarray(v, dtype), (size,)) if np.ndim(v) == 0 else jnp.asarray(v, dtype)
    if v.shape != (size,):
        raise ValueError(f"{name} must be a scalar or have shape ({size},), got {v.shape}")
    return v


def condensed_mpc(A, B, Q, R, N: int, P_f=None, u_min=None, u_max=None, x_min=None, x_max=None):
    """Build the condensed MPC QP of ``x_{k+1} = A x_k + B u_k`` (see :class:`CondensedMPC`).

    Args:
        A: ``(n_x, n_x)``; B: ``(n_x, n_u)`` discrete-time model.
        Q: ``(n_x, n_x)`` symmetric positive semi-definite state weight; R: ``(n_u, n_u)`` symmetric
            positive definite input weight.
        N: horizon (static int >= 1).
        P_f: ``(n_x, n_x)`` terminal weight; default the DARE solution of ``(A, B, Q, R)``, so that
            without active constraints the first move is the LQR input ``-K (x_0 - r)`` (for ``r`` an
            equilibrium with zero input).
        u_min, u_max: input bounds ``(n_u,)`` or scalars; x_min, x_max: state bounds ``(n_x,)`` or
            scalars, on ``x_1 .. x_N``; ``None``: none (``+-inf``).

    Raises:
        ValueError: for wrong shapes, non-finite model or weights, asymmetric or indefinite weights,
            ``N < 1`` or a lower bound above its upper bound.
    """
    if not isinstance(N, (int, np.integer)) or N < 1:
        raise ValueError(f"N must be an integer >= 1, got {N!r}")
    A = _square("A", A)
    n_x = A.shape[0]
    B = _input_matrix(B, n_x)
    n_u = B.shape[1]
    dt = _float_dtype(A, B, Q, R, P_f)
    A, B = _mat("A", A, (n_x, n_x), dt), _mat("B", B, (n_x, n_u), dt)
    Q, R = _mat("Q", Q, (n_x, n_x), dt), _mat("R", R, (n_u, n_u), dt)
    _check_symmetric("R", R, positive=True)
    _check_symmetric("Q", Q, semidefinite=True)
    P_f = dlqr(A, B, Q, R).S if P_f is None else _mat("P_f", P_f, (n_x, n_x), dt)
    _check_symmetric("P_f", P_f, semidefinite=True)
    bounds = [_box(name, v, size, dt, d) for name, v, size, d in (
        ("u_min", u_min, n_u, -jnp.inf), ("u_max", u_max, n_u, jnp.inf),
        ("x_min", x_min, n_x, -jnp.inf), ("x_max", x_max, n_x, jnp.inf))]  # fmt: skip
    if _concrete(*bounds) and (np.any(bounds[0] > bounds[1]) or np.any(bounds[2] > bounds[3])):
        raise ValueError("every lower bound must be <= its upper bound")
    powers = [jnp.eye(n_x, dtype=dt)]
    for _ in range(N):
        powers.append(A @ powers[-1])
    Sx = jnp.concatenate(powers[1:], axis=0)
    blocks = [powers[k] @ B for k in range(N)]  # response of x_{j+1+k} to u_j
    zero = jnp.zeros((n_x, n_u), dt)
    Su = jnp.block([[blocks[i - j] if j <= i else zero for j in range(N)] for i in range(N)])
    Qb = jax.scipy.linalg.block_diag(*([Q] * (N - 1) + [P_f]))
    H = Su.T @ Qb @ Su + jnp.kron(jnp.eye(N, dtype=dt), R)
    G = jnp.concatenate([jnp.eye(N * n_u, dtype=dt), Su], axis=0)
    lo = jnp.concatenate([jnp.tile(bounds[0], N), jnp.tile(bounds[2], N)])
    hi = jnp.concatenate([jnp.tile(bounds[1], N), jnp.tile(bounds[3], N)])
    return CondensedMPC(0.5 * (H + H.T), G, Sx, Su, Qb, lo, hi, int(n_u))


class MPCState(NamedTuple):
    """State of :func:`linear_mpc`: the last QP solution (warm start, status, iterations) and a counter."""

    solution: QPSolution
    count: jax.Array


def linear_mpc(A, B, Q, R, N: int, *, P_f=None, u_min=None, u_max=None, x_min=None, x_max=None,
               settings: QPSettings = MPC_SETTINGS) -> Controller:  # fmt: skip
    """Linear MPC with full state measurement: each sample solves :func:`condensed_mpc`'s QP for the
    measured state ``y = x (n_x,)`` and the state reference ``r (n_x,)``, and applies ``u_0``.

    ``init`` solves the first QP from a cold start; every later QP is warm-started from the previous
    sample's solution. Its matrices are built once and closed over, so ``jax.vmap`` over scenarios
    (initial states, references, disturbances) leaves ``P`` and ``A`` of the QP unbatched and
    :func:`~jaxctl.solvers.solve_qp` takes its shared-matrix batch path (one factorisation,
    matrix-matrix iterations). Arguments are those of :func:`condensed_mpc`, plus ``settings`` for the
    QP solver (default: eps 1e-7, every other option the solver's choice). The input cost is on
    ``u`` itself: a state reference that needs a non-zero steady input is reached with an offset, so
    work in deviation coordinates of the equilibrium to track.

    A failed solve (status other than SUCCESS) still applies its ``u_0`` projected on the input bounds;
    ``state.solution.status`` says so, sample by sample.
    """
    mpc = condensed_mpc(A, B, Q, R, N, P_f, u_min, u_max, x_min, x_max)
    n_u = mpc.n_u
    u_lo, u_hi = mpc.lo[:n_u], mpc.hi[:n_u]
    n_x = mpc.Sx.shape[1]

    def qp(y, r):
        if y.shape != (n_x,) or r.shape != (n_x,):
            raise ValueError(f"linear_mpc needs y = x and r of shape ({n_x},), got {y.shape} and {r.shape}")
        return mpc.qp(y, r)

    def init(y0, r0):
        sol = solve_qp(qp(y0, r0), settings)
        return MPCState(sol, jnp.zeros((), jnp.int32))

    def step(state, y, r, t):
        sol = solve_qp(qp(y, r), settings, init=state.solution)
        u = jnp.clip(sol.x[:n_u], u_lo, u_hi)
        return u, MPCState(sol, state.count + 1)

    return Controller(init, step)
