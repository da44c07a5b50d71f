"""Case study A: MRAC, R-MRAC and MR-MRAC for the atmospheric plasma spray process (seed 000, ch. 1).

Plant: :class:`jaxctl.plants.PlasmaSpray` with its documented defaults (the text publishes no ``A``,
``B`` or operating point; ``A = diag(-0.4, -0.25)`` per ms, ``B = -A G``), time in **ms**, sampled at
``DT = 0.01`` ms; inputs limited to ``PLASMA_U_MIN/MAX``. Controller: :func:`jaxctl.controllers.mrac`
with the reference model of eq. (30) (``A_m = -0.5 I``, ``B_m``), ``P~ = I`` (eq. 7 with ``Q = I``),
``sgn(l) = 1``, ``K0 = 0`` and ``L0`` of eq. (31), ``r = (v_des, T_des, 0)``.

Choices where the text is silent (all parameters of :func:`run` or module constants):

- Start: the plant rests at the steady state of the initial feed-forward ``u = L0 r`` (``y0 = (90.8,
  2750)``), the reference model starts at ``y0`` (eq. 30), targets ``v_des = 100`` m/s, ``T_des = 2700`` K.
- Disturbances act through ``d = -A dy`` where ``dy`` is the steady output shift they would cause in
  open loop: injection velocity ``dy = INJECTION_SENSITIVITY * dv_inj`` (per cm/s), arc voltage ``dy =
  ARC_SENSITIVITY * dV`` (per V). Fig. 4's disturbance is a +100 cm/s injection-velocity step at
  ``t_dist`` (open-loop shift ``(-3 m/s, -50 K)``).
- Metrics: "high-frequency energy" is ``metrics.high_frequency_energy`` of the inputs scaled to their
  ranges, above ``HF_CUTOFF = 2`` rad/ms (4x the reference-model bandwidth), on the even extension of the
  signal (so that the jump between its first and last samples leaks no spurious high frequencies);
  steady-state error is ``metrics.steady_state_error`` of ``y - y_des`` over the last 10 % of the run;
  rejection time is the time after ``t_dist`` after which ``|y - y_des|`` stays inside ``BAND`` (10 % of
  the open-loop shift of the Fig. 4 step).

Three claims do not hold with this plant (MRAC at ``gamma = 20`` stays bounded; MR-MRAC rejects the step in
31.5 ms, not 20 ms; Fig. 5's T oscillation energy is not halved). The paper's figures come from the LAVA-P
simulator, which is not published; its model eq. (1) is a matched first-order plant. MRAC does go unstable
with this plant, but only at some 100x the paper's rates: :data:`MRAC_SCAN`, run with Fig. 4, stays
bounded and inside the input limits at ``gamma = 100`` and ``1e3``; from ``gamma = 2e3`` the commanded
inputs leave their limits and at ``3e3`` the loop is in a saturated oscillation (max ``||e|| ~ 140``). Where
between depends on the plant's unpublished scales: the gains act through ``B``.

Tested and not adopted (scratch runs, December 2026, not part of the library): unmodelled dynamics do
not fix them. A first-order actuator lag ``tau`` (a sensor lag or an input dead time of similar size
acts alike) turns MRAC at ``gamma = 20`` into a sustained ~0.75 rad/ms limit cycle from
``tau ~ 0.65-0.7`` ms (Rohrs-type; ``gamma = 5`` and MR-MRAC with ``lambda = 1`` keep their SSE below
one band up to 1 ms), but R-MRAC at ``sigma = 1e4`` (leakage ``sigma Lambda ~ 2e-3``/ms) then oscillates
alike, which breaks "SSE grows with sigma" from 0.65 ms and "inputs inside the limits" from 0.8 ms, and
the rejection time grows (42 ms at 0.6 ms). No lag makes all 18 claims hold; 16 hold at ``tau = 0.6`` ms
only (0.55 and 0.65 ms each fail one more), where the MRAC oscillation still decays. Faster plant time
constants shorten the rejection (22.6 ms at 1 / 1.6 ms, 20.7 ms at 0.2 / 0.33 ms) but never to 20 ms;
Fig. 5 does not move (at ``Lambda`` of eq. 33 MRAC and MR-MRAC give nearly the same loop for every lag
tried).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import metrics, signals
from .._report import format_table
from .._simulate import simulate
from ..controllers._mrac import mrac
from ..plants import PLASMA_U_MAX, PLASMA_U_MIN, PlasmaSpray

DT = 0.01  # ms
A_M = np.array([[-0.5, 0.0], [0.0, -0.5]])  # eq. (30)
B_M = np.array([[0.5, 0.0, 0.5], [0.0, 0.5, 0.5]])  # eq. (30)
L0 = np.array([[0.0004, 0.0123, 0.0], [0.0001, 0.0031, 0.0], [0.0045, 0.1430, 0.0]])  # eq. (31)
LAMBDA_41 = np.array([1e-8, 1e-10, 1e-9])  # eq. (32), times gamma
LAMBDA_42 = np.array([2e-8, 2e-10, 5e-9])  # eq. (33)
R_DES = np.array([100.0, 2700.0, 0.0])  # (v_des m/s, T_des K, 0)
INJECTION_SENSITIVITY = np.array([-0.03, -0.5])  # open-loop (dv m/s, dT K) per cm/s of injection velocity
ARC_SENSITIVITY = np.array([0.4, 8.0])  # open-loop (dv m/s, dT K) per V of arc voltage
INJECTION_STEP = 100.0  # cm/s (Fig. 4, 5)
BAND = 0.1 * np.abs(INJECTION_SENSITIVITY * INJECTION_STEP)  # (0.3 m/s, 5 K)
HF_CUTOFF = 2.0  # rad/ms
PLOT_LABELS = ["v [m/s]", "T [K]", "P Ar [slm]", "Q H2 [slm]", "I [A]"]  # the panels of Figs. 4-6

FIG4 = (
    [("MRAC", 1.0, 0.0, 0.0), ("MRAC", 5.0, 0.0, 0.0), ("MRAC", 20.0, 0.0, 0.0)]
    + [("R-MRAC", 20.0, s, 0.0) for s in (1e4, 1e6, 1e8)]
    + [("MR-MRAC", 20.0, 1e8, lam) for lam in (1e-4, 1e-2, 1.0)]
)
#: MRAC (sigma = lambda = 0) at larger gamma, run with Fig. 4: where this plant's loop does go unstable
MRAC_SCAN = (1e2, 1e3, 2e3, 3e3)


def plant_and_start(plant: PlasmaSpray | None = None):
    """The plant and its start ``y0 (2,)``: the steady state under ``u = L0 r`` (see module doc)."""
    plant = PlasmaSpray() if plant is None else plant
    y0, _ = plant.equilibrium(jnp.asarray(L0 @ R_DES))
    return plant, y0


def disturbance(plant, injection=None, arc=None):
    """``d(t) (2,)`` (per ms) from injection-velocity ``dv_inj(t)`` (cm/s) and arc-voltage ``dV(t)`` (V)
    signals (``None``: absent), through ``d = -A dy`` with the module's sensitivities."""
    A = plant.A
    s_inj, s_arc = jnp.asarray(INJECTION_SENSITIVITY), jnp.asarray(ARC_SENSITIVITY)

    def d(t):
        dy = jnp.zeros(2)
        if injection is not None:
            dy = dy + s_inj * injection(t)[0]
        if arc is not None:
            dy = dy + s_arc * arc(t)[0]
        return -A @ dy

    return d


def closed_loop(plant, y0, Lambda, sigma, lam, reference, dist, steps: int):
    """One closed loop (traceable in ``Lambda (3,)``, ``sigma``, ``lam``); returns the Trajectory."""
    ctrl = mrac(A_M, B_M, Lambda, DT, sigma=sigma, lam=lam, L0=L0)
    return simulate(plant, ctrl, y0, reference, dist, DT, steps, u_min=PLASMA_U_MIN, u_max=PLASMA_U_MAX)


def hf_energy(u: jax.Array) -> jax.Array:
    """Oscillation index: energy above ``HF_CUTOFF`` of the range-scaled inputs ``u (T, 3)``, summed."""
    lo, hi = np.asarray(PLASMA_U_MIN), np.asarray(PLASMA_U_MAX)
    z = (u - lo) / (hi - lo)
    z = jnp.concatenate([z, z[::-1]], axis=0)  # even extension: periodic without a jump
    return jnp.sum(metrics.high_frequency_energy(z, DT, HF_CUTOFF)) / 2


def rejection_time(err: jax.Array, t_dist: float) -> jax.Array:
    """Time after ``t_dist`` from which ``|err| <= BAND`` holds to the end (``inf``: never)."""
    k0 = int(round(t_dist / DT))
    outside = jnp.any(jnp.abs(err[k0:]) > jnp.asarray(BAND), axis=1)
    n = outside.shape[0]
    last = n - 1 - jnp.argmax(outside[::-1])
    return jnp.where(
        outside[-1], jnp.inf, jnp.where(jnp.any(outside), (last + 1).astype(err.dtype) * DT, 0.0)
    )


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


def run(
    out: str | Path | None = "jaxctl-out",
    progress: bool = True,
    *,
    horizon_ms: float = 100.0,
    t_dist_ms: float = 50.0,
    sec42_horizon_ms: float | None = 150.0,
    sweep: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Reproduce Fig. 4 (and Figs. 5, 6 of :mod:`jaxctl.studies.mrmrac_sec42` unless ``sec42_horizon_ms``
    is None) as numbers and plots, then the dense sweep of :mod:`jaxctl.studies.mrmrac_sweep` and the
    gradient tuning of :mod:`jaxctl.studies.mrmrac_tuning`.

    Args:
        out: folder for ``mrmrac_fig4.png`` (and ``mrmrac_fig5.png``, ``mrmrac_fig6.png``,
            ``mrmrac_sweep.png``, ``mrmrac_tuning.png``); ``None``: none.
        progress: print a line per stage (and the sweep's progress bar) on stderr.
        horizon_ms: Fig. 4 run length (ms); ``t_dist_ms``: time of its injection-velocity step.
        sec42_horizon_ms: Section 4.2 run length (ms), or ``None`` to skip it.
        sweep: keyword arguments of :func:`jaxctl.studies.mrmrac_tuning.run_sweep_and_tuning`
            (``grid_values``, ``scenarios``, ``horizon_ms``, ``t_dist_ms``, ``tune_steps``,
            ``tune_scenarios``, ``chunk_size``, ``seed``); ``{}`` or ``None`` runs the defaults, ``False``
            skips the sweep. Default: Fig. 4's values as a 3 x 3 x 3 grid x 4 scenarios (108 closed loops
            of 60 ms) and 15 adam steps on 2 scenarios. Measured on the 2-core CPU this library is tested
            on (float64, December 2026): the whole default ``jaxctl reproduce mrmrac`` took 25 s on a quiet
            machine (Fig. 4 3.3 s, Sec. 4.2 3.0 s, sweep and tuning 14.9 s, the rest imports and
            compilation) and up to 74 s while other jobs shared the cores; with the 4 loops of
            :data:`MRAC_SCAN` added, 46 s on a quiet but slower day (Fig. 4 and the scan 5.4 s); the
            dense sweep ``sweep={"grid_values": mrmrac_sweep.FULL_GRID, "scenarios": 8}``
            (5 x 5 x 5 x 8 = 1,000 closed loops of 6,000 steps) took 12.8 s by itself (about 3 s of it
            compilation).

    Raises:
        ValueError: when float64 is off (the study refuses float32, see
            :func:`jaxctl.studies.mrmrac_sweep.require_float64`).

    Returns:
        Figures: ``"fig4"`` (one row per configuration), ``"mrac_scan"`` (MRAC at the larger gammas of
        :data:`MRAC_SCAN`: gamma, max error norm after ``t_dist/2``, inputs inside the limits), ``"claims"``
        (claim, measured, holds),
        ``"eq15"``, ``"sec42"``, ``"sweep"``, ``"best_grid_point"``, ``"tuning"``, ``"table"`` (text) and
        plot paths.
    """
    import sys

    from .mrmrac_sweep import require_float64

    require_float64()

    def say(msg):
        if progress:
            print(f"[mrmrac] {msg}", file=sys.stderr)

    start = time.perf_counter()
    fn, (d_eff_max, d_only_max) = _fig4_fn(horizon_ms, t_dist_ms)
    configs = FIG4 + [("MRAC", g, 0.0, 0.0) for g in MRAC_SCAN]
    g, s, lam = (jnp.asarray([c[i + 1] for c in configs]) for i in range(3))
    res_all = jax.tree.map(np.asarray, fn(g, s, lam))
    res = jax.tree.map(lambda v: v[: len(FIG4)], res_all)
    elapsed = time.perf_counter() - start
    say(
        f"Fig. 4 and the MRAC gamma scan: {len(configs)} closed loops of {horizon_ms:g} ms in {elapsed:.1f} s"
    )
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
    traces = {"fig4": res}
    if sec42_horizon_ms is not None:
        from . import mrmrac_sec42

        t0 = time.perf_counter()
        part = mrmrac_sec42.run_sec42(sec42_horizon_ms)
        say(f"Sec. 4.2: 5 closed loops of {sec42_horizon_ms:g} ms in {time.perf_counter() - t0:.1f} s")
        traces.update(part["traces"])
        figures["sec42"] = part["sec42"]
        figures["claims"] += part["claims"]
    sweep_table = ""
    if sweep is not False:
        from . import mrmrac_tuning

        t0 = time.perf_counter()
        part = mrmrac_tuning.run_sweep_and_tuning(out, progress, **(sweep or {}))
        say(f"sweep and tuning in {time.perf_counter() - t0:.1f} s")
        figures["claims"] += part.pop("claims")
        sweep_table = "\n\n" + part.pop("table")
        sweep_plots = part.pop("plots", [])
        figures.update(part)
    figures["seconds"] = time.perf_counter() - start
    figures["table"] = table(figures) + sweep_table
    if out is not None:
        figures["plots"] = [str(p) for p in plot(traces, Path(out))]
        if sweep is not False:
            figures["plots"] += sweep_plots
    return figures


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


def plot(traces: dict[str, Any], out: Path) -> list[Path]:
    """``mrmrac_fig4.png`` (3 columns like Fig. 4) and, when run, ``mrmrac_fig5.png``, ``mrmrac_fig6.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    names = PLOT_LABELS
    res = traces["fig4"]
    t = np.arange(res["y"].shape[1]) * DT * 10
    fig, axes = plt.subplots(5, 3, figsize=(14, 13), sharex=True)
    for i, (_, gamma, sigma, lam) in enumerate(FIG4):
        col = i // 3
        label = {0: f"gamma={gamma:g}", 1: f"sigma={sigma:g}", 2: f"lambda={lam:g}"}[col]
        for j in range(2):
            axes[j, col].plot(t, res["y"][i, :, j], label=label)
        for j in range(3):
            axes[2 + j, col].plot(t, res["u"][i, :, j], label=label)
    for col, title in enumerate(["MRAC", "R-MRAC (gamma=20)", "MR-MRAC (gamma=20, sigma=1e8)"]):
        axes[0, col].set_title(title)
        axes[0, col].legend(fontsize=8)
        axes[-1, col].set_xlabel("t [ms]")
    for j, n in enumerate(names):
        axes[j, 0].set_ylabel(n)
    for a in axes.flat:
        a.grid(alpha=0.3)
    paths = [out / "mrmrac_fig4.png"]
    fig.savefig(paths[0], dpi=100, bbox_inches="tight")
    plt.close(fig)
    if "fig5" in traces:
        from . import mrmrac_sec42

        paths += mrmrac_sec42.plot_sec42(traces, out)
    return paths
