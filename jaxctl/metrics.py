"""Closed-loop performance metrics (public namespace; see :mod:`jaxctl._metrics`)."""

from ._metrics import control_effort as control_effort
from ._metrics import high_frequency_energy as high_frequency_energy
from ._metrics import iae as iae
from ._metrics import ise as ise
from ._metrics import isre as isre
from ._metrics import itae as itae
from ._metrics import overshoot as overshoot
from ._metrics import quadratic_cost as quadratic_cost
from ._metrics import rise_time as rise_time
from ._metrics import settling_time as settling_time
from ._metrics import steady_state_error as steady_state_error

__all__ = [
    "control_effort",
    "high_frequency_energy",
    "iae",
    "ise",
    "isre",
    "itae",
    "overshoot",
    "quadratic_cost",
    "rise_time",
    "settling_time",
    "steady_state_error",
]
