"""The one place for argument checks: validation and casting on the host, before tracing.

Every package (lti, solvers, controllers, filters, pose) validates through these helpers, so that a bad
argument gives the same ``ValueError`` everywhere and a traced argument (inside ``jit``/``vmap``/``grad``)
skips the value checks that need concrete data.
"""

from __future__ import annotations

import operator

import jax
import jax.numpy as jnp
import numpy as np


def _is_traced(x) -> bool:
    """Whether ``x`` is a tracer (its values are unknown while ``jit``/``vmap``/``grad`` trace)."""
    return isinstance(x, jax.core.Tracer)


def _concrete(*xs) -> bool:
    """Whether no ``x`` (``None`` ignored) is traced, so that its values can be checked."""
    return not any(_is_traced(x) for x in xs if x is not None)


def concrete_array(a) -> np.ndarray | None:
    """``a`` as a NumPy array, or ``None`` when it is traced."""
    if _is_traced(a):
        return None
    try:
        return np.asarray(a)
    except (jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):
        return None


def as_float_array(x, name: str = "x", min_ndim: int = 1) -> jax.Array:
    """``x`` as a real floating JAX array (integers become the default float dtype)."""
    x = jnp.asarray(x)
    if jnp.issubdtype(x.dtype, jnp.complexfloating) or x.dtype == bool:
        raise ValueError(f"{name} must be real, got dtype {x.dtype}")
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(jnp.zeros(0).dtype)
    if x.ndim < min_ndim:
        raise ValueError(f"{name} must have at least {min_ndim} dimension(s), got shape {x.shape}")
    return x


def check_int(value, name: str, low: int, high: int | None = None) -> int:
    """``value`` as a Python int in ``[low, high]`` or a ``ValueError`` naming the bounds."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    try:
        v = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if v < low or (high is not None and v > high):
        bound = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be {bound}, got {v}")
    return v


def _arr(x):
    """Concrete inputs become NumPy arrays (validated and reshaped on the host, no tiny XLA compiles)."""
    return x if _is_traced(x) else np.asarray(x)


def _numeric(name, M):
    """``M`` as an array (``_arr``); ValueError unless its dtype is numeric or bool."""
    M = _arr(M)
    if not (jnp.issubdtype(M.dtype, jnp.number) or M.dtype == np.bool_):
        raise ValueError(f"{name} must be a numeric array, got dtype {M.dtype}")
    return M


def _float_dtype(*xs):
    dts = [_arr(x).dtype for x in xs if x is not None]
    dts = [d if jnp.issubdtype(d, jnp.inexact) else jnp.result_type(float) for d in dts]
    return jax.dtypes.canonicalize_dtype(np.result_type(*dts))


def _mat(name, M, shape, dtype):
    """Cast ``M`` to a ``dtype`` matrix of ``shape`` (1-D and 0-D promoted), ValueError otherwise."""
    M = _numeric(name, M)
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
    A = _numeric(name, A)
    if A.ndim == 0:
        A = A.reshape(1, 1)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"{name} must be a square matrix, got shape {A.shape}")
    return A


def _input_matrix(B, n, name="B"):
    """``B`` as an ``(n, n_u)`` matrix (a 1-D ``(n,)`` becomes one column, a scalar ``(1, 1)`` when
    ``n == 1``, as in python-control), ValueError otherwise."""
    B = _numeric(name, B)
    if B.ndim == 0 and n == 1:
        B = B.reshape(1, 1)
    elif B.ndim == 1:
        B = B[:, None]
    if B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n}, n_u), got {B.shape}")
    return B


def _output_matrix(C, n, name="C"):
    """``C`` as a ``(n_y, n)`` matrix (a 1-D ``(n,)`` becomes one row, a scalar ``(1, 1)`` when
    ``n == 1``), ValueError otherwise."""
    C = _numeric(name, C)
    if C.ndim == 0 and n == 1:
        C = C.reshape(1, 1)
    elif C.ndim == 1:
        C = C[None, :]
    if C.ndim != 2 or C.shape[1] != n:
        raise ValueError(f"{name} must have shape (n_y, {n}), got {C.shape}")
    return C


def _symmetry_tolerance(M: np.ndarray) -> float:
    """The one symmetry tolerance: ``sqrt(eps)`` of ``M``'s precision times ``max(1, max |M|)``."""
    dtype = M.dtype if np.issubdtype(M.dtype, np.floating) else np.dtype(np.float64)
    return float(np.sqrt(np.finfo(dtype).eps)) * max(1.0, float(np.max(np.abs(M))))


def _check_symmetric(name, M, positive=False, semidefinite=False, hint=""):
    """ValueError unless concrete ``M`` is symmetric (and positive definite / semi-definite if asked).

    ``hint`` is appended to the symmetry message (e.g. how to symmetrise). Semi-definiteness allows
    eigenvalues down to ``-tol`` (:func:`_symmetry_tolerance`); matrices above 500 rows skip it (cost).
    """
    if not _concrete(M):
        return
    M = np.asarray(M)
    if M.size == 0:
        return
    tol = _symmetry_tolerance(M)
    if np.max(np.abs(M - M.T)) > tol:
        raise ValueError(f"{name} must be symmetric{hint}")
    if (positive or semidefinite) and M.shape[0] <= 500:
        low = np.min(np.linalg.eigvalsh(0.5 * (M + M.T)))
        if positive and low <= 0:
            raise ValueError(f"{name} must be symmetric positive definite")
        if semidefinite and low < -tol:
            raise ValueError(f"{name} must be symmetric positive semi-definite")


def _sym(M):
    return 0.5 * (M + M.T)
