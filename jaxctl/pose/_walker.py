"""A synthetic walker with ground truth, seen by the Zed2-like stereo camera (chapter 3 of seed 000).

The study's walking data are not published; this generator stands in for them. A 1.7 m adult
(:func:`~jaxctl.pose.puppet`) walks across the optical axis at depth ``z_go`` (5 m) going right,
turns on a half circle towards the camera, and returns at ``z_back`` (4 m) going left, at ``speed``
m/s and 30 frames per second, the camera ``camera_height`` above the floor.

Gait (a kinematic sketch, chosen, not from the study): gait phase ``phi = 2 pi s / stride`` with ``s``
the distance walked; hip flexion ``25 deg sin(phi)`` (+ forward), knee flexion
``5 + 55 cos^2(phi + pi/4)`` deg during swing (``cos(phi + pi/4) > 0``), else 5 deg; the left leg lags
by ``pi``; shoulders swing ``20 deg`` against the leg of the same side, elbows flexed 15-35 deg. The
trunk is rigid and upright, so puppet-II's rigid body fits it exactly; the mid-hip height follows
the lower ankle (vertical bob).

Corruptions of the 2D keypoints, per image, all drawn from ``seed``:

- Gaussian pixel noise of standard deviation ``noise_px`` on every coordinate (``v_l != v_r``);
- ``gaps`` occlusions: a random joint missing (confidence 0, coordinates 0) for 2-8 frames;
- ``swaps`` left/right leg swaps of 1-4 frames, and ``duplications`` of 1-3 frames in which one
  leg's hip, knee and ankle are reported at the other leg's.

:func:`crowd` adds what Step 1 of the study deals with, as extra OpenPose "people": the walker split
into portions (upper body and legs as two people) and ghost people.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._camera import StereoCamera, project, zed2
from ._skeleton import Puppet, puppet

__all__ = ["Walker", "crowd", "walker", "walker_poses"]

LEG = {"r": (9, 10, 11), "l": (12, 13, 14)}


class Walker(NamedTuple):
    """Synthetic stereo keypoints with ground truth (NumPy, time-major, ``T`` frames).

    Attributes:
        joints: ``(T, 15, 3)`` true world positions in metres (left camera frame).
        uv_left, uv_right: ``(T, 15, 2)`` observed pixels, 0 where missing (as OpenPose writes).
        conf_left, conf_right: ``(T, 15)`` confidence (0 = missing, else 0.6-1).
        clean_left, clean_right: ``(T, 15, 2)`` noiseless projections.
        heading: ``(T, 3)`` unit walking direction.
        fps: frame rate.
    """

    joints: np.ndarray
    uv_left: np.ndarray
    uv_right: np.ndarray
    conf_left: np.ndarray
    conf_right: np.ndarray
    clean_left: np.ndarray
    clean_right: np.ndarray
    heading: np.ndarray
    fps: float


def _path(s: np.ndarray, half: float, z_go: float, z_back: float):
    """Position on the floor plane (x, z) and heading after walking ``s`` metres."""
    rad = (z_go - z_back) / 2
    l1, l2 = 2 * half, np.pi * rad
    x = np.where(s < l1, -half + s, 0.0)
    z = np.where(s < l1, z_go, 0.0)
    hx, hz = np.where(s < l1, 1.0, 0.0), np.zeros_like(s)
    a = np.clip((s - l1) / rad, 0, np.pi)  # turn angle, towards the camera
    turn = (s >= l1) & (s < l1 + l2)
    x = np.where(turn, half + rad * np.sin(a), x)
    z = np.where(turn, z_back + rad + rad * np.cos(a), z)
    hx, hz = np.where(turn, np.cos(a), hx), np.where(turn, -np.sin(a), hz)
    back = s >= l1 + l2
    x = np.where(back, half - (s - l1 - l2), x)
    z = np.where(back, z_back, z)
    hx = np.where(back, -1.0, hx)
    return x, z, np.stack([hx, np.zeros_like(s), hz], -1)


def walker_poses(
    frames: int = 210,
    p: Puppet | None = None,
    speed: float = 1.3,
    stride: float = 1.4,
    z_go: float = 5.0,
    z_back: float = 4.0,
    half_width: float = 2.0,
    camera_height: float = 1.2,
    fps: float = 30.0,
) -> tuple[np.ndarray, np.ndarray]:
    """True joint positions ``(T, 15, 3)`` and headings ``(T, 3)`` of the walk (no camera, no noise)."""
    p = p or puppet()
    s = np.arange(frames) * speed / fps
    x, z, fwd = _path(s, half_width, z_go, z_back)
    down = np.array([0.0, 1.0, 0.0])
    right = np.cross(fwd, -down)  # forward x up
    phi = 2 * np.pi * s / stride
    deg = np.pi / 180

    def chain(root, a1, a2, l1, l2):
        d1 = np.cos(a1)[:, None] * down + np.sin(a1)[:, None] * fwd
        d2 = np.cos(a2)[:, None] * down + np.sin(a2)[:, None] * fwd
        mid = root + l1 * d1
        return mid, mid + l2 * d2

    def leg_angles(ph):
        hip = 25 * deg * np.sin(ph)
        c = np.cos(ph + np.pi / 4)
        knee = (5 + 55 * np.where(c > 0, c**2, 0.0)) * deg
        return hip, hip - knee

    ankle_h = 0.039 * (p.trunk / 0.288)
    drop = []
    for ph in (phi, phi + np.pi):
        a1, a2 = leg_angles(ph)
        drop.append(p.thigh * np.cos(a1) + p.shank * np.cos(a2))
    hip_y = camera_height - ankle_h - np.maximum(*drop)
    mid_hip = np.stack([x, hip_y, z], -1)
    neck = mid_hip - p.trunk * down
    J = np.zeros((frames, 15, 3))
    J[:, 8], J[:, 1] = mid_hip, neck
    J[:, 0] = neck - p.nose_up * down + p.nose_forward * fwd
    for side, sign, ph in (("r", 1, phi), ("l", -1, phi + np.pi)):
        hip = mid_hip + sign * p.hip_width / 2 * right
        a1, a2 = leg_angles(ph)
        knee, ankle = chain(hip, a1, a2, p.thigh, p.shank)
        J[:, LEG[side][0]], J[:, LEG[side][1]], J[:, LEG[side][2]] = hip, knee, ankle
        shoulder = neck + sign * p.shoulder_width / 2 * right
        sh = -20 * deg * np.sin(ph)
        el = (25 + 10 * np.sin(ph)) * deg
        elbow, wrist = chain(shoulder, sh, sh + el, p.upper_arm, p.forearm)
        k = 2 if side == "r" else 5
        J[:, k], J[:, k + 1], J[:, k + 2] = shoulder, elbow, wrist
    return J, fwd


def _corrupt(uv, conf, rng, gaps, swaps, duplications):
    T = uv.shape[0]
    for _ in range(swaps):
        t0, n = rng.integers(5, T - 10), rng.integers(1, 5)
        sl = slice(t0, t0 + n)
        r, lft = list(LEG["r"]), list(LEG["l"])
        uv[sl, r + lft] = uv[sl, lft + r]
        conf[sl, r + lft] = conf[sl, lft + r]
    for _ in range(duplications):
        t0, n = rng.integers(5, T - 10), rng.integers(1, 4)
        src, dst = (LEG["r"], LEG["l"]) if rng.random() < 0.5 else (LEG["l"], LEG["r"])
        uv[t0 : t0 + n, list(dst)] = uv[t0 : t0 + n, list(src)]
    for _ in range(gaps):
        t0, n, j = rng.integers(0, T - 2), rng.integers(2, 9), rng.integers(0, 15)
        conf[t0 : t0 + n, j] = 0.0
    uv[conf == 0] = 0.0
    return uv, conf


def walker(
    frames: int = 210,
    cam: StereoCamera | None = None,
    noise_px: float = 1.0,
    gaps: int = 8,
    swaps: int = 2,
    duplications: int = 2,
    seed: int = 0,
    **walk,
) -> Walker:
    """The synthetic walk seen by ``cam`` (default :func:`zed2`), with noise and corruptions.

    Args:
        frames: number of frames ``T`` (210 = 7 s: 4 m going, the turn, about 3 m back).
        cam: the stereo camera.
        noise_px: Gaussian pixel noise (standard deviation, pixels).
        gaps, swaps, duplications: how many occlusions, leg swaps and leg duplications per image.
        seed: NumPy random seed.
        **walk: passed to :func:`walker_poses` (``speed``, ``stride``, ``z_go``, ``z_back``, ...).

    Example:
        >>> w = walker(frames=60, noise_px=0.0, gaps=0, swaps=0, duplications=0)
        >>> w.joints.shape, w.uv_left.shape, bool((w.conf_left > 0).all())
        ((60, 15, 3), (60, 15, 2), True)
    """
    if frames < 30:
        raise ValueError(f"frames must be >= 30, got {frames}")
    cam = cam or zed2()
    fps = float(walk.get("fps", 30.0))
    J, fwd = walker_poses(frames, **walk)
    cl, cr = (np.asarray(a) for a in project(cam, J))
    rng = np.random.default_rng(seed)
    out = []
    for clean in (cl, cr):
        uv = clean + noise_px * rng.standard_normal(clean.shape)
        conf = rng.uniform(0.6, 1.0, clean.shape[:2])
        out.append(_corrupt(uv, conf, rng, gaps, swaps, duplications))
    (ul, fl), (ur, fr) = out
    return Walker(J, ul, ur, fl, fr, cl, cr, fwd, fps)


def crowd(w: Walker, cam: StereoCamera | None = None, splits: int = 3, ghosts: int = 4, seed: int = 0):
    """The walker's keypoints as OpenPose would list several people: portions and ghosts.

    - ``splits`` spans of 3-10 frames, each in one image or both, in which the person is reported as
      two people: the upper body (joints 0-8) and the legs (9-14);
    - ``ghosts`` spans of 1-5 frames with a ghost person: the walker's keypoints shifted sideways by
      300-600 px, more confident than the walker (0.95), with a parallax that is negative (a point
      behind infinity), so only stereo consistency tells it apart.

    The order of the people in a frame is random.

    Args:
        w: a :func:`walker`.
        cam: its camera (default :func:`zed2`; for the image width).
        splits, ghosts: how many spans of each.
        seed: NumPy random seed.

    Returns:
        ``(uv_left, conf_left, uv_right, conf_right)``: ``(T, 3, 15, 2)`` pixels (NaN where missing)
        and ``(T, 3, 15)`` confidences (0: missing or no such person), for :func:`write_openpose`.
    """
    cam = cam or zed2()
    rng = np.random.default_rng(seed)
    T = w.joints.shape[0]
    legs = np.arange(9, 15)
    out = []
    ghost_spans = [(rng.integers(0, T - 5), rng.integers(1, 6), rng.uniform(300, 600)) for _ in range(ghosts)]
    split_spans = [(rng.integers(0, T - 10), rng.integers(3, 11), rng.integers(0, 3)) for _ in range(splits)]
    for side, (uv, conf) in enumerate(((w.uv_left, w.conf_left), (w.uv_right, w.conf_right))):
        U = np.full((T, 3) + uv.shape[1:], np.nan)
        C = np.zeros((T, 3, 15))
        U[:, 0] = np.where(conf[..., None] > 0, uv, np.nan)
        C[:, 0] = conf
        split = np.zeros(T, bool)
        for t0, n, which in split_spans:
            split[t0 : t0 + n] |= which in (side, 2)  # 0: left image, 1: right image, 2: both
        for t in np.flatnonzero(split):
            U[t, 1, legs], C[t, 1, legs] = U[t, 0, legs], C[t, 0, legs]
            U[t, 0, legs], C[t, 0, legs] = np.nan, 0.0
        for t0, n, shift in ghost_spans:
            sl = slice(t0, t0 + n)
            g = w.clean_left[sl] + [shift + (0.0 if side == 0 else 40.0), 0.0]  # right image: d - 40 < 0
            U[sl, 2], C[sl, 2] = g, 0.95
        out.append((U, C))
    for t in range(T):  # shuffle the people of each frame (both images alike)
        order = rng.permutation(3)
        for U, C in out:
            U[t], C[t] = U[t, order], C[t, order]
    (ul, cl), (ur, cr) = out
    return ul, cl, ur, cr
