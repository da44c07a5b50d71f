"""Discrete Kalman filter as pure functions, and an LQG output-feedback controller.

Model (discrete time, time-major sequences ``(T, ...)`` as everywhere in jaxctl)::

    x[k+1] = A x[k] + B u[k] + w[k],   w ~ N(0, Q)      Q (n_x, n_x)
    y[k]   = C x[k] + D u[k] + v[k],   v ~ N(0, R)      R (n_y, n_y)

``kalman_update`` conditions on a measurement, ``kalman_predict`` propagates one step, ``kalman_filter`` runs
both over a sequence with ``lax.scan`` and returns the filtered means/covariances and the log-likelihood.
Process noise entering through ``G`` has ``Q = G QN G^T``. Covariance updates use the Joseph form.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np
from jax import lax

from .._controller import Controller
from .._internal.checks import _float_dtype
from .._plant import StateSpace

__all__ = [
    "KalmanFilterResult",
    "KalmanState",
    "LQGState",
    "kalman_filter",
    "kalman_init",
    "kalman_predict",
    "kalman_update",
    "lqg",
]


class KalmanState(NamedTuple):
    """Gaussian belief: mean ``x (n_x,)`` and covariance ``P (n_x, n_x)``."""

    x: jax.Array
    P: jax.Array


class KalmanFilterResult(NamedTuple):
    """``means (T, n_x)``, ``covariances (T, n_x, n_x)`` of ``x[k] | y[0..k]``; scalar ``log_likelihood``."""

    means: jax.Array
    covariances: jax.Array
    log_likelihood: jax.Array


def kalman_init(x0, P0) -> KalmanState:
    """Prior belief ``x[0] ~ N(x0, P0)``; ``x0 (n_x,)``, ``P0 (n_x, n_x)`` symmetric PSD."""
    x0, P0 = jnp.asarray(x0), jnp.asarray(P0)
    if x0.ndim != 1 or P0.shape != (x0.shape[0],) * 2:
        raise ValueError(f"x0 must be (n,) and P0 (n, n), got {x0.shape} and {P0.shape}")
    dtype = jnp.result_type(x0) if jnp.issubdtype(x0.dtype, jnp.inexact) else jnp.result_type(float)
    return KalmanState(x0.astype(dtype), P0.astype(dtype))


def kalman_predict(state: KalmanState, A, Q, B=None, u=None) -> KalmanState:
    """Time update ``x <- A x + B u``, ``P <- A P A^T + Q``.

    Args:
        state: belief at step ``k``. A: ``(n_x, n_x)``. Q: ``(n_x, n_x)``. B: ``(n_x, n_u)``, u: ``(n_u,)``.
    """
    x = A @ state.x
    if B is not None and u is not None:
        x = x + B @ u
    P = A @ state.P @ A.T + Q
    return KalmanState(x, 0.5 * (P + P.T))


def _innovation(state, y, C, R, D, u):
    e = y - C @ state.x
    if D is not None and u is not None:
        e = e - D @ u
    S = C @ state.P @ C.T + R
    return e, 0.5 * (S + S.T)


def _condition(state, y, C, R, D, u):
    """Measurement update and the log-density of ``y``; one Cholesky factor of ``S = C P C^T + R``."""
    e, S = _innovation(state, y, C, R, D, u)
    n = state.x.shape[0]
    chol = jnp.linalg.cholesky(S)
    rhs = jnp.concatenate([C @ state.P, e[:, None]], axis=1)
    Z = jsl.solve_triangular(chol.T, jsl.solve_triangular(chol, rhs, lower=True), lower=False)
    M = Z[:, :n].T
    IMC = jnp.eye(n, dtype=state.P.dtype) - M @ C
    P = IMC @ state.P @ IMC.T + M @ R @ M.T
    log2pi = float(np.log(2.0 * np.pi))
    ll = -0.5 * (e @ Z[:, n] + 2.0 * jnp.sum(jnp.log(jnp.diag(chol))) + e.shape[0] * log2pi)
    return KalmanState(state.x + M @ e, 0.5 * (P + P.T)), ll


def kalman_update(state: KalmanState, y, C, R, D=None, u=None) -> KalmanState:
    """Measurement update with ``y (n_y,)``: gain ``M = P C^T (C P C^T + R)^{-1}``,
    ``x <- x + M (y - C x - D u)``, ``P <- (I - M C) P (I - M C)^T + M R M^T`` (Joseph form).

    Args:
        state: prior belief. y: ``(n_y,)``. C: ``(n_y, n_x)``. R: ``(n_y, n_y)`` SPD.
        D: ``(n_y, n_u)`` and u: ``(n_u,)`` optional feed-through.
    """
    return _condition(state, y, C, R, D, u)[0]


def kalman_filter(A, C, Q, R, x0, P0, ys, B=None, D=None, us=None) -> KalmanFilterResult:
    """Kalman filter over ``ys (T, n_y)`` (inputs ``us (T, n_u)`` optional), prior ``N(x0, P0)`` on ``x[0]``.

    At each step: update with ``y[k]`` (and ``D u[k]``), record, then predict with ``u[k]``. The
    log-likelihood is ``sum_k log N(y[k]; C x[k|k-1] + D u[k], S[k])``. jit/vmap/grad-safe.
    """
    state = kalman_init(x0, P0)
    ys = jnp.asarray(ys)
    if ys.ndim != 2 or ys.shape[1] != C.shape[0]:
        raise ValueError(f"ys must be (T, {C.shape[0]}), got {ys.shape}")
    if us is None:
        us = jnp.zeros((ys.shape[0], 0 if B is None else B.shape[1]), ys.dtype)
    if B is None:
        B = jnp.zeros((A.shape[0], us.shape[1]), ys.dtype)
    if D is None:
        D = jnp.zeros((C.shape[0], us.shape[1]), ys.dtype)
    return _kalman_scan(A, B, C, D, Q, R, state, ys, us)


@jax.jit
def _kalman_scan(A, B, C, D, Q, R, state, ys, us):
    def step(carry, yu):
        st, ll = carry
        y, u = yu
        st, dll = _condition(st, y, C, R, D, u)
        return (kalman_predict(st, A, Q, B, u), ll + dll), (st.x, st.P)

    init = (state, jnp.zeros((), state.x.dtype))
    (_, ll), (xs, Ps) = lax.scan(step, init, (ys, us))
    return KalmanFilterResult(xs, Ps, ll)


class LQGState(NamedTuple):
    """LQG controller state.

    Attributes:
        x_hat: ``(n_x,)`` a-priori estimate of ``x[k]`` (before ``y[k]`` is used).
        P: ``(n_x, n_x)`` its covariance (time-varying filter; carried unchanged for a stationary ``L``).
        u: ``(n_u,)`` the previous input, held while ``y[k]`` was measured (used for ``D``).
    """

    x_hat: jax.Array
    P: jax.Array
    u: jax.Array


def _plant_matrices(plant):
    if isinstance(plant, StateSpace):
        if plant.dt is None:
            raise ValueError("lqg needs a discrete-time plant; discretise it first")
        return plant.A, plant.B, plant.C, plant.D
    if not isinstance(plant, (tuple, list)) or len(plant) not in (3, 4):
        raise ValueError("plant must be a discrete StateSpace or a tuple (A, B, C[, D])")
    dtype = _float_dtype(*plant)
    A, B, C = (jnp.asarray(M, dtype) for M in plant[:3])
    D = jnp.zeros((C.shape[0], B.shape[1]), dtype) if len(plant) == 3 else jnp.asarray(plant[3], dtype)
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.ndim != 2 or C.shape[1] != n:
        raise ValueError(f"inconsistent plant shapes A {A.shape}, B {B.shape}, C {C.shape}")
    if D.shape != (C.shape[0], B.shape[1]):
        raise ValueError(f"D must be {(C.shape[0], B.shape[1])}, got {D.shape}")
    return A, B, C, D


def lqg(plant, K, L=None, *, N=None, Q=None, R=None, x0=None, P0=None) -> Controller:
    """LQG output feedback ``u[k] = -K x_hat[k] + N r[k]`` around a Kalman state estimate.

    Two estimators:

    - ``L`` given (stationary, e.g. ``L = dlqe(...).L``): predictor form of python-control's ``dlqe``,
      ``u = -K x_hat + N r``, then ``x_hat <- A x_hat + B u + L (y - C x_hat - D u_prev)``; ``P`` unused.
    - ``L=None``: time-varying Kalman filter with noise covariances ``Q (n_x, n_x)``, ``R (n_y, n_y)``: the
      measurement ``y[k]`` updates the estimate first, then ``u = -K x_hat[k|k] + N r`` (current-estimate
      form), then the estimate is predicted with ``u``.

    The measurement ``y[k]`` is taken to include ``D u_prev``, the input held while it was measured, as
    ``jaxctl.simulate`` does (``y = output(x, u_last, t)``); the controller remembers its last command (if an
    actuator saturates, the estimator sees the unsaturated command).

    Args:
        plant: discrete :class:`jaxctl.StateSpace` or a tuple ``(A, B, C[, D])``.
        K: ``(n_u, n_x)`` state-feedback gain (e.g. ``dlqr(...).K``).
        L: ``(n_x, n_y)`` predictor gain, or None for the time-varying filter.
        N: ``(n_u, n_r)`` reference feedforward. Default: the inverse DC gain from ``r`` to ``y`` of the
            state-feedback loop (unit steady-state gain; needs ``n_u == n_y``).
        Q, R: noise covariances (time-varying filter only). x0: ``(n_x,)`` initial estimate (zeros).
        P0: ``(n_x, n_x)`` initial covariance (identity for the filter, zeros otherwise).

    Returns:
        :class:`jaxctl.Controller`; ``init(y0, r0) -> LQGState`` (starts from ``x0``, ignores ``y0``),
        ``step(state, y, r, t) -> (u, state)``.
    """
    A, B, C, D = _plant_matrices(plant)
    n, n_u = A.shape[0], B.shape[1]
    K = jnp.asarray(K, A.dtype)
    if K.shape != (n_u, n):
        raise ValueError(f"K must be ({n_u}, {n}), got {K.shape}")
    if L is not None:
        L = jnp.asarray(L, A.dtype)
        if L.shape != (n, C.shape[0]):
            raise ValueError(f"L must be ({n}, {C.shape[0]}), got {L.shape}")
    else:
        if Q is None or R is None:
            raise ValueError("the time-varying filter (L=None) needs Q and R")
        Q, R = jnp.asarray(Q, A.dtype), jnp.asarray(R, A.dtype)
        if Q.shape != (n, n) or R.shape != (C.shape[0],) * 2:
            raise ValueError(f"Q must be ({n}, {n}) and R {(C.shape[0],) * 2}")
    if N is None:
        if n_u != C.shape[0]:
            raise ValueError("default N needs n_u == n_y; pass N explicitly (zeros for a regulator)")
        dc = (C - D @ K) @ jnp.linalg.solve(jnp.eye(n, dtype=A.dtype) - A + B @ K, B) + D
        N = jnp.linalg.inv(dc)
    N = jnp.asarray(N, A.dtype)
    if N.ndim != 2 or N.shape[0] != n_u:
        raise ValueError(f"N must be ({n_u}, n_r), got {N.shape}")
    x0 = jnp.zeros(n, A.dtype) if x0 is None else jnp.asarray(x0, A.dtype)
    if P0 is None:
        P0 = jnp.eye(n, dtype=A.dtype) if L is None else jnp.zeros((n, n), A.dtype)
    P0 = jnp.asarray(P0, A.dtype)

    def init(y0, r0):
        del y0, r0
        return LQGState(x0, P0, jnp.zeros(n_u, A.dtype))

    def step(state, y, r, t):
        del t
        if L is not None:
            u = -K @ state.x_hat + N @ r
            x_next = A @ state.x_hat + B @ u + L @ (y - C @ state.x_hat - D @ state.u)
            return u, LQGState(x_next, state.P, u)
        post = kalman_update(KalmanState(state.x_hat, state.P), y, C, R, D, state.u)
        u = -K @ post.x + N @ r
        prior = kalman_predict(post, A, Q, B, u)
        return u, LQGState(prior.x, prior.P, u)

    return Controller(init, step)
