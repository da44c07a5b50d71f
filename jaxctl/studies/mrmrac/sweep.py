"""Case study A, part 2: dense parameter sweeps of MR-MRAC (plasma spray) over gains and disturbances.

Builds on :mod:`jaxctl.studies.mrmrac` (plant, start, reference model, disturbance model, metrics) and
runs the MR-MRAC family (eq. 13 with the filter of eq. 10, ``Lambda = gamma * diag(1e-8, 1e-10, 1e-9)``
of eq. 32) over

- a **grid** ``gamma x sigma x lambda x scenarios`` through :func:`jaxctl.sweep` (chunked, progress bar);
- **disturbance scenarios**: scenario 0 is Fig. 4's +100 cm/s injection-velocity step at ``t_dist``;
  scenario ``i >= 1`` is a smooth random disturbance (:func:`jaxctl.signals.smooth_random` from the key
  ``fold_in(key(seed), i)``) of the injection velocity (bounded by ``RANDOM_INJECTION`` cm/s) and of the
  arc voltage (bounded by ``RANDOM_ARC`` V), both with frequencies up to ``RANDOM_BANDWIDTH`` rad/ms,
  switched on at ``t_dist`` (the companion papers' disturbances are sines near 0.5 rad/ms).

Metrics of one closed loop (``horizon_ms`` long, targets ``R_DES``; choices, as in the study module):

- ``settle_ms``: time after which ``|y - y_des|`` stays inside ``BAND`` before ``t_dist`` (``inf``: not
  settled by ``t_dist``);
- ``sse``: steady-state error, mean ``|y - y_des|`` over the last 10 % in units of ``BAND``, worst channel;
- ``hf``: oscillation index, :func:`jaxctl.studies.mrmrac.hf_energy` (range-scaled input energy above
  ``HF_CUTOFF`` = 2 rad/ms);
- ``cost``: the closed-loop cost the tuner minimises, ``J = IAE(e) / (horizon BAND) + OSC_WEIGHT * hf``
  with ``e = y - y_m`` the model-following error of the law (eq. 13), per channel in units of ``BAND``
  and summed over the two channels (so ``J = 1`` is an average error of one band), and
  ``OSC_WEIGHT = 1e5`` (MRAC at ``gamma = 20`` chatters with ``hf ~ 1e-5``, which then costs as much as
  one band of average error).

Gradient tuning on the same closed loops and cost is :mod:`jaxctl.studies.mrmrac.tuning`.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ... import metrics, signals
from ..._sweep import grid, sweep
from . import common as M

RANDOM_INJECTION = 100.0  # cm/s, bound of the random injection-velocity disturbance
RANDOM_ARC = 2.0  # V, bound of the random arc-voltage disturbance
RANDOM_BANDWIDTH = 1.0  # rad/ms
OSC_WEIGHT = 1e5  # cost per unit of hf energy

#: Default grid: Fig. 4's values as a full factorial (27 points).
DEFAULT_GRID = {"gamma": (1.0, 5.0, 20.0), "sigma": (1e4, 1e6, 1e8), "lam": (1e-4, 1e-2, 1.0)}
#: Dense grid: 5 log-spaced values per axis (125 points; with 8 scenarios, 1,000 closed loops).
FULL_GRID = {
    "gamma": tuple(np.geomspace(1.0, 40.0, 5)),
    "sigma": tuple(np.geomspace(1e4, 1e8, 5)),
    "lam": tuple(np.geomspace(1e-4, 1.0, 5)),
}


def scenario_disturbance(plant, index, t_dist: float, seed: int = 0):
    """``d(t) (2,)`` of scenario ``index`` (traceable int): 0 the injection step, else smooth random."""
    key = jax.random.fold_in(jax.random.key(seed), index)
    rnd = signals.smooth_random(
        key, 2, jnp.array([RANDOM_INJECTION, RANDOM_ARC]), RANDOM_BANDWIDTH, start=t_dist
    )
    is_step = jnp.asarray(index) == 0
    w_step = jnp.where(is_step, 1.0, 0.0)
    step = signals.step(t_dist, M.INJECTION_STEP)

    def injection(t):
        return w_step * step(t) + (1.0 - w_step) * rnd(t)[:1]

    def arc(t):
        return (1.0 - w_step) * rnd(t)[1:]

    return M.disturbance(plant, injection=injection, arc=arc)


@functools.lru_cache(maxsize=8)
def closed_loop_metrics(horizon_ms: float, t_dist_ms: float, seed: int = 0):
    """``f(member) -> metrics`` for one closed loop, ``member = {"theta": (3,), "scenario": int}`` with
    ``theta = (ln gamma, ln sigma, ln lambda)``. Cached, so :func:`jaxctl.sweep` reuses its compilation."""
    plant, y0 = M.plant_and_start()
    steps = int(round(horizon_ms / M.DT))
    k0 = int(round(t_dist_ms / M.DT))
    ref = signals.constant(M.R_DES)
    band = jnp.asarray(M.BAND)

    def f(member):
        gamma, sigma, lam = jnp.exp(member["theta"])
        dist = scenario_disturbance(plant, member["scenario"], t_dist_ms, seed)
        traj = M.closed_loop(plant, y0, gamma * jnp.asarray(M.LAMBDA_41), sigma, lam, ref, dist, steps)
        cs = traj.controller_state
        err = traj.y - jnp.asarray(M.R_DES[:2])
        hf = M.hf_energy(cs.u)
        iae = jnp.sum(metrics.iae(cs.e, M.DT) / band) / horizon_ms
        return {
            "cost": iae + OSC_WEIGHT * hf,
            "iae": iae,
            "hf": hf,
            "sse": jnp.max(metrics.steady_state_error(err, 0.1) / band),
            "settle_ms": M.rejection_time(err[:k0], 0.0),
        }

    return f


def log_theta(gamma, sigma, lam) -> np.ndarray:
    """``(..., 3)`` array of ``(ln gamma, ln sigma, ln lambda)``."""
    return np.log(np.stack(np.broadcast_arrays(gamma, sigma, lam), axis=-1).astype(float))


def dense_sweep(
    grid_values: dict[str, Any] | None = None,
    scenarios: int = 4,
    *,
    horizon_ms: float = 60.0,
    t_dist_ms: float = 30.0,
    seed: int = 0,
    chunk_size: int = 256,
    progress: bool = True,
) -> dict[str, Any]:
    """All of ``gamma x sigma x lambda x scenarios`` through :func:`jaxctl.sweep`.

    Args:
        grid_values: ``{"gamma": ..., "sigma": ..., "lam": ...}`` sequences (default :data:`DEFAULT_GRID`;
            :data:`FULL_GRID` with ``scenarios=8`` is 1,000 closed loops).
        scenarios: disturbance scenarios per grid point (0 the step, the rest smooth random).
        horizon_ms, t_dist_ms: run length and disturbance start (ms).
        seed: seed of the random scenarios.
        chunk_size: closed loops per compiled chunk.
        progress: progress bar on stderr.

    Returns:
        ``{"axes": {name: values}, "metrics": {name: (n_gamma, n_sigma, n_lam, scenarios) array},
        "closed_loops": int, "seconds": float}``.
    """
    M.require_float64()
    axes = {k: np.asarray(v, float) for k, v in (grid_values or DEFAULT_GRID).items()}
    if set(axes) != {"gamma", "sigma", "lam"} or any(np.any(v <= 0) for v in axes.values()):
        raise ValueError("grid_values needs positive 'gamma', 'sigma' and 'lam' sequences")
    if scenarios < 1:
        raise ValueError(f"scenarios must be >= 1, got {scenarios}")
    g = grid(gamma=axes["gamma"], sigma=axes["sigma"], lam=axes["lam"], scenario=np.arange(scenarios))
    batch = {"theta": log_theta(g["gamma"], g["sigma"], g["lam"]), "scenario": g["scenario"]}
    fn = closed_loop_metrics(float(horizon_ms), float(t_dist_ms), int(seed))
    start = time.perf_counter()
    out = sweep(fn, batch, chunk_size=chunk_size, progress=progress, label="[mrmrac] sweep")
    shape = tuple(len(axes[k]) for k in ("gamma", "sigma", "lam")) + (scenarios,)
    return {
        "axes": {k: v.tolist() for k, v in axes.items()},
        "metrics": {k: np.asarray(v).reshape(shape) for k, v in out.items()},
        "closed_loops": int(np.prod(shape)),
        "seconds": time.perf_counter() - start,
        "horizon_ms": horizon_ms,
        "t_dist_ms": t_dist_ms,
    }


def best_grid_point(result: dict[str, Any]) -> dict[str, Any]:
    """The grid point of least mean cost over the scenarios, with its metrics."""
    cost = result["metrics"]["cost"].mean(axis=-1)
    i, j, k = np.unravel_index(int(np.nanargmin(np.where(np.isfinite(cost), cost, np.nan))), cost.shape)
    ax = result["axes"]
    point = {"gamma": ax["gamma"][i], "sigma": ax["sigma"][j], "lam": ax["lam"][k]}
    return point | {name: float(v[i, j, k].mean()) for name, v in result["metrics"].items()}


def plot_heatmaps(result: dict[str, Any], out: Path, tuned: dict[str, Any] | None = None) -> Path:
    """``mrmrac_sweep.png``: heat maps (gamma x sigma, one column per lambda) of settling time, SSE, HF
    energy and cost, each the mean over scenarios (settling: the worst); the tuned point is marked.

    The cells print the values themselves (not their logarithms); SSE, HF energy and cost are coloured
    on log scales, with one labelled colour bar per row."""
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.ticker import FuncFormatter, NullFormatter

    from .._plotting import pyplot, text_color

    plt = pyplot()
    ax_vals, met = result["axes"], result["metrics"]
    n_scen = next(iter(met.values())).shape[-1]
    n_tune = tuned.get("scenarios", n_scen) if tuned is not None else n_scen
    panels = [  # (colour-bar label, values, log colour scale, mark the tuned point)
        ("settling time [ms]\nbefore t_dist, worst scenario", np.max(met["settle_ms"], -1), False, False),
        ("SSE [x band], worst channel", np.mean(met["sse"], axis=-1), True, False),
        ("HF input energy (range-scaled,\n> 2 rad/ms)", np.mean(met["hf"], axis=-1), True, False),
        ("cost J = IAE/band + 1e5 HF", np.mean(met["cost"], axis=-1), True, True),
    ]
    n_lam = len(ax_vals["lam"])
    n_cells = len(ax_vals["gamma"]) * len(ax_vals["sigma"])
    fontsize = 9 if n_cells <= 9 else 7
    size = (3.4 * n_lam + 1.6, 2.9 * len(panels) + 0.6)
    fig, axes = plt.subplots(len(panels), n_lam, figsize=size, squeeze=False, layout="constrained")
    for row, (name, data, log, mark) in enumerate(panels):
        ok = np.isfinite(data) & ((data > 0) if log else True)
        shown = data[ok]
        lo, hi = (shown.min(), shown.max()) if shown.size else (1.0, 10.0)
        if hi <= lo:
            lo, hi = (lo / 2, hi * 2) if log else (lo - 1, hi + 1)
        norm = LogNorm(lo, hi) if log else Normalize(lo, hi)
        cmap = plt.get_cmap("viridis")
        for col in range(n_lam):
            a = axes[row, col]
            img = np.where(ok[:, :, col], data[:, :, col], np.nan)
            im = a.imshow(img, origin="lower", aspect="auto", norm=norm, cmap=cmap)
            a.set_facecolor("0.8")  # grey: inf (not settled before t_dist, or diverged)
            a.set_xticks(range(len(ax_vals["sigma"])), [f"{s:.0e}" for s in ax_vals["sigma"]], fontsize=8)
            a.set_yticks(range(len(ax_vals["gamma"])), [f"{g:.3g}" for g in ax_vals["gamma"]], fontsize=8)
            if n_cells <= 36:
                for i in range(img.shape[0]):
                    for j in range(img.shape[1]):
                        v = data[i, j, col]
                        if np.isnan(img[i, j]):
                            txt, color = ("inf" if np.isinf(v) else f"{v:.3g}"), "k"
                        else:
                            txt, color = f"{v:.3g}", text_color(cmap(norm(v)))
                        a.text(j, i, txt, ha="center", va="center", fontsize=fontsize, color=color)
            if row == 0:
                a.set_title(f"lambda = {ax_vals['lam'][col]:.2g}", fontsize=10)
            if col == 0:
                a.set_ylabel("gamma", fontsize=9)
            a.set_xlabel("sigma", fontsize=9)
            if (
                mark
                and tuned is not None
                and col == int(np.argmin(np.abs(np.log(ax_vals["lam"]) - np.log(tuned["best"]["lam"]))))
            ):
                b = tuned["best"]
                lg, ls = np.log(ax_vals["gamma"]), np.log(ax_vals["sigma"])
                x = np.interp(np.log(b["sigma"]), ls, np.arange(len(ls)))  # clamped to the grid's edge
                y = np.interp(np.log(b["gamma"]), lg, np.arange(len(lg)))
                label = (
                    f"adam best: gamma {b['gamma']:.3g}, sigma {b['sigma']:.2g}, lambda {b['lam']:.2g}\n"
                    f"(nearest lambda column); cost {b['cost']:.3g} on its {n_tune} tuning "
                    f"scenario{'s' if n_tune > 1 else ''}"
                )
                a.plot(x, y, "r*", ms=13, mec="w", label=label)
                a.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.28), frameon=False)
        cb = fig.colorbar(im, ax=axes[row].tolist(), shrink=0.9, pad=0.02)
        cb.set_label(name, fontsize=9)
        if log:
            cb.ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            two_five = FuncFormatter(
                lambda v, _: f"{v:g}" if round(v / 10 ** np.floor(np.log10(v))) in (2, 5) else ""
            )
            # minor labels (2x, 5x) only within ~1.5 decades
            cb.ax.yaxis.set_minor_formatter(two_five if hi / lo < 30 else NullFormatter())
    fig.suptitle(
        f"Dense sweep of MR-MRAC: {result['closed_loops']} closed loops of {result['horizon_ms']:g} ms, "
        f"mean over {n_scen} disturbance scenario{'s' if n_scen > 1 else ''} (settling: worst); "
        "grey 'inf': not settled before t_dist",
        fontsize=10,
    )
    out.mkdir(parents=True, exist_ok=True)
    path = out / "mrmrac_sweep.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
