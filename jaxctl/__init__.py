"""jaxctl: differentiable control and filtering kernels in JAX.

The spine: a plant (``StateSpace`` or any plant of ``jaxctl.plants``), a :class:`Controller`,
:func:`simulate` (closed loop in one ``lax.scan``) and :func:`sweep` (vmap, chunked and sharded).
"""

from . import controllers as controllers
from . import metrics as metrics
from . import signals as signals
from ._controller import Controller as Controller
from ._discretize import DiscreteMatrices as DiscreteMatrices
from ._discretize import c2d as c2d
from ._discretize import c2d_matrices as c2d_matrices
from ._integrate import rk4_step as rk4_step
from ._plant import Plant as Plant
from ._plant import StateSpace as StateSpace
from ._plant import pytree_dataclass as pytree_dataclass
from ._plant import state_space as state_space
from ._response import TimeResponse as TimeResponse
from ._response import forced_response as forced_response
from ._response import impulse_response as impulse_response
from ._response import step_response as step_response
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
from .controllers import pid as pid
from .controllers import state_feedback as state_feedback

__version__ = "0.1.0"
