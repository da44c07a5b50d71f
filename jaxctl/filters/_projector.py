"""Projector onto the dominant eigenspace of a batch of small Gram matrices, with finite derivatives.

The rank-``r`` truncation of a matrix ``H`` (Eckart-Young) is ``H P`` with ``P = V_r V_r^T`` the
orthogonal projector onto the top-``r`` eigenvectors of the Gram matrix ``G = H^T H`` (``m x m``, small).
:func:`top_subspace` returns an orthonormal basis ``Q`` of that subspace, computed either by
``jnp.linalg.eigh`` or by a warm-started subspace (orthogonal) iteration that only uses batched
matrix products (several times faster on CPU for ``r << m``; see ``benchmarks/lowrank.py``).
:func:`top_subspace_last` is the same for batch-last arrays ``G (m, m, B)``, ``Q (m, r, B)`` (the
Hankel filter's layout), with the orthogonal iteration written as elementwise sums (``_kernels``).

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
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._kernels import chain_sum
from ._kernels import keep as _keep

__all__ = [
    "eigh_subspace",
    "eigh_subspace_last",
    "subspace_iteration_last",
    "top_subspace",
    "top_subspace_last",
]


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


def _subspace_iteration(G: jax.Array, Q0: jax.Array, max_iter: int) -> jax.Array:
    """Orthogonal iteration ``Q <- orth(G Q)`` from ``Q0`` until the subspace stops moving."""
    tol = 100 * float(jnp.finfo(G.dtype).eps)

    def cond(c):
        k, _, change = c
        return (k < max_iter) & (change > tol)

    def body(c):
        k, Q, _ = c
        Qn = _orthonormalise(G @ Q, Q)
        # distance between the subspaces: || Qn - Q (Q^T Qn) ||_F, worst over the batch
        resid = Qn - Q @ (jnp.swapaxes(Q, -1, -2) @ Qn)
        return k + 1, Qn, jnp.max(jnp.sqrt(jnp.sum(resid * resid, (-2, -1))), initial=0.0)

    one = jnp.ones((), G.dtype)
    return jax.lax.while_loop(cond, body, (jnp.int32(0), Q0, one))[1]


@functools.partial(jax.custom_jvp, nondiff_argnums=(2, 3))
def top_subspace(G: jax.Array, Q0: jax.Array, method: str = "eigh", max_iter: int = 200) -> jax.Array:
    """Basis ``Q (..., m, r)`` of the dominant ``r``-dimensional eigenspace of ``G (..., m, m)``.

    Args:
        G: symmetric positive semidefinite matrices ``(..., m, m)``.
        Q0: warm start ``(..., m, r)`` with orthonormal columns (used by ``"subspace"``; its value
            only fixes ``r`` for ``"eigh"``). Not differentiated.
        method: ``"eigh"`` (LAPACK eigendecomposition) or ``"subspace"`` (orthogonal iteration from
            ``Q0`` to ``100 eps`` subspace change, at most ``max_iter`` products).
        max_iter: cap on subspace iterations.

    Returns:
        ``Q`` with orthonormal columns; only ``Q Q^T`` is meaningful (and differentiable, see module).
    """
    if method == "eigh":
        return eigh_subspace(G, Q0.shape[-1])
    if method == "subspace":
        return _subspace_iteration(G, Q0, max_iter)
    raise ValueError(f"method must be 'eigh' or 'subspace', got {method!r}")


def _dP_Q(G: jax.Array, dG: jax.Array, Q: jax.Array) -> jax.Array:
    """``dP Q`` for ``G, dG (..., m, m)`` and ``Q (..., m, r)``: the projector derivative (module doc)."""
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
    return dP @ Q


@top_subspace.defjvp
def _top_subspace_jvp(method, max_iter, primals, tangents):
    G, Q0 = primals
    dG, _ = tangents
    Q = top_subspace(G, Q0, method, max_iter)
    return Q, _dP_Q(G, dG, Q)


# --- batch-last forms (``G (m, m, B)``, ``Q (m, r, B)``) for the Hankel filter, see ``_kernels`` ---


def _to_lead(a: jax.Array) -> jax.Array:
    return jnp.moveaxis(a, -1, 0)


def _to_last(a: jax.Array) -> jax.Array:
    return jnp.moveaxis(a, 0, -1)


def eigh_subspace_last(G: jax.Array, rank: int) -> jax.Array:
    """:func:`eigh_subspace` for batch-last ``G (m, m, B)``: ``(m, rank, B)``."""
    return _to_last(eigh_subspace(_to_lead(G), rank))


def _dots(a: jax.Array, b: jax.Array) -> jax.Array:
    """``sum(a * b, 0)`` over the rows of ``(m, B)`` as elementwise adds."""
    return chain_sum(a[i] * b[i] for i in range(a.shape[0]))


def _matmul_last(G: jax.Array, Q: jax.Array) -> jax.Array:
    """``G @ Q`` per batch column: ``(m, m, B) x (m, r, B) -> (m, r, B)``."""
    return chain_sum(G[:, j, None] * Q[None, j] for j in range(G.shape[1]))


def _orthonormalise_last(Z: jax.Array, Q_old: jax.Array) -> jax.Array:
    """:func:`_orthonormalise` (Gram-Schmidt twice) for batch-last ``Z (m, r, B)``."""
    tiny = jnp.finfo(Z.dtype).tiny
    cols = []
    for q in range(Z.shape[1]):
        z = Z[:, q]
        for _ in range(2 if cols else 0):
            c = _keep(jnp.stack([_dots(v, z) for v in cols]))  # (q, B)
            z = _keep(z - chain_sum(v * c[a] for a, v in enumerate(cols)))
        n = _keep(jnp.sqrt(_dots(z, z))[None])[0]
        ok = n > tiny
        cols.append(jnp.where(ok, z / jnp.where(ok, n, 1), Q_old[:, q]))
    return jnp.stack(cols, 1)


def _distance(Q: jax.Array, Qn: jax.Array) -> jax.Array:
    """``|| Qn - Q (Q^T Qn) ||_F`` per series (the sine of the angle between the subspaces): ``(B,)``."""
    r = Q.shape[1]
    C = _keep(jnp.stack([_dots(Q[:, a], Qn[:, b]) for a in range(r) for b in range(r)]))
    res = [Qn[:, b] - chain_sum(Q[:, a] * C[a * r + b] for a in range(r)) for b in range(r)]
    res = _keep(jnp.stack(res))
    return jnp.sqrt(chain_sum(_dots(v, v) for v in res))


class SubspaceIteration(NamedTuple):
    """Result of :func:`subspace_iteration_last`: basis ``Q (m, r, B)``, ``steps`` taken, ``done (B,)``."""

    Q: jax.Array
    steps: jax.Array
    done: jax.Array


def subspace_iteration_last(G: jax.Array, Q0: jax.Array, max_iter: int, spare: int = 0) -> SubspaceIteration:
    """Orthogonal iteration ``Q <- orth(G Q)`` on batch-last ``G (m, m, B)`` from ``Q0 (m, r, B)``.

    The error shrinks by ``rho = lambda_{r+1} / lambda_r`` per step, so the error of the new basis is
    about ``move * rho``, with ``move`` the subspace's last move and ``rho`` estimated by the ratio of the
    last two moves. A series is done when that predicted error ``move^2 / previous move`` is at most
    ``100 eps``, or, once the move is below ``sqrt(eps)``, when the move stops shrinking (the rounding
    floor, which lies above ``100 eps`` when ``lambda_1 / lambda_r`` is large). The loop runs until at
    most ``spare`` series are not done, or ``max_iter``; in the benchmark, 4-14 steps per Cadzow
    iteration when warm-started from the previous one.

    Returns:
        :class:`SubspaceIteration` ``(Q (m, r, B), steps, done (B,))`` (``steps``: ``int32`` products).
    """
    eps = float(jnp.finfo(G.dtype).eps)
    tol, near = 100 * eps, float(np.sqrt(eps))
    B = G.shape[-1]

    def cond(c):
        k, _, _, done = c
        return (k < max_iter) & (jnp.sum(~done) > spare)

    def body(c):
        k, Q, prev, done = c
        Qn = _orthonormalise_last(_keep(_matmul_last(G, Q)), Q)
        move = _distance(Q, Qn)
        predicted = jnp.where(k > 0, move * move / prev, move)  # error of Qn: move * rho
        done = done | (predicted <= tol) | ((move < near) & (move >= prev))
        return k + 1, Qn, move, done

    inf = jnp.full((B,), jnp.inf, G.dtype)
    k, Q, _, done = jax.lax.while_loop(cond, body, (jnp.int32(0), Q0, inf, jnp.zeros((B,), bool)))
    return SubspaceIteration(Q, k, done)


def finish_by_eigh(G: jax.Array, Q: jax.Array, done: jax.Array, spare: int) -> jax.Array:
    """Replace the basis of up to ``spare`` series that are not ``done`` by LAPACK's: ``Q (m, r, B)``.

    LAPACK costs about as much per series as 45 products at rank 2 (window 12), but only the stragglers
    pay it, and the batch no longer waits for its slowest series (``lambda_{r+1} / lambda_r ~ 1``).
    """
    idx = jnp.nonzero(~done, size=spare, fill_value=G.shape[-1])[0]
    fixed = eigh_subspace_last(jnp.take(G, idx, axis=-1, mode="clip"), Q.shape[1])
    return Q.at[:, :, idx].set(fixed, mode="drop")


_SPARE_DIVISOR = 64


def _spare(B: int, r: int) -> int:
    """How many of ``B`` series :func:`finish_by_eigh` takes: ``ceil(B r / 64)``.

    Tuned on the benchmark (1,000 series, window 12): at rank 2 their LAPACK calls cost about two
    products for the whole batch and save 3-6 products per Cadzow iteration; 8 to 64 series time alike.
    """
    return max(1, -(-B * r // _SPARE_DIVISOR))


@functools.partial(jax.custom_jvp, nondiff_argnums=(2, 3))
def top_subspace_last(
    G: jax.Array, Q0: jax.Array, method: str = "subspace", max_iter: int = 100
) -> jax.Array:
    """:func:`top_subspace` for batch-last ``G (m, m, B)`` and ``Q0 (m, r, B)``: ``Q (m, r, B)``.

    ``"subspace"`` runs :func:`subspace_iteration_last` (elementwise, fuses on CPU) until at most
    :func:`_spare` series are left, then :func:`finish_by_eigh` on those; ``"eigh"`` is LAPACK. Same
    derivative as :func:`top_subspace` (only ``Q Q^T`` is differentiated).
    """
    if method == "eigh":
        return eigh_subspace_last(G, Q0.shape[1])
    if method == "subspace":
        spare = _spare(G.shape[-1], Q0.shape[1])
        it = subspace_iteration_last(G, Q0, max_iter, spare)
        return finish_by_eigh(G, it.Q, it.done, spare)
    raise ValueError(f"method must be 'eigh' or 'subspace', got {method!r}")


@top_subspace_last.defjvp
def _top_subspace_last_jvp(method, max_iter, primals, tangents):
    G, Q0 = primals
    dG, _ = tangents
    Q = top_subspace_last(G, Q0, method, max_iter)
    return Q, _to_last(_dP_Q(_to_lead(G), _to_lead(dG), _to_lead(Q)))
