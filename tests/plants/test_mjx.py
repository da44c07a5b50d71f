"""MJXPlant and the shipped cart-pole MJCF: the analytic CartPole and C MuJoCo as oracles; vmap == loop;
no recompilation; actuator gear and generalised forces; constructors and errors.

Compile budget (MJX steps compile for seconds): one jitted batched rollout (``ROLLOUT``, batch 4 x 50
steps) shared by every test, a jitted single step (``STEP``) for the loops, and one more batched rollout
for the finer time step. Everything else runs in C MuJoCo or in small analytic kernels.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mujoco.mjx")

from helpers import TraceCounter  # noqa: E402

import jaxctl  # noqa: E402
from jaxctl.plants import CartPole  # noqa: E402
from jaxctl.plants._mjx import CARTPOLE_MJCF, MJXPlant, cartpole_mjx  # noqa: E402

B, T = 4, 50  # batch and steps of the shared compiled rollout (0.5 s at the shipped 10 ms step)
# MJX's state (p, theta, p_dot, theta_dot) -> CartPole's (p, p_dot, theta, theta_dot), and back (the
# permutation is its own inverse)
TO_ANALYTIC = TO_MJX = np.array([0, 2, 1, 3])

PLANT = cartpole_mjx()
_rollout_traces = TraceCounter(lambda plant, x0, us, ds: plant.rollout(x0, us, ds))
ROLLOUT = jax.jit(jax.vmap(_rollout_traces, in_axes=(None, 0, 0, 0)))  # (B, n_x), (B, T, 1), (B, T, 2)
STEP = jax.jit(lambda plant, x, u, d: plant.dynamics(x, u, 0.0, d))


def _inputs(seed, batch=B, steps=T):
    """Initial states near upright and smooth-ish random forces (N), as NumPy float64."""
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-1, 1, (batch, 4)) * np.array([0.5, 0.3, 0.5, 0.5])
    us = np.repeat(rng.uniform(-2, 2, (batch, steps // 10, 1)), 10, axis=1)
    return x0, us, np.zeros((batch, steps, 2))


def _xml(**replace):
    text = open(CARTPOLE_MJCF).read()
    for old, new in replace.items():
        text = text.replace(old, new)
    return text


# --------------------------------------------------------------------- oracles
CP = CartPole()


def _analytic_step(h, method):
    """One step of the analytic CartPole in MJX's state order: MuJoCo's semi-implicit Euler
    (``v += h a(q, v)``, then ``q += h v``) or classic RK4 of the continuous model."""

    def step(x, u):
        xa = x[TO_ANALYTIC]
        if method == "rk4":
            return jaxctl.rk4_step(lambda z, t: CP.dynamics(z, u, t), xa, 0.0, h)[TO_MJX]
        acc = CP.dynamics(xa, u)[TO_ANALYTIC][2:]  # (p_acc, theta_acc)
        v = x[2:] + h * acc
        return jnp.concatenate([x[:2] + h * v, v])

    return step


def _analytic_rollout(h, method):
    step = _analytic_step(h, method)

    def run(x0, us):
        xs = jax.lax.scan(lambda x, u: (step(x, u), step(x, u)), x0, us)[1]
        return jnp.concatenate([x0[None], xs])

    return jax.jit(jax.vmap(run))


def _c_rollout(mj_model, x0, us, ds=None):
    """C MuJoCo (``mujoco.mj_step``) trajectory ``(T + 1, 4)`` of one initial state."""
    data = mujoco.MjData(mj_model)
    data.qpos[:], data.qvel[:] = x0[:2], x0[2:]
    out = [np.array(x0)]
    for k in range(len(us)):
        data.ctrl[:] = us[k]
        if ds is not None:
            data.qfrc_applied[:] = ds[k]
        mujoco.mj_step(mj_model, data)
        out.append(np.concatenate([data.qpos, data.qvel]))
    return np.array(out)


# --------------------------------------------------------------------- tests
def test_sizes_names_and_protocol():
    p = PLANT
    assert (p.n_x, p.n_u, p.n_y, p.n_d, p.nq, p.nv, p.na) == (4, 1, 4, 2, 2, 2, 0)
    assert p.discrete and p.dt == 0.01 and p.dtype == jnp.float64
    assert p.state_names == ("slider", "hinge", "slider_dot", "hinge_dot")
    assert p.input_names == ("force",)
    x = jnp.arange(4.0)
    assert np.array_equal(p.output(x, jnp.zeros(1)), x)
    assert MJXPlant.step is MJXPlant.dynamics


def test_mjcf_is_the_analytic_cartpole():
    """The MJCF encodes CartPole's defaults exactly: C MuJoCo with integrator RK4 at 10 ms reproduces
    ``rk4_step`` of the analytic model to round-off over 1 s (no MJX, so no compile)."""
    m = mujoco.MjModel.from_xml_path(CARTPOLE_MJCF)
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    x0, us, _ = _inputs(1, batch=3, steps=100)
    ref = np.asarray(_analytic_rollout(0.01, "rk4")(jnp.asarray(x0), jnp.asarray(us)))
    for i in range(3):
        np.testing.assert_allclose(_c_rollout(m, x0[i], us[i]), ref[i], rtol=0, atol=1e-11)
    assert float(np.max(np.abs(ref[:, -1] - ref[:, 0]))) > 0.1  # the trajectories go somewhere


def test_one_step_matches_analytic_and_c():
    """One MJX step == MuJoCo's semi-implicit Euler of the analytic model == C ``mj_step`` (1e-12)."""
    m = mujoco.MjModel.from_xml_path(CARTPOLE_MJCF)
    euler = jax.jit(_analytic_step(0.01, "euler"))
    x0, us, ds = _inputs(2)
    for i in range(B):
        x1 = np.asarray(STEP(PLANT, x0[i], us[i, 0], ds[i, 0]))
        np.testing.assert_allclose(x1, euler(jnp.asarray(x0[i]), jnp.asarray(us[i, 0])), rtol=0, atol=1e-12)
        np.testing.assert_allclose(x1, _c_rollout(m, x0[i], us[i, :1])[1], rtol=0, atol=1e-12)


def test_rollouts_match_analytic_and_converge_for_small_steps():
    """Batched MJX rollouts over 0.5 s: equal to the analytic model under the same semi-implicit Euler
    (1e-10); against the continuous model (RK4 at the same step, whose own error is ~1e-9), the error is
    first order in the step: below 5e-2 at 10 ms, about 4x smaller at 2.5 ms (ratio checked in [3, 5])."""
    x0, us, ds = _inputs(3)
    xs = np.asarray(ROLLOUT(PLANT, x0, us, ds))
    assert xs.shape == (B, T + 1, 4)
    np.testing.assert_allclose(xs, _analytic_rollout(0.01, "euler")(x0, us), rtol=0, atol=1e-10)
    err_coarse = np.max(np.abs(xs - np.asarray(_analytic_rollout(0.01, "rk4")(x0, us))))

    fine = cartpole_mjx(timestep=0.0025)
    assert fine.dt == 0.0025
    us_f = np.repeat(us, 4, axis=1)  # the same piecewise-constant forces on the finer grid
    xs_f = np.asarray(ROLLOUT(fine, x0, us_f, np.zeros((B, 4 * T, 2))))
    err_fine = np.max(np.abs(xs_f - np.asarray(_analytic_rollout(0.0025, "rk4")(x0, us_f))))
    np.testing.assert_allclose(xs_f[:, ::4], xs, rtol=0, atol=err_coarse + err_fine)
    assert err_coarse < 5e-2 and err_fine < 1.5e-2
    assert 3.0 < err_coarse / err_fine < 5.0, (err_coarse, err_fine)


def test_vmap_equals_loop_and_c_mujoco():
    """The jit(vmap(scan)) batch == a Python loop of jitted single steps == C MuJoCo, per member."""
    m = mujoco.MjModel.from_xml_path(CARTPOLE_MJCF)
    x0, us, ds = _inputs(4)
    ds[:, 20:30, 1] = 0.05  # a torque pulse on the pole
    xs = np.asarray(ROLLOUT(PLANT, x0, us, ds))
    for i in range(B):
        x, loop = jnp.asarray(x0[i]), [x0[i]]
        for k in range(T):
            x = STEP(PLANT, x, us[i, k], ds[i, k])
            loop.append(np.asarray(x))
        np.testing.assert_allclose(xs[i], np.array(loop), rtol=0, atol=1e-12)
        np.testing.assert_allclose(xs[i], _c_rollout(m, x0[i], us[i], ds[i]), rtol=0, atol=1e-10)


def test_second_rollout_compiles_nothing():
    """New inputs, the rollout's own output fed back, new model parameters and a new MJCF with the same
    structure (another gear) all reuse the compiled rollout: no trace, no XLA compilation."""
    x0, us, ds = (jnp.asarray(a) for a in _inputs(5))
    heavier = PLANT.replace(model=PLANT.model.replace(body_mass=PLANT.model.body_mass * 1.5))
    geared = MJXPlant.from_xml(_xml(**{'gear="1"': 'gear="3"'}))
    inputs = [(x0 * 0.5, us + 1.0, ds), (heavier, x0, us, ds), (geared, x0, us, ds)]
    x_fed = ROLLOUT(PLANT, x0, us, ds)[:, -1]  # compiled here or by an earlier test
    traces, compiles = _rollout_traces.count, []

    def listener(event, duration, **kwargs):
        if event == "/jax/core/compile/backend_compile_duration":
            compiles.append(duration)

    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        xs_fed = ROLLOUT(PLANT, x_fed, us, ds)  # its own (committed) output as the next x0
        xs_new = ROLLOUT(PLANT, *inputs[0])
        xs_heavy, xs_gear = ROLLOUT(*inputs[1]), ROLLOUT(*inputs[2])
        jax.block_until_ready((xs_fed, xs_new, xs_heavy, xs_gear))
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert _rollout_traces.count == traces and compiles == []
    assert np.all(np.isfinite(np.asarray(xs_fed))) and not np.allclose(xs_heavy, xs_gear, atol=1e-3)


def test_actuator_gear_and_generalised_force():
    """A motor with gear 2 applies 2 ctrl; qfrc_applied on the slider acts like the motor's force."""
    x0, us, ds = _inputs(6)
    ref = np.asarray(ROLLOUT(PLANT, x0, us, ds))
    geared = MJXPlant.from_xml(_xml(**{'gear="1"': 'gear="2"'}))
    np.testing.assert_allclose(ROLLOUT(geared, x0, us / 2, ds), ref, rtol=0, atol=1e-12)
    assert not np.allclose(ROLLOUT(geared, x0, us, ds), ref, atol=1e-3)
    forced = np.concatenate([us, np.zeros_like(us)], axis=-1)  # (F, 0): force on the cart as a disturbance
    np.testing.assert_allclose(ROLLOUT(PLANT, x0, np.zeros_like(us), forced), ref, rtol=0, atol=1e-12)


def test_from_xml_path_string_and_errors():
    from_text = MJXPlant.from_xml(open(CARTPOLE_MJCF).read())
    assert from_text.dt == PLANT.dt and from_text.state_names == PLANT.state_names
    for a, b in zip(jax.tree.leaves(from_text), jax.tree.leaves(PLANT)):
        np.testing.assert_array_equal(a, b)
    assert jax.tree.structure(from_text) == jax.tree.structure(PLANT)
    with pytest.raises(ValueError, match="no MJCF file"):
        MJXPlant.from_xml("/nonexistent/robot.xml")
    with pytest.raises(ValueError, match="could not load MJCF"):
        MJXPlant.from_xml("<mujoco><worldbody><body><joint type='nope'/></body></worldbody></mujoco>")
    with pytest.raises(ValueError, match="timestep must be positive"):
        cartpole_mjx(timestep=0.0)
    with pytest.raises(ValueError, match="degrees of freedom"):
        MJXPlant.from_xml("<mujoco><worldbody/></mujoco>")
    with pytest.raises(ValueError, match="MjModel"):
        MJXPlant.from_model("cartpole.xml")
    with pytest.raises(ValueError, match=r"x must have shape \(4,\)"):
        PLANT.dynamics(jnp.zeros(3), jnp.zeros(1))
    with pytest.raises(ValueError, match=r"u must have shape \(1,\)"):
        PLANT.dynamics(jnp.zeros(4), jnp.zeros(2))
    with pytest.raises(ValueError, match=r"us must have shape \(T, 1\)"):
        PLANT.rollout(jnp.zeros(4), jnp.zeros(10))
    with pytest.raises(ValueError, match=r"ds must have shape \(10, 2\)"):
        PLANT.rollout(jnp.zeros(4), jnp.zeros((10, 1)), jnp.zeros((10, 1)))


def test_plugs_into_simulate_with_lqr():
    """``jaxctl.simulate`` runs the MJX plant in closed loop: an LQR designed on the analytic CartPole
    (linearised, ZOH-discretised at 10 ms, permuted to MuJoCo's state order) balances it, and the
    closed-loop trajectory equals a C MuJoCo loop applying the same feedback (1e-10)."""
    x_eq, u_eq = CP.equilibrium()
    lin = jaxctl.c2d(jaxctl.linearize(CP, x_eq, u_eq), PLANT.dt)
    K = np.asarray(jaxctl.dlqr(lin, jnp.diag(jnp.array([100.0, 10.0, 100.0, 1.0])), jnp.eye(1)).K)
    K_mjx = K[:, TO_ANALYTIC]  # u = -K x_cartpole = -K[:, perm] x_mjx
    x0 = np.array([0.0, 0.15, 0.0, 0.0])
    traj = jax.jit(lambda x: jaxctl.simulate(PLANT, jaxctl.state_feedback(K_mjx), x, steps=300))(x0)
    assert float(jnp.max(jnp.abs(traj.x_final))) < 1e-2  # balanced and back near the origin after 3 s
    m = mujoco.MjModel.from_xml_path(CARTPOLE_MJCF)
    data, xs = mujoco.MjData(m), [x0]
    data.qpos[:], data.qvel[:] = x0[:2], x0[2:]
    for _ in range(300):
        data.ctrl[:] = -K_mjx @ xs[-1]
        mujoco.mj_step(m, data)
        xs.append(np.concatenate([data.qpos, data.qvel]))
    np.testing.assert_allclose(traj.x, np.array(xs[:-1]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(traj.x_final, xs[-1], rtol=0, atol=1e-10)
