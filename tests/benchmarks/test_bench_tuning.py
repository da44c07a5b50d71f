import argparse
import json
import sys

import jax.numpy as jnp
import numpy as np
import pytest
from tuning import (
    compare,
    evaluation_counts,
    evaluations_to_target,
    initial_positions,
    load_pyswarms,
    main,
    problem,
    rosenbrock,
    run_pyswarms,
    seconds_to_target,
    seed_keys,
    summary_lines,
)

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
