"""Projector onto the dominant eigenspace of a batch of small Gram matrices, with finite derivatives.

The rank-``r`` truncation of a matrix ``H`` (Eckart-Young) is ``H P`` with ``P = V_r V_r^T`` the
orthogonal projector onto the top-``r`` eigenvectors of the Gram matrix ``G = H^T H`` (``m x m``, small).
:func:`top_subspace` returns an orthonormal basis ``Q`` of that subspace, computed either by
``jnp.linalg.eigh`` or by a warm-started subspace (orthogonal) iteration that only uses batched
matrix products (several times faster on CPU for ``r << m``; see ``benchmarks/lowrank.py``).

Derivatives. The eigenvector derivative of ``eigh`` has terms ``1 / (lambda_i - lambda_j)`` for every
pair, so it is infinite/NaN whenever *any* two eigenvalues coincide (a noiseless rank-``r`` signal has
``m - r`` zero eigenvalues). The projector ``P`` only depends on the gap between the kept and the
discarded eigenvalues; its derivative (Kato; Magnus 1985) is::

    dP = V_n B V_r^T + V_r B^T V_n^T,   B_ji = (v_j^T dG v_i) / (lambda_i - lambda_j),

with ``i`` over kept and ``j`` over discarded eigenvectors. This module defines that as a custom JVP
(``dQ = dP Q``, so ``d(Q Q^T) = dP`` exactly), and sets the coefficient to zero where the gap is below
``eps * m * lambda_max`` (the subspace is not differentiable there), so gradients stay finite.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["top_subspace", "eigh_subspace"]


def eigh_subspace(G: jax.Array, rank: int) -> jax.Array:
    """Orthonormal basis ``(..., m, rank)`` of the top-``rank`` eigenvectors of ``G (..., m, m)``."""
    _, V = jnp.linalg.eigh(G)
    return V[..., -rank:]


def _orthonormalise(Z: jax.Array, Q_old: jax.Array) -> jax.Array:
    """Modified Gram-Schmidt (twice) on the ``r`` columns of ``Z (..., m, r)``; keeps old columns if 0."""
    tiny = jnp.finfo(Z.dtype).tiny
    cols = []
    for q in range(Z.shape[-1]):
        z = Z[..., q]
        for _ in range(2):
            for c in cols:
                z = z - jnp.sum(c * z, -1, keepdims=True) * c
        n = jnp.sqrt(jnp.sum(z * z, -1, keepdims=True))
        ok = n > tiny
        cols.append(jnp.where(ok, z / jnp.where(ok, n, 1), Q_old[..., q]))
    return jnp.stack(cols, -1)


def _subspace_iteration(G: jax.Array, Q0: jax.Array, max_steps: int) -> jax.Array:
    """Orthogonal iteration ``Q <- orth(G Q)`` from ``Q0`` until the subspace stops moving."""
    tol = 100 * float(jnp.finfo(G.dtype).eps)

    def cond(c):
        k, _, change = c
        return (k < max_steps) & (change > tol)

    def body(c):
        k, Q, _ = c
        Qn = _orthonormalise(G @ Q, Q)
        # distance between the subspaces: || Qn - Q (Q^T Qn) ||_F, worst over the batch
        resid = Qn - Q @ (jnp.swapaxes(Q, -1, -2) @ Qn)
        return k + 1, Qn, jnp.max(jnp.sqrt(jnp.sum(resid * resid, (-2, -1))), initial=0.0)

    one = jnp.ones((), G.dtype)
    return jax.lax.while_loop(cond, body, (jnp.int32(0), Q0, one))[1]


@functools.partial(jax.custom_jvp, nondiff_argnums=(2, 3))
def top_subspace(G: jax.Array, Q0: jax.Array, method: str = "eigh", max_steps: int = 200) -> jax.Array:
    """Basis ``Q (..., m, r)`` of the dominant ``r``-dimensional eigenspace of ``G (..., m, m)``.

    Args:
        G: symmetric positive semidefinite matrices ``(..., m, m)``.
        Q0: warm start ``(..., m, r)`` with orthonormal columns (used by ``"subspace"``; its value
            only fixes ``r`` for ``"eigh"``). Not differentiated.
        method: ``"eigh"`` (LAPACK eigendecomposition) or ``"subspace"`` (orthogonal iteration from
            ``Q0`` to ``100 eps`` subspace change, at most ``max_steps`` products).
        max_steps: cap on subspace iterations.

    Returns:
        ``Q`` with orthonormal columns; only ``Q Q^T`` is meaningful (and differentiable, see module).
    """
    if method == "eigh":
        return eigh_subspace(G, Q0.shape[-1])
    if method == "subspace":
        return _subspace_iteration(G, Q0, max_steps)
    raise ValueError(f"method must be 'eigh' or 'subspace', got {method!r}")


@top_subspace.defjvp
def _top_subspace_jvp(method, max_steps, primals, tangents):
    G, Q0 = primals
    dG, _ = tangents
    Q = top_subspace(G, Q0, method, max_steps)
    r, m = Q.shape[-1], G.shape[-1]
    lam, V = jnp.linalg.eigh(G)
    Vn, Vr = V[..., : m - r], V[..., m - r :]
    gap = lam[..., None, m - r :] - lam[..., : m - r, None]  # (..., m - r, r): lambda_i - lambda_j
    floor = np.finfo(np.dtype(G.dtype)).eps * m * jnp.max(jnp.abs(lam), -1)[..., None, None]
    ok = gap > floor
    inv_gap = jnp.where(ok, 1 / jnp.where(ok, gap, 1), 0)
    B = (jnp.swapaxes(Vn, -1, -2) @ dG @ Vr) * inv_gap
    VnBVr = Vn @ B @ jnp.swapaxes(Vr, -1, -2)
    dP = VnBVr + jnp.swapaxes(VnBVr, -1, -2)
    return Q, dP @ Q
