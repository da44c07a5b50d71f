"""Linear time-invariant systems: Riccati and Lyapunov equations, LQR/LQE, discretisation, transfer
functions, time responses and linearisation, with python-control's names and return orders.

Every name here is also re-exported at the top level (``jaxctl.lqr`` is ``jaxctl.lti.lqr``).
"""

from ._discretize import DiscreteMatrices as DiscreteMatrices
from ._discretize import c2d as c2d
from ._discretize import c2d_matrices as c2d_matrices
from ._linearize import linearize as linearize
from ._lqr import ctrb as ctrb
from ._lqr import dlqe as dlqe
from ._lqr import dlqr as dlqr
from ._lqr import lqe as lqe
from ._lqr import lqr as lqr
from ._lqr import obsv as obsv
from ._lqr import place as place
from ._lyapunov import LyapunovSolution as LyapunovSolution
from ._lyapunov import LyapunovStatus as LyapunovStatus
from ._lyapunov import dlyap as dlyap
from ._lyapunov import lyap as lyap
from ._lyapunov import solve_dlyap as solve_dlyap
from ._lyapunov import solve_lyap as solve_lyap
from ._response import TimeResponse as TimeResponse
from ._response import forced_response as forced_response
from ._response import impulse_response as impulse_response
from ._response import step_response as step_response
from ._results import CareResult as CareResult
from ._results import DareResult as DareResult
from ._results import LQEResult as LQEResult
from ._results import LQRResult as LQRResult
from ._results import RiccatiStatus as RiccatiStatus
from ._riccati import RiccatiSolution as RiccatiSolution
from ._riccati import care as care
from ._riccati import dare as dare
from ._riccati import solve_care as solve_care
from ._riccati import solve_dare as solve_dare
from ._transfer import TransferFunction as TransferFunction
from ._transfer import fopdt as fopdt
from ._transfer import fopdt_matrix as fopdt_matrix
from ._transfer import ss2tf as ss2tf
from ._transfer import tf as tf
from ._transfer import tf2ss as tf2ss

__all__ = [
    "CareResult",
    "DareResult",
    "DiscreteMatrices",
    "LQEResult",
    "LQRResult",
    "LyapunovSolution",
    "LyapunovStatus",
    "RiccatiSolution",
    "RiccatiStatus",
    "TimeResponse",
    "TransferFunction",
    "c2d",
    "c2d_matrices",
    "care",
    "ctrb",
    "dare",
    "dlqe",
    "dlqr",
    "dlyap",
    "fopdt",
    "fopdt_matrix",
    "forced_response",
    "impulse_response",
    "linearize",
    "lqe",
    "lqr",
    "lyap",
    "obsv",
    "place",
    "solve_care",
    "solve_dare",
    "solve_dlyap",
    "solve_lyap",
    "ss2tf",
    "step_response",
    "tf",
    "tf2ss",
]
