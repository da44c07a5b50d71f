"""Batching of the QP solver: ``jax.vmap`` with shared ``P`` and ``A`` takes the batch driver.

``solve_core`` solves one problem through the batch driver with ``B = 1``. It is a
``jax.custom_batching.custom_vmap`` function: when it is vmapped and neither ``P`` nor ``A`` is
batched (the usual case of parameter sweeps and MPC, where only ``q``, ``l``, ``u`` change), the
whole batch goes to :func:`admm_solve` at once: one scaling, one factorisation, matrix-matrix
iterations and a batch-shared rho. Otherwise the single-problem solver is vmapped member-wise.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ._qp_admm import admm_solve
from ._qp_types import QPSettings


def _plain(settings: QPSettings):
    def plain(P, q, A, l, u, x0, z0, y0, rho0):
        r = admm_solve(P, q[None], A, l[None], u[None], x0[None], z0[None], y0[None], rho0, settings)
        return (
            r.x[0], r.y[0], r.z[0], r.status[0], r.iterations[0],
            r.primal_residual[0], r.dual_residual[0], r.duality_gap[0], r.rho,
        )  # fmt: skip

    return plain


def _shared_rho(rho0):
    """One rho for a batch: the geometric mean of the members' finite, positive warm-start rho.

    NaN (the settings' rule, see ``admm_solve``) where no member has one, so that cold or invalid
    members do not pull the batch's rho.
    """
    good = jnp.isfinite(rho0) & (rho0 > 0)
    logs = jnp.where(good, jnp.log(jnp.where(good, rho0, 1.0)), 0.0)
    count = jnp.sum(good).astype(rho0.dtype)
    return jnp.where(count > 0, jnp.exp(jnp.sum(logs) / jnp.maximum(count, 1.0)), jnp.nan)


def _bcast(v, batched, size):
    return v if batched else jnp.broadcast_to(v, (size,) + v.shape)


@functools.lru_cache(maxsize=64)
def make_core(settings: QPSettings):
    """Single-problem solver ``(P, q, A, l, u, x0, z0, y0, rho0) -> tuple`` for ``settings``.

    Returns a function with outputs ``(x (n,), y (m,), z (m,), status, iterations, prim, dual,
    gap, rho)``, all scalars but the first three.
    """
    plain = _plain(settings)
    core = jax.custom_batching.custom_vmap(plain)

    @core.def_vmap
    def _rule(axis_size, in_batched, P, q, A, l, u, x0, z0, y0, rho0):
        Pb, qb, Ab, lb, ub, xb, zb, yb, rb = in_batched
        if settings.shared_batch and not Pb and not Ab:
            rho = _shared_rho(rho0) if rb else rho0
            r = admm_solve(
                P,
                _bcast(q, qb, axis_size),
                A,
                _bcast(l, lb, axis_size),
                _bcast(u, ub, axis_size),
                _bcast(x0, xb, axis_size),
                _bcast(z0, zb, axis_size),
                _bcast(y0, yb, axis_size),
                rho,
                settings,
            )
            out = (
                r.x, r.y, r.z, r.status, r.iterations, r.primal_residual, r.dual_residual,
                r.duality_gap, jnp.broadcast_to(r.rho, (axis_size,)),
            )  # fmt: skip
        else:
            in_axes = tuple(0 if b else None for b in in_batched)
            out = jax.vmap(plain, in_axes=in_axes, axis_size=axis_size)(P, q, A, l, u, x0, z0, y0, rho0)
        return out, (True,) * len(out)

    return core
