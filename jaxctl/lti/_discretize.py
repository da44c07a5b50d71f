"""Discretisation of continuous linear plants: ZOH, Tustin (with prewarping), Euler and mixed Euler-ZOH.

:func:`c2d` maps a continuous :class:`~jaxctl.StateSpace` to a discrete one with sample time ``dt``; the
disturbance matrix ``E`` is discretised exactly like an extra block of input columns of ``B``.
:func:`c2d_matrices` is the same kernel returning the discrete matrices only, so that ``dt`` itself may be a
traced value (``jax.grad`` with respect to the sample time); the static ``StateSpace.dt`` of :func:`c2d`
needs a concrete number.

Every method is differentiable in ``A``, ``B``, ``C``, ``D``, ``E`` (and ``dt`` via :func:`c2d_matrices`)
and ``vmap``-able over a batch of plants.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.linalg import expm

from .._internal.checks import _is_traced
from .._plant import StateSpace

__all__ = ["DiscreteMatrices", "c2d", "c2d_matrices"]

_ALPHA = {"euler": 0.0, "tustin": 0.5, "bilinear": 0.5, "backward_diff": 1.0}
METHODS = ("zoh", "mezoh", *_ALPHA)


class DiscreteMatrices(NamedTuple):
    """Discrete-time matrices ``x[k+1] = A x[k] + B u[k] + E d[k]``, ``y[k] = C x[k] + D u[k]``."""

    A: jax.Array
    B: jax.Array
    C: jax.Array
    D: jax.Array
    E: jax.Array


def _normalise_blocks(blocks, n: int) -> tuple[tuple[int, ...], ...]:
    """Turn ``blocks`` (sizes or index groups) into index tuples that partition ``range(n)``."""
    if blocks is None:
        raise ValueError("method='mezoh' needs `blocks`: block sizes or groups of state indices")
    if not isinstance(blocks, Sequence) or isinstance(blocks, str) or len(blocks) == 0:
        raise ValueError(f"blocks must be a non-empty sequence of sizes or index groups, got {blocks!r}")
    if all(isinstance(b, (int, np.integer)) for b in blocks):
        sizes = [int(b) for b in blocks]
        if any(s <= 0 for s in sizes) or sum(sizes) != n:
            raise ValueError(f"block sizes {sizes} must be positive and sum to n_x = {n}")
        edges = np.cumsum([0, *sizes])
        return tuple(tuple(range(int(a), int(b))) for a, b in zip(edges[:-1], edges[1:]))
    groups = []
    for g in blocks:
        idx = np.atleast_1d(np.asarray(g))
        if idx.ndim != 1 or idx.size == 0 or not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"each block must be a non-empty group of integer state indices, got {g!r}")
        groups.append(tuple(int(i) for i in idx))
    flat = sorted(i for g in groups for i in g)
    if flat != list(range(n)):
        raise ValueError(f"blocks {groups} do not partition the states 0..{n - 1} (each index exactly once)")
    return tuple(groups)


def _check(sys: StateSpace, method: str, prewarp, blocks):
    if not isinstance(sys, StateSpace):
        raise ValueError(f"sys must be a jaxctl.StateSpace, got {type(sys).__name__}")
    if sys.dt is not None:
        raise ValueError(f"sys is already discrete (dt = {sys.dt}); c2d needs a continuous plant")
    if method not in METHODS:
        raise ValueError(f"unknown discretisation method {method!r}; choose one of {METHODS}")
    if prewarp is not None:
        if method not in ("tustin", "bilinear"):
            raise ValueError(f"prewarp is only meaningful for method='tustin'/'bilinear', not {method!r}")
        if not _is_traced(prewarp) and not float(prewarp) > 0:
            raise ValueError(f"prewarp frequency must be positive (rad per time unit), got {prewarp}")
    if method == "mezoh":
        return _normalise_blocks(blocks, sys.n_x)
    if blocks is not None:
        raise ValueError(f"blocks are only used by method='mezoh', not {method!r}")
    return None


def _check_dt(dt) -> None:
    if _is_traced(dt):
        return
    dt_np = np.asarray(dt)
    if dt_np.ndim != 0 or not np.isfinite(dt_np) or not dt_np > 0:
        raise ValueError(f"dt must be a positive finite scalar, got {dt!r}")


def _integral_expm(A: jax.Array, h: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Return ``(e^{A h}, G)`` with ``G = int_0^h e^{A s} ds``, from one augmented matrix exponential."""
    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    M = jnp.block([[A, eye], [jnp.zeros((n, 2 * n), A.dtype)]]) * h
    eM = expm(M)
    return eM[:n, :n], eM[:n, n:]


def c2d_matrices(sys: StateSpace, dt, method: str = "zoh", *, prewarp=None, blocks=None) -> DiscreteMatrices:
    """Discretise the matrices of a continuous plant; ``dt`` may be traced. See :func:`c2d`.

    Returns:
        :class:`DiscreteMatrices` ``(A, B, C, D, E)`` with the shapes of ``sys``'s matrices.
    """
    groups = _check(sys, method, prewarp, blocks)
    _check_dt(dt)
    return _c2d_kernel(sys, dt, method, prewarp, groups)


@functools.partial(jax.jit, static_argnames=("method", "groups"))
def _c2d_kernel(sys, dt, method, prewarp, groups) -> DiscreteMatrices:
    # jitted so eager calls compile once per shape and method (nested inside an outer jit it is inlined)
    A, B, C, D, E = sys.A, sys.B, sys.C, sys.D, sys.E
    n, m = A.shape[0], B.shape[1]
    dtype = A.dtype
    h = jnp.asarray(dt, dtype=dtype)
    BE = jnp.concatenate([B, E], axis=1)
    eye = jnp.eye(n, dtype=dtype)

    if method == "zoh":
        # exp([[A, [B E]], [0, 0]] h) = [[Ad, [Bd Ed]], [0, I]]
        k = BE.shape[1]
        M = jnp.block([[A, BE], [jnp.zeros((k, n + k), dtype)]]) * h
        eM = expm(M)
        Ad, BEd = eM[:n, :n], eM[:n, n:]
        Cd, Dd = C, D
    elif method == "mezoh":
        # G = blockdiag_i(int_0^h e^{A_ii s} ds): Ad = I + G A (diagonal e^{A_ii h}), [Bd Ed] = G [B E].
        # All G_i come from one exponential of the block-diagonal part of A (blocks do not mix, and the
        # entries outside the blocks stay exactly zero), so the program has a single expm.
        mask = np.zeros((n, n), bool)
        for idx in groups:
            mask[np.ix_(idx, idx)] = True
        _, G = _integral_expm(jnp.where(mask, A, jnp.zeros((), dtype)), h)
        G = jnp.where(mask, G, jnp.zeros((), dtype))
        Ad = eye + G @ A
        BEd = G @ BE
        Cd, Dd = C, D
    else:
        alpha = _ALPHA[method]
        if prewarp is not None:
            w = jnp.asarray(prewarp, dtype=dtype)
            h = 2.0 * jnp.tan(w * h / 2.0) / w
        if alpha == 0.0:
            Ad, BEd, Cd, Dd = eye + h * A, h * BE, C, D
        else:
            ima = eye - alpha * h * A
            Ad = jnp.linalg.solve(ima, eye + (1.0 - alpha) * h * A)
            BEd = jnp.linalg.solve(ima, h * BE)
            Cd = jnp.linalg.solve(ima.T, C.T).T
            Dd = D + alpha * (C @ BEd[:, :m])
    return DiscreteMatrices(Ad, BEd[:, :m], Cd, Dd, BEd[:, m:])


def c2d(sys: StateSpace, dt, method: str = "zoh", *, prewarp=None, blocks=None) -> StateSpace:
    r"""Discretise a continuous plant with sample time ``dt`` (python-control's ``c2d``).

    The disturbance matrix ``E`` is discretised as extra input columns, ``[B_d  E_d] = f([B  E])``.
    With ``h = dt``:

    - ``"zoh"`` (exact for piecewise-constant inputs):
      :math:`\exp\left(\begin{bmatrix}A & B\\0 & 0\end{bmatrix}h\right)=
      \begin{bmatrix}A_d & B_d\\0 & I\end{bmatrix}`, ``C_d = C``, ``D_d = D``.
    - ``"tustin"`` / ``"bilinear"`` (scipy ``cont2discrete`` / python-control conventions):
      ``A_d = (I - hA/2)^{-1}(I + hA/2)``, ``B_d = (I - hA/2)^{-1} h B``, ``C_d = C (I - hA/2)^{-1}``,
      ``D_d = D + C B_d / 2``. With ``prewarp = w`` (rad per time unit) ``h`` is replaced by
      ``2 tan(w dt / 2) / w`` so the frequency response matches at ``w``. (The analogous disturbance
      feed-through ``C E_d / 2`` has no slot in :class:`StateSpace` and is dropped.)
    - ``"euler"`` (forward differences): ``A_d = I + hA``, ``B_d = hB``; ``"backward_diff"``:
      ``A_d = (I - hA)^{-1}``, ``B_d = (I - hA)^{-1} h B``, ``C_d = C A_d``, ``D_d = D + C B_d``.
    - ``"mezoh"``: the mixed Euler-ZOH of Farina, Colaneri and Scattolini (Automatica 2013), seed 002
      Sec. 4. For the state blocks ``i`` given by ``blocks``,
      ``A_ii^d = e^{A_ii h}``, ``G_i = \int_0^h e^{A_ii s} ds``, ``A_ij^d = G_i A_ij`` (``j != i``),
      ``B_i^d = G_i B_i``, ``E_i^d = G_i E_i``; i.e. ``A_d = I + G A``, ``B_d = G B`` with
      ``G = blockdiag(G_i)``, so every zero block of ``A`` and ``B`` stays exactly zero. With one block it
      equals ``"zoh"``; it is exact for each subsystem when the couplings are held constant over a step.

    Args:
        sys: continuous :class:`StateSpace` (``sys.dt is None``) with ``A (n_x, n_x)``, ``B (n_x, n_u)``,
            ``C (n_y, n_x)``, ``D (n_y, n_u)``, ``E (n_x, n_d)``.
        dt: sample time ``h > 0`` in the plant's time unit (a concrete number; use :func:`c2d_matrices`
            to differentiate with respect to ``dt``).
        method: one of ``"zoh"``, ``"tustin"``, ``"bilinear"``, ``"euler"``, ``"backward_diff"``,
            ``"mezoh"``.
        prewarp: prewarping frequency in rad per time unit (Tustin only), or ``None``.
        blocks: for ``"mezoh"`` only: block sizes (``[2, 2]``) or groups of state indices
            (``[[0, 1], [2, 3]]``) that partition ``0..n_x-1``.

    Returns:
        Discrete :class:`StateSpace` with ``dt`` set and the same shapes as ``sys``.

    Raises:
        ValueError: unknown method, non-positive or traced ``dt``, a discrete ``sys``, ``blocks`` that do
            not partition the states, or ``prewarp``/``blocks`` given for a method that does not use them.

    Example:
        >>> import jaxctl
        >>> from jaxctl.lti import c2d
        >>> sysd = c2d(jaxctl.state_space([[-1.0]], [[1.0]]), 0.1)
        >>> round(float(sysd.A[0, 0]), 6), sysd.dt
        (0.904837, 0.1)
    """
    groups = _check(sys, method, prewarp, blocks)
    if _is_traced(dt):
        raise ValueError(
            "c2d needs a concrete dt (StateSpace.dt is static); use c2d_matrices for a traced dt"
        )
    _check_dt(dt)
    Ad, Bd, Cd, Dd, Ed = _c2d_kernel(sys, dt, method, prewarp, groups)
    return StateSpace(Ad, Bd, Cd, Dd, Ed, dt=float(dt))
