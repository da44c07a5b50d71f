"""Benchmark: 10,000 MR-MRAC plasma-spray closed loops through jaxctl against scipy ``solve_ivp``.

Workload: :data:`jaxctl.studies.mrmrac_sweep.FULL_GRID` (5 x 5 x 5 values of gamma, sigma, lambda) x 80
disturbance scenarios (smooth random injection velocity and arc voltage of
:func:`jaxctl.studies.mrmrac_sweep.scenario_disturbance`, indices 1..80, on from ``t = 0`` so the closed
loop is smooth: a disturbance switched on at a sample time puts an O(dt) error of ~6e-5 into RK4 through
its last stage, measured, which would hide RK4's own accuracy) = 10,000 closed loops of 50 ms at 0.01 ms
(5,000 steps). Each returns its final closed-loop state, 34 numbers: plant ``y (2)``, reference model
``y_m (2)``, gains ``K (3x2)``, ``L (3x3)``, filtered gains ``K_f``, ``L_f``.

What is compared (the same run, float64):

- **scipy**: ``solve_ivp`` (RK45) on the *continuous-time* closed loop: plant (eq. 1) with ``u = sat(-K y
  + L r)`` (eq. 5), reference model (eq. 2) and gain ODEs (eqs. 10, 13), written in NumPy, one call per
  scenario. Timed on a sample of scenarios
  spread over the grid and extrapolated to all of them, at rtol 1e-3 ... 1e-9 (atol = rtol * 1e-6).
- **jaxctl RK4, continuous loop**: the same continuous closed loop (34 states; ``mrac_rates`` and
  ``PlasmaSpray.dynamics`` of the library) as a jaxctl plant, integrated by ``jaxctl.simulate`` with
  classic RK4 at 0.01 ms, all scenarios through ``jaxctl.sweep``. This is the apples-to-apples row.
- **jaxctl sampled-data loop** (what the study simulates): ``simulate(PlasmaSpray, mrac(...))``: the
  controller samples every 0.01 ms, holds ``u`` (ZOH) and integrates its ODEs with ``y`` held; it differs
  from the continuous loop by the O(dt) hold error, so its matching tolerance is looser.

Accuracy: each is measured against a tight reference (``solve_ivp`` DOP853, rtol 1e-12) on the sample,
as the worst, over the sample and the six blocks (y, y_m, K, L, K_f, L_f), of ``max |x - x_ref| / max
|x_ref|`` in the block. The baseline time quoted for a jaxctl row is that of the loosest tested rtol
that is at least as accurate ("matching rtol"). Float32 runs the continuous loop on the sample in a
subprocess with x64 off and reports finiteness and the same error.

Measured (2-core CPU shared with other jobs, December 2026; ``--cpu-devices 2 --chunks 512``):
jaxctl continuous loop 41.6 s for the 10,000 (4.2 ms each, 5.6e-11 from the reference) against 274 ms
per scenario for solve_ivp at rtol 1e-11 (1.5e-11; 2,741 s extrapolated from 8): **66x**; one CPU
device, chunk 512: 84 s, 42x (chunk 2048: 103 s). The 300x goal is not reached on this CPU. The
study's sampled-data loop (44.6 s) sits 1.9e-2 from the continuous loop (the hold error at
gamma = 40, sigma = 1e8), which solve_ivp matches at rtol 1e-3 (28 ms each): 6x. Float32: finite, but
the gains K, K_f end up to 200 % off (outputs 1.5 %), so the study refuses float32
(:func:`jaxctl.studies.mrmrac_sweep.require_float64`).

    python benchmarks/mrac.py [--scenarios 10000] [--sample 8] [--chunks 512,2048] [--cpu-devices 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

if "--cpu-devices" in sys.argv:  # before JAX creates its CPU client
    _n = sys.argv[sys.argv.index("--cpu-devices") + 1]
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={_n}"

import jax  # noqa: E402

if "--float32-worker" not in sys.argv:
    jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxctl  # noqa: E402
from jaxctl._report import dumps, format_table  # noqa: E402
from jaxctl.controllers._mrac import MRACVariables, mrac_params, mrac_rates  # noqa: E402
from jaxctl.plants import PLASMA_U_MAX, PLASMA_U_MIN  # noqa: E402
from jaxctl.studies import mrmrac as M  # noqa: E402
from jaxctl.studies import mrmrac_sweep as S  # noqa: E402

HORIZON = 50.0  # ms
STEPS = 5000
T_DIST = -float("inf")  # disturbances on from the start (see the module doc)
N_DIST = 80
BLOCKS = {"y": (0, 2), "y_m": (2, 4), "K": (4, 10), "L": (10, 19), "K_f": (19, 25), "L_f": (25, 34)}


def batch(n: int) -> dict[str, np.ndarray]:
    """The first ``n`` members of grid(FULL_GRID) x N_DIST scenarios, as (theta, scenario)."""
    g = S.FULL_GRID
    full = jaxctl.grid(gamma=g["gamma"], sigma=g["sigma"], lam=g["lam"], scenario=np.arange(1, N_DIST + 1))
    theta = S.log_theta(full["gamma"], full["sigma"], full["lam"])
    return {"theta": theta[:n], "scenario": full["scenario"][:n]}


class ClosedLoop:
    """The continuous closed loop as a jaxctl plant: state (34,), no input, disturbance d (2,)."""

    discrete, n_u, n_d, n_x, n_y = False, 0, 2, 34, 34

    def __init__(self, theta):
        self.plant, _ = M.plant_and_start()
        gamma, sigma, lam = jnp.exp(theta)
        self.params = mrac_params(M.A_M, M.B_M, gamma * jnp.asarray(M.LAMBDA_41), sigma=sigma, lam=lam)
        self.r = jnp.asarray(M.R_DES)
        self.lo, self.hi = jnp.asarray(PLASMA_U_MIN), jnp.asarray(PLASMA_U_MAX)

    @staticmethod
    def unpack(x):
        b = {k: x[i:j] for k, (i, j) in BLOCKS.items()}
        return b["y"], MRACVariables(b["y_m"], b["K"].reshape(3, 2), b["L"].reshape(3, 3),
                                     b["K_f"].reshape(3, 2), b["L_f"].reshape(3, 3))  # fmt: skip

    def dynamics(self, x, u, t, d):
        y, v = self.unpack(x)
        u = jnp.clip(-v.K @ y + v.L @ self.r, self.lo, self.hi)  # eq. (5), saturated
        dv = mrac_rates(self.params, v, y, self.r)
        return jnp.concatenate([self.plant.dynamics(y, u, t, d)] + [a.reshape(-1) for a in dv])

    def output(self, x, u, t):
        return x


def initial_state(dtype=None):
    _, y0 = M.plant_and_start()
    z, L0 = jnp.zeros(6, y0.dtype), jnp.asarray(M.L0.ravel(), y0.dtype)
    return jnp.concatenate([y0, y0, z, L0, z, L0]).astype(dtype or y0.dtype)


def _null_controller():
    return jaxctl.Controller(lambda y0, r0: (), lambda s, y, r, t: (jnp.zeros((0,), y.dtype), s))


def continuous_fn(member):
    plant, _ = M.plant_and_start()
    loop = ClosedLoop(member["theta"])
    dist = S.scenario_disturbance(plant, member["scenario"], T_DIST)
    x0 = initial_state(loop.params.A_m.dtype)
    return jaxctl.simulate(loop, _null_controller(), x0, None, dist, M.DT, STEPS).x_final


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
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=10_000)
    parser.add_argument("--sample", type=int, default=8, help="scenarios timed with solve_ivp")
    parser.add_argument("--chunks", default="512,2048", help="sweep chunk sizes tried (continuous)")
    parser.add_argument("--rtols", default="1e-3,1e-5,1e-7,1e-9,1e-11")
    parser.add_argument("--cpu-devices", type=int, default=1, help="CPU devices sweep shards over")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--float32-worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.float32_worker is not None:
        float32_worker([int(i) for i in args.float32_worker.split(",")])
        return 0
    n = args.scenarios
    b = batch(n)
    idx = np.unique(np.linspace(0, n - 1, args.sample).round().astype(int)).tolist()
    say = (lambda m: None) if args.json else (lambda m: print(m, file=sys.stderr))

    # Reference and solve_ivp at each tolerance on the sample.
    ref = np.stack([solve(b["theta"][i], b["scenario"][i], 1e-12, "DOP853") for i in idx])
    ivp = {}
    for rtol in (float(r) for r in args.rtols.split(",")):
        t0 = time.perf_counter()
        xs = np.stack([solve(b["theta"][i], b["scenario"][i], rtol) for i in idx])
        per = (time.perf_counter() - t0) / len(idx)
        ivp[rtol] = {"s_per_scenario": per, "error": error(xs, ref)}
        say(f"solve_ivp rtol {rtol:g}: {1e3 * per:.1f} ms per scenario, error {ivp[rtol]['error']:.2e}")

    def matching(err):
        ok = [r for r, v in ivp.items() if v["error"] <= err]
        return max(ok) if ok else min(ivp)

    # jaxctl: chunk sizes on the continuous loop, then the sampled-data loop at the best chunk.
    rows, figures = [], {"scenarios": n, "steps": STEPS, "dt_ms": M.DT, "sample": idx, "solve_ivp": {},
                         "jaxctl": {}, "devices": len(jax.devices())}  # fmt: skip
    runs = [("continuous loop RK4", continuous_fn, int(c)) for c in args.chunks.split(",")]
    best_chunk = None
    for name, fn, chunk in runs + [("sampled-data loop (study)", sampled_fn, None)]:
        chunk = best_chunk if chunk is None else chunk
        t0 = time.perf_counter()  # compile (and run) on one chunk: the same shapes as the timed run
        head = jax.tree.map(lambda a, c=chunk: a[:c], b)
        jaxctl.sweep(fn, head, chunk_size=chunk, progress=False)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        x = jaxctl.sweep(fn, b, chunk_size=chunk, progress=not args.json, label=f"{name} chunk {chunk}")
        t = time.perf_counter() - t0
        err = error(x[idx], ref)
        r = matching(err)
        base = ivp[r]["s_per_scenario"] * n
        key = f"{name}, chunk {chunk}"
        figures["jaxctl"][key] = {"s": t, "first_call_s": first, "error": err, "matching_rtol": r,
                                  "solve_ivp_s_extrapolated": base, "speedup": base / t}  # fmt: skip
        tight = err < min(v["error"] for v in ivp.values())  # more accurate than every tested rtol
        figures["jaxctl"][key]["more_accurate_than_all_rtols"] = bool(tight)
        rows.append(
            [
                f"jaxctl {key}",
                t,
                1e6 * t / n,
                first - t * min(chunk, n) / n,
                err,
                f"{r:g}" + (" (*)" if tight else ""),
                base,
                base / t,
            ]
        )
        if name.startswith("continuous") and (best_chunk is None or t < figures["jaxctl"][
                f"{name}, chunk {best_chunk}"]["s"]):  # fmt: skip
            best_chunk = chunk
        say(f"{key}: {t:.2f} s, error {err:.2e}")
    for rtol, v in ivp.items():
        figures["solve_ivp"][f"{rtol:g}"] = v
        rows.append(
            [
                f"scipy solve_ivp RK45 rtol {rtol:g} ({len(idx)} timed)",
                v["s_per_scenario"] * n,
                1e6 * v["s_per_scenario"],
                0.0,
                v["error"],
                f"{rtol:g}",
                v["s_per_scenario"] * n,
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
    if args.json:
        print(dumps(figures))
        return 0
    head = ["tool", "total s", "us / scenario", "compile s", "error vs ref", "matching rtol",
            "solve_ivp s (extrap.)", "speedup"]  # fmt: skip
    title = (f"MR-MRAC plasma spray: {n} closed loops x {STEPS} steps of {M.DT} ms, float64, after "
             f"compilation; error = worst block-relative final-state deviation from DOP853 rtol 1e-12 on "
             f"{len(idx)} scenarios")  # fmt: skip
    print(format_table(head, rows, title))
    if any(v["more_accurate_than_all_rtols"] for v in figures["jaxctl"].values()):
        print("(*) more accurate than solve_ivp at every tested rtol: that speedup is a lower bound")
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
