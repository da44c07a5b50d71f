"""Reading and writing OpenPose BODY_25 keypoint JSON (Step 1 of Sec. 3 of chapter 3 of seed 000).

OpenPose writes one JSON file per frame (``<name>_000000000042_keypoints.json``) holding
``{"people": [{"pose_keypoints_2d": [x0, y0, c0, x1, y1, c1, ...]}, ...]}`` with 25 ``(x, y, c)``
triples for BODY_25. A confidence ``c = 0`` marks a keypoint that was not detected (its coordinates
are then 0 as well); such samples become NaN with ``mask = False``. The study keeps the first 15
keypoints (see :mod:`jaxctl.pose._skeleton`).

When a frame lists several people (OpenPose may split one person into portions, or report ghosts),
the reader keeps the one with the largest summed confidence over the 15 keypoints (``person=None``),
or the given index. The study collects portions by stereo consistency; that is not implemented.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

__all__ = ["Keypoints", "StereoKeypoints", "read_openpose", "read_stereo", "write_openpose"]

N_BODY25 = 25
N_KEEP = 15


class Keypoints(NamedTuple):
    """Keypoints of one image sequence (time-major NumPy arrays).

    Attributes:
        uv: ``(T, 15, 2)`` pixel coordinates, NaN where missing.
        confidence: ``(T, 15)`` OpenPose confidence in ``[0, 1]``.
        mask: ``(T, 15)`` bool, True where observed (``confidence > 0``).
    """

    uv: np.ndarray
    confidence: np.ndarray
    mask: np.ndarray


class StereoKeypoints(NamedTuple):
    """The left and right sequences of one person, checked to have equal length."""

    left: Keypoints
    right: Keypoints


def _files(source) -> list[Path]:
    if isinstance(source, (str, Path)):
        path = Path(source)
        if not path.is_dir():
            raise ValueError(f"{path} is not a directory of OpenPose JSON files")
        files = sorted(path.glob("*_keypoints.json")) or sorted(path.glob("*.json"))
    else:
        files = [Path(p) for p in source]
    if not files:
        raise ValueError(f"no JSON files found in {source!r}")
    return files


def _frame(path: Path, person: int | None) -> tuple[np.ndarray, np.ndarray]:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a readable JSON file ({e})") from None
    people = data.get("people") if isinstance(data, dict) else None
    if not isinstance(people, list):
        raise ValueError(f"{path}: expected an object with a 'people' list")
    arrays = []
    for k, p in enumerate(people):
        kp = p.get("pose_keypoints_2d") if isinstance(p, dict) else None
        if not isinstance(kp, list):
            raise ValueError(f"{path}: person {k} has no 'pose_keypoints_2d' list")
        if len(kp) != 3 * N_BODY25:
            raise ValueError(
                f"{path}: person {k} has {len(kp)} values in pose_keypoints_2d; BODY_25 needs "
                f"{3 * N_BODY25} (25 x, y, confidence triples)"
            )
        try:
            a = np.asarray(kp, dtype=float).reshape(N_BODY25, 3)[:N_KEEP]
        except (TypeError, ValueError):
            raise ValueError(f"{path}: person {k} has non-numeric keypoints") from None
        if not np.all(np.isfinite(a)) or np.any((a[:, 2] < 0) | (a[:, 2] > 1)):
            raise ValueError(f"{path}: person {k} has non-finite values or confidences outside [0, 1]")
        arrays.append(a)
    if not arrays:
        return np.full((N_KEEP, 2), np.nan), np.zeros(N_KEEP)
    if person is None:
        a = max(arrays, key=lambda a: a[:, 2].sum())
    elif person < len(arrays):
        a = arrays[person]
    else:
        return np.full((N_KEEP, 2), np.nan), np.zeros(N_KEEP)
    conf = a[:, 2].copy()
    uv = np.where(conf[:, None] > 0, a[:, :2], np.nan)
    return uv, conf


def read_openpose(source, person: int | None = None, require_all_joints: bool = True) -> Keypoints:
    """Read one sequence of BODY_25 JSON files and keep the study's 15 keypoints.

    Args:
        source: a directory (files ``*_keypoints.json``, else ``*.json``, in sorted order) or a
            sequence of file paths in frame order.
        person: index into ``people`` per frame; ``None`` keeps the most confident person. A frame
            without that person is all missing.
        require_all_joints: raise if a keypoint is missing in every frame (it cannot be
            interpolated by eq. 4).

    Returns:
        :class:`Keypoints` with ``uv (T, 15, 2)`` (NaN where missing), ``confidence``, ``mask``.

    Raises:
        ValueError: no files, unreadable or malformed JSON, a keypoint list that is not 75 numbers,
            confidences outside ``[0, 1]``, or (by default) a keypoint that is never observed.
    """
    frames = [_frame(p, person) for p in _files(source)]
    uv = np.stack([f[0] for f in frames])
    conf = np.stack([f[1] for f in frames])
    mask = conf > 0
    if require_all_joints:
        never = np.flatnonzero(~mask.any(0))
        if never.size:
            raise ValueError(
                f"keypoint(s) {never.tolist()} are missing (confidence 0) in all {len(frames)} frames"
            )
    return Keypoints(uv, conf, mask)


def read_stereo(left, right, person: int | None = None) -> StereoKeypoints:
    """Read the left and right image sequences (see :func:`read_openpose`); lengths must agree."""
    lk, rk = read_openpose(left, person), read_openpose(right, person)
    if lk.uv.shape[0] != rk.uv.shape[0]:
        raise ValueError(f"left has {lk.uv.shape[0]} frames but right has {rk.uv.shape[0]}")
    return StereoKeypoints(lk, rk)


def write_openpose(directory, uv, confidence=None, name: str = "frame") -> list[Path]:
    """Write keypoints as OpenPose BODY_25 JSON, one file per frame (for tests and synthetic data).

    Args:
        directory: output folder (created).
        uv: ``(T, J, 2)`` pixels with ``J = 15`` or 25; NaN marks a missing keypoint.
        confidence: ``(T, J)`` in ``[0, 1]``; default 1 where ``uv`` is finite, else 0. Keypoints
            15-24 are written with confidence 0.
        name: file prefix; files are ``{name}_{frame:012d}_keypoints.json``.

    Returns:
        The file paths in frame order.
    """
    uv = np.asarray(uv, dtype=float)
    if uv.ndim != 3 or uv.shape[1] not in (N_KEEP, N_BODY25) or uv.shape[2] != 2:
        raise ValueError(f"uv must be (T, 15 or 25, 2), got shape {uv.shape}")
    finite = np.all(np.isfinite(uv), -1)
    conf = finite.astype(float) if confidence is None else np.asarray(confidence, dtype=float)
    if conf.shape != uv.shape[:2]:
        raise ValueError(f"confidence must be {uv.shape[:2]}, got {conf.shape}")
    conf = np.where(finite, conf, 0.0)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for t in range(uv.shape[0]):
        a = np.zeros((N_BODY25, 3))
        J = uv.shape[1]
        a[:J, :2] = np.where(conf[t, :, None] > 0, np.nan_to_num(uv[t]), 0.0)
        a[:J, 2] = conf[t]
        doc = {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": a.ravel().tolist()}]}
        path = directory / f"{name}_{t:012d}_keypoints.json"
        path.write_text(json.dumps(doc))
        paths.append(path)
    return paths
