"""Case study E: control of conflicting timed event graphs in (min,+) algebra (seed 000, ch. 5).

Three TEGs share one resource (Fig. 2, eqs 2-6): ``theta_1 ... theta_8`` are transitions 0 ... 7, the
inputs ``u_1 ... u_3`` are ``"u0" ... "u2"``. What the text leaves out, chosen here (constants below):

- Places: the equations of eq 3 (:data:`COMMON`). Eqs 3 and 4 are printed identical and the matrices of
  eqs 5-6 disagree with both; the explicit rows that eq 6 does print (``theta_1``, ``theta_4``,
  ``theta_5``, ``theta_8``) are those of eq 3, so eq 3 is taken as the common structure. The resource
  ``p~_1`` (one token, no holding time) passes from ``G_1`` to ``G_3`` in ``M_1(G_1 G_3)`` (``theta_2 ->
  theta_6``) and from ``G_3`` to ``G_2`` in ``M_2(G_3 G_2)`` (``theta_8 -> theta_4``, eq 3's
  ``1.theta_8(t)``).
- Switching: ``S = M_1 M_2`` (eq 2), each mode active for :data:`DWELL` time steps.
- Supplies: input ``n`` is offered ``floor(RATES[n] (t + 1))`` parts by time ``t``; :data:`STEPS` steps.
- Constraints (the text gives no numbers): capacities and maximal sojourn times on the places of
  :data:`LAWS`, one set per theorem; Theorem 6 adds a second resource ``p~_2`` (``theta_5 -> theta_6`` in
  ``M_1``, one token: ``G_2`` hands it to ``G_3``), Theorems 4.1 and 3 use the single graph of mode ``M_2``.
- Beyond the text (:func:`holding_variants`): every law over random holding times of the places that
  have one (1-3 steps), in one ``vmap``: how often the laws' conditions and the constraints hold, and
  the cycle time with and without control.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .._internal.report import format_table
from ..minplus import (
    Capacity,
    LawStatus,
    MaxSojourn,
    check_constraints,
    control_law,
    counter_model,
    markings,
    simulate_counters,
    timed_event_graph,
)
from ._plotting import pyplot
from ._result import Claim, StudyResult

__all__ = ["cycle_time", "example", "holding_variants", "run", "supply"]

#: Eq 3's places ``(upstream, downstream, marking, holding)``; indices are the place numbers below.
COMMON = (
    (1, 0, 2, 1),  # 0: theta_2 -> theta_1, two tokens (G_1's circuit)
    ("u0", 0, 0, 0),  # 1: u_1 -> theta_1 (G_1's input buffer)
    (0, 1, 0, 1),  # 2: theta_1 -> theta_2
    ("u1", 2, 1, 0),  # 3: u_2 -> theta_3
    (2, 3, 0, 1),  # 4: theta_3 -> theta_4 (G_2's buffer before the resource)
    (3, 4, 1, 0),  # 5: theta_4 -> theta_5
    ("u2", 5, 0, 0),  # 6: u_3 -> theta_6 (G_3's input buffer)
    (5, 6, 0, 1),  # 7: theta_6 -> theta_7
    (6, 7, 1, 1),  # 8: theta_7 -> theta_8
)
#: The resource ``p~_1`` in each mode: ``M_1(G_1 G_3)``, ``M_2(G_3 G_2)``; ``p~_2`` for Theorem 6.
RESOURCE = ((1, 5, 1, 0), (7, 3, 1, 0))
SECOND_RESOURCE = (4, 5, 1, 0)
N_TRANSITIONS, N_INPUTS = 8, 3
#: Time steps each mode stays active.
DWELL = 3
#: Parts offered per time step to ``u_1, u_2, u_3``.
RATES = (1.5, 1.5, 0.75)
STEPS = 120
#: The output transition of each TEG (``theta_2``, ``theta_5``, ``theta_8``): the cycle time's counters.
OUTPUTS = (1, 4, 7)
#: One law per theorem: (graph, constraints); graph "teg" = mode M_2 alone, "cteg" = S = M_1 M_2,
#: "cteg2" = S with the second resource.
LAWS = {
    "theorem_1": ("cteg", (Capacity(4, 3.0),)),
    "theorem_2": ("cteg", (Capacity(4, 3.0), Capacity(1, 3.0))),
    "theorem_4_1": ("teg", (Capacity(1, 3.0), MaxSojourn(1, 3))),
    "theorem_3": ("teg", (Capacity(1, 3.0), MaxSojourn(1, 3), Capacity(4, 3.0), MaxSojourn(8, 2))),
    "theorem_4": ("cteg", (Capacity(1, 3.0), MaxSojourn(1, 3))),
    "theorem_5": ("cteg", (Capacity(1, 3.0), MaxSojourn(1, 3), Capacity(4, 3.0), MaxSojourn(8, 2))),
    "theorem_6": ("cteg2", (Capacity(1, 3.0), MaxSojourn(1, 3), Capacity(4, 3.0), MaxSojourn(8, 2))),
}


def example(kind: str = "cteg", holding=None):
    """``(model, graph)``: the explicit model of ``kind`` ("teg", "cteg", "cteg2") and the graph whose
    places the constraints index. ``holding`` replaces the holding times of :data:`COMMON` (``(9,)``)."""
    L = 3

    def graph(extra):
        g = timed_event_graph([*COMMON, *extra], N_TRANSITIONS, N_INPUTS, max_holding=L)
        if holding is None:
            return g
        return g.replace(holding=jnp.concatenate([jnp.asarray(holding, jnp.int32), g.holding[len(COMMON) :]]))

    if kind == "teg":
        g = graph((RESOURCE[1],))
        return counter_model(g), g
    second = (SECOND_RESOURCE,) if kind == "cteg2" else ()
    if kind not in ("cteg", "cteg2"):
        raise ValueError(f"example: kind is 'teg', 'cteg' or 'cteg2', got {kind!r}")
    modes = [graph((RESOURCE[0], *second)), graph((RESOURCE[1],))]
    return counter_model(modes, schedule=(0,) * DWELL + (1,) * DWELL), modes[0]


def supply(steps: int = STEPS, rates=RATES) -> jax.Array:
    """``(steps, 3)`` supply counters ``floor(rate (t + 1))``."""
    t = jnp.arange(1, steps + 1, dtype=float)[:, None]
    return jnp.floor(jnp.asarray(rates, float)[None, :] * t)


def cycle_time(x) -> jax.Array:
    """Mean time steps per firing of the :data:`OUTPUTS` over the second half of ``x`` ``(T, 8)``."""
    T = x.shape[0]
    fired = x[T - 1, np.asarray(OUTPUTS)] - x[T // 2 - 1, np.asarray(OUTPUTS)]
    return jnp.mean((T - T // 2) / fired)


def _evaluate(kind: str, constraints, holding=None, steps: int = STEPS):
    model, g = example(kind, holding)
    v = supply(steps)
    law = control_law(model, g, constraints)
    free = simulate_counters(model, v)
    ctrl = simulate_counters(model, v, law.F)
    return {
        "status": law.status,
        "violations_free": jnp.sum(~check_constraints(g, free, constraints), axis=0),
        "violations_ctrl": jnp.sum(~check_constraints(g, ctrl, constraints), axis=0),
        "cycle_free": cycle_time(free.x),
        "cycle_ctrl": cycle_time(ctrl.x),
        "trajectories": (free, ctrl, g),
    }


def holding_variants(name: str, count: int, seed: int = 0, steps: int = STEPS) -> dict[str, Any]:
    """The law ``name`` of :data:`LAWS` over ``count`` random holding-time variants (places with a
    holding time get 1-3 steps), in one ``jit(vmap)``: fractions of the variants, median cycle times, and
    ``blocked``: the fraction in which the law stops an output for the whole second half (a sojourn
    bound below the place's new holding time: status ``BELOW_HOLDING``)."""
    kind, constraints = LAWS[name]
    held = np.array([h > 0 for *_, h in COMMON])
    draws = jax.random.randint(jax.random.key(seed), (count, len(COMMON)), 1, 4)
    holdings = jnp.where(jnp.asarray(held), draws, 0)

    def one(h):
        r = _evaluate(kind, constraints, h, steps)
        return {k: r[k] for k in ("status", "violations_free", "violations_ctrl", "cycle_free", "cycle_ctrl")}

    r = jax.jit(jax.vmap(one))(holdings)
    conditions = np.all(np.asarray(r["status"]) == 0, axis=1)
    holds = np.all(np.asarray(r["violations_ctrl"]) == 0, axis=1)
    return {
        "variants": count,
        "conditions_hold": float(np.mean(conditions)),
        "constraints_hold": float(np.mean(holds)),
        "constraints_hold_where_conditions_hold": float(np.mean(holds[conditions]))
        if conditions.any()
        else None,
        "violated_without_control": float(np.mean(np.any(np.asarray(r["violations_free"]) > 0, axis=1))),
        "cycle_time": {
            "uncontrolled": float(np.median(r["cycle_free"])),
            "controlled": float(np.median(r["cycle_ctrl"])),
        },
        "blocked": float(np.mean(~np.isfinite(np.asarray(r["cycle_ctrl"])))),
    }


def run(variants: int = 10_000, out: str | Path | None = "jaxctl-out", progress: bool = True) -> StudyResult:
    """Run the study; returns a :class:`~jaxctl.studies.StudyResult` named ``"teg"``.

    Figures (``--json``): ``laws`` ``{NAME: {"constraints_hold", "violations_without_control",
    "cycle_time": {"uncontrolled", "controlled"}, "status", "constraints"}}`` with one NAME per theorem
    (:data:`LAWS`; ``violations_without_control`` counts (step, constraint) pairs, ``status`` names each
    constraint's :class:`~jaxctl.minplus.LawStatus`); ``variants`` (the same laws over ``variants``
    random holding times; ``0`` skips), ``steps``, ``dwell``, ``rates``.
    """
    say = print if progress else (lambda *a, **k: None)
    laws, runs = {}, {}
    for name, (kind, constraints) in LAWS.items():
        r = _evaluate(kind, constraints)
        runs[name] = r
        laws[name] = {
            "constraints_hold": bool(np.all(np.asarray(r["violations_ctrl"]) == 0)),
            "violations_without_control": int(np.sum(r["violations_free"])),
            "cycle_time": {"uncontrolled": float(r["cycle_free"]), "controlled": float(r["cycle_ctrl"])},
            "status": [LawStatus(int(s)).name for s in np.asarray(r["status"])],
            "constraints": [_describe(c) for c in constraints],
        }
    swept = {}
    if variants:
        say(
            f"[teg] {len(LAWS)} laws over {variants} random holding-time variants (one vmap each)", flush=True
        )
        swept = {name: holding_variants(name, variants) for name in LAWS}
    figures = {"laws": laws, "variants": swept, "steps": STEPS, "dwell": DWELL, "rates": list(RATES)}
    claims = (
        Claim(
            "constraints_hold",
            "with each theorem's control law, every constraint holds (Theorems 1-6)",
            ", ".join(f"{n}: {'holds' if d['constraints_hold'] else 'violated'}" for n, d in laws.items()),
            all(d["constraints_hold"] for d in laws.values()),
        ),
        Claim(
            "violated_without_control",
            "without control the constraints are violated",
            ", ".join(f"{n}: {d['violations_without_control']}" for n, d in laws.items()),
            all(d["violations_without_control"] > 0 for d in laws.values()),
        ),
    )
    rows = [[n, ", ".join(d["constraints"]), d["violations_without_control"], d["constraints_hold"],
             d["cycle_time"]["uncontrolled"], d["cycle_time"]["controlled"], " ".join(d["status"])]
            for n, d in laws.items()]  # fmt: skip
    table = format_table(
        ["law", "constraints", "violations (free)", "hold (law)", "cycle free", "cycle law", "conditions"],
        rows,
        f"Study E: {STEPS} steps, S = M1 M2 ({DWELL} steps each), supplies {RATES} per step",
    )
    if swept:
        table += "\n\n" + format_table(
            ["law", "conditions hold", "constraints hold", "violated free", "cycle free", "cycle law",
             "blocked"],
            [[n, d["conditions_hold"], d["constraints_hold"], d["violated_without_control"],
              d["cycle_time"]["uncontrolled"], d["cycle_time"]["controlled"], d["blocked"]]
             for n, d in swept.items()],
            f"Beyond the text: {variants} random holding-time variants (fractions of variants; median"
            " cycle times)",
        )  # fmt: skip
    plots = ()
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        plots = (plot_markings(runs["theorem_5"], LAWS["theorem_5"][1], out / "teg_markings.png"),)
    return StudyResult("teg", figures, claims, table, plots)


def _describe(c) -> str:
    up, down, *_ = COMMON[c.place]
    where = f"p{c.place} ({_name(up)} -> {_name(down)})"
    if isinstance(c, Capacity):
        return f"{where} <= {c.bound:g} tokens"
    return f"{where} sojourn <= {c.tau_max} steps"


def _name(t) -> str:
    return f"u_{int(t[1:]) + 1}" if isinstance(t, str) else f"theta_{t + 1}"


def plot_markings(r: dict, constraints, path) -> str:
    """Markings of the constrained places with and without the law; each panel names its constraints."""
    plt = pyplot()
    free, ctrl, g = r["trajectories"]
    places = sorted({c.place for c in constraints})
    fig, axes = plt.subplots(len(places), 1, figsize=(9, 2.4 * len(places)), sharex=True, squeeze=False)
    t = np.arange(free.x.shape[0])
    M_free, M_ctrl = np.asarray(markings(g, free)), np.asarray(markings(g, ctrl))
    for a, p in zip(axes[:, 0], places, strict=True):
        a.step(t, M_free[:, p], where="post", color="C3", lw=3.0, alpha=0.6, label="without control")
        a.step(t, M_ctrl[:, p], where="post", color="C0", lw=1.3, label="with the law")
        mine = [c for c in constraints if c.place == p]
        for c in mine:
            if isinstance(c, Capacity):
                a.axhline(c.bound, color="k", ls="--", lw=1.0, label="capacity bound")
        a.set_title("; ".join(_describe(c) for c in mine), fontsize=9, loc="left")
        a.set(ylabel=f"tokens in p{p}", ylim=(0, None))
        if M_free[:, p].max() > 20:
            a.set_yscale("symlog", linthresh=10)
        a.legend(fontsize=8, loc="upper left")
    fig.suptitle("Theorem 5 on S = M1 M2: markings of the constrained places")
    axes[-1, 0].set_xlabel("time step")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)
