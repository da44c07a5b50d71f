"""Parts of the MR-MRAC sweep and tuning (jaxctl.studies.mrmrac.sweep, .tuning) and of Section 4.2
(.sec42) that need no long simulation; the sweep, the tuning and Figs. 5-6 themselves run in
tests/studies/test_mrmrac.py's reduced study run."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxctl import signals
from jaxctl.studies import mrmrac as M
from jaxctl.studies.mrmrac import sec42 as F
from jaxctl.studies.mrmrac import sweep as S
from jaxctl.studies.mrmrac import tuning as T


def test_scenario_zero_is_the_fig4_step():
    plant, _ = M.plant_and_start()
    d0 = S.scenario_disturbance(plant, 0, 20.0)
    ref = M.disturbance(plant, injection=signals.step(20.0, M.INJECTION_STEP))
    t = jnp.linspace(0.0, 40.0, 81)
    np.testing.assert_allclose(np.asarray(jax.vmap(d0)(t)), np.asarray(jax.vmap(ref)(t)), atol=1e-12)


def test_random_scenarios_are_bounded_distinct_and_start_at_t_dist():
    plant, _ = M.plant_and_start()
    t = jnp.linspace(0.0, 200.0, 2001)
    A = np.asarray(plant.A)
    bound = np.abs(A) @ (np.abs(M.INJECTION_SENSITIVITY) * S.RANDOM_INJECTION
                         + np.abs(M.ARC_SENSITIVITY) * S.RANDOM_ARC)  # fmt: skip
    d = np.stack([np.asarray(jax.vmap(S.scenario_disturbance(plant, i, 20.0))(t)) for i in (1, 2, 3)])
    assert np.all(d[:, t < 20.0] == 0.0)
    assert np.all(np.abs(d) <= bound + 1e-12)
    assert np.max(np.abs(d[0] - d[1])) > 0.1 * bound.max()  # different keys, different signals
    # the same index gives the same scenario (fold_in of the seed's key)
    again = np.asarray(jax.vmap(S.scenario_disturbance(plant, 2, 20.0))(t))
    np.testing.assert_array_equal(again, d[1])


def test_best_grid_point_is_the_argmin_of_the_scenario_mean():
    cost = np.full((2, 3, 2, 4), 5.0)
    cost[1, 2, 0] = [1.0, 2.0, 9.0, 0.5]  # mean 3.125, the least
    cost[0, 0, 1] = [0.0, 0.0, 0.0, 20.0]  # mean 5: one good scenario is not enough
    other = np.zeros_like(cost)
    metrics = {"cost": cost, "iae": other, "hf": other, "sse": other, "settle_ms": other}
    result = {"axes": {"gamma": [1.0, 2.0], "sigma": [1e4, 1e5, 1e6], "lam": [0.1, 1.0]}, "metrics": metrics}
    best = S.best_grid_point(result)
    assert (best["gamma"], best["sigma"], best["lam"]) == (2.0, 1e6, 0.1)
    assert best["cost"] == pytest.approx(3.125)


def test_log_theta_and_bad_inputs():
    np.testing.assert_allclose(S.log_theta(20.0, 1e8, 1.0), np.log([20.0, 1e8, 1.0]))
    with pytest.raises(ValueError, match="positive"):
        S.dense_sweep({"gamma": (1.0,), "sigma": (0.0,), "lam": (1.0,)}, progress=False)
    with pytest.raises(ValueError, match="positive"):
        S.dense_sweep({"gamma": (1.0,), "sigma": (1.0,)}, progress=False)
    with pytest.raises(ValueError, match="scenarios"):
        S.dense_sweep(scenarios=0, progress=False)
    with pytest.raises(ValueError, match="tune_scenarios"):
        T.run_sweep_and_tuning(None, False, grid_values={"gamma": (1.0,), "sigma": (1.0,), "lam": (1.0,)},
                               scenarios=1, horizon_ms=1.0, t_dist_ms=0.5, tune_scenarios=2)  # fmt: skip


def test_float32_is_refused_with_a_clear_message():
    with jax.enable_x64(False):
        for call in (lambda: S.dense_sweep(progress=False), lambda: T.tune(steps=1, progress=False),
                     lambda: M.run(out=None, progress=False)):  # fmt: skip
            with pytest.raises(ValueError, match="needs float64"):
                call()


def test_osc_energy_sees_only_oscillations_above_the_model_bandwidth():
    t = np.arange(4000) * M.DT  # 40 ms
    slow = 5.0 * np.sin(0.1 * t) + 2700.0  # below 0.5 rad/ms
    fast = slow + 1.0 * np.sin(3.0 * t)  # 3 rad/ms, amplitude 1 K
    e_slow, e_fast = (float(F.osc_energy(jnp.asarray(x))) for x in (slow, fast))
    # Parseval: the slow sine carries 5^2 / 2 * 40 = 500 K^2 ms, nearly all of it below the cut-off; the
    # unit fast sine 40 / 2 = 20 K^2 ms, all of it above
    assert e_slow < 0.01 * 500.0
    assert e_fast - e_slow == pytest.approx(20.0, rel=0.05)
