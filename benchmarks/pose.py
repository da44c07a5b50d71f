"""Benchmark: puppet-II fits (eqs 26-33) of 1,000 frames, batched JAX LM against scipy per frame.

Workload: 1,000 noisy frames (5 synthetic walks of 210 frames, 1 px noise, no gaps or swaps) seen by
the Zed2-like camera; per frame one rigid-body fit (6 unknowns, 24 residuals) and four limb fits (5
unknowns, 8 residuals each), from the same Kabsch starting points. jaxctl fits all frames in one call
of :func:`jaxctl.pose.fit_body` and one of :func:`jaxctl.pose.fit_limbs` (Levenberg-Marquardt over
the batch, forward-mode Jacobians, the work following the number of fits still iterating). The
baseline is ``scipy.optimize.least_squares(method="lm")`` (MINPACK, finite-difference Jacobians) with
NumPy residuals, one problem at a time, timed on a sample of frames and extrapolated; its starting
points are computed outside its timing. Times are medians of repeats after compilation, from the same
run; "cost" is the summed half squared reprojection error (px^2) over the sampled frames.

Measured on a 2-core CPU (December 2026, ``--repeats 5``): with Gauss-Newton limbs, quiet machine,
jaxctl 0.39 s, scipy 32.7 s extrapolated, 84x (goal 20x), cost +0.30 % over scipy's (23 of the 400
sampled limbs stopped at ``max_iter`` while still descending); with the default exact-Hessian limb
steps (``fit_limbs(hessian_after=8)``), load average ~4 at the start: 0.54 s against 45.3 s, 84x, cost
+0.005 % (399 of 400 limbs within 1e-6 px^2 of scipy or lower, 2 lower; one converged to another local
minimum, 0.18 px^2 higher). The vmapped LM before :func:`jaxctl.solvers.levenberg_marquardt_batch` took
0.9-1.3 s (15-30x): one slow frame kept the whole batch iterating to ``max_iter``.

    python benchmarks/pose.py [--frames 1000] [--baseline-sample 100] [--repeats 3] [--json]
"""

from __future__ import annotations

import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pose_reference as _reference  # noqa: E402  (the NumPy reference of the model)
from _common import benchmark_parser, median_time, print_result  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from jaxctl.pose import BODY, body_model, fit_body, fit_limbs, kabsch, puppet, triangulate, walker, zed2  # noqa: E402
from jaxctl.pose._puppet2 import BEND, LIMB_NAMES, ROOT_ROWS, _limb_init  # noqa: E402

rotation, stereo_residual = _reference.rotation, _reference.stereo_residual
LIMB_JOINTS = ((3, 4), (6, 7), (10, 11), (13, 14))


def frames(n: int):
    walks = [walker(210, noise_px=1.0, gaps=0, swaps=0, duplications=0, seed=s) for s in range(-(-n // 210))]
    ul = np.concatenate([w.uv_left for w in walks])[:n]
    ur = np.concatenate([w.uv_right for w in walks])[:n]
    return ul, ur


def _limb_np(R, psi, l1, l2, root):
    lo = abs(l1 - l2) / (l1 + l2) + 0.02
    n2 = psi @ psi
    r = 1 - (1 - lo) * n2 / (1 + n2)
    d = r * (l1 + l2)
    scale = np.sqrt((l1 + l2 + d) * (-l1 + l2 + d) * (l1 - l2 + d) * (l1 + l2) * (1 - lo) / (1 + n2))
    h = scale / (2 * d) * psi
    a = (l1**2 + d**2 - l2**2) / (2 * d)
    return np.array([[h[0], a, h[1]], [0.0, d, 0.0]]) @ R.T + root


def scipy_fits(cam, ul, ur, sample):
    """Per-frame scipy fits of body and limbs; returns (seconds for the sample, summed cost)."""
    f, B, cu, cv = (float(a) for a in (cam.f, cam.baseline, cam.cu, cam.cv))
    p = puppet()
    model = np.asarray(body_model(p))
    ol, orr = ul[:sample, list(BODY)], ur[:sample, list(BODY)]
    R0, s0 = (np.asarray(a) for a in kabsch(model, triangulate(cam, ol, orr)))
    body = fit_body(cam, ul[:sample], ur[:sample])  # roots for the limbs: same for both sides
    roots = np.asarray(body.points[:, ROOT_ROWS])
    inits = []
    for j, name in enumerate(LIMB_NAMES):
        l1, l2 = p.limb(name)
        lj = list(LIMB_JOINTS[j])
        init = jax.vmap(_limb_init, (None, None, None, None, 0, 0, 0))
        inits.append(
            [
                np.asarray(a)
                for a in init(cam, l1, l2, float(BEND[j]), roots[:, j], ul[:sample, lj], ur[:sample, lj])
            ]
        )
    cost = 0.0
    start = time.perf_counter()
    for k in range(sample):

        def res(th, k=k):
            return stereo_residual(model @ (rotation(th[:3]) @ R0[k]).T + th[3:], ol[k], orr[k], f, B, cu, cv)

        cost += least_squares(res, np.concatenate([np.zeros(3), s0[k]]), method="lm").cost
        for j, name in enumerate(LIMB_NAMES):
            l1, l2 = p.limb(name)
            lj = list(LIMB_JOINTS[j])
            Rl, psi = inits[j][0][k], inits[j][1][k]

            def lres(th, Rl=Rl, k=k, j=j, l1=l1, l2=l2, lj=lj):
                P = _limb_np(rotation(th[:3]) @ Rl, th[3:], l1, l2, roots[k, j])
                return stereo_residual(P, ul[k, lj], ur[k, lj], f, B, cu, cv)

            cost += least_squares(lres, np.concatenate([np.zeros(3), psi]), method="lm").cost
    return time.perf_counter() - start, cost


def main(argv=None) -> int:
    ap = benchmark_parser(__doc__)
    ap.add_argument("--frames", type=int, default=1000)
    ap.add_argument("--baseline-sample", type=int, default=100)
    args = ap.parse_args(argv)
    cam = zed2()
    ul, ur = frames(args.frames)

    def jax_fit(ul=ul, ur=ur):
        body = fit_body(cam, ul, ur)
        limbs = fit_limbs(cam, ul, ur, body.points[..., ROOT_ROWS, :])
        return jax.block_until_ready((body, limbs))

    body, limbs = jax_fit()  # compile
    t_jax = median_time(jax_fit, args.repeats)
    n = min(args.baseline_sample, args.frames)
    body_s, limbs_s = jax_fit(ul[:n], ur[:n])
    jax_cost = float(jnp.sum(body_s.cost) + jnp.sum(limbs_s.cost))
    t_sample, scipy_cost = scipy_fits(cam, ul, ur, n)
    t_scipy = t_sample * args.frames / n
    result = {
        "frames": args.frames,
        "device": str(jax.devices()[0]),
        "jax_s": t_jax,
        "scipy_s_extrapolated": t_scipy,
        "speedup": t_scipy / t_jax,
        "jax_cost_sample": jax_cost,
        "scipy_cost_sample": scipy_cost,
        "cost_relative_to_scipy": (jax_cost - scipy_cost) / scipy_cost,
        "body_converged": float(np.mean(np.asarray(body.status) == 0)),
        "limbs_converged_or_stalled": float(np.mean(np.isin(np.asarray(limbs.status), (0, 3)))),
    }
    rows = [
        ["jaxctl batched LM", t_jax, jax_cost, 1.0],
        [f"scipy lm per frame (x{args.frames // n} from {n})", t_scipy, scipy_cost, t_scipy / t_jax],
    ]
    headers = ["method", "seconds", "cost on sample px^2", "speedup"]
    title = f"Puppet-II fits of {args.frames} frames (body + 4 limbs), {result['device']}"
    print_result(args.json, result, headers, rows, title)
    if args.json:
        return 0
    rel = (jax_cost - scipy_cost) / scipy_cost
    print(f"speedup {result['speedup']:.1f}x (goal 20x); cost {jax_cost:.3f} vs scipy {scipy_cost:.3f} px^2 "
          f"({100 * rel:+.3f} %, goal: equal or lower)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
