"""Benchmark: ``jaxctl.simulate`` over 10,000 disturbance scenarios against a python-control loop.

Workload: the demo's flexible two-mass drive under LQR (jaxctl.studies.demo), 1,000 samples of 10 ms
per scenario, each scenario its own smooth random disturbance (sampled and held over each sample, so
both tools integrate the same inputs) and initial offset; each scenario returns its final state and the
IAE of cart 2's position. The controller is sampled every 10 ms (``u_k = -K x_k``, held).

- baseline: the sampled-data loop exactly discretised (ZOH plant) and simulated with
  ``control.forced_response``, one call per scenario in a Python loop (timed on a sample, extrapolated);
- jaxctl, exact ZOH: the same discrete plant (``jaxctl.c2d``), all scenarios as one compiled ``sweep``;
- jaxctl, RK4: the continuous plant integrated by RK4 with 2 sub-steps per sample.

All are timed after compilation / warm-up; medians of repeats; the same run. ``--json`` prints the
figures as one JSON object.

    python benchmarks/simulate.py [--scenarios 10000] [--baseline-sample 200] [--repeats 3] [--json]
"""

from __future__ import annotations

import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import benchmark_parser, median_time, print_result  # noqa: E402

import jaxctl  # noqa: E402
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
    parser = benchmark_parser(__doc__)
    parser.add_argument("--scenarios", type=int, default=10_000)
    parser.add_argument("--baseline-sample", type=int, default=200)
    parser.add_argument("--chunk", type=int, default=512, help="sweep chunk size (512: best measured here)")
    args = parser.parse_args(argv)
    import control

    plant = demo.two_mass_plant()
    K = np.asarray(jaxctl.lqr(plant.A, plant.B, jnp.diag(jnp.array([10.0, 1.0, 1e4, 10.0])), jnp.eye(1)).K)
    ctrl = jaxctl.state_feedback(K)
    discrete = jaxctl.c2d(plant, demo.DT, "zoh")
    d, x0 = scenarios(args.scenarios)
    batch = {"d": d, "x0": x0}

    def scenario(model, substeps):
        def run_one(member):
            traj = jaxctl.simulate(
                model, ctrl, member["x0"], None, member["d"], demo.DT, demo.STEPS, substeps=substeps
            )
            return traj.x_final, jaxctl.metrics.iae(traj.x[:, 2], demo.DT)

        return run_one

    # Baseline: python-control on the exactly discretised closed loop.
    Ad, Bd, Ed = (np.asarray(m) for m in (discrete.A, discrete.B, discrete.E))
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
    rows = [
        [f"python-control loop ({sample} timed)", t_ref, 1e6 * t_ref / args.scenarios, 1.0, 0.0, 0.0, 0.0]
    ]
    figures = {
        "scenarios": args.scenarios,
        "steps": demo.STEPS,
        "chunk_size": args.chunk,
        "devices": len(jax.devices()),
        "python_control_s_extrapolated": t_ref,
        "python_control_sample": sample,
        "jaxctl": {},
    }
    for name, model, substeps in (("exact ZOH", discrete, 1), ("RK4 x2", plant, 2)):
        fn = scenario(model, substeps)

        def run_jaxctl(fn=fn):
            return jaxctl.sweep(fn, batch, chunk_size=args.chunk, progress=False)

        start = time.perf_counter()
        xf, iae = run_jaxctl()
        first = time.perf_counter() - start
        t = median_time(run_jaxctl, args.repeats)
        dev = max(float(np.max(np.abs(xf[i] - ref[i][0]))) for i in range(sample))
        rel = max(abs(float(iae[i]) / ref[i][1] - 1.0) for i in range(sample))
        figures["jaxctl"][name] = {
            "s": t,
            "first_call_s": first,
            "speedup": t_ref / t,
            "max_abs_final_state_deviation": dev,
            "max_rel_iae_deviation": rel,
        }
        rows.append(
            [f"jaxctl sweep(simulate), {name}", t, 1e6 * t / args.scenarios, t_ref / t, first, dev, rel]
        )
    headers = [
        "tool",
        "total s",
        "us / scenario",
        "speedup",
        "first call s",
        "max |dx_final|",
        "max rel dIAE",
    ]
    title = (
        f"Closed-loop simulation of {args.scenarios} scenarios x {demo.STEPS} steps, float64, "
        f"median of {args.repeats}, chunk {args.chunk}"
    )
    return print_result(args.json, figures, headers, rows, title)


if __name__ == "__main__":
    sys.exit(main())
