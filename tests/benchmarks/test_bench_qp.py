"""Set (d) of benchmarks/qp.py and its generator (qp_data.mpc_family), at tiny sizes."""

import math

import numpy as np
import pytest

pytest.importorskip("osqp")
pytest.importorskip("clarabel")

import qp as bench  # noqa: E402
import qp_data  # noqa: E402

N_QP = 8
MEMBERS = {spec.name: spec for spec in qp_data.FAMILY_D}


def test_generator_is_deterministic_for_a_seed():
    spec = MEMBERS["unstable-3x2-N25"]  # state boxes: some draws are infeasible and drawn again
    fresh = qp_data.family_batch.__wrapped__(spec, N_QP)  # not the cached batch
    cached = qp_data.family_batch(spec, N_QP)
    for x, y in zip([*fresh.plant, *fresh[1:]], [*cached.plant, *cached[1:]]):
        assert np.array_equal(x, y)
    assert cached.draws.max() > 1  # the redraw path ran
    other = qp_data.family_batch.__wrapped__(spec, 4, seed=1)
    assert not np.array_equal(other.plant.Ad, cached.plant.Ad)
    # a problem's draws do not depend on the batch size
    head = qp_data.family_batch.__wrapped__(spec, 4)
    assert np.array_equal(head.x0, cached.x0[:4]) and np.array_equal(head.u_prev, cached.u_prev[:4])


def test_family_d_covers_the_sizes_kinds_and_boxes():
    specs = qp_data.FAMILY_D
    assert len(specs) >= 6 and len(MEMBERS) == len(specs)
    for key, lo, hi in (("n_x", 2, 12), ("n_u", 1, 4), ("N", 10, 30)):
        values = [getattr(s, key) for s in specs]
        assert min(values) == lo and max(values) == hi, key
    assert {s.kind for s in specs} == set(qp_data.KINDS)
    assert all(s.boxes[0] == "input" for s in specs)
    assert sum("rate" in s.boxes for s in specs) >= 2
    assert sum("state" in s.boxes for s in specs) >= 2
    for s in specs:
        eig = np.abs(np.linalg.eigvals(qp_data.family_plant(s).Ad))
        if s.kind == "stable":
            assert eig.max() == pytest.approx(0.9, abs=1e-9)
        elif s.kind == "marginal":
            np.testing.assert_allclose(eig, 1.0, atol=1e-9)
        else:
            assert 1.03 <= eig.max() <= 1.08 and np.sum(eig > 1.0) <= 2  # one real mode or one pair


def _simulate(plant, x0, U):
    """``x_1..x_N`` of ``x_{k+1} = A x_k + B u_k`` (plain loop) and the MPC cost of the run."""
    x, xs, cost = x0, [], 0.0
    for k, uk in enumerate(U):
        x = plant.Ad @ x + plant.Bd @ uk
        xs.append(x)
        cost += uk @ plant.R @ uk + x @ (plant.Pf if k == len(U) - 1 else plant.Q) @ x
    return np.array(xs), cost


@pytest.mark.parametrize("name", ["unstable-3x2-N25", "stable-12x4-N10"])
def test_condensed_rows_match_a_simulation(name):
    spec = MEMBERS[name]
    b = qp_data.family_batch(spec, N_QP)
    rows = qp_data.family_rows(spec)
    rng = np.random.default_rng(7)
    offsets = []
    for i in (0, N_QP - 1):
        for _ in range(2):
            U = rng.uniform(-1, 1, (spec.N, spec.n_u))
            xs, cost = _simulate(b.plant, b.x0[i], U)
            AU = b.A @ U.ravel()
            np.testing.assert_array_equal(AU[rows["input"]], U.ravel())
            if "state" in rows:  # l = -x_max - free response, u = x_max - free response
                st = rows["state"]
                free = -qp_data.FAMILY_X_MAX - b.l[i, st]
                np.testing.assert_allclose(AU[st] + free, xs.ravel(), rtol=1e-12, atol=1e-12)
                np.testing.assert_allclose(b.u[i, st] + free, qp_data.FAMILY_X_MAX, atol=1e-12)
            if "rate" in rows:  # u_{-1} moved into the first n_u bounds
                rt = rows["rate"]
                prev = b.l[i, rt] + qp_data.FAMILY_DU_MAX
                steps = np.diff(np.vstack([b.u_prev[i], U]), axis=0).ravel()
                np.testing.assert_allclose(AU[rt] - prev, steps, atol=1e-14)
            # 1/2 U'PU + q'U is half the simulated cost, up to a constant of x0
            offsets.append((0.5 * cost - (0.5 * U.ravel() @ b.P @ U.ravel() + b.q[i] @ U.ravel()), i))
    for i in (0, N_QP - 1):
        a, c = (o for o, j in offsets if j == i)
        assert a == pytest.approx(c, rel=1e-10, abs=1e-10)


@pytest.mark.parametrize("spec", qp_data.FAMILY_D, ids=lambda s: s.name)
def test_every_qp_is_feasible_and_its_reference_refined(spec):
    P, A, q, l, u = qp_data.mpc_family(spec, N_QP)
    n = spec.N * spec.n_u
    m = n * (1 + ("rate" in spec.boxes)) + spec.N * spec.n_x * ("state" in spec.boxes)
    assert P.shape == (n, n) and A.shape == (m, n)
    assert q.shape == (N_QP, n) and l.shape == u.shape == (N_QP, m)
    x_ref = qp_data.family_batch(spec, N_QP).x_ref
    for i in range(N_QP):
        x, _, status, refined = qp_data.reference_solve(P, q[i], A, l[i], u[i])
        assert status == "Solved" and refined
        np.testing.assert_allclose(x, x_ref[i], atol=1e-12)
        Ax = A @ x
        assert np.all(Ax >= l[i] - 1e-9) and np.all(Ax <= u[i] + 1e-9)


def test_bench_d_end_to_end_at_a_tiny_size(capsys):
    members = bench.select_members("stable-2x1-N30")
    tuned = {"jaxctl eps 1e-6 early polish": bench.DEFAULTS._replace(early_polish=True)}
    result = bench.bench_d(1, n_qp=N_QP, members=members, tuned=tuned)
    assert [r["solver"] for r in result.rows] == [bench.DEFAULTS_ROW, *tuned, bench.OSQP_RATIO_ROW]
    for r in result.rows:
        assert r["member"] == "stable-2x1-N30" and r["workload"] == "d"
        assert math.isfinite(r["us_per_qp"]) and r["us_per_qp"] > 0 and math.isfinite(r["ratio"])
    (summary,) = result.summary
    assert {key for _, key in bench.SUMMARY_COLUMNS} <= set(summary)
    assert (summary["n"], summary["m"], summary["boxes"]) == (30, 60, "input+rate")
    ratio = summary["osqp_us_per_qp"] / summary["defaults_us_per_qp"]
    assert summary["defaults_ratio"] == pytest.approx(ratio)
    if summary["best_hand_tuned"] is not None:  # early polish: the exact active-set solution
        assert summary["gap_defaults_best"] == pytest.approx(
            summary["defaults_us_per_qp"] / summary["best_us_per_qp"]
        )
    bench.print_summary(result.summary)
    assert "stable-2x1-N30" in capsys.readouterr().out


def test_unknown_members_are_refused():
    with pytest.raises(SystemExit, match="unknown members"):
        bench.select_members("stable-2x1-N30,no-such-member")
    assert bench.select_members("") == qp_data.FAMILY_D


def test_set_a_has_the_defaults_row(monkeypatch):
    """Set (a) at a tiny size with only its defaults row compiled (the rest of bench_a runs as is)."""
    jaxctl_rows = bench._jaxctl_rows
    monkeypatch.setattr(bench, "_jaxctl_rows", lambda workload, variants, *args: jaxctl_rows(
        workload, {bench.DEFAULTS_ROW: variants[bench.DEFAULTS_ROW]}, *args))  # fmt: skip
    rows = {r["solver"]: r for r in bench.bench_a(1, baselines=("osqp",), n_qp=N_QP)}
    assert rows[bench.DEFAULTS_ROW]["success"] == 1.0
    assert rows[bench.OSQP_RATIO_ROW]["ratio"] == 1.0
    assert all(math.isfinite(r["ratio"]) for r in rows.values())
