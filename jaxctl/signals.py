"""Reference and disturbance signals (public namespace; see :mod:`jaxctl._signals`)."""

from ._signals import Signal as Signal
from ._signals import constant as constant
from ._signals import piecewise_constant as piecewise_constant
from ._signals import pulse as pulse
from ._signals import ramp as ramp
from ._signals import random_steps as random_steps
from ._signals import sine as sine
from ._signals import smooth_random as smooth_random
from ._signals import square as square
from ._signals import step as step

__all__ = [
    "Signal",
    "constant",
    "piecewise_constant",
    "pulse",
    "ramp",
    "random_steps",
    "sine",
    "smooth_random",
    "square",
    "step",
]
