"""benchmarks/mpc.py at a tiny size: its NumPy/OSQP closed loop and jaxctl's agree with the reference."""

import json

import mpc as bench
import pytest


@pytest.mark.slow  # 64 s (eight closed-loop programs to compile); make test-slow
def test_closed_loops_agree_with_the_reference(capsys):
    bench.main(["--scenarios", "3", "--steps", "4", "--repeats", "1", "--reference", "3", "--json"])
    rows = {r["solver"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    constrained = [f"{next(iter(t))}, rates + soft" for t in (bench.OSQP_ROWS, bench.JAXCTL_ROWS)]
    assert set(rows) == set(bench.OSQP_ROWS) | set(bench.JAXCTL_ROWS) | set(constrained)
    assert all(r["solved"] == 1.0 for r in rows.values())
    for name in bench.JAXCTL_ROWS:  # eps 1e-7 with polish: the exact active-set solution
        assert rows[name]["max |u - u_ref|"] < 1e-8
    assert rows[constrained[1]]["max |u - u_ref|"] < 1e-6  # eps 1e-7
    assert rows[constrained[0]]["max |u - u_ref|"] < 1e-2
    assert rows["OSQP loop warm eps 1e-7"]["max |u - u_ref|"] < 1e-4
    assert 0 < rows["OSQP loop warm eps 1e-7"]["max |u - u_ref|"]  # a real, independent solve


def test_reference_loop_moves_respect_the_input_box():
    u = bench.reference_closed_loops(bench.initial_states(2, seed=1), 5)
    assert u.shape == (2, 5, 2)
    assert abs(u).max() <= bench.U_MAX + 1e-12
    assert abs(u).max() > bench.U_MAX - 1e-6  # the box is active early on (levels far from the setpoint)
