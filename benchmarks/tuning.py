"""Benchmark: jaxctl's particle swarm against pyswarms' GlobalBestPSO, and time to a target cost.

Part 1, the same swarm on both sides: 40 particles, 100 generations (101 evaluations of the swarm,
4,040 cost evaluations per run), inertia 0.7, c1 = c2 = 1.5, each velocity coordinate clamped to
0.2 of the box width, reflection at the walls, float64, ``--seeds`` runs. The problems: study H's
closed-loop cost (:func:`jaxctl.studies.pso_lqr.closed_loop_cost`: an LQR-controlled nonlinear
cart-pole simulated from 6 initial angles over ``--horizon`` s, ``theta`` in the 5-d box of
``LOG_LOWER``, ``LOG_UPPER``), Rastrigin (d = 10, [-5.12, 5.12]) and Rosenbrock (d = 10, [-5, 10]).

- jaxctl: :func:`jaxctl.tuning.pso`, the whole run one compiled program (a ``vmap`` over the swarm
  each generation, the generations in one ``lax.scan``). Two rows: one jitted call per seed (time:
  the median over the seeds) and all seeds in one ``jax.vmap`` over keys (time: the call / seeds).
  Compile time (``jit(...).lower(...).compile()``) is excluded from both and reported on its own.
- pyswarms 1.3.0 ``GlobalBestPSO`` (``bh_strategy="reflective"``, ``vh_strategy="unmodified"``,
  per-coordinate ``velocity_clamp``), ``optimize(f, iters=generations + 1)``: pyswarms evaluates
  the swarm before each move, so ``iters = generations + 1`` evaluates as many points as jaxctl.
  Its objective gets the swarm ``(particles, d)``. Closed loop: the same JAX simulation, compiled
  once (``jax.jit(cost)``) and called particle by particle (the main row; the compile is done before
  timing); a second row calls ``jax.jit(jax.vmap(cost))`` once per generation (pyswarms driving the
  batched simulation). Rastrigin, Rosenbrock: NumPy, the whole swarm at once. Non-finite costs count
  as ``+inf`` on both sides. Each pyswarms run starts from jaxctl's initial positions for the same
  seed (``init_pos``, :func:`initial_positions`); its initial velocities and its random factors come
  from ``np.random.seed(seed index)``. Differences that remain: pyswarms reflects a particle until
  it is inside the box and keeps its velocity; jaxctl reflects once (then clips) and reverses the
  velocity component; the random streams differ. Without pyswarms its rows are skipped (a note).
- A NumPy baseline of the closed loop, written without JAX (:func:`numpy_closed_loop_cost`: SciPy's
  ``solve_continuous_are`` on a hand-derived linearisation, a NumPy RK4 loop over time with the 6
  initial states as one ``(6, 4)`` array; the same sampling, substeps, saturation and cost as the
  study's, to rounding: ``tests/benchmarks/test_bench_tuning.py`` checks it against the JAX cost).
  Its rows: pyswarms calling it particle by particle (slow: on the first ``--numpy-seeds`` seeds
  only, 2 by default), and one evaluation alone (:func:`time_numpy_evaluations`: the mean over the
  first seed's initial swarm), printed next to each PSO row's s/run / evaluations per run.

Part 2, time to a target on the closed-loop cost, one budget of cost evaluations (PSO's,
``particles * (generations + 1)``; a gradient step counts as one) and the first seed's key: PSO (the
run of part 1), :func:`jaxctl.tuning.gradient_tune` (from Bryson's rule, ``steps`` = the budget,
adam 0.05, clipped to the box) and :func:`jaxctl.tuning.hybrid` (its defaults for starts and
learning rate, ``generations // 2`` PSO generations, the gradient steps that fill the budget). The
target is ``1 + --target-rel`` times the best cost any of the three found; "evaluations to target"
is read from ``TuningResult.history`` (:func:`evaluation_counts`), the seconds to target prorate
each phase's measured wall time over its entries (:func:`seconds_to_target`; the hybrid's PSO phase
is timed on its own with the same key).

    python benchmarks/tuning.py [--seeds 10] [--particles 40] [--generations 100] [--horizon 5.0]
        [--problems closed-loop rastrigin rosenbrock target] [--numpy-seeds 2] [--target-rel 0.01]
        [--repeats 1] [--cores {1,all}] [--json]

Measured figures: ``benchmarks/README.md``, "Tuning (``tuning.py``)".
"""

from __future__ import annotations

import atexit
import functools
import os
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Any

from _common import apply_cores_option

CORES = apply_cores_option()  # before NumPy and JAX start their threads

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import benchmark_parser, describe, format_table, print_result, progress  # noqa: E402

from jaxctl.studies.pso_lqr import (  # noqa: E402
    FORCE_LIMIT,
    INITIAL_ANGLES,
    LOG_LOWER,
    LOG_UPPER,
    Q_PERF,
    R_PERF,
    bryson_theta,
    closed_loop_cost,
)
from jaxctl.tuning import gradient_tune, hybrid, pso  # noqa: E402

PROBLEMS = ("closed-loop", "rastrigin", "rosenbrock", "target")
INERTIA, C1, C2, MAX_VELOCITY = 0.7, 1.5, 1.5, 0.2
DIM = 10
GRADIENT_RATE = 0.05
PYSWARMS_VERSION = "1.3.0"


# --- problems -----------------------------------------------------------------------------------


def rastrigin(x, xp=jnp):
    """Rastrigin over the last axis (``xp``: ``jnp`` or ``np``); minimum 0 at 0."""
    return 10.0 * x.shape[-1] + xp.sum(x**2 - 10.0 * xp.cos(2.0 * np.pi * x), axis=-1)


def rosenbrock(x, xp=jnp):
    """Rosenbrock over the last axis; minimum 0 at 1."""
    a, b = x[..., :-1], x[..., 1:]
    return xp.sum(100.0 * (b - a**2) ** 2 + (1.0 - a) ** 2, axis=-1)


@dataclass(frozen=True)
class Problem:
    """A box problem: ``cost (d,) -> ()`` (JAX), the box, and pyswarms' swarm objective if NumPy."""

    name: str
    cost: Any
    lower: np.ndarray
    upper: np.ndarray
    numpy_cost: Any = None  # (particles, d) -> (particles,); None: the JAX cost per particle
    numpy_particle_cost: Any = None  # (d,) -> (), NumPy, one point (the closed loop's baseline)


def problem(name: str, horizon_s: float = 5.0) -> Problem:
    """The benchmark's problem ``name`` (``"closed-loop"``, ``"rastrigin"``, ``"rosenbrock"``)."""
    if name == "closed-loop":
        lo, hi = np.asarray(LOG_LOWER), np.asarray(LOG_UPPER)
        numpy_one = functools.partial(numpy_closed_loop_cost, horizon_s=horizon_s)
        return Problem(name, closed_loop_cost(horizon_s), lo, hi, numpy_particle_cost=numpy_one)
    if name == "rastrigin":
        lo, hi = np.full(DIM, -5.12), np.full(DIM, 5.12)
        return Problem(name, rastrigin, lo, hi, functools.partial(rastrigin, xp=np))
    if name == "rosenbrock":
        lo, hi = np.full(DIM, -5.0), np.full(DIM, 10.0)
        return Problem(name, rosenbrock, lo, hi, functools.partial(rosenbrock, xp=np))
    raise ValueError(f"unknown problem {name!r}")


# --- the closed-loop cost in NumPy (the baseline, written without JAX) ---------------------------

#: The cart-pole's parameters, ``jaxctl.plants.CartPole``'s defaults: cart and pole mass (kg), half
#: the pole length (m), gravity (m/s^2).
CART_M, POLE_M, HALF_LENGTH, GRAVITY = 1.0, 0.1, 0.5, 9.8


def cartpole_linearisation() -> tuple[np.ndarray, np.ndarray]:
    """``A (4, 4)``, ``B (4, 1)`` of the cart-pole at the upright equilibrium, by hand.

    With ``T = M + m`` and ``lam = l (4/3 - m / T)``, at ``theta = theta_dot = F = 0``:
    ``theta_acc = (g theta - F / T) / lam`` and ``p_acc = F / T - m l theta_acc / T``.
    """
    total = CART_M + POLE_M
    lam = HALF_LENGTH * (4.0 / 3.0 - POLE_M / total)
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[3, 2] = GRAVITY / lam
    A[1, 2] = -POLE_M * HALF_LENGTH * GRAVITY / (total * lam)
    B = np.zeros((4, 1))
    B[3, 0] = -1.0 / (total * lam)
    B[1, 0] = 1.0 / total + POLE_M * HALF_LENGTH / (total**2 * lam)
    return A, B


def numpy_lqr_gain(theta) -> np.ndarray:
    """LQR gain ``K (4,)`` (``u = -K x``) for ``theta = log10(diag Q, R)``: SciPy's CARE solution."""
    from scipy.linalg import solve_continuous_are

    w = 10.0 ** np.asarray(theta, float)
    A, B = cartpole_linearisation()
    R = np.diag(w[4:])
    P = solve_continuous_are(A, B, np.diag(w[:4]), R)
    return np.linalg.solve(R, B.T @ P)[0]


def numpy_cartpole_dynamics(x: np.ndarray, force: np.ndarray) -> np.ndarray:
    """``dx/dt (n, 4)`` of the nonlinear cart-pole for states ``x (n, 4)`` and forces ``(n,)``."""
    total = CART_M + POLE_M
    ml = POLE_M * HALF_LENGTH
    th, th_dot = x[:, 2], x[:, 3]
    s, c = np.sin(th), np.cos(th)
    tmp = (force + ml * th_dot**2 * s) / total
    th_acc = (GRAVITY * s - c * tmp) / (HALF_LENGTH * (4.0 / 3.0 - POLE_M * c**2 / total))
    p_acc = tmp - ml * th_acc * c / total
    return np.stack([x[:, 1], p_acc, th_dot, th_acc], axis=1)


def numpy_closed_loop_cost(
    theta, horizon_s: float = 5.0, dt: float = 0.02, substeps: int = 2, angles=INITIAL_ANGLES
) -> float:
    """Study H's closed-loop cost at ``theta (5,)`` in NumPy and SciPy (no JAX), one point.

    The gain of :func:`numpy_lqr_gain`; the loop from each initial angle (cart at rest at 0; all
    ``len(angles)`` states advanced together, ``(n, 4)``): at ``t_k = k dt``, ``k < horizon_s / dt``,
    ``u_k = clip(-K x_k, +-FORCE_LIMIT)``, held while ``substeps`` classic RK4 steps take ``x_k`` to
    ``x_{k+1}``; the cost is the mean over the initial states of
    ``dt sum_k ((1 + t_k) x_k' diag(Q_PERF) x_k + R_PERF u_k^2)``. A loop that leaves the floats
    gives ``inf`` or ``nan``, a failed Riccati solve ``nan``.
    """
    try:
        K = numpy_lqr_gain(theta)
    except (np.linalg.LinAlgError, ValueError):
        return float("nan")
    steps = int(round(horizon_s / dt))
    h = dt / substeps
    q = np.asarray(Q_PERF)
    x = np.zeros((len(angles), 4))
    x[:, 2] = angles
    total = np.zeros(len(angles))
    f = numpy_cartpole_dynamics
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps):
            u = np.minimum(np.maximum(-(x @ K), -FORCE_LIMIT), FORCE_LIMIT)
            total += (1.0 + k * dt) * np.sum(q * x**2, axis=1) + R_PERF * u**2
            for _ in range(substeps):
                k1 = f(x, u)
                k2 = f(x + h / 2 * k1, u)
                k3 = f(x + h / 2 * k2, u)
                k4 = f(x + h * k3, u)
                x = x + h * ((k1 + 2 * k2 + 2 * k3 + k4) / 6)
        return float(np.mean(dt * total))


def time_numpy_evaluations(prob: Problem, key, particles: int) -> dict[str, Any]:
    """Wall time of ``prob.numpy_particle_cost`` at each point of jaxctl's initial swarm for ``key``.

    Returns ``{"evaluations", "s_per_evaluation"}`` (the total over the points / their number).
    """
    points = initial_positions(key, prob.lower, prob.upper, particles)
    start = time.perf_counter()
    for x in points:
        prob.numpy_particle_cost(x)
    return {"evaluations": len(points), "s_per_evaluation": (time.perf_counter() - start) / len(points)}


def seed_keys(seeds: int) -> jax.Array:
    """The runs' keys: ``jax.random.split(jax.random.key(0), seeds)`` (seed ``i`` is ``keys[i]``)."""
    return jax.random.split(jax.random.key(0), seeds)


def initial_positions(key, lower, upper, particles: int) -> np.ndarray:
    """jaxctl :func:`pso`'s initial swarm for ``key`` (``(particles, d)``), for pyswarms' ``init_pos``.

    It mirrors ``jaxctl.tuning._pso``: the first of three subkeys, uniform in the box.
    """
    lo, hi = jnp.asarray(lower), jnp.asarray(upper)
    k_x = jax.random.split(key, 3)[0]
    return np.asarray(lo + (hi - lo) * jax.random.uniform(k_x, (particles, lo.shape[0]), lo.dtype))


def _finite(c) -> np.ndarray:
    c = np.asarray(c, float)
    return np.where(np.isfinite(c), c, np.inf)


# --- jaxctl -------------------------------------------------------------------------------------


def run_jaxctl(prob: Problem, keys, particles: int, generations: int, repeats: int = 1, quiet=True):
    """jaxctl :func:`pso` on ``prob``, one jitted call per key and all keys in one ``vmap``.

    Returns a dict: ``best_f (seeds,)``, ``best_x (seeds, d)``, ``history (seeds, generations)`` (of
    the per-seed calls), ``evaluations`` per run, ``s_per_run`` (median over seeds and ``repeats``
    rounds), ``s_per_run_vmap`` (median over rounds of the vmap call, divided by the seeds),
    ``compile_s``, ``compile_vmap_s``, ``vmap_max_abs_diff`` (of ``best_f``, vmap vs per seed).
    """
    lo, hi = jnp.asarray(prob.lower), jnp.asarray(prob.upper)

    def one(key):
        return pso(prob.cost, lo, hi, key=key, particles=particles, generations=generations,
                   inertia=INERTIA, c1=C1, c2=C2, max_velocity=MAX_VELOCITY)  # fmt: skip

    progress(f"{prob.name}: jaxctl compiles", quiet)
    start = time.perf_counter()
    one_c = jax.jit(one).lower(keys[0]).compile()
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    many_c = jax.jit(jax.vmap(one)).lower(keys).compile()
    compile_vmap_s = time.perf_counter() - start
    times, vmap_times, results, seed_s = [], [], [], []
    for r in range(repeats):
        progress(f"{prob.name}: jaxctl round {r + 1}/{repeats}, {len(keys)} seeds", quiet)
        for key in keys:
            start = time.perf_counter()
            res = jax.block_until_ready(one_c(key))
            times.append(time.perf_counter() - start)
            if r == 0:
                results.append(res)
                seed_s.append(times[-1])
        start = time.perf_counter()
        many = jax.block_until_ready(many_c(keys))
        vmap_times.append(time.perf_counter() - start)
    best_f = np.array([float(res.best_f) for res in results])
    return {
        "best_f": best_f,
        "best_x": np.stack([np.asarray(res.best_x) for res in results]),
        "history": np.stack([np.asarray(res.history) for res in results]),
        "evaluations": int(results[0].evaluations),
        "s_per_run": statistics.median(times),
        "seed_s": seed_s,
        "s_per_run_vmap": statistics.median(vmap_times) / len(keys),
        "compile_s": compile_s,
        "compile_vmap_s": compile_vmap_s,
        "vmap_max_abs_diff": float(np.max(np.abs(np.asarray(many.best_f) - best_f))),
    }


# --- pyswarms -----------------------------------------------------------------------------------


def load_pyswarms():
    """pyswarms, or ``None`` if it is not importable.

    pyswarms configures the root logger and writes ``report.log`` in the working directory when it is
    imported and for each optimizer, unless ``LOG_CFG`` names a logging configuration: this points
    it to an empty one (a temporary file, kept until exit) where ``LOG_CFG`` is unset.
    """
    if "LOG_CFG" not in os.environ:
        fd, path = tempfile.mkstemp(suffix=".yaml", prefix="pyswarms-log-")
        with os.fdopen(fd, "w") as f:
            f.write("version: 1\ndisable_existing_loggers: false\n")
        atexit.register(os.remove, path)
        os.environ["LOG_CFG"] = path
    try:
        import pyswarms
        from pyswarms.single import GlobalBestPSO  # noqa: F401
    except ImportError:
        return None
    return pyswarms


def swarm_objective(prob: Problem, particles: int, batched: bool = False, numpy_per_particle: bool = False):
    """pyswarms' objective ``(particles, d) -> (particles,)`` and its compile time (s).

    NumPy problems: their NumPy cost, the whole swarm at once (compile 0). The closed loop:
    ``jax.jit(cost)`` called particle by particle, or ``jax.jit(jax.vmap(cost))`` once per call
    (``batched``), compiled here, before any timing; or (``numpy_per_particle``) the NumPy closed
    loop :func:`numpy_closed_loop_cost` particle by particle (compile 0).
    """
    if numpy_per_particle:
        one = prob.numpy_particle_cost
        return (lambda X: _finite([one(x) for x in np.asarray(X)])), 0.0
    if prob.numpy_cost is not None:
        return (lambda X: _finite(prob.numpy_cost(X))), 0.0
    x0 = np.asarray((prob.lower + prob.upper) / 2.0)
    start = time.perf_counter()
    if batched:
        f = jax.jit(jax.vmap(prob.cost)).lower(np.stack([x0] * particles)).compile()
        return (lambda X: _finite(f(np.asarray(X)))), time.perf_counter() - start
    f = jax.jit(prob.cost).lower(x0).compile()
    return (lambda X: _finite([float(f(x)) for x in np.asarray(X)])), time.perf_counter() - start


def run_pyswarms(
    prob: Problem, keys, particles: int, generations: int, batched=False, quiet=True, numpy_per_particle=False
):
    """pyswarms' ``GlobalBestPSO`` on ``prob``, one run per key (see the module doc for the settings).

    The objective: :func:`swarm_objective` with ``batched`` and ``numpy_per_particle``.

    Returns a dict like :func:`run_jaxctl`'s: ``best_f``, ``best_x``, ``history`` (pyswarms'
    ``cost_history``, one entry per evaluation of the swarm), ``evaluations``, ``s_per_run`` (median
    over the seeds, ``optimize`` only) and ``compile_s`` (of the JAX objective, 0 for NumPy).
    """
    from pyswarms.single import GlobalBestPSO

    objective, compile_s = swarm_objective(prob, particles, batched, numpy_per_particle)
    note = ", vmapped cost" if batched else ", NumPy cost per particle" if numpy_per_particle else ""
    width = prob.upper - prob.lower
    clamp = (-MAX_VELOCITY * width, MAX_VELOCITY * width)
    times, best_f, best_x, history = [], [], [], []
    for i, key in enumerate(keys):
        progress(f"{prob.name}: pyswarms seed {i + 1}/{len(keys)}{note}", quiet)
        np.random.seed(i)
        opt = GlobalBestPSO(
            n_particles=particles,
            dimensions=prob.lower.shape[0],
            options={"c1": C1, "c2": C2, "w": INERTIA},
            bounds=(prob.lower, prob.upper),
            bh_strategy="reflective",
            velocity_clamp=clamp,
            vh_strategy="unmodified",
            init_pos=initial_positions(key, prob.lower, prob.upper, particles),
        )
        start = time.perf_counter()
        cost, pos = opt.optimize(objective, iters=generations + 1, verbose=False)
        times.append(time.perf_counter() - start)
        best_f.append(float(cost))
        best_x.append(np.asarray(pos))
        history.append(np.asarray(opt.cost_history, float))
    return {
        "best_f": np.array(best_f),
        "best_x": np.stack(best_x),
        "history": np.stack(history),
        "evaluations": particles * (generations + 1),
        "s_per_run": statistics.median(times),
        "compile_s": compile_s,
    }


# --- time to target -----------------------------------------------------------------------------


def evaluation_counts(particles: int, generations: int, starts: int = 0, steps: int = 0) -> np.ndarray:
    """Cost evaluations used by each entry of a PSO (or hybrid) ``TuningResult.history``.

    PSO: ``particles * (g + 1)`` after generation ``g = 1..generations`` (the initial swarm counts);
    a hybrid's ``steps`` gradient entries then add ``starts`` each. A gradient run alone is
    ``evaluation_counts(0, 0, 1, steps)``: ``1..steps`` (one per step; ``particles * 1`` is 0).
    """
    pso_part = particles * (np.arange(1, generations + 1) + 1)
    last = particles * (generations + 1)
    return np.concatenate([pso_part, last + starts * np.arange(1, steps + 1)]).astype(int)


def evaluations_to_target(history, counts, target: float) -> int | None:
    """Evaluations at the first entry of ``history`` at or below ``target`` (``None``: never)."""
    hit = np.flatnonzero(np.asarray(history) <= target)
    return int(np.asarray(counts)[hit[0]]) if hit.size else None


def seconds_to_target(history, target: float, phases) -> float | None:
    """Wall time to the first entry at or below ``target``, prorated within phases.

    ``phases``: ``[(entries, seconds), ...]`` in the order of ``history`` (PSO: one phase of
    ``generations``; hybrid: its PSO generations, then its gradient steps); the entry ``i`` of a phase
    of ``n`` entries costs ``seconds * (i + 1) / n`` of it, after all earlier phases.
    """
    hit = np.flatnonzero(np.asarray(history) <= target)
    if not hit.size:
        return None
    i, before = int(hit[0]), 0.0
    for n, seconds in phases:
        if i < n:
            return before + seconds * (i + 1) / n
        i, before = i - n, before + seconds
    raise ValueError("phases cover fewer entries than history")


def _timed(fn, *args):
    """``(result, seconds, compile seconds)``: ``fn`` compiled ahead of time, then called once."""
    start = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - start
    start = time.perf_counter()
    out = jax.block_until_ready(compiled(*args))
    return out, time.perf_counter() - start, compile_s


def time_to_target(
    cost, key, particles: int, generations: int, pso_run=None, target_rel: float = 0.01, quiet=True
) -> dict[str, Any]:
    """PSO, gradient and hybrid on ``cost`` with the budget ``particles * (generations + 1)``.

    ``pso_run``: ``{"history", "best_f", "s", "compile_s"}`` of a PSO already run and timed with
    ``key``, ``particles`` and ``generations`` (else it runs here). Returns ``{"budget", "target",
    "target_rel", "hybrid", "methods"}``: the hybrid's shape, and per method ``best_f``,
    ``evaluations``, ``s`` (the run), ``compile_s``, ``evaluations_to_target`` and ``s_to_target``
    (``None`` where not reached).
    """
    lo, hi = jnp.asarray(LOG_LOWER), jnp.asarray(LOG_UPPER)
    budget = particles * (generations + 1)
    hyb_gen = max(generations // 2, 1)
    starts = min(4, particles)  # hybrid's default
    hyb_steps = (budget - particles * (hyb_gen + 1)) // starts
    if hyb_steps < 1:
        raise ValueError(f"no budget left for the hybrid's gradient steps ({particles} x {generations})")

    def run_pso(k, g):
        return pso(cost, lo, hi, key=k, particles=particles, generations=g,
                   inertia=INERTIA, c1=C1, c2=C2, max_velocity=MAX_VELOCITY)  # fmt: skip

    def method(res, s, compile_s, counts, phases, **extra):
        history, best_f = np.asarray(res["history"]), float(res["best_f"])
        return {"history": history, "best_f": best_f, "s": s, "compile_s": compile_s, "counts": counts,
                "phases": phases, **extra}  # fmt: skip

    methods: dict[str, dict[str, Any]] = {}
    if pso_run is None:
        progress("target: PSO", quiet)
        res, s, c = _timed(lambda k: run_pso(k, generations), key)
        pso_run = {"history": res.history, "best_f": res.best_f, "s": s, "compile_s": c}
    s = pso_run["s"]
    counts = evaluation_counts(particles, generations)
    methods["pso"] = method(pso_run, s, pso_run["compile_s"], counts, [(generations, s)])

    progress(f"target: gradient, {budget} steps", quiet)
    clip = functools.partial(jnp.clip, min=lo, max=hi)

    def run_gradient(theta):
        return gradient_tune(cost, theta, steps=budget, learning_rate=GRADIENT_RATE, project=clip)

    res, s, c = _timed(run_gradient, bryson_theta())
    methods["gradient"] = method(res._asdict(), s, c, evaluation_counts(0, 0, 1, budget), [(budget, s)])

    progress(f"target: hybrid, {hyb_gen} generations, {starts} x {hyb_steps} steps", quiet)

    def run_hybrid(k):
        return hybrid(
            cost, lo, hi, key=k, particles=particles, generations=hyb_gen, starts=starts, steps=hyb_steps
        )

    res, s, c = _timed(run_hybrid, key)
    _, s_pso, _ = _timed(lambda k: run_pso(k, hyb_gen), key)  # the hybrid's PSO phase, same key
    counts = evaluation_counts(particles, hyb_gen, starts, hyb_steps)
    phases = [(hyb_gen, s_pso), (hyb_steps, max(s - s_pso, 0.0))]
    methods["hybrid"] = method(res._asdict(), s, c, counts, phases, pso_phase_s=s_pso)

    target = min(m["best_f"] for m in methods.values()) * (1.0 + target_rel)
    for m in methods.values():
        m["evaluations"] = int(m["counts"][-1])
        m["evaluations_to_target"] = evaluations_to_target(m["history"], m["counts"], target)
        m["s_to_target"] = seconds_to_target(m["history"], target, m["phases"])
        del m["counts"], m["phases"], m["history"]
    return {
        "budget": budget,
        "target": target,
        "target_rel": target_rel,
        "hybrid": {"generations": hyb_gen, "starts": starts, "steps": hyb_steps},
        "methods": methods,
    }


# --- the script ---------------------------------------------------------------------------------

HEADERS = ["problem", "tool", "cost evaluated as", "evals/run", "s/run", "compile s", "median best",
           "min best", "pyswarms s / row s"]  # fmt: skip
PYSWARMS_TOOL = f"pyswarms {PYSWARMS_VERSION} GlobalBestPSO"
REPEATS_HELP = "rounds of the jaxctl runs (each seed once per round; median)"
PROBLEMS_HELP = "'target': time to a target cost on the closed loop (PSO, gradient, hybrid)"
NUMPY_SEEDS_HELP = "seeds (the first ones) of pyswarms with the NumPy closed loop per particle (0: none)"
PER_EVALUATION_HEADERS = ["closed loop evaluated by", "evals timed", "s / evaluation", "NumPy s / row s"]
TARGET_HEADERS = ["tuner", "evaluations", "best cost", "evals to target", "s to target", "run s", "compile s"]


def _row(name, tool, how, run, ref_s, key="s_per_run", compile_key="compile_s"):
    best = run["best_f"]
    ratio = ref_s / run[key] if ref_s is not None else "-"
    return [name, tool, how, run["evaluations"], run[key], run[compile_key], float(np.median(best)),
            float(np.min(best)), ratio]  # fmt: skip


def _summary(run: dict) -> dict[str, Any]:
    out = {k: v for k, v in run.items() if k not in ("best_x", "history")}
    out["best_f"] = run["best_f"].tolist()
    out["median_best_f"] = float(np.median(run["best_f"]))
    return out


def _parser():
    parser = benchmark_parser(__doc__, repeats=1, repeats_help=REPEATS_HELP, cores=True)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--particles", type=int, default=40)
    parser.add_argument("--generations", type=int, default=100)
    parser.add_argument("--horizon", type=float, default=5.0, help="study H's closed-loop horizon (s)")
    parser.add_argument("--problems", nargs="+", choices=PROBLEMS, default=list(PROBLEMS), help=PROBLEMS_HELP)
    parser.add_argument("--numpy-seeds", type=int, default=2, help=NUMPY_SEEDS_HELP)
    parser.add_argument("--target-rel", type=float, default=0.01, help="the target: this much above the best")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    return parser


def compare(prob: Problem, keys, args, have_pyswarms: bool):
    """Part 1 on one problem: ``(figures, rows, jaxctl's run)``.

    With a NumPy particle cost (the closed loop): also pyswarms with it on the first
    ``args.numpy_seeds`` seeds, and ``figures["per_evaluation"]`` (:func:`per_evaluation`).
    """
    jx = run_jaxctl(prob, keys, args.particles, args.generations, args.repeats, args.quiet)
    fig: dict[str, Any] = {"jaxctl": _summary(jx)}
    rows, ref_s, runs = [], None, {}
    if have_pyswarms:
        ps = run_pyswarms(prob, keys, args.particles, args.generations, quiet=args.quiet)
        ref_s = ps["s_per_run"]
        fig["pyswarms"] = _summary(ps)
        how = "NumPy, whole swarm" if prob.numpy_cost is not None else "jit(cost), per particle"
        rows.append(_row(prob.name, PYSWARMS_TOOL, how, ps, ref_s))
        runs[f"pyswarms, {how}"] = ps
        if prob.numpy_cost is None:
            psb = run_pyswarms(prob, keys, args.particles, args.generations, batched=True, quiet=args.quiet)
            fig["pyswarms_vmapped_cost"] = _summary(psb)
            how = "jit(vmap(cost)), per generation"
            rows.append(_row(prob.name, PYSWARMS_TOOL, how, psb, ref_s))
            runs[f"pyswarms, {how}"] = psb
        n_np = min(args.numpy_seeds, len(keys)) if prob.numpy_particle_cost is not None else 0
        if n_np > 0:
            psn = run_pyswarms(
                prob, keys[:n_np], args.particles, args.generations, quiet=args.quiet, numpy_per_particle=True
            )
            fig["pyswarms_numpy_cost"] = {**_summary(psn), "seeds": n_np}
            how = f"NumPy closed loop, per particle ({n_np} seed{'s' if n_np != 1 else ''})"
            rows.append(_row(prob.name, PYSWARMS_TOOL, how, psn, ref_s))
            runs[f"pyswarms, {how}"] = psn
            fig["speedup_numpy"] = psn["s_per_run"] / jx["s_per_run"]
        fig["speedup"] = ref_s / jx["s_per_run"]
        fig["speedup_vmap"] = ref_s / jx["s_per_run_vmap"]
        fig["jaxctl_median_best_le_pyswarms"] = bool(np.median(jx["best_f"]) <= np.median(ps["best_f"]))
    rows.append(_row(prob.name, "jaxctl pso", "vmap(cost), one jit per seed", jx, ref_s))
    how = f"vmap over {len(keys)} seeds (s / seed)"
    rows.append(
        _row(prob.name, "jaxctl pso", how, jx, ref_s, key="s_per_run_vmap", compile_key="compile_vmap_s")
    )
    if prob.numpy_particle_cost is not None:
        progress(f"{prob.name}: NumPy cost, one evaluation at each of {args.particles} points", args.quiet)
        one = time_numpy_evaluations(prob, keys[0], args.particles)
        fig["per_evaluation"] = per_evaluation(one, jx, runs, len(keys))
    return fig, rows, jx


def per_evaluation(one: dict, jx: dict, pyswarms_runs: dict, seeds: int) -> list[dict[str, Any]]:
    """Seconds per closed-loop evaluation: NumPy alone (``one``, :func:`time_numpy_evaluations`),
    then each PSO row's s/run divided by its evaluations per run (jaxctl ``jx``, pyswarms' runs
    by label). ``[{"row", "evaluations", "s_per_evaluation"}, ...]``, NumPy first.
    """
    out = [{"row": "NumPy closed loop, one evaluation", "evaluations": one["evaluations"],
            "s_per_evaluation": one["s_per_evaluation"]}]  # fmt: skip
    n = jx["evaluations"]
    out.append({"row": "jaxctl pso, one jit per seed (s/run / evals)", "evaluations": n,
                "s_per_evaluation": jx["s_per_run"] / n})  # fmt: skip
    out.append({"row": f"jaxctl pso, vmap over {seeds} seeds (s/run / evals)", "evaluations": n,
                "s_per_evaluation": jx["s_per_run_vmap"] / n})  # fmt: skip
    for label, run in pyswarms_runs.items():
        out.append({"row": f"{label} (s/run / evals)", "evaluations": run["evaluations"],
                    "s_per_evaluation": run["s_per_run"] / run["evaluations"]})  # fmt: skip
    return out


def target_rows(tt: dict) -> list[list[Any]]:
    """The time-to-target table's rows from :func:`time_to_target`'s figures."""
    rows = []
    for name, m in tt["methods"].items():
        hit = m["evaluations_to_target"]
        s_hit = "-" if m["s_to_target"] is None else m["s_to_target"]
        compile_s = "-" if m["compile_s"] is None else m["compile_s"]
        hit = "not reached" if hit is None else hit
        rows.append([name, m["evaluations"], m["best_f"], hit, s_hit, m["s"], compile_s])
    return rows


GOAL_SPEEDUP = 50.0  # the goal on the closed-loop cost


def summary_lines(figures: dict) -> list[str]:
    """One line per problem with pyswarms: the time ratios and the median best costs in full."""
    lines = []
    for name in PROBLEMS:
        fig = figures.get(name)
        if not fig or "pyswarms" not in fig:
            continue
        jx, ps = fig["jaxctl"]["median_best_f"], fig["pyswarms"]["median_best_f"]
        line = (
            f"{name}: pyswarms / jaxctl time {fig['speedup']:.2f}x (one jit per seed), "
            f"{fig['speedup_vmap']:.2f}x (vmap over seeds); median best cost jaxctl {jx:.8g}, "
            f"pyswarms {ps:.8g} (jaxctl equal or better: {'yes' if jx <= ps else 'no'})"
        )
        if name == "closed-loop":
            met = max(fig["speedup"], fig["speedup_vmap"]) >= GOAL_SPEEDUP and jx <= ps
            line += f"; goal >= {GOAL_SPEEDUP:g}x at an equal or better median: {'met' if met else 'not met'}"
        lines.append(line)
        if "speedup_numpy" in fig:
            n_np = fig["pyswarms_numpy_cost"]["seeds"]
            lines.append(
                f"{name}: pyswarms with the NumPy closed loop per particle / jaxctl time "
                f"{fig['speedup_numpy']:.1f}x (one jit per seed; pyswarms on {n_np} seeds, the first); "
                f"its median best cost {fig['pyswarms_numpy_cost']['median_best_f']:.8g}"
            )
    return lines


def per_evaluation_rows(entries: list[dict]) -> list[list[Any]]:
    """The per-evaluation table's rows from :func:`per_evaluation` (NumPy's one evaluation / the row's)."""
    ref = entries[0]["s_per_evaluation"]
    return [[e["row"], e["evaluations"], e["s_per_evaluation"], ref / e["s_per_evaluation"]] for e in entries]


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    keys = seed_keys(args.seeds)
    have_pyswarms = load_pyswarms() is not None
    if not have_pyswarms:
        progress(f"note: pyswarms is not installed (pip install pyswarms=={PYSWARMS_VERSION}); rows skipped")
    figures: dict[str, Any] = {
        "seeds": args.seeds, "particles": args.particles, "generations": args.generations,
        "horizon_s": args.horizon, "coefficients": {"inertia": INERTIA, "c1": C1, "c2": C2},
        "max_velocity": MAX_VELOCITY, "pyswarms": have_pyswarms, "devices": len(jax.devices()),
        "cores": describe(CORES),
    }  # fmt: skip
    rows, runs = [], {}
    for name in (p for p in args.problems if p != "target"):
        figures[name], new_rows, runs[name] = compare(problem(name, args.horizon), keys, args, have_pyswarms)
        rows += new_rows
    if "target" in args.problems:
        pso_run = None
        if "closed-loop" in runs:  # part 1's seed-0 run: the same key, sizes and cost
            jx = runs["closed-loop"]
            pso_run = {"history": jx["history"][0], "best_f": jx["best_f"][0], "s": jx["seed_s"][0],
                       "compile_s": jx["compile_s"]}  # fmt: skip
        cost = closed_loop_cost(args.horizon)
        figures["target"] = time_to_target(
            cost, keys[0], args.particles, args.generations, pso_run, args.target_rel, args.quiet
        )
    title = (
        f"PSO, {args.particles} particles x {args.generations} generations, w {INERTIA}, c1 = c2 = {C1}, "
        f"{args.seeds} seeds, float64, {describe(CORES)}; closed loop: study H, {args.horizon:g} s"
    )
    print_result(args.json, figures, HEADERS, rows, title)
    if "closed-loop" in figures and not args.json:
        title = (
            f"Closed loop ({args.horizon:g} s), seconds per cost evaluation: NumPy alone (mean over jaxctl's "
            f"first initial swarm, {args.particles} points), and each PSO row's s/run / evaluations"
        )
        print()
        print(
            format_table(
                PER_EVALUATION_HEADERS, per_evaluation_rows(figures["closed-loop"]["per_evaluation"]), title
            )
        )
    lines = [] if args.json else summary_lines(figures)
    if lines:
        print("\n" + "\n".join(lines))
    if "target" in figures and not args.json:
        tt = figures["target"]
        title = (
            f"Time to target (closed loop, seed 0): budget {tt['budget']} evaluations, target "
            f"{tt['target']:.6g} ({100 * args.target_rel:g} % above the best found)"
        )
        print()
        print(format_table(TARGET_HEADERS, target_rows(tt), title))
    return 0


if __name__ == "__main__":
    sys.exit(main())
