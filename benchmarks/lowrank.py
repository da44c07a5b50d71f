"""Benchmark: the low-rank (Cadzow) filter on 1,000 noisy trajectories against a NumPy SVD loop.

Workload: 1,000 series of 300 samples (decaying exponentials for rank 1, one damped sinusoid for
rank 2, three for rank 6, the pose pipeline's default; plus Gaussian noise), AR window 12, exactly 20
iterations (``tol=0``), float64. jaxctl filters the whole batch in one call of
:func:`jaxctl.filters.hankel_lowrank` (``method="eigh"``: LAPACK eigendecomposition of the 12 x 12 Gram
matrix each iteration; ``method="subspace"``: warm-started orthogonal iteration, the last few series
handed to LAPACK; the default ``"auto"`` runs it up to rank 2 and ``"eigh"`` above; both on the fused
batch-last kernels of ``jaxctl.filters._kernels``, which never form the Hankel matrices). The baseline
is plain NumPy, one series at a time, ``np.linalg.svd`` of the 289 x 12 Hankel matrix and anti-diagonal
averaging each iteration (timed on a sample, extrapolated).
Times are medians of repeats after compilation, NumPy and both methods timed in turn in each round (so
that the ratios hold on a shared machine whose load drifts); "agreement" is the largest absolute
difference from the NumPy result over the timed sample.

    python benchmarks/lowrank.py [--series 1000] [--baseline-sample 100] [--repeats 3] [--ranks 1 2 6]
        [--cores {1,all}] [--json]

``--cores 1`` pins the whole run to one core (see ``_common``): NumPy and jaxctl then both run on one
core, where both are faster on the 2-core machines of this project. Measured (December 2026, median of
5, one core): NumPy 1.34-2.0 s; the default 17.9x at rank 1 (the study's LRF), 15.8x at rank 2, 6.9x at
rank 6 (``"eigh"``, bound by LAPACK: ~10 us per 12 x 12 matrix, 75 % of the time); all within 2.3e-13
of NumPy. Both cores of a quiet machine (``--repeats 7``, previous session): 13.7x, 8.8x, 5.4x.
"""

from __future__ import annotations

import functools
import sys
import time

from _common import apply_cores_option

CORES = apply_cores_option()  # before NumPy and JAX start their threads

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from _common import benchmark_parser, describe, interleaved_medians, print_result  # noqa: E402
from cadzow_reference import cadzow_numpy  # noqa: E402  (the NumPy reference of the tests)

from jaxctl.filters import hankel_lowrank  # noqa: E402
from jaxctl.filters._hankel import SUBSPACE_MAX_RANK  # noqa: E402

LENGTH, WINDOW, ITERS = 300, 12, 20
RANKS = (1, 2, 6)  # 6: the pose pipeline's LRF-2D/3D default


def trajectories(n: int, rank: int, seed: int = 0) -> np.ndarray:
    """``(n, LENGTH)`` noisy signals of Hankel rank ``rank`` (1: exponential, even: ``rank/2`` sinusoids)."""
    rng = np.random.default_rng(seed)
    t = np.arange(LENGTH)
    if rank == 1:
        decay = rng.uniform(0.0, 0.01, (n, 1))
        clean = rng.uniform(0.5, 2.0, (n, 1)) * np.exp(-decay * t)
    else:
        clean = 0.0
        for _ in range(rank // 2):
            decay = rng.uniform(0.0, 0.01, (n, 1))
            freq, phase = rng.uniform(0.05, 0.5, (n, 1)), rng.uniform(0, 2 * np.pi, (n, 1))
            clean = clean + np.exp(-decay * t) * np.cos(freq * t + phase)
    return clean + 0.2 * rng.standard_normal((n, LENGTH))


def main(argv=None) -> int:
    parser = benchmark_parser(__doc__, cores=True)
    parser.add_argument("--series", type=int, default=1000)
    parser.add_argument("--baseline-sample", type=int, default=100)
    parser.add_argument("--ranks", type=int, nargs="+", default=list(RANKS))
    args = parser.parse_args(argv)
    sample = min(args.baseline_sample, args.series)
    figures, rows = {"series": args.series, "length": LENGTH, "window": WINDOW, "iterations": ITERS}, []
    for rank in args.ranks:
        y = trajectories(args.series, rank)
        default = "subspace" if rank <= SUBSPACE_MAX_RANK else "eigh"  # what method="auto" runs
        figures[f"rank{rank}_default_method"] = default

        def baseline(y=y, rank=rank):
            return np.stack([cadzow_numpy(y[i], WINDOW, rank, ITERS) for i in range(sample)])

        def run(method, y=y, rank=rank):
            out = hankel_lowrank(y, WINDOW, rank, max_iter=ITERS, tol=0.0, method=method)
            return out.x.block_until_ready()

        x_ref = baseline()
        fns = {"numpy": baseline}
        for method in ("eigh", "subspace"):
            start = time.perf_counter()
            x_jax = np.asarray(run(method))
            figures[f"rank{rank}_{method}_first_call_s"] = time.perf_counter() - start
            figures[f"rank{rank}_{method}_max_abs_diff"] = float(np.max(np.abs(x_jax[:sample] - x_ref)))
            fns[method] = functools.partial(run, method)
        times = interleaved_medians(fns, args.repeats)
        t_ref = times["numpy"] * args.series / sample
        rows.append([f"NumPy SVD loop ({sample} timed)", rank, t_ref, 1e6 * t_ref / args.series, 1.0, 0.0])
        figures[f"rank{rank}_numpy_s_extrapolated"] = t_ref
        for method in ("eigh", "subspace"):
            t, agree = times[method], figures[f"rank{rank}_{method}_max_abs_diff"]
            name = f"jaxctl hankel_lowrank {method}" + (" (default)" if method == default else "")
            rows.append([name, rank, t, 1e6 * t / args.series, t_ref / t, agree])
            figures[f"rank{rank}_{method}_s"] = t
            figures[f"rank{rank}_{method}_speedup"] = t_ref / t
    figures["devices"] = len(jax.devices())
    figures["cores"] = describe(CORES)
    title = (
        f"Cadzow low-rank filter, {args.series} series x {LENGTH} samples, window {WINDOW}, "
        f"{ITERS} iterations, float64, median of {args.repeats}, {describe(CORES)}"
    )
    headers = ["tool", "rank", "total s", "us / series", "speedup", "max |diff| vs NumPy"]
    return print_result(args.json, figures, headers, rows, title)


if __name__ == "__main__":
    sys.exit(main())
