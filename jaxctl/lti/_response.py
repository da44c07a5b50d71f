"""Open-loop time responses of linear plants: forced, step and impulse responses with ``lax.scan``.

**Layout: time-major.** Every signal here is ``(T, n)`` (time first), as in dynamax, trajax and the rest of
jaxctl. python-control returns channels first, ``(n, T)`` (and ``(n_y, n_u, T)`` for MIMO step and
impulse responses): compare with ``y.T`` or ``np.moveaxis(y, 0, -1)``.

A continuous plant is simulated exactly at the sample times of a uniformly spaced time vector ``t``: the
input is held constant between samples (exact ZOH, the default) or interpolated linearly between samples
(``hold="linear"``, exactly what ``control.forced_response`` does for a continuous system).
"""

from __future__ import annotations

import functools
import warnings
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import expm

from .._internal.checks import _is_traced
from .._plant import StateSpace
from ._discretize import c2d_matrices

__all__ = ["TimeResponse", "forced_response", "impulse_response", "step_response"]


class TimeResponse(NamedTuple):
    """Time response, time-major (python-control is channels-first: transpose to compare).

    Attributes:
        t: ``(T,)`` sample times.
        y: ``(T, n_y)`` outputs (``(T, n_y, n_u)`` for step/impulse responses of all inputs).
        x: ``(T, n_x)`` states at the sample times (``(T, n_x, n_u)`` likewise).
    """

    t: jax.Array
    y: jax.Array
    x: jax.Array


def _check_sys(sys) -> None:
    if not isinstance(sys, StateSpace):
        raise ValueError(f"sys must be a jaxctl.StateSpace, got {type(sys).__name__}")


def _time_vector(sys: StateSpace, n_steps: int, t):
    """Return ``(t, h)``: the ``(T,)`` time vector and its sample time (possibly traced)."""
    dtype = sys.A.dtype
    if t is None:
        if sys.dt is None:
            raise ValueError("a continuous plant needs a time vector t (uniformly spaced)")
        return jnp.arange(n_steps, dtype=dtype) * sys.dt, sys.dt
    t = _real_array(t, "t").astype(dtype)
    if t.ndim != 1 or t.shape[0] != n_steps:
        raise ValueError(f"t must have shape ({n_steps},) to match the input, got {t.shape}")
    if n_steps < 2:
        if sys.dt is None:
            raise ValueError("a continuous plant needs at least two time samples")
        return t, sys.dt
    if not _is_traced(t):
        tn = np.asarray(t, dtype=np.float64)
        dts = np.diff(tn)
        h = float(dts[0])
        tol = 1e-9 * abs(h) + 64 * float(jnp.finfo(dtype).eps) * float(np.max(np.abs(tn)))
        if not h > 0 or np.max(np.abs(dts - h)) > tol:
            raise ValueError("t must be uniformly spaced and increasing")
        if sys.dt is not None and abs(h - sys.dt) > tol:
            raise ValueError(f"t is spaced by {h}, but the discrete plant has dt = {sys.dt}")
    if sys.dt is not None:
        return t, sys.dt
    return t, t[1] - t[0]


def _real_array(v, name: str) -> jax.Array:
    """``v`` as a real JAX array; ValueError for non-numeric, complex or (concrete) non-finite values."""
    try:
        v = jnp.asarray(v)
    except TypeError as e:
        raise ValueError(f"{name} must be a real numeric array: {e}") from None
    if jnp.issubdtype(v.dtype, jnp.complexfloating):
        raise ValueError(f"{name} must be real, got dtype {v.dtype}")
    if not _is_traced(v) and not np.all(np.isfinite(np.asarray(v))):
        raise ValueError(f"{name} has non-finite entries")
    return v


def _as_signal(v, n_steps: int | None, width: int, name: str) -> jax.Array:
    v = _real_array(v, name)
    if v.ndim == 1 and width == 1:
        v = v[:, None]
    if v.ndim != 2 or v.shape[1] != width or (n_steps is not None and v.shape[0] != n_steps):
        want = f"({'T' if n_steps is None else n_steps}, {width})"
        raise ValueError(f"{name} must have shape {want} (time-major), got {v.shape}")
    return v


def forced_response(sys: StateSpace, u, x0=None, t=None, *, d=None, hold: str = "zoh") -> TimeResponse:
    r"""Response of a linear plant to an input sequence (python-control ``forced_response``, time-major).

    Discrete plants: ``x[k+1] = A x[k] + B u[k] + E d[k]``, ``y[k] = C x[k] + D u[k]``, ``x[0] = x0``.

    Continuous plants are sampled exactly at ``t_k = t_0 + k h`` (``h = t[1] - t[0]``):

    - ``hold="zoh"``: ``u`` constant on ``[t_k, t_{k+1})``, ``x[k+1] = A_d x[k] + B_d u[k] + E_d d[k]``
      with ``(A_d, B_d, E_d)`` the exact ZOH discretisation (:func:`~jaxctl.c2d`).
    - ``hold="linear"``: ``u`` linear between samples (python-control's algorithm),
      ``x[k+1] = A_d x[k] + B_0 u[k] + B_1 u[k+1]`` from
      ``exp([[A h, B h, 0], [0, 0, I], [0, 0, 0]]) = [[A_d, B_0 + B_1, B_1], ...]``.

    **Time-major**: ``u (T, n_u)`` in, ``y (T, n_y)`` and ``x (T, n_x)`` out; python-control uses
    ``(n, T)``.

    Args:
        sys: :class:`StateSpace`, continuous or discrete.
        u: ``(T, n_u)`` input samples (``(T,)`` allowed when ``n_u == 1``).
        x0: ``(n_x,)`` initial state (default zeros).
        t: ``(T,)`` uniformly spaced times. Required for a continuous plant; for a discrete plant it
            defaults to ``k * dt`` and must be spaced by ``dt`` if given.
        d: ``(T, n_d)`` disturbance samples entering through ``E`` (default zeros), held like ``u``.
        hold: ``"zoh"`` or ``"linear"`` inter-sample input for continuous plants (ignored if discrete).

    Returns:
        :class:`TimeResponse` ``(t (T,), y (T, n_y), x (T, n_x))``.

    Raises:
        ValueError: wrong shapes, a continuous plant without ``t``, non-uniform ``t``, unknown ``hold``.

    Example:
        >>> import jax.numpy as jnp, jaxctl
        >>> from jaxctl.lti import forced_response
        >>> sys = jaxctl.state_space([[0.5]], [[1.0]], dt=1.0)
        >>> forced_response(sys, jnp.ones((3, 1))).y[:, 0].tolist()
        [0.0, 1.0, 1.5]
    """
    _check_sys(sys)
    if hold not in ("zoh", "linear"):
        raise ValueError(f"hold must be 'zoh' or 'linear', got {hold!r}")
    u = _as_signal(u, None, sys.n_u, "u")
    n_steps = u.shape[0]
    if n_steps < 1:
        raise ValueError("u must have at least one sample")
    dtype = sys.A.dtype
    u = u.astype(dtype)
    d = jnp.zeros((n_steps, sys.n_d), dtype) if d is None else _as_signal(d, n_steps, sys.n_d, "d")
    x0 = jnp.zeros((sys.n_x,), dtype) if x0 is None else _real_array(x0, "x0").astype(dtype)
    if x0.shape != (sys.n_x,):
        raise ValueError(f"x0 must have shape ({sys.n_x},), got {x0.shape}")
    t, h = _time_vector(sys, n_steps, t)
    xs = _simulate(sys, u, d.astype(dtype), x0, jnp.asarray(0.0 if sys.dt else h, dtype), hold)
    y = xs @ sys.C.T + u @ sys.D.T
    return TimeResponse(t, y, xs)


@functools.partial(jax.jit, static_argnames=("hold",))
def _simulate(sys: StateSpace, u, d, x0, h, hold: str):
    """States ``(T, n_x)`` at the sample times; jitted so eager calls compile once per shape."""
    dtype = sys.A.dtype
    w = jnp.concatenate([u, d], axis=1)  # all inputs, (T, n_u + n_d)
    n, k = sys.n_x, w.shape[1]
    BE = jnp.concatenate([sys.B, sys.E], axis=1)
    if sys.dt is not None:
        Ad, Bw0, Bw1 = sys.A, BE, None
    elif hold == "zoh":
        dm = c2d_matrices(sys, h, "zoh")
        Ad, Bw0, Bw1 = dm.A, jnp.concatenate([dm.B, dm.E], axis=1), None
    else:
        z = jnp.zeros
        M = jnp.block(
            [
                [sys.A * h, BE * h, z((n, k), dtype)],
                [z((k, n + k), dtype), jnp.eye(k, dtype=dtype)],
                [z((k, n + 2 * k), dtype)],
            ]
        )
        eM = expm(M)
        Ad, Bw1 = eM[:n, :n], eM[:n, n + k :]
        Bw0 = eM[:n, n : n + k] - Bw1

    if Bw1 is None:

        def step(x, wk):
            return Ad @ x + Bw0 @ wk, x

        _, xs = jax.lax.scan(step, x0, w)
        return xs

    def step_lin(x, wk):
        w0, w1 = wk
        return Ad @ x + Bw0 @ w0 + Bw1 @ w1, x

    x_last, xs = jax.lax.scan(step_lin, x0, (w[:-1], w[1:]))
    return jnp.concatenate([xs, x_last[None]], axis=0)


def _steps_and_t(sys: StateSpace, T):
    if isinstance(T, bool):
        raise ValueError(f"T must be a number of steps (int) or a 1-D time vector, got {T!r}")
    if isinstance(T, (int, np.integer)):
        if sys.dt is None:
            raise ValueError("a continuous plant needs a time vector T, not a number of steps")
        if T < 1:
            raise ValueError(f"the number of steps must be >= 1, got {T}")
        return int(T), None
    T = _real_array(T, "T")
    if T.ndim != 1:
        raise ValueError(f"T must be a number of steps (int) or a 1-D time vector, got shape {T.shape}")
    return T.shape[0], T


def _per_input(sys, T, input, x0, kind: str):
    """Step or impulse responses for one input or all inputs (stacked on a last axis)."""
    _check_sys(sys)
    n_steps, t = _steps_and_t(sys, T)
    if input is not None and (
        isinstance(input, bool) or not (isinstance(input, (int, np.integer)) and 0 <= input < sys.n_u)
    ):
        raise ValueError(f"input must be None or an int in [0, {sys.n_u - 1}], got {input!r}")
    if t is not None:
        _time_vector(sys, n_steps, t)  # validate the time vector before tracing
    return _per_input_kernel(sys, t, x0, n_steps, input, kind)


@functools.partial(jax.jit, static_argnames=("n_steps", "input", "kind"))
def _per_input_kernel(sys, t, x0, n_steps, input, kind):
    dtype = sys.A.dtype

    def one(e):
        if kind == "step":
            u, x0_ = jnp.broadcast_to(e, (n_steps, e.shape[0])), x0
        elif sys.dt is None:  # impulse, continuous: x(0+) = B e
            u, x0_ = jnp.zeros((n_steps, e.shape[0]), dtype), sys.B @ e
        else:  # impulse, discrete: unit-area pulse u[0] = e / dt
            u, x0_ = jnp.zeros((n_steps, e.shape[0]), dtype).at[0].set(e / sys.dt), None
        return forced_response(sys, u, x0_, t)

    if input is not None:
        return one(jnp.eye(sys.n_u, dtype=dtype)[input])
    r = jax.vmap(one)(jnp.eye(sys.n_u, dtype=dtype))
    return TimeResponse(r.t[0], jnp.moveaxis(r.y, 0, -1), jnp.moveaxis(r.x, 0, -1))


def step_response(sys: StateSpace, T, *, input: int | None = None, x0=None) -> TimeResponse:
    """Unit-step response (python-control ``step_response``, time-major).

    ``u_j(t) = 1`` for ``t >= 0`` on input ``j`` (the other inputs zero), from ``x0`` (default zeros).

    Args:
        sys: :class:`StateSpace`, continuous or discrete.
        T: number of samples (discrete plants: ``t = k dt``), or a ``(T,)`` uniformly spaced time vector.
        input: one input index, or ``None`` for every input.
        x0: ``(n_x,)`` initial state.

    Returns:
        :class:`TimeResponse`: for one input ``y (T, n_y)``, ``x (T, n_x)``; for all inputs
        ``y (T, n_y, n_u)``, ``x (T, n_x, n_u)`` (python-control: ``(n_y, n_u, T)``).
    """
    return _per_input(sys, T, input, x0, "step")


def impulse_response(sys: StateSpace, T, *, input: int | None = None) -> TimeResponse:
    """Unit-impulse response (python-control ``impulse_response``, time-major), from rest.

    Continuous: ``x(0+) = B e_j``, zero input, so ``y(t) = C e^{A t} B e_j``: the ``D delta(t)`` term is
    dropped, and (as python-control) a ``UserWarning`` says so when a concrete ``D`` is nonzero. Discrete:
    a unit-area impulse ``u_j[0] = 1 / dt`` (python-control's convention; ``scipy.signal.dimpulse`` uses
    ``u_j[0] = 1``, i.e. ``dt`` times this).

    Args and returns as :func:`step_response`.

    Warns:
        UserWarning: continuous plant with ``D != 0`` (the impulse at ``t = 0`` is not in ``y``).
    """
    _check_sys(sys)
    D = sys.D
    if sys.dt is None and not _is_traced(D) and np.any(np.asarray(D) != 0):
        warnings.warn(
            "System has direct feedthrough: D != 0. The infinite impulse D delta(t) at t = 0 does not "
            "appear in the output y.",
            UserWarning,
            stacklevel=2,
        )
    return _per_input(sys, T, input, None, "impulse")
