"""PMSM (seed 000 ch. 2), cart-pole and quadcopter (seed 001): text checks and the generic plant checks."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from plant_checks import check_equilibrium_holds, check_jit_vmap_grad, check_linearize_fd

import jaxctl
from jaxctl.lti import linearize
from jaxctl.plants import PMSM, CartPole, Quadcopter

# ---------------------------------------------------------------- PMSM


def test_pmsm_constants_and_eq7_poles():
    motor = PMSM()
    assert np.isclose(motor.torque_constant, 1.5 * 21 * 2.9e-3)
    np.testing.assert_allclose(motor.electrical_time_constants, (57e-6 / 0.091, 78e-6 / 0.091))
    x0, u0 = motor.equilibrium()
    lin = linearize(motor, x0, u0, [0.0])
    # torque constant: d(J omega_dot)/d(i_q) at i_d = 0
    np.testing.assert_allclose(lin.A[2, 1] * motor.J, motor.torque_constant, rtol=1e-12)
    # d-axis: decoupled at standstill, pole -Rs/Ld (electrical time constant)
    assert np.isclose(lin.A[0, 0], -motor.Rs / motor.Ld)
    # eq. (7) from the dq model: without cogging, poles of (i_q, omega, theta) == roots of eq. 7's den.
    smooth = dataclasses.replace(motor, cogging_amplitude=0.0)
    lin = linearize(smooth, x0, u0, [0.0])
    sub = np.ix_([1, 2, 3], [1, 2, 3])
    G7 = smooth.position_transfer_function()
    poles_lin = np.sort_complex(np.linalg.eigvals(np.asarray(lin.A)[sub]))
    poles_tf = np.sort_complex(np.roots(np.asarray(G7.den[0][0])))
    np.testing.assert_allclose(poles_lin, poles_tf, rtol=1e-8, atol=1e-6)
    # and the frequency responses agree (v_q -> theta)
    A, B, C = np.asarray(lin.A), np.asarray(lin.B)[:, 1], np.asarray(lin.C)[2]
    for w in (1.0, 100.0, 5000.0):
        s = 1j * w
        h_lin = C @ np.linalg.solve(s * np.eye(4) - A, B)
        np.testing.assert_allclose(h_lin, complex(G7(s)[0, 0]), rtol=1e-9)


def test_pmsm_carima_is_tustin_of_eq7():
    motor = PMSM()
    Ts = 1e-3
    a, b = motor.carima_polynomials(Ts)
    G7 = motor.position_transfer_function()
    for z in (0.3 + 0.4j, 2.0, -0.5 + 1.5j):
        s = 2.0 / Ts * (z - 1) / (z + 1)
        np.testing.assert_allclose(
            np.polyval(np.asarray(b), z) / np.polyval(np.asarray(a), z), complex(G7(s)[0, 0]), rtol=1e-9
        )


def test_pmsm_reluctance_torque_and_generic():
    motor = PMSM()
    x = jnp.array([-2.0, 5.0, 3.0, 0.01])
    expected = 1.5 * 21 * (2.9e-3 * 5.0 + (57e-6 - 78e-6) * (-2.0) * 5.0)
    np.testing.assert_allclose(motor.torque(x), expected, rtol=1e-12)
    u = jnp.array([0.5, 2.0])
    check_jit_vmap_grad(motor, x, u, [0.05], "Ld", [50e-6, 57e-6, 78e-6])
    check_linearize_fd(motor, x, u, [0.05])
    x_eq, u_eq = motor.equilibrium(theta=0.003, load=0.05)
    check_equilibrium_holds(motor, x_eq, u_eq, [0.05], dt=1e-4, steps=40)


# ---------------------------------------------------------------- cart-pole


def test_cartpole_linearisation_and_generic():
    cp = CartPole()
    x_eq, u_eq = cp.equilibrium()
    lin = linearize(cp, x_eq, u_eq)
    M, m, l, g = 1.0, 0.1, 0.5, 9.8
    den = l * (4.0 / 3.0 - m / (M + m))
    np.testing.assert_allclose(lin.A[3, 2], g / den, rtol=1e-12)  # unstable upright
    np.testing.assert_allclose(lin.B[3, 0], -1.0 / ((M + m) * den), rtol=1e-12)
    x = jnp.array([0.2, -0.3, 0.4, 1.0])
    check_jit_vmap_grad(cp, x, [2.0], None, "l", [0.3, 0.5, 0.8])
    check_linearize_fd(cp, x, [2.0])
    check_equilibrium_holds(cp, x_eq, u_eq, dt=0.02, steps=50)
    x_dn, u_dn = cp.equilibrium(upright=False)
    np.testing.assert_allclose(cp.dynamics(x_dn, u_dn), 0.0, atol=1e-14)


def test_cartpole_lqr_stabilises():
    cp = CartPole()
    x_eq, u_eq = cp.equilibrium()
    lin = linearize(cp, x_eq, u_eq)
    import scipy.linalg

    A, B = np.asarray(lin.A), np.asarray(lin.B)
    P = scipy.linalg.solve_continuous_are(A, B, np.diag([10.0, 1.0, 10.0, 1.0]), np.eye(1))
    K = B.T @ P
    traj = jaxctl.simulate(
        cp, jaxctl.state_feedback(jnp.asarray(K)), jnp.array([0.0, 0.0, 0.2, 0.0]), dt=0.02, steps=500
    )
    assert float(jnp.max(jnp.abs(traj.x[:, 2]))) < 0.25  # the nonlinear pendulum is caught ...
    assert float(jnp.max(jnp.abs(traj.x_final))) < 1e-2  # ... and brought back to the upright


# ---------------------------------------------------------------- quadcopter


def test_quadcopter_hover_and_generic():
    quad = Quadcopter()
    x_eq, u_eq = quad.hover(position=(1.0, -2.0, 3.0), yaw=0.3)
    np.testing.assert_allclose(jnp.sum(u_eq), quad.mass * quad.g)
    lin = linearize(quad, x_eq, u_eq)
    # near hover: thrust -> vertical acceleration 1/m; roll torque arm/Ixx
    np.testing.assert_allclose(lin.B[5], 1.0 / quad.mass, rtol=1e-12)
    np.testing.assert_allclose(lin.B[9, 3], quad.arm / quad.inertia[0], rtol=1e-10)
    x = x_eq.at[6:9].set(jnp.array([0.1, -0.2, 0.3])).at[9:12].set(jnp.array([0.5, -0.4, 0.2]))
    x = x.at[3:6].set(jnp.array([0.3, 0.1, -0.2]))
    u = u_eq * jnp.array([1.1, 0.9, 1.0, 1.05])
    check_jit_vmap_grad(quad, x, u, None, "inertia", jnp.array([[4e-3, 5e-3, 9e-3], [5e-3, 5e-3, 8e-3]]))
    check_linearize_fd(quad, x, u)
    check_equilibrium_holds(quad, x_eq, u_eq, dt=0.01, steps=50)


def test_quadcopter_euler_rates_consistent_with_body_rates():
    # the eta_ddot formula against the angular momentum balance: omega = W(eta) eta_dot
    from jaxctl.plants._underactuated import _euler_rate_map

    quad = Quadcopter()
    x = jnp.zeros(12).at[6:9].set(jnp.array([0.2, -0.1, 0.4])).at[9:12].set(jnp.array([0.3, 0.2, -0.5]))
    u = jnp.array([1.0, 1.3, 1.1, 1.2])

    def omega(t):
        # body rates along the first-order trajectory x + t f(x, u): d/dt at t = 0 is omega_dot
        xe = x + t * quad.dynamics(x, u)
        return _euler_rate_map(xe[6:9]) @ xe[9:12]

    w0 = omega(0.0)
    w_dot = jax.jit(jax.jacfwd(omega))(0.0)
    Iw = quad.inertia * w0
    expected = (quad.torques(u) - jnp.cross(w0, Iw)) / quad.inertia
    np.testing.assert_allclose(w_dot, expected, rtol=1e-10, atol=1e-12)
