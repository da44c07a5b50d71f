"""Tuning of controller weights: particle swarm, gradient descent through the closed loop, both.

Each tuner minimises a closed-loop cost (typically a whole :func:`jaxctl.simulate` inside it) as one
compiled program: :func:`pso` evaluates its swarm with one ``vmap`` per generation,
:func:`gradient_tune` runs optax steps through the simulation, :func:`hybrid` does the first and
then the second from the best particles. The parametrisations keep tuned weights valid.
"""

from ._gradient import gradient_tune as gradient_tune
from ._gradient import hybrid as hybrid
from ._params import bounded as bounded
from ._params import bounded_params as bounded_params
from ._params import positive_definite as positive_definite
from ._params import positive_definite_params as positive_definite_params
from ._params import positive_diagonal as positive_diagonal
from ._params import positive_diagonal_params as positive_diagonal_params
from ._pso import pso as pso
from ._result import Swarm as Swarm
from ._result import TuningResult as TuningResult

__all__ = [
    "Swarm",
    "TuningResult",
    "bounded",
    "bounded_params",
    "gradient_tune",
    "hybrid",
    "positive_definite",
    "positive_definite_params",
    "positive_diagonal",
    "positive_diagonal_params",
    "pso",
]
