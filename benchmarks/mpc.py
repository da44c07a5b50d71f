"""Benchmark: linear MPC of the four-tank plant in closed loop, ``jaxctl.controllers.linear_mpc`` under
``vmap`` against a warm-started OSQP loop.

Workload: the plant and MPC of set (a) of ``benchmarks/qp.py`` (the discrete four-tank model of
seed 002 Sec. 5.2, h = 1 s; horizon N = 20, |u| <= 3 V, state boxes, Q = I, R = 0.01 I, DARE terminal
weight), ``--scenarios`` initial levels uniform in [x_min, x_min + 20] cm, ``--steps`` samples each:
one QP per scenario and sample, each warm-started from the same scenario's previous solution.

- OSQP 1.x: a Python loop over scenarios and samples. The solver is set up once; each sample
  updates ``q, l, u`` and solves, warm-started from the previous solve; the move ``u_0`` is clipped
  to the input box and the plant is stepped in NumPy.
- jaxctl: ``jax.jit(jax.vmap(simulate(plant, linear_mpc(...))))``: every scenario and sample in one
  compiled program. The QPs of a batch share P and A, so ``solve_qp`` takes its shared-matrix path
  (one factorisation and a batch-shared rho; the ``shared_batch=False`` row turns it off).

A second workload (the "rates + soft" rows) adds a move weight
``R_delta = 0.1 I``, rate bounds ``|u_k - u_{k-1}| <= 0.5 V`` and soft state bounds (``soft=(100, 1)``,
one slack per state for the horizon: 44 variables, 244 rows), on the same scenarios, both tools given the
same condensed QP.

Accuracy: the reference is the same closed loop with every move from ``qp_data.reference_solve``
(Clarabel refined by an exact active-set KKT solve), on the first ``--reference`` scenarios; the
table gives each tool's max |u - u_ref| over those closed loops. Times are per QP (per scenario and
sample) after compilation, medians of ``--repeats``; "ratio" is the OSQP eps 1e-5 loop's time over
the row's, in the same run.

Usage: ``python benchmarks/mpc.py [--scenarios 256] [--steps 30] [--repeats 3] [--reference 16]
[--cores 1] [--keep-memory] [--json]``.
"""

from __future__ import annotations

import functools
import sys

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
    median_time,
    print_result,
    progress,
)

import jaxctl  # noqa: E402
from jaxctl.controllers import condensed_mpc, linear_mpc  # noqa: E402
from jaxctl.controllers._mpc import MPC_SETTINGS  # noqa: E402
from jaxctl.solvers import QPStatus  # noqa: E402

KEEP_MEMORY = apply_keep_memory()
import qp_data  # noqa: E402  (the four-tank model and the reference QP solve)

A4, B4 = qp_data.FOUR_TANK_A, qp_data.FOUR_TANK_B
X_MIN, X_MAX, U_MAX = qp_data.FOUR_TANK_X_MIN, qp_data.FOUR_TANK_X_MAX, qp_data.FOUR_TANK_U_MAX
MPC = dict(A=A4, B=B4, Q=np.eye(4), R=0.01 * np.eye(2), N=20, u_min=-U_MAX, u_max=U_MAX,
           x_min=X_MIN, x_max=X_MAX)  # fmt: skip

#: jaxctl rows: the controller's default settings, the same without the shared-matrix batch path
#: (each scenario its own rho and factorisation), and the fastest settings of set (a) of qp.py.
JAXCTL_ROWS = {
    "jaxctl linear_mpc, default (eps 1e-7, early polish)": MPC_SETTINGS,
    "jaxctl linear_mpc, default, shared_batch=False": MPC_SETTINGS._replace(shared_batch=False),
    "jaxctl linear_mpc, qp.py's fastest set (a) settings": MPC_SETTINGS._replace(
        rho=0.003, float32_iterations=200, first_check=60, polish_refine_iter=1, polish_delta=1e-8
    ),
}
OSQP_ROWS = {"OSQP loop warm eps 1e-5": 1e-5, "OSQP loop warm eps 1e-7": 1e-7}


def initial_states(n: int, seed: int = 0) -> np.ndarray:
    """``(n, 4)`` initial level deviations, uniform in [x_min, x_min + 20] cm (levels 0-20 cm)."""
    return np.random.default_rng(seed).uniform(X_MIN, X_MIN + 20.0, size=(n, 4))


#: The second workload's extra constraints and weights (the "rates + soft" rows).
CONSTRAINED = dict(R_delta=0.1 * np.eye(2), du_min=-0.5, du_max=0.5, soft=(100.0, 1.0))


@functools.cache
def numpy_qp_data(constrained: bool = False):
    """The condensed QP as NumPy arrays ``(H, G, Sx, Su, Qb, lo, hi, q_delta, q_soft, shift_x,
    shift_u)``, built once (see :class:`jaxctl.controllers.CondensedMPC`)."""
    mpc = condensed_mpc(**MPC, **(CONSTRAINED if constrained else {}))
    return tuple(np.asarray(m) for m in (mpc.H, mpc.G, mpc.Sx, mpc.Su, mpc.Qb, mpc.lo, mpc.hi,
                                         mpc.q_delta, mpc.q_soft, mpc.shift_x, mpc.shift_u))  # fmt: skip


def numpy_closed_loop(solve, x0: np.ndarray, steps: int, constrained: bool = False) -> np.ndarray:
    """Moves ``(steps, 2)`` of the closed loop from ``x0``; ``solve(q, l, u) -> z`` solves one QP."""
    _, _, Sx, Su, Qb, lo, hi, q_delta, q_soft, shift_x, shift_u = numpy_qp_data(constrained)
    x, u, moves = np.array(x0, float), np.zeros(2), []
    for _ in range(steps):
        shift = shift_x @ x - shift_u @ u
        z = solve(Su.T @ (Qb @ (Sx @ x)) + q_delta @ u + q_soft, lo - shift, hi - shift)
        move = z[:2]
        if constrained:  # the controller's projection: rate box about the last move, then input box
            move = np.clip(move, u + CONSTRAINED["du_min"], u + CONSTRAINED["du_max"])
        u = np.clip(move, -U_MAX, U_MAX)
        moves.append(u)
        x = A4 @ x + B4 @ u
    return np.array(moves)


def osqp_closed_loops(x0s, steps, eps, constrained=False):
    """The closed loops of all scenarios with one warm-started OSQP solver: moves ``(S, steps, 2)``."""
    import osqp
    import scipy.sparse as sp

    H, G = numpy_qp_data(constrained)[:2]
    solver = osqp.OSQP()
    m = G.shape[0]
    solver.setup(sp.csc_matrix(np.triu(H)), np.zeros(H.shape[0]), sp.csc_matrix(G), -np.ones(m),
                 np.ones(m), verbose=False, eps_abs=eps, eps_rel=eps)  # fmt: skip
    failures = []

    def solve(q, lo, hi):
        solver.update(q=q, l=lo, u=hi)
        r = solver.solve()
        failures.append(r.info.status != "solved")
        return np.asarray(r.x)

    moves = np.stack([numpy_closed_loop(solve, x0, steps, constrained) for x0 in x0s])
    return moves, float(np.mean(failures))


def reference_closed_loops(x0s, steps, constrained=False):
    """Moves ``(S, steps, 2)`` with every QP solved by ``qp_data.reference_solve``."""
    H, G = numpy_qp_data(constrained)[:2]

    def solve(q, lo, hi):
        x, _, status, _ = qp_data.reference_solve(H, q, G, lo, hi)
        if status != "Solved":
            raise RuntimeError(f"reference solve failed: {status}")
        return x

    return np.stack([numpy_closed_loop(solve, x0, steps, constrained) for x0 in x0s])


def jaxctl_closed_loops(settings, steps, constrained=False):
    """``x0s (S, 4) -> (moves (S, steps, 2), QP status (S, steps))``, jitted and vmapped."""
    plant = jaxctl.state_space(A4, B4, dt=1.0)
    ctrl = linear_mpc(**MPC, **(CONSTRAINED if constrained else {}), settings=settings)

    def one(x0):
        traj = jaxctl.simulate(plant, ctrl, x0, None, None, steps=steps)
        return traj.u, traj.controller_state.solution.status

    return jax.jit(jax.vmap(one))


def _workload_rows(x0s, args, constrained):
    """Rows ``[name, us / QP, solved, max |u - u_ref|, ratio]`` of one workload, ratio against its
    first OSQP row."""
    tag = ", rates + soft" if constrained else ""
    n_ref = min(args.reference, args.scenarios)
    progress(f"reference closed loops{tag} ({n_ref} scenarios) ...")
    u_ref = reference_closed_loops(x0s[:n_ref], args.steps, constrained)
    n_qp = args.scenarios * args.steps
    osqp_rows = dict(list(OSQP_ROWS.items())[:1]) if constrained else OSQP_ROWS
    jaxctl_rows = dict(list(JAXCTL_ROWS.items())[:1]) if constrained else JAXCTL_ROWS
    rows = []
    for name, eps in osqp_rows.items():
        progress(f"timing {name}{tag} ...")
        moves, failed = osqp_closed_loops(x0s, args.steps, eps, constrained)
        t = median_time(lambda eps=eps: osqp_closed_loops(x0s, args.steps, eps, constrained), args.repeats)
        rows.append([name + tag, 1e6 * t / n_qp, 1.0 - failed, float(np.abs(moves[:n_ref] - u_ref).max())])
    x0j = jnp.asarray(x0s)
    for name, settings in jaxctl_rows.items():
        progress(f"compiling and timing {name}{tag} ...")
        run = jaxctl_closed_loops(settings, args.steps, constrained)
        moves, status = jax.block_until_ready(run(x0j))
        t = median_time(lambda run=run: jax.block_until_ready(run(x0j)), args.repeats)
        solved = float(np.mean(np.asarray(status) == int(QPStatus.SUCCESS)))
        err = float(np.abs(np.asarray(moves)[:n_ref] - u_ref).max())
        rows.append([name + tag, 1e6 * t / n_qp, solved, err])
    return [r + [rows[0][1] / r[1]] for r in rows]


def main(argv=None) -> int:
    ap = benchmark_parser(__doc__, cores=True, keep_memory=True)
    ap.add_argument("--scenarios", type=int, default=256)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--reference", type=int, default=16, help="scenarios checked against the reference")
    args = ap.parse_args(argv)
    x0s = initial_states(args.scenarios)
    rows = _workload_rows(x0s, args, False) + _workload_rows(x0s, args, True)
    headers = ["solver", "us / QP", "solved", "max |u - u_ref|", "ratio"]
    figures = {"rows": [dict(zip(headers, r, strict=True)) for r in rows], "cores": describe(CORES),
               "keep_memory": KEEP_MEMORY, "scenarios": args.scenarios, "steps": args.steps}  # fmt: skip
    title = (f"Four-tank linear MPC in closed loop: {args.scenarios} scenarios x {args.steps} samples, "
             f"N = 20, float64, {describe(CORES, KEEP_MEMORY)}, median of {args.repeats}; "
             f"u_ref on {min(args.reference, args.scenarios)} scenarios; ratio: the workload's OSQP "
             f"eps 1e-5 loop's time over the row's")  # fmt: skip
    return print_result(args.json, figures, headers, rows, title)


if __name__ == "__main__":
    sys.exit(main())
