"""Case study H (PSO-tuned LQR of the cart-pole): a reduced run, gains against scipy, the cost's gradient."""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from helpers import central_difference

from jaxctl.studies import StudyResult, pso_lqr

QUICK = dict(particles=8, generations=6, seeds=2, gradient_steps=8, hybrid_generations=3, hybrid_starts=2,
             hybrid_steps=4, horizon_s=1.5, mpc_steps=3)  # fmt: skip


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return pso_lqr.run(out=tmp_path_factory.mktemp("pso_lqr"), progress=False, **QUICK)


def test_json_contract_and_consistency(result):
    assert isinstance(result, StudyResult) and result.name == "pso-lqr"
    data = json.loads(result.to_json())
    assert set(data["best_cost"]) == {"bryson", "pso", "gradient", "hybrid"}
    assert set(data["evaluations"]) == {"pso", "gradient", "hybrid"}
    assert data["evaluations"] == {"pso": 8 * 7, "gradient": 8, "hybrid": 8 * 4 + 2 * 4}
    assert 1 <= data["settle_generation"] <= 6 and len(data["settle_generations"]) == 2
    assert data["settle_generation"] == int(np.median(data["settle_generations"]))
    # the reported costs are the cost of the reported weights, recomputed here
    cost = jax.jit(pso_lqr.closed_loop_cost(1.5))
    for m, w in data["weights"].items():
        theta = jnp.log10(jnp.asarray(w["Q_diag"] + w["R"]))
        assert float(cost(theta)) == pytest.approx(data["best_cost"][m], rel=1e-9)
    c = data["best_cost"]
    assert c["pso"] == pytest.approx(min(data["pso_costs"]), rel=1e-12)
    assert max(c["pso"], c["gradient"], c["hybrid"]) < 0.6 * c["bryson"]  # each tuner beats Bryson's rule
    assert result.claim("pso_beats_bryson").holds
    assert result.claim("settles_30_40").holds == (data["settle_generation"] <= 40)
    h = np.asarray(data["history"])
    assert h.shape == (6,) and np.all(np.diff(h) <= 0)
    assert pso_lqr.settle_generation(h) == data["settle_generations"][0]
    for p in result.plots:
        assert Path(p).stat().st_size > 10_000


def test_settle_generation_rule():
    assert pso_lqr.settle_generation([10.0, 5.0, 2.0, 1.005, 1.0]) == 4
    assert pso_lqr.settle_generation([1.0, 1.0]) == 1


def test_gains_match_scipy_and_the_cost_gradient_matches_finite_differences():
    theta = np.asarray(pso_lqr.bryson_theta())
    _, A, B = pso_lqr._plant_and_model()
    Q, R = np.diag(10.0 ** theta[:4]), np.diag(10.0 ** theta[4:])
    X = scipy.linalg.solve_continuous_are(np.asarray(A), np.asarray(B), Q, R)
    K = np.linalg.solve(R, np.asarray(B).T @ X)
    np.testing.assert_allclose(pso_lqr.gains(theta), K, rtol=1e-8)
    cost = pso_lqr.closed_loop_cost(1.5)
    theta = theta + 0.3  # a point where the force limit is active only part of the time
    g = jax.jit(jax.grad(cost))(jnp.asarray(theta))
    fd = central_difference(jax.jit(cost), theta, eps=1e-5)
    np.testing.assert_allclose(g, fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())


def test_mpc_weights_part(result):
    mpc = result.figures["mpc_weights"]
    assert mpc["steps"] == 3 and len(mpc["history"]) == 3
    assert mpc["cost_tuned"] < mpc["cost_start"]  # three steps from Q = I, R = 0.01 I already help
    cost, dx0s = pso_lqr.mpc_closed_loop_cost()
    mean = jax.jit(lambda t: jnp.mean(jax.vmap(lambda x0: cost(t, x0))(dx0s)))
    theta = jnp.log(jnp.asarray(mpc["Q_diag"] + mpc["R_diag"]))
    assert float(mean(theta)) == pytest.approx(mpc["cost_tuned"], rel=1e-9)
    start = jnp.log(jnp.array([1.0, 1.0, 1.0, 1.0, 0.01, 0.01]))
    assert float(mean(start)) == pytest.approx(mpc["cost_start"], rel=1e-9)
