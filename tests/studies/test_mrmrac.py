"""Case study A (MR-MRAC, plasma spray): a reduced run of jaxctl.studies.mrmrac and the claims that hold."""

from pathlib import Path

import numpy as np
import pytest

from jaxctl.studies import mrmrac


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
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


def _claims(figures):
    return {c["claim"]: c for c in figures["claims"]}


def test_fig4_claims_that_reproduce(figures):
    claims = _claims(figures)
    for key in [
        "MRAC: HF input energy grows with gamma (1 < 5 < 20)",
        "MRAC: gamma = 20 oscillates at high frequency (HF >= 10x gamma = 5)",
        "MRAC: small gamma slow (settle gamma=1 > gamma=5)",
        "R-MRAC: steady-state error grows with sigma (1e4 < 1e6 < 1e8)",
        "R-MRAC: HF energy falls as sigma grows (1e4 > 1e8)",
        "MR-MRAC lambda=1: less HF energy than MRAC gamma=20",
        "all 9 runs: commanded inputs inside the limits",
        "eq. 15: ||e|| < 2 lmax(P) d_max / lmin(Q) after the transient",
    ]:
        assert claims[key]["holds"], (key, claims[key]["measured"])


def test_claims_that_do_not_reproduce_are_reported(figures):
    claims = _claims(figures)
    # with the linear first-order plant MRAC at gamma = 20 stays stable (no unmodelled dynamics)
    assert not claims["MRAC: gamma = 20 becomes unstable"]["holds"]
    rows = figures["fig4"]
    assert all(np.isfinite(r["e_late_max"]) for r in rows)
    # MR-MRAC (lambda = 1) removes most of R-MRAC's (sigma = 1e8) steady-state error
    assert rows[8]["sse_v"] < 0.1 * rows[5]["sse_v"]
    assert np.isfinite(rows[8]["reject_ms"])
    # the loop does go unstable at much larger rates: bounded at gamma = 100, saturated at 3e3
    scan = {r["gamma"]: r for r in figures["mrac_scan"]}
    assert sorted(scan) == sorted(mrmrac.MRAC_SCAN)
    assert scan[1e2]["inputs_inside"] and not scan[3e3]["inputs_inside"]
    assert "inputs leave the limits from gamma" in claims["MRAC: gamma = 20 becomes unstable"]["measured"]


def test_sec42_and_outputs(figures):
    claims = _claims(figures)
    assert claims["Fig. 6: commanded inputs inside the limits"]["holds"]
    assert claims["Fig. 6: MR-MRAC attenuates combined disturbances (max error < open-loop shift)"]["holds"]
    assert len(figures["sec42"]["fig5"]) == 4
    assert "Claims" in figures["table"]
    assert len(figures["plots"]) == 5
    assert all(Path(p).stat().st_size > 1000 for p in figures["plots"])


def test_sweep_and_tuning(figures):
    claims = _claims(figures)
    assert claims["Tuning (adam on log gamma, sigma, lambda) lowers the cost from its start"]["holds"]
    tuning = figures["tuning"]
    assert tuning["best"]["cost"] < tuning["start"]["cost"]
    assert len(tuning["history"]) == 5 and all(np.isfinite(h["cost"]) for h in tuning["history"])
    sweep = figures["sweep"]
    assert sweep["closed_loops"] == 16
    hf = np.asarray(sweep["mean_over_scenarios"]["hf"])
    assert hf.shape == (2, 2, 2) and np.all(hf[1] > hf[0])  # more HF energy at the larger gamma
    best = figures["best_grid_point"]
    cost = np.asarray(sweep["mean_over_scenarios"]["cost"])
    assert best["cost"] == pytest.approx(cost.min())  # tune_scenarios = scenarios = 2 here
    assert "Dense sweep: 16 closed loops" in figures["table"]
