"""Case study G: MPC vs decoupled PI on the natural-gas sweetening absorber (seed 000, ch. 7).

The chapter compares a decentralised PID with a decoupler (Sec. 3.3.1-3.3.2, IMC tuning) and an MPC
(Sec. 3.3.3, eq 6: tracking error plus ``beta`` times the moves, normal and aggressive) on the 2x2
FOPDT model of its Table 1 (:class:`jaxctl.plants.GasSweeteningAbsorber`, time in minutes), and
tabulates the IAE of each output (Table 2). It gives neither the scenario behind Table 2 nor the
controllers' numbers; this study chooses them (each a constant below or an argument of :func:`run`):

- Plant and model: the exact ZOH model at :data:`DT` = 1 min with the dead times as shift registers
  (16 states). Deviation variables; inputs and the gas flow as fractions of their nominal values
  (a 10 % step is 0.1), ``y1`` in mol/m^3 about its 2.5 set point.
- Scenario (:data:`EVENTS`): the +-10 % steps of Sec. 4, one after the other, each given
  :data:`EVENT_SPACING` min to settle: the acid-gas set point 2.5 -> 2.25 mol/m^3, then unmeasured
  load steps of +10 % solvent flow, -10 % solvent concentration and +10 % natural-gas flow (each
  enters where its variable does, so the solvent loads pass the inputs' dead times).
- PI (:func:`decoupled_pi`): the standard static decoupler (``d12 = -K12/K11``, ``d21 = -K21/K22``;
  the text prints ``d21 = -G12/G11``), then one PI per decoupled loop, tuned by the IMC rule of
  Skogestad (SIMC, ``tau_c = theta``) on an FOPDT fit (two-point method) of that loop's step response.
- MPC (:func:`mpc`): :func:`jaxctl.controllers.linear_mpc` on the same model, output feedback with the
  offset-free disturbance model, horizon :data:`HORIZON`, ``Q = I`` on the outputs and eq 6's move
  weight ``R_delta = beta S`` with ``S`` the inputs' squared gain-column norms (so ``beta`` weighs a
  move by its steady effect on the outputs); ``beta`` = :data:`BETA` (normal, aggressive), and
  :func:`beta_sweep` for the trade-off between them.

The model's gains make the solvent concentration a weak input (``K12``, ``K22`` are three orders
below ``K11``, ``K21``): holding the throughput while the acid gas moves takes ``u2`` at tens of
times its nominal value, for every controller here. The text gives no input limits, so none are set.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._controller import Controller
from .._internal.report import format_table
from .._plant import state_space
from .._simulate import simulate
from ..controllers import linear_mpc, pid
from ..plants import GasSweeteningAbsorber
from ._plotting import mark_times, pyplot
from ._result import Claim, StudyResult

__all__ = ["decoupled_pi", "decoupler", "fopdt_fit", "iae", "mpc", "pi_tuning", "run", "scenario"]

#: Sample time (min).
DT = 1.0
#: Minutes from one event to the next (and before the first).
EVENT_SPACING = 120
#: The events: (name, reference step (y1, y2), load step (solvent flow, solvent conc., gas flow)).
EVENTS = (
    ("y1 set point -10 %", (-0.25, 0.0), (0.0, 0.0, 0.0)),
    ("+10 % solvent flow", (0.0, 0.0), (0.1, 0.0, 0.0)),
    ("-10 % solvent concentration", (0.0, 0.0), (0.0, -0.1, 0.0)),
    ("+10 % natural-gas flow", (0.0, 0.0), (0.0, 0.0, 0.1)),
)
#: The MPC observer's disturbance model (the loads act at the inputs).
DISTURBANCE = "input"
#: MPC horizon (samples of DT).
HORIZON = 30
#: Eq 6's move weight ``beta`` of the normal and the aggressive MPC.
BETA = {"mpc": 1.0, "mpc_aggressive": 0.05}
#: The move weights of the sweep that shows how IAE trades against ``beta``.
BETA_SWEEP = (3.0, 1.0, 0.3, 0.1, 0.03, 0.01)
#: Table 2 of the chapter: IAE (concentration, throughput) per controller.
PAPER_IAE = {"pid": (3.49, 3.23), "mpc": (1.69, 1.47), "mpc_aggressive": (0.91, 0.80)}
CONTROLLERS = ("pid", "mpc", "mpc_aggressive")
LABELS = {"pid": "decoupled PI (SIMC)", "mpc": "MPC", "mpc_aggressive": "MPC, aggressive"}
COLORS = {"pid": "C0", "mpc": "C1", "mpc_aggressive": "C2", "reference": "k"}


class Scenario(NamedTuple):
    """Reference ``(T, 2)`` and loads ``(T, 3)`` per sample, and the event times ``(n_events,)`` (min)."""

    reference: jax.Array
    loads: jax.Array
    times: np.ndarray


def scenario(spacing: int = EVENT_SPACING) -> Scenario:
    """The events of :data:`EVENTS`, ``spacing`` min apart, as step signals (deviations, cumulative)."""
    steps = spacing * (len(EVENTS) + 1)
    k = np.arange(steps)[:, None]
    times = spacing * np.arange(1, len(EVENTS) + 1)
    ref = sum(np.where(k >= t, np.asarray(e[1]), 0.0) for t, e in zip(times, EVENTS, strict=True))
    loads = sum(np.where(k >= t, np.asarray(e[2]), 0.0) for t, e in zip(times, EVENTS, strict=True))
    return Scenario(jnp.asarray(ref), jnp.asarray(loads), times * DT)


def simulation_plant(absorber: GasSweeteningAbsorber | None = None):
    """The discrete plant with the loads as its disturbance ``(solvent flow, solvent conc., gas flow)``:
    the solvent loads enter with the inputs (through their dead times), the gas flow through ``E``."""
    sys = (absorber or GasSweeteningAbsorber()).discretize(DT)
    return state_space(sys.A, sys.B, sys.C, E=jnp.concatenate([sys.B, sys.E], axis=1), dt=DT)


def decoupler(absorber: GasSweeteningAbsorber | None = None) -> jax.Array:
    """Static decoupler ``D (2, 2)``, ``u = D v``, with ``K D`` diagonal: ``d12 = -K12/K11``,
    ``d21 = -K21/K22``."""
    K = (absorber or GasSweeteningAbsorber()).static_gain
    return jnp.array([[1.0, -K[0, 1] / K[0, 0]], [-K[1, 0] / K[1, 1], 1.0]])


def fopdt_fit(t, y) -> tuple[float, float, float]:
    """``(K, T, theta)`` of a unit-step response ``y(t)`` by the two-point method (the times ``t28``,
    ``t63`` of ``1 - e^{-1/3}`` and ``1 - e^{-1}`` of the final value): ``T = 1.5 (t63 - t28)``,
    ``theta = t63 - T``; exact for an FOPDT. ``y`` must have settled."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    K = y[-1]
    frac = y / K

    def crossing(level):
        i = int(np.argmax(frac >= level))
        return t[i - 1] + (level - frac[i - 1]) * (t[i] - t[i - 1]) / (frac[i] - frac[i - 1])

    t28, t63 = crossing(1.0 - np.exp(-1.0 / 3.0)), crossing(1.0 - np.exp(-1.0))
    T = 1.5 * (t63 - t28)
    return float(K), float(T), float(max(t63 - T, 0.0))


def pi_tuning(K: float, T: float, theta: float, tau_c: float | None = None) -> tuple[float, float]:
    """SIMC PI of an FOPDT loop: ``kp = T / (K (tau_c + theta))``, ``tau_i = min(T, 4 (tau_c + theta))``
    (``tau_c = theta`` by default, Skogestad's tight-but-robust choice). Returns ``(kp, tau_i)``."""
    tau_c = theta if tau_c is None else tau_c
    return T / (K * (tau_c + theta)), min(T, 4.0 * (tau_c + theta))


def decoupled_loops(absorber: GasSweeteningAbsorber | None = None, minutes: int = 400):
    """FOPDT fits ``[(K, T, theta), ...]`` of the two diagonal loops of ``G D`` (unit steps in ``v``)."""
    plant = simulation_plant(absorber)
    D = decoupler(absorber)
    fits = []
    for i in range(2):
        u = jnp.broadcast_to(D[:, i], (minutes, 2))
        x, ys = jnp.zeros(plant.A.shape[0]), []
        for k in range(minutes):  # open loop; small and run once
            ys.append(plant.C @ x)
            x = plant.A @ x + plant.B @ u[k]
        y = np.asarray(jnp.stack(ys))[:, i]
        fits.append(fopdt_fit(np.arange(minutes) * DT, y))
    return fits


def decoupled_pi(absorber: GasSweeteningAbsorber | None = None) -> tuple[Controller, dict[str, Any]]:
    """The decentralised PI with the static decoupler: ``v = PI(r - y)`` per loop, ``u = D v``.

    Returns the controller and its design ``{"fopdt": [(K, T, theta)] * 2, "kp": [..], "tau_i": [..]}``.
    """
    fits = decoupled_loops(absorber)
    gains = [pi_tuning(*f) for f in fits]
    kp = jnp.array([g[0] for g in gains])
    tau_i = jnp.array([g[1] for g in gains])
    loops = pid(kp, kp / tau_i, dt=DT, anti_windup="none")
    D = decoupler(absorber)

    def step(state, y, r, t):
        v, state = loops.step(state, y, r, t)
        return D @ v, state

    design = {"fopdt": [list(f) for f in fits], "kp": kp.tolist(), "tau_i": tau_i.tolist()}
    return Controller(loops.init, step), design


def mpc(beta: float, absorber: GasSweeteningAbsorber | None = None) -> Controller:
    """Offset-free output-feedback MPC of the absorber with eq 6's move weight ``beta`` (see the module
    docstring); a small input weight about the steady-state target keeps ``R`` positive definite."""
    sys = (absorber or GasSweeteningAbsorber()).discretize(DT)
    K = (absorber or GasSweeteningAbsorber()).static_gain
    S = jnp.diag(jnp.sum(K**2, axis=0))  # steady output effect of a unit move, squared
    return linear_mpc(
        sys.A, sys.B, jnp.eye(2), 1e-4 * S, HORIZON, C=sys.C, R_delta=beta * S, disturbance=DISTURBANCE
    )


def iae(y, r, dt: float = DT) -> np.ndarray:
    """Integral of absolute error per output, ``sum_k |y_k - r_k| dt`` ``(n_y,)`` (rectangle rule, as
    sampled)."""
    return np.sum(np.abs(np.asarray(y) - np.asarray(r)), axis=0) * dt


def _closed_loops(spacing: int):
    plant, sc = simulation_plant(), scenario(spacing)
    pi_ctrl, design = decoupled_pi()
    ctrls = {"pid": pi_ctrl} | {name: mpc(b) for name, b in BETA.items()}
    steps = sc.reference.shape[0]
    loops = {n: simulate(plant, c, jnp.zeros(plant.A.shape[0]), sc.reference, sc.loads, steps=steps)
             for n, c in ctrls.items()}  # fmt: skip
    return loops, sc, design


def beta_sweep(betas=BETA_SWEEP, spacing: int = EVENT_SPACING) -> np.ndarray:
    """IAE ``(len(betas), 2)`` of the MPC over the scenario for each move weight (one ``vmap``)."""
    plant, sc = simulation_plant(), scenario(spacing)

    def one(beta):
        tr = simulate(plant, mpc(beta), jnp.zeros(plant.A.shape[0]), sc.reference, sc.loads,
                      steps=sc.reference.shape[0])  # fmt: skip
        return jnp.sum(jnp.abs(tr.y - tr.r), axis=0) * DT

    return np.asarray(jax.jit(jax.vmap(one))(jnp.asarray(betas, float)))


def run(
    spacing: int = EVENT_SPACING,
    sweep: tuple[float, ...] = BETA_SWEEP,
    out: str | Path | None = "jaxctl-out",
    progress: bool = True,
) -> StudyResult:
    """Run the study; returns a :class:`~jaxctl.studies.StudyResult` named ``"gas-sweetening"``.

    Figures (``--json``): ``iae`` ``{"pid": [c, t], "mpc": [c, t], "mpc_aggressive": [c, t]}`` (the
    acid-gas concentration and the throughput, over the whole scenario), ``paper_iae`` (Table 2),
    ``iae_per_event`` (the same per event), ``pi_design`` (FOPDT fits and PI gains), ``beta``,
    ``qp_failures`` per MPC, ``beta_sweep`` (``{"beta": [..], "iae": [[c, t], ..]}``, the MPC at
    each move weight of ``sweep``; empty to skip), ``events`` and ``spacing_min``.
    """
    say = print if progress else (lambda *a, **k: None)
    say(f"[gas-sweetening] PI and two MPCs over {len(EVENTS)} events, {spacing} min apart", flush=True)
    loops, sc, design = _closed_loops(spacing)
    iae_all = {n: iae(tr.y, tr.r).tolist() for n, tr in loops.items()}
    edges = [0, *(int(t / DT) for t in sc.times[1:]), sc.reference.shape[0]]
    per_event = {n: [iae(tr.y[a:b], tr.r[a:b]).tolist() for a, b in zip(edges[:-1], edges[1:], strict=True)]
                 for n, tr in loops.items()}  # fmt: skip
    failures = {n: int(loops[n].controller_state.failures[-1]) for n in BETA}
    if sweep:
        say(f"[gas-sweetening] MPC at {len(sweep)} move weights (one vmap)", flush=True)
    swept = beta_sweep(sweep, spacing).tolist() if sweep else []
    figures: dict[str, Any] = {
        "iae": iae_all,
        "paper_iae": {k: list(v) for k, v in PAPER_IAE.items()},
        "iae_per_event": per_event,
        "pi_design": design,
        "beta": dict(BETA),
        "qp_failures": failures,
        "beta_sweep": {"beta": list(sweep), "iae": swept},
        "events": [e[0] for e in EVENTS],
        "spacing_min": spacing,
    }
    ratio = [iae_all["pid"][i] / iae_all["mpc"][i] for i in range(2)]
    order = all(iae_all["pid"][i] > iae_all["mpc"][i] > iae_all["mpc_aggressive"][i] for i in range(2))
    claims = (
        Claim(
            "ordering",
            "IAE: PID > MPC > aggressive MPC on both outputs (Table 2)",
            "concentration {:.3g} > {:.3g} > {:.3g}; throughput {:.3g} > {:.3g} > {:.3g}".format(
                *(iae_all[n][0] for n in CONTROLLERS), *(iae_all[n][1] for n in CONTROLLERS)
            ),
            order,
        ),
        Claim(
            "mpc_halves_pid_iae",
            "MPC has at most half the IAE of the PID on both outputs (Table 2: 2.1x and 2.2x)",
            f"PID / MPC = {ratio[0]:.2f} (concentration), {ratio[1]:.2f} (throughput)",
            min(ratio) >= 2.0,
        ),
    )
    rows = [[LABELS[n], *iae_all[n], *PAPER_IAE[n]] for n in CONTROLLERS]
    table = format_table(
        ["controller", "IAE conc.", "IAE throughput", "paper conc.", "paper throughput"],
        rows,
        f"Study G: IAE over the {len(EVENTS)} events of Sec. 4 ({spacing} min apart; the paper's scenario"
        " is not given, so only the ordering and ratios compare)",
    )
    if sweep:
        table += "\n\n" + format_table(
            ["beta", "IAE conc.", "IAE throughput", "PID/MPC conc.", "PID/MPC throughput"],
            [
                [b, *v, iae_all["pid"][0] / v[0], iae_all["pid"][1] / v[1]]
                for b, v in zip(sweep, swept, strict=True)
            ],
            "MPC move weight beta (eq 6) against IAE",
        )
    plots = ()
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        plots = (plot_responses(loops, sc, out / "gas_sweetening_responses.png"),)
        if sweep:
            plots += (plot_sweep(sweep, swept, iae_all, out / "gas_sweetening_beta.png"),)
    return StudyResult("gas-sweetening", figures, claims, table, plots)


def plot_responses(loops: dict, sc: Scenario, path) -> str:
    """Both outputs and both inputs of every controller over the scenario, events marked."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    t = np.asarray(loops["pid"].t)
    for n in CONTROLLERS:
        tr = loops[n]
        for i in range(2):
            axes[i].plot(t, np.asarray(tr.y[:, i]), color=COLORS[n], label=LABELS[n])
            axes[2 + i].plot(t, np.asarray(tr.u[:, i]), color=COLORS[n], label=LABELS[n])
    for i in range(2):
        axes[i].plot(t, np.asarray(sc.reference[:, i]), color=COLORS["reference"], ls="--", lw=1.0,
                     label="set point")  # fmt: skip
    axes[0].set(
        ylabel="acid gas y1 (mol/m^3,\ndeviation from 2.5)", title="Gas-sweetening absorber: closed loops"
    )
    axes[1].set(ylabel="throughput y2\n(deviation, model units)")
    axes[2].set(ylabel="solvent flow u1\n(fraction of nominal)")
    axes[3].set(ylabel="solvent conc. u2\n(fraction of nominal)", xlabel="time (min)")
    mark_times(axes, [(float(tt), e[0]) for tt, e in zip(sc.times, EVENTS, strict=True)], [axes[0]])
    axes[0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)


def plot_sweep(betas, swept, iae_all: dict, path) -> str:
    """IAE of each output against the MPC move weight ``beta``, the PI's IAE and half of it marked."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    v = np.asarray(swept)
    for i, (a, name) in enumerate(zip(axes, ("acid-gas concentration y1", "throughput y2"), strict=True)):
        a.plot(betas, v[:, i], "o-", color=COLORS["mpc"], label="MPC")
        a.axhline(iae_all["pid"][i], color=COLORS["pid"], label=LABELS["pid"])
        a.axhline(iae_all["pid"][i] / 2, color=COLORS["pid"], ls="--", label="half the PI's IAE")
        for n in BETA:
            a.plot([BETA[n]], [iae_all[n][i]], "s", color=COLORS[n], label=f"{LABELS[n]} (beta {BETA[n]:g})")
        a.set(xscale="log", xlabel="move weight beta (eq 6)", ylabel="IAE", title=name, ylim=(0, None))
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)
