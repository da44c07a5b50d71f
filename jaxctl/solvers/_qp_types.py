"""Types of the ADMM QP solver: problem, settings, solution and status codes.

The problem is the one OSQP solves (Stellato et al., "OSQP: an operator splitting solver for
quadratic programs", Math. Prog. Comp. 2020, eq. 1)::

    minimise    1/2 x' P x + q' x
    subject to  l <= A x <= u

with ``P`` symmetric positive semidefinite, ``l`` and ``u`` allowed to hold ``-inf`` / ``+inf`` and
equality rows written as ``l[i] == u[i]``.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
from jax.tree_util import register_static

from .._status import Status


class QPStatus(Status):
    """Integer status of :func:`solve_qp`, stored as an ``int32`` array in :class:`QPSolution`.

    ``QPStatus(int(solution.status)).message`` explains a code; :func:`jaxctl.raise_if_failed` raises on
    a failure outside ``jit`` (``SOLVED_INACCURATE`` passes unless ``strict=True``).
    """

    SUCCESS = 0
    SOLVED_INACCURATE = 1
    MAX_ITER = 2
    PRIMAL_INFEASIBLE = 3
    DUAL_INFEASIBLE = 4
    PRIMAL_INFEASIBLE_INACCURATE = 5
    DUAL_INFEASIBLE_INACCURATE = 6
    NUMERICAL_ERROR = 7
    INVALID_INPUT = 8

    @classmethod
    def _messages(cls) -> dict[int, str]:
        return _MESSAGES

    @classmethod
    def _usable(cls) -> frozenset[int]:
        return frozenset({1})


_MESSAGES = {
    0: "Solved to the requested tolerances (eps_abs, eps_rel).",
    1: "max_iter reached; the iterate meets the termination test only with tolerances 10x looser.",
    2: "max_iter reached without meeting the termination test.",
    3: "The problem is primal infeasible; `y` holds the certificate (A'y = 0, support < 0).",
    4: "The problem is dual infeasible (unbounded below); `x` holds the certificate direction.",
    5: "max_iter reached; primal infeasibility detected only with 10x looser tolerances.",
    6: "max_iter reached; dual infeasibility detected only with 10x looser tolerances.",
    7: "A non-finite value appeared in the iterates; the last finite iterate is returned.",
    8: (
        "Invalid data, found under jit/vmap where it cannot raise: l > u, a NaN bound, l = +inf or "
        "u = -inf, a non-finite P, q or A, or a P that is not symmetric positive semidefinite; "
        "x, y, z are NaN."
    ),
}

#: Internal marker of a problem whose iterations still run (never returned).
RUNNING = -1


class QPProblem(NamedTuple):
    """Data of ``min 1/2 x'Px + q'x  s.t.  l <= Ax <= u``.

    Attributes:
        P: ``(n, n)`` symmetric positive semidefinite cost matrix.
        q: ``(n,)`` linear cost.
        A: ``(m, n)`` constraint matrix (``m = 0`` allowed).
        l: ``(m,)`` lower bounds, ``-inf`` allowed.
        u: ``(m,)`` upper bounds, ``+inf`` allowed; ``l[i] == u[i]`` is an equality row.
    """

    P: jax.Array
    q: jax.Array
    A: jax.Array
    l: jax.Array
    u: jax.Array


@register_static
@dataclasses.dataclass(frozen=True)
class QPSettings:
    """Settings of :func:`solve_qp` (static: hashable, a valid ``jax.jit`` argument; a change recompiles).

    Options left at ``None`` are chosen by the solver from the problem (each says how below);
    :meth:`osqp` gives OSQP 1.0's own defaults, for comparisons with OSQP. Usually only the
    tolerances need setting. ``settings.replace(eps_abs=1e-6)`` (or ``_replace``, as for a
    ``NamedTuple``) changes options.

    Attributes:
        eps_abs, eps_rel: absolute and relative tolerances of the termination test (OSQP's).
            Change them first: they set the accuracy and most of the run time.
        eps_prim_inf, eps_dual_inf: tolerances of the infeasibility certificates.
        max_iter: most ADMM iterations (rounded up to a multiple of ``check_interval``).
        rho: initial ADMM step of inequality rows (equality rows use ``1e3 rho``, free rows
            ``1e-6``). ``None``: estimated from the scaled ``P`` (``sqrt(lambda_min lambda_max)``,
            the optimal step of a box-constrained QP; ``0.1`` where ``P`` is singular). Set it when
            you know a good step for a family of problems.
        sigma: regularisation of the x-update.
        alpha: over-relaxation in ``(0, 2)``.
        adaptive_rho: adapt rho from the ratio of primal and dual residuals (OSQP's rule; on a
            shared batch, the geometric mean over the running members).
        adaptive_rho_interval: iterations between rho updates, a multiple of ``check_interval``.
        adaptive_rho_tolerance: adopt a new rho only if it differs by this factor (>= 1).
        check_interval: iterations between termination checks.
        first_check: iterations before the first check (``0``: ``check_interval``). Later checks
            follow every ``check_interval``. ``None``: ``2 check_interval`` on a shared batch
            with early polish (a check costs dozens of iterations there, and few members are done
            sooner), else ``check_interval``.
        check_dualgap: also require the duality gap to meet the tolerances (as OSQP 1.0).
        scaling: Ruiz equilibration passes (0 disables scaling).
        polish: polish the solved members once more after ADMM (OSQP's ``polish``).
        early_polish: at every check, also try an active-set KKT solve on the running members and
            stop those whose polished point passes the termination test (it is preferred whenever
            it passes: exact up to rounding). A member stops on its ADMM iterate alone only once
            that meets tolerances 100x tighter (an ADMM iterate is only as accurate as its
            residuals over the curvature of ``P``), or at ``max_iter``. ``None``: on wherever there
            are constraint rows. Turn it off for problems with many more active rows than
            variables, where it cannot succeed and only costs.
        polish_delta: regularisation of the polishing KKT system.
        polish_refine_iter: iterative refinement steps of polishing.
        kkt_solver: ``"cholesky"`` (triangular solves), ``"inverse"`` (an explicit inverse of the
            reduced KKT matrix applied as a matrix product: faster for shared batches, slightly
            less accurate on ill-conditioned problems) or ``"auto"`` (inverse for a shared batch
            of more than one problem).
        shared_batch: under ``jax.vmap`` with unbatched ``P`` and ``A``, solve the batch with one
            scaling and factorisation and a batch-shared rho. ``False``: every member runs alone.
        float32_iterations: with float64 data, run up to this many ADMM iterations in float32
            before float64 takes over (tests, polishing residuals and the solution stay float64,
            so a status means the same). ``None``: 200 on a shared batch with early polish whose
            scaled KKT matrix has a condition number of at most ``1e4``, else 0. ADMM alone
            stalls near float32's accuracy (~1e-7): set 0 for tight tolerances without polishing.
    """

    eps_abs: float = 1e-3
    eps_rel: float = 1e-3
    eps_prim_inf: float = 1e-4
    eps_dual_inf: float = 1e-4
    max_iter: int = 4000
    rho: float | None = None
    sigma: float = 1e-6
    alpha: float = 1.6
    adaptive_rho: bool = True
    adaptive_rho_interval: int = 50
    adaptive_rho_tolerance: float = 5.0
    check_interval: int = 25
    first_check: int | None = None
    check_dualgap: bool = True
    scaling: int = 10
    polish: bool = False
    early_polish: bool | None = None
    polish_delta: float = 1e-6
    polish_refine_iter: int = 3
    kkt_solver: str = "auto"
    shared_batch: bool = True
    float32_iterations: int | None = None

    def replace(self, **changes) -> QPSettings:
        """A copy with ``changes`` applied (``QPSettings.replace(eps_abs=1e-6)``)."""
        return dataclasses.replace(self, **changes)

    _replace = replace  # the NamedTuple spelling, kept for code written against it

    @classmethod
    def osqp(cls, **changes) -> QPSettings:
        """OSQP 1.0's defaults (Python interface 1.1), with ``changes`` applied.

        For comparisons with OSQP: rho 0.1, no early polish, first check after ``check_interval``
        iterations, no float32 iterations, no final polish.
        """
        base = cls(rho=0.1, early_polish=False, first_check=0, float32_iterations=0)
        return base.replace(**changes)


class QPSolution(NamedTuple):
    """Result of :func:`solve_qp`; pass it as ``init`` to warm-start the next solve.

    Attributes:
        x: ``(n,)`` primal solution (dual infeasibility certificate if DUAL_INFEASIBLE).
        y: ``(m,)`` dual solution, ``y > 0`` at active upper bounds, ``y < 0`` at active lower
            bounds (primal infeasibility certificate if PRIMAL_INFEASIBLE).
        z: ``(m,)`` constraint values ``A x`` projected on ``[l, u]``.
        status: ``()`` int32, a :class:`QPStatus` code.
        iterations: ``()`` int32, ADMM iterations run.
        primal_residual: ``()`` ``||A x - z||_inf`` (unscaled).
        dual_residual: ``()`` ``||P x + q + A'y||_inf`` (unscaled).
        duality_gap: ``()`` ``|x'Px + q'x + sup_{l<=v<=u} y'v|`` (unscaled).
        objective: ``()`` ``1/2 x'Px + q'x``.
        rho: ``()`` final rho of inequality rows (in scaled space), reused by warm starts.
    """

    x: jax.Array
    y: jax.Array
    z: jax.Array
    status: jax.Array
    iterations: jax.Array
    primal_residual: jax.Array
    dual_residual: jax.Array
    duality_gap: jax.Array
    objective: jax.Array
    rho: jax.Array

    status_enum = QPStatus
