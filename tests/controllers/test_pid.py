"""PID and cascade: against a NumPy transcription, closed-loop behaviour, jit/vmap/grad."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference

import jaxctl


def numpy_pid(kp, ki, kd, dt, tf, ys, rs, u_min=-np.inf, u_max=np.inf, mode="back_calculation", kt=None):
    """Plain transcription of the documented discrete PID (derivative on measurement)."""
    kt = ki / kp if kt is None else kt
    integral, deriv, prev = 0.0, 0.0, -ys[0]
    out = []
    for y, r in zip(ys, rs):
        e = r - y
        deriv = (tf * deriv + kd * (-y - prev)) / (tf + dt)
        raw = kp * e + integral + deriv
        u = min(max(raw, u_min), u_max)
        inc = ki * e * dt
        if mode == "back_calculation":
            inc += kt * (u - raw) * dt
        elif mode == "clamping" and ((raw > u and e > 0) or (raw < u and e < 0)):
            inc = 0.0
        integral += inc
        prev = -y
        out.append(u)
    return np.array(out)


def run(ctrl, ys, rs):
    def body(state, yr):
        u, state = ctrl.step(state, yr[0], yr[1], 0.0)
        return state, u

    state = ctrl.init(ys[0], rs[0])
    return jax.lax.scan(body, state, (ys, rs))[1]


@pytest.mark.parametrize("mode", ["none", "clamping", "back_calculation"])
def test_matches_numpy(mode):
    rng = np.random.default_rng(0)
    ys = rng.normal(size=(50, 1))
    rs = np.ones((50, 1))
    ctrl = jaxctl.pid(1.2, 3.0, 0.05, 0.01, tf=0.02, u_min=-1.0, u_max=1.5, anti_windup=mode)
    got = run(ctrl, jnp.asarray(ys), jnp.asarray(rs))
    want = numpy_pid(1.2, 3.0, 0.05, 0.01, 0.02, ys[:, 0], rs[:, 0], -1.0, 1.5, mode)
    np.testing.assert_allclose(got[:, 0], want, atol=1e-12)


def first_order_loop(ctrl, steps=400, u_lim=None):
    """PI(D) on the plant 1/(s+1) at 10 ms with a unit set point."""
    plant = jaxctl.state_space([[-1.0]], [[1.0]])
    lim = {} if u_lim is None else {"u_min": -u_lim, "u_max": u_lim}
    return jaxctl.simulate(
        plant, ctrl, jnp.zeros(1), jaxctl.signals.constant(1.0), dt=0.01, steps=steps, **lim
    )


def test_pi_removes_steady_state_error():
    traj = first_order_loop(jaxctl.pid(2.0, 4.0, dt=0.01), steps=1000)
    assert abs(1.0 - traj.y[-1, 0]) < 1e-4
    p_only = first_order_loop(jaxctl.pid(2.0, dt=0.01), steps=1000)
    np.testing.assert_allclose(p_only.y[-1, 0], 2.0 / 3.0, atol=1e-4)  # kp / (1 + kp)


def test_anti_windup_limits_overshoot():
    kw = dict(dt=0.01, u_min=-1.5, u_max=1.5)
    none = first_order_loop(jaxctl.pid(1.0, 10.0, anti_windup="none", **kw), 800)
    back = first_order_loop(jaxctl.pid(1.0, 10.0, anti_windup="back_calculation", **kw), 800)
    clamp = first_order_loop(jaxctl.pid(1.0, 10.0, anti_windup="clamping", **kw), 800)
    peak = {k: float(jnp.max(t.y)) for k, t in (("none", none), ("back", back), ("clamp", clamp))}
    assert peak["back"] < peak["none"] - 0.05 and peak["clamp"] < peak["none"] - 0.05
    assert np.all(np.abs(none.u) <= 1.5 + 1e-12)


def test_mimo_gains_and_measured_channels():
    ctrl = jaxctl.pid(jnp.array([1.0, 2.0]), 0.0, dt=0.1, measured=[2, 0])
    u, _ = ctrl.step(
        ctrl.init(jnp.zeros(3), jnp.zeros(2)),
        jnp.array([1.0, 5.0, 3.0]),
        jnp.array([0.0, 0.0]),
        0.0,
    )
    np.testing.assert_allclose(u, [-3.0, -2.0])


def test_cascade_rates_and_references():
    # Outer P on channel 0 (slow), inner P on channel 1 with reference = outer output.
    outer = jaxctl.pid(2.0, dt=0.02, measured=[0])
    inner = jaxctl.pid(3.0, dt=0.01, measured=[1])
    ctrl = jaxctl.cascade(outer, inner, every=2)
    ys = jnp.asarray(np.random.default_rng(1).normal(size=(6, 2)))
    rs = jnp.ones((6, 1))
    got = run(ctrl, ys, rs)
    held = 0.0
    for k in range(6):
        if k % 2 == 0:
            held = 2.0 * (1.0 - float(ys[k, 0]))
        np.testing.assert_allclose(got[k, 0], 3.0 * (held - float(ys[k, 1])), atol=1e-12)


def test_jit_vmap_grad():
    def cost(gains):
        traj = first_order_loop(jaxctl.pid(gains[0], gains[1], gains[2], dt=0.01), 300)
        return jnp.sum((1.0 - traj.y) ** 2) * 0.01

    g = jnp.array([2.0, 4.0, 0.05])
    np.testing.assert_allclose(jax.jit(cost)(g), cost(g), rtol=1e-12)
    batch = jnp.array([[2.0, 4.0, 0.05], [1.0, 1.0, 0.0]])
    np.testing.assert_allclose(jax.vmap(cost)(batch), [cost(b) for b in batch], rtol=1e-12)
    np.testing.assert_allclose(jax.grad(cost)(g), central_difference(cost, g), rtol=1e-5)


def test_bad_arguments():
    with pytest.raises(ValueError, match="anti_windup"):
        jaxctl.pid(1.0, anti_windup="magic")
    with pytest.raises(ValueError, match="derivative_on"):
        jaxctl.pid(1.0, derivative_on="both")
    with pytest.raises(ValueError, match="dt must be positive"):
        jaxctl.pid(1.0, dt=0.0)
    with pytest.raises(ValueError, match="every"):
        jaxctl.cascade(jaxctl.pid(1.0), jaxctl.pid(1.0), every=0)
    with pytest.raises(ValueError, match="K must be"):
        jaxctl.state_feedback(np.zeros((1, 1, 1)))
