"""Baseline: an anipose-style least-squares reconstruction against :func:`jaxctl.pose.reconstruct`.

Workload: the study's synthetic walker (:func:`jaxctl.pose.walker`, 210 frames, 1 px noise, 8 gaps,
2 leg swaps and 2 duplications per image, seed 0) seen by the Zed2-like camera; both methods get the
same keypoints and masks and are scored against the same ground truth (MPJPE, metres, over all frames
and joints; bone-length CV over time, 0 for a rigid skeleton).

The baseline follows anipose's ``triangulate_optim`` (aniposelib ``CameraGroup.optim_points``): one
``scipy.optimize.least_squares`` problem over all frames, unknowns the 3D joints ``X (T, 15, 3)`` in
metres plus one free length per bone (14, shared over frames; anipose takes them from a config, here
they are estimated, so the baseline knows nothing of the puppet). Residuals, with their weights:

- reprojection, ``u_l, v_l, u_r, v_r`` minus the observed pixels where OpenPose saw the joint, in
  pixels (weight 1: the noise is 1 px), made robust as anipose does: beyond ``REPROJ_THRESHOLD`` =
  10 px a residual ``e`` becomes ``t (2 sqrt(|e| / t) - 1)`` (C1, sub-linear), which tames the swaps and
  duplications;
- temporal smoothness, ``W_SMOOTH * (X_{t+1} - 2 X_t + X_{t-1})`` per coordinate, ``W_SMOOTH`` = 300
  px per metre (a 1 cm second difference, 9 m/s^2 at 30 fps, costs as much as 3 px of reprojection);
- bone-length consistency, ``W_BONE * (||X_child - X_parent|| - L_b)``, ``W_BONE`` = 100 px per metre.

``W_SMOOTH`` and ``W_BONE`` were chosen on seed 1 (a different draw of noise and corruptions) from
{100, 300, 1000} x {100, 300, 1000} by the final MPJPE; the table below is seed 0. The start
is the raw triangulation of each visible joint with implausible depths (outside 1-15 m) dropped and
each coordinate interpolated linearly over time. The solver is scipy's ``trf`` with ``lsmr`` and a
sparse Jacobian pattern (``jac_sparsity``: each residual touches at most 3 frames of one joint, or two
joints and one bone length), so the finite-difference Jacobian costs a few hundred residual calls.

jaxctl runs :func:`jaxctl.pose.reconstruct` in two configurations of the study
(:data:`jaxctl.studies.pose.CONFIGS`): its defaults (LRF rank 6, one-pass SARF) and the study's LRF
rank 1; both scored at the final stage (SARF) and, for reference, at the puppet-II stage. Times are
wall-clock seconds of one call from the same run (jaxctl's include compilation: it is one sequence, not
a repeated kernel).

    python benchmarks/pose_baseline.py [--frames 210] [--seed 0] [--noise-px 1.0] [--json]
"""

from __future__ import annotations

import sys
import time

from _common import limit_blas_threads

# NumPy's threaded BLAS next to JAX's thread pool makes lsmr's many small dot products ~8x slower on
# a multi-core CPU; one BLAS thread is the fast setting for this problem (set before NumPy loads).
limit_blas_threads(override=False)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import benchmark_parser, print_result  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402
from scipy.sparse import lil_matrix  # noqa: E402

from jaxctl.pose import BONES, bone_length_cv, mpjpe, reconstruct, walker, zed2  # noqa: E402
from jaxctl.studies.pose import CONFIGS  # noqa: E402

REPROJ_THRESHOLD = 10.0
"""Pixels beyond which a reprojection residual grows like a square root (anipose: 15 px)."""
W_SMOOTH = 300.0
"""Weight of the second differences, pixels per metre."""
W_BONE = 100.0
"""Weight of the bone-length deviations, pixels per metre."""

_PARENT = np.array([b[0] for b in BONES])
_CHILD = np.array([b[1] for b in BONES])


def _robust(e, t):
    a = np.abs(e)
    return np.where(a > t, np.sign(e) * t * (2 * np.sqrt(a / np.maximum(t, 1e-300)) - 1), e)


def initial_points(cam, ul, ur, ml, mr):
    """Raw triangulation where both images saw a joint, implausible depths dropped, gaps interpolated."""
    f, B, cu, cv = (float(a) for a in (cam.f, cam.baseline, cam.cu, cam.cv))
    d = ul[..., 0] - ur[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = f * B / d
        X = np.stack([(ul[..., 0] - cu) * B / d, (0.5 * (ul[..., 1] + ur[..., 1]) - cv) * B / d, z], -1)
    ok = ml & mr & np.isfinite(z) & (z > 1.0) & (z < 15.0)
    T = X.shape[0]
    t = np.arange(T)
    out = np.empty_like(X)
    for j in range(X.shape[1]):
        good = ok[:, j]
        for c in range(3):
            out[:, j, c] = np.interp(t, t[good], X[good, j, c]) if good.any() else (0.0, 0.0, 5.0)[c]
    return out


def _sparsity(T: int, J: int, mask):
    n_x = T * J * 3
    n_b = len(BONES)
    idx = np.arange(n_x).reshape(T, J, 3)
    n_rep = int(mask.sum()) * 2
    n_smooth = (T - 2) * J * 3
    n_bone = T * n_b
    S = lil_matrix((2 * n_rep + n_smooth + n_bone, n_x + n_b), dtype=np.int8)
    r = 0
    for tt, jj in zip(*np.nonzero(mask)):  # per eye: u and v depend on the joint's x, y, z
        for _ in range(2):
            S[r : r + 2, idx[tt, jj]] = 1
            r += 2
    for tt in range(1, T - 1):
        for jj in range(J):
            for c in range(3):
                S[r, idx[tt - 1 : tt + 2, jj, c]] = 1
                r += 1
    for tt in range(T):
        for b in range(n_b):
            S[r, idx[tt, _PARENT[b]]] = 1
            S[r, idx[tt, _CHILD[b]]] = 1
            S[r, n_x + b] = 1
            r += 1
    return S.tocsr()


def anipose_baseline(cam, ul, ur, ml, mr, w_smooth=W_SMOOTH, w_bone=W_BONE, threshold=REPROJ_THRESHOLD):
    """Solve the whole-sequence problem; returns ``(X (T, 15, 3), scipy result)``."""
    f, B, cu, cv = (float(a) for a in (cam.f, cam.baseline, cam.cu, cam.cv))
    T, J = ml.shape
    X0 = initial_points(cam, ul, ur, ml, mr)
    L0 = np.median(np.linalg.norm(X0[:, _CHILD] - X0[:, _PARENT], axis=-1), axis=0)
    seen = ml & mr  # anipose needs the joint in at least two cameras
    n_x = T * J * 3

    def residuals(theta):
        X = theta[:n_x].reshape(T, J, 3)
        L = theta[n_x:]
        P = X[seen]
        x, y, z = P.T
        rep = np.stack(
            [
                cu + f * x / z - ul[seen][:, 0],
                cv + f * y / z - ul[seen][:, 1],
                cu + f * (x - B) / z - ur[seen][:, 0],
                cv + f * y / z - ur[seen][:, 1],
            ],
            -1,
        ).ravel()
        smooth = w_smooth * (X[2:] - 2 * X[1:-1] + X[:-2]).ravel()
        bone = w_bone * (np.linalg.norm(X[:, _CHILD] - X[:, _PARENT], axis=-1) - L).ravel()
        return np.concatenate([_robust(rep, threshold), smooth, bone])

    res = least_squares(
        residuals,
        np.concatenate([X0.ravel(), L0]),
        jac_sparsity=_sparsity(T, J, seen),
        method="trf",
        tr_solver="lsmr",
        tr_options={"maxiter": 100},
        ftol=1e-4,
        max_nfev=100,
    )
    return res.x[:n_x].reshape(T, J, 3), res


def _score(P, truth):
    P = np.nan_to_num(np.asarray(P))
    return float(mpjpe(P, truth)), float(bone_length_cv(P))


def main(argv=None) -> int:
    ap = benchmark_parser(__doc__, repeats=None)
    ap.add_argument("--frames", type=int, default=210)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise-px", type=float, default=1.0)
    args = ap.parse_args(argv)
    cam = zed2()
    w = walker(args.frames, cam, noise_px=args.noise_px, seed=args.seed)
    ml, mr = w.conf_left > 0, w.conf_right > 0
    rows = []
    result: dict = {"frames": args.frames, "seed": args.seed, "noise_px": args.noise_px, "methods": {}}

    def add(name, P, seconds, extra=None):
        m, cv = _score(P, w.joints)
        result["methods"][name] = {"mpjpe_m": m, "bone_cv": cv, "seconds": seconds, **(extra or {})}
        rows.append([name, m, cv, seconds])

    add(
        "raw triangulation, gaps interpolated (baseline start)",
        initial_points(cam, w.uv_left, w.uv_right, ml, mr),
        0.0,
    )
    start = time.perf_counter()
    X, res = anipose_baseline(cam, w.uv_left, w.uv_right, ml, mr)
    add(
        "anipose-style least squares (scipy trf, sparse)",
        X,
        time.perf_counter() - start,
        {"nfev": int(res.nfev), "status": int(res.status), "cost": float(res.cost)},
    )
    for label, key in (
        ("defaults", "puppet-II, defaults"),
        ("study's LRF rank 1", "puppet-II, study's LRF rank 1"),
    ):
        start = time.perf_counter()
        rec = reconstruct(cam, w.uv_left, w.uv_right, ml, mr, **CONFIGS[key])
        seconds = time.perf_counter() - start
        add(f"jaxctl reconstruct, {label}: puppet-II stage", rec.stages["puppet"], seconds)
        add(f"jaxctl reconstruct, {label}: final (SARF)", rec.stages["sarf"], seconds)
    title = (
        f"Synthetic walker, {args.frames} frames, {args.noise_px:g} px noise, seed {args.seed}: "
        "anipose-style baseline vs jaxctl.pose.reconstruct"
    )
    return print_result(args.json, result, ["method", "MPJPE m", "bone CV", "seconds"], rows, title)


if __name__ == "__main__":
    sys.exit(main())
