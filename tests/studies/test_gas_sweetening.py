"""Study G (gas-sweetening absorber): the PI design steps against analytic answers, and the study's
figures, claims and ``--json`` contract."""

import json

import numpy as np
import pytest

from jaxctl.plants import GasSweeteningAbsorber
from jaxctl.plants._absorber import fopdt_step
from jaxctl.studies import gas_sweetening as gs


def test_decoupler_makes_the_steady_state_gain_diagonal():
    K = np.asarray(GasSweeteningAbsorber().static_gain)
    KD = K @ np.asarray(gs.decoupler())
    assert abs(KD[0, 1]) < 1e-12 and abs(KD[1, 0]) < 1e-12
    np.testing.assert_allclose(np.diag(KD), [np.linalg.det(K) / K[1, 1], np.linalg.det(K) / K[0, 0]])


@pytest.mark.parametrize("K, T, theta", [(2.0, 10.0, 4.0), (-0.5, 30.0, 3.0)])
def test_two_point_fit_recovers_an_fopdt(K, T, theta):
    t = np.linspace(0.0, 300.0, 30001)
    fit = gs.fopdt_fit(t, np.asarray(fopdt_step(K, T, theta, t)))
    np.testing.assert_allclose(fit, (K, T, theta), rtol=1e-3)


def test_simc_rule():
    kp, tau_i = gs.pi_tuning(2.0, 10.0, 4.0)
    assert kp == pytest.approx(10.0 / (2.0 * 8.0)) and tau_i == pytest.approx(10.0)
    assert gs.pi_tuning(1.0, 100.0, 2.0)[1] == pytest.approx(16.0)  # 4 (tau_c + theta) < T


def test_iae_is_the_sum_of_absolute_errors():
    y, r = np.array([[1.0, -1.0], [0.5, 2.0]]), np.array([[0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(gs.iae(y, r, dt=2.0), [2.0 * (1.0 + 0.5), 2.0 * (1.0 + 1.0)])


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    sweep = (gs.BETA["mpc"], gs.BETA["mpc_aggressive"])  # the sweep's vmap must equal the two loops
    return gs.run(spacing=90, sweep=sweep, out=tmp_path_factory.mktemp("gas"), progress=False)


def test_study_json_contract_and_claims(result):
    d = json.loads(result.to_json())
    for name in ("pid", "mpc", "mpc_aggressive"):
        assert len(d["iae"][name]) == 2 and all(v > 0 for v in d["iae"][name])
    assert d["qp_failures"] == {"mpc": 0, "mpc_aggressive": 0}
    assert result.claim("ordering").holds
    # each event's IAE adds up to the scenario's
    for name, rows in d["iae_per_event"].items():
        np.testing.assert_allclose(np.sum(rows, axis=0), d["iae"][name], rtol=1e-12)
    np.testing.assert_allclose(
        d["beta_sweep"]["iae"], [d["iae"]["mpc"], d["iae"]["mpc_aggressive"]], rtol=1e-6
    )
    ratio = min(d["iae"]["pid"][i] / d["iae"]["mpc"][i] for i in range(2))
    assert result.claim("mpc_halves_pid_iae").holds == (ratio >= 2.0)
    assert len(result.plots) == 2


def test_pi_design_is_the_simc_rule_on_the_fitted_loops(result):
    design = result.figures["pi_design"]
    for (K, T, theta), kp, tau_i in zip(design["fopdt"], design["kp"], design["tau_i"], strict=True):
        assert (kp, tau_i) == pytest.approx(gs.pi_tuning(K, T, theta))
        assert theta >= 3.0 - 1e-9  # at least the shorter input dead time
