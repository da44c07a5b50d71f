"""Case study A (MR-MRAC, plasma spray): a reduced run of jaxctl.studies.mrmrac and the claims that hold."""

from pathlib import Path

import numpy as np
import pytest

from jaxctl.studies import StudyResult, mrmrac


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("mrmrac")
    sweep = {  # a reduced sweep and tuning (see tests/studies/test_mrmrac_sweep.py for the parts)
        "grid_values": {"gamma": (5.0, 20.0), "sigma": (1e4, 1e8), "lam": (1e-4, 1.0)},
        "scenarios": 2,
        "horizon_ms": 40.0,
        "t_dist_ms": 20.0,
        "tune_steps": 4,
    }
    return mrmrac.run(
        out=out, progress=False, horizon_ms=60.0, t_dist_ms=30.0, sec42_horizon_ms=100.0, sweep=sweep
    )


def test_result_type_and_claim_names(result):
    assert isinstance(result, StudyResult) and result.name == "mrmrac"
    assert [c.name for c in result.claims] == list(mrmrac.CLAIM_IDS.values())  # all 18, each named once
    data = result.to_dict()
    for key in ("fig4", "mrac_scan", "claims", "eq15", "sec42", "sweep", "best_grid_point", "tuning"):
        assert key in data
    assert set(data["claims"][0]) == {"name", "claim", "measured", "holds"}


def test_fig4_claims_that_reproduce(result):
    for name in [
        "mrac_hf_grows_with_gamma",
        "mrac_gamma20_oscillates",
        "mrac_small_gamma_slow",
        "rmrac_sse_grows_with_sigma",
        "rmrac_hf_falls_with_sigma",
        "mrmrac_less_hf_than_mrac",
        "fig4_inputs_inside",
        "eq15_error_bound",
    ]:
        c = result.claim(name)
        assert c.holds, (name, c.measured)


def test_claims_that_do_not_reproduce_are_reported(result):
    # with the linear first-order plant MRAC at gamma = 20 stays stable (no unmodelled dynamics)
    unstable = result.claim("mrac_gamma20_unstable")
    assert not unstable.holds
    assert not result.claim("mrmrac_rejects_within_20ms").holds
    assert not result.claim("fig5_halves_t_oscillation").holds
    rows = result.figures["fig4"]
    assert all(np.isfinite(r["e_late_max"]) for r in rows)
    # MR-MRAC (lambda = 1) removes most of R-MRAC's (sigma = 1e8) steady-state error
    assert rows[8]["sse_v"] < 0.1 * rows[5]["sse_v"]
    assert np.isfinite(rows[8]["reject_ms"])
    # the loop does go unstable at much larger rates: bounded at gamma = 100, saturated at 3e3
    scan = {r["gamma"]: r for r in result.figures["mrac_scan"]}
    assert sorted(scan) == sorted(mrmrac.MRAC_SCAN)
    assert scan[1e2]["inputs_inside"] and not scan[3e3]["inputs_inside"]
    assert "inputs leave the limits from gamma" in unstable.measured


def test_sec42_and_outputs(result):
    assert result.claim("fig6_inputs_inside").holds
    assert result.claim("fig6_attenuates").holds
    assert len(result.figures["sec42"]["fig5"]) == 4
    assert "Claims" in result.table
    assert len(result.plots) == 5
    assert all(Path(p).stat().st_size > 1000 for p in result.plots)


def test_sweep_and_tuning(result):
    assert result.claim("tuning_lowers_cost").holds
    tuning = result.figures["tuning"]
    assert tuning["best"]["cost"] < tuning["start"]["cost"]
    assert len(tuning["history"]) == 5 and all(np.isfinite(h["cost"]) for h in tuning["history"])
    sweep = result.figures["sweep"]
    assert sweep["closed_loops"] == 16
    hf = np.asarray(sweep["mean_over_scenarios"]["hf"])
    assert hf.shape == (2, 2, 2) and np.all(hf[1] > hf[0])  # more HF energy at the larger gamma
    best = result.figures["best_grid_point"]
    cost = np.asarray(sweep["mean_over_scenarios"]["cost"])
    assert best["cost"] == pytest.approx(cost.min())  # tune_scenarios = scenarios = 2 here
    assert "Dense sweep: 16 closed loops" in result.table
