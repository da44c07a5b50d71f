"""The (min,+) and (max,+) semirings as XLA ops: product, powers, Kleene star, residuation.

In (min,+) the sum ``a (+) b`` is ``min(a, b)``, the product ``a (x) b`` is ``a + b``, the zero ``eps`` is
``+inf`` and the unit ``e`` is ``0``; (max,+) is the mirror image (``max``, ``eps = -inf``). ``eps`` absorbs
in products (``eps (x) a = eps`` for every ``a``, also for the top element ``-inf`` of (min,+)), so no
``inf - inf`` ever turns into NaN. Every function takes ``semiring="min"`` or ``"max"``.

Derivatives: the results are piecewise linear in the entries (sums of entries chosen by ``min``/``max``).
``jax.grad`` gives the derivative of the chosen terms; at a tie it is JAX's rule for ``min``/``max``,
the mean over the tied terms (a subgradient). Entries equal to ``eps`` never carry a derivative that
reaches a finite result.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from .._status import Status

__all__ = [
    "StarResult",
    "StarStatus",
    "eps",
    "identity",
    "matmul",
    "matrix_power",
    "oplus",
    "otimes",
    "powers",
    "residuate",
    "star",
]

#: Largest ``(n, k, m)`` product formed in one broadcast; bigger products are blocked over ``k``.
_BROADCAST_LIMIT = 1 << 22


def _check(semiring: str) -> bool:
    """``True`` for (min,+), ``False`` for (max,+); anything else raises."""
    if semiring not in ("min", "max"):
        raise ValueError(f"semiring must be 'min' or 'max', got {semiring!r}")
    return semiring == "min"


def eps(semiring: str = "min", dtype=float) -> jax.Array:
    """The semiring's zero (``+inf`` in (min,+), ``-inf`` in (max,+)): the neutral element of ``oplus``."""
    return jnp.asarray(jnp.inf if _check(semiring) else -jnp.inf, dtype)


def identity(n: int, semiring: str = "min", dtype=float) -> jax.Array:
    """The ``(n, n)`` unit matrix: ``e = 0`` on the diagonal, ``eps`` elsewhere."""
    return jnp.where(jnp.eye(n, dtype=bool), jnp.asarray(0, dtype), eps(semiring, dtype))


def oplus(a, b, semiring: str = "min") -> jax.Array:
    """Elementwise semiring sum: ``min(a, b)`` or ``max(a, b)``."""
    return jnp.minimum(a, b) if _check(semiring) else jnp.maximum(a, b)


def otimes(a, b, semiring: str = "min") -> jax.Array:
    """Elementwise semiring product ``a + b``, with ``eps`` absorbing (``eps (x) anything = eps``)."""
    zero = eps(semiring, jnp.result_type(a, b))
    return jnp.where((a == zero) | (b == zero), zero, a + b)


def _reduce(x, axis, is_min):
    return jnp.min(x, axis=axis) if is_min else jnp.max(x, axis=axis)


def matmul(A, B, semiring: str = "min") -> jax.Array:
    """Semiring matrix product ``C_ij = (+)_k A_ik (x) B_kj``.

    Args:
        A: ``(n, k)``.
        B: ``(k, m)`` or a vector ``(k,)`` (then the result is ``(n,)``).
        semiring: ``"min"`` or ``"max"``.

    Returns:
        ``(n, m)`` (or ``(n,)``). Large products are blocked over ``k`` so that memory stays ``O(n m)``.

    Example:
        >>> import jax.numpy as jnp
        >>> A = jnp.array([[0.0, 2.0], [jnp.inf, 1.0]])
        >>> matmul(A, jnp.array([3.0, 0.0])).tolist()
        [2.0, 1.0]
    """
    is_min = _check(semiring)
    A, B = jnp.asarray(A), jnp.asarray(B)
    vector = B.ndim == 1
    B = B[:, None] if vector else B
    if A.ndim != 2 or B.ndim != 2 or A.shape[1] != B.shape[0]:
        raise ValueError(f"matmul: shapes {A.shape} and {B.shape[:1] if vector else B.shape} do not chain")
    n, k = A.shape
    m = B.shape[1]
    if n * k * m <= _BROADCAST_LIMIT:
        C = _reduce(otimes(A[:, :, None], B[None, :, :], semiring), 1, is_min)
    else:
        block = max(1, _BROADCAST_LIMIT // (n * m))
        pad = (-k) % block
        zero = eps(semiring, jnp.result_type(A, B))
        Ap = jnp.pad(A, ((0, 0), (0, pad)), constant_values=zero).reshape(n, -1, block).transpose(1, 0, 2)
        Bp = jnp.pad(B, ((0, pad), (0, 0)), constant_values=zero).reshape(-1, block, m)

        def one_block(C, ab):
            part = _reduce(otimes(ab[0][:, :, None], ab[1][None, :, :], semiring), 1, is_min)
            return oplus(C, part, semiring), None

        C, _ = lax.scan(one_block, jnp.full((n, m), zero), (Ap, Bp))
    return C[:, 0] if vector else C


def matrix_power(A, k: int, semiring: str = "min") -> jax.Array:
    """``A^k`` (``k >= 0`` a Python int; ``A^0`` is the unit matrix) by repeated squaring."""
    if int(k) != k or k < 0:
        raise ValueError(f"matrix_power: k must be an integer >= 0, got {k!r}")
    A = jnp.asarray(A)
    result, base, k = identity(A.shape[0], semiring, A.dtype), A, int(k)
    while k:
        if k & 1:
            result = matmul(result, base, semiring)
        k >>= 1
        if k:
            base = matmul(base, base, semiring)
    return result


def powers(A, K: int, semiring: str = "min", right=None) -> jax.Array:
    """The stack ``[A^0 R, A^1 R, ..., A^K R]``, shape ``(K + 1, n, m)``, in one ``lax.scan``.

    ``right`` is ``R`` (``(n, m)``; the unit matrix when ``None``). Index the stack with a traced integer
    to get a power whose exponent is only known inside ``jit``.
    """
    A = jnp.asarray(A)
    R = identity(A.shape[0], semiring, A.dtype) if right is None else jnp.asarray(right)

    def step(P, _):
        return matmul(A, P, semiring), P

    _, stack = lax.scan(step, R, None, length=int(K) + 1)
    return stack


def residuate(A, b, semiring: str = "min") -> jax.Array:
    """The greatest ``x`` (in the semiring's order) with ``A (x) x`` below ``b``: the residual ``A \\ b``.

    (max,+): the largest ``x`` with ``max_j (A_ij + x_j) <= b_i``, ``x_j = min_i (b_i - A_ij)``.
    (min,+): its order is reversed, so this is the smallest ``x`` with ``min_j (A_ij + x_j) >= b_i``,
    ``x_j = max_i (b_i - A_ij)``. Rows with ``A_ij = eps`` do not constrain ``x_j`` (``x_j = top`` when no
    row does: ``-inf`` in (min,+), ``+inf`` in (max,+)). Used to find the latest (max,+) or the fewest
    (min,+) firings that still meet a target.

    Args:
        A: ``(n, m)``.
        b: ``(n,)`` or ``(n, p)``.
    """
    is_min = _check(semiring)
    A, b = jnp.asarray(A), jnp.asarray(b)
    zero = eps(semiring, jnp.result_type(A, b))
    bb = b[:, None, ...] if b.ndim == 2 else b[:, None]
    AA = A[:, :, None] if b.ndim == 2 else A
    diff = jnp.where(AA == zero, -zero, bb - jnp.where(AA == zero, 0, AA))
    return jnp.max(diff, axis=0) if is_min else jnp.min(diff, axis=0)


class StarStatus(Status):
    """Outcome of :func:`star`."""

    SUCCESS = 0
    ABSORBING_CIRCUIT = 1

    @classmethod
    def _messages(cls) -> dict[int, str]:
        return {
            0: "success",
            1: "star: A has a circuit of negative weight ((min,+)) or positive weight ((max,+)), so "
            "I (+) A (+) A^2 ... does not converge; entries reached through it are -inf ((min,+)) or "
            "+inf ((max,+))",
        }


class StarResult(NamedTuple):
    """``star (n, n)``: ``A* = I (+) A (+) A^2 (+) ...``; ``status ()`` int32 :class:`StarStatus`."""

    star: jax.Array
    status: jax.Array

    status_enum = StarStatus


def star(A, semiring: str = "min") -> StarResult:
    """Kleene star ``A* = I (+) A (+) A^2 (+) ...`` of a square matrix (Floyd-Warshall, ``n`` sweeps).

    The series converges when ``A`` has no absorbing circuit (one of negative total weight in (min,+),
    of positive weight in (max,+)); then ``A* = I (+) A (+) ... (+) A^(n-1)`` and ``x = A* b`` is the least
    ((min,+): greatest in ordinary numbers) solution of ``x = A x (+) b``. Otherwise ``status`` is
    ``ABSORBING_CIRCUIT`` and every entry ``(i, j)`` with a path through such a circuit is the top element
    (``-inf`` / ``+inf``), its exact value in the completed semiring.

    Example:
        >>> import jax.numpy as jnp
        >>> s = star(jnp.array([[jnp.inf, 1.0], [2.0, jnp.inf]]))
        >>> s.star.tolist(), int(s.status)
        ([[0.0, 1.0], [2.0, 0.0]], 0)
    """
    is_min = _check(semiring)
    A = jnp.asarray(A)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"star: A must be square, got shape {A.shape}")
    n = A.shape[0]

    def sweep(k, D):
        return oplus(D, otimes(D[:, k][:, None], D[k, :][None, :], semiring), semiring)

    plus = lax.fori_loop(0, n, sweep, A)  # A+ = A (+) A^2 (+) ... when no circuit absorbs
    diag = jnp.diagonal(plus)
    absorbing = diag < 0 if is_min else diag > 0
    S = oplus(identity(n, semiring, A.dtype), plus, semiring)
    zero = eps(semiring, A.dtype)
    through = jnp.any(absorbing[None, :, None] & (S[:, :, None] != zero) & (S[None, :, :] != zero), axis=1)
    S = jnp.where(through, -zero, S)
    return StarResult(S, jnp.where(jnp.any(absorbing), 1, 0).astype(jnp.int32))
