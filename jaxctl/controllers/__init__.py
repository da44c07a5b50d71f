"""Controllers: each a :class:`jaxctl.Controller` built by a factory function."""

from ._pid import CascadeState as CascadeState
from ._pid import PIDState as PIDState
from ._pid import cascade as cascade
from ._pid import pid as pid
from ._state_feedback import StateFeedbackState as StateFeedbackState
from ._state_feedback import state_feedback as state_feedback

__all__ = ["CascadeState", "PIDState", "StateFeedbackState", "cascade", "pid", "state_feedback"]
