"""``simulate``: the closed-loop driver (plant + controller + signals in one ``lax.scan``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._controller import Controller
from ._integrate import rk4_step

__all__ = ["Trajectory", "simulate"]


class Trajectory(NamedTuple):
    """Closed-loop trajectories, TIME-MAJOR (python-control returns channels-first ``(n, T)``; jaxctl
    returns ``(T, n)`` like dynamax and trajax).

    Attributes:
        t: ``(T,)`` plant sample times ``t_k = t0 + k dt``.
        x: ``(T, n_x)`` state at ``t_k``.
        y: ``(T, n_y)`` noise-free output at ``t_k`` (computed with the input applied on ``[t_k, t_k+1)``).
        u: ``(T, n_u)`` input applied on ``[t_k, t_k+1)`` (after saturation and dead time).
        r: ``(T, n_r)`` reference at ``t_k``.
        d: ``(T, n_d)`` disturbance at ``t_k``.
        controller_state: the controller state after each controller sample, leading axis
            ``T // control_every``; the controller's internal signals (diagnostics) live here.
        x_final: ``(n_x,)`` state at ``t0 + T dt``.
    """

    t: jax.Array
    x: jax.Array
    y: jax.Array
    u: jax.Array
    r: jax.Array
    d: jax.Array
    controller_state: Any
    x_final: jax.Array


def _signal(sig, steps: int, n_default: int, dtype, name: str) -> Callable:
    """Turn ``None`` / callable ``sig(t)`` / array ``(steps, n)`` into ``f(k, t) -> (n,)``."""
    if sig is None:
        zero = jnp.zeros((n_default,), dtype)
        return lambda k, t: zero
    if callable(sig):
        return lambda k, t: jnp.atleast_1d(jnp.asarray(sig(t), dtype))
    arr = jnp.asarray(sig, dtype)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] < steps:
        raise ValueError(f"{name} array must be (steps, n) with steps >= {steps}, got {arr.shape}")
    return lambda k, t: arr[k]


def simulate(
    plant,
    controller: Controller,
    x0: jax.Array,
    reference=None,
    disturbance=None,
    dt: float | None = None,
    steps: int = 1000,
    *,
    control_every: int = 1,
    substeps: int = 1,
    u_min=None,
    u_max=None,
    noise=None,
    input_delay: int = 0,
    u0=None,
    t0: float = 0.0,
) -> Trajectory:
    """Simulate ``plant`` in closed loop with ``controller`` for ``steps`` plant samples.

    Each plant sample of length ``dt`` integrates a continuous plant with ``substeps`` RK4 steps (input
    held, disturbance callables evaluated at the RK4 stage times) or applies a discrete plant's update
    once. The controller runs every ``control_every`` plant samples (sampling time ``control_every * dt``)
    and its input is held in between; the whole loop is one ``lax.scan`` (an outer scan over controller
    samples around an inner scan over plant samples), so it jits, vmaps and differentiates.

    Args:
        plant: a jaxctl plant (``dynamics(x, u, t, d)``, ``output(x, u, t)``, ``n_u``, ``n_y``, ``n_d``,
            ``dt``).
        controller: a :class:`~jaxctl.Controller`; ``init(y0, r0)`` is called with the first measurement.
        x0: ``(n_x,)`` initial state.
        reference: ``None`` (zeros of size ``n_y``), a callable ``r(t) -> (n_r,)`` such as a jaxctl
            signal, or an array ``(steps, n_r)`` of samples at the plant rate.
        disturbance: as ``reference``, size ``n_d``; enters as ``plant.dynamics(x, u, t, d)``.
        dt: plant sample time; defaults to (and for a discrete plant must equal) ``plant.dt``.
        steps: number of plant samples ``T`` (static); must be a multiple of ``control_every``.
        control_every: controller sampling time in plant samples (static int >= 1).
        substeps: RK4 sub-steps per plant sample for continuous plants (static int >= 1).
        u_min, u_max: input saturation limits ``(n_u,)`` or scalars (``None``: unlimited).
        noise: measurement noise added to the output the controller sees; ``None``, callable or
            ``(steps, n_y)`` array.
        input_delay: input dead time in plant samples (static int >= 0): the input applied at sample
            ``k`` is the one commanded at ``k - input_delay`` (``u0`` before that).
        u0: ``(n_u,)`` input applied before the first controller sample (default zeros); also the
            input used for the first output.
        t0: start time.

    Returns:
        A :class:`Trajectory` (time-major).

    Example:
        >>> import jax.numpy as jnp, jaxctl
        >>> plant = jaxctl.state_space([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]])
        >>> ctrl = jaxctl.state_feedback(jnp.array([[1.0, 1.7]]))
        >>> traj = jaxctl.simulate(plant, ctrl, jnp.array([1.0, 0.0]), dt=0.01, steps=1000)
        >>> bool(abs(traj.x_final[0]) < 1e-2)
        True
    """
    dt = _check_dt(plant, dt)
    for name, v, lo in (
        ("steps", steps, 1),
        ("control_every", control_every, 1),
        ("substeps", substeps, 1),
        ("input_delay", input_delay, 0),
    ):
        if int(v) != v or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v}")
    if steps % control_every:
        raise ValueError(f"steps ({steps}) must be a multiple of control_every ({control_every})")
    x0 = jnp.asarray(x0)
    dtype = jnp.result_type(float, x0)
    x0 = x0.astype(dtype)
    if x0.ndim != 1:
        raise ValueError(f"x0 must be (n_x,), got shape {x0.shape}; vmap simulate for a batch")
    n_u, n_y, n_d = plant.n_u, plant.n_y, plant.n_d
    ref = _signal(reference, steps, n_y, dtype, "reference")
    dist = _signal(disturbance, steps, n_d, dtype, "disturbance")
    meas_noise = _signal(noise, steps, n_y, dtype, "noise")
    u0 = jnp.zeros((n_u,), dtype) if u0 is None else jnp.broadcast_to(jnp.asarray(u0, dtype), (n_u,))
    lo = None if u_min is None else jnp.broadcast_to(jnp.asarray(u_min, dtype), (n_u,))
    hi = None if u_max is None else jnp.broadcast_to(jnp.asarray(u_max, dtype), (n_u,))

    def saturate(u):
        u = jnp.asarray(u, dtype).reshape((n_u,))
        if lo is not None:
            u = jnp.maximum(u, lo)
        if hi is not None:
            u = jnp.minimum(u, hi)
        return u

    def advance(x, u, k, t):
        if plant.discrete:
            return plant.dynamics(x, u, t, dist(k, t))
        return rk4_step(lambda xs, s: plant.dynamics(xs, u, s, dist(k, s)), x, t, dt, substeps)

    def time(k):
        return t0 + jnp.asarray(k, dtype) * dt

    def plant_sample(carry, k):
        x, buf, u_cmd = carry
        t = time(k)
        if input_delay:
            u, buf = buf[0], jnp.concatenate([buf[1:], u_cmd[None]], axis=0)
        else:
            u = u_cmd
        out = (t, x, plant.output(x, u, t), u, ref(k, t), dist(k, t))
        return (advance(x, u, k, t), buf, u_cmd), out

    def control_sample(carry, j):
        x, cstate, buf, u_last = carry
        k0 = j * control_every
        t = time(k0)
        y_meas = plant.output(x, u_last, t) + meas_noise(k0, t)
        u_cmd, cstate = controller.step(cstate, y_meas, ref(k0, t), t)
        u_cmd = saturate(u_cmd)
        if control_every == 1:  # no inner loop: one plant sample per controller sample
            (x, buf, _), out = plant_sample((x, buf, u_cmd), k0)
            out = jax.tree.map(lambda a: a[None], out)
        else:
            ks = k0 + jnp.arange(control_every)
            (x, buf, _), out = jax.lax.scan(plant_sample, (x, buf, u_cmd), ks)
        u_applied = out[3][-1]
        return (x, cstate, buf, u_applied), (out, cstate)

    y0 = plant.output(x0, u0, time(0)) + meas_noise(0, time(0))
    cstate0 = controller.init(y0, ref(0, time(0)))
    buf0 = jnp.broadcast_to(u0, (input_delay, n_u)) if input_delay else jnp.zeros((0, n_u), dtype)
    n_ctrl = steps // control_every
    (x_final, _, _, _), (out, cstates) = jax.lax.scan(
        control_sample, (x0, cstate0, buf0, u0), jnp.arange(n_ctrl)
    )
    t, x, y, u, r, d = (a.reshape((steps,) + a.shape[2:]) for a in out)
    return Trajectory(t, x, y, u, r, d, cstates, x_final)


def _check_dt(plant, dt) -> float:
    if plant.discrete:
        if dt is not None and not np.isclose(float(dt), float(plant.dt)):
            raise ValueError(f"dt={dt} differs from the discrete plant's sample time {plant.dt}")
        return float(plant.dt)
    if dt is None:
        raise ValueError("dt is required for a continuous-time plant")
    if not float(dt) > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    return float(dt)
