"""jaxctl: differentiable control and filtering kernels in JAX.

The spine: a plant (``StateSpace`` or any plant of ``jaxctl.plants``), a :class:`Controller`,
:func:`simulate` (closed loop in one ``lax.scan``) and :func:`sweep` (vmap, chunked and sharded).
"""

from . import controllers as controllers
from . import filters as filters
from . import lti as lti
from . import metrics as metrics
from . import plants as plants
from . import pose as pose
from . import signals as signals
from . import tuning as tuning
from ._controller import Controller as Controller
from ._integrate import rk4_step as rk4_step
from ._internal.malloc import keep_freed_memory as keep_freed_memory
from ._plant import Plant as Plant
from ._plant import StateSpace as StateSpace
from ._plant import pytree_dataclass as pytree_dataclass
from ._plant import state_space as state_space
from ._simulate import Trajectory as Trajectory
from ._simulate import simulate as simulate
from ._status import SolverError as SolverError
from ._status import Status as Status
from ._status import raise_if_failed as raise_if_failed
from ._sweep import grid as grid
from ._sweep import sweep as sweep
from .controllers import cascade as cascade
from .controllers import lqg as lqg
from .controllers import mrac as mrac
from .controllers import pid as pid
from .controllers import state_feedback as state_feedback
from .lti import CareResult as CareResult
from .lti import DareResult as DareResult
from .lti import DiscreteMatrices as DiscreteMatrices
from .lti import LQEResult as LQEResult
from .lti import LQRResult as LQRResult
from .lti import LyapunovSolution as LyapunovSolution
from .lti import LyapunovStatus as LyapunovStatus
from .lti import RiccatiSolution as RiccatiSolution
from .lti import RiccatiStatus as RiccatiStatus
from .lti import TimeResponse as TimeResponse
from .lti import TransferFunction as TransferFunction
from .lti import c2d as c2d
from .lti import c2d_matrices as c2d_matrices
from .lti import care as care
from .lti import ctrb as ctrb
from .lti import dare as dare
from .lti import dlqe as dlqe
from .lti import dlqr as dlqr
from .lti import dlyap as dlyap
from .lti import fopdt as fopdt
from .lti import fopdt_matrix as fopdt_matrix
from .lti import forced_response as forced_response
from .lti import impulse_response as impulse_response
from .lti import linearize as linearize
from .lti import lqe as lqe
from .lti import lqr as lqr
from .lti import lyap as lyap
from .lti import obsv as obsv
from .lti import place as place
from .lti import solve_care as solve_care
from .lti import solve_dare as solve_dare
from .lti import solve_dlyap as solve_dlyap
from .lti import solve_lyap as solve_lyap
from .lti import ss2tf as ss2tf
from .lti import step_response as step_response
from .lti import tf as tf
from .lti import tf2ss as tf2ss

__version__ = "0.1.0"

__all__ = [
    "CareResult",
    "Controller",
    "DareResult",
    "DiscreteMatrices",
    "LQEResult",
    "LQRResult",
    "LyapunovSolution",
    "LyapunovStatus",
    "Plant",
    "RiccatiSolution",
    "RiccatiStatus",
    "SolverError",
    "StateSpace",
    "Status",
    "TimeResponse",
    "Trajectory",
    "TransferFunction",
    "c2d",
    "c2d_matrices",
    "care",
    "cascade",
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
    "lti",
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
    "raise_if_failed",
    "rk4_step",
    "signals",
    "simulate",
    "solve_care",
    "solve_dare",
    "solve_dlyap",
    "solve_lyap",
    "ss2tf",
    "state_feedback",
    "state_space",
    "step_response",
    "sweep",
    "tf",
    "tf2ss",
    "tuning",
]
