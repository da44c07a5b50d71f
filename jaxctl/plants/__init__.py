"""Plants of the case studies: pure JAX models with their parameters as pytree leaves.

Every plant follows the convention of :class:`jaxctl.Plant` (``dynamics(x, u, t, d)``,
``output(x, u, t)``, ``n_x``, ``n_u``, ``n_y``, ``n_d``, ``dt``), documents its source (seed file and
equations), units and default parameters, and provides an equilibrium. Linearise any of them with
:func:`jaxctl.linearize` and discretise with :func:`jaxctl.c2d`.
"""

from ._absorber import GasSweeteningAbsorber as GasSweeteningAbsorber
from ._building import FourRoomBuilding as FourRoomBuilding
from ._kiln import KILN_RANGES as KILN_RANGES
from ._kiln import Kiln as Kiln
from ._mjx import CARTPOLE_MJCF as CARTPOLE_MJCF
from ._mjx import MJXPlant as MJXPlant
from ._mjx import cartpole_mjx as cartpole_mjx
from ._plasma import PLASMA_U_MAX as PLASMA_U_MAX
from ._plasma import PLASMA_U_MIN as PLASMA_U_MIN
from ._plasma import PlasmaSpray as PlasmaSpray
from ._pmsm import PMSM as PMSM
from ._tanks import FlotationTanks as FlotationTanks
from ._tanks import FourTank as FourTank
from ._underactuated import CartPole as CartPole
from ._underactuated import Quadcopter as Quadcopter
from ._vehicles import DynamicBicycle as DynamicBicycle
from ._vehicles import KinematicBicycle as KinematicBicycle
from ._vehicles import PacejkaTyre as PacejkaTyre
from ._vehicles import Unicycle as Unicycle

__all__ = [
    "CARTPOLE_MJCF",
    "CartPole",
    "DynamicBicycle",
    "FlotationTanks",
    "FourRoomBuilding",
    "FourTank",
    "GasSweeteningAbsorber",
    "KILN_RANGES",
    "Kiln",
    "KinematicBicycle",
    "MJXPlant",
    "PLASMA_U_MAX",
    "PLASMA_U_MIN",
    "PMSM",
    "PacejkaTyre",
    "PlasmaSpray",
    "Quadcopter",
    "Unicycle",
    "cartpole_mjx",
]
