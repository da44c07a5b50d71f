"""Plasma spray (seed 000 ch. 1), vehicles (ch. 6 and seed 002 Sec. 5.4) and the kiln (ch. 4)."""

import jax
import jax.numpy as jnp
import numpy as np
from plant_checks import check_equilibrium_holds, check_jit_vmap_grad, check_linearize_fd

import jaxctl
from jaxctl.lti import linearize
from jaxctl.plants import (
    KILN_RANGES,
    PLASMA_U_MAX,
    PLASMA_U_MIN,
    DynamicBicycle,
    Kiln,
    KinematicBicycle,
    PlasmaSpray,
    Unicycle,
)

# ---------------------------------------------------------------- plasma spray


def test_plasma_scales_and_limits():
    plant = PlasmaSpray()
    assert PLASMA_U_MIN == (20.0, 0.0, 300.0) and PLASMA_U_MAX == (60.0, 20.0, 600.0)
    y0, u0 = plant.operating_point()
    assert np.all(np.asarray(u0) >= PLASMA_U_MIN) and np.all(np.asarray(u0) <= PLASMA_U_MAX)
    lin = linearize(plant, y0, u0, jnp.zeros(2))
    A = np.asarray(lin.A)
    assert np.allclose(A, np.diag(np.diag(A))) and np.all(np.diag(A) < 0)  # Hurwitz, diagonal
    taus = -1.0 / np.diag(A)
    assert np.all((taus >= 1.0) & (taus <= 10.0))  # "a few ms"
    G = -np.linalg.solve(A, np.asarray(lin.B))  # static gain of the deviation model
    np.testing.assert_allclose(G, [[1.39, 0.58, 0.039], [-14.7, 9.5, 1.04]], rtol=1e-12)
    # a step disturbance dies out within 50 ms (the text's requirement for the closed loop; open loop
    # it settles to a new level) -- here: 5 time constants < 50 ms
    assert 5 * taus.max() < 50.0
    u1, d1 = u0 + jnp.array([5.0, -2.0, 40.0]), jnp.array([1.0, -10.0])
    y, _ = plant.equilibrium(u1, d1)
    np.testing.assert_allclose(plant.dynamics(y, u1, 0.0, d1), 0.0, atol=1e-10)


def test_plasma_generic():
    plant = PlasmaSpray()
    y0, u0 = plant.operating_point()
    check_jit_vmap_grad(plant, y0 + jnp.array([3.0, -50.0]), u0 + 1.0, [0.5, 2.0], "a_T", [-0.5, -0.25, -0.1])
    check_linearize_fd(plant, y0, u0, [0.5, 2.0])
    check_equilibrium_holds(plant, y0, u0, dt=0.01, steps=50)


# ---------------------------------------------------------------- vehicles


def test_dynamic_bicycle_linearises_to_eq6():
    car = DynamicBicycle()
    for speed in (5.0, 20.0):
        x_eq, u_eq = car.equilibrium(speed)
        np.testing.assert_allclose(car.dynamics(x_eq, u_eq)[1:], 0.0, atol=1e-12)
        lin = linearize(car, x_eq, u_eq)
        lat = car.linear_lateral_model(speed)
        idx = np.ix_([4, 5], [4, 5])
        np.testing.assert_allclose(np.asarray(lin.A)[idx], lat.A, rtol=1e-10)
        np.testing.assert_allclose(np.asarray(lin.B)[[4, 5], 1:], lat.B, rtol=1e-10)
    # tyre: slope B C D at the origin equals the axle's cornering stiffness (eq. 5)
    slope = jax.grad(car.tyre_f)(0.0)
    np.testing.assert_allclose(slope, 80000.0, rtol=1e-12)


def test_vehicle_generic():
    car = DynamicBicycle()
    x = jnp.array([1.0, 2.0, 0.3, 12.0, 0.5, 0.2])
    u = jnp.array([0.5, 0.05])
    check_jit_vmap_grad(car, x, u, None, "I_z", [2000.0, 2873.0, 3500.0])
    check_linearize_fd(car, x, u)
    kin = KinematicBicycle()
    check_jit_vmap_grad(kin, jnp.array([0.0, 1.0, 0.2, 8.0]), [0.3, 0.1], None, "l_r", [1.2, 1.58])
    check_linearize_fd(kin, jnp.array([0.0, 1.0, 0.2, 8.0]), jnp.array([0.3, 0.1]))
    x_eq, u_eq = kin.equilibrium((1.0, 2.0, 0.5))
    check_equilibrium_holds(kin, x_eq, u_eq, dt=0.1, steps=20)


def test_unicycle_feedback_linearisation():
    uni = Unicycle()
    x = jnp.array([0.3, -0.2, 0.7, 1.5])
    a_xy = jnp.array([0.4, -0.9])
    u = uni.input_map(x, a_xy)
    eta_dot = jax.jvp(uni.flat_state, (x,), (uni.dynamics(x, u),))[1]
    eta = uni.flat_state(x)
    np.testing.assert_allclose(eta_dot, jnp.stack([eta[1], a_xy[0], eta[3], a_xy[1]]), rtol=1e-12)
    sysd = Unicycle.double_integrator(5.0)
    Ac = jnp.array([[0.0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]])
    Bc = jnp.array([[0.0, 0], [1, 0], [0, 0], [0, 1]])
    zoh = jaxctl.c2d(jaxctl.state_space(Ac, Bc), 5.0)
    np.testing.assert_allclose(sysd.A, zoh.A, atol=1e-12)
    np.testing.assert_allclose(sysd.B, zoh.B, atol=1e-12)
    check_linearize_fd(uni, x, u)
    xs = jnp.stack([x, x * 2.0, x - 1.0])
    np.testing.assert_allclose(
        jax.vmap(lambda z: uni.dynamics(z, u))(xs), np.stack([uni.dynamics(z, u) for z in xs]), rtol=1e-14
    )
    x_eq, u_eq = uni.equilibrium((1.0, 2.0, 0.5))
    check_equilibrium_holds(uni, x_eq, u_eq, dt=0.5, steps=10)


# ---------------------------------------------------------------- kiln


def test_kiln_luminance_and_zones():
    kiln = Kiln()
    u = jnp.array([200.0, 260.0, 150.0, 5.0])
    x_eq, _ = kiln.equilibrium(u, 40.0)
    y = kiln.output(x_eq, u)
    np.testing.assert_allclose(y[1], 170.34 + 5.97 * 40.0 + 2.87 * 5.0 - 0.894 * 260.0, rtol=1e-14)
    lo, hi = KILN_RANGES["luminance"]
    assert lo <= float(y[1]) <= hi
    np.testing.assert_allclose(np.asarray(y)[[0, 2]], [0.95 * 200.0, 0.95 * 150.0])
    lin = linearize(kiln, x_eq, u, [40.0])
    np.testing.assert_allclose(lin.D[1], [0.0, -0.894, 0.0, 2.87])
    # the exact discrete FOPDT of the zones and the Pade plant share static gains and the first-order lag
    zones = kiln.zones_fopdt(0.1)
    steps = 400
    r = jaxctl.forced_response(zones, jnp.ones((steps, 2)))
    t = np.arange(steps) * 0.1
    expected = 0.95 * np.where(t >= 1.0, 1 - np.exp(-(t - 1.0) / 4.0), 0.0)
    np.testing.assert_allclose(r.y[:, 0], expected, atol=1e-12)


def test_kiln_generic():
    kiln = Kiln()
    u = jnp.array([200.0, 260.0, 150.0, 5.0])
    x_eq, _ = kiln.equilibrium(u, 40.0)
    x = x_eq + jnp.array([5.0, -3.0, 2.0, 1.0, -4.0])
    check_jit_vmap_grad(kiln, x, u, [35.0], "T1", [3.0, 4.0, 6.0])
    check_linearize_fd(kiln, x, u, [35.0])
    check_equilibrium_holds(kiln, x_eq, u, [40.0], dt=0.1, steps=30)
