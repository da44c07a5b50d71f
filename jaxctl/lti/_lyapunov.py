"""Lyapunov, Sylvester and Stein equations, differentiable and jit/vmap-safe (python-control conventions).

- ``lyap(A, Q)``: ``A X + X A^T + Q = 0``; ``lyap(A, Q, C)``: ``A X + X Q + C = 0``.
- ``dlyap(A, Q)``: ``A X A^T - X + Q = 0``; ``dlyap(A, Q, C)``: ``A X Q^T - X + C = 0``.

Solved by Kronecker vectorisation and one LU factorisation (``O(n^6)`` flops, meant for ``n <= ~40``; it runs
on any backend); derivatives by a custom JVP that reuses the same LU.

Failures. ``lyap``/``dlyap`` return ``X`` like python-control and, with ``check=True`` (default), raise
:class:`jaxctl.SolverError` (a ``ValueError``) on concrete inputs when the operator is singular (no unique
solution) or ``X`` is not finite. Inside ``jit`` they cannot raise and may return NaN: use
:func:`solve_lyap`/:func:`solve_dlyap`, which return ``X`` with a :class:`LyapunovStatus`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl

from .._internal.checks import _check_symmetric, _concrete, _float_dtype, _mat, _square
from .._status import Status, raise_if_failed

__all__ = ["LyapunovSolution", "LyapunovStatus", "dlyap", "lyap", "solve_dlyap", "solve_lyap"]


class LyapunovStatus(Status):
    """Outcome of a Lyapunov/Sylvester/Stein solve (``status`` of :class:`LyapunovSolution`)."""

    SUCCESS = 0
    SINGULAR = 1
    NONFINITE = 2

    @classmethod
    def _messages(cls) -> dict[int, str]:
        return {
            0: "success",
            1: "the Lyapunov/Sylvester/Stein operator is singular, no unique solution: eigenvalues "
            "lambda_i of A and mu_j of A (Lyapunov) or Q (Sylvester) with lambda_i + mu_j = 0 (lyap) "
            "or lambda_i mu_j = 1 (dlyap)",
            2: "the solution is not finite (non-finite inputs or overflow)",
        }


class LyapunovSolution(NamedTuple):
    """Result of :func:`solve_lyap` / :func:`solve_dlyap`.

    Attributes:
        X: ``(n, n)`` or ``(n, m)`` solution. status: int32 scalar, a :class:`LyapunovStatus` value.
    """

    X: jax.Array
    status: jax.Array

    status_enum = LyapunovStatus


def _sylvester_matrix(A, B):
    """Row-major Kronecker matrix of ``X -> A X + X B``."""
    return jnp.kron(A, jnp.eye(B.shape[0], dtype=A.dtype)) + jnp.kron(jnp.eye(A.shape[0], dtype=A.dtype), B.T)


def _stein_matrix(A, B):
    """Row-major Kronecker matrix of ``X -> A X B - X``."""
    return jnp.kron(A, B.T) - jnp.eye(A.shape[0] * B.shape[0], dtype=A.dtype)


def _lu_solve(lu, C):
    return jsl.lu_solve(lu, -C.reshape(-1)).reshape(C.shape)


def _pivot_ratio(lu):
    """``min |U_ii| / max |U_ii|`` of the LU factor: 0 (or NaN) for a singular operator."""
    d = jnp.abs(jnp.diagonal(lu[0]))
    return jnp.min(d) / jnp.max(d)


def _operator_solver(matrix, d_rhs):
    """``(A, B, C) -> (X, pivot ratio)`` solving ``op(X) + C = 0``, with a JVP reusing the LU."""

    @jax.custom_jvp
    def solve(A, B, C):
        lu = jsl.lu_factor(matrix(A, B))
        return _lu_solve(lu, C), _pivot_ratio(lu)

    @solve.defjvp
    def solve_jvp(primals, tangents):
        (A, B, C), (dA, dB, dC) = primals, tangents
        lu = jsl.lu_factor(matrix(A, B))
        X, ratio = _lu_solve(lu, C), _pivot_ratio(lu)
        return (X, ratio), (_lu_solve(lu, d_rhs(A, B, X, dA, dB, dC)), jnp.zeros_like(ratio))

    return solve


_sylvester_ratio = _operator_solver(_sylvester_matrix, lambda A, B, X, dA, dB, dC: dC + dA @ X + X @ dB)
_stein_ratio = _operator_solver(_stein_matrix, lambda A, B, X, dA, dB, dC: dC + dA @ X @ B + A @ X @ dB)


def _sylvester(A, B, C):
    """``X`` with ``A X + X B + C = 0``; ``A (n, n)``, ``B (m, m)``, ``C (n, m)``."""
    return _sylvester_ratio(A, B, C)[0]


def _stein(A, B, C):
    """``X`` with ``A X B - X + C = 0``; ``A (n, n)``, ``B (m, m)``, ``C (n, m)``."""
    return _stein_ratio(A, B, C)[0]


@jax.jit
def _status(A, B, C, X, ratio):
    tol = C.size * jnp.finfo(X.dtype).eps
    finite_in = jnp.isfinite(A).all() & jnp.isfinite(B).all() & jnp.isfinite(C).all()
    return jnp.select(
        [~finite_in, ~(ratio > tol), ~jnp.isfinite(X).all()],
        [LyapunovStatus.NONFINITE, LyapunovStatus.SINGULAR, LyapunovStatus.NONFINITE],
        LyapunovStatus.SUCCESS,
    ).astype(jnp.int32)


@jax.jit
def _solve_sylvester(A, B, C):
    X, ratio = _sylvester_ratio(A, B, C)
    return LyapunovSolution(X, _status(A, B, C, X, jax.lax.stop_gradient(ratio)))


@jax.jit
def _solve_stein(A, B, C):
    X, ratio = _stein_ratio(A, B, C)
    return LyapunovSolution(X, _status(A, B, C, X, jax.lax.stop_gradient(ratio)))


def _operands(A, Q, C):
    """Validated ``(A, Q, C)``; in the Lyapunov form (``C`` None) ``C`` is ``Q`` (checked symmetric)."""
    A, Q = _square("A", A), _square("Q", Q)
    if A.shape[0] == 0 or Q.shape[0] == 0:
        raise ValueError(f"A and Q must be non-empty, got shapes {A.shape} and {Q.shape}")
    dtype = _float_dtype(A, Q, C)
    A = _mat("A", A, A.shape, dtype)
    if C is None:
        Q = _mat("Q", Q, A.shape, dtype)
        _check_symmetric("Q", Q)
        return A, None, Q
    Q = _mat("Q", Q, Q.shape, dtype)
    return A, Q, _mat("C", C, (A.shape[0], Q.shape[0]), dtype)


def solve_lyap(A, Q, C=None) -> LyapunovSolution:
    """:func:`lyap` with a status: works under ``jit``/``vmap``/``grad`` and never raises on the solve.

    Returns:
        :class:`LyapunovSolution` ``(X, status)``: ``X`` as :func:`lyap`, a :class:`LyapunovStatus`.

    Raises:
        ValueError: bad shapes, non-finite or (Lyapunov form) non-symmetric concrete ``Q``.
    """
    A, Q, C = _operands(A, Q, C)
    return _solve_sylvester(A, A.T if Q is None else Q, C)


def solve_dlyap(A, Q, C=None) -> LyapunovSolution:
    """:func:`dlyap` with a status: works under ``jit``/``vmap``/``grad`` and never raises on the solve.

    Returns:
        :class:`LyapunovSolution` ``(X, status)``: ``X`` as :func:`dlyap`, a :class:`LyapunovStatus`.
    """
    A, Q, C = _operands(A, Q, C)
    return _solve_stein(A, A.T if Q is None else Q.T, C)


def _checked(sol: LyapunovSolution, check: bool):
    if check and _concrete(sol.status):
        raise_if_failed(sol)
    return sol.X


def lyap(A, Q, C=None, *, check=True):
    """Continuous Lyapunov ``A X + X A^T + Q = 0`` or Sylvester ``A X + X Q + C = 0`` equation.

    Args:
        A: ``(n, n)``.
        Q: ``(n, n)`` symmetric for the Lyapunov equation, or ``(m, m)`` (any) when ``C`` is given.
        C: optional ``(n, m)``; selects the Sylvester equation.
        check: on concrete inputs, raise when the solve fails (see Raises).

    Returns:
        X: ``(n, n)`` or ``(n, m)``. Unique when no eigenvalues ``lambda_i`` of ``A`` and ``mu_j`` of ``A``
        (``Q``) have ``lambda_i + mu_j = 0``. Under ``jit`` a singular operator gives NaN silently: use
        :func:`solve_lyap` for the status.

    Raises:
        ValueError: bad shapes, non-finite entries, non-symmetric ``Q`` (Lyapunov form).
        SolverError: (a ``ValueError``) singular operator or non-finite ``X``, on concrete inputs.

    Example:
        >>> import jax.numpy as jnp
        >>> X = lyap(jnp.array([[-1.0]]), jnp.array([[2.0]]))  # -2 X + 2 = 0
        >>> float(X[0, 0])
        1.0
    """
    return _checked(solve_lyap(A, Q, C), check)


def dlyap(A, Q, C=None, *, check=True):
    """Discrete Lyapunov ``A X A^T - X + Q = 0`` or Sylvester ``A X Q^T - X + C = 0`` equation.

    Args:
        A: ``(n, n)``.
        Q: ``(n, n)`` symmetric for the Lyapunov equation, or ``(m, m)`` (any) when ``C`` is given.
        C: optional ``(n, m)``; selects the Sylvester (Stein) equation.
        check: on concrete inputs, raise when the solve fails (see :func:`lyap`).

    Returns:
        X: ``(n, n)`` or ``(n, m)``; unique when no product of eigenvalues ``lambda_i(A) mu_j`` is 1
        (``mu_j`` of ``A``, or of ``Q``). Under ``jit`` use :func:`solve_dlyap` for the status.

    Raises:
        ValueError and SolverError as :func:`lyap`.
    """
    return _checked(solve_dlyap(A, Q, C), check)
