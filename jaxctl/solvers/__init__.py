"""Numerical solvers: the ADMM (OSQP-algorithm) QP solver ``solve_qp`` and batched nonlinear least
squares (``levenberg_marquardt``, ``levenberg_marquardt_batch``)."""

from ._least_squares import LeastSquaresResult as LeastSquaresResult
from ._least_squares import LeastSquaresStatus as LeastSquaresStatus
from ._least_squares import levenberg_marquardt as levenberg_marquardt
from ._least_squares import levenberg_marquardt_batch as levenberg_marquardt_batch
from ._qp_solve import solve_qp as solve_qp
from ._qp_solve import validate_problem as validate_problem
from ._qp_types import QPProblem as QPProblem
from ._qp_types import QPSettings as QPSettings
from ._qp_types import QPSolution as QPSolution
from ._qp_types import QPStatus as QPStatus

__all__ = [
    "LeastSquaresResult",
    "LeastSquaresStatus",
    "QPProblem",
    "QPSettings",
    "QPSolution",
    "QPStatus",
    "levenberg_marquardt",
    "levenberg_marquardt_batch",
    "solve_qp",
    "validate_problem",
]
