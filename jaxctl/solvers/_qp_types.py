"""Types of the ADMM QP solver: problem, settings, solution and status codes.

The problem is the one OSQP solves (Stellato et al., "OSQP: an operator splitting solver for
quadratic programs", Math. Prog. Comp. 2020, eq. 1)::

    minimise    1/2 x' P x + q' x
    subject to  l <= A x <= u

with ``P`` symmetric positive semidefinite, ``l`` and ``u`` allowed to hold ``-inf`` / ``+inf`` and
equality rows written as ``l[i] == u[i]``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax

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


class QPSettings(NamedTuple):
    """Static settings of :func:`solve_qp` (hashable: changing them recompiles).

    Defaults are those of OSQP 1.0 (Python interface 1.1), except that polishing is off and
    ``max_iter`` is rounded up to a multiple of ``check_interval``.

    Attributes:
        rho: initial ADMM step size of inequality rows (equality rows use ``1e3 * rho``, free rows
            ``1e-6``).
        rho_estimate: without a warm start, start from ``sqrt(lambda_min lambda_max)`` of the
            scaled ``P`` instead of ``rho`` (the optimal step of a box-constrained QP,
            Ghadimi et al. 2015; ``rho`` stays the fallback for ill-conditioned or singular
            ``P``). Off by default (OSQP's rule). Measured on set (a) of ``benchmarks/qp.py``
            (1,024 four-tank MPC QPs, eps 1e-7, early polish): the estimate is 0.0053 and the
            mean iteration count falls from 104 (rho 0.1: OSQP's adaptation adopts ~0.0035 only
            after 50 iterations) to 70 (a hand-tuned rho = 0.003 gives 54), the CPU time per QP
            by 1.2-1.7x (same runs, 2 shared and loaded cores).
        sigma: regularisation of the x-update.
        alpha: over-relaxation parameter in ``(0, 2)``.
        eps_abs: absolute tolerance of the termination test.
        eps_rel: relative tolerance of the termination test.
        eps_prim_inf: tolerance of the primal infeasibility certificate.
        eps_dual_inf: tolerance of the dual infeasibility certificate.
        max_iter: maximum number of ADMM iterations (rounded up to ``check_interval``).
        check_interval: iterations between two termination checks (OSQP ``check_termination``).
        first_check: iterations before the first termination check (0: ``check_interval``);
            the later checks follow every ``check_interval``. A check with ``early_polish`` costs
            as much as dozens of iterations on a shared batch, and a polish of a wrong active set
            is wasted: checking late the first time pays where most problems need about that
            many iterations anyway. Problems that converge sooner wait for it (warm starts
            too). Set (a) of ``benchmarks/qp.py`` (early polish, rho 0.003, float32 iterations, one
            polish refinement, freed memory kept, one core, same run): 83 -> 64 us per QP with
            60 (55: no gain, 284 instead of 242 of the 1,024 members still run after the first
            check, too many for the first compaction).
        check_dualgap: also require the duality gap to meet the tolerances (as OSQP 1.0).
        adaptive_rho: adapt rho from the ratio of primal and dual residuals.
        adaptive_rho_interval: iterations between rho updates; a multiple of ``check_interval``
            (an update is due at the first check at or past each multiple of it).
        adaptive_rho_tolerance: adopt a new rho only if it differs by this factor (>= 1).
        scaling: number of Ruiz equilibration passes (0 disables scaling).
        polish: try to polish the solution by an active-set KKT solve after ADMM.
        polish_delta: regularisation of the polishing KKT system.
        polish_refine_iter: iterative refinement steps of polishing.
        kkt_solver: ``"cholesky"`` (triangular solves), ``"inverse"`` (explicit inverse of the
            reduced KKT matrix, computed from its Cholesky factor whenever rho changes, applied
            as a matrix product: several times faster for batches with shared ``P``, ``A``, a
            little less accurate on ill-conditioned problems; the termination test always
            measures the true residuals) or ``"auto"``: inverse for a shared batch of more than
            one problem, Cholesky otherwise.
        early_polish: at every termination check, also polish running problems (an active-set
            KKT solve, as ``polish``) and stop a problem as soon as its polished point passes the
            termination test. Reaches tight tolerances in far fewer iterations once the active
            set is identified; costs one small factorisation per problem and check (on the
            shared-batch path one ``min(m, n)``-sized Cholesky; problems with more active rows
            than that are not polished). The status stays an honest SUCCESS: the polished point
            meets the same test as an ADMM iterate.
        shared_batch: under ``jax.vmap`` with unbatched ``P`` and ``A``, solve the batch with one
            scaling, one factorisation and a batch-shared rho (matrix-matrix iterations). If
            False, every member runs its own solver (own rho and factorisation).
        float32_iterations: with float64 data, run up to this many ADMM iterations in float32
            before float64 takes over (0: none; ignored for float32 data). Termination and
            infeasibility tests, polishing residuals and the returned solution stay float64, so
            a status means what it means without this option; during these iterations the early
            polish factorises in float32 and refines in float64, and rho adapts only to members
            whose residuals are above float32's rounding level. ADMM alone stalls near float32's
            relative accuracy (~1e-7), so this pays where the early polish or loose tolerances
            finish most problems, and costs up to the budget in extra iterations where they do
            not (the MPC peer set at eps 1e-9, no polish: mean 167 -> 310 iterations at 200).
            Set (a) of ``benchmarks/qp.py`` (eps 1e-7, early polish, rho 0.003, 200, one core):
            the same iterations and 2.1e-11 accuracy, 7-20 % less time per QP (three runs); with
            ``polish_refine_iter=1``, ``polish_delta=1e-8`` as well, 25-37 % less at 1.4e-9.
    """

    rho: float = 0.1
    rho_estimate: bool = False
    sigma: float = 1e-6
    alpha: float = 1.6
    eps_abs: float = 1e-3
    eps_rel: float = 1e-3
    eps_prim_inf: float = 1e-4
    eps_dual_inf: float = 1e-4
    max_iter: int = 4000
    check_interval: int = 25
    check_dualgap: bool = True
    adaptive_rho: bool = True
    adaptive_rho_interval: int = 50
    adaptive_rho_tolerance: float = 5.0
    scaling: int = 10
    polish: bool = False
    polish_delta: float = 1e-6
    polish_refine_iter: int = 3
    kkt_solver: str = "auto"
    early_polish: bool = False
    shared_batch: bool = True
    float32_iterations: int = 0
    first_check: int = 0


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
