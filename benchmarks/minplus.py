"""Benchmark: the (min,+) kernels of jaxctl.minplus against NumPy (and tropical-gemm where installed).

Two workloads, float64:

1. A (min,+) matrix product ``C_ij = min_k (A_ik + B_kj)`` of two seeded random 1,000 x 1,000 matrices
   (entries uniform in [0, 10), ~30 % of them ``+inf``, the semiring's zero): the jitted
   :func:`jaxctl.minplus.matmul` against NumPy broadcasting blocked over ``k``
   (``np.min(A[:, kb, None] + B[None, kb, :], axis=1)`` folded in with ``np.minimum``, ``--numpy-block``
   columns of ``k`` at a time: 1e9 sums at once would take 8 GB), and against ``tropical_gemm``'s
   ``minplus_matmul_2d_f64`` (``pip install tropical-gemm``: 0.4.0, a Rust kernel in a manylinux wheel;
   not a dependency of jaxctl: its row is skipped, with a note, where it is not installed).
2. A batch of 10,000 counter simulations of one timed event graph: 8 transitions, 3 inputs, 14 places
   (one place into each transition from an input or an earlier transition, so that every counter stays
   finite whatever the holding times, plus 6 places drawn at random, 3 of them back to an ancestor,
   closing circuits), seeded; each batch member has its own markings (0-2 tokens) and holding times
   (0-2 steps; 0 on the places fed by an input), run for T = 200 steps from empty counters with the supply
   ``v_j(t) = floor(rate_j (t + 1))``. jaxctl: one ``jax.jit(jax.vmap(...))`` of
   ``simulate_counters(counter_model(teg.replace(marking=..., holding=...)), v).x`` over the batch (the
   explicit model, Kleene star included, is built inside the timed call); a second row times
   ``simulate_counters`` alone on models built beforehand. The baseline is NumPy broadcasting over the
   batch on the same explicit matrices (jaxctl's ``A`` and ``B``, ``(batch, 16, 16)`` and
   ``(batch, 16, 3)``, built once outside the timing): a Python loop over the 200 steps of
   ``X = np.minimum(np.min(A + X[:, None, :], axis=2), np.min(B + u[None, None, :], axis=2))``. As a check
   of the model itself, ``--check-sample`` members (20) are also simulated straight from the places'
   inequalities (``x_b(t) <= m + x_a(t - tau)``, the greatest solution by fixed-point iteration), in a
   loop that never forms the explicit model.

Times are medians of ``--repeats`` rounds, every row of a workload timed in turn in each round, after
compilation (ahead of time, ``jit(...).lower(...).compile()``, reported apart). "max |diff|" is the
largest absolute difference from the NumPy result (0 where both are ``+inf``); the products and the
counters are sums and minima of the same floats, so they should agree exactly.

    python benchmarks/minplus.py [--size 1000] [--batch 10000] [--steps 200] [--numpy-block 4]
        [--check-sample 20] [--skip {matmul,counters}] [--repeats 3] [--cores {1,all}] [--json]

``--cores 1`` pins the whole run to one core (see ``_common``). Measured 2026-12-18 on a 2-core
machine (quiet), median of 3 (tropical-gemm 0.4.0):

=========================================  ===============  ==============
row                                        one pinned core  both cores
=========================================  ===============  ==============
product: NumPy blocked broadcast (k = 4)   2.38 s           2.11 s
product: jaxctl ``matmul`` (jit)           0.48 s (5.0x)    0.31 s (6.8x)
product: tropical-gemm 0.4.0               0.60 s (3.9x)    0.31 s (6.7x)
counters: NumPy loop over t                4.26 s           4.17 s
counters: jaxctl model + simulate          0.57 s (7.5x)    0.34 s (12.2x)
counters: jaxctl simulate, models given    0.55 s (7.8x)    0.31 s (13.4x)
=========================================  ===============  ==============

Compilation: 0.17-0.21 s for the product, 0.45-0.74 s for the batch (model and simulation). Every
result equals NumPy's exactly (max |diff| 0), the 20 members simulated from the places too; all
counters finite (a transition behind a delayed circuit that holds no token never fires). The issue's
goal for the batch, 10x NumPy, is met on both cores (12.2x) and not on one pinned core (7.5x). Per
step the batch is 10,000 x (16 x 16 + 16 x 3) sums and minima: NumPy ~21 ms (~7 ns per entry), jaxctl
1.6-2.8 ms (0.5-0.9 ns per entry). An earlier run, before ``simulate_counters`` dropped the absorbing
rule that counter models never need, gave 4.6-5.1x.
"""

from __future__ import annotations

import sys
import time

from _common import apply_cores_option

CORES = apply_cores_option()  # before NumPy and JAX start their threads

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import benchmark_parser, describe, interleaved_medians, print_result, progress  # noqa: E402

from jaxctl.minplus import counter_model, matmul, simulate_counters, timed_event_graph  # noqa: E402

try:  # an optional baseline, not a dependency of jaxctl
    import tropical_gemm
except ImportError:  # pragma: no cover - depends on the environment
    tropical_gemm = None

N_TRANSITIONS, N_INPUTS, N_EXTRA_PLACES, MAX_HOLDING = 8, 3, 6, 2
RATES = (0.3, 0.5, 0.7)  # supply rate of each input, firings per step
EPS_FRACTION = 0.3


# --- workload 1: the product -----------------------------------------------------------------------


def random_matrix(rng: np.random.Generator, n: int) -> np.ndarray:
    """``(n, n)`` uniform in [0, 10), with ~``EPS_FRACTION`` of the entries ``+inf``."""
    M = rng.uniform(0.0, 10.0, (n, n))
    M[rng.random((n, n)) < EPS_FRACTION] = np.inf
    return M


def numpy_minplus(A: np.ndarray, B: np.ndarray, block: int) -> np.ndarray:
    """``min_k (A_ik + B_kj)`` by NumPy broadcasting, ``block`` values of ``k`` at a time (no ``-inf``)."""
    C = np.full((A.shape[0], B.shape[1]), np.inf)
    for k in range(0, A.shape[1], block):
        np.minimum(C, np.min(A[:, k : k + block, None] + B[None, k : k + block, :], axis=1), out=C)
    return C


# --- workload 2: the counter simulations -----------------------------------------------------------


def graph_structure(seed: int = 0):
    """``(upstream, downstream)`` of the places: one into each transition, then the random ones.

    Transition ``i < N_INPUTS`` is fed by input ``i``, each later one by an earlier transition: so every
    transition is reached from an input through a chain of places and its counter stays finite. Half of
    the random places run back from a transition to one of its ancestors in that chain (closing a
    circuit, whose tokens then limit the firing rate), the others between any two transitions.
    """
    rng = np.random.default_rng(seed)
    up, down, parent = [], [], {}
    for i in range(N_TRANSITIONS):
        parent[i] = None if i < N_INPUTS else int(rng.integers(0, i))
        up.append(f"u{i}" if i < N_INPUTS else parent[i])
        down.append(i)
    for k in range(N_EXTRA_PLACES):
        if k % 2 == 0:
            a = int(rng.integers(N_INPUTS, N_TRANSITIONS))
            ancestors, p = [], parent[a]
            while p is not None:
                ancestors.append(p)
                p = parent[p]
            b = int(rng.choice(ancestors))
        else:
            a, b = (int(i) for i in rng.choice(N_TRANSITIONS, 2, replace=False))
        up.append(a)
        down.append(b)
    return up, down


def variants(up, batch: int, seed: int = 1):
    """``(batch, P)`` markings (0-2 tokens) and holding times (0-2 steps; 0 where an input feeds)."""
    rng = np.random.default_rng(seed)
    P = len(up)
    marking = rng.integers(0, 3, (batch, P)).astype(np.float64)
    holding = rng.integers(0, MAX_HOLDING + 1, (batch, P))
    holding[:, [isinstance(a, str) for a in up]] = 0
    return marking, holding.astype(np.int32)


def supply(steps: int) -> np.ndarray:
    """``(steps, N_INPUTS)`` supply counters ``floor(rate (t + 1))``."""
    t = np.arange(1, steps + 1)[:, None]
    return np.floor(np.asarray(RATES[:N_INPUTS])[None, :] * t)


def numpy_counters(A: np.ndarray, B: np.ndarray, v: np.ndarray, n: int) -> np.ndarray:
    """``(batch, T, n)`` counters of ``X(t) = A X(t-1) (+) B v(t)``, broadcast over the batch."""
    X = np.zeros(A.shape[:2])
    out = np.empty((A.shape[0], v.shape[0], n))
    for t in range(v.shape[0]):
        X = np.minimum(np.min(A + X[:, None, :], axis=2), np.min(B + v[t][None, None, :], axis=2))
        out[:, t] = X[:, :n]
    return out


def direct_counters(up, down, marking, holding, v: np.ndarray) -> np.ndarray:
    """``(T, n)`` counters of one graph straight from its places, without the explicit model.

    At each step the greatest ``x(t)`` with ``x_b(t) <= m + x_a(t - tau)`` for every place (``x_a`` an
    input's supply ``v_a(t)``; counters 0 before ``t = 0``): start from ``+inf`` and apply the
    inequalities until nothing changes (Bellman-Ford: the zero-delay places have markings >= 0).
    """
    n, T = N_TRANSITIONS, v.shape[0]
    x = np.zeros((T, n))
    past = lambda t, a: 0.0 if t < 0 else x[t, a]  # noqa: E731
    for t in range(T):
        cur = np.full(n, np.inf)
        for _ in range(n + 1):
            new = np.full(n, np.inf)
            for a, b, m, h in zip(up, down, marking, holding):
                if isinstance(a, str):
                    bound = m + v[t, int(a[1:])]
                elif h == 0:
                    bound = m + cur[a]
                else:
                    bound = m + past(t - h, a)
                new[b] = min(new[b], bound)
            if np.array_equal(new, cur):
                break
            cur = new
        x[t] = cur
    return x


def max_diff(a, b) -> float:
    """Largest ``|a - b|``, 0 where both are the same infinity."""
    a, b = np.asarray(a), np.asarray(b)
    same = a == b
    return float(np.max(np.where(same, 0.0, np.abs(np.where(same, 0.0, a - b))), initial=0.0))


def compile_timed(fn, *args):
    """``(compiled, seconds)``: ``jax.jit(fn)`` compiled ahead of time for ``args``."""
    start = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    return compiled, time.perf_counter() - start


def main(argv=None) -> int:
    parser = benchmark_parser(__doc__, cores=True)
    parser.add_argument("--size", type=int, default=1000, help="n of the n x n (min,+) product")
    parser.add_argument("--batch", type=int, default=10000, help="counter simulations in the batch")
    parser.add_argument("--steps", type=int, default=200, help="time steps T of each simulation")
    parser.add_argument("--numpy-block", type=int, default=4, help="values of k per NumPy broadcast")
    parser.add_argument("--check-sample", type=int, default=20, help="members simulated from the places")
    parser.add_argument("--skip", choices=("matmul", "counters"), help="leave one workload out")
    args = parser.parse_args(argv)
    quiet = args.json
    figures: dict = {"cores": describe(CORES), "devices": len(jax.devices()), "repeats": args.repeats}
    rows = []

    if args.skip != "matmul":
        n = args.size
        rng = np.random.default_rng(0)
        A, B = random_matrix(rng, n), random_matrix(rng, n)
        Aj, Bj = jnp.asarray(A), jnp.asarray(B)
        progress(f"matmul {n} x {n}: compiling and checking", quiet)
        product, compile_s = compile_timed(matmul, Aj, Bj)
        C_ref = numpy_minplus(A, B, args.numpy_block)
        C_jax = np.asarray(product(Aj, Bj))
        fns = {
            "numpy": lambda: numpy_minplus(A, B, args.numpy_block),
            "jaxctl": lambda: product(Aj, Bj).block_until_ready(),
        }
        figures.update(
            matmul_size=n, matmul_compile_s=compile_s, matmul_jaxctl_max_abs_diff=max_diff(C_jax, C_ref)
        )
        if tropical_gemm is not None:
            C_tg = np.asarray(tropical_gemm.minplus_matmul_2d_f64(A, B))
            figures["matmul_tropical_gemm_max_abs_diff"] = max_diff(C_tg, C_ref)
            fns["tropical_gemm"] = lambda: tropical_gemm.minplus_matmul_2d_f64(A, B)
        else:
            progress("tropical_gemm is not installed (pip install tropical-gemm): its row is skipped", quiet)
        progress("matmul: timing", quiet)
        times = interleaved_medians(fns, args.repeats)
        t_np = times["numpy"]
        work = f"(min,+) product {n} x {n}"
        rows.append([work, f"NumPy blocked broadcast (k block {args.numpy_block})", t_np, "-", 1.0, 0.0])
        t, diff = times["jaxctl"], figures["matmul_jaxctl_max_abs_diff"]
        rows.append([work, "jaxctl matmul (jit)", t, compile_s, t_np / t, diff])
        if "tropical_gemm" in times:
            t, diff = times["tropical_gemm"], figures["matmul_tropical_gemm_max_abs_diff"]
            rows.append([work, "tropical_gemm minplus_matmul_2d_f64", t, "-", t_np / t, diff])
        for name, t in times.items():
            figures[f"matmul_{name}_s"] = t

    if args.skip != "counters":
        up, down = graph_structure()
        P = len(up)
        marking, holding = variants(up, args.batch)
        v = supply(args.steps)
        teg = timed_event_graph(
            [(a, b, 0, 0) for a, b in zip(up, down)], N_TRANSITIONS, N_INPUTS, max_holding=MAX_HOLDING
        )
        batch_teg = teg.replace(marking=jnp.asarray(marking), holding=jnp.asarray(holding))
        vj = jnp.asarray(v)

        def run_all(g, v):
            return jax.vmap(lambda one: simulate_counters(counter_model(one), v).x)(g)

        def run_models(models, v):
            return jax.vmap(lambda mdl: simulate_counters(mdl, v).x)(models)

        progress(f"counters: {args.batch} graphs x {args.steps} steps: compiling and checking", quiet)
        build, build_compile_s = compile_timed(jax.vmap(counter_model), batch_teg)
        models = build(batch_teg)
        full, compile_s = compile_timed(run_all, batch_teg, vj)
        sim_only, sim_compile_s = compile_timed(run_models, models, vj)
        Am, Bm = np.asarray(models.A), np.asarray(models.B)  # the baseline's matrices, built once
        x_ref = numpy_counters(Am, Bm, v, N_TRANSITIONS)
        x_full = np.asarray(full(batch_teg, vj))
        x_sim = np.asarray(sim_only(models, vj))
        sample = min(args.check_sample, args.batch)
        x_direct = np.stack([direct_counters(up, down, marking[i], holding[i], v) for i in range(sample)])
        figures.update(
            counters_batch=args.batch,
            counters_steps=args.steps,
            counters_state_size=int(Am.shape[-1]),
            counters_places=P,
            counters_all_finite=bool(np.all(np.isfinite(x_ref))),
            counters_final_mean=float(np.mean(x_ref[:, -1])),
            counters_build_compile_s=build_compile_s,
            counters_compile_s=compile_s,
            counters_sim_compile_s=sim_compile_s,
            counters_jaxctl_max_abs_diff=max_diff(x_full, x_ref),
            counters_sim_only_max_abs_diff=max_diff(x_sim, x_ref),
            counters_direct_sample=sample,
            counters_direct_max_abs_diff=max_diff(x_direct, x_ref[:sample]),
        )
        progress("counters: timing", quiet)
        times = interleaved_medians(
            {
                "numpy": lambda: numpy_counters(Am, Bm, v, N_TRANSITIONS),
                "jaxctl": lambda: full(batch_teg, vj).block_until_ready(),
                "jaxctl_sim_only": lambda: sim_only(models, vj).block_until_ready(),
            },
            args.repeats,
        )
        t_np = times["numpy"]
        work = f"{args.batch} counter sims, T = {args.steps}"
        rows.append([work, "NumPy loop over t, broadcast over the batch", t_np, "-", 1.0, 0.0])
        t, diff = times["jaxctl"], figures["counters_jaxctl_max_abs_diff"]
        rows.append([work, "jaxctl jit(vmap(counter_model + simulate))", t, compile_s, t_np / t, diff])
        t, diff = times["jaxctl_sim_only"], figures["counters_sim_only_max_abs_diff"]
        rows.append([work, "jaxctl jit(vmap(simulate)), models given", t, sim_compile_s, t_np / t, diff])
        diff = figures["counters_direct_max_abs_diff"]
        rows.append(
            [f"{sample} of them from the places", "Python loop, no explicit model", "-", "-", "-", diff]
        )
        for name, t in times.items():
            figures[f"counters_{name}_s"] = t
        figures["counters_speedup"] = t_np / times["jaxctl"]

    title = f"(min,+) kernels, float64, median of {args.repeats}, {describe(CORES)}"
    headers = ["workload", "tool", "s", "compile s", "NumPy s / row s", "max |diff| vs NumPy"]
    return print_result(args.json, figures, headers, rows, title)


if __name__ == "__main__":
    sys.exit(main())
