"""Lyapunov, Sylvester and Stein equations, differentiable and jit/vmap-safe (python-control conventions).

- ``lyap(A, Q)``: ``A X + X A^T + Q = 0``; ``lyap(A, Q, C)``: ``A X + X Q + C = 0``.
- ``dlyap(A, Q)``: ``A X A^T - X + Q = 0``; ``dlyap(A, Q, C)``: ``A X Q^T - X + C = 0``.

Solved by Kronecker vectorisation and one LU factorisation (``O(n^6)`` flops, meant for ``n <= ~40``; it runs
on any backend); derivatives by a custom JVP that reuses the same LU.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl

from .._internal.checks import _float_dtype, _mat, _square

__all__ = ["dlyap", "lyap"]


def _sylvester_matrix(A, B):
    """Row-major Kronecker matrix of ``X -> A X + X B``."""
    return jnp.kron(A, jnp.eye(B.shape[0], dtype=A.dtype)) + jnp.kron(jnp.eye(A.shape[0], dtype=A.dtype), B.T)


def _stein_matrix(A, B):
    """Row-major Kronecker matrix of ``X -> A X B - X``."""
    return jnp.kron(A, B.T) - jnp.eye(A.shape[0] * B.shape[0], dtype=A.dtype)


def _lu_solve(lu, C):
    return jsl.lu_solve(lu, -C.reshape(-1)).reshape(C.shape)


@jax.custom_jvp
def _sylvester(A, B, C):
    """``X`` with ``A X + X B + C = 0``; ``A (n, n)``, ``B (m, m)``, ``C (n, m)``."""
    return _lu_solve(jsl.lu_factor(_sylvester_matrix(A, B)), C)


@_sylvester.defjvp
def _sylvester_jvp(primals, tangents):
    (A, B, C), (dA, dB, dC) = primals, tangents
    lu = jsl.lu_factor(_sylvester_matrix(A, B))
    X = _lu_solve(lu, C)
    return X, _lu_solve(lu, dC + dA @ X + X @ dB)


@jax.custom_jvp
def _stein(A, B, C):
    """``X`` with ``A X B - X + C = 0``; ``A (n, n)``, ``B (m, m)``, ``C (n, m)``."""
    return _lu_solve(jsl.lu_factor(_stein_matrix(A, B)), C)


@_stein.defjvp
def _stein_jvp(primals, tangents):
    (A, B, C), (dA, dB, dC) = primals, tangents
    lu = jsl.lu_factor(_stein_matrix(A, B))
    X = _lu_solve(lu, C)
    return X, _lu_solve(lu, dC + dA @ X @ B + A @ X @ dB)


_jit_sylvester = jax.jit(_sylvester)
_jit_stein = jax.jit(_stein)


def lyap(A, Q, C=None):
    """Continuous Lyapunov ``A X + X A^T + Q = 0`` or Sylvester ``A X + X Q + C = 0`` equation.

    Args:
        A: ``(n, n)``.
        Q: ``(n, n)`` (symmetric for the Lyapunov equation), or ``(m, m)`` when ``C`` is given.
        C: optional ``(n, m)``; selects the Sylvester equation.

    Returns:
        X: ``(n, n)`` or ``(n, m)``. Unique when no two eigenvalues of ``A`` and ``-A^T`` (``-Q``) coincide.

    Example:
        >>> import jax.numpy as jnp
        >>> X = lyap(jnp.array([[-1.0]]), jnp.array([[2.0]]))  # -2 X + 2 = 0
        >>> float(X[0, 0])
        1.0
    """
    A, Q = _square("A", A), _square("Q", Q)
    dtype = _float_dtype(A, Q, C)
    A = _mat("A", A, A.shape, dtype)
    if C is None:
        Q = _mat("Q", Q, A.shape, dtype)
        return _jit_sylvester(A, A.T, Q)
    Q = _mat("Q", Q, Q.shape, dtype)
    return _jit_sylvester(A, Q, _mat("C", C, (A.shape[0], Q.shape[0]), dtype))


def dlyap(A, Q, C=None):
    """Discrete Lyapunov ``A X A^T - X + Q = 0`` or Sylvester ``A X Q^T - X + C = 0`` equation.

    Args:
        A: ``(n, n)``.
        Q: ``(n, n)`` (symmetric for the Lyapunov equation), or ``(m, m)`` when ``C`` is given.
        C: optional ``(n, m)``; selects the Sylvester (Stein) equation.

    Returns:
        X: ``(n, n)`` or ``(n, m)``; unique when no product of eigenvalues ``lambda_i(A) lambda_j(Q)`` is 1.
    """
    A, Q = _square("A", A), _square("Q", Q)
    dtype = _float_dtype(A, Q, C)
    A = _mat("A", A, A.shape, dtype)
    if C is None:
        Q = _mat("Q", Q, A.shape, dtype)
        return _jit_stein(A, A.T, Q)
    Q = _mat("Q", Q, Q.shape, dtype)
    return _jit_stein(A, Q.T, _mat("C", C, (A.shape[0], Q.shape[0]), dtype))
