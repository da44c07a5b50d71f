r"""Model reference adaptive control: MRAC, R-MRAC and MR-MRAC as one controller (seed 000, ch. 1).

One MIMO law covers the three schemes of the chapter; they differ only in two numbers:

- **MRAC** (eq. 6): ``sigma = 0``, ``lam = 0``;
- **R-MRAC** (sigma-modification, eq. 9): ``sigma > 0``, ``lam = 0`` (the filter is frozen at its initial
  value, so the leakage pulls the gains towards ``K_f(0), L_f(0)``; pass ``Kf0 = 0, Lf0 = 0`` for the
  textbook leakage towards zero);
- **MR-MRAC** (low-frequency learning, eqs. 10 and 13): ``sigma > 0``, ``lam > 0``.

The equations, with ``y (n,)`` the measured output, ``r (m,)`` the reference, ``u (m,)`` the input:

.. math::
    u &= -K y + L r                                                         && (5)\\
    \dot y_m &= A_m y_m + B_m r                                             && (2)\\
    \dot K &= \Lambda\,(\operatorname{sgn}(l)\, B_m^T \tilde P e y^T - \sigma (K - K_f))   && (9, 13)\\
    \dot L &= \Lambda\,(-\operatorname{sgn}(l)\, B_m^T \tilde P e r^T - \sigma (L - L_f))  && (9, 13)\\
    \dot K_f &= \lambda (K - K_f), \quad \dot L_f = \lambda (L - L_f)       && (10)

with ``e = y - y_m``, ``K, K_f (m, n)``, ``L, L_f (m, m)``, ``A_m (n, n)`` Hurwitz, ``B_m (n, m)``,
``Lambda (m, m)`` symmetric positive definite and ``P~ (n, n)`` from the Lyapunov equation (7)
``A_m^T P~ + P~ A_m + Q = 0``. Eq. (13) as printed drops the ``sgn(l)`` of eq. (9); it is kept here (the
chapter uses ``sgn(l) = 1``, where both agree).

Discretisation: the controller is sampled (jaxctl's controllers are discrete-time). At each sample
``t_k`` it measures ``y_k``, applies ``u_k = -K_k y_k + L_k r_k`` (optionally saturated) and integrates the
reference model and gain ODEs over ``[t_k, t_k + dt]`` with classic RK4 (``jaxctl.rk4_step``) holding
``y_k`` and ``r_k`` (the same zero-order hold the plant sees for ``u``), then projects the gains onto
optional boxes. The ODE's own rates are ``eig(A_m)``, ``-sigma eig(Lambda)`` and ``-lam``; RK4 is stable
while ``dt`` times each is below ~2.78 in magnitude (for the plasma-spray study, ``dt = 0.01`` ms and
``sigma Lambda <= 40`` per ms give ``0.4``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._controller import Controller
from .._integrate import rk4_step
from .._internal.checks import _check_symmetric
from .._internal.checks import concrete_array as _concrete
from ..lti import lyap

__all__ = ["MRACParams", "MRACState", "MRACVariables", "mrac", "mrac_params", "mrac_rates"]


class MRACParams(NamedTuple):
    """Parameters of the adaptive law (pytree leaves: vmap/grad over any of them).

    Attributes:
        A_m: ``(n, n)`` Hurwitz reference-model matrix (eq. 2).
        B_m: ``(n, m)`` reference-model input matrix (eq. 2).
        Lambda: ``(m, m)`` symmetric positive definite adaptation-rate matrix (eqs. 6, 9, 13).
        P: ``(n, n)`` symmetric positive definite ``P~`` of the Lyapunov equation (7).
        sigma: scalar sigma-modification (leakage) constant, ``>= 0`` (eqs. 9, 13).
        lam: scalar low-pass filter cut-off ``lambda`` (1 / time unit), ``>= 0`` (eq. 10).
        sgn_l: scalar ``sgn(l)``, +1 when ``L*`` is positive definite, -1 when negative definite.
    """

    A_m: jax.Array
    B_m: jax.Array
    Lambda: jax.Array
    P: jax.Array
    sigma: jax.Array
    lam: jax.Array
    sgn_l: jax.Array


class MRACVariables(NamedTuple):
    """The continuous variables the controller integrates between samples (eqs. 2, 10, 13).

    Attributes:
        y_m: ``(n,)`` reference-model state.
        K: ``(m, n)`` adaptive feedback gain.
        L: ``(m, m)`` adaptive feed-forward gain.
        K_f: ``(m, n)`` low-pass filtered ``K``.
        L_f: ``(m, m)`` low-pass filtered ``L``.
    """

    y_m: jax.Array
    K: jax.Array
    L: jax.Array
    K_f: jax.Array
    L_f: jax.Array


class MRACState(NamedTuple):
    """Controller state; ``simulate`` records it after every sample (``traj.controller_state``).

    The integrated fields hold their values at the *next* sample ``t_{k+1}``; ``e`` and ``u`` are the
    tracking error and input *of* sample ``k``.

    Attributes:
        y_m: ``(n,)`` reference-model state ``y_m(t_{k+1})``.
        K: ``(m, n)`` feedback gain ``K(t_{k+1})``.
        L: ``(m, m)`` feed-forward gain ``L(t_{k+1})``.
        K_f: ``(m, n)`` filtered feedback gain.
        L_f: ``(m, m)`` filtered feed-forward gain.
        e: ``(n,)`` tracking error ``y_k - y_m(t_k)``.
        u: ``(m,)`` input commanded at ``t_k`` (after the controller's own saturation).
        count: int32 sample counter.
    """

    y_m: jax.Array
    K: jax.Array
    L: jax.Array
    K_f: jax.Array
    L_f: jax.Array
    e: jax.Array
    u: jax.Array
    count: jax.Array


def _matrix(name: str, x, shape: tuple[int, ...], dtype) -> jax.Array:
    x = jnp.asarray(x)
    if x.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {x.shape}")
    v = _concrete(x)
    if v is not None and not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite")
    return x.astype(dtype)


def _nonnegative(name: str, x, dtype) -> jax.Array:
    x = jnp.asarray(x)
    if x.ndim != 0:
        raise ValueError(f"{name} must be a scalar, got shape {x.shape}")
    v = _concrete(x)
    if v is not None and not (np.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {v}")
    return x.astype(dtype)


def _spd(name: str, x: jax.Array) -> None:
    _check_symmetric(name, x, positive=True)


def mrac_params(
    A_m,
    B_m,
    Lambda,
    *,
    sigma=0.0,
    lam=0.0,
    P=None,
    Q=None,
    sgn_l=1.0,
) -> MRACParams:
    """Validate and assemble :class:`MRACParams` (the law's constants).

    Args:
        A_m: ``(n, n)`` Hurwitz reference-model matrix (eq. 2), 1 / time unit.
        B_m: ``(n, m)`` reference-model input matrix (eq. 2).
        Lambda: adaptation rates: ``(m, m)`` symmetric positive definite, ``(m,)`` positive diagonal or a
            positive scalar (times the identity).
        sigma: sigma-modification constant ``>= 0`` (eq. 9, 13); ``0`` for MRAC.
        lam: filter cut-off ``lambda >= 0`` in 1 / time unit (eq. 10); ``0`` freezes ``K_f, L_f``.
        P: ``(n, n)`` symmetric positive definite ``P~``; default solves eq. (7) with ``Q``.
        Q: ``(n, n)`` symmetric positive definite ``Q`` of eq. (7) (default identity; ``A_m = -0.5 I``
            then gives ``P~ = I``, the chapter's choice).
        sgn_l: ``+1`` or ``-1``, the sign of the ideal feed-forward gain ``L*``.

    Returns:
        :class:`MRACParams`.

    Raises:
        ValueError: on wrong shapes, non-finite entries, a non-Hurwitz ``A_m``, non-positive adaptation
            rates, negative ``sigma`` / ``lam``, ``P`` or ``Q`` not symmetric positive definite, or
            ``sgn_l`` not +-1. Checks that need values are skipped for traced arguments.
    """
    A_m, B_m = jnp.asarray(A_m), jnp.asarray(B_m)
    if A_m.ndim != 2 or A_m.shape[0] != A_m.shape[1]:
        raise ValueError(f"A_m must be square (n, n), got shape {A_m.shape}")
    n = A_m.shape[0]
    if B_m.ndim != 2 or B_m.shape[0] != n:
        raise ValueError(f"B_m must be (n, m) = ({n}, m), got shape {B_m.shape}")
    m = B_m.shape[1]
    Lambda, sigma, lam = jnp.asarray(Lambda), jnp.asarray(sigma), jnp.asarray(lam)
    dtype = jnp.result_type(float, A_m, B_m, Lambda, sigma, lam)
    A_m = _matrix("A_m", A_m, (n, n), dtype)
    B_m = _matrix("B_m", B_m, (n, m), dtype)
    a = _concrete(A_m)
    if a is not None and not np.max(np.linalg.eigvals(a).real) < 0:
        raise ValueError(f"A_m must be Hurwitz, its eigenvalues are {np.linalg.eigvals(a)}")
    Lambda = jnp.asarray(Lambda, dtype)
    if Lambda.ndim == 0:
        Lambda = Lambda * jnp.eye(m, dtype=dtype)
    elif Lambda.ndim == 1:
        if Lambda.shape != (m,):
            raise ValueError(f"a diagonal Lambda must have shape ({m},), got {Lambda.shape}")
        Lambda = jnp.diag(Lambda)
    Lambda = _matrix("Lambda", Lambda, (m, m), dtype)
    _spd("Lambda", Lambda)
    sigma = _nonnegative("sigma", sigma, dtype)
    lam = _nonnegative("lam", lam, dtype)
    if P is None:
        Q = jnp.eye(n, dtype=dtype) if Q is None else _matrix("Q", Q, (n, n), dtype)
        _spd("Q", Q)
        P = lyap(A_m.T, Q)  # A_m^T P + P A_m + Q = 0 (eq. 7)
        P = (P + P.T) / 2
    else:
        if Q is not None:
            raise ValueError("give P or Q, not both")
        P = _matrix("P", P, (n, n), dtype)
        _spd("P", P)
    s = _concrete(sgn_l)
    if s is not None and (s.shape != () or float(s) not in (1.0, -1.0)):
        raise ValueError(f"sgn_l must be +1 or -1, got {sgn_l}")
    return MRACParams(A_m, B_m, Lambda, P, sigma, lam, jnp.asarray(sgn_l, dtype))


#: Contractions over at most this many terms are written out as broadcast multiply-adds (XLA fuses them
#: with the surrounding element-wise work); longer ones go to ``einsum``.
_UNROLL_MAX = 8


def _lift(a: jax.Array, core: int, nb: int) -> jax.Array:
    """``a`` with ``core`` leading axes and either no batch axes or ``nb`` trailing ones, as ``core + nb``
    axes (singleton batch axes added), so batch-last arrays broadcast against it."""
    a = jnp.asarray(a)
    extra = a.ndim - core
    if extra not in (0, nb):
        raise ValueError(f"expected {core} core axes and 0 or {nb} trailing batch axes, got shape {a.shape}")
    return a.reshape(a.shape + (1,) * (nb - extra))


def _contract(a: jax.Array, b: jax.Array, nb: int) -> jax.Array:
    """``c[i, ...] = sum_j a[i, j, *S] b[j, ..., *S]`` for lifted ``a (p, q, *S)`` and ``b (q, [r,] *S)``
    (``nb = len(S)`` batch axes last): ``a @ b`` per batch member."""
    rest = b.ndim - 1 - nb  # 0: matrix-vector, 1: matrix-matrix
    q = a.shape[1]
    if q > _UNROLL_MAX:
        return jnp.einsum("ij...,j...->i...", a, b) if rest == 0 else jnp.einsum("ij...,jk...->ik...", a, b)
    out = None
    for j in range(q):
        aj = a[:, j]
        term = (aj[:, None] if rest else aj) * b[j]
        out = term if out is None else out + term
    return out


def mrac_rates(params: MRACParams, x: MRACVariables, y: jax.Array, r: jax.Array) -> MRACVariables:
    """Time derivatives of the reference model and the gains, eqs. (2), (10) and (13).

    Batch-last: every array may carry the same trailing batch axes ``S`` (``y (n, *S)``, ``K (m, n, *S)``,
    ``Lambda (m, m, *S)``, ``sigma (*S)``, ...), and any of them may omit them (shared by the batch), so a
    block of closed loops evaluates as one element-wise program with the batch in the fast (last) axis.
    Small products are written out as broadcast multiply-adds rather than matrix products, so XLA fuses
    them with the rest of the law: batch-last, a closed-loop RK4 step becomes a few vectorised loops and no
    matrix product (``benchmarks/mrac.py``); under ``vmap`` they measured as fast as the matrix products.

    Args:
        params: :class:`MRACParams`.
        x: :class:`MRACVariables` (``y_m (n,)``, ``K, K_f (m, n)``, ``L, L_f (m, m)``).
        y: ``(n,)`` measured output.
        r: ``(m,)`` reference.

    Returns:
        :class:`MRACVariables` of derivatives (per time unit), each of shape ``(core..., *S)`` (``S = ()``
        when no input is batched).

    Raises:
        ValueError: if an array has batch axes that are neither absent nor ``len(S)`` trailing axes.
    """
    p = params
    y, r = jnp.asarray(y), jnp.asarray(r)
    core = [(y, 1), (r, 1), (x.y_m, 1), (x.K, 2), (x.L, 2), (x.K_f, 2), (x.L_f, 2), (p.A_m, 2),
            (p.B_m, 2), (p.Lambda, 2), (p.P, 2), (p.sigma, 0), (p.lam, 0), (p.sgn_l, 0)]  # fmt: skip
    nb = max(jnp.ndim(a) - c for a, c in core)
    y, r, ym = (_lift(a, 1, nb) for a in (y, r, x.y_m))
    K, L, K_f, L_f = (_lift(a, 2, nb) for a in (x.K, x.L, x.K_f, x.L_f))
    A_m, B_m, Lam, P = (_lift(a, 2, nb) for a in (p.A_m, p.B_m, p.Lambda, p.P))
    sigma, lam, sgn_l = (_lift(a, 0, nb) for a in (p.sigma, p.lam, p.sgn_l))
    S = np.broadcast_shapes(*(a.shape[a.ndim - nb :] for a in (y, r, ym, K, L, K_f, L_f, A_m, B_m, Lam, P,
                                                              sigma, lam, sgn_l)))  # fmt: skip
    e = y - ym
    w = sgn_l * _contract(jnp.swapaxes(B_m, 0, 1), _contract(P, e, nb), nb)  # (m,): sgn(l) B_m^T P~ e
    dK = _contract(Lam, w[:, None] * y[None, :] - sigma * (K - K_f), nb)
    dL = _contract(Lam, -w[:, None] * r[None, :] - sigma * (L - L_f), nb)
    out = MRACVariables(
        y_m=_contract(A_m, ym, nb) + _contract(B_m, r, nb),
        K=dK,
        L=dL,
        K_f=lam * (K - K_f),
        L_f=lam * (L - L_f),
    )
    return MRACVariables(*(jnp.broadcast_to(d, d.shape[: d.ndim - nb] + S) for d in out))


def _bounds(name: str, bounds, shape, dtype):
    if bounds is None:
        return None
    if len(bounds) != 2:
        raise ValueError(f"{name} must be a pair (lower, upper)")
    lo, hi = (None if b is None else jnp.broadcast_to(jnp.asarray(b, dtype), shape) for b in bounds)
    if lo is not None and hi is not None:
        lv, hv = _concrete(lo), _concrete(hi)
        if lv is not None and hv is not None and np.any(lv > hv):
            raise ValueError(f"{name}: lower bound above upper bound")
    return lo, hi


def _clip(x, bounds):
    if bounds is None:
        return x
    lo, hi = bounds
    if lo is not None:
        x = jnp.maximum(x, lo)
    if hi is not None:
        x = jnp.minimum(x, hi)
    return x


def mrac(
    A_m,
    B_m,
    Lambda,
    dt: float,
    *,
    sigma=0.0,
    lam=0.0,
    P=None,
    Q=None,
    sgn_l=1.0,
    K0=None,
    L0=None,
    Kf0=None,
    Lf0=None,
    ym0=None,
    u_min=None,
    u_max=None,
    K_bounds=None,
    L_bounds=None,
    substeps: int = 1,
) -> Controller:
    """MIMO model reference adaptive controller: MRAC / R-MRAC / MR-MRAC (seed 000 ch. 1, eqs. 2-13).

    ``u = -K y + L r`` (eq. 5) with ``K, L`` adapted by the sigma-modified law with low-frequency learning
    (eq. 13) and filtered gains ``K_f, L_f`` (eq. 10); ``sigma = lam = 0`` is MRAC (eq. 6), ``lam = 0``
    R-MRAC (eq. 9). The reference model (eq. 2) runs inside the controller. See the module docstring for
    the discretisation (RK4 over each sample with ``y, r`` held).

    Args:
        A_m: ``(n, n)`` Hurwitz reference-model matrix, 1 / time unit.
        B_m: ``(n, m)`` reference-model input matrix; ``r`` and ``u`` both have ``m`` entries.
        Lambda: adaptation rates ``(m, m)`` SPD, ``(m,)`` diagonal, or scalar (see :func:`mrac_params`).
        dt: controller sample time (time unit of ``A_m``; pass ``control_every * plant dt`` to
            ``simulate``'s plant sample when the controller runs slower than the plant).
        sigma: sigma-modification constant ``>= 0``.
        lam: low-pass filter cut-off ``lambda >= 0`` (1 / time unit).
        P, Q: ``P~`` directly, or ``Q`` of the Lyapunov equation (7) (default ``Q = I``).
        sgn_l: ``sgn(l)``, +1 or -1.
        K0: ``(m, n)`` initial feedback gain (default zeros).
        L0: ``(m, m)`` initial feed-forward gain (default zeros).
        Kf0, Lf0: initial filter states (default ``K0``, ``L0`` as in eq. 10).
        ym0: ``(n,)`` initial reference-model state (default: the first measurement ``y0``, as eq. 30's
            ``v_m(0) = v_0``).
        u_min, u_max: optional input saturation ``(m,)`` or scalars, applied to ``u`` inside the
            controller (the gain law itself is unchanged).
        K_bounds, L_bounds: optional ``(lower, upper)`` boxes (arrays broadcastable to the gain's shape,
            or ``None`` per side); the gains (and their filters) are projected onto them after every
            sample.
        substeps: RK4 sub-steps per sample (static int >= 1).

    Returns:
        A :class:`~jaxctl.Controller` whose state is :class:`MRACState`.

    Raises:
        ValueError: see :func:`mrac_params`; also for wrong ``K0``/``L0``/``ym0`` shapes, ``dt <= 0``,
            inconsistent bounds or ``substeps < 1``.

    Example:
        >>> import jax.numpy as jnp, jaxctl
        >>> from jaxctl.controllers import mrac
        >>> plant = jaxctl.state_space([[-1.0]], [[2.0]])  # dy/dt = -y + 2u (unknown to the controller)
        >>> ctrl = mrac([[-3.0]], [[3.0]], 2.0, dt=0.01)
        >>> traj = jaxctl.simulate(plant, ctrl, jnp.zeros(1), jaxctl.signals.constant(1.0), dt=0.01,
        ...                        steps=3000)
        >>> bool(abs(traj.y[-1, 0] - 1.0) < 1e-2)
        True
    """
    params = mrac_params(A_m, B_m, Lambda, sigma=sigma, lam=lam, P=P, Q=Q, sgn_l=sgn_l)
    n, m = params.B_m.shape
    dtype = params.A_m.dtype
    if not float(dt) > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
    K0 = jnp.zeros((m, n), dtype) if K0 is None else _matrix("K0", K0, (m, n), dtype)
    L0 = jnp.zeros((m, m), dtype) if L0 is None else _matrix("L0", L0, (m, m), dtype)
    Kf0 = K0 if Kf0 is None else _matrix("Kf0", Kf0, (m, n), dtype)
    Lf0 = L0 if Lf0 is None else _matrix("Lf0", Lf0, (m, m), dtype)
    ym0 = None if ym0 is None else _matrix("ym0", ym0, (n,), dtype)
    u_lim = _bounds("(u_min, u_max)", (u_min, u_max), (m,), dtype)
    kb = _bounds("K_bounds", K_bounds, (m, n), dtype)
    lb = _bounds("L_bounds", L_bounds, (m, m), dtype)

    def vector_field(y, r):
        return lambda x, s: mrac_rates(params, x, y, r)

    def init(y0, r0):
        y0 = jnp.asarray(y0, dtype)
        if y0.shape != (n,):
            raise ValueError(f"y0 must have shape ({n},), got {y0.shape}")
        if jnp.shape(r0) != (m,):
            raise ValueError(f"r0 must have shape ({m},), got {jnp.shape(r0)}")
        ym = y0 if ym0 is None else ym0
        return MRACState(
            ym, _clip(K0, kb), _clip(L0, lb), _clip(Kf0, kb), _clip(Lf0, lb),
            jnp.zeros((n,), dtype), jnp.zeros((m,), dtype), jnp.zeros((), jnp.int32),
        )  # fmt: skip

    def step(state, y, r, t):
        y, r = jnp.asarray(y, dtype), jnp.asarray(r, dtype)
        e = y - state.y_m
        u = _clip(-state.K @ y + state.L @ r, u_lim)  # eq. (5)
        x = MRACVariables(state.y_m, state.K, state.L, state.K_f, state.L_f)
        x = rk4_step(vector_field(y, r), x, jnp.asarray(t, dtype), dt, substeps)
        K, L = _clip(x.K, kb), _clip(x.L, lb)
        K_f, L_f = _clip(x.K_f, kb), _clip(x.L_f, lb)
        return u, MRACState(x.y_m, K, L, K_f, L_f, e, u, state.count + 1)

    return Controller(init, step)
