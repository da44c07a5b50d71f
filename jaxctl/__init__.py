"""jaxctl: differentiable control and filtering kernels in JAX.

The spine: a plant (``StateSpace`` or any plant of ``jaxctl.plants``), a :class:`Controller`,
:func:`simulate` (closed loop in one ``lax.scan``) and :func:`sweep` (vmap, chunked and sharded).
"""

from . import controllers as controllers
from . import filters as filters
from . import metrics as metrics
from . import plants as plants
from . import pose as pose
from . import signals as signals
from ._controller import Controller as Controller
from ._discretize import DiscreteMatrices as DiscreteMatrices
from ._discretize import c2d as c2d
from ._discretize import c2d_matrices as c2d_matrices
from ._integrate import rk4_step as rk4_step
from ._linearize import linearize as linearize
from ._lqr import LQEResult as LQEResult
from ._lqr import LQRResult as LQRResult
from ._lqr import ctrb as ctrb
from ._lqr import dlqe as dlqe
from ._lqr import dlqr as dlqr
from ._lqr import lqe as lqe
from ._lqr import lqr as lqr
from ._lqr import obsv as obsv
from ._lqr import place as place
from ._lyapunov import dlyap as dlyap
from ._lyapunov import lyap as lyap
from ._malloc import keep_freed_memory as keep_freed_memory
from ._plant import Plant as Plant
from ._plant import StateSpace as StateSpace
from ._plant import pytree_dataclass as pytree_dataclass
from ._plant import state_space as state_space
from ._response import TimeResponse as TimeResponse
from ._response import forced_response as forced_response
from ._response import impulse_response as impulse_response
from ._response import step_response as step_response
from ._riccati import CareResult as CareResult
from ._riccati import DareResult as DareResult
from ._riccati import RiccatiSolution as RiccatiSolution
from ._riccati import RiccatiStatus as RiccatiStatus
from ._riccati import care as care
from ._riccati import check_riccati as check_riccati
from ._riccati import dare as dare
from ._riccati import solve_care as solve_care
from ._riccati import solve_dare as solve_dare
from ._simulate import Trajectory as Trajectory
from ._simulate import simulate as simulate
from ._sweep import grid as grid
from ._sweep import sweep as sweep
from ._transfer import TransferFunction as TransferFunction
from ._transfer import fopdt as fopdt
from ._transfer import fopdt_matrix as fopdt_matrix
from ._transfer import ss2tf as ss2tf
from ._transfer import tf as tf
from ._transfer import tf2ss as tf2ss
from .controllers import cascade as cascade
from .controllers import lqg as lqg
from .controllers import mrac as mrac
from .controllers import pid as pid
from .controllers import state_feedback as state_feedback

__version__ = "0.1.0"

__all__ = [
    "CareResult",
    "Controller",
    "DareResult",
    "DiscreteMatrices",
    "LQEResult",
    "LQRResult",
    "Plant",
    "RiccatiSolution",
    "RiccatiStatus",
    "StateSpace",
    "TimeResponse",
    "Trajectory",
    "TransferFunction",
    "c2d",
    "c2d_matrices",
    "care",
    "cascade",
    "check_riccati",
    "controllers",
    "ctrb",
    "dare",
    "dlqe",
    "dlqr",
    "dlyap",
    "filters",
    "fopdt",
    "fopdt_matrix",
    "forced_response",
    "grid",
    "impulse_response",
    "keep_freed_memory",
    "linearize",
    "lqe",
    "lqg",
    "lqr",
    "lyap",
    "metrics",
    "mrac",
    "obsv",
    "pid",
    "place",
    "plants",
    "pose",
    "pytree_dataclass",
    "rk4_step",
    "signals",
    "simulate",
    "solve_care",
    "solve_dare",
    "ss2tf",
    "state_feedback",
    "state_space",
    "step_response",
    "sweep",
    "tf",
    "tf2ss",
]
