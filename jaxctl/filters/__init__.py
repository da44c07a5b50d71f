"""Filters: the low-rank (Hankel/Cadzow) filter and the spatial AR filter of case study C.

``hankel_lowrank`` is LRF-2D when applied to image coordinates and LRF-3D on world coordinates
(chapter 3 of seed 000, eqs 14-19); ``sarf`` is the spatial AR model filter (eqs 20-21).
"""

from ._hankel import hankel as hankel
from ._hankel import hankel_average as hankel_average
from ._hankel import hankel_lowrank as hankel_lowrank
from ._missing import fill_missing as fill_missing
from ._sarf import sarf as sarf
from ._sarf import spatial_matrix as spatial_matrix
from ._slra import LowRankResult as LowRankResult
from ._slra import LowRankStatus as LowRankStatus

__all__ = [
    "LowRankResult",
    "LowRankStatus",
    "fill_missing",
    "hankel",
    "hankel_average",
    "hankel_lowrank",
    "sarf",
    "spatial_matrix",
]
