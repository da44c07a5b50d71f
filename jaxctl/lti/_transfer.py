"""Transfer functions, their state-space realisations, and first-order-plus-dead-time (FOPDT) blocks.

Coefficients are stored highest power first, as in python-control and scipy: ``[1, 3, 2]`` is
``s^2 + 3 s + 2`` (or ``z^2 + 3 z + 2`` for a discrete transfer function). A MIMO transfer function is a
``p x m`` nested tuple of SISO entries ``G_ij = num[i][j] / den[i][j]``. Coefficient values may be traced
(``jax.grad`` with respect to them works); their lengths are static.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._internal.checks import _is_traced
from .._plant import StateSpace, pytree_dataclass, static_field

__all__ = ["TransferFunction", "fopdt", "fopdt_matrix", "ss2tf", "tf", "tf2ss"]


@pytree_dataclass
class TransferFunction:
    """A ``p x m`` matrix of SISO rational functions ``G_ij = num[i][j] / den[i][j]``.

    Args:
        num: ``p x m`` nested tuple of 1-D coefficient arrays, highest power first.
        den: ``p x m`` nested tuple of 1-D coefficient arrays, highest power first.
        dt: sample time (``None`` for continuous time, variable ``s``; else variable ``z``).

    Build one with :func:`tf`. ``G(s)`` evaluates the ``(p, m)`` complex frequency response.
    """

    num: tuple
    den: tuple
    dt: float | None = static_field(default=None)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.num), len(self.num[0])

    def __call__(self, s) -> jax.Array:
        """Evaluate ``G(s)``: a ``(p, m)`` complex array for a scalar ``s``."""
        s = jnp.asarray(s).astype(complex)
        return jnp.stack(
            [
                jnp.stack([_polyval(n, s) / _polyval(d, s) for n, d in zip(nr, dr)])
                for nr, dr in zip(self.num, self.den)
            ]
        )


def _polyval(c, s):
    return jnp.polyval(c.astype(s.dtype), s)


def _is_mimo(x) -> bool:
    if isinstance(x, (list, tuple)):
        return len(x) > 0 and all(
            isinstance(r, (list, tuple))
            and len(r) > 0
            and all(isinstance(e, (list, tuple)) or np.ndim(e) >= 1 for e in r)
            for r in x
        )
    return np.ndim(x) == 3


def _coeffs(c, what: str) -> jax.Array:
    c = jnp.atleast_1d(jnp.asarray(c))
    if c.ndim != 1 or c.size == 0:
        raise ValueError(f"{what} must be a non-empty 1-D coefficient array, got shape {c.shape}")
    if not jnp.issubdtype(c.dtype, jnp.floating):
        c = c.astype(jnp.result_type(float))
    if not _is_traced(c):
        if not np.all(np.isfinite(np.asarray(c))):
            raise ValueError(f"{what} has non-finite coefficients")
        nz = np.flatnonzero(np.asarray(c))
        c = c[nz[0] :] if nz.size else c[-1:]  # strip leading zeros (concrete coefficients only)
    return c


def _siso_checked(num, den, where: str = "") -> tuple[jax.Array, jax.Array]:
    n, d = _coeffs(num, f"num{where}"), _coeffs(den, f"den{where}")
    if not _is_traced(d) and not np.any(np.asarray(d)):
        raise ValueError(f"den{where} is identically zero")
    if n.size > d.size:
        raise ValueError(
            f"improper transfer function{where}: numerator degree {n.size - 1} > denominator degree "
            f"{d.size - 1}; only proper transfer functions have a state-space realisation"
        )
    return n, d


def tf(num, den, dt: float | None = None) -> TransferFunction:
    """Validated constructor for :class:`TransferFunction`.

    Args:
        num, den: SISO: 1-D coefficient sequences (highest power first); MIMO: ``p x m`` nested lists of
            1-D coefficient sequences (or ``(p, m, k)`` arrays).
        dt: sample time, or ``None`` for continuous time.

    Raises:
        ValueError: mismatched ``p x m`` layouts, empty or non-finite coefficients, an identically zero
            denominator, an improper entry (numerator degree > denominator degree), or ``dt <= 0``.
    """
    if dt is not None and not dt > 0:
        raise ValueError(f"dt must be positive or None, got {dt}")
    if not _is_mimo(num):
        num, den = [[num]], [[den]]
    elif not _is_mimo(den):
        raise ValueError("num is a MIMO (nested) layout but den is not")
    p, m = len(num), len(num[0])
    if len(den) != p or any(len(r) != m for r in num) or any(len(r) != m for r in den):
        raise ValueError(f"num and den must both be {p} x {m} nested layouts of SISO entries")
    entries = [[_siso_checked(num[i][j], den[i][j], f"[{i}][{j}]") for j in range(m)] for i in range(p)]
    return TransferFunction(
        tuple(tuple(e[0] for e in r) for r in entries),
        tuple(tuple(e[1] for e in r) for r in entries),
        dt=None if dt is None else float(dt),
    )


def _siso_ccf(num: jax.Array, den: jax.Array):
    """Controllable canonical form of one proper SISO entry (scipy ``tf2ss`` layout)."""
    n = den.size - 1
    a = den / den[0]
    b = jnp.concatenate([jnp.zeros(n + 1 - num.size, num.dtype), num]).astype(a.dtype) / den[0]
    d = b[0]
    c = b[1:] - d * a[1:]
    A = jnp.zeros((n, n), a.dtype)
    if n:
        A = A.at[0, :].set(-a[1:]).at[jnp.arange(1, n), jnp.arange(n - 1)].set(1.0)
    B = jnp.zeros((n, 1), a.dtype).at[0, 0].set(1.0) if n else jnp.zeros((0, 1), a.dtype)
    return A, B, c[None, :], d


def tf2ss(num, den=None) -> StateSpace:
    r"""Realise a proper transfer function as a :class:`StateSpace` (python-control's ``tf2ss``).

    A SISO entry ``(b_0 s^n + ... + b_n) / (a_0 s^n + ... + a_n)`` is realised in controllable canonical
    form (scipy's layout): with ``a_k <- a_k / a_0``, ``b_k <- b_k / a_0``, ``D = b_0``,

    ``A = [[-a_1, ..., -a_n], [1, 0, ..., 0], ..., [0, ..., 1, 0]]``, ``B = e_1``,
    ``C = [b_1 - D a_1, ..., b_n - D a_n]``.

    A ``p x m`` MIMO transfer function is realised entry by entry (row-major) and stacked:
    ``A = blockdiag(A_ij)``, entry ``(i, j)``'s ``B_ij`` sits in input column ``j``, its ``C_ij`` in output
    row ``i``, ``D[i, j] = D_ij``. The realisation is not minimal (``n_x = sum_ij deg den_ij``).

    Args:
        num: a :class:`TransferFunction` (then ``den`` is ``None``), or numerator coefficients in the
            layouts accepted by :func:`tf`.
        den: denominator coefficients (same layout as ``num``).

    Returns:
        :class:`StateSpace` with ``n_u = m``, ``n_y = p`` and the transfer function's ``dt``.

    Raises:
        ValueError: an improper entry, an identically zero denominator, or inconsistent layouts.

    Example:
        >>> from jaxctl.lti import tf2ss
        >>> sys = tf2ss([1.0, 3.0], [1.0, 3.0, 2.0])
        >>> sys.A.tolist(), sys.C.tolist()
        ([[-3.0, -2.0], [1.0, 0.0]], [[1.0, 3.0]])
    """
    G = num if isinstance(num, TransferFunction) else tf(num, den)
    if isinstance(num, TransferFunction) and den is not None:
        raise ValueError("pass either a TransferFunction or (num, den), not both")
    p, m = G.shape
    pairs = [[_siso_checked(G.num[i][j], G.den[i][j], f"[{i}][{j}]") for j in range(m)] for i in range(p)]
    nums = tuple(tuple(e[0] for e in r) for r in pairs)
    dens = tuple(tuple(e[1] for e in r) for r in pairs)
    A, B, C, D = _tf2ss_kernel(nums, dens)
    return StateSpace(A, B, C, D, jnp.zeros((A.shape[0], 0), A.dtype), dt=G.dt)


@jax.jit
def _tf2ss_kernel(nums, dens):
    # jitted: one compilation per set of coefficient lengths instead of many small eager ops
    p, m = len(nums), len(nums[0])
    parts = [[_siso_ccf(nums[i][j], dens[i][j]) for j in range(m)] for i in range(p)]
    dtype = jnp.result_type(*(e[0] for r in parts for e in r))
    sizes = [e[0].shape[0] for r in parts for e in r]
    n = sum(sizes)
    A = jnp.zeros((n, n), dtype)
    B = jnp.zeros((n, m), dtype)
    C = jnp.zeros((p, n), dtype)
    D = jnp.zeros((p, m), dtype)
    k = 0
    for i in range(p):
        for j in range(m):
            Aij, Bij, Cij, Dij = parts[i][j]
            s = slice(k, k + Aij.shape[0])
            A = A.at[s, s].set(Aij)
            B = B.at[s, j].set(Bij[:, 0])
            C = C.at[i, s].set(Cij[0])
            D = D.at[i, j].set(Dij)
            k += Aij.shape[0]
    return A, B, C, D


def _faddeev_leverrier(A: jax.Array):
    """Characteristic polynomial ``[1, c_1, ..., c_n]`` of ``A`` and the adjugate terms ``M_1..M_n``.

    ``det(sI - A) = sum_k c_k s^{n-k}``, ``adj(sI - A) = sum_{k=1}^n M_k s^{n-k}`` with ``M_1 = I``,
    ``c_k = -tr(A M_k) / k``, ``M_{k+1} = A M_k + c_k I``.
    """
    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    c = [jnp.ones((), A.dtype)]
    Ms = []
    M = eye
    for k in range(1, n + 1):
        Ms.append(M)
        AM = A @ M
        c.append(-jnp.trace(AM) / k)
        M = AM + c[-1] * eye
    return jnp.stack(c), Ms


def ss2tf(sys: StateSpace) -> TransferFunction:
    r"""Transfer function ``C (sI - A)^{-1} B + D`` of every input-output channel (python-control ``ss2tf``).

    The common denominator is the characteristic polynomial ``det(sI - A)`` and the numerators are
    ``C adj(sI - A) B + D det(sI - A)``, both from the Faddeev-LeVerrier recursion (matrix products only,
    so it is differentiable and runs on any device; accurate for the small ``n_x`` of control models).
    Each entry has ``n_x + 1`` coefficients, highest power first, exactly like ``scipy.signal.ss2tf``
    (no cancellation of common factors). The disturbance input ``E`` is not part of the result.

    Args:
        sys: :class:`StateSpace` (continuous or discrete) with ``n_u`` inputs and ``n_y`` outputs.

    Returns:
        ``n_y x n_u`` :class:`TransferFunction`; for SISO read ``G.num[0][0]``, ``G.den[0][0]``.
    """
    if not isinstance(sys, StateSpace):
        raise ValueError(f"sys must be a jaxctl.StateSpace, got {type(sys).__name__}")
    num, den = _ss2tf_kernel(sys.A, sys.B, sys.C, sys.D)
    p, m = sys.D.shape
    return TransferFunction(
        tuple(tuple(num[:, i, j] for j in range(m)) for i in range(p)),
        tuple(tuple(den for _ in range(m)) for _ in range(p)),
        dt=sys.dt,
    )


@jax.jit
def _ss2tf_kernel(A, B, C, D):
    den, Ms = _faddeev_leverrier(A)
    # numerator coefficients: (n + 1, p, m), k = 0 is the s^n coefficient
    terms = [D * den[0]] + [C @ Mk @ B + D * den[k + 1] for k, Mk in enumerate(Ms)]
    return jnp.stack(terms), den


def _delay_steps(dead_time, dt) -> int:
    theta = float(dead_time)
    if not math.isfinite(theta) or theta < 0:
        raise ValueError(f"dead time must be finite and >= 0, got {theta}")
    return int(math.floor(theta / dt + 0.5))


def fopdt_matrix(gains, time_constants, dead_times, dt: float, *, n_d: int = 0) -> StateSpace:
    r"""A ``p x m`` matrix of FOPDT blocks ``G_ij(s) = K_ij e^{-theta_ij s} / (T_ij s + 1)``, as one
    discrete :class:`StateSpace` with sample time ``dt``.

    Each first-order part is discretised exactly (ZOH): ``a_ij = e^{-dt / T_ij}``,
    ``x_ij[k+1] = a_ij x_ij[k] + K_ij (1 - a_ij) w_ij[k]``, ``y_i = sum_j x_ij``. The dead time becomes
    ``N_ij = round(theta_ij / dt)`` samples (half up): input ``j`` feeds a shift register of
    ``L_j = max_i N_ij`` states ``z_j1[k+1] = u_j[k]``, ``z_j,l+1[k+1] = z_jl[k]``, and ``w_ij`` is tap
    ``N_ij`` (``u_j`` itself when ``N_ij = 0``). The result is exact at the sample times for
    piecewise-constant inputs when every ``theta_ij`` is a multiple of ``dt``.

    States are ordered ``[x_11, x_12, ..., x_pm, z_1 (L_1 states), ..., z_m (L_m states)]``.

    Args:
        gains: ``(p, m)`` static gains ``K_ij`` (output units per input unit; may be traced).
        time_constants: ``(p, m)`` time constants ``T_ij > 0`` in the unit of ``dt`` (may be traced).
        dead_times: ``(p, m)`` dead times ``theta_ij >= 0`` (concrete: they fix the state dimension).
        dt: sample time ``> 0``.
        n_d: the last ``n_d`` columns are disturbance inputs: their ``B`` columns move to ``E``.

    Returns:
        Discrete :class:`StateSpace` with ``n_x = p m + sum_j L_j``, ``n_u = m - n_d``, ``n_y = p``.

    Example (the gas-sweetening absorber of case study G, time in minutes):
        >>> from jaxctl.lti import fopdt_matrix
        >>> K = [[-2.5957, -0.0053], [-1.445, 0.00175]]
        >>> sys = fopdt_matrix(K, [[12.0, 6.0], [12.0, 30.0]], [[6.0, 3.0], [6.0, 3.0]], dt=1.0)
        >>> sys.n_x, sys.n_u, sys.n_y
        (13, 2, 2)
    """
    if not (isinstance(dt, (int, float, np.floating, np.integer)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number, got {dt!r}")
    K = jnp.asarray(gains)
    T = jnp.asarray(time_constants)
    if _is_traced(dead_times):
        raise ValueError("dead times set the number of delay states and must be concrete numbers")
    theta = np.asarray(dead_times, dtype=float)
    if K.ndim != 2 or T.shape != K.shape or np.shape(theta) != K.shape:
        raise ValueError(
            f"gains, time_constants, dead_times must share one (p, m) shape, got {K.shape}, {T.shape}, "
            f"{np.shape(theta)}"
        )
    p, m_all = K.shape
    if not 0 <= n_d < m_all:
        raise ValueError(f"n_d must be in [0, {m_all - 1}], got {n_d}")
    if not _is_traced(T) and not np.all(np.asarray(T) > 0):
        raise ValueError("time constants must be positive")
    K, T = (M if jnp.issubdtype(M.dtype, jnp.floating) else M.astype(float) for M in (K, T))
    dtype = jnp.result_type(K, T)
    K, T = K.astype(dtype), T.astype(dtype)
    N = tuple(tuple(_delay_steps(theta[i, j], float(dt)) for j in range(m_all)) for i in range(p))
    A, B, C = _fopdt_kernel(K, T, N, float(dt))
    m = m_all - n_d
    D = jnp.zeros((p, m), dtype)
    return StateSpace(A, B[:, :m], C, D, B[:, m:], dt=float(dt))


@functools.partial(jax.jit, static_argnums=(2, 3))
def _fopdt_kernel(K, T, N, dt):
    p, m_all = K.shape
    dtype = K.dtype
    L = [max(N[i][j] for i in range(p)) for j in range(m_all)]
    off = [p * m_all + sum(L[:j]) for j in range(m_all)]  # first delay state of input j
    n = p * m_all + sum(L)
    a = jnp.exp(-jnp.asarray(dt, dtype) / T)
    b = K * (1.0 - a)
    A = jnp.zeros((n, n), dtype)
    B = jnp.zeros((n, m_all), dtype)
    C = jnp.zeros((p, n), dtype)
    for i in range(p):
        for j in range(m_all):
            k = i * m_all + j
            A = A.at[k, k].set(a[i, j])
            if N[i][j] == 0:
                B = B.at[k, j].set(b[i, j])
            else:
                A = A.at[k, off[j] + N[i][j] - 1].set(b[i, j])
            C = C.at[i, k].set(1.0)
    for j in range(m_all):
        if L[j]:
            B = B.at[off[j], j].set(1.0)
            for l in range(1, L[j]):
                A = A.at[off[j] + l, off[j] + l - 1].set(1.0)
    return A, B, C


def fopdt(gain, time_constant, dead_time, dt: float) -> StateSpace:
    r"""SISO FOPDT block ``K e^{-theta s} / (T s + 1)`` as a discrete :class:`StateSpace`.

    ``x[k+1] = a x[k] + K (1 - a) u[k - N]`` with ``a = e^{-dt/T}`` (exact ZOH) and
    ``N = round(theta / dt)`` extra shift-register states; see :func:`fopdt_matrix` for the layout.

    Args:
        gain: static gain ``K``.
        time_constant: ``T > 0`` in the unit of ``dt``.
        dead_time: ``theta >= 0`` in the unit of ``dt``.
        dt: sample time ``> 0``.

    Returns:
        Discrete :class:`StateSpace` with ``n_x = 1 + N``, ``n_u = n_y = 1``.
    """
    as2 = lambda v: jnp.reshape(jnp.asarray(v), (1, 1))  # noqa: E731
    if _is_traced(dead_time):
        raise ValueError("dead_time sets the number of delay states and must be a concrete number")
    if np.ndim(dead_time) != 0:
        raise ValueError(f"dead_time must be a scalar, got shape {np.shape(dead_time)}")
    return fopdt_matrix(as2(gain), as2(time_constant), [[float(dead_time)]], dt)
