"""Validation and casting helpers for the matrix-equation and LQR modules (host side, before tracing)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def _concrete(*xs) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in xs if x is not None)


def _arr(x):
    """Concrete inputs become NumPy arrays (validated and reshaped on the host, no tiny XLA compiles)."""
    return x if isinstance(x, jax.core.Tracer) else np.asarray(x)


def _float_dtype(*xs):
    dts = [_arr(x).dtype for x in xs if x is not None]
    dts = [d if jnp.issubdtype(d, jnp.inexact) else jnp.result_type(float) for d in dts]
    return jax.dtypes.canonicalize_dtype(np.result_type(*dts))


def _mat(name, M, shape, dtype):
    """Cast ``M`` to a ``dtype`` matrix of ``shape`` (1-D and 0-D promoted), ValueError otherwise."""
    M = _arr(M)
    if M.ndim < 2 and shape[1] == 1 and M.size == shape[0]:
        M = M.reshape(shape)
    elif M.ndim == 0 and shape == (1, 1):
        M = M.reshape(1, 1)
    if M.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {M.shape}")
    if _concrete(M) and not np.all(np.isfinite(np.asarray(M))):
        raise ValueError(f"{name} has non-finite entries")
    return M.astype(dtype)


def _square(name, A):
    A = _arr(A)
    if A.ndim == 0:
        A = A.reshape(1, 1)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"{name} must be a square matrix, got shape {A.shape}")
    return A


def _input_matrix(B, n):
    """``B`` as an ``(n, n_u)`` matrix (a 1-D ``(n,)`` becomes one column), ValueError otherwise."""
    B = _arr(B)
    if B.ndim == 1:
        B = B[:, None]
    if B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"B must have shape ({n}, n_u), got {B.shape}")
    return B


def _check_symmetric(name, M, positive=False, semidefinite=False):
    """ValueError unless concrete ``M`` is symmetric (and positive definite / semi-definite if asked)."""
    if not _concrete(M):
        return
    M = np.asarray(M)
    scale = max(1.0, float(np.max(np.abs(M))))
    if np.max(np.abs(M - M.T)) > 1e-8 * scale:
        raise ValueError(f"{name} must be symmetric")
    if positive or semidefinite:
        low = np.min(np.linalg.eigvalsh(0.5 * (M + M.T)))
        if positive and low <= 0:
            raise ValueError(f"{name} must be symmetric positive definite")
        if semidefinite and low < -1e-10 * scale:
            raise ValueError(f"{name} must be symmetric positive semi-definite")


def _sym(M):
    return 0.5 * (M + M.T)
