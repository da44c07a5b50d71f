"""Gradient tuning through whole closed loops: PID gains and MPC weights, against scipy.optimize."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
from helpers import central_difference

import jaxctl
from jaxctl.controllers import linear_mpc, pid
from jaxctl.tuning import gradient_tune

DT = 0.05
PLANT = jaxctl.state_space([[0.0, 1.0], [0.0, -0.5]], [[0.0], [1.0]], C=[[1.0, 0.0]])  # motor position
STEPS = jnp.array([0.5, 1.0, 2.0])  # reference steps: the scenarios


def pid_cost(log_gains, r):
    kp, ki, kd = jnp.exp(log_gains)
    ctrl = pid(kp, ki, kd, DT, tf=0.05, u_min=-3.0, u_max=3.0)
    traj = jaxctl.simulate(PLANT, ctrl, jnp.zeros(2), jnp.full((160, 1), r), dt=DT, steps=160)
    e = traj.r[:, 0] - traj.y[:, 0]
    return DT * jnp.sum(e**2 + 1e-3 * traj.u[:, 0] ** 2) / r**2


def test_pid_gains_reach_scipy_optimum_and_gradient_is_right():
    theta0 = jnp.log(jnp.array([1.0, 0.1, 0.1]))
    mean_cost = jax.jit(lambda t: jnp.mean(jax.vmap(lambda r: pid_cost(t, r))(STEPS)))
    fd = central_difference(mean_cost, np.asarray(theta0), eps=1e-6)
    np.testing.assert_allclose(jax.grad(mean_cost)(theta0), fd, rtol=1e-5)
    res = gradient_tune(pid_cost, theta0, STEPS, steps=150, learning_rate=0.1)
    ref = scipy.optimize.minimize(lambda t: float(mean_cost(t)), np.asarray(theta0), method="Nelder-Mead",
                                  options={"xatol": 1e-6, "fatol": 1e-10, "maxiter": 4000})  # fmt: skip
    assert float(res.best_f) < 0.5 * float(mean_cost(theta0))
    assert float(res.best_f) <= ref.fun * (1 + 1e-2)  # within 1 % of the derivative-free optimum
    assert float(mean_cost(res.best_x)) == float(res.best_f)


def test_mpc_input_weight_by_gradient_through_the_qp():
    Ad = jnp.array([[1.0, DT], [0.0, 1.0 - 0.5 * DT]])
    Bd = jnp.array([[0.0], [DT]])
    x0s = jnp.array([[1.0, 0.0], [-0.5, 0.5], [2.0, -1.0]])

    def cost(log_r, x0):  # tracking error plus a fixed force cost; the MPC's own R is tuned
        ctrl = linear_mpc(Ad, Bd, jnp.diag(jnp.array([1.0, 0.1])), jnp.exp(log_r) * jnp.eye(1), 8,
                          u_min=-2.0, u_max=2.0)  # fmt: skip
        plant = jaxctl.state_space(Ad, Bd, dt=DT)
        traj = jaxctl.simulate(plant, ctrl, x0, dt=DT, steps=30)
        return DT * jnp.sum(traj.x[:, 0] ** 2 + 0.05 * traj.u[:, 0] ** 2)

    mean_cost = jax.jit(lambda t: jnp.mean(jax.vmap(lambda x0: cost(t, x0))(x0s)))
    res = gradient_tune(cost, jnp.array(2.0), x0s, steps=40, learning_rate=0.3)
    grid = np.linspace(-6.0, 4.0, 41)
    costs = [float(mean_cost(jnp.asarray(t))) for t in grid]
    assert float(res.best_f) < costs[np.argmin(np.abs(grid - 2.0))]  # better than where it started
    assert float(res.best_f) <= min(costs) * (1 + 1e-3)  # as good as the best of a fine grid


def test_dlqr_weights_recover_the_performance_weights():
    # LQR is optimal for its own quadratic cost: tuning Q (R fixed) on the index with weights Q_p, R_p
    # (a long horizon, no saturation) must recover Q_p. Every gradient goes through the DARE.
    Ad = jnp.array([[1.0, 0.1], [0.0, 0.95]])
    Bd = jnp.array([[0.005], [0.1]])
    q_p, r_p = jnp.array([2.0, 0.5]), 1.0
    plant = jaxctl.state_space(Ad, Bd, dt=0.1)
    x0s = jnp.array([[1.0, 0.0], [0.0, 1.0], [1.0, -1.0]])

    def cost(log_q, x0):
        K = jaxctl.dlqr(Ad, Bd, jnp.diag(jnp.exp(log_q)), r_p * jnp.eye(1), check=False).K
        traj = jaxctl.simulate(plant, jaxctl.state_feedback(K), x0, dt=0.1, steps=400)
        return jnp.sum(traj.x**2 * q_p) + r_p * jnp.sum(traj.u**2)

    res = gradient_tune(cost, jnp.zeros(2), x0s, steps=300, learning_rate=0.05)
    np.testing.assert_allclose(np.exp(np.asarray(res.best_x)), q_p, rtol=2e-2)
    mean_cost = jax.jit(lambda t: jnp.mean(jax.vmap(lambda x0: cost(t, x0))(x0s)))
    assert float(res.best_f) <= float(mean_cost(jnp.log(q_p))) * (1 + 1e-6)


@pytest.mark.slow  # 55 s; make test-slow
def test_mrac_tuning_equals_the_studys_own_adam_loop():
    # the MR-MRAC study (case A) tunes (ln gamma, ln sigma, ln lambda) with its own adam loop; the
    # same optimizer, box and scenarios through gradient_tune give the same costs step by step
    import optax

    from jaxctl.studies.mrmrac import sweep as S
    from jaxctl.studies.mrmrac import tuning as T

    horizon, t_dist, steps = 12.0, 6.0, 3
    ref = T.tune(scenarios=1, steps=steps, horizon_ms=horizon, t_dist_ms=t_dist, progress=False)
    f = S.closed_loop_metrics(horizon, t_dist, 0)
    lo = jnp.log(jnp.array([b[0] for b in T.TUNE_BOX]))
    hi = jnp.log(jnp.array([b[1] for b in T.TUNE_BOX]))
    res = gradient_tune(
        lambda theta, i: f({"theta": theta, "scenario": i})["cost"],
        jnp.asarray(S.log_theta(5.0, 1e6, 1e-2)),
        jnp.arange(1),
        steps=steps + 1,
        optimizer=optax.chain(optax.clip_by_global_norm(1.0), optax.adam(0.3)),
        project=lambda t: jnp.clip(t, lo, hi),
    )
    np.testing.assert_allclose(res.trace, [h["cost"] for h in ref["history"]], rtol=1e-10)
    assert float(res.best_f) == pytest.approx(ref["best"]["cost"], rel=1e-10)
