"""The whole method of chapter 3 of seed 000 (Sec. 3, Fig. 6): stereo keypoints in, 3D poses out.

Steps (defaults are the study's unless marked *chosen*):

1. keypoints per image, ``mask`` True where the confidence is non-zero (:func:`read_stereo`);
2. missing-value interpolation, eq. 4 (:func:`interpolate_missing`);
3. leg and arm swap/duplication correction, eqs 5-7, threshold 0.3 (:func:`correct_swaps`), then
   eq. 4 again, and vertical averaging (Sec. 2.2.3);
4. LRF-2D: :func:`jaxctl.filters.hankel_lowrank` on every image coordinate, AR length 12, rank 6
   (*chosen*; the study's rank 1, a single geometric series per coordinate, cannot follow a walk that
   crosses the image and comes back: 1.07 m final error on the synthetic walker against 0.06 m);
5. 3D poses by puppet-II (multi-frame stabilisation 24/12, the inverted test, then the moving
   average of window 21 applied to the body position, the mid-hip, as Sec. 4.3 describes: "suppressing
   the variation in the distance") or by puppet-I (same moving average);
6. LRF-3D: the low-rank filter on every world coordinate (12, rank 6, *chosen* as in step 4);
7. SARF: :func:`jaxctl.filters.sarf`, 7 poses, rank 45 -> 16, one truncation and projection
   (*chosen*: the study reports that SARF changed the poses by a tenth of what LRF-3D changed, which
   a single pass does; iterated to convergence, Cadzow's iteration on the spatial matrix drifts away
   from the data: on the synthetic walker's ground truth one pass moves the joints by 4 mm on average,
   100 iterations by 77 mm, and the LRF-3D output goes from 0.042 m to 0.043 m against 0.097 m).

Every intermediate result is kept (the stages of Fig. 17) so the study can measure each one.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from ..filters import hankel_lowrank, sarf
from ._camera import StereoCamera, triangulate
from ._preprocess import ARM_PAIR, LEG_PAIR, correct_swaps, interpolate_missing, vertical_average
from ._puppet1 import puppet1
from ._puppet2 import puppet2
from ._skeleton import Puppet, puppet
from ._stabilise import moving_average, stabilised_body_init

__all__ = ["STAGES", "Reconstruction", "reconstruct"]

STAGES = ("raw", "completed", "lrf2d", "puppet", "moving_average", "lrf3d", "sarf")
"""Names of the stages of :class:`Reconstruction` (Fig. 17 b-g; ``moving_average`` is Fig. 14)."""


class Reconstruction(NamedTuple):
    """Result of :func:`reconstruct`.

    Attributes:
        stages: stage name (:data:`STAGES`) -> world poses ``(T, 15, 3)`` after that step (skipped
            steps repeat the previous poses).
        uv_left, uv_right: ``(T, 15, 2)`` pixels after pre-processing and LRF-2D (what the puppet saw).
        completed_left, completed_right: ``(T, 15, 2)`` pixels after steps 2-3.
        info: per-step extras (swap reports, puppet fits, filter statuses).
    """

    stages: dict[str, Any]
    uv_left: Any
    uv_right: Any
    completed_left: Any
    completed_right: Any
    info: dict[str, Any]


def _complete(uv, mask, threshold):
    filled = interpolate_missing(uv, mask)
    reports = {}
    for name, pair in (("legs", LEG_PAIR), ("arms", ARM_PAIR)):
        fixed, mask, reports[name] = correct_swaps(filled, mask, pair, threshold)
        filled = interpolate_missing(fixed, mask)
    return filled, mask, reports


def _lowrank(x, window, rank):
    """LRF along time of ``x (T, ...)``."""
    if rank is None:
        return x, None
    res = hankel_lowrank(jnp.moveaxis(jnp.asarray(x), 0, -1), window, rank)
    return jnp.moveaxis(res.x, -1, 0), res


def reconstruct(
    cam: StereoCamera,
    uv_left,
    uv_right,
    mask_left,
    mask_right,
    *,
    p: Puppet | None = None,
    model: str = "puppet2",
    threshold: float = 0.3,
    lrf_window: int = 12,
    lrf_rank: int | None = 6,
    stabilise: bool = True,
    flip_test: bool = True,
    ma_window: int | None = 21,
    lrf3d_rank: int | None = 6,
    sarf_window: int = 7,
    sarf_rank: int | None = 16,
    sarf_iterations: int = 1,
    max_iter: int = 100,
) -> Reconstruction:
    """Run steps 2-7 of the study on one stereo keypoint sequence.

    Args:
        cam: the camera.
        uv_left, uv_right: ``(T, 15, 2)`` pixels (any value, NaN included, where the mask is False).
        mask_left, mask_right: ``(T, 15)`` bool, True where OpenPose's confidence is non-zero.
        p: puppet lengths (default 1.7 m adult).
        model: ``"puppet2"`` or ``"puppet1"``.
        threshold: swap/duplication threshold of eqs 5-7.
        lrf_window, lrf_rank: AR length and rank of LRF-2D and LRF-3D (``None`` skips LRF-2D).
        stabilise, flip_test: puppet-II's multi-frame start (24/12) and inverted test.
        ma_window: moving average of the body position (``None`` skips it).
        lrf3d_rank: rank of LRF-3D (``None`` skips it).
        sarf_window, sarf_rank: SARF poses per window and rank (``None`` skips it).
        sarf_iterations: SARF's Cadzow iterations (1: one truncation and projection, see step 7).
        max_iter: LM iterations per puppet-II fit.

    Returns:
        :class:`Reconstruction`.
    """
    if model not in ("puppet1", "puppet2"):
        raise ValueError(f"model must be 'puppet1' or 'puppet2', got {model!r}")
    uv_left, uv_right = np.asarray(uv_left, float), np.asarray(uv_right, float)
    mask_left, mask_right = np.asarray(mask_left, bool), np.asarray(mask_right, bool)
    if uv_left.shape != uv_right.shape or uv_left.ndim != 3 or uv_left.shape[1:] != (15, 2):
        raise ValueError(f"need uv_left, uv_right of shape (T, 15, 2), got {uv_left.shape}, {uv_right.shape}")
    if mask_left.shape != uv_left.shape[:2] or mask_right.shape != uv_left.shape[:2]:
        raise ValueError(f"masks must be {uv_left.shape[:2]}, got {mask_left.shape}, {mask_right.shape}")
    p = p or puppet()
    info: dict[str, Any] = {}
    stages: dict[str, Any] = {}
    raw_l = np.where(mask_left[..., None], uv_left, 0.0)  # OpenPose writes 0 for a missing keypoint
    raw_r = np.where(mask_right[..., None], uv_right, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        stages["raw"] = triangulate(cam, raw_l, raw_r)
    cl, _, info["swaps_left"] = _complete(uv_left, mask_left, threshold)
    cr, _, info["swaps_right"] = _complete(uv_right, mask_right, threshold)
    cl, cr = vertical_average(cl, cr)
    stages["completed"] = triangulate(cam, cl, cr)
    both, info["lrf2d"] = _lowrank(jnp.stack([cl, cr], 1), lrf_window, lrf_rank)  # (T, 2, 15, 2)
    fl, fr = vertical_average(both[:, 0], both[:, 1])
    stages["lrf2d"] = triangulate(cam, fl, fr)
    if model == "puppet2":
        init = stabilised_body_init(cam, fl, fr, p, max_iter=max_iter) if stabilise else None
        fit = puppet2(cam, fl, fr, p, body_init=init, flip_test=flip_test, max_iter=max_iter)
        info["puppet"] = fit
        pose = fit.points
    else:
        fit = puppet1(cam, fl, fr, p)
        info["puppet"] = fit
        pose = fit.points
    stages["puppet"] = pose
    if ma_window is not None:
        mid = pose[:, 8:9]
        pose = pose - mid + moving_average(mid, ma_window)
    stages["moving_average"] = pose
    pose, info["lrf3d"] = _lowrank(pose, lrf_window, lrf3d_rank)
    stages["lrf3d"] = pose
    if sarf_rank is not None:
        res = sarf(pose, sarf_window, sarf_rank, max_iter=sarf_iterations)
        info["sarf"] = res
        pose = res.x
    stages["sarf"] = pose
    return Reconstruction(stages, fl, fr, cl, cr, info)
