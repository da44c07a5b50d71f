"""Numerical solvers: the ADMM (OSQP-algorithm) QP solver ``solve_qp``."""

from ._qp_solve import solve_qp as solve_qp
from ._qp_solve import validate_problem as validate_problem
from ._qp_types import QPProblem as QPProblem
from ._qp_types import QPSettings as QPSettings
from ._qp_types import QPSolution as QPSolution
from ._qp_types import QPStatus as QPStatus
from ._qp_types import raise_if_failed as raise_if_failed

__all__ = [
    "QPProblem",
    "QPSettings",
    "QPSolution",
    "QPStatus",
    "raise_if_failed",
    "solve_qp",
    "validate_problem",
]
