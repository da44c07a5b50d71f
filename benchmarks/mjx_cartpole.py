"""Benchmark: a batch of MJX cart-pole rollouts (``MJXPlant``) against C MuJoCo's ``mj_step`` in a loop.

Workload: the shipped cart-pole MJCF (``jaxctl.plants.cartpole_mjx``: semi-implicit Euler, 10 ms),
``--rollouts`` (1,024) open-loop rollouts of ``--steps`` (1,000) steps, each from its own random state
near upright under its own piecewise-constant random force (held for 10 steps); float64 throughout. Each
tool returns every state of every rollout, ``(rollouts, steps + 1, 4)``.

- baseline: a Python loop over rollouts and steps calling ``mujoco.mj_step`` (C), writing ``ctrl`` and
  reading ``qpos``/``qvel`` each step, timed on ``--baseline-sample`` rollouts and extrapolated;
- reference: ``mujoco.rollout.rollout`` (C loop over steps and rollouts, one thread), all rollouts;
- jaxctl: ``jax.jit(jax.vmap(plant.rollout))`` (one ``lax.scan`` of ``mjx.step``), all rollouts.

All tools are timed after compilation / warm-up, median of ``--repeats``, in the same run; the ratio is
the baseline's time over each tool's. Agreement: the largest state difference to the C ``mj_step`` loop
over the timed sample's trajectories. ``--json`` prints the figures as one JSON object.

    python benchmarks/mjx_cartpole.py [--rollouts 1024] [--steps 1000] [--baseline-sample 256]
                                       [--repeats 3] [--json]
"""

from __future__ import annotations

import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import benchmark_parser, median_time, print_result  # noqa: E402

from jaxctl.plants._mjx import CARTPOLE_MJCF, _import_mujoco, cartpole_mjx  # noqa: E402

_import_mujoco()  # mujoco-mjx's import notes go to stderr, keeping the --json output clean
import mujoco  # noqa: E402
import mujoco.rollout  # noqa: E402


def workload(rollouts: int, steps: int, seed: int = 0):
    """Initial states ``(rollouts, 4)`` (MuJoCo order ``p, theta, p_dot, theta_dot``) and forces
    ``(rollouts, steps, 1)`` in N, shared by all tools."""
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-1, 1, (rollouts, 4)) * np.array([0.5, 0.2, 0.5, 0.5])
    held = -(-steps // 10)
    us = np.repeat(rng.uniform(-3, 3, (rollouts, held, 1)), 10, axis=1)[:, :steps]
    return x0, us


def c_loop(m, x0, us):
    """The baseline: ``mj_step`` in a Python loop, one rollout after the other."""
    data = mujoco.MjData(m)
    n, steps = us.shape[:2]
    out = np.empty((n, steps + 1, 4))
    out[:, 0] = x0
    for i in range(n):
        mujoco.mj_resetData(m, data)
        data.qpos[:], data.qvel[:] = x0[i, :2], x0[i, 2:]
        for k in range(steps):
            data.ctrl[0] = us[i, k, 0]
            mujoco.mj_step(m, data)
            out[i, k + 1, :2] = data.qpos
            out[i, k + 1, 2:] = data.qvel
    return out


def c_rollout(m, x0, us):
    """``mujoco.rollout.rollout`` (C loop, one thread) from the full physics state of each ``x0``."""
    data = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    states = np.empty((len(x0), mujoco.mj_stateSize(m, spec)))
    for i in range(len(x0)):
        mujoco.mj_resetData(m, data)
        data.qpos[:], data.qvel[:] = x0[i, :2], x0[i, 2:]
        mujoco.mj_getState(m, data, states[i], spec)
    state, _ = mujoco.rollout.rollout(m, data, states, us)
    # full physics state = (time, qpos, qvel, act, ...): keep qpos and qvel
    return np.concatenate([x0[:, None], state[:, :, 1 : 1 + m.nq + m.nv]], axis=1)


def main(argv=None) -> int:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--rollouts", type=int, default=1024)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--baseline-sample", type=int, default=256)
    args = parser.parse_args(argv)

    x0, us = workload(args.rollouts, args.steps)
    m = mujoco.MjModel.from_xml_path(CARTPOLE_MJCF)
    sample = min(args.baseline_sample, args.rollouts)

    ref = c_loop(m, x0[:sample], us[:sample])
    t_loop = median_time(lambda: c_loop(m, x0[:sample], us[:sample]), args.repeats) * args.rollouts / sample

    xs_c = c_rollout(m, x0, us)
    t_c = median_time(lambda: c_rollout(m, x0, us), args.repeats)

    plant = cartpole_mjx()
    run = jax.jit(jax.vmap(lambda x, u: plant.rollout(x, u)))
    x0_j, us_j = jnp.asarray(x0), jnp.asarray(us)
    start = time.perf_counter()
    xs = np.asarray(run(x0_j, us_j))
    first = time.perf_counter() - start
    t_mjx = median_time(lambda: run(x0_j, us_j).block_until_ready(), args.repeats)

    dev_mjx = float(np.max(np.abs(xs[:sample] - ref)))
    dev_c = float(np.max(np.abs(xs_c[:sample] - ref)))
    per_step = 1e9 / (args.rollouts * args.steps)
    rows = [
        [f"C mj_step, Python loop ({sample} timed)", t_loop, t_loop * per_step, 1.0, 0.0, 0.0],
        ["C mujoco.rollout (1 thread)", t_c, t_c * per_step, t_loop / t_c, 0.0, dev_c],
        ["jaxctl MJXPlant jit(vmap(scan))", t_mjx, t_mjx * per_step, t_loop / t_mjx, first, dev_mjx],
    ]
    figures = {
        "rollouts": args.rollouts,
        "steps": args.steps,
        "dt": plant.dt,
        "dtype": str(plant.dtype),
        "devices": [str(d) for d in jax.devices()],
        "mujoco": mujoco.__version__,
        "jax": jax.__version__,
        "c_mj_step_loop_s_extrapolated": t_loop,
        "c_mj_step_loop_sample": sample,
        "c_rollout_s": t_c,
        "mjx_s": t_mjx,
        "mjx_first_call_s": first,
        "ratio_c_loop_over_mjx": t_loop / t_mjx,
        "ratio_c_rollout_over_mjx": t_c / t_mjx,
        "max_abs_state_deviation_mjx_vs_c_loop": dev_mjx,
        "max_abs_state_deviation_c_rollout_vs_c_loop": dev_c,
    }
    headers = ["tool", "total s", "ns / step", "speedup vs loop", "first call s", "max |dx| vs loop"]
    title = (
        f"MJX cart-pole: {args.rollouts} rollouts x {args.steps} steps (dt {plant.dt} s, float64, "
        f"{jax.devices()[0].platform}), median of {args.repeats}; "
        f"ratio C loop / MJX = {t_loop / t_mjx:.3g}"
    )
    return print_result(args.json, figures, headers, rows, title)


if __name__ == "__main__":
    sys.exit(main())
