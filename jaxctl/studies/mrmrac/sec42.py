"""Case study A, Section 4.2: MRAC vs MR-MRAC with the adaptation rates of eq. (33) (plasma spray).

Builds on :mod:`jaxctl.studies.mrmrac` (plant, start, reference model, disturbance model, metrics) and
runs ``Lambda = diag(2e-8, 2e-10, 5e-9)`` (:data:`~jaxctl.studies.mrmrac.LAMBDA_42`) for

- **Fig. 5**: set-point steps at ``t1 = 0.3 horizon`` (case a: v up 5 m/s and T down 50 K; case b: the
  opposite) followed by Fig. 4's injection-velocity step at ``t2 = 0.6 horizon``, each with MRAC
  (``sigma = lam = 0``) and MR-MRAC (``sigma = 1e8``, ``lam = 1``);
- **Fig. 6**: MR-MRAC under combined disturbances, five sines near 0.5 rad/ms on the injection velocity
  from ``t1`` plus an arc-voltage step of -2 V with a 0.3 V sine from ``t2``, against the quasi-static
  open-loop output shift ``-A^{-1} d(t)``.

:func:`jaxctl.studies.mrmrac.run` calls :func:`run_sec42` and :func:`plot_sec42` (``sec42_horizon_ms``).
Choices where the text is silent are those of :mod:`jaxctl.studies.mrmrac`; the oscillation index of
Fig. 5 is :func:`osc_energy` of the temperature (energy above the reference-model bandwidth).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ... import metrics, signals
from ...plants import PLASMA_U_MAX, PLASMA_U_MIN
from . import common as M

__all__ = ["osc_energy", "plot_sec42", "run_sec42", "sec42_fn"]


def osc_energy(x: jax.Array) -> jax.Array:
    """Energy (K^2 ms) of ``x (T,)`` above the reference-model bandwidth 0.5 rad/ms (even extension)."""
    z = jnp.concatenate([x, x[::-1]])
    return metrics.high_frequency_energy(z, M.DT, 0.5) / 2


def sec42_fn(horizon_ms: float):
    """Fig. 5 (set-point steps + injection step, MRAC vs MR-MRAC) and Fig. 6 (combined disturbances).

    Returns:
        ``(cases, fig5, fig6, (t1, t2))``: the Fig. 5 cases ``{name: (dr (2,), injection step)}``, the
        jitted ``vmap`` of ``fig5(dr, sigma, lam)``, the jitted ``fig6(sigma, lam)`` and the event times.
    """
    plant, y0 = M.plant_and_start()
    steps = int(round(horizon_ms / M.DT))
    t1, t2 = 0.3 * horizon_ms, 0.6 * horizon_ms
    cases = {  # (set-point change at t1 (dv, dT), injection step at t2)
        "a: v up, T down": (np.array([5.0, -50.0]), M.INJECTION_STEP),
        "b: v down, T up": (np.array([-5.0, 50.0]), M.INJECTION_STEP),
    }
    lam42 = jnp.asarray(M.LAMBDA_42)

    def fig5(dr, sigma, lam):
        ref = signals.constant(M.R_DES) + signals.step(t1, jnp.concatenate([dr, jnp.zeros(1)]))
        dist = M.disturbance(plant, injection=signals.step(t2, M.INJECTION_STEP))
        traj = M.closed_loop(plant, y0, lam42, sigma, lam, ref, dist, steps)
        cs = traj.controller_state
        k1 = int(round(t1 / M.DT))
        return {
            "y": traj.y[::10],
            "y_m": cs.y_m[::10],
            "u": cs.u[::10],
            "max_abs_e": jnp.max(jnp.abs(cs.e[k1:]), axis=0),
            "iae_e": metrics.iae(cs.e[k1:], M.DT),
            "t_osc": osc_energy(traj.y[k1:, 1]),
            "hf_energy": M.hf_energy(cs.u),
            "u_cmd_min": jnp.min(cs.u, axis=0),
            "u_cmd_max": jnp.max(cs.u, axis=0),
        }

    inj = signals.SumOfSines(  # base 1100 cm/s + five sines near 0.5 rad/ms (the offset is the change)
        jnp.array([[30.0], [20.0], [25.0], [15.0], [10.0]]),
        jnp.array([[0.42], [0.47], [0.5], [0.55], [0.61]]),
        jnp.array([[0.0], [1.0], [2.0], [3.0], [4.0]]),
        jnp.zeros(1),
        jnp.asarray(t1),
    )
    arc = signals.step(t2, -2.0) + signals.sine(0.5, 0.3, t0=t2)

    def fig6(sigma, lam):
        dist = M.disturbance(plant, injection=inj, arc=arc)
        traj = M.closed_loop(plant, y0, lam42, sigma, lam, signals.constant(M.R_DES), dist, steps)
        err = traj.y - jnp.asarray(M.R_DES[:2])
        k1 = int(round(t1 / M.DT))
        dy_open = jax.vmap(lambda t: -jnp.linalg.solve(plant.A, dist(t)))(traj.t)  # quasi-static open loop
        return {
            "y": traj.y[::10],
            "u": traj.controller_state.u[::10],
            "dy_open": dy_open[::10],
            "max_abs_err": jnp.max(jnp.abs(err[k1 + int(10 / M.DT) :]), axis=0),
            "max_abs_open": jnp.max(jnp.abs(dy_open[k1:]), axis=0),
            "u_cmd_min": jnp.min(traj.controller_state.u, axis=0),
            "u_cmd_max": jnp.max(traj.controller_state.u, axis=0),
        }

    return cases, jax.jit(jax.vmap(fig5)), jax.jit(fig6), (t1, t2)


def run_sec42(horizon_ms: float = 150.0) -> dict[str, Any]:
    """Figs. 5 and 6: 5 closed loops of ``horizon_ms`` (4 for Fig. 5, 1 for Fig. 6).

    Returns:
        ``{"sec42": {"fig5": rows, "fig6": {...}}, "claims": [claim dicts], "traces": {...}}``; the
        traces (``fig5``, ``fig6``, ``sec42_times``, ``cases``) are what :func:`plot_sec42` draws.
    """
    cases, f5, f6, (t1, t2) = sec42_fn(horizon_ms)
    drs = jnp.asarray(np.repeat(np.stack([c[0] for c in cases.values()]), 2, axis=0))
    sig = jnp.asarray([0.0, 1e8] * len(cases))
    lms = jnp.asarray([0.0, 1.0] * len(cases))
    r5 = jax.tree.map(np.asarray, f5(drs, sig, lms))
    r6 = jax.tree.map(np.asarray, f6(jnp.asarray(1e8), jnp.asarray(1.0)))
    fig5_rows = []
    for i, case in enumerate(np.repeat(list(cases), 2)):
        fig5_rows.append({
            "case": str(case), "scheme": "MRAC" if i % 2 == 0 else "MR-MRAC",
            "max_abs_e_v": float(r5["max_abs_e"][i][0]), "max_abs_e_T": float(r5["max_abs_e"][i][1]),
            "iae_e_T": float(r5["iae_e"][i][1]), "hf_energy": float(r5["hf_energy"][i]),
            "T_osc_energy": float(r5["t_osc"][i]),
        })  # fmt: skip
    sec42 = {
        "fig5": fig5_rows,
        "fig6": {
            "max_abs_err": r6["max_abs_err"].tolist(),
            "max_abs_open_loop_shift": r6["max_abs_open"].tolist(),
            "u_cmd_min": r6["u_cmd_min"].tolist(),
            "u_cmd_max": r6["u_cmd_max"].tolist(),
        },
    }
    lo, hi = np.asarray(PLASMA_U_MIN), np.asarray(PLASMA_U_MAX)
    damp = all(fig5_rows[2 * i + 1]["T_osc_energy"] < 0.5 * fig5_rows[2 * i]["T_osc_energy"]
               for i in range(len(cases)))  # fmt: skip
    osc = [r["T_osc_energy"] for r in fig5_rows]
    att = float(np.max(r6["max_abs_err"] / r6["max_abs_open"]))
    in6 = bool(np.all(r6["u_cmd_min"] >= lo) and np.all(r6["u_cmd_max"] <= hi))
    claims = [
        {"claim": "Fig. 5: MR-MRAC halves the T oscillation energy (>0.5 rad/ms) of MRAC, both cases",
         "measured": ", ".join(f"{osc[2 * i]:.3g} -> {osc[2 * i + 1]:.3g}" for i in range(len(cases)))
         + " K^2 ms", "holds": damp},
        {"claim": "Fig. 6: MR-MRAC attenuates combined disturbances (max error < open-loop shift)",
         "measured": f"worst channel ratio {att:.3g}", "holds": att < 1.0},
        {"claim": "Fig. 6: commanded inputs inside the limits", "measured": "yes" if in6 else "no",
         "holds": in6},
    ]  # fmt: skip
    traces = {"fig5": r5, "fig6": r6, "sec42_times": (t1, t2), "cases": list(cases)}
    return {"sec42": sec42, "claims": claims, "traces": traces}


def plot_sec42(traces: dict[str, Any], out: Path) -> list[Path]:
    """``mrmrac_fig5.png`` (one column per case) and ``mrmrac_fig6.png`` from :func:`run_sec42`'s traces."""
    from .._plotting import SCHEME_COLORS, mark_times, pyplot

    plt = pyplot()
    out.mkdir(parents=True, exist_ok=True)
    names, paths = M.PLOT_LABELS, []
    t1, t2 = traces["sec42_times"]
    r5 = traces["fig5"]
    t = np.arange(r5["y"].shape[1]) * M.DT * 10
    fig, axes = plt.subplots(5, 2, figsize=(12, 13.5), sharex=True)
    for i in range(r5["y"].shape[0]):
        col, label = i // 2, "MRAC" if i % 2 == 0 else "MR-MRAC"
        color = SCHEME_COLORS[label]
        for j in range(2):
            axes[j, col].plot(t, r5["y"][i, :, j], color=color, label=label)
            if i % 2:
                axes[j, col].plot(t, r5["y_m"][i, :, j], "k--", lw=0.8, label="reference model y_m")
        for j in range(3):
            axes[2 + j, col].plot(t, r5["u"][i, :, j], color=color, label=label)
        axes[0, col].set_title(traces["cases"][col])
    for col in range(2):
        mark_times(axes[:, col], [(t1, "set-point step"), (t2, "injection step")], [axes[0, col]])
        axes[-1, col].set_xlabel("t [ms]")
    for j, n in enumerate(names):
        axes[j, 0].set_ylabel(n)
    for a in axes.flat:
        a.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    axes[2, 0].legend(fontsize=8, loc="lower right")
    fig.suptitle(
        f"Fig. 5: MRAC (sigma = lambda = 0) vs MR-MRAC (sigma = 1e8, lambda = 1), rates of eq. (33); "
        f"set-point step at t = {t1:g} ms, +{M.INJECTION_STEP:g} cm/s injection step at t = {t2:g} ms",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    paths.append(out / "mrmrac_fig5.png")
    fig.savefig(paths[-1], dpi=100, bbox_inches="tight")
    plt.close(fig)
    r6 = traces["fig6"]
    c_mr, c_open = SCHEME_COLORS["MR-MRAC"], SCHEME_COLORS["open loop"]
    fig, axes = plt.subplots(5, 1, figsize=(8, 12.5), sharex=True)
    for j in range(2):
        axes[j].plot(t, M.R_DES[j] + r6["dy_open"][:, j], color=c_open, lw=1.0,
                     label="open loop, quasi-static: target - A^-1 d(t)")  # fmt: skip
        axes[j].plot(t, r6["y"][:, j], color=c_mr, label="MR-MRAC")
        axes[j].axhline(M.R_DES[j], color="k", ls="--", lw=0.8, label="target")
    for j in range(3):
        axes[2 + j].plot(t, r6["u"][:, j], color=c_mr, label="MR-MRAC (commanded)")
    for j, n in enumerate(names):
        axes[j].set_ylabel(n)
        axes[j].grid(alpha=0.3)
    mark_times(axes, [(t1, "injection sines on"), (t2, "arc -2 V step + sine")], [axes[0]])
    axes[0].legend(fontsize=8, loc="lower right")
    axes[2].legend(fontsize=8, loc="lower right")
    axes[-1].set_xlabel("t [ms]")
    fig.suptitle(
        "Fig. 6: MR-MRAC (sigma = 1e8, lambda = 1, rates of eq. 33) under combined disturbances:\n"
        f"five injection-velocity sines near 0.5 rad/ms from t = {t1:g} ms, arc-voltage -2 V step with a "
        f"0.3 V sine from t = {t2:g} ms",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    paths.append(out / "mrmrac_fig6.png")
    fig.savefig(paths[-1], dpi=100, bbox_inches="tight")
    plt.close(fig)
    return paths
