"""MR-MRAC study, Fig. 4: MRAC, R-MRAC and MR-MRAC under an injection-velocity step (eq. 32 rates),
with the MRAC gamma scan, the claims of Sec. 4 about them, and eq. (15)'s bound."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ... import metrics, signals
from ..._internal.report import format_table
from ...plants import PLASMA_U_MAX, PLASMA_U_MIN
from .common import (
    BAND,
    DT,
    INJECTION_STEP,
    LAMBDA_41,
    PLOT_LABELS,
    R_DES,
    closed_loop,
    disturbance,
    hf_energy,
    plant_and_start,
    rejection_time,
)

__all__ = ["FIG4", "MRAC_SCAN", "plot_fig4", "run_fig4", "table"]

FIG4 = (
    [("MRAC", 1.0, 0.0, 0.0), ("MRAC", 5.0, 0.0, 0.0), ("MRAC", 20.0, 0.0, 0.0)]
    + [("R-MRAC", 20.0, s, 0.0) for s in (1e4, 1e6, 1e8)]
    + [("MR-MRAC", 20.0, 1e8, lam) for lam in (1e-4, 1e-2, 1.0)]
)
#: MRAC (sigma = lambda = 0) at larger gamma, run with Fig. 4: where this plant's loop does go unstable
MRAC_SCAN = (1e2, 1e3, 2e3, 3e3)


def _fig4_fn(horizon_ms: float, t_dist_ms: float):
    plant, y0 = plant_and_start()
    steps = int(round(horizon_ms / DT))
    ref = signals.constant(R_DES)
    dist = disturbance(plant, injection=signals.step(t_dist_ms, INJECTION_STEP))
    d_eff_max = _d_eff_max(plant, dist, steps)

    def one(gamma, sigma, lam):
        traj = closed_loop(plant, y0, gamma * jnp.asarray(LAMBDA_41), sigma, lam, ref, dist, steps)
        cs = traj.controller_state
        err = traj.y - jnp.asarray(R_DES[:2])
        k0 = int(round(t_dist_ms / DT))
        return {
            "y": traj.y[::10],
            "u": cs.u[::10],
            "hf_energy": hf_energy(cs.u),
            "sse_before": jnp.mean(jnp.abs(err[int(0.8 * k0) : k0]), axis=0),
            "sse": metrics.steady_state_error(err, 0.1),
            "settle_ms": rejection_time(err[:k0], 0.0),
            "reject_ms": rejection_time(err, t_dist_ms),
            "u_cmd_min": jnp.min(cs.u, axis=0),
            "u_cmd_max": jnp.max(cs.u, axis=0),
            "e_late_max": jnp.max(jnp.linalg.norm(cs.e[k0 // 2 :], axis=1)),
        }

    return jax.jit(jax.vmap(one)), d_eff_max


def _d_eff_max(plant, dist, steps):
    """``max_t ||d(t) + c||_2``: the disturbance of eq. (1) in absolute coordinates, where the plant's
    constant ``c = -A ybar - B ubar`` is part of it; and ``max_t ||d(t)||`` alone."""
    c = -plant.A @ plant.y_nominal - plant.B @ plant.u_nominal
    d = jax.vmap(dist)(jnp.arange(steps, dtype=float) * DT)
    return float(jnp.max(jnp.linalg.norm(d + c, axis=1))), float(jnp.max(jnp.linalg.norm(d, axis=1)))


def run_fig4(horizon_ms: float = 100.0, t_dist_ms: float = 50.0) -> tuple[dict[str, Any], dict[str, Any]]:
    """Fig. 4's nine closed loops and the :data:`MRAC_SCAN` loops, ``horizon_ms`` long with the step at
    ``t_dist_ms``. Returns ``(figures, traces)``: figures ``"fig4"`` (one row per configuration),
    ``"mrac_scan"``, ``"claims"`` and ``"eq15"``; traces (``"fig4"``: outputs and inputs every 10th
    sample) for :func:`plot_fig4`."""
    fn, (d_eff_max, d_only_max) = _fig4_fn(horizon_ms, t_dist_ms)
    fn, (d_eff_max, d_only_max) = _fig4_fn(horizon_ms, t_dist_ms)
    configs = FIG4 + [("MRAC", g, 0.0, 0.0) for g in MRAC_SCAN]
    g, s, lam = (jnp.asarray([c[i + 1] for c in configs]) for i in range(3))
    res_all = jax.tree.map(np.asarray, fn(g, s, lam))
    res = jax.tree.map(lambda v: v[: len(FIG4)], res_all)
    rows = []
    for i, (name, gamma, sigma, lm) in enumerate(FIG4):
        rows.append(
            {
                "scheme": name,
                "gamma": gamma,
                "sigma": sigma,
                "lambda": lm,
                "hf_energy": float(res["hf_energy"][i]),
                "sse_v": float(res["sse"][i][0]),
                "sse_T": float(res["sse"][i][1]),
                "sse_before_v": float(res["sse_before"][i][0]),
                "sse_before_T": float(res["sse_before"][i][1]),
                "settle_ms": float(res["settle_ms"][i]),
                "reject_ms": float(res["reject_ms"][i]),
                "u_cmd_min": res["u_cmd_min"][i].tolist(),
                "u_cmd_max": res["u_cmd_max"][i].tolist(),
                "e_late_max": float(res["e_late_max"][i]),
            }
        )
    figures: dict[str, Any] = {"dt_ms": DT, "horizon_ms": horizon_ms, "t_dist_ms": t_dist_ms, "fig4": rows}
    lo, hi = np.asarray(PLASMA_U_MIN), np.asarray(PLASMA_U_MAX)

    def within_limits(u_cmd_min, u_cmd_max) -> bool:
        return bool(np.all(np.asarray(u_cmd_min) >= lo) and np.all(np.asarray(u_cmd_max) <= hi))

    inside = all(within_limits(r["u_cmd_min"], r["u_cmd_max"]) for r in rows)
    k = len(FIG4)
    scan = [
        {
            "gamma": gamma,
            "e_late_max": float(res_all["e_late_max"][k + i]),
            "inputs_inside": within_limits(res_all["u_cmd_min"][k + i], res_all["u_cmd_max"][k + i]),
        }
        for i, gamma in enumerate(MRAC_SCAN)
    ]
    figures["mrac_scan"] = scan
    leaves = [r["gamma"] for r in scan if not r["inputs_inside"]]
    scan_text = (
        f"inputs leave the limits from gamma = {leaves[0]:g} (max ||e|| {scan[-1]['e_late_max']:.3g} at "
        f"{scan[-1]['gamma']:g})"
        if leaves
        else "inside the limits"
    )
    hf = [r["hf_energy"] for r in rows]
    sse = [max(r["sse_v"] / BAND[0], r["sse_T"] / BAND[1]) for r in rows]  # in units of BAND
    mr = rows[8]
    bound = 2 * d_eff_max  # eq. (15) with P~ = Q = I
    e_max = max(r["e_late_max"] for r in rows)
    claims = [
        ("MRAC: HF input energy grows with gamma (1 < 5 < 20)", f"{hf[0]:.3g} < {hf[1]:.3g} < {hf[2]:.3g}",
         hf[0] < hf[1] < hf[2]),
        ("MRAC: gamma = 20 oscillates at high frequency (HF >= 10x gamma = 5)", f"ratio {hf[2] / hf[1]:.3g}",
         hf[2] >= 10 * hf[1]),
        ("MRAC: gamma = 20 becomes unstable",
         f"bounded: max ||e|| {rows[2]['e_late_max']:.3g} after t_dist/2, SSE {sse[2]:.3g} x BAND; "
         f"scan of gamma {', '.join(f'{v:g}' for v in MRAC_SCAN)}: {scan_text}",
         not (np.isfinite(rows[2]["e_late_max"]) and sse[2] < 1.0)),
        ("MRAC: small gamma slow (settle gamma=1 > gamma=5)",
         f"{rows[0]['settle_ms']:.3g} vs {rows[1]['settle_ms']:.3g} ms",
         rows[0]["settle_ms"] > rows[1]["settle_ms"]),
        ("R-MRAC: steady-state error grows with sigma (1e4 < 1e6 < 1e8)",
         f"{sse[3]:.3g} < {sse[4]:.3g} < {sse[5]:.3g} (x BAND)", sse[3] < sse[4] < sse[5]),
        ("R-MRAC: HF energy falls as sigma grows (1e4 > 1e8)", f"{hf[3]:.3g} > {hf[5]:.3g}", hf[3] > hf[5]),
        ("MR-MRAC lambda=1: less HF energy than MRAC gamma=20", f"{hf[8]:.3g} vs {hf[2]:.3g}", hf[8] < hf[2]),
        ("MR-MRAC lambda=1: no steady-state error (< BAND)",
         f"{sse[8]:.3g} x BAND (R-MRAC 1e8: {sse[5]:.3g})", sse[8] < 1.0),
        ("MR-MRAC lambda=1: rejects the step within 20 ms",
         f"{mr['reject_ms']:.3g} ms (MRAC gamma=20: {rows[2]['reject_ms']:.3g})", mr["reject_ms"] <= 20.0),
        ("all 9 runs: commanded inputs inside the limits", "yes" if inside else "no", inside),
        ("eq. 15: ||e|| < 2 lmax(P) d_max / lmin(Q) after the transient",
         f"{e_max:.3g} < {bound:.4g} (d incl. plant offset)", e_max < bound),
    ]  # fmt: skip
    figures["claims"] = [{"claim": c, "measured": m, "holds": bool(h)} for c, m, h in claims]
    figures["eq15"] = {
        "bound": bound,
        "d_max_including_plant_offset": d_eff_max,
        "d_max_disturbance_only": d_only_max,
        "bound_disturbance_only": 2 * d_only_max,
        "max_error_norm_after_half_t_dist": e_max,
    }
    return figures, {"fig4": res}


def table(figures: dict[str, Any]) -> str:
    """The Fig. 4 numbers and the claims table as text."""
    rows = [
        [r["scheme"], r["gamma"], r["sigma"], r["lambda"], r["hf_energy"], r["sse_v"], r["sse_T"],
         r["settle_ms"], r["reject_ms"]]
        for r in figures["fig4"]
    ]  # fmt: skip
    head = [
        "scheme",
        "gamma",
        "sigma",
        "lambda",
        "HF energy",
        "SSE v m/s",
        "SSE T K",
        "settle ms",
        "reject ms",
    ]
    text = format_table(head, rows, f"Fig. 4: plasma spray, {figures['horizon_ms']:g} ms, step at "
                        f"{figures['t_dist_ms']:g} ms (band {BAND[0]:g} m/s, {BAND[1]:g} K)")  # fmt: skip
    claims = [[c["claim"], c["measured"], c["holds"]] for c in figures["claims"]]
    return text + "\n\n" + format_table(["claim (Sec. 4)", "measured", "holds"], claims, "Claims")


def plot_fig4(traces: dict[str, Any], out: Path, t_dist_ms: float | None = None) -> Path:
    """``mrmrac_fig4.png``: 3 columns like Fig. 4 (outputs, then inputs, against time); rows share their
    y axis so that the columns compare. ``t_dist_ms`` (default ``traces.get("t_dist_ms")``) marks the
    injection-velocity step."""
    from .._plotting import mark_times, pyplot

    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    names = PLOT_LABELS
    res = traces["fig4"]
    t_dist_ms = traces.get("t_dist_ms") if t_dist_ms is None else t_dist_ms
    t = np.arange(res["y"].shape[1]) * DT * 10
    fig, axes = plt.subplots(5, 3, figsize=(14, 13.5), sharex=True, sharey="row")
    for i, (_, gamma, sigma, lam) in enumerate(FIG4):
        col = i // 3
        label = {0: f"gamma = {gamma:g}", 1: f"sigma = {sigma:g}", 2: f"lambda = {lam:g}"}[col]
        for j in range(2):
            axes[j, col].plot(t, res["y"][i, :, j], color=f"C{i % 3}", label=label)
        for j in range(3):
            axes[2 + j, col].plot(t, res["u"][i, :, j], color=f"C{i % 3}", label=label)
    for col in range(3):
        for j in range(2):
            axes[j, col].axhline(R_DES[j], color="k", ls="--", lw=0.8, label="target" if j == 0 else None)
        if t_dist_ms is not None:
            mark_times(axes[:, col], [(t_dist_ms, "injection step")], [axes[0, col]])
    for col, title in enumerate(["MRAC", "R-MRAC (gamma = 20)", "MR-MRAC (gamma = 20, sigma = 1e8)"]):
        axes[0, col].set_title(title)
        axes[0, col].legend(fontsize=8, loc="lower right")
        axes[-1, col].set_xlabel("t [ms]")
    for j, n in enumerate(names):
        axes[j, 0].set_ylabel(n)
    for a in axes.flat:
        a.grid(alpha=0.3)
    when = f"at t = {t_dist_ms:g} ms" if t_dist_ms is not None else "at t_dist"
    fig.suptitle(
        f"Fig. 4: plasma spray, +{INJECTION_STEP:g} cm/s injection-velocity step {when}; rates of eq. (32) "
        "(Lambda = gamma diag(1e-8, 1e-10, 1e-9)); rows: outputs v, T, then inputs",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    path = out / "mrmrac_fig4.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
