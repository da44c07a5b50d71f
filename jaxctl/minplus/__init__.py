"""(min,+) and (max,+) algebra: semiring kernels, timed event graphs as counter models, and the control
laws that keep their places within capacity and time constraints (seed 000, ch. 5)."""

from ._control import Capacity as Capacity
from ._control import ControlLaw as ControlLaw
from ._control import LawStatus as LawStatus
from ._control import MaxSojourn as MaxSojourn
from ._control import check_constraints as check_constraints
from ._control import control_law as control_law
from ._dater import simulate_daters as simulate_daters
from ._semiring import StarResult as StarResult
from ._semiring import StarStatus as StarStatus
from ._semiring import eps as eps
from ._semiring import identity as identity
from ._semiring import matmul as matmul
from ._semiring import matrix_power as matrix_power
from ._semiring import oplus as oplus
from ._semiring import otimes as otimes
from ._semiring import powers as powers
from ._semiring import residuate as residuate
from ._semiring import star as star
from ._teg import CounterModel as CounterModel
from ._teg import CounterTrajectory as CounterTrajectory
from ._teg import TimedEventGraph as TimedEventGraph
from ._teg import counter_model as counter_model
from ._teg import markings as markings
from ._teg import simulate_counters as simulate_counters
from ._teg import timed_event_graph as timed_event_graph

__all__ = [
    "Capacity",
    "ControlLaw",
    "LawStatus",
    "MaxSojourn",
    "check_constraints",
    "control_law",
    "CounterModel",
    "CounterTrajectory",
    "StarResult",
    "StarStatus",
    "TimedEventGraph",
    "counter_model",
    "eps",
    "identity",
    "markings",
    "matmul",
    "matrix_power",
    "oplus",
    "otimes",
    "powers",
    "residuate",
    "simulate_counters",
    "simulate_daters",
    "star",
    "timed_event_graph",
]
