"""Benchmark: ``jaxctl.simulate`` over 10,000 disturbance scenarios against a python-control loop.

Workload: the demo's flexible two-mass drive under LQR (jaxctl.studies.demo), 1,000 samples of 10 ms
per scenario, each scenario its own smooth random disturbance (sampled and held over each sample, so
both tools integrate the same inputs) and initial offset; each scenario returns its final state and the
IAE of cart 2's position. jaxctl runs all scenarios as one compiled ``sweep`` of the sampled-data loop
(continuous plant, RK4 with 2 sub-steps per 10 ms sample, controller sampled every 10 ms); the baseline
simulates the same sampled-data loop, exactly discretised (ZOH plant, ``u_k = -K x_k``), with
``control.forced_response`` in a Python loop (timed on a sample, extrapolated). Both are timed after
compilation / warm-up; medians of repeats; the same run. ``--json`` prints the figures as JSON.

    python benchmarks/simulate.py [--scenarios 10000] [--baseline-sample 200] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxctl  # noqa: E402
from jaxctl._report import dumps, format_table, median_time  # noqa: E402
from jaxctl.studies import demo  # noqa: E402


def scenarios(n: int, seed: int = 0):
    """Disturbance samples ``(n, T, 1)`` and initial states ``(n, 4)`` shared by both tools."""
    keys = jax.random.split(jax.random.key(seed), n)
    t = jnp.arange(demo.STEPS) * demo.DT

    def one(key):
        kd, kx = jax.random.split(key)
        d = jax.vmap(jaxctl.signals.smooth_random(kd, 1, demo.D_MAX, demo.BANDWIDTH))(t)
        x0 = jnp.zeros(4).at[2].set(jax.random.uniform(kx, (), minval=-0.05, maxval=0.05))
        return d, x0

    d, x0 = jax.jit(jax.vmap(one))(keys)
    return np.asarray(d), np.asarray(x0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=10_000)
    parser.add_argument("--baseline-sample", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--chunk", type=int, default=10_000, help="sweep chunk size")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    import control

    plant = demo.two_mass_plant()
    K = np.asarray(jaxctl.lqr(plant.A, plant.B, jnp.diag(jnp.array([10.0, 1.0, 1e4, 10.0])), jnp.eye(1)).K)
    d, x0 = scenarios(args.scenarios)
    ctrl = jaxctl.state_feedback(K)

    def run_one(member):
        traj = jaxctl.simulate(plant, ctrl, member["x0"], None, member["d"], demo.DT, demo.STEPS, substeps=2)
        return traj.x_final, jaxctl.metrics.iae(traj.x[:, 2], demo.DT)

    batch = {"d": d, "x0": x0}

    def run_jaxctl():
        return jaxctl.sweep(run_one, batch, chunk_size=args.chunk, progress=False)

    compile_start = time.perf_counter()
    xf_jax, iae_jax = run_jaxctl()
    first_call = time.perf_counter() - compile_start
    t_jax = median_time(run_jaxctl, args.repeats)

    A, B, E = (np.asarray(m) for m in (plant.A, plant.B, plant.E))
    sysd = control.c2d(control.ss(A, np.hstack([B, E]), np.eye(4), 0), demo.DT, "zoh")
    Ad, Bd, Ed = sysd.A, sysd.B[:, :1], sysd.B[:, 1:]
    closed = control.ss(Ad - Bd @ K, Ed, np.eye(4), 0, demo.DT)
    sample = min(args.baseline_sample, args.scenarios)
    T = np.arange(demo.STEPS + 1) * demo.DT

    def baseline():
        out = []
        for i in range(sample):
            u = np.append(d[i, :, 0], 0.0)  # one extra sample so that the final state is returned
            x = control.forced_response(closed, T, U=u, X0=x0[i]).states.T
            out.append((x[-1], np.sum(np.abs(x[:-1, 2])) * demo.DT))
        return out

    ref = baseline()
    t_ref = median_time(baseline, args.repeats) * args.scenarios / sample
    deviation = max(float(np.max(np.abs(xf_jax[i] - ref[i][0]))) for i in range(sample))
    iae_rel = max(abs(float(iae_jax[i]) / ref[i][1] - 1.0) for i in range(sample))
    figures = {
        "scenarios": args.scenarios,
        "steps": demo.STEPS,
        "jaxctl_s": t_jax,
        "jaxctl_first_call_s": first_call,
        "python_control_s_extrapolated": t_ref,
        "python_control_sample": sample,
        "speedup": t_ref / t_jax,
        "max_abs_final_state_deviation": deviation,
        "max_rel_iae_deviation": iae_rel,
        "chunk_size": args.chunk,
        "devices": len(jax.devices()),
    }
    if args.json:
        print(dumps(figures))
        return 0
    rows = [
        ["jaxctl sweep(simulate)", args.scenarios, t_jax, 1e6 * t_jax / args.scenarios, 1.0],
        [
            f"python-control loop ({sample} timed)",
            args.scenarios,
            t_ref,
            1e6 * t_ref / args.scenarios,
            t_ref / t_jax,
        ],
    ]
    print(
        format_table(
            ["tool", "scenarios", "total s", "us / scenario", "speedup"],
            rows,
            f"Closed-loop simulation, {demo.STEPS} steps per scenario, float64, median of {args.repeats}",
        )
    )
    print(
        f"jaxctl first call (with compilation): {first_call:.2f} s; over the timed sample: max "
        f"|x_final difference| {deviation:.2e}, max relative IAE difference {iae_rel:.2e}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
