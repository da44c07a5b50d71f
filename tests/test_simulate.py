"""simulate: against a plain NumPy closed loop, and under jit / vmap / grad."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from helpers import TraceCounter, central_difference

import jaxctl
from jaxctl import signals

# A lightly damped mass-spring system with a disturbance force: x = (position, velocity).
A = np.array([[0.0, 1.0], [-4.0, -0.4]])
B = np.array([[0.0], [1.0]])
E = np.array([[0.0], [0.5]])
K = np.array([[2.0, 1.5]])
DT = 0.05


def exact_discrete(dt):
    """Exact ZOH of (A, [B E]) by the augmented matrix exponential."""
    n, m = A.shape[0], B.shape[1] + E.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, np.hstack([B, E])
    Phi = scipy.linalg.expm(M * dt)
    return Phi[:n, :n], Phi[:n, n : n + 1], Phi[:n, n + 1 :]


def numpy_loop(x0, d, steps, every=1, delay=0, u_max=np.inf, noise=None):
    """Reference closed loop with ZOH-exact plant samples and the documented timing conventions."""
    Ad, Bd, Ed = exact_discrete(DT)
    x = np.array(x0, float)
    buf = [np.zeros(1)] * delay
    xs, us = [], []
    u_cmd = np.zeros(1)
    for k in range(steps):
        if k % every == 0:
            y = x + (0.0 if noise is None else noise[k])
            u_cmd = np.clip(-K @ y, -u_max, u_max)
        if delay:
            u, buf = buf[0], buf[1:] + [u_cmd]
        else:
            u = u_cmd
        xs.append(x)
        us.append(u)
        x = Ad @ x + Bd @ u + Ed @ d[k]
    return np.array(xs), np.array(us), x


@pytest.fixture(scope="module")
def plant():
    return jaxctl.state_space(A, B, E=E)


@pytest.fixture(scope="module")
def dist():
    rng = np.random.default_rng(0)
    return rng.normal(size=(200, 1))


@pytest.mark.parametrize(
    "every,delay,u_max,noisy",
    [(1, 0, np.inf, False), (4, 0, np.inf, False), (1, 3, np.inf, False), (2, 1, 0.3, True)],
)
def test_matches_numpy_loop(plant, dist, every, delay, u_max, noisy):
    noise = np.random.default_rng(1).normal(scale=0.01, size=(200, 2)) if noisy else None
    traj = jaxctl.simulate(
        plant,
        jaxctl.state_feedback(K),
        jnp.array([1.0, -0.5]),
        disturbance=dist,
        dt=DT,
        steps=200,
        control_every=every,
        substeps=8,
        input_delay=delay,
        u_max=u_max,
        u_min=-u_max,
        noise=noise,
    )
    xs, us, xf = numpy_loop([1.0, -0.5], dist, 200, every, delay, u_max, noise)
    # RK4 with 8 sub-steps of 6.25 ms against the exact exponential: error ~1e-9.
    np.testing.assert_allclose(traj.x, xs, atol=1e-8)
    np.testing.assert_allclose(traj.u, us, atol=1e-8)
    np.testing.assert_allclose(traj.x_final, xf, atol=1e-8)
    np.testing.assert_allclose(traj.y, traj.x)  # C = I, D = 0
    np.testing.assert_allclose(traj.t, np.arange(200) * DT)
    assert np.all(np.abs(traj.u) <= u_max + 1e-12)
    assert jax.tree.leaves(traj.controller_state)[0].shape[0] == 200 // every


def test_discrete_plant_and_callable_signals():
    Ad, Bd, Ed = exact_discrete(DT)
    plant = jaxctl.state_space(Ad, Bd, E=Ed, dt=DT)
    ref = signals.step(1.0, [0.5])
    dist = signals.sine(0.2, 3.0)
    ctrl = jaxctl.state_feedback(K, N=np.array([[3.0]]))
    traj = jaxctl.simulate(plant, ctrl, jnp.zeros(2), ref, dist, steps=100)
    x = np.zeros(2)
    for k in range(100):
        t = k * DT
        r = np.array([0.5 if t >= 1.0 else 0.0])
        u = -K @ x + 3.0 * r
        np.testing.assert_allclose(traj.x[k], x, atol=1e-12)
        np.testing.assert_allclose(traj.r[k], r)
        np.testing.assert_allclose(traj.d[k], [0.2 * np.sin(3.0 * t)], atol=1e-12)
        x = Ad @ x + Bd @ u + Ed @ np.array([0.2 * np.sin(3.0 * t)])


def test_open_loop_matches_python_control(plant):
    control = pytest.importorskip("control")
    u = np.sin(np.arange(300) * DT)[:, None]
    ctrl = jaxctl.Controller(lambda y0, r0: jnp.zeros((), jnp.int32), lambda s, y, r, t: (r, s + 1))
    traj = jaxctl.simulate(plant, ctrl, jnp.array([0.3, 0.0]), reference=u, dt=DT, steps=300, substeps=8)
    sysd = control.c2d(control.ss(A, B, np.eye(2), 0), DT, "zoh")
    ref = control.forced_response(sysd, U=u[:, 0], X0=[0.3, 0.0])
    np.testing.assert_allclose(traj.y, ref.outputs.T, atol=1e-8)  # python-control is channels-first


def test_jit_vmap_grad_and_no_recompile(plant, dist):
    def cost(gains, x0):
        traj = jaxctl.simulate(
            plant,
            jaxctl.state_feedback(gains[None, :]),
            x0,
            disturbance=dist,
            dt=DT,
            steps=200,
            substeps=2,
            u_min=-2.0,
            u_max=2.0,
        )
        return jnp.sum(traj.x**2) * DT + 0.1 * jnp.sum(traj.u**2) * DT

    counted = TraceCounter(cost)
    jcost = jax.jit(counted)
    x0 = jnp.array([1.0, 0.0])
    g0 = jnp.array([2.0, 1.5])
    np.testing.assert_allclose(jcost(g0, x0), cost(g0, x0), rtol=1e-12)
    jcost(jnp.array([1.0, 1.0]), jnp.array([0.0, 1.0]))
    assert counted.count == 1  # new values, no new trace

    x0s = jnp.array([[1.0, 0.0], [0.0, 1.0], [-0.5, 0.2]])
    batched = jax.vmap(cost, in_axes=(None, 0))(g0, x0s)
    np.testing.assert_allclose(batched, [cost(g0, x) for x in x0s], rtol=1e-12)

    grad = jax.grad(cost)(g0, x0)
    fd = central_difference(lambda g: cost(jnp.asarray(g), x0), np.asarray(g0))
    np.testing.assert_allclose(grad, fd, rtol=1e-5)


def test_bad_arguments(plant):
    ctrl = jaxctl.state_feedback(K)
    x0 = jnp.zeros(2)
    with pytest.raises(ValueError, match="multiple of control_every"):
        jaxctl.simulate(plant, ctrl, x0, dt=DT, steps=10, control_every=3)
    with pytest.raises(ValueError, match="dt is required"):
        jaxctl.simulate(plant, ctrl, x0, steps=10)
    with pytest.raises(ValueError, match="x0 must be"):
        jaxctl.simulate(plant, ctrl, jnp.zeros((2, 2)), dt=DT, steps=10)
    with pytest.raises(ValueError, match="disturbance array"):
        jaxctl.simulate(plant, ctrl, x0, disturbance=np.zeros((5, 1)), dt=DT, steps=10)
    with pytest.raises(ValueError, match="input_delay"):
        jaxctl.simulate(plant, ctrl, x0, dt=DT, steps=10, input_delay=-1)
    discrete = jaxctl.state_space(A, B, dt=0.1)
    with pytest.raises(ValueError, match="differs"):
        jaxctl.simulate(discrete, ctrl, x0, dt=0.2, steps=10)


def test_state_space_validation():
    with pytest.raises(ValueError, match="square"):
        jaxctl.state_space(np.zeros((2, 3)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="B must be"):
        jaxctl.state_space(np.eye(2), np.zeros((3, 1)))
    with pytest.raises(ValueError, match="non-finite"):
        jaxctl.state_space(np.array([[np.nan, 0], [0, 1]]), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="dt must be positive"):
        jaxctl.state_space(np.eye(2), np.zeros((2, 1)), dt=0.0)
