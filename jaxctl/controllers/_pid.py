"""PID in parallel form with derivative filter, anti-windup and output limits; cascades of controllers."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .._controller import Controller

__all__ = ["CascadeState", "PIDState", "cascade", "pid"]

_ANTI_WINDUP = ("none", "clamping", "back_calculation")


class PIDState(NamedTuple):
    """PID state; every field has the controller's channel shape ``(n,)``.

    Attributes:
        integral: the integral term ``I_k`` (already multiplied by ``ki``).
        derivative: the filtered derivative term ``D_k`` (already multiplied by ``kd``).
        previous: the previous derivative input (error or minus the measurement).
        u: the last (limited) output.
    """

    integral: jax.Array
    derivative: jax.Array
    previous: jax.Array
    u: jax.Array


def pid(
    kp,
    ki=0.0,
    kd=0.0,
    dt: float = 1.0,
    *,
    tf=None,
    u_min=None,
    u_max=None,
    anti_windup: str = "back_calculation",
    tracking_gain=None,
    derivative_on: str = "measurement",
    measured=None,
    u_offset=0.0,
) -> Controller:
    """Discrete PID in parallel form, ``u = kp e + ki int e + kd s/(tf s + 1) e``, ``e = r - y``.

    The integral is forward Euler; the filtered derivative is backward Euler
    ``D_k = (tf D_{k-1} + kd (v_k - v_{k-1})) / (tf + dt)`` with ``v = -y`` (``derivative_on=
    "measurement"``: no derivative kick on reference steps) or ``v = e``. All gains broadcast to the
    channel shape ``(n,)`` (decentralised MIMO PID).

    Args:
        kp, ki, kd: proportional, integral (1/time) and derivative (time) gains.
        dt: controller sampling time (time unit of ``ki``/``kd``).
        tf: derivative filter time constant (default ``max(dt, kd / (10 kp))``).
        u_min, u_max: output limits (``None``: unlimited).
        anti_windup: ``"back_calculation"`` (integral corrected by ``tracking_gain * (u_sat - u)``),
            ``"clamping"`` (integration stops while the output is saturated in the error's direction)
            or ``"none"``.
        tracking_gain: back-calculation gain in 1/time (default ``ki / kp`` = 1/Ti, or ``1/dt`` when
            ``kp`` is zero).
        derivative_on: ``"measurement"`` or ``"error"``.
        measured: indices of ``y`` this PID uses (default all of ``y``); the reference has that size
            (or the size of ``y``, and then the same channels of it are used).
        u_offset: constant added to the output before limiting (e.g. the operating-point input).

    Returns:
        A :class:`~jaxctl.Controller` with state :class:`PIDState`.
    """
    if anti_windup not in _ANTI_WINDUP:
        raise ValueError(f"anti_windup must be one of {_ANTI_WINDUP}, got {anti_windup!r}")
    if derivative_on not in ("measurement", "error"):
        raise ValueError(f"derivative_on must be 'measurement' or 'error', got {derivative_on!r}")
    if not float(dt) > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    kp, ki, kd = (jnp.asarray(g, dtype=float) for g in (kp, ki, kd))
    if tf is None:
        tf = jnp.maximum(dt, 0.1 * kd / jnp.where(kp != 0, jnp.abs(kp), 1.0))
    tf = jnp.asarray(tf, dtype=float)
    if tracking_gain is None:
        tracking_gain = jnp.where(kp != 0, ki / jnp.where(kp != 0, kp, 1.0), 1.0 / dt)
    kt = jnp.asarray(tracking_gain, dtype=float)
    idx = None if measured is None else jnp.atleast_1d(jnp.asarray(measured, dtype=jnp.int32))

    def limit(u):
        if u_min is not None:
            u = jnp.maximum(u, u_min)
        if u_max is not None:
            u = jnp.minimum(u, u_max)
        return u

    def signals(y, r):
        if idx is not None:
            r = r[idx] if jnp.shape(r) == jnp.shape(y) else r
            y = y[idx]
        e = jnp.broadcast_to(r, y.shape) - y
        return e, (-y if derivative_on == "measurement" else e)

    def init(y0, r0):
        e, v = signals(y0, r0)
        z = jnp.zeros(jnp.broadcast_shapes(e.shape, kp.shape, ki.shape, kd.shape), e.dtype)
        return PIDState(z, z, jnp.broadcast_to(v, z.shape).astype(e.dtype), z)

    def step(state, y, r, t):
        e, v = signals(y, r)
        D = (tf * state.derivative + kd * (v - state.previous)) / (tf + dt)
        u_raw = kp * e + state.integral + D + u_offset
        u = limit(u_raw)
        increment = ki * e * dt
        if anti_windup == "back_calculation":
            increment = increment + kt * (u - u_raw) * dt
        elif anti_windup == "clamping":
            pushing = ((u_raw > u) & (e > 0)) | ((u_raw < u) & (e < 0))
            increment = jnp.where(pushing, jnp.zeros_like(increment), increment)
        return u, PIDState(state.integral + increment, D, v.astype(e.dtype), u)

    return Controller(init, step)


class CascadeState(NamedTuple):
    """State of a two-level cascade: both controllers' states, the held outer output, a counter."""

    outer: Any
    inner: Any
    setpoint: jax.Array
    count: jax.Array


def cascade(
    outer: Controller,
    inner: Controller,
    every: int = 1,
    to_inner_reference: Callable[[jax.Array, jax.Array], jax.Array] | None = None,
) -> Controller:
    """Compose two controllers: the outer loop's output is the inner loop's reference.

    The inner controller runs at every call (the base sampling time); the outer one every ``every``
    calls, its output held in between. Both see the whole measurement ``y`` (pick channels with
    ``pid(..., measured=...)``). Nest cascades for three loops, e.g. for a motor drive at a 50 us base
    rate::

        speed_loop = cascade(position_p, velocity_pi)                    # both at 1 ms
        drive = cascade(speed_loop, current_pi, every=20,
                        to_inner_reference=lambda iq, r: jnp.array([0.0, iq[0]]))  # (i_d, i_q) refs

    Args:
        outer: controller run at the slow rate on the external reference ``r``.
        inner: controller run at the fast rate on the reference ``to_inner_reference(u_outer, r)``.
        every: outer sampling time in inner samples (static int >= 1).
        to_inner_reference: maps the outer output and external reference to the inner reference
            (default: the outer output itself).
    """
    if int(every) != every or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every}")
    to_ref = to_inner_reference or (lambda u_outer, r: u_outer)

    def init(y0, r0):
        outer_state = outer.init(y0, r0)
        shape = jax.eval_shape(outer.step, outer_state, y0, r0, jnp.zeros((), y0.dtype))[0]
        setpoint = jnp.zeros(shape.shape, shape.dtype)
        inner_state = inner.init(y0, to_ref(setpoint, r0))
        return CascadeState(outer_state, inner_state, setpoint, jnp.zeros((), jnp.int32))

    def step(state, y, r, t):
        sp_new, outer_new = outer.step(state.outer, y, r, t)
        due = state.count % every == 0
        outer_state = jax.tree.map(lambda a, b: jnp.where(due, a, b), outer_new, state.outer)
        setpoint = jnp.where(due, sp_new, state.setpoint)
        u, inner_state = inner.step(state.inner, y, to_ref(setpoint, r), t)
        return u, CascadeState(outer_state, inner_state, setpoint, state.count + 1)

    return Controller(init, step)
