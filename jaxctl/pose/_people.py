"""Portion collection and ghost rejection by stereo consistency (Step 1 of Sec. 3, chapter 3 of seed 000).

"The keypoint data for a person in the image may be divided into a few portions and be output as a few
persons' data. Mis-recognitions such as ghost keypoints also appear ... The portion collection is made by
using keypoint consistency between the stereo-pair images." The study gives no rule; this module's
(*chosen*) rule, per frame, for a rectified pair:

1. A left detection ``(u_l, v_l)`` and a right detection ``(u_r, v_r)`` of the same keypoint are
   **consistent** when they lie on one epipolar line, ``|v_l - v_r| <= v_tol``, and their parallax
   ``u_l - u_r`` puts the point in the working depth range ``depth_range`` (eq. 1: ``z = f B / d``).
2. The **anchor** is the pair (left person ``i``, right person ``k``) with the largest summed confidence
   over its consistent keypoints whose 3D points agree with their median (within ``reach`` metres
   sideways and ``depth_tol`` in depth: one pixel of parallax is ~0.4 m at 5 m).
3. Every keypoint is then taken from the anchor where it is consistent and near the anchor's median
   point; otherwise from the most confident consistent pair of detections, from any portions, that is
   near it (this collects a person split into portions); otherwise the anchor's own detections stay as
   they are (single-image observations, or inconsistent pairs such as leg swaps, which Step 3 treats).
4. In each image, keypoints still missing are taken from the portions used in step 3 and from any
   person not used yet whose keypoints are all missing so far and lie within ``reach`` (in pixels at
   the anchor's depth) of the collected ones (a portion seen well in one image only). People never
   used are ghosts and are dropped.

A frame with no consistent pair at all falls back to the most confident person of each image.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._camera import StereoCamera

__all__ = ["CollectReport", "collect_person"]


class CollectReport(NamedTuple):
    """What :func:`collect_person` did, per frame ``(T,)``.

    Attributes:
        anchor_left, anchor_right: indices of the anchor people (-1: no people in that image).
        collected: keypoints taken from people other than the anchor (portions).
        dropped: people not used in either image (ghosts).
        fallback: True where no consistent pair existed (most confident person kept per image).
    """

    anchor_left: np.ndarray
    anchor_right: np.ndarray
    collected: np.ndarray
    dropped: np.ndarray
    fallback: np.ndarray


def _points(cam: StereoCamera, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Triangulated points of left/right detections ``(..., 3)`` (``[u, v, c]``) -> ``(..., 3)``."""
    f, B, cu, cv = (float(x) for x in (cam.f, cam.baseline, cam.cu, cam.cv))
    with np.errstate(divide="ignore", invalid="ignore"):
        z = f * B / (a[..., 0] - b[..., 0])
        return np.stack([(a[..., 0] - cu) * z / f, (a[..., 1] - cv) * z / f, z], -1)


def _consistent(cam, a, b, v_tol, depth_range):
    d = a[..., 0] - b[..., 0]
    f, B = float(cam.f), float(cam.baseline)
    lo, hi = f * B / depth_range[1], f * B / depth_range[0]
    return (
        (a[..., 2] > 0) & (b[..., 2] > 0) & (np.abs(a[..., 1] - b[..., 1]) <= v_tol) & (d >= lo) & (d <= hi)
    )


def _near(X, centre, reach, depth_tol):
    return (np.linalg.norm(X[..., :2] - centre[:2], axis=-1) <= reach) & (
        np.abs(X[..., 2] - centre[2]) <= depth_tol
    )


def _frame(cam, left, right, v_tol, depth_range, reach, depth_tol):
    """One frame: ``left (P, 15, 3)``, ``right (Q, 15, 3)`` -> chosen ``(15, 3)`` each and the report."""
    J = 15
    empty = np.zeros((J, 3))
    if len(left) == 0 or len(right) == 0:
        pick = lambda ps: max(range(len(ps)), key=lambda i: ps[i][:, 2].sum()) if len(ps) else -1  # noqa: E731
        i, k = pick(left), pick(right)
        return (left[i] if i >= 0 else empty), (right[k] if k >= 0 else empty), (i, k, 0, 0, True)
    ok = _consistent(cam, left[:, None], right[None, :], v_tol, depth_range)  # (P, Q, J)
    X = _points(cam, left[:, None], right[None, :])  # (P, Q, J, 3)
    best, anchor = 0.0, None
    for i in range(len(left)):
        for k in range(len(right)):
            if not ok[i, k].any():
                continue
            centre = np.median(X[i, k][ok[i, k]], axis=0)
            good = ok[i, k] & _near(X[i, k], centre, reach, depth_tol)
            score = float(np.sum((left[i, :, 2] + right[k, :, 2]) * good))
            if score > best:
                best, anchor = score, (i, k, centre, good)
    if anchor is None:
        i = int(np.argmax(left[:, :, 2].sum(1)))
        k = int(np.argmax(right[:, :, 2].sum(1)))
        return left[i], right[k], (i, k, 0, len(left) + len(right) - 2, True)
    i, k, centre, good = anchor
    out_l, out_r = left[i].copy(), right[k].copy()
    used = ({i}, {k})
    collected = 0
    near = ok & _near(X, centre, reach, depth_tol)  # (P, Q, J)
    conf = left[:, None, :, 2] + right[None, :, :, 2]
    for j in np.flatnonzero(~good):
        cand = np.where(near[:, :, j], conf[:, :, j], -1.0)
        a, b = np.unravel_index(np.argmax(cand), cand.shape)
        if cand[a, b] < 0:
            continue
        out_l[j], out_r[j] = left[a, j], right[b, j]
        collected += int(a != i) + int(b != k)
        used[0].add(int(a))
        used[1].add(int(b))
    reach_px = float(cam.f) * reach / centre[2]
    for side, (out, people) in enumerate(((out_l, left), (out_r, right))):
        collected += _portions(out, people, (i, k)[side], used[side], reach_px)
    dropped = len(left) - len(used[0]) + len(right) - len(used[1])
    return out_l, out_r, (i, k, collected, dropped, False)


def _portions(out, people, anchor, used, reach_px):
    """Fill keypoints still missing in ``out`` (in place) from the portions of one image: the people
    already used for a consistent pair, and unused people whose keypoints are all missing in ``out``
    and lie within ``reach_px`` of its observed keypoints' centroid. Returns the number added."""
    count = 0
    for q in range(len(people)):
        seen = people[q, :, 2] > 0
        if q == anchor or not seen.any():
            continue
        if q not in used:
            centroid = out[out[:, 2] > 0, :2].mean(0)
            far = np.linalg.norm(people[q, seen, :2] - centroid, axis=-1) > reach_px
            if (out[seen, 2] > 0).any() or far.any():
                continue
        take = seen & (out[:, 2] == 0)
        out[take] = people[q, take]
        used.add(q)
        count += int(take.sum())
    return count


def collect_person(
    cam: StereoCamera,
    left,
    right,
    *,
    v_tol: float = 10.0,
    depth_range: tuple[float, float] = (0.5, 20.0),
    reach: float = 1.5,
    depth_tol: float = 2.0,
):
    """Step 1: one person's keypoints per frame from all people OpenPose reported in both images.

    Args:
        cam: the rectified pair (for the parallax range and the 3D checks).
        left, right: per frame a sequence of people, each ``(15, 3)`` ``[u, v, confidence]`` in pixels
            (confidence 0 = missing), as :func:`~jaxctl.pose.read_people` returns; lengths must agree.
        v_tol: epipolar tolerance in pixels.
        depth_range: ``(z_min, z_max)`` metres where a person may stand.
        reach: distance in metres across the optical axis (x, y) from the anchor's median point
            within which a keypoint belongs to the person (a 1.7 m adult's ankles are ~1.35 m
            below the chest, the median of an upper-body portion).
        depth_tol: depth distance in metres from the anchor's median point (parallax noise is large).

    Returns:
        ``(left (T, 15, 3), right (T, 15, 3), report)``: the chosen ``[u, v, c]`` per image and a
        :class:`CollectReport`.

    Raises:
        ValueError: left and right have different numbers of frames, or a person is not ``(15, 3)``.
    """
    if len(left) != len(right):
        raise ValueError(f"left has {len(left)} frames but right has {len(right)}")
    lo, hi = depth_range
    if not 0 < lo < hi:
        raise ValueError(f"depth_range must be 0 < z_min < z_max, got {depth_range}")
    frames, rows = [], []
    for t, (pl, pr) in enumerate(zip(left, right)):
        pl, pr = (np.asarray(p, float) if len(p) else np.zeros((0, 15, 3)) for p in (pl, pr))
        if pl.ndim != 3 or pl.shape[1:] != (15, 3) or pr.ndim != 3 or pr.shape[1:] != (15, 3):
            raise ValueError(f"frame {t}: people must be (15, 3) [u, v, c], got {pl.shape} and {pr.shape}")
        a, b, row = _frame(cam, pl, pr, v_tol, depth_range, reach, depth_tol)
        frames.append((a, b))
        rows.append(row)
    rep = CollectReport(*(np.array(c) for c in zip(*rows)))
    return np.stack([f[0] for f in frames]), np.stack([f[1] for f in frames]), rep
