"""The demo: LQR versus PID versus open loop on a flexible two-mass drive, over many disturbances.

Plant (SI units, time in s): two carts coupled by a spring ``k`` and damper ``c``; the actuator force
``u`` (limited to ``+-u_max`` N) acts on cart 1, an unknown smooth random force ``d`` on cart 2; the
goal is to keep cart 2 at zero. State ``x = (p1, v1, p2, v2)``, full state measured. Each scenario draws
a disturbance (``jaxctl.signals.smooth_random``) and an initial offset from its PRNG key; all scenarios
of one controller run as one compiled program through :func:`jaxctl.sweep`, called twice: the first
call compiles and runs, the second only runs (``compile_s`` is their difference, ``run_s`` the second).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import metrics, signals
from .._internal.report import format_table
from .._plant import state_space
from .._simulate import simulate
from .._sweep import sweep
from ..controllers import pid, state_feedback
from ..lti import lqr
from ._result import StudyResult

M1, M2, SPRING, DAMPER, FRICTION = 1.0, 0.5, 40.0, 0.2, 0.5
U_MAX, D_MAX, BANDWIDTH = 5.0, 1.0, 5.0
DT, STEPS = 0.01, 1000


def two_mass_plant():
    """The flexible drive as a continuous :class:`~jaxctl.StateSpace` (force in N, position in m)."""
    k, c = SPRING, DAMPER
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-k / M1, -(c + FRICTION) / M1, k / M1, c / M1],
            [0.0, 0.0, 0.0, 1.0],
            [k / M2, c / M2, -k / M2, -c / M2],
        ]
    )
    B = np.array([[0.0], [1.0 / M1], [0.0], [0.0]])
    E = np.array([[0.0], [0.0], [0.0], [1.0 / M2]])
    return state_space(A, B, E=E)


def controllers(plant) -> dict[str, Any]:
    """Open loop, a collocated PID on cart 1's position, and LQR with the full state."""
    gain = lqr(plant.A, plant.B, jnp.diag(jnp.array([10.0, 1.0, 1e4, 10.0])), jnp.eye(1)).K
    return {
        "open loop": state_feedback(jnp.zeros((1, 4))),
        "PID (cart 1)": pid(60.0, 40.0, 8.0, DT, measured=[0], u_min=-U_MAX, u_max=U_MAX),
        "LQR (full state)": state_feedback(gain),
    }


def _scenario(plant, controller):
    def run(key):
        k_dist, k_x0 = jax.random.split(key)
        dist = signals.smooth_random(k_dist, 1, D_MAX, BANDWIDTH)
        x0 = jnp.zeros(4).at[2].set(jax.random.uniform(k_x0, (), minval=-0.05, maxval=0.05))
        traj = simulate(plant, controller, x0, None, dist, DT, STEPS, substeps=2, u_min=-U_MAX, u_max=U_MAX)
        p2 = traj.x[:, 2]
        return {
            "iae": metrics.iae(p2, DT),
            "peak": jnp.max(jnp.abs(p2)),
            "effort": metrics.control_effort(traj.u[:, 0], DT),
            "saturated": jnp.mean(jnp.abs(traj.u[:, 0]) >= U_MAX - 1e-9),
            "p2": p2[::10],
        }

    return run


def run(
    scenarios: int = 1000,
    out: str | Path | None = "jaxctl-out",
    progress: bool = True,
    seed: int = 0,
) -> StudyResult:
    """Run the demo; returns a :class:`~jaxctl.studies.StudyResult` named ``"demo"`` (figures
    ``"scenarios"``, ``"dt_s"``, ``"steps"``, ``"controllers"`` and, with ``out``, ``"plot"``; no claims)
    and writes ``demo.png`` into ``out`` unless ``out`` is None."""
    plant = two_mass_plant()
    keys = jax.random.split(jax.random.key(seed), scenarios)
    figures: dict[str, Any] = {
        "scenarios": scenarios,
        "dt_s": DT,
        "steps": STEPS,
        "controllers": {},
    }
    traces = {}
    for name, ctrl in controllers(plant).items():
        fn = _scenario(plant, ctrl)  # one function object: the second sweep reuses the compiled program
        start = time.perf_counter()
        sweep(fn, keys, chunk_size=500, progress=progress, label=f"{name} (compile + run)")
        first = time.perf_counter() - start
        start = time.perf_counter()
        res = sweep(fn, keys, chunk_size=500, progress=progress, label=f"{name} (run)")
        run_s = time.perf_counter() - start
        traces[name] = (res["p2"], res["iae"])
        figures["controllers"][name] = {
            "iae_median_m_s": float(np.median(res["iae"])),
            "iae_p95_m_s": float(np.percentile(res["iae"], 95)),
            "peak_p95_m": float(np.percentile(res["peak"], 95)),
            "effort_median_N2_s": float(np.median(res["effort"])),
            "saturated_fraction": float(np.mean(res["saturated"])),
            "seconds": first,  # compile + run (the first call), as before
            "compile_s": max(first - run_s, 0.0),
            "run_s": run_s,
        }
    text = table(figures)
    if out is not None:
        figures["plot"] = str(plot(traces, Path(out)))  # the key of the older dict result
    return StudyResult("demo", figures, (), text, [figures["plot"]] if out is not None else [])


def table(figures: dict[str, Any]) -> str:
    rows = [
        [
            name,
            f["iae_median_m_s"],
            f["iae_p95_m_s"],
            f["peak_p95_m"],
            f["effort_median_N2_s"],
            f["saturated_fraction"],
            f["compile_s"],
            f["run_s"],
        ]
        for name, f in figures["controllers"].items()
    ]
    headers = [
        "controller",
        "IAE p2 median",
        "IAE p2 p95",
        "peak |p2| p95",
        "effort median",
        "saturated",
        "compile s",
        "run s",
    ]
    title = (
        f"Two-mass drive, {figures['scenarios']} random disturbance scenarios of "
        f"{figures['steps'] * figures['dt_s']:g} s (IAE in m s, peak in m, effort in N^2 s)"
    )
    return format_table(headers, rows, title)


def plot(traces: dict[str, tuple[np.ndarray, np.ndarray]], out: Path) -> Path:
    """``demo.png``: cart 2's position under feedback (median, 5-95 % band) and the IAE histograms."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(12, 4.5))
    omitted = None
    all_iae = np.concatenate([iae for _, iae in traces.values()])
    bins = np.geomspace(all_iae.min(), all_iae.max(), 60)
    for i, (name, (p2, iae)) in enumerate(traces.items()):
        color = f"C{i}"
        hist.hist(iae, bins=bins, alpha=0.45, color=color, label=name)
        hist.hist(iae, bins=bins, histtype="step", color=color, lw=1.0)  # outline: overlaps stay readable
        if name == "open loop":  # drifts by metres: it would hide the closed loops
            omitted = (name, float(np.percentile(np.abs(p2), 95)))
            continue
        t = np.arange(p2.shape[1]) * DT * 10
        lo, med, hi = np.percentile(p2, [5, 50, 95], axis=0)
        ax.plot(t, 1e3 * med, color=color, label=name)
        ax.fill_between(t, 1e3 * lo, 1e3 * hi, color=color, alpha=0.15, label=f"{name}: 5-95 %")
        for edge in (lo, hi):
            ax.plot(t, 1e3 * edge, color=color, lw=0.6, alpha=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("cart 2 position [mm]")
    ax.set_title(f"{p2.shape[0]} disturbance scenarios: median and 5-95 % band")
    if omitted is not None:
        ax.text(0.01, 0.01, f"{omitted[0]} not shown: |p2| reaches {omitted[1]:.2g} m (95th pct.), see the "
                "IAE histogram", transform=ax.transAxes, fontsize=8, va="bottom", color="0.3")  # fmt: skip
    hist.set_xscale("log")
    hist.set_xlabel("IAE of cart 2 position [m s]")
    hist.set_ylabel("number of scenarios")
    hist.set_title("IAE per scenario")
    y0, y1 = ax.get_ylim()  # room for the legend above the bands and the note below them
    ax.set_ylim(y0 - 0.08 * (y1 - y0), y1 + 0.3 * (y1 - y0))
    ax.legend(fontsize=8, ncol=2, loc="upper right")
    hist.legend()
    for a in (ax, hist):
        a.grid(alpha=0.3)
    path = out / "demo.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path
