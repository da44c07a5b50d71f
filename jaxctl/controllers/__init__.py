"""Controllers: each a :class:`jaxctl.Controller` built by a factory function."""

from ._kalman import KalmanFilterResult as KalmanFilterResult
from ._kalman import KalmanState as KalmanState
from ._kalman import LQGState as LQGState
from ._kalman import kalman_filter as kalman_filter
from ._kalman import kalman_init as kalman_init
from ._kalman import kalman_predict as kalman_predict
from ._kalman import kalman_update as kalman_update
from ._kalman import lqg as lqg
from ._mpc import MPCState as MPCState
from ._mpc import linear_mpc as linear_mpc
from ._mpc_qp import CondensedMPC as CondensedMPC
from ._mpc_qp import condensed_mpc as condensed_mpc
from ._mrac import MRACParams as MRACParams
from ._mrac import MRACState as MRACState
from ._mrac import MRACVariables as MRACVariables
from ._mrac import mrac as mrac
from ._mrac import mrac_params as mrac_params
from ._mrac import mrac_rates as mrac_rates
from ._pid import CascadeState as CascadeState
from ._pid import PIDState as PIDState
from ._pid import cascade as cascade
from ._pid import pid as pid
from ._state_feedback import StateFeedbackState as StateFeedbackState
from ._state_feedback import state_feedback as state_feedback

__all__ = [
    "CascadeState",
    "CondensedMPC",
    "KalmanFilterResult",
    "KalmanState",
    "LQGState",
    "MPCState",
    "MRACParams",
    "MRACState",
    "MRACVariables",
    "PIDState",
    "StateFeedbackState",
    "cascade",
    "condensed_mpc",
    "kalman_filter",
    "kalman_init",
    "kalman_predict",
    "kalman_update",
    "linear_mpc",
    "lqg",
    "mrac",
    "mrac_params",
    "mrac_rates",
    "pid",
    "state_feedback",
]
