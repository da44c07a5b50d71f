"""Four-tank process, flotation tanks and four-room building against seed 002, Sec. 5.1-5.3."""

import jax.numpy as jnp
import numpy as np
import pytest
from plant_checks import check_equilibrium_holds, check_jit_vmap_grad, check_linearize_fd
from scipy.linalg import expm

import jaxctl
from jaxctl.lti import linearize
from jaxctl.plants import FlotationTanks, FourRoomBuilding, FourTank

V3 = jnp.array([3.0, 3.0])


def _printed_close(computed, printed, decimals):
    # agreement "to the printed precision": rounding error of the print, plus a hair
    np.testing.assert_allclose(computed, printed, rtol=0, atol=0.5 * 10.0**-decimals + 1e-9)


# ---------------------------------------------------------------- four tanks (Sec. 5.2, eq. 22)


def test_four_tank_equilibrium_matches_text():
    x, u = FourTank().equilibrium(V3)
    np.testing.assert_allclose(x, FourTank.paper_levels, rtol=0.02)
    np.testing.assert_allclose(u, V3)


def test_four_tank_mezoh_matches_printed_matrices():
    tank = FourTank()
    x, u = tank.equilibrium(V3)
    sysd = jaxctl.c2d(linearize(tank, x, u), 1.0, "mezoh", blocks=tank.blocks)
    paper = FourTank.paper_model()
    _printed_close(sysd.A, paper.A, 2)
    _printed_close(sysd.B, paper.B, 2)
    # the paper's coupling: h1 is fed by h4, h3 by h2 (and not the other way round)
    assert sysd.A[0, 3] > 0 and sysd.A[2, 1] > 0 and sysd.A[0, 1] == 0 and sysd.A[2, 3] == 0
    np.testing.assert_allclose(sysd.E, sysd.B)  # d = B w


def test_four_tank_generic():
    tank = FourTank()
    x, u = tank.equilibrium(V3)
    x_off = x * jnp.array([1.1, 0.9, 1.05, 1.2])
    check_jit_vmap_grad(tank, x_off, u, [0.01, -0.02], "a1", [0.06, 0.071, 0.08])
    check_linearize_fd(tank, x_off, u, [0.01, -0.02])
    check_equilibrium_holds(tank, x, u, dt=1.0, steps=50, use_simulate=True)


# ---------------------------------------------------------------- flotation tanks (Sec. 5.3, eq. 23)


def test_flotation_equilibrium_valves_match_text():
    plant = FlotationTanks()
    x, u = plant.equilibrium_inputs(2.0)
    _printed_close(u, [1.4142, 1.4142, 1.4142, 1.4142, 0.6325], 4)
    x_back, _ = plant.equilibrium(u)
    np.testing.assert_allclose(x_back, x, rtol=1e-12)


@pytest.fixture(scope="module")
def flotation_discrete():
    plant = FlotationTanks()
    x, u = plant.equilibrium_inputs(2.0)
    lin = linearize(plant, x, u)
    return plant, x, u, lin, jaxctl.c2d(lin, 5.0, "mezoh", blocks=plant.blocks)


def test_flotation_mezoh_rows_1_to_4_match_printed(flotation_discrete):
    _, _, _, _, sysd = flotation_discrete
    paper = FlotationTanks.paper_model()
    _printed_close(sysd.A[:4], paper.A[:4], 3)
    _printed_close(sysd.B[:4], paper.B[:4], 3)
    _printed_close(sysd.E, paper.E, 4)


def test_flotation_row_5_documented(flotation_discrete):
    # a correct linearisation gives row 5 = (0.145, 0.826 / 0.102, -0.229) ...
    plant, x, u, lin, sysd = flotation_discrete
    _printed_close(sysd.A[4, 3:], [0.145, 0.826], 3)
    _printed_close(sysd.B[4, 3:], [0.102, -0.229], 3)
    # ... the printed (0.157, 0.969 / 0.111, -0.248) follows when dy5/dt drops the y5-dependence of
    # tank 4's outflow k4 v4 sqrt(y4 - y5 + h4)
    head4 = x[3] - x[4] + plant.h[3]
    d_out4_dy5 = -plant.k[3] * u[3] / (2 * jnp.sqrt(head4)) / jnp.pi  # d(outflow of tank 4)/dy5
    A_c = lin.A.at[4, 4].add(-d_out4_dy5)  # dy5/dt = +outflow4 - ...: remove its y5 term from A55
    mod = jaxctl.state_space(A_c, lin.B, E=lin.E)
    sysd_mod = jaxctl.c2d(mod, 5.0, "mezoh", blocks=plant.blocks)
    paper = FlotationTanks.paper_model()
    _printed_close(sysd_mod.A[4], paper.A[4], 3)
    _printed_close(sysd_mod.B[4], paper.B[4], 3)


def test_flotation_generic():
    plant = FlotationTanks()
    x, u = plant.equilibrium_inputs(2.0)
    x_off = x + jnp.array([-0.233, -0.216, 0.233, 0.444, -0.129])  # the text's initial deviations
    ks = jnp.array([[0.1] * 5, [0.09, 0.1, 0.11, 0.1, 0.12], [0.12] * 5])
    check_jit_vmap_grad(plant, x_off, u, [0.001], "k", ks)
    check_linearize_fd(plant, x_off, u, [0.001])
    check_equilibrium_holds(plant, x, u, dt=5.0, steps=40)


# ---------------------------------------------------------------- building (Sec. 5.1)


def test_building_paper_model_and_equilibrium():
    b = FourRoomBuilding()
    x, u, d = b.operating_point(20.0, 0.0)
    np.testing.assert_allclose(u, 240.0)  # q = T s_e k_e
    lin = linearize(b, x, u, d)
    paper = b.paper_model()
    np.testing.assert_allclose(lin.A, paper.A, rtol=1e-12)
    np.testing.assert_allclose(lin.B * b.heat_capacity, paper.B, rtol=1e-12)  # u scaled by 1/(c rho V)
    np.testing.assert_allclose(lin.E, paper.E, rtol=1e-12)
    x2, _ = b.equilibrium(u + jnp.array([10.0, 0.0, -5.0, 3.0]), jnp.array([-4.0]))
    np.testing.assert_allclose(
        b.dynamics(x2, u + jnp.array([10.0, 0.0, -5.0, 3.0]), 0.0, [-4.0]), 0.0, atol=1e-12
    )


def test_building_mezoh_sparsity_and_small_h_limit():
    # mE-ZOH keeps every zero block: A_ij^d = G_i A_ij, B_ij^d = G_i B_ij (B_c = I is block diagonal, so
    # apartment 2's radiators do not enter apartment 1 directly); ZOH fills those blocks in.
    b = FourRoomBuilding()
    sys_c = b.paper_model()
    sysd = jaxctl.c2d(sys_c, 10.0, "mezoh", blocks=b.blocks)
    zoh = jaxctl.c2d(sys_c, 10.0, "zoh")
    for M in (sysd.B, zoh.B):
        assert M.shape == (4, 4)
    assert np.all(np.asarray(sysd.B)[:2, 2:] == 0) and np.all(np.asarray(sysd.B)[2:, :2] == 0)
    assert np.max(np.abs(np.asarray(zoh.B)[:2, 2:])) > 1e-6
    G1 = np.asarray(sysd.B)[:2, :2]  # = G_1 since B_c = I
    np.testing.assert_allclose(sysd.A[:2, 2:], G1 @ np.asarray(sys_c.A)[:2, 2:], rtol=1e-12)
    np.testing.assert_allclose(sysd.A[:2, :2], expm(10.0 * np.asarray(sys_c.A)[:2, :2]), rtol=1e-12)
    errs = []
    for h in (10.0, 1.0, 0.1):
        m, z = jaxctl.c2d(sys_c, h, "mezoh", blocks=b.blocks), jaxctl.c2d(sys_c, h, "zoh")
        errs.append(float(jnp.max(jnp.abs(m.A - z.A)) / h))
    assert errs[1] < 0.2 * errs[0] and errs[2] < 0.2 * errs[1] and errs[2] < 1e-6


def test_building_generic():
    b = FourRoomBuilding()
    x, u, d = b.operating_point()
    x_off = x + jnp.array([-3.2, -2.58, -1.12, 3.55])  # the text's initial deviations
    check_jit_vmap_grad(b, x_off, u, [-5.0], "k2", [1.0, 2.5, 4.0])
    check_linearize_fd(b, x_off, u, [-5.0])
    check_equilibrium_holds(b, x, u, d, dt=10.0, steps=30)
