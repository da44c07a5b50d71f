"""Continuous and discrete algebraic Riccati equations, differentiable and jit/vmap-safe.

Conventions and return orders follow python-control (``control.care``, ``dare``):

- ``care``: ``A^T X + X A - (X B + S) R^{-1} (B^T X + S^T) + Q = 0``, ``G = R^{-1} (B^T X + S^T)``.
- ``dare``: ``A^T X A - X - (A^T X B + S)(B^T X B + R)^{-1}(B^T X A + S^T) + Q = 0``,
  ``G = (B^T X B + R)^{-1} (B^T X A + S^T)``.

Algorithms. Both equations are solved by the structured doubling algorithm (SDA, Chu, Fan & Lin 2005); each
iteration runs in one ``lax.while_loop``. The CARE starts from the matrix sign function of the Hamiltonian
(Newton iteration with determinant scaling, Byers 1987), which gives an estimate ``Z``; the SDA then solves
for ``X - Z`` on the Cayley-transformed Hamiltonian, which stays accurate when eigenvalues lie close to the
imaginary axis. For the DARE, a singular or indefinite ``R`` is handled by the substitution ``X = Y + z I``,
which makes the weight ``R + z B^T B`` definite without changing the closed loop; only ``R + B^T X B`` must be
nonsingular. Both finish with one Newton (Kleinman / Hewer) refinement step. Derivatives are implicit
(``jax.custom_jvp``; reverse mode works by transposition): the tangent ``dX`` solves the closed-loop Lyapunov
(CARE) or Stein (DARE) equation ``Acl^T dX + dX Acl + dF = 0`` / ``Acl^T dX Acl - dX + dF = 0`` with
``Acl = A - B G`` and ``dF`` the derivative of the Riccati residual at fixed ``X``; the iteration is never
unrolled.

Failures. ``solve_care``/``solve_dare`` return a :class:`RiccatiSolution` with a ``status``
(:class:`RiccatiStatus`), iteration count and relative residual; these work inside ``jit``. ``care``/``dare``
return python-control's ``(X, L, G)`` with a ``status`` attribute (:class:`CareResult`, :class:`DareResult`)
and, with ``check=True`` (default), raise :class:`jaxctl.SolverError` (a ``ValueError``) when called on
concrete (non-traced) inputs whose solution failed (e.g. an unstabilisable pair). Inside ``jit``/``vmap``/
``grad`` nothing can raise: read ``status`` (and :func:`jaxctl.raise_if_failed` outside jit).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl
import numpy as np
from jax import lax

from .._internal.checks import _check_symmetric, _concrete, _float_dtype, _input_matrix, _mat, _square, _sym
from .._status import raise_if_failed
from ._lyapunov import _stein, _sylvester
from ._results import CareResult, DareResult, RiccatiStatus

__all__ = [
    "CareResult",
    "DareResult",
    "RiccatiSolution",
    "RiccatiStatus",
    "care",
    "dare",
    "solve_care",
    "solve_dare",
]


class RiccatiSolution(NamedTuple):
    """Full result of :func:`solve_care` / :func:`solve_dare`.

    Attributes:
        X: ``(n, n)`` stabilising solution. L: ``(n,)`` complex closed-loop eigenvalues. G: ``(m, n)`` gain.
        status: int32 scalar, a :class:`RiccatiStatus` value. iterations: int32 iterations used.
        residual: relative residual ``||F(X)||_F / sum_i ||F_i||_F`` (``F_i`` the terms of the Riccati
            residual ``F``); ``INACCURATE`` when above ``sqrt(eps)``.
    """

    X: jax.Array
    L: jax.Array
    G: jax.Array
    status: jax.Array
    iterations: jax.Array
    residual: jax.Array

    status_enum = RiccatiStatus


def _solve(M, b):
    """``M^{-1} b`` by LU (differentiable and transposable; lighter to compile than ``jnp.linalg.solve``)."""
    return jsl.lu_solve(jsl.lu_factor(M), b)


def _care_residual(X, A, B, Q, R, S):
    P = X @ B + S
    return A.T @ X + X @ A - P @ _solve(R, P.T) + Q


def _dare_residual(X, A, B, Q, R, S):
    P = A.T @ X @ B + S
    return A.T @ X @ A - X - P @ _solve(B.T @ X @ B + R, P.T) + Q


def _residual_scale(discrete, X, A, B, Q, R, S):
    """Sum of the norms of the residual's terms, so ``||F|| / scale`` is a relative backward error."""
    nrm = jnp.linalg.norm
    if discrete:
        P = A.T @ X @ B + S
        quad = P @ _solve(B.T @ X @ B + R, P.T)
        return nrm(A.T @ X @ A) + nrm(X) + nrm(quad) + nrm(Q) + jnp.finfo(X.dtype).tiny
    P = X @ B + S
    quad = P @ _solve(R, P.T)
    return 2.0 * nrm(A.T @ X) + nrm(quad) + nrm(Q) + jnp.finfo(X.dtype).tiny


def _care_gain(X, A, B, R, S):
    return _solve(R, B.T @ X + S.T)


def _dare_gain(X, A, B, R, S):
    return _solve(B.T @ X @ B + R, B.T @ X @ A + S.T)


def _reduce_cross_term(A, B, Q, R, S):
    """``A - B R^{-1} S^T``, ``B R^{-1} B^T``, ``Q - S R^{-1} S^T`` (removes the cross weight)."""
    Ri = _solve(R, jnp.concatenate([B.T, S.T], axis=1))
    RiBt, RiSt = Ri[:, : A.shape[0]], Ri[:, A.shape[0] :]
    return A - B @ RiSt, _sym(B @ RiBt), _sym(Q - S @ RiSt)


def _iterate(step, state, tol, max_iter):
    """The one ``while_loop`` driver: ``step(state) -> (state, err)`` until converged, plus one step.

    Converged: ``err <= tol``, or stagnation at rounding level (``err <= sqrt(eps)`` and no longer halving,
    typical of ill-conditioned problems). One more step after convergence polishes the quadratically
    convergent iterate. Stops early on a non-finite ``err``. Returns ``(state, iterations, converged)``.
    """
    dtype = jax.tree_util.tree_leaves(state)[0].dtype
    small = float(np.sqrt(jnp.finfo(dtype).eps))

    def cond(c):
        _, err, _, k, polished = c
        return ~polished & (k < max_iter) & ((k == 0) | jnp.isfinite(err))

    def body(c):
        st, err, prev, k, _ = c
        converged = (err <= tol) | ((err <= small) & (err >= 0.5 * prev))
        st, new_err = step(st)
        return st, new_err, err, k + 1, converged

    inf = jnp.asarray(jnp.inf, dtype)
    init = (state, inf, inf, jnp.asarray(0, jnp.int32), jnp.asarray(False))
    st, _, _, k, converged = lax.while_loop(cond, body, init)
    return st, k, converged


def _rel_change(new, old):
    tiny = jnp.finfo(new.dtype).tiny
    return jnp.sum(jnp.abs(new - old)) / jnp.maximum(jnp.sum(jnp.abs(new)), tiny)


def _sda(A0, G0, H0, tol, max_iter):
    """Structured doubling from the standard symplectic form ``(A0, G0, H0)``: ``A_k -> 0``, ``H_k -> X``."""
    n = A0.shape[0]
    eye = jnp.eye(n, dtype=A0.dtype)

    def step(c):
        Ak, Gk, Hk = c
        V = jsl.lu_solve(jsl.lu_factor(eye + Gk @ Hk), jnp.concatenate([Ak, Gk], axis=1))
        V1, V2 = V[:, :n], V[:, n:]
        An, Hn = Ak @ V1, _sym(Hk + Ak.T @ Hk @ V1)
        # ||A_k|| -> 0 guards against stopping on a plateau of H_k (eigenvalues near the unit circle).
        return (An, _sym(Gk + Ak @ V2 @ Ak.T), Hn), jnp.maximum(_rel_change(Hn, Hk), jnp.linalg.norm(An, 1))

    (_, _, X), k, ok = _iterate(step, (A0, _sym(G0), _sym(H0)), tol, max_iter)
    return X, k, ok


def _rcond_lu(lu):
    """Cheap reciprocal-condition proxy of an LU factorisation: smallest over largest pivot modulus."""
    d = jnp.abs(jnp.diag(lu[0]))
    return jnp.min(d) / jnp.maximum(jnp.max(d), jnp.finfo(d.dtype).tiny)


def _cayley_factors(A, G, Q, gamma):
    """LU factors of ``A_g = A - gamma I`` and of ``W = A_g^T + Q A_g^{-1} G``, and ``A_g^{-1} G``."""
    Ag = A - gamma * jnp.eye(A.shape[0], dtype=A.dtype)
    lu_a = jsl.lu_factor(Ag)
    AiG = jsl.lu_solve(lu_a, G)
    return lu_a, jsl.lu_factor(Ag.T + Q @ AiG), AiG


def _cayley_shift(A, G, Q):
    """Cayley shift ``gamma > 0`` for the Hamiltonian ``H = [[A, -G], [-Q, -A^T]]``.

    Preferred: ``sqrt(||H||_1 / ||H^{-1}||_1)``, a typical eigenvalue modulus, which keeps eigenvalues close
    to the imaginary axis away from the unit circle after the transform. Multiples of it are tried when
    ``A - gamma I`` or ``W`` is nearly singular (``gamma`` close to an eigenvalue), and ``2 ||H||_1`` (beyond
    the spectrum) last.
    """
    H = jnp.block([[A, -G], [-Q, -A.T]])
    tiny = jnp.finfo(A.dtype).tiny
    norm = jnp.maximum(jnp.linalg.norm(H, 1), tiny)
    typical = jnp.sqrt(norm / jnp.linalg.norm(_solve(H, jnp.eye(H.shape[0], dtype=H.dtype)), 1))
    typical = jnp.where(jnp.isfinite(typical) & (typical > tiny), typical, norm)
    gammas = jnp.stack([typical, 1.4142 * typical, 0.7071 * typical, 2.0 * norm])

    def score(gamma):
        lu_a, lu_w, _ = _cayley_factors(A, G, Q, gamma)
        return jnp.minimum(_rcond_lu(lu_a), _rcond_lu(lu_w))

    scores = jax.vmap(score)(gammas)
    good = scores > float(np.sqrt(jnp.finfo(A.dtype).eps))
    return gammas[jnp.where(jnp.any(good), jnp.argmax(good), jnp.argmax(scores))]


def _cayley_start(A, G, Q):
    """Standard symplectic form ``(A0, G0, H0)`` of the Cayley-transformed Hamiltonian (Chu, Fan & Lin 2005).

    The stable eigenvalues of ``H`` map into the unit disc; ``A0 = I + 2 gamma W^{-T}``,
    ``G0 = 2 gamma A_g^{-1} G W^{-1}``, ``H0 = 2 gamma W^{-1} Q A_g^{-1}`` with ``A_g = A - gamma I``.
    """
    eye = jnp.eye(A.shape[0], dtype=A.dtype)
    gamma = _cayley_shift(A, G, Q)
    lu_a, lu_w, AiG = _cayley_factors(A, G, Q, gamma)
    A0 = eye + 2.0 * gamma * jsl.lu_solve(lu_w, eye, trans=1)
    G0 = 2.0 * gamma * jsl.lu_solve(lu_w, AiG.T, trans=1).T
    H0 = 2.0 * gamma * jsl.lu_solve(lu_a, jsl.lu_solve(lu_w, Q).T, trans=1).T
    return A0, G0, H0


def _care_sign(A, G, Q, tol, max_iter):
    """CARE estimate by the scaled Newton iteration for ``sign(H)``, ``H = [[A, -G], [-Q, -A^T]]``.

    ``sign(H) [I; X] = -[I; X]`` for the stable invariant subspace, so ``X`` solves the overdetermined
    ``[W12; W22 + I] X = -[W11 + I; W21]`` (least squares). Zero where the iteration breaks down.
    """
    n = A.shape[0]

    def step(Z):
        lu = jsl.lu_factor(Z)
        c = jnp.exp(jnp.mean(jnp.log(jnp.abs(jnp.diag(lu[0])))))  # determinant scaling |det Z|^(1/2n)
        Zn = 0.5 * (Z / c + c * jsl.lu_solve(lu, jnp.eye(2 * n, dtype=Z.dtype)))
        return Zn, _rel_change(Zn, Z)

    W, k, _ = _iterate(step, jnp.block([[A, -G], [-Q, -A.T]]), tol, max_iter)
    eye = jnp.eye(n, dtype=A.dtype)
    lhs = jnp.concatenate([W[:n, n:], W[n:, n:] + eye], axis=0)
    rhs = -jnp.concatenate([W[:n, :n] + eye, W[n:, :n]], axis=0)
    X = _sym(jnp.linalg.lstsq(jnp.nan_to_num(lhs), jnp.nan_to_num(rhs))[0])
    return jnp.where(jnp.all(jnp.isfinite(W)) & jnp.all(jnp.isfinite(X)), X, 0.0), k


def _care_solve(A, B, Q, R, S, tol, max_iter):
    """CARE: sign-function estimate ``Z``, then the doubling algorithm for the correction ``Y = X - Z``.

    ``Y`` solves the CARE with ``A - G Z`` and the residual at ``Z`` as ``Q`` (same Hamiltonian, up to
    similarity). The doubling step converges also with eigenvalues of ``H`` close to the imaginary axis, where
    the sign iteration is inaccurate or breaks down; ``Z`` is kept where the doubling diverges.
    """
    Ar, G, Qr = _reduce_cross_term(A, B, Q, R, S)
    Z, k1 = _care_sign(Ar, G, Qr, tol, max_iter)
    Q1 = _sym(Ar.T @ Z + Z @ Ar - Z @ G @ Z + Qr)
    Y, k2, ok = _sda(*_cayley_start(Ar - G @ Z, G, Q1), tol, max_iter)
    return jnp.where(jnp.all(jnp.isfinite(Y)), Z + Y, Z), k1 + k2, ok


def _dare_shift(B, Q, R):
    """``z >= 0`` with ``R + z B^T B`` positive definite; zero when ``R`` already is (safely)."""
    eps = jnp.finfo(R.dtype).eps
    lam = jnp.linalg.eigvalsh(R)
    nb2 = jnp.maximum(jnp.sum(B**2), jnp.finfo(R.dtype).tiny)
    z = jnp.maximum(jnp.linalg.norm(R) / nb2, jnp.linalg.norm(Q))
    return jnp.where(lam[0] > 100.0 * eps * jnp.max(jnp.abs(lam)), 0.0, jnp.maximum(z, 1.0 / nb2))


def _dare_sda(A, B, Q, R, S, tol, max_iter):
    """DARE by the structured doubling algorithm (Chu, Fan & Lin 2005).

    A singular or indefinite ``R`` is handled by the substitution ``X = Y + z I``: ``Y`` solves the DARE with
    ``R + z B^T B``, ``S + z A^T B`` and ``Q + z (A^T A - I)``, which has the same closed loop.
    """
    n = A.shape[0]
    z = _dare_shift(B, Q, R)
    eye = jnp.eye(n, dtype=A.dtype)
    Rz, Sz, Qz = R + z * (B.T @ B), S + z * (A.T @ B), Q + z * (A.T @ A - eye)
    Y, k, ok = _sda(*_reduce_cross_term(A, B, _sym(Qz), _sym(Rz), Sz), tol, max_iter)
    return Y + z * eye, k, ok


def _newton_step(discrete, X, A, B, Q, R, S):
    """One Newton (Kleinman / Hewer) step ``X + dX``, ``dX`` from the closed-loop Lyapunov/Stein equation."""
    if discrete:
        Acl = A - B @ _dare_gain(X, A, B, R, S)
        return _sym(X + _stein(Acl.T, Acl, _dare_residual(X, A, B, Q, R, S)))
    Acl = A - B @ _care_gain(X, A, B, R, S)
    return _sym(X + _sylvester(Acl.T, Acl, _care_residual(X, A, B, Q, R, S)))


@partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _riccati(discrete, tol, max_iter, A, B, Q, R, S):
    solver = _dare_sda if discrete else _care_solve
    X, k, ok = solver(A, B, Q, R, S, tol, max_iter)
    return _newton_step(discrete, X, A, B, Q, R, S), k, ok


@_riccati.defjvp
def _riccati_jvp(discrete, tol, max_iter, primals, tangents):
    X, k, ok = _riccati(discrete, tol, max_iter, *primals)
    A, B, Q, R, S = primals
    residual = _dare_residual if discrete else _care_residual
    # dF: derivative of the residual w.r.t. the data at fixed X (linear in the tangents, transposable).
    _, dF = jax.jvp(lambda *p: residual(X, *p), primals, tangents)
    if discrete:
        Acl = A - B @ _dare_gain(X, A, B, R, S)
        dX = _stein(Acl.T, Acl, dF)
    else:
        Acl = A - B @ _care_gain(X, A, B, R, S)
        dX = _sylvester(Acl.T, Acl, dF)
    zero = np.zeros((), dtype=jax.dtypes.float0)
    return (X, k, ok), (_sym(dX), zero, zero)


def _solve_riccati(discrete, A, B, Q, R, S, tol, max_iter):
    A = _square("A", A)
    n = A.shape[0]
    B = _input_matrix(B, n)
    m = B.shape[1]
    dtype = _float_dtype(A, B, Q, R, S)
    A, B = _mat("A", A, (n, n), dtype), _mat("B", B, (n, m), dtype)
    Q = _mat("Q", Q, (n, n), dtype)
    R = np.eye(m, dtype=dtype) if R is None else _mat("R", R, (m, m), dtype)
    S = np.zeros((n, m), dtype) if S is None else _mat("S", S, (n, m), dtype)
    _check_symmetric("Q", Q)
    _check_symmetric("R", R, positive=not discrete)
    eps = float(jnp.finfo(dtype).eps)
    tol = 100 * n * eps if tol is None else float(tol)
    return _riccati_solution(bool(discrete), tol, int(max_iter), A, B, Q, R, S)


def _gain_invertible(discrete, X, B, R):
    """Whether the matrix the gain inverts (``R``, or ``R + B^T X B`` for the DARE) is numerically regular."""
    M = B.T @ X @ B + R if discrete else R
    return jnp.linalg.cond(M) * jnp.finfo(M.dtype).eps < 1.0


@partial(jax.jit, static_argnums=(0, 1, 2))
def _riccati_solution(discrete, tol, max_iter, A, B, Q, R, S):
    eps = float(jnp.finfo(A.dtype).eps)
    Q, R = _sym(Q), _sym(R)
    X, k, converged = _riccati(discrete, tol, max_iter, A, B, Q, R, S)
    G = (_dare_gain if discrete else _care_gain)(X, A, B, R, S)
    L = jnp.linalg.eigvals(A - B @ G)
    F = (_dare_residual if discrete else _care_residual)(X, A, B, Q, R, S)
    res = jnp.linalg.norm(F) / _residual_scale(discrete, X, A, B, Q, R, S)
    margin = 10.0 * eps * (1.0 + jnp.linalg.norm(A - B @ G))
    stable = jnp.all(jnp.abs(L) < 1.0 - margin) if discrete else jnp.all(jnp.real(L) < -margin)
    finite = jnp.all(jnp.isfinite(X)) & jnp.all(jnp.isfinite(G)) & _gain_invertible(discrete, X, B, R)
    # A small residual is the success criterion; an unconverged iteration only fails if it is not.
    status = jnp.select(
        [~finite, ~stable, res <= float(np.sqrt(eps)), ~converged],
        [int(RiccatiStatus.NONFINITE), int(RiccatiStatus.NOT_STABILISING)]
        + [int(RiccatiStatus.SUCCESS), int(RiccatiStatus.MAX_ITER)],
        int(RiccatiStatus.INACCURATE),
    ).astype(jnp.int32)
    return RiccatiSolution(X, L, G, status, k, jax.lax.stop_gradient(res))


def solve_care(A, B, Q, R=None, S=None, *, tol=None, max_iter=100) -> RiccatiSolution:
    """Stabilising solution of ``A^T X + X A - (X B + S) R^{-1} (B^T X + S^T) + Q = 0``, with status.

    Args:
        A: ``(n, n)``. B: ``(n, m)``. Q: ``(n, n)`` symmetric. R: ``(m, m)`` symmetric positive definite
            (identity if None). S: ``(n, m)`` cross weight (zero if None).
        tol: relative step tolerance of the sign iteration (default ``100 n eps``).
        max_iter: iteration cap (static).

    Returns:
        :class:`RiccatiSolution` ``(X, L, G, status, iterations, residual)``; works under jit/vmap/grad.
    """
    return _solve_riccati(False, A, B, Q, R, S, tol, max_iter)


def solve_dare(A, B, Q, R=None, S=None, *, tol=None, max_iter=100) -> RiccatiSolution:
    """Stabilising solution of ``A^T X A - X - (A^T X B + S)(B^T X B + R)^{-1}(B^T X A + S^T) + Q = 0``.

    Arguments and result as :func:`solve_care`, with ``G = (B^T X B + R)^{-1}(B^T X A + S^T)``, except
    that ``R`` need only be symmetric: it may be singular or indefinite as long as ``R + B^T X B`` is
    nonsingular at the solution (``status`` is ``NONFINITE`` otherwise).
    """
    return _solve_riccati(True, A, B, Q, R, S, tol, max_iter)


def _checked(result, check: bool):
    """``result``, after :func:`jaxctl.raise_if_failed` when ``check`` and the status is concrete."""
    if check and _concrete(result.status):
        raise_if_failed(result)
    return result


def care(A, B, Q, R=None, S=None, *, check=True, tol=None, max_iter=100) -> CareResult:
    """Continuous algebraic Riccati equation, python-control's ``X, L, G = care(A, B, Q, R, S)``.

    Solves ``A^T X + X A - (X B + S) R^{-1} (B^T X + S^T) + Q = 0`` for the stabilising ``X (n, n)``;
    ``G = R^{-1} (B^T X + S^T)`` is ``(m, n)`` and ``L (n,)`` are the eigenvalues of ``A - B G``.
    With ``check=True`` a failed solve on concrete inputs raises ``ValueError``; see the module notes
    for jit. Differentiable (implicitly) in ``A, B, Q, R, S``.

    Example:
        >>> import jax.numpy as jnp
        >>> X, L, G = care(jnp.array([[0.0]]), jnp.array([[1.0]]), jnp.array([[1.0]]))
        >>> round(float(X[0, 0]), 6)
        1.0
    """
    sol = solve_care(A, B, Q, R, S, tol=tol, max_iter=max_iter)
    return _checked(CareResult(sol.X, sol.L, sol.G, status=sol.status), check)


def dare(A, B, Q, R=None, S=None, *, check=True, tol=None, max_iter=100) -> DareResult:
    """Discrete algebraic Riccati equation, python-control's ``X, L, G = dare(A, B, Q, R, S)``.

    Solves ``A^T X A - X - (A^T X B + S)(B^T X B + R)^{-1}(B^T X A + S^T) + Q = 0``;
    ``G = (B^T X B + R)^{-1}(B^T X A + S^T)`` and ``L`` the eigenvalues of ``A - B G``. ``check`` as in
    :func:`care`. ``R`` defaults to the identity; it may be singular or indefinite as long as
    ``R + B^T X B`` is nonsingular at the solution.
    """
    sol = solve_dare(A, B, Q, R, S, tol=tol, max_iter=max_iter)
    return _checked(DareResult(sol.X, sol.L, sol.G, status=sol.status), check)
