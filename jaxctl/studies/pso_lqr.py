"""Case study H: LQR weights of the inverted pendulum tuned by particle swarm (seed 001, Sec. 2.1).

The review (Howimanporn et al., its ref. 9; Figs. 7-8) tunes an LQR for the inverted pendulum with
PSO, 40 particles and 100 generations (eqs 17-18), and reports that the global-best cost "reaches a
good result" after 30-40 generations. It gives neither the pendulum, the cost nor the search space;
this study chooses them (each is an argument of :func:`run` or a constant below):

- Plant: :class:`jaxctl.plants.CartPole` (nonlinear, force limited to :data:`FORCE_LIMIT`), the LQR
  designed on its linearisation at the upright equilibrium (:func:`jaxctl.lqr`, eqs 4-7).
- Search space: ``theta = log10`` of the diagonal of ``Q`` (4) and of ``R`` (1), in the box
  :data:`LOG_LOWER`, :data:`LOG_UPPER`.
- Cost (:func:`closed_loop_cost`): the mean over initial pole angles :data:`INITIAL_ANGLES` of the
  time-weighted quadratic ``sum_k dt ((1 + t_k) x_k' Q_p x_k + R_p u_k^2)`` of the *nonlinear*,
  saturated closed loop, with fixed performance weights :data:`Q_PERF`, :data:`R_PERF`. The time
  weight and the saturation make it differ from any LQR cost, so tuning ``Q``, ``R`` matters.
- Baseline: Bryson's rule (:func:`bryson_theta`), ``Q_ii = 1 / x_i,max^2``, ``R = 1 / F_max^2``.
- "Settles": the first generation whose global best is within 1 % of the final one
  (:func:`settle_generation`).

Gradient tuning (:func:`jaxctl.tuning.gradient_tune`, from Bryson's weights) and the hybrid
(:func:`jaxctl.tuning.hybrid`) minimise the same cost; ``seeds`` independent swarms run as one
``vmap`` over keys.

MPC weights (:func:`mpc_closed_loop_cost`, :func:`tune_mpc_weights`): the same gradient tuner on the
diagonal ``Q`` and ``R`` of :func:`jaxctl.controllers.linear_mpc` for the four-tank process (seed
002's plant, linearised at 3 V and sampled at 1 s), through every QP of the closed loops. The
performance index weights the two lower tanks (``h1``, ``h3``) and grows with time, so the
controller's starting weights ``Q = I``, ``R = 0.01 I`` are not its optimum.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import tuning
from .._internal.report import format_table
from .._plant import state_space
from .._simulate import simulate
from ..controllers import linear_mpc, state_feedback
from ..lti import c2d, linearize, lqr
from ..plants import CartPole, FourTank
from ._plotting import pyplot
from ._result import Claim, StudyResult

__all__ = [
    "bryson_theta",
    "closed_loop",
    "closed_loop_cost",
    "gains",
    "mpc_closed_loop_cost",
    "run",
    "settle_generation",
    "tune_mpc_weights",
]

#: Force limit of the cart (N): the saturation of the closed loop and Bryson's ``F_max``.
FORCE_LIMIT = 10.0
#: Initial pole angles (rad) of the closed loops the cost averages; the cart starts at rest at 0.
INITIAL_ANGLES = (-0.5, -0.3, -0.1, 0.1, 0.3, 0.5)
#: Fixed performance weights of the cost on ``(p, p_dot, theta, theta_dot)`` and on the force.
Q_PERF = (1.0, 0.1, 10.0, 0.1)
R_PERF = 0.01
#: Box of ``theta = log10(diag Q), log10(R)``.
LOG_LOWER = (-2.0, -2.0, -2.0, -2.0, -4.0)
LOG_UPPER = (3.0, 3.0, 3.0, 3.0, 1.0)
#: Bryson's largest acceptable values of ``(p, p_dot, theta, theta_dot)`` (m, m/s, rad, rad/s).
BRYSON_MAX = (0.5, 1.0, 0.2, 1.0)
#: The review's range of generations after which the cost settles (its Fig. 8).
TEXT_SETTLE = (30, 40)
METHODS = ("bryson", "pso", "gradient", "hybrid")
#: Four-tank MPC part: pump voltages of the operating point (V), input box about it (V), samples
#: per closed loop (1 s each), initial level deviations (cm) drawn uniformly within this, scenarios.
TANK_U_EQ = (3.0, 3.0)
TANK_DU_MAX = 3.0
TANK_SAMPLES = 40
TANK_DX0 = 5.0
TANK_SCENARIOS = 4
#: Performance weights of the four-tank index on the levels ``h1..h4`` and on the inputs.
TANK_Q_PERF = (1.0, 0.01, 1.0, 0.01)
TANK_R_PERF = 0.01


def _plant_and_model():
    plant = CartPole()
    lin = linearize(plant, *plant.equilibrium())
    return plant, lin.A, lin.B


def _initial_states(angles) -> jax.Array:
    th = jnp.asarray(angles, float)
    z = jnp.zeros_like(th)
    return jnp.stack([z, z, th, z], axis=1)


def gains(theta) -> jax.Array:
    """LQR gain ``K`` ``(1, 4)`` of the linearised cart-pole for ``theta = log10(diag Q, R)`` ``(5,)``."""
    _, A, B = _plant_and_model()
    w = 10.0 ** jnp.asarray(theta)
    return lqr(A, B, jnp.diag(w[:4]), jnp.diag(w[4:]), check=False).K


def closed_loop(theta, x0, horizon_s: float = 5.0, dt: float = 0.02):
    """The saturated nonlinear closed loop of :func:`gains` from ``x0`` ``(4,)`` (a ``Trajectory``)."""
    plant, _, _ = _plant_and_model()
    steps = int(round(horizon_s / dt))
    ctrl = state_feedback(gains(theta))
    return simulate(plant, ctrl, x0, dt=dt, steps=steps, substeps=2, u_min=-FORCE_LIMIT, u_max=FORCE_LIMIT)


@functools.lru_cache(maxsize=16)
def closed_loop_cost(horizon_s: float = 5.0, dt: float = 0.02, angles: tuple[float, ...] = INITIAL_ANGLES):
    """The study's cost ``theta (5,) -> ()`` (see the module docstring); one function per arguments.

    A closed loop whose state leaves the floats (the pole spun up by a weak gain) costs ``+inf``
    inside the tuners. Cached, so that tuners called again with it compile nothing.
    """
    x0s = _initial_states(angles)
    q = jnp.asarray(Q_PERF)

    def cost(theta):
        def one(x0):
            tr = closed_loop(theta, x0, horizon_s, dt)
            stage = (1.0 + tr.t) * jnp.sum(q * tr.x**2, axis=1) + R_PERF * tr.u[:, 0] ** 2
            return dt * jnp.sum(stage)

        return jnp.mean(jax.vmap(one)(x0s))

    return cost


def _tank_model():
    plant = FourTank()
    x_eq, u_eq = plant.equilibrium(jnp.asarray(TANK_U_EQ))
    d = c2d(linearize(plant, x_eq, u_eq), 1.0)
    return d.A, d.B


@functools.lru_cache(maxsize=8)
def mpc_closed_loop_cost(horizon: int = 10, samples: int = TANK_SAMPLES, scenarios: int = TANK_SCENARIOS):
    """Four-tank cost ``(theta (6,), dx0 (4,)) -> ()`` of :func:`linear_mpc` with ``Q, R = diag(exp theta)``.

    ``theta = (ln diag Q, ln diag R)``; the closed loop (linearised plant in deviation coordinates, input
    box ``+-TANK_DU_MAX`` V about the operating point, ``horizon`` steps of prediction) starts from the
    level deviation ``dx0`` (cm) and runs ``samples`` samples; the index is
    ``sum_k (1 + k / samples) dx_k' Q_p dx_k + R_p ||du_k||^2``. Returns ``(cost, dx0s)`` with the
    ``scenarios`` initial deviations (uniform within ``+-TANK_DX0``, seed 0).
    """
    Ad, Bd = _tank_model()
    plant = state_space(Ad, Bd, dt=1.0)
    q = jnp.asarray(TANK_Q_PERF)
    weight = 1.0 + jnp.arange(samples) / samples

    def cost(theta, dx0):
        w = jnp.exp(theta)
        ctrl = linear_mpc(Ad, Bd, jnp.diag(w[:4]), jnp.diag(w[4:]), horizon,
                          u_min=-TANK_DU_MAX, u_max=TANK_DU_MAX)  # fmt: skip
        tr = simulate(plant, ctrl, dx0, dt=1.0, steps=samples)
        return jnp.sum(weight * (jnp.sum(q * tr.x**2, axis=1) + TANK_R_PERF * jnp.sum(tr.u**2, axis=1)))

    dx0s = jnp.asarray(np.random.default_rng(0).uniform(-TANK_DX0, TANK_DX0, size=(scenarios, 4)))
    return cost, dx0s


def tune_mpc_weights(steps: int = 30, horizon: int = 10, learning_rate: float = 0.2) -> dict[str, Any]:
    """Gradient tuning of the four-tank MPC weights from ``Q = I``, ``R = 0.01 I``, through the QP.

    Returns ``{"cost_start", "cost_tuned", "steps", "Q_diag", "R_diag", "history"}`` (mean index over
    the scenarios of :func:`mpc_closed_loop_cost`).
    """
    cost, dx0s = mpc_closed_loop_cost(horizon)
    theta0 = jnp.log(jnp.array([1.0, 1.0, 1.0, 1.0, 0.01, 0.01]))
    res = tuning.gradient_tune(cost, theta0, dx0s, steps=steps, learning_rate=learning_rate)
    w = np.exp(np.asarray(res.best_x)).tolist()
    return {
        "cost_start": float(res.trace[0]),
        "cost_tuned": float(res.best_f),
        "steps": steps,
        "Q_diag": w[:4],
        "R_diag": w[4:],
        "history": np.asarray(res.history).tolist(),
    }


def bryson_theta() -> jax.Array:
    """Bryson's rule as ``theta`` ``(5,)``: ``log10(1 / BRYSON_MAX^2)`` and ``log10(1 / FORCE_LIMIT^2)``."""
    m = jnp.asarray(BRYSON_MAX + (FORCE_LIMIT,))
    return jnp.log10(1.0 / m**2)


def settle_generation(history, rel: float = 0.01) -> int:
    """First generation (1-based) whose best cost is within ``rel`` of the final best cost."""
    h = np.asarray(history)
    return int(np.argmax(h <= h[-1] * (1.0 + rel)) + 1)


def _weights(theta) -> dict[str, list[float]]:
    w = (10.0 ** np.asarray(theta)).tolist()
    return {"Q_diag": w[:4], "R": w[4:]}


def run(
    particles: int = 40,
    generations: int = 100,
    seeds: int = 5,
    gradient_steps: int = 100,
    hybrid_generations: int = 50,
    hybrid_starts: int = 4,
    hybrid_steps: int = 50,
    horizon_s: float = 5.0,
    mpc_steps: int = 30,
    out: str | Path | None = "jaxctl-out",
    progress: bool = True,
) -> StudyResult:
    """Run the study; returns a :class:`~jaxctl.studies.StudyResult` named ``"pso-lqr"``.

    Figures (``--json``): ``settle_generation`` (median over the ``seeds`` swarms; each in
    ``settle_generations``), ``best_cost`` and ``weights`` per method (``bryson``, ``pso`` (the best
    swarm), ``gradient``, ``hybrid``), ``evaluations`` per tuner, ``pso_costs`` (each swarm's best),
    ``history`` (the first swarm's global best per generation) and ``mpc_weights``
    (:func:`tune_mpc_weights` with ``mpc_steps`` steps).
    """
    cost = closed_loop_cost(horizon_s)
    lo, hi = jnp.asarray(LOG_LOWER), jnp.asarray(LOG_UPPER)
    keys = jax.random.split(jax.random.key(0), seeds)
    say = print if progress else (lambda *a, **k: None)
    say(f"[pso-lqr] {seeds} swarms of {particles} particles, {generations} generations", flush=True)
    swarms = jax.vmap(
        lambda k: tuning.pso(cost, lo, hi, key=k, particles=particles, generations=generations)
    )(keys)
    best_seed = int(jnp.argmin(swarms.best_f))
    say(f"[pso-lqr] gradient tuning, {gradient_steps} steps from Bryson's rule", flush=True)
    clip = functools.partial(jnp.clip, min=lo, max=hi)
    grad = tuning.gradient_tune(cost, bryson_theta(), steps=gradient_steps, learning_rate=0.05, project=clip)
    say("[pso-lqr] hybrid", flush=True)
    hyb = tuning.hybrid(
        cost, lo, hi, key=keys[0], particles=particles, generations=hybrid_generations,
        starts=hybrid_starts, steps=hybrid_steps,
    )  # fmt: skip
    theta = {
        "bryson": bryson_theta(),
        "pso": swarms.best_x[best_seed],
        "gradient": grad.best_x,
        "hybrid": hyb.best_x,
    }
    say(f"[pso-lqr] four-tank MPC weights, {mpc_steps} gradient steps through the QP", flush=True)
    mpc = tune_mpc_weights(mpc_steps)
    cost_at = jax.jit(cost)
    best_cost = {m: float(cost_at(theta[m])) for m in METHODS}
    evaluations = {
        "pso": int(swarms.evaluations[0]),
        "gradient": int(grad.evaluations),
        "hybrid": int(hyb.evaluations),
    }
    settles = [settle_generation(h) for h in np.asarray(swarms.history)]
    settle = int(np.median(settles))
    weights = {m: _weights(theta[m]) for m in METHODS}
    figures: dict[str, Any] = {
        "settle_generation": settle,
        "settle_generations": settles,
        "best_cost": best_cost,
        "evaluations": evaluations,
        "weights": weights,
        "pso_costs": np.asarray(swarms.best_f).tolist(),
        "history": np.asarray(swarms.history[0]).tolist(),
        "particles": particles,
        "generations": generations,
        "mpc_weights": mpc,
    }
    claims = (
        Claim(
            "settles_30_40",
            "the PSO global-best cost reaches a good result within 30-40 of its 100 generations",
            f"within 1 % of its final value at generation {settle} (median of {seeds} swarms: {settles};"
            " the text's swarm took 30-40)",
            settle <= TEXT_SETTLE[1],
        ),
        Claim(
            "pso_beats_bryson",
            "PSO finds better LQR weights than a hand choice (here Bryson's rule)",
            f"cost {best_cost['pso']:.4g} vs Bryson's {best_cost['bryson']:.4g}",
            best_cost["pso"] < best_cost["bryson"],
        ),
    )
    rows = [
        [m, best_cost[m], evaluations.get(m, 0), *weights[m]["Q_diag"], *weights[m]["R"]] for m in METHODS
    ]
    table = format_table(
        ["method", "cost", "evaluations", "Q_p", "Q_pdot", "Q_theta", "Q_thetadot", "R"],
        rows,
        f"Study H: LQR weights of the cart-pole (cost over {len(INITIAL_ANGLES)} initial angles, "
        f"{horizon_s:g} s); PSO settles at generation {settle} (text: {TEXT_SETTLE[0]}-{TEXT_SETTLE[1]})",
    )
    table += "\n\n" + format_table(
        ["four-tank MPC", "mean index", "Q_h1", "Q_h2", "Q_h3", "Q_h4", "R_v1", "R_v2"],
        [["start", mpc["cost_start"], 1.0, 1.0, 1.0, 1.0, 0.01, 0.01],
         [f"{mpc_steps} gradient steps", mpc["cost_tuned"], *mpc["Q_diag"], *mpc["R_diag"]]],
        "MPC weights tuned by gradient through the QP (four tanks, diagonal Q and R)",
    )  # fmt: skip
    plots = ()
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        plots = (
            plot_convergence(
                swarms,
                grad,
                hyb,
                (hybrid_generations, hybrid_starts, hybrid_steps),
                best_cost["bryson"],
                out / "pso_lqr_convergence.png",
            ),
            plot_responses(theta, horizon_s, out / "pso_lqr_responses.png"),
        )
    return StudyResult("pso-lqr", figures, claims, table, plots)


def _evaluation_axis(particles: int, generations: int, starts: int = 0, steps: int = 0) -> np.ndarray:
    """Cost evaluations used by the end of each PSO generation (and each gradient step after them)."""
    pso_part = particles * (np.arange(1, generations + 1) + 1)
    return np.concatenate([pso_part, pso_part[-1] + starts * np.arange(1, steps + 1)])


def plot_convergence(swarms, grad, hyb, hybrid_shape: tuple[int, int, int], bryson_cost: float, path) -> str:
    """Global best per generation of every swarm; best cost against evaluations for the three tuners.

    ``hybrid_shape`` is the hybrid's ``(generations, starts, steps)``.
    """
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    hist = np.asarray(swarms.history)
    n_seeds, n_gen = hist.shape
    particles = int(swarms.swarm.x.shape[1])
    gens = np.arange(1, n_gen + 1)
    for i, h in enumerate(hist):
        a.plot(gens, h, color="C0", lw=1.0, alpha=0.7, label=f"PSO, {n_seeds} seeds" if i == 0 else None)
    a.axvspan(*TEXT_SETTLE, color="0.85", label="text: settles after 30-40 generations")
    a.set(xlabel="generation", ylabel="global-best cost", yscale="log", title=f"PSO, {particles} particles")
    a.legend(fontsize=8)
    series = {
        "PSO (first seed)": ("C0", "-", _evaluation_axis(particles, n_gen), hist[0]),
        "gradient, from Bryson's rule": ("C1", "-", np.arange(1, grad.history.shape[0] + 1), grad.history),
        "hybrid: PSO, then gradient": ("C2", "--", _evaluation_axis(particles, *hybrid_shape), hyb.history),
    }
    best = min(float(np.min(v[3])) for v in series.values())
    for label, (color, ls, evals, h) in series.items():  # excess over the best cost any tuner found
        b.plot(evals, np.maximum(np.asarray(h) / best - 1.0, 1e-6), color=color, ls=ls, label=label)
    b.axhline(bryson_cost / best - 1.0, color="0.4", ls=":", label="Bryson's rule (untuned)")
    b.set(xlabel="closed-loop cost evaluations (a gradient step counts one)",
          ylabel="best cost so far / best found - 1", xscale="log", yscale="log",
          title=f"Three tuners on the same cost (best found: {best:.4g})")  # fmt: skip
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def plot_responses(theta: dict, horizon_s: float, path) -> str:
    """Pole angle, cart position and force from the largest initial angle, per method's weights."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    x0 = _initial_states((max(INITIAL_ANGLES),))[0]
    styles = {"bryson": ("0.4", "--"), "pso": ("C0", "-"), "gradient": ("C1", "-"), "hybrid": ("C2", ":")}
    names = {"bryson": "Bryson's rule", "pso": "PSO", "gradient": "gradient", "hybrid": "hybrid"}
    loop = jax.jit(functools.partial(closed_loop, x0=x0, horizon_s=horizon_s))
    tuned_range = np.zeros(3)
    for m in METHODS:
        tr = loop(theta[m])
        signals = [np.asarray(v) for v in (tr.x[:, 2], tr.x[:, 0], tr.u[:, 0])]
        fell = bool(np.abs(signals[0]).max() > np.pi / 2)
        if m != "bryson":
            tuned_range = np.maximum(tuned_range, [np.abs(v).max() for v in signals])
        c, ls = styles[m]
        label = names[m] + (" (the pole falls: off the axes)" if fell else "")
        for ax, v in zip(axes, signals):
            ax.plot(np.asarray(tr.t), v, color=c, ls=ls, label=label)
    for ax, r in zip(axes, tuned_range):  # scaled to the tuned loops; a fallen pole leaves the axes
        ax.set_ylim(-1.3 * r, 1.3 * r)
    axes[0].set(ylabel="pole angle theta (rad)", title=f"Closed loops from theta0 = {float(x0[2]):g} rad")
    axes[1].set(ylabel="cart position p (m)")
    axes[2].set(ylabel="force F (N)", xlabel="time (s)")
    axes[2].axhline(FORCE_LIMIT, color="k", lw=0.6)
    axes[2].axhline(-FORCE_LIMIT, color="k", lw=0.6)
    axes[0].legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)
