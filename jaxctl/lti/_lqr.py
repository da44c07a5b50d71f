"""State-feedback and estimator design: LQR, LQE (stationary Kalman gains), pole placement, ctrb/obsv.

Names, signatures and return orders follow python-control (``K, S, E = lqr(A, B, Q, R[, N])``,
``L, P, E = lqe(A, G, C, QN, RN[, NN])`` and their discrete versions, ``K = place(A, B, p)``). Each
function also accepts a :class:`jaxctl.StateSpace` as the first argument, like python-control; a discrete
plant sent to ``lqr``/``lqe`` is routed to ``dlqr``/``dlqe``. Everything is differentiable (the Riccati
solves implicitly, see :mod:`jaxctl.lti._riccati`) and works under ``jit`` and ``vmap``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._internal.checks import _arr, _concrete, _float_dtype, _input_matrix, _mat, _output_matrix, _square
from .._plant import StateSpace
from ._results import LQEResult, LQRResult
from ._riccati import care, dare

__all__ = ["LQEResult", "LQRResult", "ctrb", "dlqe", "dlqr", "lqe", "lqr", "obsv", "place"]


def _split(args, n_mats, name):
    """``(sys, *rest)`` or ``(M1, ..., M_n_mats, *rest)`` -> (matrices from sys or args, rest, dt)."""
    if args and isinstance(args[0], StateSpace):
        sys = args[0]
        mats = (sys.A, sys.B) if n_mats == 2 else (sys.A, sys.B, sys.C)
        return mats, args[1:], sys.dt
    if len(args) < n_mats:
        raise ValueError(f"{name}: expected a StateSpace or {n_mats} system matrices first")
    return args[:n_mats], args[n_mats:], None


def _weights(name, rest, n_req):
    if not n_req <= len(rest) <= n_req + 1:
        raise ValueError(f"{name}: expected {n_req} weights and an optional cross term, got {len(rest)}")
    return tuple(rest) + (None,) * (n_req + 1 - len(rest))


def lqr(*args, check=True) -> LQRResult:
    """Continuous LQR: ``u = -K x`` minimising ``int x^T Q x + u^T R u + 2 x^T N u dt``.

    Call as ``lqr(A, B, Q, R[, N])`` or ``lqr(sys, Q, R[, N])`` (a discrete ``sys`` calls :func:`dlqr`).

    Args:
        A: ``(n, n)``. B: ``(n, m)``. Q: ``(n, n)`` symmetric PSD. R: ``(m, m)`` symmetric PD.
        N: optional ``(n, m)`` cross weight.
        check: raise ``ValueError`` on concrete inputs whose Riccati solve fails (e.g. unstabilisable).

    Returns:
        ``LQRResult(K, S, E)``: ``K = R^{-1}(B^T S + N^T)`` ``(m, n)``, ``S`` solves
        ``A^T S + S A - (S B + N) R^{-1} (B^T S + N^T) + Q = 0``, ``E = eig(A - B K)``.

    Example:
        >>> import jax.numpy as jnp
        >>> K, S, E = lqr(jnp.array([[0.0]]), jnp.array([[1.0]]), jnp.array([[1.0]]), jnp.array([[1.0]]))
        >>> round(float(K[0, 0]), 6)
        1.0
    """
    (A, B), rest, dt = _split(args, 2, "lqr")
    if dt is not None:
        return dlqr(*args, check=check)
    Q, R, N = _weights("lqr", rest, 2)
    res = care(A, B, Q, R, N, check=check)
    return LQRResult(res.G, res.X, res.L, status=res.status)


def dlqr(*args, check=True) -> LQRResult:
    """Discrete LQR: ``u[k] = -K x[k]`` minimising ``sum x^T Q x + u^T R u + 2 x^T N u``.

    Call as ``dlqr(A, B, Q, R[, N])`` or ``dlqr(sys, Q, R[, N])`` with a discrete ``sys``.

    Returns:
        ``LQRResult(K, S, E)``: ``K = (B^T S B + R)^{-1}(B^T S A + N^T)``, ``S`` the stabilising DARE
        solution, ``E = eig(A - B K)``.
    """
    if args and isinstance(args[0], StateSpace) and args[0].dt is None:
        raise ValueError("dlqr called with a continuous-time StateSpace; use lqr")
    (A, B), rest, _ = _split(args, 2, "dlqr")
    Q, R, N = _weights("dlqr", rest, 2)
    res = dare(A, B, Q, R, N, check=check)
    return LQRResult(res.G, res.X, res.L, status=res.status)


def _estimator_args(name, args):
    if args and isinstance(args[0], StateSpace):
        sys = args[0]
        return (sys.A, sys.B, sys.C), args[1:], sys.dt
    (A, G, C), rest, dt = _split(args, 3, name)
    return (A, G, C), rest, dt


def _estimator_weights(name, A, G, C, rest):
    QN, RN, NN = _weights(name, rest, 2)
    A = _square("A", A)
    dtype = _float_dtype(A, G, C, QN, RN, NN)
    n = A.shape[0]
    G = _arr(G).reshape(n, -1) if np.ndim(G) == 1 else _arr(G)
    C = _arr(C).reshape(1, n) if np.ndim(C) == 1 else _arr(C)
    G = _mat("G", G, (n, G.shape[-1]), dtype)
    C = _mat("C", C, (C.shape[0], n), dtype)
    QN = _mat("QN", QN, (G.shape[1],) * 2, dtype)
    cross = None if NN is None else G @ _mat("NN", NN, (G.shape[1], C.shape[0]), dtype)
    return A, G, C, G @ QN @ G.T, RN, cross


def lqe(*args, check=True) -> LQEResult:
    """Continuous stationary Kalman filter ``dx_e/dt = A x_e + B u + L (y - C x_e - D u)``.

    Call as ``lqe(A, G, C, QN, RN[, NN])`` or ``lqe(sys, QN, RN[, NN])`` (``G = sys.B``; a discrete ``sys``
    calls :func:`dlqe`). Noise model ``dx/dt = A x + B u + G w``, ``y = C x + D u + v`` with
    ``E[w w^T] = QN (q, q)``, ``E[v v^T] = RN (p, p)``, ``E[w v^T] = NN (q, p)``.

    Returns:
        ``LQEResult(L, P, E)``: ``P`` solves ``A P + P A^T - (P C^T + G NN) RN^{-1} (C P + NN^T G^T)
        + G QN G^T = 0``, ``L = (P C^T + G NN) RN^{-1}`` ``(n, p)``, ``E = eig(A - L C)``.
    """
    (A, G, C), rest, dt = _estimator_args("lqe", args)
    if dt is not None:
        return dlqe(*args, check=check)
    A, G, C, Qn, RN, S = _estimator_weights("lqe", A, G, C, rest)
    res = care(A.T, C.T, Qn, RN, S, check=check)
    return LQEResult(res.G.T, res.X, res.L, status=res.status)


def dlqe(*args, check=True) -> LQEResult:
    """Discrete stationary Kalman filter (predictor form) ``x_e[k+1] = A x_e + B u + L (y - C x_e - D u)``.

    Call as ``dlqe(A, G, C, QN, RN[, NN])`` or ``dlqe(sys, QN, RN[, NN])`` with a discrete ``sys``
    (``G = sys.B``). Noise model as :func:`lqe`, in discrete time.

    Returns:
        ``LQEResult(L, P, E)``: ``P`` the a-priori error covariance, stabilising solution of the filter DARE
        ``A P A^T - P - (A P C^T + G NN)(C P C^T + RN)^{-1}(C P A^T + NN^T G^T) + G QN G^T = 0``,
        ``L = (A P C^T + G NN)(C P C^T + RN)^{-1}`` ``(n, p)``, ``E = eig(A - L C)``. The filter
        (measurement-update) gain is ``P C^T (C P C^T + RN)^{-1}`` (without cross term).
    """
    if args and isinstance(args[0], StateSpace) and args[0].dt is None:
        raise ValueError("dlqe called with a continuous-time StateSpace; use lqe")
    (A, G, C), rest, _ = _estimator_args("dlqe", args)
    A, G, C, Qn, RN, S = _estimator_weights("dlqe", A, G, C, rest)
    res = dare(A.T, C.T, Qn, RN, S, check=check)
    return LQEResult(res.G.T, res.X, res.L, status=res.status)


def ctrb(A, B):
    """Controllability matrix ``[B, A B, ..., A^{n-1} B]``, shape ``(n, n m)``.

    ``A (n, n)``; ``B (n, m)``, ``(n,)`` (one column) or a scalar when ``n == 1`` (as python-control).
    Raises ``ValueError`` for other shapes or non-finite entries.
    """
    A = _square("A", A)
    B = _input_matrix(B, A.shape[0])
    dtype = _float_dtype(A, B)
    A, B = _mat("A", A, A.shape, dtype), _mat("B", B, B.shape, dtype)
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return jnp.asarray((np if _concrete(A, B) else jnp).concatenate(blocks, axis=1))


def obsv(A, C):
    """Observability matrix ``[C; C A; ...; C A^{n-1}]``, shape ``(n p, n)``.

    ``A (n, n)``; ``C (p, n)``, ``(n,)`` (one row) or a scalar when ``n == 1``. ``ValueError`` otherwise.
    """
    A = _square("A", A)
    C = _output_matrix(C, A.shape[0])
    dtype = _float_dtype(A, C)
    C = _mat("C", C, C.shape, dtype)
    return ctrb(A.T, C.T).T


_PLACE_RNG = np.random.default_rng(20240601)
_PLACE_W = _PLACE_RNG.standard_normal((64, 64))  # fixed parameters, sliced to size
_PLACE_U = _PLACE_RNG.standard_normal((64, 64))
_PLACE_V = _PLACE_RNG.standard_normal((64, 64))


def _check_poles(p, n, B):
    p = np.asarray(p).astype(complex)
    scale = 1.0 + np.abs(p)
    for lam in p[np.abs(p.imag) > 0]:
        if not np.any(np.abs(p - np.conj(lam)) <= 1e-10 * scale):
            raise ValueError(f"poles must come in complex-conjugate pairs; {lam} has no conjugate")
    rank = np.linalg.matrix_rank(np.asarray(B))
    for lam in p:
        if np.sum(np.abs(p - lam) <= 1e-10 * scale) > rank:
            raise ValueError(f"pole {lam} is repeated more than rank(B) = {rank} times")


def place(A, B, poles):
    """Pole placement: ``K (m, n)`` with ``eig(A - B K) = poles``.

    Parametric eigenstructure assignment: for each pole ``l_j`` the pair ``(x_j, g_j)`` solves the bordered
    system ``[[A - l_j I, -B], [W^T]] [x_j; g_j] = [0; c_j]`` (fixed generic ``W (n+m, m)`` and parameter
    ``c_j (m,)``, conjugate for conjugate poles and distinct for repeated ones), so
    ``(A - B K) x_j = l_j x_j`` with ``K = G X^{-1}``. For one input ``K`` is unique (equals Ackermann's
    formula and ``scipy.signal.place_poles``); for several inputs it is one valid gain, smooth in
    ``A, B, poles`` (not scipy's conditioning-optimised one). Poles may coincide with eigenvalues of ``A``.
    Differentiable by plain autodiff (a fixed number of linear solves, no iteration).

    Args:
        A: ``(n, n)``. B: ``(n, m)``.
        poles: ``(n,)`` real or complex; complex poles in conjugate pairs, multiplicity at most ``rank(B)``.

    Returns:
        K: ``(m, n)`` real gain. Raises ``ValueError`` for bad shapes, unpaired complex poles, too high a
        multiplicity or an uncontrollable ``(A, B)`` when inputs are concrete.
    """
    A = _square("A", A)
    n = A.shape[0]
    B = _arr(B).reshape(n, -1) if np.ndim(B) == 1 else _arr(B)
    p = _arr(poles)
    dtype = _float_dtype(A, B, p.real)
    A, B = _mat("A", A, (n, n), dtype), _mat("B", B, (n, B.shape[-1]), dtype)
    m = B.shape[1]
    if p.shape != (n,):
        raise ValueError(f"poles must have shape ({n},), got {p.shape}")
    if n + m > 64:
        raise ValueError("place supports n + m <= 64")
    if _concrete(A, B, p):
        if not np.all(np.isfinite(np.asarray(p))):
            raise ValueError("poles have non-finite entries")
        _check_poles(p, n, B)
        An, Bn = np.asarray(A), np.asarray(B)
        blocks = [Bn]
        for _ in range(n - 1):
            blocks.append(An @ blocks[-1])
        if np.linalg.matrix_rank(np.concatenate(blocks, axis=1)) < n:
            raise ValueError("(A, B) is not controllable; cannot place all poles")
    K = _place(A, B, p.astype(np.result_type(dtype, np.complex64)))
    if _concrete(K) and not np.all(np.isfinite(np.asarray(K))):
        raise ValueError("place failed: the eigenvector matrix is singular (check poles and (A, B))")
    return K


@jax.jit
def _place(A, B, p):
    (n, m), dtype, cdtype = B.shape, A.dtype, p.dtype
    # Multiplicity index: how many earlier poles equal this one (distinct parameters for repeated poles).
    close = jnp.abs(p[:, None] - p[None, :]) <= 1e-10 * (1.0 + jnp.abs(p[None, :]))
    rep = jnp.sum(jnp.tril(close, -1), axis=1)
    scale = jnp.linalg.norm(jnp.concatenate([A, B], axis=1)) / float(np.sqrt(n))
    W = jnp.asarray(_PLACE_W[: n + m, :m], dtype) * scale
    c = jnp.asarray(_PLACE_U[:m], dtype)[:, rep].astype(cdtype)
    c = c + jnp.asarray(_PLACE_V[:m], dtype)[:, rep].astype(cdtype) * p[None, :]
    top = jnp.concatenate([A, -B], axis=1).astype(cdtype)
    eye = jnp.eye(n, n + m, dtype=cdtype)

    def vec(lam, cj):
        M = jnp.concatenate([top - lam * eye, W.T.astype(cdtype)], axis=0)
        return jnp.linalg.solve(M, jnp.concatenate([jnp.zeros(n, cdtype), cj]))

    V = jax.vmap(vec, in_axes=(0, 1), out_axes=1)(p, c)  # (n + m, n)
    X, G = V[:n], V[n:]
    return jnp.real(jnp.linalg.solve(X.T, G.T).T)
