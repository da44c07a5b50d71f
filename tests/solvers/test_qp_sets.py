"""The QP solver on the shared peer test sets (skipped when ../shared is absent).

The 60 MPC problems run at eps_abs 1e-9, eps_rel 0 in two vmapped calls (one per problem shape,
so two compilations) at the defaults and after 200 float32 iterations. The 36 small Maros-Meszaros
problems compile once per shape and are ``slow`` (run with ``JAXCTL_SLOW=1``).
"""

from collections import defaultdict

import jax
import numpy as np
import pytest
from qp_data import MM_DIR, MPC_DIR, clarabel_solve, load_mm, load_mpc, mm_files, osqp_solve

from jaxctl.solvers import QPProblem, QPSettings, QPStatus, solve_qp


# float32_iterations: the float64 continuation must reach 1e-9 and no transient step after the
# switch may certify infeasibility (LIPMWALK16 did, before the noise floor followed float32)
@pytest.mark.parametrize("f32_its", [None, pytest.param(200, marks=pytest.mark.slow)])
def test_mpc_set_matches_clarabel(f32_its):
    if not MPC_DIR.is_dir():
        pytest.skip(f"{MPC_DIR} absent")
    groups = defaultdict(list)
    for f in sorted(MPC_DIR.glob("*.npz")):
        prob = load_mpc(f)
        groups[(prob[0].shape, prob[2].shape)].append((f.stem, prob))
    assert sum(len(g) for g in groups.values()) == 60
    s = QPSettings(eps_abs=1e-9, eps_rel=0.0, max_iter=20000, float32_iterations=f32_its)
    solve = jax.jit(jax.vmap(lambda p: solve_qp(p, s)))
    for members in groups.values():
        stacked = QPProblem(*(np.stack(v) for v in zip(*(p for _, p in members), strict=True)))
        sol = solve(stacked)
        for i, (name, prob) in enumerate(members):
            _, _, status_ref, obj_ref = clarabel_solve(*prob)
            assert status_ref == "Solved", name
            assert int(sol.status[i]) == QPStatus.SUCCESS, name
            err = abs(float(sol.objective[i]) - obj_ref) / max(1.0, abs(obj_ref))
            assert err <= 1e-6, (name, err)


# Measured (eps_abs = eps_rel = 1e-6, max_iter 4000, no polishing): OSQP 1.1 solves 31 of 36,
# jaxctl solves the same 31 (plus KSIP as SOLVED_INACCURATE); neither solves QISRAEL, QPCBOEI2,
# QSCAGR7, QSHARE2B within 4000 iterations.
@pytest.mark.slow
def test_maros_meszaros_solves_at_least_as_many_as_osqp():
    if not MM_DIR.is_dir():
        pytest.skip(f"{MM_DIR} absent")
    s = QPSettings(eps_abs=1e-6, eps_rel=1e-6, max_iter=4000)
    n_osqp = n_jax = 0
    for f in mm_files():
        P, q, A, l, u, _ = load_mm(f)
        _, _, st_osqp, _ = osqp_solve(P, q, A, l, u, eps_abs=1e-6, eps_rel=1e-6, max_iter=4000)
        sol = solve_qp(QPProblem(P, q, A, l, u), s)
        ok = int(sol.status) == QPStatus.SUCCESS
        n_osqp += st_osqp == "solved"
        n_jax += ok
        if ok:
            _, _, st_ref, obj_ref = clarabel_solve(P, q, A, l, u)
            if st_ref == "Solved":
                assert abs(float(sol.objective) - obj_ref) <= 1e-4 * max(1.0, abs(obj_ref)), f
    assert n_jax >= n_osqp, (n_jax, n_osqp)


def test_float32_rounding_does_not_steer_rho():
    # WHLIPBAL2 stalls at float32's accuracy floor within 200 iterations; residuals there once
    # sent rho 10x too low (1,475 iterations against 125). The float64 continuation now starts
    # from about the rho of the float64 run and needs about the float32 budget more.
    path = MPC_DIR / "WHLIPBAL2.npz"
    if not path.is_file():
        pytest.skip(f"{path} absent")
    prob = QPProblem(*load_mpc(path))
    # OSQP's rule (rho 0.1, no early polish): the case that showed the problem
    s = QPSettings.osqp(eps_abs=1e-9, eps_rel=0.0, max_iter=20000)
    plain = solve_qp(prob, s)
    mixed = solve_qp(prob, s._replace(float32_iterations=200))
    assert int(plain.status) == int(mixed.status) == QPStatus.SUCCESS
    assert int(mixed.iterations) <= int(plain.iterations) + 250  # the budget and one block
    np.testing.assert_allclose(float(mixed.rho), float(plain.rho), rtol=0.5)
