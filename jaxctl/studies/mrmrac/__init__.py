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

import sys
import time
from pathlib import Path
from typing import Any

from .._result import StudyResult, claims_from_dicts
from . import sec42, tuning
from .common import (
    A_M,
    ARC_SENSITIVITY,
    B_M,
    BAND,
    DT,
    HF_CUTOFF,
    INJECTION_SENSITIVITY,
    INJECTION_STEP,
    L0,
    LAMBDA_41,
    LAMBDA_42,
    PLOT_LABELS,
    R_DES,
    closed_loop,
    disturbance,
    hf_energy,
    plant_and_start,
    rejection_time,
    require_float64,
)
from .fig4 import FIG4, MRAC_SCAN, plot_fig4, run_fig4, table

__all__ = [
    "A_M",
    "ARC_SENSITIVITY",
    "B_M",
    "BAND",
    "CLAIM_IDS",
    "closed_loop",
    "disturbance",
    "DT",
    "FIG4",
    "HF_CUTOFF",
    "hf_energy",
    "INJECTION_SENSITIVITY",
    "INJECTION_STEP",
    "L0",
    "LAMBDA_41",
    "LAMBDA_42",
    "MRAC_SCAN",
    "plant_and_start",
    "plot_fig4",
    "PLOT_LABELS",
    "R_DES",
    "rejection_time",
    "require_float64",
    "run",
    "run_fig4",
    "sec42",
    "table",
    "tuning",
]

#: Claim text -> stable short id. The claims are built as ``{claim, measured, holds}`` dicts in
#: ``fig4.run_fig4``, ``sec42.run_sec42`` and ``tuning.run_sweep_and_tuning``; :func:`run` names them
#: through this mapping (by text, not by position, so a reordering cannot swap ids; a reworded or new
#: claim without an entry raises ``KeyError`` when the result is built).
CLAIM_IDS: dict[str, str] = {
    "MRAC: HF input energy grows with gamma (1 < 5 < 20)": "mrac_hf_grows_with_gamma",
    "MRAC: gamma = 20 oscillates at high frequency (HF >= 10x gamma = 5)": "mrac_gamma20_oscillates",
    "MRAC: gamma = 20 becomes unstable": "mrac_gamma20_unstable",
    "MRAC: small gamma slow (settle gamma=1 > gamma=5)": "mrac_small_gamma_slow",
    "R-MRAC: steady-state error grows with sigma (1e4 < 1e6 < 1e8)": "rmrac_sse_grows_with_sigma",
    "R-MRAC: HF energy falls as sigma grows (1e4 > 1e8)": "rmrac_hf_falls_with_sigma",
    "MR-MRAC lambda=1: less HF energy than MRAC gamma=20": "mrmrac_less_hf_than_mrac",
    "MR-MRAC lambda=1: no steady-state error (< BAND)": "mrmrac_no_sse",
    "MR-MRAC lambda=1: rejects the step within 20 ms": "mrmrac_rejects_within_20ms",
    "all 9 runs: commanded inputs inside the limits": "fig4_inputs_inside",
    "eq. 15: ||e|| < 2 lmax(P) d_max / lmin(Q) after the transient": "eq15_error_bound",
    "Fig. 5: MR-MRAC halves the T oscillation energy (>0.5 rad/ms) of MRAC, both cases": (
        "fig5_halves_t_oscillation"
    ),
    "Fig. 6: MR-MRAC attenuates combined disturbances (max error < open-loop shift)": "fig6_attenuates",
    "Fig. 6: commanded inputs inside the limits": "fig6_inputs_inside",
    "Sweep: HF energy grows with gamma at the smallest sigma and lambda (MRAC-like), mean over scenarios": (
        "sweep_hf_grows_with_gamma"
    ),
    "Sweep: at the largest sigma, SSE at the largest lambda < at the smallest, every gamma": (
        "sweep_lambda_lowers_sse"
    ),
    "Tuning (adam on log gamma, sigma, lambda) lowers the cost from its start": "tuning_lowers_cost",
    "Tuned point at least as good as the best grid point (same cost, same scenarios)": "tuned_beats_grid",
}


def run(
    out: str | Path | None = "jaxctl-out",
    progress: bool = True,
    *,
    horizon_ms: float = 100.0,
    t_dist_ms: float = 50.0,
    sec42_horizon_ms: float | None = 150.0,
    sweep: dict[str, Any] | None = None,
) -> StudyResult:
    """Reproduce Fig. 4 (and Figs. 5, 6 of :mod:`jaxctl.studies.mrmrac.sec42` unless ``sec42_horizon_ms``
    is None) as numbers and plots, then the dense sweep of :mod:`jaxctl.studies.mrmrac.sweep` and the
    gradient tuning of :mod:`jaxctl.studies.mrmrac.tuning`.

    Args:
        out: folder for ``mrmrac_fig4.png`` (and ``mrmrac_fig5.png``, ``mrmrac_fig6.png``,
            ``mrmrac_sweep.png``, ``mrmrac_tuning.png``); ``None``: none.
        progress: print a line per stage (and the sweep's progress bar) on stderr.
        horizon_ms: Fig. 4 run length (ms); ``t_dist_ms``: time of its injection-velocity step.
        sec42_horizon_ms: Section 4.2 run length (ms), or ``None`` to skip it.
        sweep: keyword arguments of :func:`jaxctl.studies.mrmrac.tuning.run_sweep_and_tuning`
            (``grid_values``, ``scenarios``, ``horizon_ms``, ``t_dist_ms``, ``tune_steps``,
            ``tune_scenarios``, ``chunk_size``, ``seed``); ``{}`` or ``None`` runs the defaults, ``False``
            skips the sweep. Default: Fig. 4's values as a 3 x 3 x 3 grid x 4 scenarios (108 closed loops
            of 60 ms) and 15 adam steps on 2 scenarios; the dense sweep is
            ``sweep={"grid_values": mrmrac.sweep.FULL_GRID, "scenarios": 8}`` (1,000 closed loops).

    Raises:
        ValueError: when float64 is off (the study refuses float32, see
            :func:`jaxctl.studies.mrmrac.require_float64`).

    Returns:
        A :class:`~jaxctl.studies.StudyResult` named ``"mrmrac"``: figures ``"fig4"`` (one row per
        configuration), ``"mrac_scan"`` (MRAC at the larger gammas of :data:`MRAC_SCAN`: gamma, max error
        norm after ``t_dist/2``, inputs inside the limits), ``"eq15"``, ``"sec42"``, ``"sweep"``,
        ``"best_grid_point"``, ``"tuning"``, ``"seconds"``; the claims named by :data:`CLAIM_IDS`; the
        table (text) and the plot paths.
    """
    require_float64()

    def say(msg):
        if progress:
            print(f"[mrmrac] {msg}", file=sys.stderr)

    start = time.perf_counter()
    figures, traces = run_fig4(horizon_ms, t_dist_ms)
    say(f"Fig. 4 and the MRAC gamma scan: {len(FIG4) + len(MRAC_SCAN)} closed loops of {horizon_ms:g} ms "
        f"in {time.perf_counter() - start:.1f} s")  # fmt: skip
    if sec42_horizon_ms is not None:
        t0 = time.perf_counter()
        part = sec42.run_sec42(sec42_horizon_ms)
        say(f"Sec. 4.2: 5 closed loops of {sec42_horizon_ms:g} ms in {time.perf_counter() - t0:.1f} s")
        traces.update(part["traces"])
        figures["sec42"] = part["sec42"]
        figures["claims"] += part["claims"]
    sweep_table = ""
    if sweep is not False:
        t0 = time.perf_counter()
        part = tuning.run_sweep_and_tuning(out, progress, **(sweep or {}))
        say(f"sweep and tuning in {time.perf_counter() - t0:.1f} s")
        figures["claims"] += part.pop("claims")
        sweep_table = "\n\n" + part.pop("table")
        sweep_plots = part.pop("plots", [])
        figures.update(part)
    figures["seconds"] = time.perf_counter() - start
    text = table(figures) + sweep_table
    plots = []
    if out is not None:
        plots = [str(plot_fig4(traces, Path(out), t_dist_ms=t_dist_ms))]
        if "fig5" in traces:
            plots += [str(p) for p in sec42.plot_sec42(traces, Path(out))]
        if sweep is not False:
            plots += sweep_plots
    claims = claims_from_dicts(figures.pop("claims"), CLAIM_IDS)
    return StudyResult("mrmrac", figures, claims, text, plots)
