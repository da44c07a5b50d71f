"""Pre-processing of 2D keypoints (Sec. 2.2, Steps 2-3 of chapter 3 of seed 000).

- :func:`interpolate_missing`: eq. 4, linear interpolation across gaps of zero confidence, the last
  (first) observed value held at the end (start) of the sequence.
- :func:`detect_swaps` / :func:`correct_swaps`: eqs 5-7. With ``s_L, s_R`` the horizontal image
  coordinates of the left and right ankles (wrists for arms) relative to the mid-hip, the stride is
  ``w = min(range(s_L), range(s_R))`` (eq. 5) and ``delta_i = |s_i - s_{i-1}|`` (eqs 6-7). A frame where
  both ``delta_L / w`` and ``delta_R / w`` exceed the threshold (0.3) starts or ends a **swap**; where
  only one does, that limb starts or ends a **duplication** (it was reported on the other limb).
- :func:`vertical_average`: Sec. 2.2.3, ``v_l = v_r = (v_l + v_r) / 2`` for the rectified pair.

Correction (the study does not spell it out; chosen here): events are paired in time. Between a swap
event and the next swap event at most ``max_len`` frames later, the left and right limbs are
exchanged; between a duplication event of one limb and its next one, that limb is marked missing (and
later interpolated). An event with no partner above the threshold pairs with the largest jump above
half the threshold within ``max_len`` frames (the jump back is small when the limbs are close);
failing that it is a one-frame glitch and the limb(s) are marked missing at that frame.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..filters import fill_missing

__all__ = [
    "ARM_PAIR",
    "LEG_PAIR",
    "SwapReport",
    "correct_swaps",
    "detect_swaps",
    "interpolate_missing",
    "vertical_average",
]

LEG_PAIR = ((9, 10, 11), (12, 13, 14))
"""Right and left leg joints (hip, knee, ankle); the ankle (last) is tracked."""
ARM_PAIR = ((2, 3, 4), (5, 6, 7))
"""Right and left arm joints (shoulder, elbow, wrist); the wrist (last) is tracked."""


def interpolate_missing(uv, mask) -> jnp.ndarray:
    """Eq. 4: fill missing keypoints by linear interpolation in time, holding the ends.

    Args:
        uv: ``(T, J, D)`` coordinates (any values where missing, NaN included).
        mask: ``(T, J)`` bool, True where observed.

    Returns:
        ``(T, J, D)`` with every missing sample filled; differentiable in the observed samples.

    Raises:
        ValueError: shapes disagree, or a joint is never observed.

    Example:
        >>> import numpy as np
        >>> s = np.array([1.0, 0, 0, 4.0, 0])[:, None, None]
        >>> np.asarray(interpolate_missing(s, s[..., 0] != 0))[:, 0, 0].tolist()
        [1.0, 2.0, 3.0, 4.0, 4.0]
    """
    uv = jnp.asarray(uv)
    if not jnp.issubdtype(uv.dtype, jnp.floating):
        uv = uv.astype(jnp.zeros(0).dtype)
    mask = np.asarray(mask)
    if uv.ndim != 3 or mask.shape != uv.shape[:2] or mask.dtype != bool:
        raise ValueError(f"need uv (T, J, D) and a bool mask (T, J), got {uv.shape}, {mask.shape}")
    never = np.flatnonzero(~mask.any(0))
    if never.size:
        raise ValueError(f"joint(s) {never.tolist()} are never observed; eq. 4 cannot fill them")
    x = jnp.moveaxis(uv, 0, -1)  # (J, D, T)
    m = jnp.broadcast_to(jnp.asarray(mask).T[:, None, :], x.shape)
    x = jnp.where(m, x, jnp.zeros((), x.dtype))
    return jnp.moveaxis(fill_missing(x, m), -1, 0)


class SwapReport(NamedTuple):
    """Frames flagged by eqs 5-7 (sorted frame indices, NumPy ``int``)."""

    swaps: np.ndarray
    dup_right: np.ndarray
    dup_left: np.ndarray


def detect_swaps(uv, pair=LEG_PAIR, threshold: float = 0.3, ref: int = 8) -> SwapReport:
    """Eqs 5-7 on one image sequence: frames where the tracked end joints jump.

    Args:
        uv: ``(T, 15, 2)`` completed (no missing) pixel coordinates.
        pair: ``(right joints, left joints)``; the last of each is tracked (ankles by default).
        threshold: jump size relative to the stride ``w`` (the study: 0.3).
        ref: reference joint (mid-hip).

    Returns:
        :class:`SwapReport`: frame ``i`` is listed when ``delta_i = |s_i - s_{i-1}|`` exceeds
        ``threshold * w`` for both limbs (swap) or for one (duplication of that limb).
    """
    return _detect(uv, pair, threshold, ref)[0]


def _detect(uv, pair, threshold, ref=8):
    """:func:`detect_swaps` plus the relative jumps ``delta / w`` of both limbs, ``(T,)`` (0 at t=0)."""
    uv = np.asarray(uv, dtype=float)
    if uv.ndim != 3 or uv.shape[1:] != (15, 2) or uv.shape[0] < 3:
        raise ValueError(f"uv must be (T >= 3, 15, 2), got shape {uv.shape}")
    if not np.all(np.isfinite(uv)):
        raise ValueError("uv has non-finite values: interpolate missing keypoints first")
    sR = uv[:, pair[0][-1], 0] - uv[:, ref, 0]
    sL = uv[:, pair[1][-1], 0] - uv[:, ref, 0]
    w = min(np.ptp(sL), np.ptp(sR))  # eq. 5
    if w <= 0:
        raise ValueError("the tracked joints do not move (stride w = 0)")
    dR = np.concatenate([[0.0], np.abs(np.diff(sR)) / w])  # eqs 6-7, frame i vs i - 1
    dL = np.concatenate([[0.0], np.abs(np.diff(sL)) / w])
    jR, jL = dR > threshold, dL > threshold
    frames = np.arange(uv.shape[0])
    return SwapReport(frames[jR & jL], frames[jR & ~jL], frames[jL & ~jR]), dR, dL


def _pairs(events: np.ndarray, score: np.ndarray, threshold: float, max_len: int):
    """Pair sorted event frames into ``(start, stop)`` runs (stop exclusive) plus lone glitches.

    An event pairs with the next event at most ``max_len`` frames later; failing that, with the frame
    within ``max_len`` on either side whose jump ``score`` is largest, if it exceeds ``threshold / 2``
    (the jump back is often smaller than the threshold when the two limbs are close).
    """
    runs, lone, used = [], [], set()
    ev = [int(e) for e in events]
    for k, e in enumerate(ev):
        if e in used:
            continue
        nxt = [f for f in ev[k + 1 :] if f not in used and f - e <= max_len]
        if nxt:
            runs.append((e, nxt[0]))
            used.update((e, nxt[0]))
            continue
        lo, hi = max(1, e - max_len), min(len(score), e + max_len + 1)
        cand = [f for f in range(lo, hi) if f != e and f not in used]
        best = max(cand, key=lambda f: score[f], default=None)
        if best is not None and score[best] > threshold / 2:
            runs.append((min(e, best), max(e, best)))
            used.update((e, best))
        else:
            lone.append(e)
            used.add(e)
    return runs, lone


def correct_swaps(
    uv, mask, pair=LEG_PAIR, threshold: float = 0.3, max_len: int = 15
) -> tuple[np.ndarray, np.ndarray, SwapReport]:
    """Detect (eqs 5-7) and undo limb swaps and duplications in one image sequence.

    Args:
        uv: ``(T, 15, 2)`` pixels with missing samples already interpolated.
        mask: ``(T, 15)`` bool observed mask (carried along with swapped joints).
        pair: :data:`LEG_PAIR` or :data:`ARM_PAIR`.
        threshold: eq. 5-7 threshold (0.3).
        max_len: longest swap/duplication, in frames, that is paired into one run.

    Returns:
        ``(uv, mask, report)``: swapped runs exchanged; duplicated limbs and glitches marked missing in
        ``mask`` (interpolate again with :func:`interpolate_missing`).
    """
    uv = np.array(uv, dtype=float)
    mask = np.array(mask, dtype=bool)
    rep, jR, jL = _detect(uv, pair, threshold)
    r, lft = list(pair[0]), list(pair[1])
    runs, lone = _pairs(rep.swaps, np.minimum(jR, jL), threshold, max_len)
    for a, b in runs:
        uv[a:b, r + lft] = uv[a:b, lft + r]
        mask[a:b, r + lft] = mask[a:b, lft + r]
    for i in lone:
        mask[i, r + lft] = False
    for events, joints, jump in ((rep.dup_right, r, jR), (rep.dup_left, lft, jL)):
        runs, lone = _pairs(events, jump, threshold, max_len)
        for a, b in runs:
            mask[a:b, joints] = False
        for i in lone:
            mask[i, joints] = False
    return uv, mask, rep


def vertical_average(uv_left, uv_right) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Sec. 2.2.3: replace ``v_l`` and ``v_r`` by their mean (rectified pair), ``(..., 2)`` each."""
    uv_left, uv_right = jnp.asarray(uv_left), jnp.asarray(uv_right)
    if uv_left.shape != uv_right.shape or uv_left.shape[-1:] != (2,):
        raise ValueError(f"need two (..., 2) arrays of one shape, got {uv_left.shape}, {uv_right.shape}")
    v = (uv_left[..., 1] + uv_right[..., 1]) / 2
    return uv_left.at[..., 1].set(v), uv_right.at[..., 1].set(v)
