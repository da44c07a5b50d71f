"""Case study C: 3D poses of a walking person from stereo OpenPose keypoints (chapter 3 of seed 000).

The study's recordings are not published, so a synthetic walker with ground truth
(:func:`jaxctl.pose.walker`: a 1.7 m adult crossing the optical axis at 5 m and returning at 4 m,
30 fps, Zed2-like camera, 1 px Gaussian noise, occlusion gaps, leg swaps and duplications) is written
as OpenPose BODY_25 JSON, with the person split into portions in some frames and ghost people in
others (:func:`jaxctl.pose.crowd`), read back with Step 1's portion collection
(:func:`jaxctl.pose.read_stereo` with the camera), and reconstructed by
:func:`jaxctl.pose.reconstruct`. The table
is Fig. 17 as numbers: for each stage (raw triangulation, completion, LRF-2D, puppet, moving average,
LRF-3D, SARF) the mean and median per-joint error against the ground truth, the bone-length
coefficient of variation, the acceleration error and the reprojection RMSE against the completed
2D keypoints. Configurations: :func:`~jaxctl.pose.reconstruct`'s defaults (LRF rank 6, one-pass
SARF) with puppet-II and with puppet-I, and puppet-II with the study's LRF rank 1 (on this walker a
rank-1 Hankel model, a single geometric series, cannot follow a trajectory that crosses the image and
comes back).

A second, small table checks SARF itself: how far one pass and 100 Cadzow iterations move the ground
truth and the LRF-3D stage (the study: SARF changes the poses by a tenth of what LRF-3D changes).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._internal.report import format_table
from ..filters import sarf
from ..pose import (
    STAGES,
    acceleration_error,
    bone_length_cv,
    crowd,
    read_stereo,
    reconstruct,
    reprojection_rmse,
    walker,
    write_openpose,
    zed2,
)
from ._result import StudyResult

CONFIGS: dict[str, dict[str, Any]] = {
    "puppet-II, defaults": {},
    "puppet-I, defaults": {"model": "puppet1"},
    "puppet-II, study's LRF rank 1": {"lrf_rank": 1, "lrf3d_rank": 1},
}
SARF_ITERATIONS = (1, 100)
"""SARF iterations compared by :func:`sarf_check`."""


def _metrics(cam, pose, truth, rec, mask) -> dict[str, float]:
    pose = np.asarray(pose)
    err = np.linalg.norm(pose - truth, axis=-1)
    finite = np.all(np.isfinite(pose), -1)
    ok = finite & mask
    return {
        "mpjpe_m": float(np.mean(np.where(finite, err, np.nan)[finite])),
        "median_m": float(np.median(err[finite])),
        "bone_cv": float(bone_length_cv(np.where(finite[..., None], pose, 0.0))),
        "accel_m_s2": float(acceleration_error(np.nan_to_num(pose), truth)),
        "reproj_px": float(
            reprojection_rmse(cam, np.nan_to_num(pose, nan=1.0), rec.completed_left, rec.completed_right, ok)
        ),
    }


def run(
    frames: int = 210,
    out: str | Path | None = "jaxctl-out",
    progress: bool = True,
    seed: int = 0,
    noise_px: float = 1.0,
    configs: dict[str, dict[str, Any]] | None = None,
    splits: int = 3,
    ghosts: int = 4,
) -> StudyResult:
    """Run the study; returns a :class:`~jaxctl.studies.StudyResult` named ``"pose"`` (figures
    ``"frames"``, ``"noise_px"``, ``"configs"``, ``"step1"``, ``"sarf_check"`` and, with ``out``, ``"plot"``;
    no claims) and writes ``pose.png`` into ``out`` unless None.

    ``splits`` and ``ghosts`` are the walker's portion and ghost spans in the OpenPose files
    (:func:`jaxctl.pose.crowd`), undone by Step 1 (:func:`jaxctl.pose.collect_person`).
    """
    cam = zed2()
    w = walker(frames, cam, noise_px=noise_px, seed=seed)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(out) / "pose_json" if out is not None else Path(tmp)
        ul, cl, ur, cr = crowd(w, cam, splits=splits, ghosts=ghosts, seed=seed)
        write_openpose(root / "left", ul, cl)
        write_openpose(root / "right", ur, cr)
        kp = read_stereo(root / "left", root / "right", cam=cam)  # Step 1: portions and ghosts
    figures: dict[str, Any] = {"frames": frames, "noise_px": noise_px, "configs": {}}
    figures["step1"] = step1_check(w, kp)
    traces = {}
    for name, kw in (configs or CONFIGS).items():
        start = time.perf_counter()
        rec = reconstruct(cam, kp.left.uv, kp.right.uv, kp.left.mask, kp.right.mask, **kw)
        mask = kp.left.mask & kp.right.mask
        stages = {s: _metrics(cam, rec.stages[s], w.joints, rec, mask) for s in STAGES}
        figures["configs"][name] = {"stages": stages, "seconds": time.perf_counter() - start}
        traces[name] = {s: np.asarray(rec.stages[s]) for s in STAGES}
        if progress:
            print(f"[pose] {name}: {figures['configs'][name]['seconds']:.1f} s", file=sys.stderr, flush=True)
    first = next(iter(traces))
    figures["sarf_check"] = sarf_check(w.joints, traces[first]["lrf3d"], first)
    text = table(figures)
    if out is not None:
        figures["plot"] = str(plot(traces, w.joints, Path(out)))  # the key of the older dict result
    return StudyResult("pose", figures, (), text, [figures["plot"]] if out is not None else [])


def step1_check(w, kp) -> dict[str, Any]:
    """Step 1's result against the walker's own (single-person) keypoints."""
    same = all(
        np.array_equal(k.mask, c > 0) and np.allclose(k.uv[k.mask], uv[c > 0])
        for k, uv, c in ((kp.left, w.uv_left, w.conf_left), (kp.right, w.uv_right, w.conf_right))
    )
    rep = kp.report
    return {
        "recovered": bool(same),
        "portion_keypoints": int(rep.collected.sum()),
        "ghosts_dropped": int(rep.dropped.sum()),
        "fallback_frames": int(rep.fallback.sum()),
    }


def sarf_check(truth: np.ndarray, lrf3d: np.ndarray, name: str) -> list[dict[str, Any]]:
    """SARF (7 poses, rank 16) after :data:`SARF_ITERATIONS` iterations on the truth and on an LRF-3D stage.

    Returns one row per input and iteration count: the mean joint displacement SARF causes, the
    MPJPE against the truth after SARF, and the bone-length CV after SARF.
    """
    rows = []
    for label, x in (("ground truth", truth), (f"LRF-3D stage of {name}", lrf3d)):
        x = np.asarray(x)
        for it in SARF_ITERATIONS:
            y = np.asarray(sarf(x, 7, 16, max_iter=it).x)
            rows.append(
                {
                    "input": label,
                    "iterations": it,
                    "moved_m": float(np.mean(np.linalg.norm(y - x, axis=-1))),
                    "mpjpe_m": float(np.mean(np.linalg.norm(y - truth, axis=-1))),
                    "bone_cv": float(bone_length_cv(y)),
                }
            )
    return rows


def table(figures: dict[str, Any]) -> str:
    rows = []
    for name, f in figures["configs"].items():
        for stage, m in f["stages"].items():
            rows.append(
                [name, stage, m["mpjpe_m"], m["median_m"], m["bone_cv"], m["accel_m_s2"], m["reproj_px"]]
            )
    headers = ["configuration", "stage", "MPJPE m", "median m", "bone CV", "accel err m/s^2", "reproj px"]
    title = (
        f"Stereo walking pose (Fig. 17 as a table): synthetic walker, {figures['frames']} frames, "
        f"{figures['noise_px']:g} px noise, Zed2-like camera"
    )
    text = format_table(headers, rows, title)
    if "step1" in figures:
        s1 = figures["step1"]
        text += (
            f"\n\nStep 1 (portions and ghosts in the OpenPose files): {s1['portion_keypoints']} keypoints "
            f"collected from portions, {s1['ghosts_dropped']} ghost people dropped, {s1['fallback_frames']} "
            f"fallback frames; the walker's keypoints recovered exactly: {s1['recovered']}"
        )
    if "sarf_check" in figures:
        check = [
            [r["input"], r["iterations"], r["moved_m"], r["mpjpe_m"], r["bone_cv"]]
            for r in figures["sarf_check"]
        ]
        heads = ["SARF input", "iterations", "moved m", "MPJPE m", "bone CV"]
        text += "\n\n" + format_table(
            heads, check, "SARF (7 poses, rank 45 -> 16): one pass against iterating"
        )
    return text


def plot(traces: dict[str, dict[str, np.ndarray]], truth: np.ndarray, out: Path) -> Path:
    """``pose.png``: top views (x-z) of the shoulders per stage, and the right ankle's depth.

    A stage whose shoulder track covers less than 80 % of the truth's x range (the rank-1 LRF's collapse)
    says so on its panel; each panel's title gives its mean shoulder error against the truth."""
    from ._plotting import pyplot

    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    names = list(traces)
    show = ("completed", "puppet", "sarf")
    stage_colors = {"completed": "C0", "puppet": "C1", "sarf": "C2"}
    shoulders = ((2, "C3", "right shoulder"), (5, "C4", "left shoulder"))
    zlim = (2.5, 6.5)
    tx = truth[:, [2, 5], 0]
    t_lo, t_hi = float(tx.min()), float(tx.max())
    fig, axes = plt.subplots(len(names), len(show) + 1, figsize=(16, 3.8 * len(names)), squeeze=False)
    for i, name in enumerate(names):
        for j, stage in enumerate(show):
            ax = axes[i, j]
            pose = traces[name][stage]
            for n, (k, c, label) in enumerate(shoulders):
                ax.plot(truth[:, k, 0], truth[:, k, 2], color="k", lw=0.8, label="truth" if n == 0 else None)
                ax.plot(pose[:, k, 0], pose[:, k, 2], ".", color=c, ms=2, label=f"{label}, estimate")
            err = float(np.nanmean(np.linalg.norm(pose[:, [2, 5]] - truth[:, [2, 5]], axis=-1)))
            px = pose[:, [2, 5], 0]
            p_lo, p_hi = float(np.nanmin(px)), float(np.nanmax(px))
            if (p_hi - p_lo) < 0.8 * (t_hi - t_lo):
                note = f"collapsed: x spans {p_lo:.2f} to {p_hi:.2f} m\n"
                note += f"of the truth's {t_lo:.2f} to {t_hi:.2f} m"
                ax.text(0.5, 0.06, note, transform=ax.transAxes, ha="center", va="bottom", fontsize=8,
                        color="C3", bbox={"fc": "w", "ec": "C3", "alpha": 0.9})  # fmt: skip
            ax.set_ylim(*zlim)
            ax.set_title(f"{name}\n{stage}: shoulders, top view (x-z); mean error {err:.3f} m", fontsize=8)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z (depth) [m]")
            if j == 0:
                ax.legend(fontsize=7, markerscale=4, loc="lower right")
        ax = axes[i, -1]
        ax.plot(truth[:, 11, 2], "k", lw=1, label="truth")
        clipped = []
        for stage in show:
            z = traces[name][stage][:, 11, 2]
            ax.plot(z, lw=0.8, color=stage_colors[stage], label=stage)
            n_out = int(np.sum((z < zlim[0]) | (z > zlim[1])))
            if n_out:
                clipped.append(f"{stage}: {n_out} frames off the axis")
        if clipped:
            ax.text(0.98, 0.98, "; ".join(clipped), transform=ax.transAxes, ha="right", va="top", fontsize=7)
        ax.set_ylim(*zlim)
        ax.set_title(f"{name}\nright ankle depth", fontsize=8)
        ax.set_xlabel("frame (30 fps)")
        ax.set_ylabel("right ankle z (depth) [m]")
        ax.legend(fontsize=7, loc="lower left", ncol=2)
    path = out / "pose.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
