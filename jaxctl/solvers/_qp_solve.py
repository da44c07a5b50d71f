"""Public entry point :func:`solve_qp` and its input validation."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .._internal.checks import _check_symmetric, _concrete, _is_traced
from ._qp_diff import make_diff_core
from ._qp_types import QPProblem, QPSettings, QPSolution, QPStatus

_KKT_SOLVERS = ("auto", "cholesky", "inverse")
_DEFAULT_SETTINGS = QPSettings()


def validate_settings(s: QPSettings) -> None:
    """Raise ``ValueError`` for inconsistent :class:`QPSettings`."""
    if not isinstance(s, QPSettings):
        raise ValueError(f"settings must be a QPSettings, got {type(s).__name__}")
    if s.rho is not None and not (np.isfinite(s.rho) and s.rho > 0):
        raise ValueError(f"settings.rho must be None or finite and > 0, got {s.rho!r}")
    for name in ("sigma", "eps_prim_inf", "eps_dual_inf", "polish_delta"):
        v = getattr(s, name)
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"settings.{name} must be finite and > 0, got {v!r}")
    for name in ("eps_abs", "eps_rel"):
        v = getattr(s, name)
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"settings.{name} must be finite and >= 0, got {v!r}")
    if not 0.0 < s.alpha < 2.0:
        raise ValueError(f"settings.alpha must lie in (0, 2), got {s.alpha!r}")
    for name in ("max_iter", "check_interval", "adaptive_rho_interval"):
        v = getattr(s, name)
        if not (isinstance(v, (int, np.integer)) and v >= 1):
            raise ValueError(f"settings.{name} must be an integer >= 1, got {v!r}")
    if s.adaptive_rho_interval % s.check_interval:
        raise ValueError(
            "settings.adaptive_rho_interval must be a multiple of check_interval, got "
            f"{s.adaptive_rho_interval} and {s.check_interval}"
        )
    if not s.adaptive_rho_tolerance >= 1.0:
        raise ValueError("settings.adaptive_rho_tolerance must be >= 1")
    for name in ("scaling", "polish_refine_iter", "float32_iterations", "first_check"):
        v = getattr(s, name)
        may_be_auto = name in ("float32_iterations", "first_check")
        if v is None and may_be_auto:
            continue
        if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 0):
            extra = " or None" if may_be_auto else ""
            raise ValueError(f"settings.{name} must be an integer >= 0{extra}, got {v!r}")
    if not (s.early_polish is None or isinstance(s.early_polish, bool)):
        raise ValueError(f"settings.early_polish must be None, True or False, got {s.early_polish!r}")
    if s.first_check is not None and s.first_check > s.max_iter:
        raise ValueError(f"settings.first_check must be <= max_iter, got {s.first_check} > {s.max_iter}")
    if s.kkt_solver not in _KKT_SOLVERS:
        raise ValueError(f"settings.kkt_solver must be one of {_KKT_SOLVERS}, got {s.kkt_solver!r}")


def _as_array(name, v):
    if hasattr(v, "toarray") and not isinstance(v, (jax.Array, np.ndarray)):
        v = v.toarray()  # scipy.sparse convenience
    arr = v if _is_traced(v) or isinstance(v, jax.Array) else np.asarray(v)
    kind = np.dtype(arr.dtype).kind
    if kind not in "fiub":
        raise ValueError(f"{name} must be a real array, got dtype {arr.dtype}")
    return arr


def validate_problem(problem: QPProblem) -> QPProblem:
    """Check shapes, dtypes and (for concrete arrays) values; return arrays of one float dtype.

    Raises:
        ValueError: bad shapes or dtypes, non-finite ``P``, ``q``, ``A``, NaN bounds, ``l > u``,
            ``l = +inf`` or ``u = -inf``, a non-symmetric or (clearly) indefinite ``P``.
    """
    if not isinstance(problem, tuple) or len(problem) != 5:
        raise ValueError("problem must be a QPProblem(P, q, A, l, u)")
    names = ("P", "q", "A", "l", "u")
    arrs = [_as_array(n_, v) for n_, v in zip(names, problem, strict=True)]
    P, q, A, l, u = arrs
    if P.ndim != 2 or P.shape[0] != P.shape[1] or P.shape[0] < 1:
        raise ValueError(f"P must be square (n, n) with n >= 1, got shape {P.shape}")
    n = P.shape[0]
    if q.shape != (n,):
        raise ValueError(f"q must have shape ({n},), got {q.shape}")
    if A.ndim != 2 or A.shape[1] != n:
        raise ValueError(f"A must have shape (m, {n}), got {A.shape}")
    m = A.shape[0]
    for name, v in (("l", l), ("u", u)):
        if v.shape != (m,):
            raise ValueError(f"{name} must have shape ({m},), got {v.shape}")
    floats = [np.dtype(a.dtype) for a in arrs if np.dtype(a.dtype).kind == "f"]
    # common floating dtype; integer-only data takes JAX's default float (float32 without x64)
    dtype = np.result_type(*floats) if floats else np.dtype(jnp.asarray(0.0).dtype)
    if _concrete(*arrs):
        Pn, qn, An, ln, un = (np.asarray(a, dtype=np.float64) for a in arrs)
        for name, v in (("P", Pn), ("q", qn), ("A", An)):
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be finite")
        if np.any(np.isnan(ln)) or np.any(np.isnan(un)):
            raise ValueError("l and u must not contain NaN")
        if np.any(ln > un):
            i = int(np.argmax(ln > un))
            raise ValueError(f"l must be <= u; row {i} has l = {ln[i]!r} > u = {un[i]!r}")
        if np.any(ln == np.inf) or np.any(un == -np.inf):
            raise ValueError("l must be < +inf and u must be > -inf")
        _check_symmetric("P", Pn.astype(dtype), semidefinite=True, hint=" (pass (P + P.T) / 2 for 1/2 x'Px)")
    cast = [jnp.asarray(a, dtype=dtype) for a in arrs]
    return QPProblem(*cast)


@functools.lru_cache(maxsize=64)
def _jitted(settings: QPSettings):
    core = make_diff_core(settings)

    def run(P, q, A, l, u, x0, z0, y0, rho0):
        x, y, z, status, iters, prim, dual, gap, rho = core(P, q, A, l, u, x0, z0, y0, rho0)
        obj = 0.5 * jnp.dot(x, P @ x) + jnp.dot(q, x)
        obj = jnp.where(status == int(QPStatus.PRIMAL_INFEASIBLE), jnp.inf, obj)
        obj = jnp.where(status == int(QPStatus.DUAL_INFEASIBLE), -jnp.inf, obj)
        stop = jax.lax.stop_gradient
        return QPSolution(x, y, z, status, iters, stop(prim), stop(dual), stop(gap), obj, stop(rho))

    return jax.jit(run)


def _parse_call(args, settings, init):
    """``(problem, settings, init)`` from either call form of :func:`solve_qp`."""
    if args and isinstance(args[0], tuple):
        problem, rest = args[0], args[1:]
    elif len(args) >= 5:
        problem, rest = QPProblem(*args[:5]), args[5:]
    else:
        raise ValueError(
            "call solve_qp(problem, settings=None, init=None) with a QPProblem(P, q, A, l, u), or "
            f"solve_qp(P, q, A, l, u, settings=None, init=None); got {len(args)} positional arguments"
        )
    if len(rest) > 2:
        raise ValueError(f"solve_qp takes at most settings and init after the problem, got {len(rest)} more")
    given = dict(zip(("settings", "init"), rest))
    if "settings" in given and settings is not None or "init" in given and init is not None:
        raise ValueError("settings or init given twice (positionally and by keyword)")
    settings = given.get("settings", settings)
    init = given.get("init", init)
    return problem, _DEFAULT_SETTINGS if settings is None else settings, init


def solve_qp(*args, settings: QPSettings | None = None, init: QPSolution | None = None) -> QPSolution:
    """Solve ``min 1/2 x'Px + q'x  s.t.  l <= Ax <= u`` by ADMM (the OSQP algorithm).

    Call it as ``solve_qp(problem, settings, init)`` with a :class:`QPProblem`, or OSQP-style as
    ``solve_qp(P, q, A, l, u, settings=..., init=...)``. Works under ``jit`` (``settings`` is a
    static argument: ``jax.jit(solve_qp)(problem, settings)`` compiles once per distinct
    settings), ``vmap`` (with unbatched ``P`` and ``A`` the batch shares one scaling and
    factorisation) and first derivatives in forward and reverse mode (``jvp``, ``jacfwd``,
    ``grad``, ``jacrev``: implicit differentiation of the KKT system of ``x``, ``y``, ``z``).

    Args:
        problem: :class:`QPProblem` with ``P`` (n, n), ``q`` (n,), ``A`` (m, n), ``l``, ``u``
            (m,); or the five arrays. They are cast to their common floating dtype (float32 or
            float64).
        settings: :class:`QPSettings` (default: ``QPSettings()``, options chosen by the solver).
        init: a previous :class:`QPSolution` of a problem of the same shape to warm-start
            ``x``, ``z``, ``y`` and ``rho`` (a non-finite warm start is ignored under ``jit``).

    Returns:
        :class:`QPSolution`; check ``status`` (a :class:`QPStatus` code). Under ``jit`` and
        ``vmap``, invalid data comes back as ``INVALID_INPUT`` for the members it concerns; the
        other members of a batch are solved as if it were absent.

    Raises:
        ValueError: invalid problem data or settings (checked before tracing; value checks only
            for concrete arrays).

    Example:
        >>> import jax.numpy as jnp
        >>> from jaxctl.solvers import QPSettings, solve_qp
        >>> P, q = jnp.eye(2), jnp.array([1.0, -1.0])
        >>> A, l, u = jnp.eye(2), jnp.zeros(2), jnp.ones(2)
        >>> sol = solve_qp(P, q, A, l, u, settings=QPSettings(eps_abs=1e-8, eps_rel=1e-8))
        >>> [round(float(v), 3) + 0.0 for v in sol.x], int(sol.status)
        ([0.0, 1.0], 0)
    """
    problem, settings, init = _parse_call(args, settings, init)
    validate_settings(settings)
    P, q, A, l, u = validate_problem(problem)
    dtype = P.dtype
    n, m = q.shape[0], l.shape[0]
    if init is None:
        x0 = jnp.zeros((n,), dtype)
        z0 = jnp.zeros((m,), dtype)
        y0 = jnp.zeros((m,), dtype)
        rho0 = jnp.asarray(jnp.nan, dtype)  # NaN: the settings' rule (settings.rho or the estimate)
    else:
        x0, z0, y0 = (jnp.asarray(v, dtype) for v in (init.x, init.z, init.y))
        rho0 = jnp.asarray(init.rho, dtype)
        if x0.shape != (n,) or z0.shape != (m,) or y0.shape != (m,) or rho0.shape != ():
            raise ValueError("init must be a QPSolution of a problem with the same n and m")
        if _concrete(x0, y0, z0) and not all(np.all(np.isfinite(np.asarray(v))) for v in (x0, y0, z0)):
            raise ValueError("init must be finite")
    return _jitted(settings)(P, q, A, l, u, x0, z0, y0, rho0)
