"""Study E (conflicting TEGs): the example's model, each theorem's law on it, the holding-time
variants against a loop, and the ``--json`` contract."""

import json

import numpy as np
import pytest

from jaxctl import minplus as mp
from jaxctl.studies import teg


def test_resource_arcs_follow_the_modes():
    model, g = teg.example("cteg")
    assert model.schedule == (0,) * teg.DWELL + (1,) * teg.DWELL
    A1, A2 = np.asarray(model.A[0]), np.asarray(model.A[1])
    assert A1[5, 0] == 1 and np.isinf(A2[5, 0])  # M1: theta_6 <- 1 theta_2(t) = 1 theta_1(t-1)
    assert A2[3, 6] == 2 and np.isinf(A1[3, 6])  # M2: theta_4 <- 1 theta_8(t) = 2 theta_7(t-1) (eq 6)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return teg.run(variants=64, out=tmp_path_factory.mktemp("teg"), progress=False)


def test_study_json_contract_and_claims(result):
    d = json.loads(result.to_json())
    assert set(d["laws"]) == set(teg.LAWS)
    for name, law in d["laws"].items():
        assert set(law) >= {"constraints_hold", "violations_without_control", "cycle_time", "status"}
        assert set(law["cycle_time"]) == {"uncontrolled", "controlled"}
        assert law["violations_without_control"] > 0, name
        assert law["constraints_hold"], name
        # a law never makes the graph faster than running free
        assert law["cycle_time"]["controlled"] >= law["cycle_time"]["uncontrolled"] - 1e-12
    assert result.claim("constraints_hold").holds and result.claim("violated_without_control").holds
    for name, v in d["variants"].items():
        assert v["variants"] == 64 and 0.0 <= v["constraints_hold"] <= 1.0
        if v["constraints_hold_where_conditions_hold"] is not None and name != "theorem_5":
            assert v["constraints_hold_where_conditions_hold"] == 1.0, name
    assert result.plots and result.plots[0].endswith("teg_markings.png")


def test_law_of_theorem_1_keeps_the_buffer_and_the_free_run_overflows():
    model, g = teg.example("cteg")
    v = teg.supply()
    cons = teg.LAWS["theorem_1"][1]
    law = mp.control_law(model, g, cons)
    M_free = np.asarray(mp.markings(g, mp.simulate_counters(model, v)))[:, cons[0].place]
    M_law = np.asarray(mp.markings(g, mp.simulate_counters(model, v, law.F)))[:, cons[0].place]
    assert M_free.max() > cons[0].bound >= M_law.max()


def test_variants_equal_a_loop_over_the_same_holding_times():
    got = teg.holding_variants("theorem_4", 4, seed=1, steps=40)
    import jax

    draws = jax.random.randint(jax.random.key(1), (4, len(teg.COMMON)), 1, 4)
    held = np.array([h > 0 for *_, h in teg.COMMON])
    hold_all = free_any = 0
    cycles = []
    for h in np.where(held, np.asarray(draws), 0):
        r = teg._evaluate("cteg", teg.LAWS["theorem_4"][1], h, 40)
        hold_all += int(np.all(np.asarray(r["violations_ctrl"]) == 0))
        free_any += int(np.any(np.asarray(r["violations_free"]) > 0))
        cycles.append(float(r["cycle_ctrl"]))
    assert got["constraints_hold"] == hold_all / 4 and got["violated_without_control"] == free_any / 4
    assert got["cycle_time"]["controlled"] == pytest.approx(float(np.median(cycles)))
