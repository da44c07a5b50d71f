"""Gas-sweetening absorber: the state space with input delays agrees with the FOPDT table (seed 000 ch. 7)."""

import jax.numpy as jnp
import numpy as np
from plant_checks import check_equilibrium_holds, check_jit_vmap_grad, check_linearize_fd

import jaxctl
from jaxctl.plants import GasSweeteningAbsorber
from jaxctl.plants._absorber import fopdt_step

T_STEPS = 120  # minutes at dt = 1


def _steps(sys, n_in):
    """Unit-step responses of every input column: (T, n_y, n_in)."""
    return np.stack(
        [
            np.asarray(
                jaxctl.forced_response(sys, jnp.zeros((T_STEPS, sys.n_u)).at[:, j].set(1.0)).y
                if j < sys.n_u
                else jaxctl.forced_response(sys, jnp.zeros((T_STEPS, sys.n_u)), d=jnp.ones((T_STEPS, 1))).y
            )
            for j in range(n_in)
        ],
        axis=-1,
    )


def test_state_space_with_delays_matches_fopdt_table():
    plant = GasSweeteningAbsorber()
    t = np.arange(T_STEPS, dtype=float)
    y_ss = _steps(plant.discretize(1.0), 3)
    y_fo = _steps(plant.fopdt(1.0), 3)
    np.testing.assert_allclose(y_ss, y_fo, rtol=1e-10, atol=1e-12)
    table = [  # (output, input column, K, T, theta) of Table 1
        (0, 0, -2.5957, 12.0, 6.0),
        (0, 1, -0.0053, 6.0, 3.0),
        (1, 0, -1.445, 12.0, 6.0),
        (1, 1, 0.00175, 30.0, 3.0),
        (1, 2, 0.0069, 6.0, 3.0),
    ]
    for i, j, K, T, th in table:
        # the response at sample k is the state after k steps: analytic step at t = k
        np.testing.assert_allclose(y_ss[:, i, j], fopdt_step(K, T, th, t), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(y_ss[:, 0, 2], 0.0)
    np.testing.assert_allclose(plant.static_gain, [[-2.5957, -0.0053], [-1.445, 0.00175]])


def test_printed_state_space_poles_and_gains():
    # the printed A, B, C of Sec. 3.3.3: same poles, |gains| of G11, G21, G22 to 0.05 %; the signs and the
    # magnitude of G12 (C[0, 1] misprinted by a factor 10) do not follow Table 1 (documented)
    sys, delays = GasSweeteningAbsorber.paper_state_space()
    assert delays == (6.0, 3.0)
    np.testing.assert_allclose(-1.0 / np.diag(sys.A), [12.0, 6.0, 30.0], rtol=1e-3)
    G0 = -np.asarray(sys.C) @ np.linalg.solve(np.asarray(sys.A), np.asarray(sys.B))
    K = np.asarray(GasSweeteningAbsorber().static_gain)
    np.testing.assert_allclose(np.abs(G0[0, 0]), abs(K[0, 0]), rtol=5e-4)
    np.testing.assert_allclose(np.abs(G0[1, 0]), abs(K[1, 0]), rtol=5e-4)
    np.testing.assert_allclose(np.abs(G0[1, 1]), abs(K[1, 1]), rtol=5e-4)
    np.testing.assert_allclose(np.abs(G0[0, 1]), 10 * abs(K[0, 1]), rtol=5e-3)


def test_absorber_generic():
    plant = GasSweeteningAbsorber()
    u = jnp.array([0.1, -0.2])
    x_off = jnp.array([0.3, -0.1, 0.2, 0.05])
    check_jit_vmap_grad(plant, x_off, u, [0.5], "T22", [20.0, 30.0, 40.0])
    check_linearize_fd(plant, x_off, u, [0.5])
    x_eq, u_eq = plant.equilibrium(u, [0.5])
    check_equilibrium_holds(plant, x_eq, u_eq, [0.5], dt=1.0, steps=20)
