"""Reading and writing OpenPose BODY_25 keypoint JSON (Step 1 of Sec. 3 of chapter 3 of seed 000).

OpenPose writes one JSON file per frame (``<name>_000000000042_keypoints.json``) holding
``{"people": [{"pose_keypoints_2d": [x0, y0, c0, x1, y1, c1, ...]}, ...]}`` with 25 ``(x, y, c)``
triples for BODY_25. A confidence ``c = 0`` marks a keypoint that was not detected (its coordinates
are then 0 as well); such samples become NaN with ``mask = False``. The study keeps the first 15
keypoints (see :mod:`jaxctl.pose._skeleton`).

When a frame lists several people (OpenPose may split one person into portions, or report ghosts),
:func:`read_stereo` with a camera collects the person by stereo consistency
(:func:`~jaxctl.pose.collect_person`, Step 1 of the study); without one, or in :func:`read_openpose`,
the reader keeps the person with the largest summed confidence over the 15 keypoints
(``person=None``) or the given index. :func:`read_people` returns every person of every frame.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ._camera import StereoCamera
from ._people import CollectReport, collect_person

__all__ = ["Keypoints", "StereoKeypoints", "read_openpose", "read_people", "read_stereo", "write_openpose"]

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
    """The left and right sequences of one person, checked to have equal length; ``report`` is the
    :class:`~jaxctl.pose.CollectReport` of the portion collection (None when it did not run)."""

    left: Keypoints
    right: Keypoints
    report: CollectReport | None = None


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


def _people(path: Path) -> list[np.ndarray]:
    """All people of one file, each ``(15, 3)`` ``[x, y, confidence]``."""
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
    return arrays


def _keypoints(a: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    if a is None:
        return np.full((N_KEEP, 2), np.nan), np.zeros(N_KEEP)
    conf = a[:, 2].copy()
    return np.where(conf[:, None] > 0, a[:, :2], np.nan), conf


def _frame(path: Path, person: int | None) -> tuple[np.ndarray, np.ndarray]:
    arrays = _people(path)
    if not arrays:
        return _keypoints(None)
    if person is None:
        a = max(arrays, key=lambda a: a[:, 2].sum())
    elif person < len(arrays):
        a = arrays[person]
    else:
        a = None
    return _keypoints(a)


def _sequence(frames: list[tuple[np.ndarray, np.ndarray]], require_all_joints: bool) -> Keypoints:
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


def read_people(source) -> list[np.ndarray]:
    """Every person of every frame: per frame an array ``(P_t, 15, 3)`` of ``[x, y, confidence]``.

    Args:
        source: as :func:`read_openpose`.

    Raises:
        ValueError: as :func:`read_openpose` (malformed files).
    """
    return [np.asarray(_people(p)).reshape(-1, N_KEEP, 3) for p in _files(source)]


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
    return _sequence([_frame(p, person) for p in _files(source)], require_all_joints)


def read_stereo(
    left, right, person: int | None = None, cam: StereoCamera | None = None, **collect
) -> StereoKeypoints:
    """Read the left and right image sequences; lengths must agree.

    Args:
        left, right: sources as in :func:`read_openpose`.
        person: as :func:`read_openpose` (only without ``cam``).
        cam: when given (and ``person`` is None), the person is collected from all people of both
            images by stereo consistency (:func:`~jaxctl.pose.collect_person`, Step 1), which joins
            portions and drops ghosts.
        **collect: options of :func:`~jaxctl.pose.collect_person` (``v_tol``, ``depth_range``, ...).

    Returns:
        :class:`StereoKeypoints` (with the collection's ``report`` when ``cam`` is given).
    """
    if cam is None or person is not None:
        lk, rk = read_openpose(left, person), read_openpose(right, person)
        if lk.uv.shape[0] != rk.uv.shape[0]:
            raise ValueError(f"left has {lk.uv.shape[0]} frames but right has {rk.uv.shape[0]}")
        return StereoKeypoints(lk, rk)
    al, ar, report = collect_person(cam, read_people(left), read_people(right), **collect)
    lk = _sequence([_keypoints(a) for a in al], True)
    rk = _sequence([_keypoints(a) for a in ar], True)
    return StereoKeypoints(lk, rk, report)


def write_openpose(directory, uv, confidence=None, name: str = "frame") -> list[Path]:
    """Write keypoints as OpenPose BODY_25 JSON, one file per frame (for tests and synthetic data).

    Args:
        directory: output folder (created).
        uv: ``(T, J, 2)`` pixels with ``J = 15`` or 25, or ``(T, P, J, 2)`` for ``P`` people per frame;
            NaN marks a missing keypoint; a person with no keypoint in a frame is not written there.
        confidence: ``(T, J)`` (or ``(T, P, J)``) in ``[0, 1]``; default 1 where ``uv`` is finite,
            else 0. Keypoints 15-24 are written with confidence 0.
        name: file prefix; files are ``{name}_{frame:012d}_keypoints.json``.

    Returns:
        The file paths in frame order.
    """
    uv = np.asarray(uv, dtype=float)
    one = uv.ndim == 3
    uv = uv[:, None] if one else uv
    if uv.ndim != 4 or uv.shape[2] not in (N_KEEP, N_BODY25) or uv.shape[3] != 2:
        raise ValueError(f"uv must be (T, 15 or 25, 2) or (T, P, 15 or 25, 2), got shape {uv.shape}")
    finite = np.all(np.isfinite(uv), -1)
    conf = finite.astype(float) if confidence is None else np.asarray(confidence, dtype=float)
    expected = finite.shape[:1] + finite.shape[2:] if one else finite.shape
    if confidence is not None and conf.shape != expected:
        raise ValueError(f"confidence must be {expected}, got {conf.shape}")
    conf = np.where(finite, conf[:, None] if one and confidence is not None else conf, 0.0)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    J = uv.shape[2]
    for t in range(uv.shape[0]):
        people = []
        for q in range(uv.shape[1]):
            if one or conf[t, q].any():
                a = np.zeros((N_BODY25, 3))
                a[:J, :2] = np.where(conf[t, q, :, None] > 0, np.nan_to_num(uv[t, q]), 0.0)
                a[:J, 2] = conf[t, q]
                people.append({"person_id": [-1], "pose_keypoints_2d": a.ravel().tolist()})
        doc = {"version": 1.3, "people": people}
        path = directory / f"{name}_{t:012d}_keypoints.json"
        path.write_text(json.dumps(doc))
        paths.append(path)
    return paths
