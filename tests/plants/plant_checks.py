"""Checks every plant must pass: jit == eager, vmap == loop, grad == finite differences, Jacobian
linearisation == finite differences, and a simulation started at the equilibrium stays there."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from helpers import central_difference

import jaxctl
from jaxctl.lti import linearize


def _with(plant, name, value):
    return dataclasses.replace(plant, **{name: value})


def _zero_d(plant, d):
    return jnp.zeros((plant.n_d,)) if d is None else jnp.asarray(d, float)


def check_jit_vmap_grad(plant, x, u, d=None, param="", values=None, rtol=1e-6):
    """jit == eager; vmap over ``values`` of ``param`` == a loop; grad w.r.t. ``param`` == FD."""
    x, u, d = jnp.asarray(x, float), jnp.asarray(u, float), _zero_d(plant, d)
    t = jnp.asarray(0.0)
    eager = plant.dynamics(x, u, t, d)
    assert np.all(np.isfinite(eager))

    def f(v):
        return _with(plant, param, v).dynamics(x, u, t, d)

    f_jit = jax.jit(f)
    v0 = np.asarray(getattr(plant, param), float)
    np.testing.assert_allclose(f_jit(v0), eager, rtol=1e-12, atol=1e-14)  # jit == eager
    values = jnp.asarray(values, float)
    w = jnp.linspace(1.0, 2.0, eager.shape[0])
    # one compiled program for the batch (vmap) and the gradient
    batched, g = jax.jit(lambda vs, v: (jax.vmap(f)(vs), jax.grad(lambda p: jnp.dot(w, f(p)))(v)))(
        values, jnp.asarray(v0)
    )
    looped = np.stack([np.asarray(f_jit(v)) for v in values])
    np.testing.assert_allclose(batched, looped, rtol=1e-12, atol=1e-14)
    eps = 1e-6 * (float(np.max(np.abs(v0))) or 1.0)
    fd = central_difference(lambda v: np.dot(np.asarray(w), np.asarray(f_jit(v))), v0, eps=eps)
    np.testing.assert_allclose(g, fd, rtol=rtol, atol=1e-9 * max(1.0, float(np.max(np.abs(fd)))))


def check_linearize_fd(plant, x, u, d=None, rtol=1e-6, atol=1e-9):
    """``linearize`` (A, B, C, D, E) equals central finite differences of dynamics/output."""
    x, u, d = jnp.asarray(x, float), jnp.asarray(u, float), _zero_d(plant, d)
    lin = linearize(plant, x, u, d)
    f = jax.jit(lambda x_, u_, d_: plant.dynamics(x_, u_, 0.0, d_))
    g = jax.jit(lambda x_, u_: plant.output(x_, u_, 0.0))

    def jac_fd(fun, z0, eps):
        z0 = np.asarray(z0, float)
        cols = []
        for i in range(z0.size):
            e = np.zeros_like(z0)
            e[i] = eps * max(1.0, abs(z0[i]))
            cols.append((np.asarray(fun(z0 + e)) - np.asarray(fun(z0 - e))) / (2 * e[i]))
        return np.stack(cols, axis=-1) if cols else np.zeros((np.asarray(fun(z0)).size, 0))

    eps = 1e-6
    A = jac_fd(lambda z: f(z, u, d), x, eps)
    B = jac_fd(lambda z: f(x, z, d), u, eps)
    E = jac_fd(lambda z: f(x, u, z), d, eps)
    C = jac_fd(lambda z: g(z, u), x, eps)
    D = jac_fd(lambda z: g(x, z), u, eps)
    for name, fd in zip("ABCDE", (A, B, C, D, E)):
        M = getattr(lin, name)
        scale = max(1.0, float(np.max(np.abs(fd)))) if fd.size else 1.0
        np.testing.assert_allclose(M, fd, rtol=rtol, atol=atol * scale, err_msg=name)
    return lin


def check_equilibrium_holds(plant, x_eq, u_eq, d=None, dt=0.1, steps=50, tol=1e-9, use_simulate=False):
    """``dynamics(x_eq, u_eq) == 0`` and integrating with ``u = u_eq`` stays at ``x_eq``.

    Integrates with ``jaxctl.rk4_step`` in a ``fori_loop`` (cheap to compile), or with ``jaxctl.simulate``
    and a zero state-feedback controller with ``u_offset = u_eq`` when ``use_simulate``.
    """
    x_eq, u_eq, d = jnp.asarray(x_eq, float), jnp.asarray(u_eq, float), _zero_d(plant, d)
    scale = max(1.0, float(jnp.max(jnp.abs(x_eq))))
    rate = plant.dynamics(x_eq, u_eq, 0.0, d)
    np.testing.assert_allclose(rate, 0.0, atol=tol * scale / dt)
    if use_simulate:
        ctrl = jaxctl.state_feedback(jnp.zeros((plant.n_u, plant.n_y)), u_offset=u_eq)
        dist = None if plant.n_d == 0 else jnp.broadcast_to(d, (steps, plant.n_d))
        traj = jaxctl.simulate(plant, ctrl, x_eq, disturbance=dist, dt=dt, steps=steps, u0=u_eq)
        np.testing.assert_allclose(traj.u, jnp.broadcast_to(u_eq, traj.u.shape), atol=1e-12)
        x_end = traj.x_final
    else:

        @jax.jit
        def run(p, x0):
            step = lambda k, x: jaxctl.rk4_step(lambda z, s: p.dynamics(z, u_eq, s, d), x, k * dt, dt)  # noqa: E731
            return jax.lax.fori_loop(0, steps, step, x0)

        x_end = run(plant, x_eq)
    np.testing.assert_allclose(x_end, x_eq, atol=tol * scale * steps)
