"""Benchmark: 10,000 MR-MRAC plasma-spray closed loops through jaxctl against scipy ``solve_ivp``.

Workload: :data:`jaxctl.studies.mrmrac.sweep.FULL_GRID` (5 x 5 x 5 values of gamma, sigma, lambda) x 80
disturbance scenarios (smooth random injection velocity and arc voltage of
:func:`jaxctl.studies.mrmrac.sweep.scenario_disturbance`, indices 1..80, on from ``t = 0`` so the closed
loop is smooth: a disturbance switched on at a sample time puts an O(dt) error of ~6e-5 into RK4 through
its last stage, measured, which would hide RK4's own accuracy) = 10,000 closed loops of 50 ms at 0.01 ms
(5,000 steps). Each returns its final closed-loop state, 34 numbers: plant ``y (2)``, reference model
``y_m (2)``, gains ``K (3x2)``, ``L (3x3)``, filtered gains ``K_f``, ``L_f``.

What is compared (the same run, float64):

- **scipy**: ``solve_ivp`` (RK45) on the *continuous-time* closed loop: plant (eq. 1) with ``u = sat(-K y
  + L r)`` (eq. 5), reference model (eq. 2) and gain ODEs (eqs. 10, 13), written in NumPy, one call per
  scenario. Timed on a sample of scenarios spread over the grid and extrapolated to all of them, at rtol
  1e-3 ... 1e-11 (atol = rtol * 1e-6), twice: before and after the jaxctl rows (the load of the shared
  machine drifts; each rtol keeps the faster, the conservative baseline).
- **jaxctl RK4, continuous loop, vmap per scenario**: the same continuous closed loop (34 states;
  ``mrac_rates`` and ``PlasmaSpray.dynamics`` of the library) as a jaxctl plant
  (:class:`mrac_loops.ClosedLoop`), integrated by ``jaxctl.simulate`` with classic RK4
  at 0.01 ms, all scenarios through ``jaxctl.sweep``.
- **jaxctl RK4, continuous loop, batch-last** (:class:`mrac_loops.BlockLoop`): the
  same closed loop, equations, RK4, step and ``simulate``, with ``b`` scenarios per jaxctl plant and
  the batch in the last (fast) axis (``mrac_rates`` evaluated batch-last), blocks through
  ``jaxctl.sweep``; the disturbances' sines with the scalar libm ``sin`` (``jnp.sin``) and with
  jaxctl's vectorisable float64 ``sin`` (``jaxctl._internal.fastmath.sin``, here ``vector_sin``, within a few
  1e-16 of ``np.sin``; :mod:`jaxctl.signals` uses it, so the vmap row has it too). Their final states
  are checked against the vmap row on all scenarios (within ~2e-13 block-relative).
- **jaxctl sampled-data loop** (what the study simulates): ``simulate(PlasmaSpray, mrac(...))``: the
  controller samples every 0.01 ms, holds ``u`` (ZOH) and integrates its ODEs with ``y`` held; it differs
  from the continuous loop by the O(dt) hold error, so its matching tolerance is looser.

Accuracy: each is measured against a tight reference (``solve_ivp`` DOP853, rtol 1e-12) on the sample,
as the worst, over the sample and the six blocks (y, y_m, K, L, K_f, L_f), of ``max |x - x_ref| / max
|x_ref|`` in the block. The baseline time quoted for a jaxctl row is that of the loosest tested rtol
that is at least as accurate ("matching rtol"). "speedup CPU s" divides process CPU time (all threads)
instead of wall time: the work ratio, less sensitive to other jobs on the cores. Float32 runs the
continuous loop on the sample in a subprocess with x64 off and reports finiteness and the same error.

Where the time goes (profiled on chunks of 128-512 scenarios x 500-1000 steps, one device): under
``vmap`` the RK4 step of the 34-state loop compiles to 75 fusions and 16 batched small matrix products
(batch-major), 1.26 us per scenario-step. Batch-last, with the products written as broadcast
multiply-adds, the step is 15 fusions and no matrix product: 160 ns per scenario-step without the
disturbance, +250 ns with its 48 sines per step (8 harmonics x 2 channels x 3 distinct RK4 stage times)
through :func:`vector_sin` and +700 ns through libm ``sin``, which XLA:CPU calls per element for float64
(~12 ns each): the disturbance costs more than the closed loop. Block sizes 80-1000 measured alike
within the noise (200 and 400 are run); ``lax.scan`` unrolling (4) was slower; XLA:CPU's preferred
vector width 512 (``--vector-width``, AVX-512 here) gave ~25 % on the batch-last rows.

Measured on a quiet 2-core CPU (December 2026, ``python benchmarks/mrac.py --cpu-devices 2``, defaults
otherwise; no other job running), 10,000 loops, all continuous rows 5.6e-11 from the reference:
solve_ivp at the matching rtol 1e-11 (1.5e-11) 229 ms per scenario (2,286 s extrapolated from 8, the
faster of its two timings). jaxctl batch-last with the vectorised ``sin``, blocks of 200: **7.09 s,
323x** wall clock (173x in CPU time: jaxctl uses both cores, solve_ivp one); blocks of 400: 7.40 s,
309x; batch-last with libm ``sin``: 21.4 s, 107x; vmap per scenario (the library's plant and signals,
which use the vectorised ``sin``): 23.1 s, 99x; the batch-last rows agree with the vmap row within
2.4e-13 on all 10,000. The study's sampled-data loop (43.0 s, vmap) sits 1.9e-2 from the continuous
loop (the hold error at gamma = 40, sigma = 1e8), which solve_ivp matches at rtol 1e-3: 11x. Under
load (load average 5-8, other jobs sharing the cores) the same command gave 304x, 527x and 134x for the
batch-last row (solve_ivp itself then took 280-968 ms per scenario): quote the quiet run. A second quiet
run with ``--repeats 3`` (median of three timed sweeps per row): solve_ivp 266 ms per scenario; blocks of
200: 7.67 s, **347x** (191x in CPU time); blocks of 400: 8.92 s, 298x; vmap per scenario 32.7 s, 82x;
sampled-data loop 44.7 s, 8.7x. Float32:
finite, but the gains K, K_f end up to 200 % off (outputs 1.5 %), so the study refuses float32
(:func:`jaxctl.studies.mrmrac.require_float64`).

    python benchmarks/mrac.py [--scenarios 10000] [--sample 8] [--chunks 512] [--blocks 200,400]
        [--cpu-devices 2] [--vector-width 512] [--repeats 1] [--json]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import subprocess
import sys
import time

from _common import early_option

_n = early_option("--cpu-devices", "")  # before JAX creates its CPU client
if _n:
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={_n}"
_w = early_option("--vector-width", "512")
if _w != "0":  # XLA:CPU vectorises for 256 bits by default; 512 uses AVX-512 where there is one
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_cpu_prefer_vector_width={_w}"

import jax  # noqa: E402

if "--float32-worker" not in sys.argv:
    jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import benchmark_parser, print_result, progress  # noqa: E402
from mrac_loops import (  # noqa: E402
    BLOCKS,
    BlockLoop,
    block_final_states,
    blocks,
    continuous_final_state,
    initial_state,
)

import jaxctl  # noqa: E402
from jaxctl._internal.fastmath import sin as vector_sin  # noqa: E402
from jaxctl.plants import PLASMA_U_MAX, PLASMA_U_MIN  # noqa: E402
from jaxctl.studies import mrmrac as M  # noqa: E402
from jaxctl.studies.mrmrac import sweep as S  # noqa: E402

HORIZON = 50.0  # ms
STEPS = 5000
T_DIST = -float("inf")  # disturbances on from the start (see the module doc)
N_DIST = 80


def batch(n: int) -> dict[str, np.ndarray]:
    """The first ``n`` members of grid(FULL_GRID) x N_DIST scenarios, as (theta, scenario)."""
    g = S.FULL_GRID
    full = jaxctl.grid(gamma=g["gamma"], sigma=g["sigma"], lam=g["lam"], scenario=np.arange(1, N_DIST + 1))
    theta = S.log_theta(full["gamma"], full["sigma"], full["lam"])
    return {"theta": theta[:n], "scenario": full["scenario"][:n]}


continuous_fn = functools.partial(continuous_final_state, steps=STEPS, t_dist=T_DIST)
# module-level functions: sweep caches one compilation per function
block_fn = functools.partial(block_final_states, steps=STEPS, t_dist=T_DIST, sin_fn=vector_sin)
block_fn_libm_sin = functools.partial(block_final_states, steps=STEPS, t_dist=T_DIST, sin_fn=jnp.sin)


def sampled_fn(member):
    plant, y0 = M.plant_and_start()
    gamma, sigma, lam = jnp.exp(member["theta"])
    dist = S.scenario_disturbance(plant, member["scenario"], T_DIST)
    traj = M.closed_loop(plant, y0, gamma * jnp.asarray(M.LAMBDA_41), sigma, lam,
                         jaxctl.signals.constant(M.R_DES), dist, STEPS)  # fmt: skip
    c = jax.tree.map(lambda a: a[-1], traj.controller_state)
    return jnp.concatenate([traj.x_final, c.y_m] + [a.reshape(-1) for a in (c.K, c.L, c.K_f, c.L_f)])


def numpy_problem(theta, scenario):
    """The continuous closed loop in NumPy for ``solve_ivp``: ``(rhs(t, x), x0)``."""
    plant, y0 = M.plant_and_start()
    A, B = np.asarray(plant.A), np.asarray(plant.B)
    ybar, ubar = np.asarray(plant.y_nominal), np.asarray(plant.u_nominal)
    gamma, sigma, lam = np.exp(theta)
    Lam = np.diag(gamma * M.LAMBDA_41)
    Bm, Am, P, r = M.B_M, M.A_M, np.eye(2), M.R_DES  # P~ = I (eq. 7, Q = I)
    lo, hi = np.asarray(PLASMA_U_MIN), np.asarray(PLASMA_U_MAX)
    s_inj, s_arc = M.INJECTION_SENSITIVITY, M.ARC_SENSITIVITY
    if scenario == 0:

        def dy_dist(t):
            return s_inj * (M.INJECTION_STEP if t >= T_DIST else 0.0)
    else:
        key = jax.random.fold_in(jax.random.key(0), int(scenario))
        sig = jaxctl.signals.smooth_random(key, 2, jnp.array([S.RANDOM_INJECTION, S.RANDOM_ARC]),
                                           S.RANDOM_BANDWIDTH, start=T_DIST)  # fmt: skip
        amp, freq, ph = (np.asarray(a) for a in (sig.amplitude, sig.frequency, sig.phase))

        def dy_dist(t):
            if t < T_DIST:
                return np.zeros(2)
            w = np.sum(amp * np.sin(freq * t + ph), axis=0)
            return s_inj * w[0] + s_arc * w[1]

    def rhs(t, x):
        y, ym = x[0:2], x[2:4]
        K, L = x[4:10].reshape(3, 2), x[10:19].reshape(3, 3)
        Kf, Lf = x[19:25].reshape(3, 2), x[25:34].reshape(3, 3)
        u = np.clip(-K @ y + L @ r, lo, hi)
        dy = A @ (y - ybar) + B @ (u - ubar) - A @ dy_dist(t)
        w = Bm.T @ (P @ (y - ym))
        dK = Lam @ (np.outer(w, y) - sigma * (K - Kf))
        dL = Lam @ (-np.outer(w, r) - sigma * (L - Lf))
        return np.concatenate([dy, Am @ ym + Bm @ r, dK.ravel(), dL.ravel(),
                               (lam * (K - Kf)).ravel(), (lam * (L - Lf)).ravel()])  # fmt: skip

    return rhs, np.asarray(initial_state())


def solve(theta, scenario, rtol, method="RK45"):
    from scipy.integrate import solve_ivp

    rhs, x = numpy_problem(theta, scenario)
    pieces = ((0.0, T_DIST), (T_DIST, HORIZON)) if 0.0 < T_DIST < HORIZON else ((0.0, HORIZON),)
    for t0, t1 in pieces:  # split at a disturbance's switch-on, if any
        sol = solve_ivp(rhs, (t0, t1), x, method=method, rtol=rtol, atol=rtol * 1e-6)
        x = sol.y[:, -1]
    return x


def error(x, ref):
    """Worst block-relative deviation ``max_block max|x - ref| / max|ref|`` over a sample ``(S, 34)``."""
    x, ref = np.atleast_2d(x), np.atleast_2d(ref)
    worst = 0.0
    for i, j in BLOCKS.values():
        scale = np.maximum(np.max(np.abs(ref[:, i:j]), axis=1), 1e-300)
        worst = max(worst, float(np.max(np.max(np.abs(x[:, i:j] - ref[:, i:j]), axis=1) / scale)))
    return worst if np.all(np.isfinite(x)) else float("inf")


def block_errors(x, ref):
    """Per-block worst relative deviation (see :func:`error`)."""
    scale = {k: np.maximum(np.max(np.abs(ref[:, i:j]), axis=1), 1e-300) for k, (i, j) in BLOCKS.items()}
    return {k: float(np.max(np.max(np.abs(x[:, i:j] - ref[:, i:j]), axis=1) / scale[k]))
            for k, (i, j) in BLOCKS.items()}  # fmt: skip


def float32_worker(idx: list[int]) -> None:
    """Runs with x64 off: the continuous loop on the sample in float32; prints JSON final states."""
    b = batch(max(idx) + 1)
    sub = {"theta": b["theta"][idx].astype(np.float32), "scenario": b["scenario"][idx]}
    out = np.asarray(jax.jit(jax.vmap(continuous_fn))(sub))
    print(json.dumps({"dtype": str(out.dtype), "x": out.astype(float).tolist()}))


def main(argv=None) -> int:
    parser = benchmark_parser(__doc__, repeats=1, repeats_help="timed runs of each jaxctl row (median)")
    parser.add_argument("--scenarios", type=int, default=10_000)
    parser.add_argument("--sample", type=int, default=8, help="scenarios timed with solve_ivp")
    parser.add_argument("--chunks", default="512", help="sweep chunk sizes tried (continuous, vmap)")
    parser.add_argument("--blocks", default="200,400", help="scenarios per block tried (batch-last rows)")
    parser.add_argument("--rtols", default="1e-3,1e-5,1e-7,1e-9,1e-11")
    parser.add_argument("--cpu-devices", type=int, default=1, help="CPU devices sweep shards over")
    parser.add_argument("--vector-width", type=int, default=512, help="XLA:CPU preferred vector width (bits)")
    parser.add_argument("--float32-worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.float32_worker is not None:
        float32_worker([int(i) for i in args.float32_worker.split(",")])
        return 0
    n = args.scenarios
    b = batch(n)
    idx = np.unique(np.linspace(0, n - 1, args.sample).round().astype(int)).tolist()
    say = functools.partial(progress, quiet=args.json)  # progress on stderr, silent with --json

    # Reference and solve_ivp at each tolerance on the sample.
    ref = np.stack([solve(b["theta"][i], b["scenario"][i], 1e-12, "DOP853") for i in idx])
    ivp = {}

    def time_solve_ivp():  # run twice, before and after the jaxctl rows (the machine's load drifts)
        for rtol in (float(r) for r in args.rtols.split(",")):
            t0, c0 = time.perf_counter(), time.process_time()
            xs = np.stack([solve(b["theta"][i], b["scenario"][i], rtol) for i in idx])
            per, cpu = (time.perf_counter() - t0) / len(idx), (time.process_time() - c0) / len(idx)
            v = ivp.setdefault(rtol, {"s_per_scenario_runs": [], "cpu_s_per_scenario_runs": [],
                                      "error": error(xs, ref)})  # fmt: skip
            v["s_per_scenario_runs"].append(per)
            v["cpu_s_per_scenario_runs"].append(cpu)
            v["s_per_scenario"] = min(v["s_per_scenario_runs"])  # the faster: a conservative baseline
            v["cpu_s_per_scenario"] = min(v["cpu_s_per_scenario_runs"])
            say(f"solve_ivp rtol {rtol:g}: {1e3 * per:.1f} ms per scenario, error {v['error']:.2e}")

    time_solve_ivp()

    def matching(err):
        ok = [r for r, v in ivp.items() if v["error"] <= err]
        return max(ok) if ok else min(ivp)

    # jaxctl: the continuous loop per scenario (vmap) at each chunk size and batch-last in blocks (libm sin
    # at the first block size, the vectorised sin at each), then the sampled-data loop at the best chunk.
    rows, figures = [], {"scenarios": n, "steps": STEPS, "dt_ms": M.DT, "sample": idx, "solve_ivp": {},
                         "jaxctl": {}, "devices": len(jax.devices())}  # fmt: skip
    figures["xla_flags"] = os.environ.get("XLA_FLAGS", "")
    if 0 in b["scenario"]:
        raise ValueError("the batch-last rows take random scenarios only (index >= 1)")
    sample_loop = BlockLoop(b["theta"][idx], b["scenario"][idx], T_DIST)  # the sines' arguments
    freq, phase = np.asarray(sample_loop.freq), np.asarray(sample_loop.phase)
    arg = np.stack([freq * t + phase for t in np.linspace(0.0, HORIZON, 1001)])
    sin_dev = float(np.max(np.abs(np.asarray(jax.jit(vector_sin)(arg)) - np.sin(arg)) / np.spacing(1.0)))
    figures["vector_sin_max_deviation_eps"] = sin_dev  # max |vector_sin - np.sin| / 2.2e-16 on the sample
    if sin_dev > 2:
        raise AssertionError(f"vector_sin deviates from np.sin by {sin_dev} eps")
    n_dev = len(jax.devices())
    sizes = [int(c) for c in args.blocks.split(",")] if args.blocks else []
    runs = [
        ("continuous loop RK4, vmap per scenario", continuous_fn, int(c), None)
        for c in args.chunks.split(",")
    ]
    runs += (
        [("continuous loop RK4, batch-last, libm sin", block_fn_libm_sin, n_dev, sizes[0])] if sizes else []
    )
    runs += [("continuous loop RK4, batch-last, vectorised sin", block_fn, n_dev, size) for size in sizes]
    best_chunk, finals = None, {}
    for name, fn, chunk, size in runs + [("sampled-data loop (study)", sampled_fn, None, None)]:
        chunk = best_chunk if chunk is None else chunk
        data = b if size is None else blocks(b, size)  # size: scenarios per block, chunk: blocks per call
        t0 = time.perf_counter()  # compile (and run) on one chunk: the same shapes as the timed run
        head = jax.tree.map(lambda a, c=chunk: a[:c], data)
        jaxctl.sweep(fn, head, chunk_size=chunk, progress=False)
        first = time.perf_counter() - t0
        key = f"{name}, chunk {chunk}" if size is None else f"{name}, blocks of {size}"
        walls, cpus = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            x = jaxctl.sweep(fn, data, chunk_size=chunk, progress=not args.json, label=key)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        t, cpu = float(np.median(walls)), float(np.median(cpus))
        x = x.reshape(-1, 34)[:n]
        finals[key] = x
        per_call = min(chunk, n) if size is None else min(chunk * size, n)
        figures["jaxctl"][key] = {"s": t, "cpu_s": cpu, "s_runs": walls, "first_call_s": first,
                                  "compile_s": first - t * per_call / n,
                                  "error": error(x[idx], ref)}  # fmt: skip
        per = next((v for k, v in finals.items() if k.startswith("continuous loop RK4, vmap")), None)
        if size is not None and per is not None:  # agreement with the per-scenario loop, all n final states
            figures["jaxctl"][key]["max_deviation_from_vmap_row"] = error(x, per)
        if size is None and name.startswith("continuous") and (best_chunk is None or t < figures["jaxctl"][
                f"{name}, chunk {best_chunk}"]["s"]):  # fmt: skip
            best_chunk = chunk
        say(f"{key}: {t:.2f} s, error {figures['jaxctl'][key]['error']:.2e}")
    time_solve_ivp()
    for key, v in figures["jaxctl"].items():
        r = matching(v["error"])
        base = ivp[r]["s_per_scenario"] * n
        tight = v["error"] < min(w["error"] for w in ivp.values())  # more accurate than every tested rtol
        cpu_base = ivp[r]["cpu_s_per_scenario"] * n
        v.update(matching_rtol=r, solve_ivp_s_extrapolated=base, speedup=base / v["s"],
                 speedup_cpu_time=cpu_base / v["cpu_s"],
                 more_accurate_than_all_rtols=bool(tight))  # fmt: skip
        rows.append([f"jaxctl {key}", v["s"], v["cpu_s"], v["compile_s"], v["error"],
                     f"{r:g}" + (" (*)" if tight else ""), base, base / v["s"],
                     cpu_base / v["cpu_s"]])  # fmt: skip
    for rtol, v in ivp.items():
        figures["solve_ivp"][f"{rtol:g}"] = v
        rows.append(
            [
                f"scipy solve_ivp RK45 rtol {rtol:g} ({len(idx)} timed, faster of 2 runs)",
                v["s_per_scenario"] * n,
                v["cpu_s_per_scenario"] * n,
                0.0,
                v["error"],
                f"{rtol:g}",
                v["s_per_scenario"] * n,
                1.0,
                1.0,
            ]
        )

    # float32: the continuous loop on the sample with x64 off.
    cmd = [sys.executable, os.path.abspath(__file__), "--scenarios", str(n),
           "--float32-worker", ",".join(map(str, idx))]  # fmt: skip
    env = dict(os.environ, JAX_ENABLE_X64="0")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode == 0:
        w = json.loads(proc.stdout.strip().splitlines()[-1])
        x32 = np.asarray(w["x"])
        figures["float32"] = {"dtype": w["dtype"], "finite": bool(np.all(np.isfinite(x32))),
                              "error": error(x32, ref), "block_errors": block_errors(x32, ref)}  # fmt: skip
    else:
        figures["float32"] = {"failed": proc.stderr[-2000:]}
    best = min((v for k, v in figures["jaxctl"].items() if k.startswith("continuous")), key=lambda v: v["s"])
    figures["best_speedup_continuous"] = best["speedup"]
    head = ["tool", "total s", "CPU s", "compile s", "error vs ref", "matching rtol",
            "solve_ivp s (extrap.)", "speedup", "speedup CPU s"]  # fmt: skip
    title = (f"MR-MRAC plasma spray: {n} closed loops x {STEPS} steps of {M.DT} ms, float64, after "
             f"compilation; error = worst block-relative final-state deviation from DOP853 rtol 1e-12 on "
             f"{len(idx)} scenarios")  # fmt: skip
    print_result(args.json, figures, head, rows, title)
    if args.json:
        return 0
    if any(v["more_accurate_than_all_rtols"] for v in figures["jaxctl"].values()):
        print("(*) more accurate than solve_ivp at every tested rtol: that speedup is a lower bound")
    for key, v in figures["jaxctl"].items():
        if "max_deviation_from_vmap_row" in v:
            print(f"{key}: final states within {v['max_deviation_from_vmap_row']:.2g} (block-relative) of "
                  f"the vmap-per-scenario row on all {n} scenarios")  # fmt: skip
    print(f"vector_sin: within {figures['vector_sin_max_deviation_eps']:.3g} x 2.2e-16 of np.sin on the "
          "sample's arguments")  # fmt: skip
    f32 = figures["float32"]
    print(
        f"\nfloat32 (continuous loop, {len(idx)} scenarios): "
        + (
            f"finite={f32['finite']}, error {f32['error']:.3g}, per block "
            + ", ".join(f"{k} {v:.2g}" for k, v in f32["block_errors"].items())
            if "error" in f32
            else "failed"
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
