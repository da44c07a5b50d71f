import argparse
import json
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tuning import (
    CART_M,
    GRAVITY,
    HALF_LENGTH,
    POLE_M,
    cartpole_linearisation,
    compare,
    evaluation_counts,
    evaluations_to_target,
    initial_positions,
    load_pyswarms,
    main,
    numpy_closed_loop_cost,
    numpy_lqr_gain,
    per_evaluation,
    per_evaluation_rows,
    problem,
    rosenbrock,
    run_pyswarms,
    seconds_to_target,
    seed_keys,
    summary_lines,
    time_numpy_evaluations,
)

from jaxctl.plants import CartPole
from jaxctl.studies import pso_lqr
from jaxctl.tuning import pso

PARTICLES, GENERATIONS, SEEDS = 6, 4, 2
TINY = ["--seeds", "2", "--particles", "6", "--generations", "4", "--horizon", "0.5", "--quiet"]


def _numpy_costs(x) -> np.ndarray:
    """Rosenbrock of each row, written out in NumPy (independent of the script's function)."""
    x = np.asarray(x)
    return np.array([sum(100.0 * (r[i + 1] - r[i] ** 2) ** 2 + (1.0 - r[i]) ** 2 for i in range(len(r) - 1))
                     for r in np.atleast_2d(x)])  # fmt: skip


@pytest.fixture(scope="module")
def rosenbrock_rows():
    """Part 1 of the benchmark on Rosenbrock at tiny sizes: ``(figures, rows, jaxctl's run)``."""
    have = load_pyswarms() is not None  # first: it keeps pyswarms from writing report.log into the cwd
    args = argparse.Namespace(particles=PARTICLES, generations=GENERATIONS, repeats=1, quiet=True)
    return compare(problem("rosenbrock"), seed_keys(SEEDS), args, have)


def test_jaxctl_best_costs_are_the_costs_at_the_best_points(rosenbrock_rows):
    prob = problem("rosenbrock")
    figures, rows, run = rosenbrock_rows
    assert run["evaluations"] == PARTICLES * (GENERATIONS + 1) == 30
    assert run["history"].shape == (SEEDS, GENERATIONS) and run["best_x"].shape == (SEEDS, 10)
    recomputed = _numpy_costs(run["best_x"])
    np.testing.assert_allclose(run["best_f"], recomputed, rtol=1e-12)
    assert np.median(run["best_f"]) == pytest.approx(np.median(recomputed), rel=1e-12)
    np.testing.assert_array_equal(run["history"][:, -1], run["best_f"])
    assert np.all(np.diff(run["history"], axis=1) <= 0)
    assert np.all(run["best_x"] >= prob.lower) and np.all(run["best_x"] <= prob.upper)
    assert run["vmap_max_abs_diff"] <= 1e-9 * np.max(run["best_f"])
    assert run["s_per_run"] > 0 and run["s_per_run_vmap"] > 0 and len(run["seed_s"]) == SEEDS
    # the seeds differ, and each beats the best of its own initial swarm (which pyswarms is given)
    assert run["best_f"][0] != run["best_f"][1]
    for key, f in zip(seed_keys(SEEDS), run["best_f"]):
        assert f <= _numpy_costs(initial_positions(key, prob.lower, prob.upper, PARTICLES)).min()
    jaxctl_rows = [r for r in rows if r[1] == "jaxctl pso"]
    assert len(jaxctl_rows) == 2 and all(r[3] == 30 for r in jaxctl_rows)
    assert jaxctl_rows[0][6] == pytest.approx(np.median(recomputed), rel=1e-12)  # "median best"
    assert jaxctl_rows[0][7] == pytest.approx(np.min(recomputed), rel=1e-12)  # "min best"
    assert figures["jaxctl"]["median_best_f"] == jaxctl_rows[0][6]


def test_initial_positions_are_jaxctl_initial_swarm():
    prob = problem("rosenbrock")
    key = seed_keys(SEEDS)[1]
    lo, hi = jnp.asarray(prob.lower), jnp.asarray(prob.upper)
    # no inertia, no attraction: the velocity is zero and the swarm stays where it started
    still = pso(rosenbrock, lo, hi, key=key, particles=PARTICLES, generations=1, inertia=0.0, c1=0.0, c2=0.0)
    x0 = initial_positions(key, prob.lower, prob.upper, PARTICLES)
    np.testing.assert_allclose(np.asarray(still.swarm.x), x0, rtol=0, atol=1e-13)  # jit may fuse a*b+c


def test_evaluation_counts():
    np.testing.assert_array_equal(evaluation_counts(6, 4), [12, 18, 24, 30])
    np.testing.assert_array_equal(evaluation_counts(6, 2, 4, 3), [12, 18, 22, 26, 30])
    np.testing.assert_array_equal(evaluation_counts(0, 0, 1, 5), [1, 2, 3, 4, 5])
    assert evaluation_counts(40, 100)[-1] == 4040
    assert evaluation_counts(40, 50, 4, 500)[-1] == 4040  # the benchmark's hybrid fills PSO's budget


def test_time_to_target_on_a_synthetic_history():
    history = np.array([5.0, 3.0, 2.5, 2.0, 1.0])  # a hybrid: 2 PSO generations, then 3 gradient steps
    counts = evaluation_counts(6, 2, 4, 3)  # [12, 18, 22, 26, 30]
    phases = [(2, 1.0), (3, 3.0)]  # 1 s for the PSO phase, 3 s for the gradient phase
    target = 2.02  # 1 % above 2.0: the first entry at or below it is entry 3
    assert evaluations_to_target(history, counts, target) == 26
    assert seconds_to_target(history, target, phases) == pytest.approx(1.0 + 3.0 * 2 / 3)
    assert evaluations_to_target(history, counts, 3.0) == 18  # "at or below" includes equality
    assert seconds_to_target(history, 3.0, phases) == pytest.approx(1.0)
    assert seconds_to_target(history, 5.0, phases) == pytest.approx(0.5)
    assert evaluations_to_target(history, counts, 0.5) is None
    assert seconds_to_target(history, 0.5, phases) is None


def _need_pyswarms():
    load_pyswarms()  # first: it keeps pyswarms from writing report.log into the working directory
    pytest.importorskip("pyswarms")


def test_pyswarms_runs_from_jaxctl_initial_swarm(rosenbrock_rows):
    _need_pyswarms()
    figures, rows, _ = rosenbrock_rows
    (ps_row,) = [r for r in rows if r[1] == "pyswarms 1.3.0 GlobalBestPSO"]
    assert ps_row[2] == "NumPy, whole swarm" and ps_row[3] == 30 and ps_row[8] == 1.0
    assert figures["speedup"] == pytest.approx(
        figures["pyswarms"]["s_per_run"] / figures["jaxctl"]["s_per_run"]
    )
    (line,) = summary_lines({"rosenbrock": figures})
    better = figures["jaxctl"]["median_best_f"] <= figures["pyswarms"]["median_best_f"]
    assert line.startswith("rosenbrock: pyswarms / jaxctl time") and line.endswith(
        "yes)" if better else "no)"
    )
    prob = problem("rosenbrock")
    keys = seed_keys(SEEDS)
    run = run_pyswarms(prob, keys, PARTICLES, GENERATIONS)
    assert run["evaluations"] == 30 and run["history"].shape == (SEEDS, GENERATIONS + 1)
    np.testing.assert_allclose(run["best_f"], _numpy_costs(run["best_x"]), rtol=1e-12)
    np.testing.assert_array_equal(run["history"][:, -1], run["best_f"])
    for key, h in zip(keys, run["history"]):  # its first evaluation is the given initial swarm
        x0 = initial_positions(key, prob.lower, prob.upper, PARTICLES)
        assert h[0] == pytest.approx(_numpy_costs(x0).min(), rel=1e-12)
    assert np.all(run["best_x"] >= prob.lower) and np.all(run["best_x"] <= prob.upper)


def test_pyswarms_rows_skipped_when_missing(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pyswarms", None)  # import pyswarms now raises ImportError
    monkeypatch.setitem(sys.modules, "pyswarms.single", None)
    assert load_pyswarms() is None
    assert main([*TINY, "--problems", "rosenbrock", "--json"]) == 0
    captured = capsys.readouterr()
    figures = json.loads(captured.out)
    assert "pyswarms is not installed" in captured.err
    assert figures["pyswarms"] is False
    assert set(figures["rosenbrock"]) == {"jaxctl"}
    assert figures["rosenbrock"]["jaxctl"]["evaluations"] == 30
    assert len(figures["rosenbrock"]["jaxctl"]["best_f"]) == 2


# --- the NumPy closed loop: an independent oracle for study H's cost ----------------------------

TUNED = np.log10([74.0, 11.6, 541.0, 21.6, 0.48])


def _random_theta():
    """A point drawn uniformly in the box (seed 0), where the loop is well conditioned.

    Not every point is: where the LQR gain puts a closed-loop pole far beyond the sample rate (e.g.
    ``(-1.12, 2.32, 0.71, -0.50, -1.89)``: a pole at -123 rad/s against dt = 0.02 s) the sampled loop
    chatters between the force limits, and a change of theta by 1e-15 moves the cost by 1e-4, so no
    two implementations can agree there to more than a few digits.
    """
    lo, hi = np.asarray(pso_lqr.LOG_LOWER), np.asarray(pso_lqr.LOG_UPPER)
    return lo + (hi - lo) * np.random.default_rng(0).random(5)


def _theta(name):
    return {"bryson": np.asarray(pso_lqr.bryson_theta()), "tuned": TUNED, "random": _random_theta()}[name]


def test_numpy_model_is_jaxctl_cartpole_and_its_linearisation():
    plant = CartPole()
    assert (CART_M, POLE_M, HALF_LENGTH, GRAVITY) == (plant.M, plant.m, plant.l, plant.g)
    _, A_jx, B_jx = pso_lqr._plant_and_model()
    A, B = cartpole_linearisation()
    np.testing.assert_allclose(A, np.asarray(A_jx), rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(B, np.asarray(B_jx), rtol=1e-14, atol=1e-15)
    # the gains themselves: through the costs below (compiling jaxctl's gain alone takes longer)
    for name in ("bryson", "tuned", "random"):
        assert np.all(np.linalg.eigvals(A - B @ numpy_lqr_gain(_theta(name))[None]).real < 0)


ORACLE_HORIZON_S = 5.0  # the study's horizon; one compiled JAX cost serves all the points


@pytest.mark.parametrize("name", ["bryson", "tuned", "random"])
def test_numpy_closed_loop_cost_equals_jaxctl(name):
    """The NumPy loop (SciPy's CARE, NumPy RK4) gives the study's cost to rtol 1e-9 over 5 s.

    Bryson's weights: the pole falls (from 0.5 rad it passes pi/2 at 1.84 s and spins, |theta| up
    to 25 rad; the cost is 1.29e4, against 2.67 for the tuned point and 3.33 for the random one), and
    the two agree through the fall.
    """
    theta = _theta(name)
    want = float(jax.jit(pso_lqr.closed_loop_cost(ORACLE_HORIZON_S))(theta))
    got = numpy_closed_loop_cost(theta, ORACLE_HORIZON_S)
    assert np.isfinite(want) and got == pytest.approx(want, rel=1e-9)
    assert (want > 1e3) == (name == "bryson")  # only Bryson's loop falls


def test_pyswarms_with_the_numpy_closed_loop_per_particle():
    _need_pyswarms()
    prob = problem("closed-loop", horizon_s=0.2)
    keys = seed_keys(1)
    run = run_pyswarms(prob, keys, PARTICLES, GENERATIONS, numpy_per_particle=True)
    assert run["evaluations"] == 30 and run["compile_s"] == 0.0
    assert run["history"].shape == (1, GENERATIONS + 1)
    assert run["best_f"][0] == pytest.approx(numpy_closed_loop_cost(run["best_x"][0], 0.2), rel=1e-12)
    x0 = initial_positions(keys[0], prob.lower, prob.upper, PARTICLES)
    first = min(numpy_closed_loop_cost(x, 0.2) for x in x0)
    assert run["history"][0, 0] == pytest.approx(first, rel=1e-12)
    np.testing.assert_array_equal(run["history"][:, -1], run["best_f"])


def test_per_evaluation_rows():
    prob = problem("closed-loop", horizon_s=0.1)
    one = time_numpy_evaluations(prob, seed_keys(1)[0], 3)
    assert one["evaluations"] == 3 and one["s_per_evaluation"] > 0
    one = {"evaluations": 40, "s_per_evaluation": 0.1}
    jx = {"evaluations": 4040, "s_per_run": 4.04, "s_per_run_vmap": 2.02}
    runs = {"pyswarms, NumPy closed loop, per particle (2 seeds)": {"evaluations": 4040, "s_per_run": 404.0}}
    rows = per_evaluation_rows(per_evaluation(one, jx, runs, 10))
    assert [r[0] for r in rows] == [
        "NumPy closed loop, one evaluation",
        "jaxctl pso, one jit per seed (s/run / evals)",
        "jaxctl pso, vmap over 10 seeds (s/run / evals)",
        "pyswarms, NumPy closed loop, per particle (2 seeds) (s/run / evals)",
    ]
    np.testing.assert_allclose([r[2] for r in rows], [0.1, 1e-3, 5e-4, 0.1])
    np.testing.assert_allclose([r[3] for r in rows], [1.0, 100.0, 200.0, 1.0])
