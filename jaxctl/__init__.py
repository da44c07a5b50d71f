"""jaxctl: differentiable control and filtering kernels in JAX."""

from ._plant import Plant as Plant
from ._plant import StateSpace as StateSpace
from ._plant import state_space as state_space

__version__ = "0.1.0"
from ._controller import Controller as Controller
