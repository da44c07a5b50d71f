"""jaxctl: differentiable control and filtering kernels in JAX.

The spine: a plant (``StateSpace`` or any plant of ``jaxctl.plants``), a :class:`Controller`,
:func:`simulate` (closed loop in one ``lax.scan``) and :func:`sweep` (vmap, chunked and sharded).
"""

from . import controllers as controllers
from . import metrics as metrics
from . import signals as signals
from ._controller import Controller as Controller
from ._integrate import rk4_step as rk4_step
from ._plant import Plant as Plant
from ._plant import StateSpace as StateSpace
from ._plant import pytree_dataclass as pytree_dataclass
from ._plant import state_space as state_space
from ._simulate import Trajectory as Trajectory
from ._simulate import simulate as simulate
from ._sweep import grid as grid
from ._sweep import sweep as sweep
from .controllers import cascade as cascade
from .controllers import pid as pid
from .controllers import state_feedback as state_feedback

__version__ = "0.1.0"
