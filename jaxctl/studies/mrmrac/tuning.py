"""Case study A, part 3: gradient tuning of MR-MRAC (plasma spray) against the dense sweep's best point.

Gradient tuning (:func:`tune`) runs optax's adam on ``theta = (ln gamma, ln sigma, ln lambda)`` against the
mean cost of :func:`jaxctl.studies.mrmrac.sweep.closed_loop_metrics` over a batch of its scenarios
(``jax.vmap`` inside the loss, ``jax.grad`` through :func:`jaxctl.simulate`), with gradient-norm clipping
and ``theta`` projected onto :data:`TUNE_BOX` after each step (the box keeps RK4 stable: ``dt * sigma *
gamma * 1e-8 <= 0.5``).

:func:`run_sweep_and_tuning` is the part of :func:`jaxctl.studies.mrmrac.run` after Figs. 4-6: the dense
sweep of :mod:`jaxctl.studies.mrmrac.sweep`, its best grid point, the tuned point, their claims, table and
plots.
"""

from __future__ import annotations

import functools
import math
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ..._internal.report import format_table
from .common import require_float64 as _require_float64
from .sweep import (
    best_grid_point,
    closed_loop_metrics,
    dense_sweep,
    log_theta,
    plot_heatmaps,
)

__all__ = ["TUNE_BOX", "plot_tuning", "run_sweep_and_tuning", "summary_table", "tune"]

#: Box for ``(gamma, sigma, lambda)`` during tuning.
TUNE_BOX = ((0.5, 50.0), (1e3, 1e8), (1e-5, 10.0))


@functools.lru_cache(maxsize=8)
def _loss_and_grad(horizon_ms: float, t_dist_ms: float, seed: int, scenarios: int):
    f = closed_loop_metrics(horizon_ms, t_dist_ms, seed)
    index = jnp.arange(scenarios)

    def loss(theta):
        out = jax.vmap(lambda i: f({"theta": theta, "scenario": i}))(index)
        return jnp.mean(out["cost"]), jax.tree.map(jnp.mean, out)

    return jax.jit(jax.value_and_grad(loss, has_aux=True))


def tune(
    start=(5.0, 1e6, 1e-2),
    *,
    scenarios: int = 2,
    steps: int = 15,
    learning_rate: float = 0.3,
    horizon_ms: float = 60.0,
    t_dist_ms: float = 30.0,
    seed: int = 0,
    progress: bool = True,
) -> dict[str, Any]:
    """Adam on ``(ln gamma, ln sigma, ln lambda)`` against the mean cost over ``scenarios`` scenarios.

    The scenarios are the first ``scenarios`` of :func:`dense_sweep`'s (same seed), so the result compares
    directly with :func:`best_grid_point`. Gradients are clipped to norm 1 and ``theta`` is projected onto
    :data:`TUNE_BOX` after every step; the best iterate (lowest cost seen) is returned.

    Returns:
        ``{"start": {...}, "best": {...}, "history": [{"gamma", "sigma", "lam", "cost", ...}], "seconds"}``
        where ``start`` / ``best`` hold ``gamma, sigma, lam`` and the batch-mean metrics.
    """
    import sys

    import optax

    _require_float64()
    vg = _loss_and_grad(float(horizon_ms), float(t_dist_ms), int(seed), int(scenarios))
    lo = np.log([b[0] for b in TUNE_BOX])
    hi = np.log([b[1] for b in TUNE_BOX])
    theta = jnp.clip(jnp.asarray(log_theta(*start)), lo, hi)
    opt = optax.chain(optax.clip_by_global_norm(1.0), optax.adam(learning_rate))
    state = opt.init(theta)
    history = []
    t0 = time.perf_counter()
    for it in range(steps + 1):
        (cost, aux), grad = vg(theta)
        g, s, lm = np.exp(np.asarray(theta)).tolist()
        history.append({"gamma": g, "sigma": s, "lam": lm} | {k: float(v) for k, v in aux.items()})
        if progress:
            print(f"\r[mrmrac] tune {it}/{steps}: cost {float(cost):.4g}", end="", file=sys.stderr)
        if it == steps or not np.all(np.isfinite(np.asarray(grad))):
            break
        with jax.numpy_dtype_promotion("standard"):  # optax's bias correction mixes float ** int32
            updates, state = opt.update(grad, state, theta)
        theta = jnp.clip(optax.apply_updates(theta, updates), lo, hi)
    if progress:
        print(file=sys.stderr)
    finite = [h for h in history if math.isfinite(h["cost"])]
    return {
        "start": history[0],
        "best": min(finite, key=lambda h: h["cost"]) if finite else history[0],
        "history": history,
        "seconds": time.perf_counter() - t0,
        "scenarios": scenarios,
    }


def summary_table(result: dict[str, Any], tuned: dict[str, Any] | None, best: dict[str, Any]) -> str:
    """Best grid point vs the gradient-tuned point (same cost, same scenarios) as text."""
    head = ["point", "gamma", "sigma", "lambda", "cost", "IAE/band", "HF energy", "SSE x band", "settle ms"]
    rows = [["best grid point", best["gamma"], best["sigma"], best["lam"], best["cost"], best["iae"],
             best["hf"], best["sse"], best["settle_ms"]]]  # fmt: skip
    if tuned is not None:
        for name in ("start", "best"):
            h = tuned[name]
            rows.append([f"adam {name}", h["gamma"], h["sigma"], h["lam"], h["cost"], h["iae"], h["hf"],
                         h["sse"], h["settle_ms"]])  # fmt: skip
    m = result["metrics"]["cost"]
    title = (
        f"Dense sweep: {result['closed_loops']} closed loops ({'x'.join(map(str, m.shape))} gamma x sigma x "
        f"lambda x scenarios, {result['horizon_ms']:g} ms) in {result['seconds']:.1f} s; "
        "cost = IAE/band + 1e5 HF; rows: mean over the tuning scenarios"
    )
    return format_table(head, rows, title)


def plot_tuning(tuned: dict[str, Any], best: dict[str, Any], out: Path) -> Path:
    """``mrmrac_tuning.png``: cost and parameters along the adam iterations vs the best grid point."""
    from matplotlib.ticker import FuncFormatter

    from .._plotting import pyplot

    plt = pyplot()
    h = tuned["history"]
    it = np.arange(len(h))
    n = tuned.get("scenarios")
    on = f"mean over {n} scenario{'s' if n != 1 else ''}" if n is not None else "mean over the scenarios"
    finite = [i for i, x in enumerate(h) if math.isfinite(x["cost"])]
    k_best = min(finite, key=lambda i: h[i]["cost"]) if finite else 0
    panels = (
        ("cost", f"cost J = IAE/band + 1e5 HF\n({on})", "J"),
        ("gamma", "gamma (rate scale: Lambda of eq. 32)", "gamma"),
        ("sigma", "sigma (leakage, eqs. 9, 13)", "sigma"),
        ("lam", "lambda (filter cut-off, eq. 10)", "lambda [1/ms]"),
    )
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6), layout="constrained")
    plain = FuncFormatter(lambda v, _: f"{v:.3g}")
    for a, (key, title, ylabel) in zip(axes, panels):
        a.plot(it, [x[key] for x in h], "o-", ms=3, color="C0", label="adam iterate")
        a.plot(k_best, h[k_best][key], "*", ms=12, color="C3", mec="w", label="adam best (returned)")
        a.axhline(best[key], color="k", ls="--", label="best grid point (same scenarios)")
        a.set_title(title, fontsize=10)
        a.set_xlabel("adam iteration")
        a.set_ylabel(ylabel)
        a.set_yscale("log")
        a.yaxis.set_major_formatter(plain)
        lo, hi = a.get_ylim()
        a.yaxis.set_minor_formatter(plain if hi / lo < 10 else FuncFormatter(lambda v, _: ""))
        a.tick_params(axis="y", which="minor", labelsize=7)
        a.set_xticks(it if len(it) <= 16 else it[:: max(1, len(it) // 8)])
        a.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Gradient tuning of MR-MRAC: adam on (ln gamma, ln sigma, ln lambda), log axes", fontsize=10)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "mrmrac_tuning.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def run_sweep_and_tuning(
    out: Path | None,
    progress: bool = True,
    *,
    grid_values: dict[str, Any] | None = None,
    scenarios: int = 4,
    horizon_ms: float = 60.0,
    t_dist_ms: float = 30.0,
    tune_steps: int | None = 15,
    tune_scenarios: int | None = None,
    tune_start=(5.0, 1e6, 1e-2),
    chunk_size: int = 256,
    seed: int = 0,
) -> dict[str, Any]:
    """The sweep, the best grid point, the adam-tuned point, their claims, table and plots.

    ``tune_scenarios`` defaults to ``min(scenarios, 2)`` (the step and one random scenario); the best
    grid point is then re-ranked on those same scenarios, so both sides of the comparison see the same
    cost. ``tune_steps=None`` skips tuning.
    """
    n_tune = min(scenarios, 2) if tune_scenarios is None else int(tune_scenarios)
    if not 1 <= n_tune <= scenarios:
        raise ValueError(f"tune_scenarios ({n_tune}) must be in 1..scenarios ({scenarios})")
    res = dense_sweep(grid_values, scenarios, horizon_ms=horizon_ms, t_dist_ms=t_dist_ms, seed=seed,
                      chunk_size=chunk_size, progress=progress)  # fmt: skip
    sub = res | {"metrics": {k: v[..., :n_tune] for k, v in res["metrics"].items()}}
    best = best_grid_point(sub)
    tuned = None
    if tune_steps is not None:
        tuned = tune(tune_start, scenarios=n_tune, steps=tune_steps, horizon_ms=horizon_ms,
                     t_dist_ms=t_dist_ms, seed=seed, progress=progress)  # fmt: skip
    m = res["metrics"]
    hf, sse = m["hf"].mean(axis=-1), m["sse"].mean(axis=-1)
    claims = [
        {"claim": "Sweep: HF energy grows with gamma at the smallest sigma and lambda (MRAC-like), "
                  "mean over scenarios",
         "measured": " < ".join(f"{v:.3g}" for v in hf[:, 0, 0]),
         "holds": bool(np.all(np.diff(hf[:, 0, 0]) > 0))},
        {"claim": "Sweep: at the largest sigma, SSE at the largest lambda < at the smallest, every gamma",
         "measured": ", ".join(f"{a:.3g} -> {b:.3g}" for a, b in zip(sse[:, -1, 0], sse[:, -1, -1]))
         + " (x band)", "holds": bool(np.all(sse[:, -1, -1] < sse[:, -1, 0]))},
    ]  # fmt: skip
    figures: dict[str, Any] = {
        "sweep": {
            "axes": res["axes"],
            "scenarios": scenarios,
            "closed_loops": res["closed_loops"],
            "horizon_ms": horizon_ms,
            "t_dist_ms": t_dist_ms,
            "seconds": res["seconds"],
            "mean_over_scenarios": {k: v.mean(axis=-1).tolist() for k, v in m.items() if k != "settle_ms"},
            "settle_ms_worst": m["settle_ms"].max(axis=-1).tolist(),
        },
        "best_grid_point": best,
        "tune_scenarios": n_tune,
    }
    if tuned is not None:
        figures["tuning"] = {k: tuned[k] for k in ("start", "best", "history", "seconds")}
        s0, s1 = tuned["start"]["cost"], tuned["best"]["cost"]
        claims += [
            {"claim": "Tuning (adam on log gamma, sigma, lambda) lowers the cost from its start",
             "measured": f"{s0:.4g} -> {s1:.4g} in {len(tuned['history']) - 1} steps", "holds": s1 < s0},
            {"claim": "Tuned point at least as good as the best grid point (same cost, same scenarios)",
             "measured": f"{s1:.4g} vs {best['cost']:.4g}", "holds": s1 <= best["cost"]},
        ]  # fmt: skip
    figures["claims"] = claims
    figures["table"] = summary_table(sub | {"metrics": m, "seconds": res["seconds"]}, tuned, best)
    if out is not None:
        figures["plots"] = [str(plot_heatmaps(res, Path(out), tuned))]
        if tuned is not None:
            figures["plots"].append(str(plot_tuning(tuned, best, Path(out))))
    return figures
