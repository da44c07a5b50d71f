"""Linear MPC of a discrete LTI plant: a controller that solves :func:`condensed_mpc`'s QP each sample."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._controller import Controller
from .._internal.checks import _mat
from ..lti import dlqe
from ..solvers import QPSettings, QPSolution, QPStatus, solve_qp
from ._mpc_qp import _box, condensed_mpc

__all__ = ["MPCState", "linear_mpc"]

#: Default QP settings of :func:`linear_mpc`: tight tolerances, the rest chosen by the solver (early
#: polish, so that a SUCCESS is the exact active-set solution up to rounding).
MPC_SETTINGS = QPSettings(eps_abs=1e-7, eps_rel=1e-7)


class MPCState(NamedTuple):
    """State of :func:`linear_mpc`.

    Attributes:
        solution: the last QP solution (warm start; its ``status`` and ``iterations`` per sample).
        count: samples taken (int32).
        u_prev: ``(n_u,)`` the input applied at the last sample (``u_{-1}`` of the next QP).
        plan: ``(N, n_u)`` the inputs of the last successful QP; age: samples since it was solved
            (``N``: no plan).
        failures: samples whose QP did not succeed (int32).
        estimate: with ``C``, ``(n_x + n_d,)`` the observer's prediction of ``(x, d)`` for this
            sample, before its measurement; ``(0,)`` with full state measurement.
    """

    solution: QPSolution
    count: jax.Array
    u_prev: jax.Array
    plan: jax.Array
    age: jax.Array
    failures: jax.Array
    estimate: jax.Array


def _disturbance_observer(A, B, C, kind, noise, gain, dt):
    """Augmented model of ``(x, d)`` with a constant disturbance ``d``: ``y = C x + d`` (``kind``
    ``"output"``, ``n_d = n_y``) or ``x+ = A x + B (u + d)`` (``"input"``, ``n_d = n_u``). Returns
    ``(Aa, Ba, Ca, M)`` with ``M`` the filter (measurement-update) gain ``(n_x + n_d, n_y)``."""
    n_x, n_u, n_y = A.shape[0], B.shape[1], C.shape[0]
    if kind == "output":
        n_d = n_y
        Aa = jax.scipy.linalg.block_diag(A, jnp.eye(n_y, dtype=dt))
        Ca = jnp.concatenate([C, jnp.eye(n_y, dtype=dt)], axis=1)
    else:  # "input"
        n_d = n_u
        Aa = jnp.block([[A, B], [jnp.zeros((n_u, n_x), dt), jnp.eye(n_u, dtype=dt)]])
        Ca = jnp.concatenate([C, jnp.zeros((n_y, n_u), dt)], axis=1)
    Ba = jnp.concatenate([B, jnp.zeros((n_d, n_u), dt)])
    if gain is not None:
        return Aa, Ba, Ca, _mat("observer_gain", gain, (n_x + n_d, n_y), dt)
    if noise is None:
        noise = (jax.scipy.linalg.block_diag(jnp.zeros((n_x, n_x), dt), jnp.eye(n_d, dtype=dt)),
                 jnp.eye(n_y, dtype=dt))  # fmt: skip
    W, V = noise
    W, V = _mat("noise W", W, (n_x + n_d,) * 2, dt), _mat("noise V", V, (n_y, n_y), dt)
    P = dlqe(Aa, jnp.eye(n_x + n_d, dtype=dt), Ca, W, V).P
    S = Ca @ P @ Ca.T + V
    return Aa, Ba, Ca, jnp.linalg.solve(S, Ca @ P).T


def linear_mpc(A, B, Q, R, N: int, *, P_f=None, u_min=None, u_max=None, x_min=None, x_max=None,
               R_delta=None, du_min=None, du_max=None, soft=None, terminal=None, u_prev=None,
               C=None, y_min=None, y_max=None, disturbance="output", noise=None, observer_gain=None,
               x_hat0=None, settings: QPSettings = MPC_SETTINGS) -> Controller:  # fmt: skip
    """Linear MPC: each sample solves :func:`condensed_mpc`'s QP and applies ``u_0``.

    **Full state** (no ``C``): ``y = x (n_x,)`` is measured, ``r`` is a state reference ``(n_x,)``
    (or a preview ``(N, n_x)``, flattened ``(N n_x,)`` when it comes from
    :func:`~jaxctl.simulate`), and the input cost is on ``u`` itself: a reference that needs a
    non-zero steady input is reached with an offset, so work in deviation coordinates of the
    equilibrium to track.

    **Output feedback, offset-free** (with ``C``): ``y = C x + d (n_y,)`` is measured and ``r`` is
    an output reference ``(n_y,)`` (or a preview ``(N, n_y)``). A stationary Kalman filter
    estimates ``x`` and a constant disturbance ``d`` (Pannocchia and Rawlings' disturbance model,
    ``d_{k+1} = d_k``); each QP tracks the steady-state target of ``r`` given ``d``, with the input
    cost about the target's input, so constant references are reached without offset under
    constant disturbances and model mismatch. ``disturbance="output"`` (``y = C x + d``, the
    default; needs no eigenvalue of ``A`` at 1) rejects disturbances at the pace of the plant's own
    dynamics, like DMC; ``"input"`` (``x+ = A x + B (u + d)``, needs ``n_u = n_y``) rejects load
    disturbances at the inputs much faster. Input dead times belong in ``(A, B, C)``, for example as shift
    registers (:meth:`jaxctl.plants.GasSweeteningAbsorber.discretize`); ``D`` is taken as zero.

    ``init`` solves the first QP from a cold start, and the first ``step`` starts from its solution;
    every later QP is warm-started from the previous sample's solution shifted one sample ahead
    (:meth:`CondensedMPC.shift`). Its matrices are built once and closed over, so ``jax.vmap``
    over scenarios leaves ``P`` and ``A`` of the QP unbatched and :func:`~jaxctl.solvers.solve_qp`
    takes its shared-matrix batch path.

    Args:
        A, B, Q, R, N, P_f, u_min, u_max, x_min, x_max, R_delta, du_min, du_max, soft, terminal, C,
            y_min, y_max: as :func:`condensed_mpc`.
        u_prev: ``(n_u,)`` the input in effect before the first sample (default zero; for
            ``R_delta`` and the rate bounds).
        disturbance: ``"output"`` or ``"input"``: the observer's disturbance model (with ``C``).
        noise: ``(W, V)``: covariances of the observer's process noise on ``(x, d)``
            (``(n_x + n_d, n_x + n_d)``) and of the measurement noise (``(n_y, n_y)``). Default
            ``W = diag(0, I)``, ``V = I``: the model is trusted and ``d`` absorbs what it misses.
            Raise ``V`` for noisy measurements (slower, smoother estimates).
        observer_gain: ``(n_x + n_d, n_y)`` filter gain ``M`` instead of ``noise``
            (``(x, d) += M (y - C x - d)`` each sample); differentiable.
        x_hat0: ``(n_x,)`` the observer's first state estimate (default zero); ``d`` starts at zero.
        settings: the QP solver's options (default eps 1e-7, every other option the solver's choice).

    Safe action: when a QP does not succeed (any status but SUCCESS, e.g. PRIMAL_INFEASIBLE hard
    state bounds after a disturbance), the controller applies the next input of the last successful
    plan, shifted by the samples since it was solved; once that plan is used up (or before the first
    success), the first move of the unconstrained optimum. Either is projected on the input and rate
    bounds. ``state.failures`` counts such samples; ``state.solution.status`` says which.
    """
    if disturbance not in ("output", "input"):
        raise ValueError(f"disturbance must be 'output' or 'input', got {disturbance!r}")
    input_model = C is not None and disturbance == "input"
    mpc = condensed_mpc(A, B, Q, R, N, P_f, u_min, u_max, x_min, x_max, R_delta=R_delta,
                        du_min=du_min, du_max=du_max, soft=soft, terminal=terminal, C=C,
                        y_min=y_min, y_max=y_max, E=B if input_model else None)  # fmt: skip
    n_u = mpc.n_u
    n_U, n_x = N * n_u, mpc.Sx.shape[1]
    dt = mpc.H.dtype
    u_lo, u_hi = mpc.lo[:n_u], mpc.hi[:n_u]
    du_lo, du_hi = (_box(k, v, n_u, dt, d) for k, v, d in (("du_min", du_min, -jnp.inf),
                                                            ("du_max", du_max, jnp.inf)))  # fmt: skip
    u_first = _box("u_prev", u_prev, n_u, dt, 0.0)
    # first move of the unconstrained optimum -H_UU^{-1} q_U (slacks decouple from U in H)
    first_row = -jnp.linalg.solve(mpc.H[:n_U, :n_U], jnp.eye(n_U, dtype=dt)[:, :n_u]).T
    if mpc.C is None:
        if noise is not None or observer_gain is not None:
            raise ValueError("noise/observer_gain configure the observer of the output-feedback MPC: give C")
        n_y, estimate0 = n_x, jnp.zeros(0, dt)
    else:
        n_y = mpc.C.shape[0]
        Aa, Ba, Ca, M = _disturbance_observer(mpc.Sx[:n_x], mpc.Su[:n_x, :n_u], mpc.C, disturbance,
                                              noise, observer_gain, dt)  # fmt: skip
        x_hat = _box("x_hat0", x_hat0, n_x, dt, 0.0)
        estimate0 = jnp.concatenate([x_hat, jnp.zeros(Aa.shape[0] - n_x, dt)])

    def qp(estimate, y, r, u_last):
        if y.shape != (n_y,) or r.shape not in ((n_y,), (N, n_y), (N * n_y,)):
            raise ValueError(
                f"linear_mpc needs y of shape ({n_y},) and r of shape ({n_y},) or a preview ({N}, {n_y}),"
                f" got {y.shape} and {r.shape}"
            )
        if mpc.C is None:
            return mpc.qp(y, r, u_last), estimate
        xa = estimate + M @ (y - Ca @ estimate)  # measurement update
        if input_model:
            return mpc.qp(xa[:n_x], r, u_last, w=xa[n_x:]), xa
        return mpc.qp(xa[:n_x], r, u_last, d=xa[n_x:]), xa

    def init(y0, r0):
        sol = solve_qp(qp(estimate0, y0, r0, u_first)[0], settings)
        zero = jnp.zeros((), jnp.int32)
        return MPCState(sol, zero, u_first, jnp.zeros((N, n_u), dt), jnp.asarray(N, jnp.int32), zero,
                        estimate0)  # fmt: skip

    def step(state, y, r, t):
        prob, xa = qp(state.estimate, y, r, state.u_prev)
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
        estimate = xa if mpc.C is None else Aa @ xa + Ba @ u  # the observer's prediction
        return u, MPCState(sol, state.count + 1, u, plan, age, state.failures + (~ok).astype(jnp.int32),
                           estimate)  # fmt: skip

    return Controller(init, step)
