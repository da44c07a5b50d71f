"""Benchmark of jaxctl's ADMM QP solver against OSQP and Clarabel.

Workloads:
  (a) 1,024 condensed MPC QPs of the four-tank plant of seed 002 Sec. 5.2 (the discrete model
      printed there, h = 1 s; ``qp_data.four_tank_mpc``): horizon N = 20, input boxes |u| <= 3 V,
      state boxes x_min = -(12.263, 1.409, 12.783, 1.634) cm, x_max = x_min + 40, Q = I,
      R = 0.01 I, terminal cost from the DARE, initial states uniform in [x_min, x_min + 20]
      (levels 0-20 cm): about 73% of the input rows saturate and state bounds are active in about
      8% of the problems. 40 variables, 120 rows, shared P and A.
  (b) the 60 MPC problems of ../shared/qp/mpc_qpbenchmark (eps_abs 1e-9, eps_rel 0).
  (c) the 36 small Maros-Meszaros problems of ../shared/qp/maros_meszaros (eps 1e-6).
  (d) seeded condensed-MPC families nobody tuned the solver for (``qp_data.FAMILY_D``, 1,024 QPs
      per member from ``qp_data.mpc_family``): random plants (stable, spectral radius 0.9;
      marginally stable, every eigenvalue on the unit circle; slightly unstable, one mode of
      modulus 1.03-1.08) of 2-12 states, 1-4 inputs, horizons 10-30, random diagonal Q and R,
      terminal cost from the DARE; input boxes |u| <= 1 on every member, rate boxes
      |u_k - u_{k-1}| <= 0.3 (u_{-1} drawn per problem) and state boxes |x_k| <= 1 on some; every
      QP feasible (infeasible draws are drawn again). Rows per member: the library defaults at
      eps 1e-6 (``QPSettings(eps_abs=1e-6, eps_rel=1e-6)``, nothing else set: the row follows the
      defaults as they change), five hand-set variants (``tuned_d``: two fixed rho, one polish
      refinement, no float32 iterations, OSQP's preset with early polish) and the OSQP loop at eps 1e-5;
      then a summary per member: the defaults against the fastest hand-tuned row that solved
      every problem within 1e-6 of the reference ("gap" = defaults' time / its time).

Solvers: jaxctl (``jax.vmap(solve_qp)``; per problem for (c)), OSQP 1.1 (Python loop, warm
started through ``update``), Clarabel (Python loop); for (a) also, where installed, qpax and
jaxopt ``BoxOSQP`` (``jax.vmap`` over the batch, float64; a note is printed and the rows are
skipped when a package is absent). Times are per QP after compilation, median of
repeats; deviations are max |x - x_ref|. For (a) and (d) x_ref is Clarabel at tolerance 1e-10 refined
by an exact active-set KKT solve (``qp_data.reference_solve``): Clarabel alone is only ~1e-3
accurate in x there (its gap test bounds the objective error, and P has eigenvalues down to 0.012),
which is what stalled the earlier "accuracy vs Clarabel" at ~4e-5. For (b), (c) x_ref is Clarabel.
"ratio" is the time of the OSQP loop (eps 1e-5) divided by the row's time, in the same run.

Set (a) has a "jaxctl defaults eps 1e-6" row too, the same settings as set (d)'s.

Usage: ``python benchmarks/qp.py [--json] [--sets abcd] [--repeats 3] [--baselines LIST]
[--members LIST] [--cores 1] [--keep-memory]``.
``--baselines`` picks the comparison rows of set (a) (comma list of osqp, clarabel, qpax, jaxopt, or
``all``); the default leaves out jaxopt, whose row alone takes ~14 min on 2 cores (see
``_jax_rows``). OSQP runs always: it defines the ratio column. ``--cores 1`` pins the whole run (jaxctl
and the baselines) to one CPU core (see ``_common``). ``--keep-memory`` makes glibc's malloc keep
freed memory for the whole run (``jaxctl.keep_freed_memory``; the baselines run in the same
process): XLA's per-call buffers then stop page-faulting (~10,000 faults per call of set (a)).
``--members`` picks set (d)'s members by name (comma list; default all); ``--json`` adds their
summaries under ``"family_d"``. Set (d) compiles six solver variants per member (the bulk of its
run time) and solves 1,024 references per member once per process.
"""

from __future__ import annotations

import sys
import time
from typing import NamedTuple

from _common import apply_cores_option

CORES = apply_cores_option()  # before NumPy and JAX start their threads

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _common import (  # noqa: E402
    apply_keep_memory,
    benchmark_parser,
    describe,
    dumps,
    format_table,
    interleaved_medians,
    median_time,
    progress,
)

from jaxctl.solvers import QPProblem, QPSettings, QPStatus, solve_qp  # noqa: E402

KEEP_MEMORY = apply_keep_memory()  # before the first large arrays
import qp_data  # noqa: E402  (the QP sets, four-tank QPs and reference solves)

#: Comparison rows of set (a) run by default (``--baselines``); jaxopt only on request.
BASELINES = ("osqp", "clarabel", "qpax", "jaxopt")
DEFAULT_BASELINES = ("osqp", "clarabel", "qpax")

#: The library defaults at eps 1e-6 (sets a and d): nothing else set, so the row follows the defaults.
DEFAULTS_ROW = "jaxctl defaults eps 1e-6"
DEFAULTS = QPSettings(eps_abs=1e-6, eps_rel=1e-6)
#: The row that defines the ratio column (sets a and d).
OSQP_RATIO_ROW = "OSQP loop warm eps 1e-5"
OSQP_RATIO_KW = dict(eps_abs=1e-5, eps_rel=1e-5)
#: A hand-tuned row of set (d) counts as accurate within this max |x - x_ref| (and all solved).
BEST_TOL = 1e-6


def parse_baselines(text: str) -> tuple[str, ...]:
    """``"osqp,qpax"`` -> ``("osqp", "qpax")``; ``"all"`` -> every baseline; OSQP always added."""
    names = BASELINES if text.strip() == "all" else tuple(t.strip() for t in text.split(",") if t.strip())
    bad = [b for b in names if b not in BASELINES]
    if bad:
        raise SystemExit(f"unknown baselines {bad}; choose from {BASELINES} or 'all'")
    return tuple(dict.fromkeys(("osqp",) + names))


def _optional(name):
    """Import an optional baseline package, or print a note and return None."""
    try:
        return __import__(name)
    except ImportError:
        progress(f"note: {name} is not installed; its rows are skipped")
        return None


def _row(workload, solver, t_per_qp, iters, success, dev):
    return dict(workload=workload, solver=solver, us_per_qp=1e6 * t_per_qp,
                mean_iter=iters, success=success, max_dev=dev)  # fmt: skip


def _osqp_loop(problems, repeats, **kw):
    """OSQP over a list of same-structure problems, set up once and updated (warm start)."""
    import osqp
    import scipy.sparse as sp

    P, A = problems[0][0], problems[0][2]
    shared = all(np.array_equal(p[0], P) and np.array_equal(p[2], A) for p in problems)

    def run():
        xs, its, ok = [], [], 0
        s = None
        for Pi, qi, Ai, li, ui in problems:
            if s is None or not shared:
                s = osqp.OSQP()
                s.setup(sp.csc_matrix(np.triu(Pi)), qi, sp.csc_matrix(Ai), li, ui, verbose=False,
                        **kw)  # fmt: skip
            else:
                s.update(q=qi, l=li, u=ui)
            r = s.solve()
            xs.append(np.asarray(r.x))
            its.append(r.info.iter)
            ok += r.info.status == "solved"
        return xs, its, ok

    out = run()
    return median_time(run, repeats) / len(problems), out


def _clarabel_loop(problems, repeats):
    def run():
        return [qp_data.clarabel_solve(*p, tol=1e-8) for p in problems]

    return median_time(run, repeats) / len(problems), run()


def _jax_rows(P, q, A, l, u, x_ref, repeats, baselines):
    """Rows for the optional JAX QP baselines (vmap over the batch, float64), where installed.

    qpax (primal-dual interior point) takes ``Gx <= h``: ``G = [A; -A]``, ``h = [u; -l]`` (all
    bounds of set (a) are finite), no equality rows; its stop test is the inf-norm of the unscaled
    KKT residual (default ``solver_tol`` 1e-5, ``max_iter`` 30). jaxopt ``BoxOSQP`` takes
    ``l <= Ax <= u`` directly; success is ``state.status == BoxOSQP.SOLVED``.
    """
    n_qp = q.shape[0]
    rows = []
    f8 = lambda v: jnp.asarray(v, jnp.float64)  # noqa: E731

    def timed(name, f, args, get, repeats=repeats):
        out = jax.block_until_ready(f(*args))
        t = median_time(lambda: jax.block_until_ready(f(*args)), repeats) / n_qp
        x, it, ok = (np.asarray(v) for v in get(out))
        dev = float(np.abs(x.astype(np.float64) - x_ref).max())
        row = _row("a", name, t, float(np.mean(it)), float(np.mean(ok)), dev)
        rows.append(row | {"max_iter": int(it.max())})

    qpax = _optional("qpax") if "qpax" in baselines else None
    if qpax is not None:
        n = P.shape[0]
        G, h = np.vstack([A, -A]), np.hstack([u, -l])
        for name, kw in {
            "qpax vmap f64 tol 1e-5 (default)": {},
            "qpax vmap f64 tol 1e-6": dict(solver_tol=1e-6),
            # 1e-7 and below are never met (the residual stalls), so this runs all 30 iterations
            "qpax vmap f64 tol 1e-8 (runs max_iter 30)": dict(solver_tol=1e-8),
        }.items():
            f = jax.jit(jax.vmap(lambda qi, hi, kw=kw: qpax.solve_qp(
                f8(P), qi, jnp.zeros((0, n)), jnp.zeros(0), f8(G), hi, **kw)))  # fmt: skip
            timed(name, f, (f8(q), f8(h)), lambda o: (o[0], o[5], o[4] == 1))
    jaxopt = _optional("jaxopt") if "jaxopt" in baselines else None
    if jaxopt is not None:
        osqp_j = jaxopt.BoxOSQP(tol=1e-5, jit=True)

        def run_j(qi, li, ui):
            return osqp_j.run(params_obj=(f8(P), qi), params_eq=f8(A), params_ineq=(li, ui))

        # About 9% of these QPs hit maxiter 4000 and vmap runs the whole batch that long (minutes
        # per call on 2 cores), so this row is timed once after the compiling call.
        f = jax.jit(jax.vmap(run_j))
        timed("jaxopt BoxOSQP vmap f64 tol 1e-5", f, (f8(q), f8(l), f8(u)),
              lambda o: (o.params.primal[0], o.state.iter_num,
                         o.state.status == jaxopt.BoxOSQP.SOLVED), repeats=1)  # fmt: skip
    return rows


def _jaxctl_rows(workload, variants, data, x_ref, repeats):
    """Rows of jaxctl's ``jax.vmap(solve_qp)`` on a shared-``P``, ``A`` batch, one per variant.

    ``variants``: ``{name: (QPSettings, dtype)}``; ``data``: ``(P (n, n), q (B, n), A (m, n),
    l (B, m), u (B, m))``; ``x_ref``: ``(B, n)``. Each variant is compiled first, then all are timed
    round robin (each call takes well under a second on these sets), so that a slow spell of the
    machine hits every row alike: ``3 * repeats`` rounds.
    """
    P, q, A, l, u = data
    n_qp = q.shape[0]
    in_axes = (QPProblem(None, 0, None, 0, 0),)
    calls, sols = {}, {}
    for name, (s, dt) in variants.items():
        batch = QPProblem(*(jnp.asarray(v, dt) for v in (P, q, A, l, u)))
        f = jax.jit(jax.vmap(lambda p, s=s: solve_qp(p, s), in_axes=in_axes))
        sols[name] = jax.block_until_ready(f(batch))
        calls[name] = lambda f=f, batch=batch: jax.block_until_ready(f(batch))
    times = interleaved_medians(calls, 3 * repeats)
    rows = []
    for name, sol in sols.items():
        ok = float(np.mean(np.asarray(sol.status) == int(QPStatus.SUCCESS)))
        dev = float(np.abs(np.asarray(sol.x, np.float64) - x_ref).max())
        it = np.asarray(sol.iterations)
        row = _row(workload, name, times[name] / n_qp, float(np.mean(it)), ok, dev)
        rows.append(row | {"max_iter": int(it.max())})
    return rows


def _osqp_row(workload, name, problems, x_ref, repeats, **kw):
    """The row of the warm-started OSQP loop (:func:`_osqp_loop`) with settings ``kw``."""
    t, (xs, its, ok) = _osqp_loop(problems, repeats, **kw)
    dev = float(np.abs(np.stack(xs) - x_ref).max())
    return _row(workload, name, t, float(np.mean(its)), ok / len(problems), dev) | {"max_iter": int(max(its))}


def _add_ratio(rows, reference=OSQP_RATIO_ROW):
    """Set each row's ``ratio``: the time of the row named ``reference`` over the row's time."""
    t_ref = next(r["us_per_qp"] for r in rows if r["solver"] == reference)
    for r in rows:
        r["ratio"] = t_ref / r["us_per_qp"]
    return rows


def bench_a(repeats, baselines=DEFAULT_BASELINES, n_qp=1024):
    P, A, q, l, u = qp_data.four_tank_mpc(n_qp)
    problems = [(P, q[i], A, l[i], u[i]) for i in range(n_qp)]
    x_ref = np.stack([qp_data.reference_solve(*p)[0] for p in problems])
    tight = QPSettings(eps_abs=1e-7, eps_rel=1e-7)
    early = QPSettings.osqp(eps_abs=1e-7, eps_rel=1e-7, early_polish=True)  # the hand-set rows' base
    fast = early._replace(rho=0.003, float32_iterations=200)  # float32 ADMM, float64 tests
    variants = {
        DEFAULTS_ROW: (DEFAULTS, "f8"),
        "jaxctl f64 eps 1e-7 defaults": (tight, "f8"),
        "jaxctl f64 eps 1e-7 OSQP preset early polish": (early, "f8"),
        "jaxctl f64 eps 1e-7 OSQP preset early polish rho 0.003": (early._replace(rho=0.003), "f8"),
        "jaxctl f64 eps 1e-7 OSQP preset early polish rho 0.003 f32 its": (fast, "f8"),
        "jaxctl f64 eps 1e-7 OSQP preset early polish rho 0.003 f32 its refine 1 first check 60": (
            fast._replace(polish_refine_iter=1, polish_delta=1e-8, first_check=60), "f8"),
        "jaxctl f64 eps 1e-6 cholesky": (DEFAULTS._replace(kkt_solver="cholesky"), "f8"),
        "jaxctl f32 eps 1e-4": (QPSettings(eps_abs=1e-4, eps_rel=1e-4), "f4"),
    }  # fmt: skip
    rows = _jaxctl_rows("a", variants, (P, q, A, l, u), x_ref, repeats)
    rows += _jax_rows(P, q, A, l, u, x_ref, repeats, baselines)
    for name, kw in {
        OSQP_RATIO_ROW: OSQP_RATIO_KW,
        "OSQP loop warm eps 1e-7": dict(eps_abs=1e-7, eps_rel=1e-7),
        "OSQP loop warm eps 1e-3 polish": dict(polish=True),
        # OSQP given jaxctl's hand-set rho: its adaptation finds a similar rho by itself
        "OSQP loop warm eps 1e-5 rho 0.003": dict(eps_abs=1e-5, eps_rel=1e-5, rho=0.003),
        "OSQP loop warm eps 1e-5 rho 0.003 polish": dict(eps_abs=1e-5, eps_rel=1e-5, rho=0.003, polish=True),
    }.items():
        rows.append(_osqp_row("a", name, problems, x_ref, repeats, **kw))
    if "clarabel" in baselines:
        t, out = _clarabel_loop(problems, 1)
        rows.append(_row("a", "Clarabel loop", t, float("nan"),
                         float(np.mean([o[2] == "Solved" for o in out])),
                         float(np.abs(np.stack([o[0] for o in out]) - x_ref).max())))  # fmt: skip
    return _add_ratio(rows)


def bench_b(repeats):
    from collections import defaultdict

    groups = defaultdict(list)
    for f in qp_data.mpc_files():
        p = qp_data.load_mpc(f)
        groups[(p[0].shape, p[2].shape)].append(p)
    s = QPSettings(eps_abs=1e-9, eps_rel=0.0, max_iter=20000)
    f = jax.jit(jax.vmap(lambda p: solve_qp(p, s)))
    total_t, iters, ok, dev, n_all, all_probs = 0.0, [], 0, 0.0, 0, []
    for probs in groups.values():
        stacked = QPProblem(*(jnp.asarray(np.stack(v)) for v in zip(*probs, strict=True)))
        sol = jax.block_until_ready(f(stacked))
        total_t += median_time(lambda st=stacked: jax.block_until_ready(f(st)), repeats)
        x_ref = np.stack([qp_data.clarabel_solve(*p)[0] for p in probs])
        iters += list(np.asarray(sol.iterations))
        ok += int(np.sum(np.asarray(sol.status) == int(QPStatus.SUCCESS)))
        dev = max(dev, float(np.abs(np.asarray(sol.x) - x_ref).max()))
        n_all += len(probs)
        all_probs += probs
    rows = [_row("b", "jaxctl vmap f64", total_t / n_all, float(np.mean(iters)), ok / n_all, dev)]
    x_ref = [qp_data.clarabel_solve(*p)[0] for p in all_probs]
    t, (xs, its, ok) = _osqp_loop(all_probs, repeats, eps_abs=1e-9, eps_rel=0.0, max_iter=20000)
    dev = max(float(np.abs(a - b).max()) for a, b in zip(xs, x_ref, strict=True))
    rows.append(_row("b", "OSQP loop", t, float(np.mean(its)), ok / n_all, dev))
    t, out = _clarabel_loop(all_probs, 1)
    rows.append(_row("b", "Clarabel loop", t, float("nan"),
                     float(np.mean([o[2] == "Solved" for o in out])), 0.0))  # fmt: skip
    return rows


def bench_c(repeats):
    s = QPSettings(eps_abs=1e-6, eps_rel=1e-6)
    t_j, it_j, ok_j, t_o, it_o, ok_o, dev_j, dev_o, t_c = 0.0, [], 0, 0.0, [], 0, 0.0, 0.0, 0.0
    files = qp_data.mm_files()
    for fpath in files:
        P, q, A, l, u, _ = qp_data.load_mm(fpath)
        prob = QPProblem(*map(jnp.asarray, (P, q, A, l, u)))
        t0 = time.perf_counter()
        x_ref, _, st_ref, _ = qp_data.clarabel_solve(P, q, A, l, u)
        t_c += time.perf_counter() - t0
        sol = jax.block_until_ready(solve_qp(prob, s))
        t_j += median_time(lambda p=prob: jax.block_until_ready(solve_qp(p, s)), repeats)
        it_j.append(int(sol.iterations))
        solved = int(sol.status) == int(QPStatus.SUCCESS)
        ok_j += solved
        t, (xs, its, ok) = _osqp_loop([(P, q, A, l, u)], repeats, eps_abs=1e-6, eps_rel=1e-6)
        t_o += t
        it_o += its
        ok_o += ok
        if st_ref == "Solved":
            if solved:
                dev_j = max(dev_j, float(np.abs(np.asarray(sol.x) - x_ref).max()))
            if ok:
                dev_o = max(dev_o, float(np.abs(xs[0] - x_ref).max()))
    k = len(files)
    return [
        _row("c", "jaxctl per problem", t_j / k, float(np.mean(it_j)), ok_j / k, dev_j),
        _row("c", "OSQP", t_o / k, float(np.mean(it_o)), ok_o / k, dev_o),
        _row("c", "Clarabel", t_c / k, float("nan"), float("nan"), 0.0),
    ]


def tuned_d() -> dict:
    """The hand-tuned rows of set (d): hand-set options on top of :data:`DEFAULTS`, the same for every
    member (the options tuned on set (a), at a few values; nothing is searched per member)."""
    return {
        "jaxctl eps 1e-6 rho 0.01": DEFAULTS._replace(rho=0.01),
        "jaxctl eps 1e-6 rho 0.001": DEFAULTS._replace(rho=0.001),
        "jaxctl eps 1e-6 refine 1 delta 1e-8": DEFAULTS._replace(polish_refine_iter=1, polish_delta=1e-8),
        "jaxctl eps 1e-6 no float32 iterations": DEFAULTS._replace(float32_iterations=0),
        "jaxctl eps 1e-6 OSQP preset early polish": QPSettings.osqp(
            eps_abs=1e-6, eps_rel=1e-6, early_polish=True
        ),
    }


def select_members(text: str | None) -> tuple:
    """``"a,b"`` -> those members of ``qp_data.FAMILY_D`` (in its order); ``None`` or ``""``: all."""
    if not text:
        return qp_data.FAMILY_D
    names = {t.strip() for t in text.split(",") if t.strip()}
    known = {spec.name for spec in qp_data.FAMILY_D}
    if names - known:
        raise SystemExit(f"unknown members {sorted(names - known)}; choose from {sorted(known)}")
    return tuple(spec for spec in qp_data.FAMILY_D if spec.name in names)


class FamilyResult(NamedTuple):
    """Set (d): ``rows`` (as the other sets', each with its ``member``) and ``summary`` (one dict per
    member: :func:`_summary`)."""

    rows: list
    summary: list


def _summary(spec, batch, rows, tuned) -> dict:
    """One member's summary: sizes, kind, boxes, activity, the defaults row and the best hand-tuned row.

    Activity (``qp_data.family_activity``): the fraction of active input rows, and of problems with an
    active state row (``None`` without state boxes).

    The best hand-tuned row is the fastest of the rows named in ``tuned`` that solved every problem
    within :data:`BEST_TOL` of the reference (``None`` where none did); ``gap`` is the defaults'
    time over its time.
    """
    by_name = {r["solver"]: r for r in rows}
    d = by_name[DEFAULTS_ROW]
    good = [by_name[k] for k in tuned if by_name[k]["success"] == 1.0 and by_name[k]["max_dev"] <= BEST_TOL]
    best = min(good, key=lambda r: r["us_per_qp"]) if good else None
    act = qp_data.family_activity(spec, batch)
    return dict(
        member=spec.name, n_x=spec.n_x, n_u=spec.n_u, N=spec.N, n=batch.A.shape[1], m=batch.A.shape[0],
        kind=spec.kind, boxes="+".join(spec.boxes), active_input_rows=act["input_rows"],
        problems_active_state=act.get("state_problems"),
        defaults_us_per_qp=d["us_per_qp"], defaults_ratio=d["ratio"], defaults_max_dev=d["max_dev"],
        defaults_success=d["success"], best_hand_tuned=best and best["solver"],
        best_us_per_qp=best["us_per_qp"] if best else float("nan"),
        best_ratio=best["ratio"] if best else float("nan"),
        gap_defaults_best=d["us_per_qp"] / best["us_per_qp"] if best else float("nan"),
        osqp_us_per_qp=by_name[OSQP_RATIO_ROW]["us_per_qp"],
    )  # fmt: skip


def bench_d(repeats, n_qp=1024, members=None, tuned=None) -> FamilyResult:
    """Set (d): the seeded condensed-MPC families ``qp_data.FAMILY_D`` (or ``members``, specs).

    Per member: the library defaults at eps 1e-6 (:data:`DEFAULTS`), the hand-tuned rows ``tuned``
    (``{name: QPSettings}``, default :func:`tuned_d`; each costs a compilation per member) and the
    warm-started OSQP loop at eps 1e-5 (the ratio column), against ``qp_data.family_batch``'s
    references (Clarabel refined by an active-set KKT solve).
    """
    tuned = tuned_d() if tuned is None else tuned
    rows, summary = [], []
    variants = {DEFAULTS_ROW: DEFAULTS} | tuned
    for spec in qp_data.FAMILY_D if members is None else members:
        t0 = time.perf_counter()
        progress(f"d: {spec.name}: {n_qp} QPs and their reference solves ...")
        batch = qp_data.family_batch(spec, n_qp)
        progress(f"d: {spec.name}: {time.perf_counter() - t0:.0f} s; {len(variants)} jaxctl rows ...")
        data = (batch.P, batch.q, batch.A, batch.l, batch.u)
        member = _jaxctl_rows("d", {k: (v, "f8") for k, v in variants.items()}, data, batch.x_ref, repeats)
        problems = [(batch.P, batch.q[i], batch.A, batch.l[i], batch.u[i]) for i in range(n_qp)]
        member.append(_osqp_row("d", OSQP_RATIO_ROW, problems, batch.x_ref, repeats, **OSQP_RATIO_KW))
        member = [r | {"member": spec.name} for r in _add_ratio(member)]
        rows += member
        summary.append(_summary(spec, batch, member, tuned))
        progress(f"d: {spec.name}: done, {time.perf_counter() - t0:.0f} s")
    return FamilyResult(rows, summary)


#: Columns of the set (d) summary table: (header, key of :func:`_summary`'s dict).
SUMMARY_COLUMNS = (
    ("member", "member"), ("n_x", "n_x"), ("n_u", "n_u"), ("N", "N"), ("n", "n"), ("m", "m"),
    ("kind", "kind"), ("boxes", "boxes"), ("act in", "active_input_rows"),
    ("act st", "problems_active_state"), ("defaults us/QP", "defaults_us_per_qp"),
    ("ratio", "defaults_ratio"), ("max dev", "defaults_max_dev"), ("success", "defaults_success"),
    ("best hand-tuned", "best_hand_tuned"), ("best ratio", "best_ratio"),
    ("gap", "gap_defaults_best"),
)  # fmt: skip


def _label(r) -> str:
    """A row's solver column: set (d) rows carry their member's name in front."""
    return f"{r['member']}: {r['solver']}" if "member" in r else r["solver"]


def print_rows(rows) -> None:
    """The rows as a text table (one line per row)."""
    w = max(44, *(len(_label(r)) for r in rows))
    hdr = (
        f"{'set':3s} {'solver':{w}s} {'us/QP':>10s} {'iter':>8s} {'max it':>7s} {'success':>8s} "
        f"{'max dev':>9s} {'ratio':>6s}"
    )
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        print(f"{r['workload']:3s} {_label(r):{w}s} {r['us_per_qp']:10.1f} {r['mean_iter']:8.1f} "
              f"{r.get('max_iter', ''):>7} {r['success']:8.3f} {r['max_dev']:9.1e} "
              f"{r.get('ratio', float('nan')):6.1f}")  # fmt: skip


def print_summary(summary) -> None:
    """Set (d)'s per-member summaries as a text table (:data:`SUMMARY_COLUMNS`)."""
    headers, keys = zip(*SUMMARY_COLUMNS)
    table = [["-" if s[k] is None else s[k] for k in keys] for s in summary]
    print(format_table(headers, table, "set (d): the defaults against the best hand-tuned row, per member"))


def main(argv=None) -> int:
    ap = benchmark_parser(__doc__, cores=True, keep_memory=True)
    ap.add_argument("--sets", default="abcd", help="workloads to run, e.g. 'a' or 'abcd'")
    ap.add_argument("--baselines", default=",".join(DEFAULT_BASELINES),
                    help="set (a) comparison rows: comma list of osqp, clarabel, qpax, jaxopt, or "
                    "'all' (default leaves out jaxopt, ~14 min on 2 cores)")  # fmt: skip
    ap.add_argument("--members", default="",
                    help="set (d) members: comma list of qp_data.FAMILY_D names (default: all of "
                    f"{', '.join(spec.name for spec in qp_data.FAMILY_D)})")  # fmt: skip
    args = ap.parse_args(argv)
    baselines = parse_baselines(args.baselines)
    members = select_members(args.members)
    rows, family = [], None
    if "a" in args.sets:
        rows += bench_a(args.repeats, baselines)
    if "b" in args.sets and qp_data.MPC_DIR.is_dir():
        rows += bench_b(args.repeats)
    if "c" in args.sets and qp_data.MM_DIR.is_dir():
        rows += bench_c(args.repeats)
    if "d" in args.sets:
        family = bench_d(args.repeats, members=members)
        rows += family.rows
    if args.json:
        extra = {} if family is None else {"family_d": family.summary}
        print(dumps({"rows": rows, "device": str(jax.devices()[0]), "cores": describe(CORES),
                     "keep_memory": KEEP_MEMORY} | extra))  # fmt: skip
        return 0
    print(f"jaxctl QP benchmark, {describe(CORES, KEEP_MEMORY)}")
    print_rows(rows)
    if family is not None:
        print()
        print_summary(family.summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
