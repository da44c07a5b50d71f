"""Control laws of capacity and time constraints (seed 000 ch. 5, Theorems 1-6): the closed form of
Theorem 1, the guarantee on random graphs the laws were not built from, combination, jit/vmap, errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_event_graph import EQ3, direct_simulation, random_places, supply

from jaxctl import minplus as mp
from jaxctl import raise_if_failed


def random_constraint(rng, places):
    p = int(rng.integers(0, len(places)))
    if rng.random() < 0.5:
        return mp.Capacity(p, float(places[p][2] + rng.integers(0, 3)))
    return mp.MaxSojourn(p, int(places[p][3] + rng.integers(0, 3)))


def covered_from(law, c):
    """First instant the theorems cover: capacity from t = 0 (F >= e), time from tau_alpha + tau_max."""
    return 0 if isinstance(c, mp.Capacity) else int(np.max(law.tau_alpha)) + int(c.tau_max)


def guarantee_cases(switching: bool, seeds):
    """(law status, held without control, held with control from the covered instant) per random case."""
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        places = random_places(rng, n=6, m=2, extra=5, max_hold=2)
        teg = mp.timed_event_graph(places, 6, 2)
        if switching:  # a second mode with one more place (a shared resource) active every third step
            a, b = (int(i) for i in rng.integers(0, 6, 2))
            model = mp.counter_model([teg, mp.timed_event_graph([*places, (a, b, 1, 0)], 6, 2)], (0, 0, 1))
        else:
            model = mp.counter_model(teg)
        c = random_constraint(rng, places)
        law = mp.control_law(model, teg, [c])
        v = supply(60, rng.uniform(0.5, 3.0, 2))
        free = np.asarray(mp.check_constraints(teg, mp.simulate_counters(model, v), [c]))[:, 0]
        ok = np.asarray(mp.check_constraints(teg, mp.simulate_counters(model, v, law.F), [c]))[:, 0]
        out.append((int(law.status[0]), bool(free.all()), bool(ok[covered_from(law, c) :].all())))
    return out


@pytest.mark.parametrize("switching", [False, True])
def test_a_law_whose_conditions_hold_keeps_its_constraint_on_random_graphs(switching):
    cases = guarantee_cases(switching, range(24))
    proven = [c for c in cases if c[0] == 0]
    assert all(held for _, _, held in proven)
    assert len(proven) >= 4 and sum(not free for _, free, _ in proven) >= 2  # not vacuous


def test_theorem_1_closed_form():
    """F = (b - m0 - (A^tau B)_i) A^(tau + 1)(j, :) for one mode (eq 17), from matrix powers."""
    teg = mp.timed_event_graph(EQ3, 8, 3)
    model = mp.counter_model(teg)
    place = 4  # theta_3 -> theta_4, input u_2 through a place with one token (tau_alpha = 0)
    law = mp.control_law(model, teg, [mp.Capacity(place, 3.0)])
    A, B = model.A, model.B
    tau, c = int(law.tau_alpha[0, 0]), int(law.input[0])
    m_alpha = float(mp.matmul(mp.matrix_power(A, tau), B)[2, c])
    assert (tau, c, m_alpha) == (0, 1, 1.0)
    want = (3.0 - 0.0 - m_alpha) + np.asarray(mp.matrix_power(A, tau + 1))[3]
    np.testing.assert_array_equal(np.asarray(law.F[c]), want)
    assert np.isinf(np.asarray(law.F)[[0, 2]]).all()
    v = supply(30, [1.0, 2.0, 1.0])  # the closed loop against a direct simulation of the places
    x, _ = direct_simulation(EQ3, 8, v, feedback=np.asarray(law.F))
    np.testing.assert_array_equal(np.asarray(mp.simulate_counters(model, v, law.F).x), x)


def test_several_constraints_combine_by_min():
    teg = mp.timed_event_graph(EQ3, 8, 3)
    model = mp.counter_model(teg)
    cons = [mp.Capacity(4, 2.0), mp.Capacity(9, 2.0), mp.MaxSojourn(8, 3)]
    both = mp.control_law(model, teg, cons)
    parts = [mp.control_law(model, teg, [c]) for c in cons]
    np.testing.assert_array_equal(np.asarray(both.F), np.min(np.stack([np.asarray(p.F) for p in parts]), 0))
    np.testing.assert_array_equal(np.asarray(both.status), [int(p.status[0]) for p in parts])


def test_failed_conditions_are_reported():
    teg = mp.timed_event_graph(EQ3, 8, 3)
    model = mp.counter_model(teg)
    law = mp.control_law(model, teg, [mp.Capacity(4, 0.5)])  # the token on u_2 -> theta_3 already breaks it
    assert int(law.status[0]) == mp.LawStatus.NEGATIVE_FEEDBACK
    with pytest.raises(Exception, match="NEGATIVE_FEEDBACK"):
        raise_if_failed(law)
    law = mp.control_law(model, teg, [mp.MaxSojourn(4, 4)])  # theta_4 also waits for u_3 (via theta_8)
    assert int(law.status[0]) == mp.LawStatus.OTHER_INPUT
    law = mp.control_law(model, teg, [mp.MaxSojourn(8, 0)])  # theta_6 -> theta_7 holds a token 1 step
    assert int(law.status[0]) == mp.LawStatus.BELOW_HOLDING
    assert int(mp.control_law(model, teg, [mp.MaxSojourn(8, 1)]).status[0]) == 0
    law = mp.control_law(model, teg, [mp.MaxSojourn(0, 1)])  # theta_2 -> theta_1 waits for u_1 itself
    assert int(law.status[0]) == mp.LawStatus.CONDITION


def test_jit_vmap_over_holding_variants_equal_a_loop():
    rng = np.random.default_rng(3)
    places = random_places(rng, n=6, m=2, extra=5, max_hold=2)
    teg = mp.timed_event_graph(places, 6, 2, max_holding=3)
    internal = np.array([not isinstance(p[0], str) for p in places])
    holds = jnp.asarray(np.where(internal, rng.integers(0, 4, (5, len(places))), 0), jnp.int32)
    cons = [mp.Capacity(len(places) - 1, 3.0), mp.MaxSojourn(len(places) - 2, 4)]

    def law(h):
        g = teg.replace(holding=h)
        return mp.control_law(mp.counter_model(g), g, cons)

    batched = jax.jit(jax.vmap(law))(holds)
    for k in range(5):
        one = law(holds[k])
        for a, b in zip(one, batched, strict=True):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b[k]))


def test_bad_constraints():
    teg = mp.timed_event_graph(EQ3, 8, 3)
    model = mp.counter_model(teg)
    with pytest.raises(ValueError, match="no constraints"):
        mp.control_law(model, teg, [])
    with pytest.raises(ValueError, match="out of range"):
        mp.control_law(model, teg, [mp.Capacity(10, 1.0)])
    with pytest.raises(ValueError, match="tau_max"):
        mp.control_law(model, teg, [mp.MaxSojourn(1, -1)])
    with pytest.raises(ValueError, match="bound"):
        mp.control_law(model, teg, [mp.Capacity(1, -1.0)])
    with pytest.raises(ValueError, match="Capacity or MaxSojourn"):
        mp.control_law(model, teg, [(1, 2.0)])
