"""Tests for jaxctl.lti responses: forced, step and impulse (time-major) vs python-control and scipy."""

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal as sig

from jaxctl._plant import state_space
from jaxctl.lti import forced_response, impulse_response, step_response

T_VEC = np.linspace(0.0, 4.0, 41)  # one time grid (and one set of shapes) shared by the tests


def random_plant(seed, n=3, m=2, p=2, nd=1, dt=None, scale=1.0):
    rng = np.random.default_rng(seed)
    A = scale * (rng.normal(size=(n, n)) - 1.5 * np.eye(n))
    mats = (rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m)))
    return state_space(A, *mats, rng.normal(size=(n, nd)), dt=dt)


def np_mats(s):
    return [np.asarray(M) for M in (s.A, s.B, s.C, s.D)]


def plants():
    return random_plant(0), random_plant(1, dt=0.1, scale=0.3)


# ----------------------------------------------------------------------------------------- oracles
def test_continuous_linear_hold_matches_control_forced_response():
    s = random_plant(0)
    rng = np.random.default_rng(1)
    u, x0 = rng.normal(size=(41, 2)), rng.normal(size=3)
    got = forced_response(s, u, x0, T_VEC, hold="linear")
    ref = control.forced_response(control.ss(*np_mats(s)), T_VEC, u.T, x0)
    assert got.y.shape == (41, 2) and got.x.shape == (41, 3)  # time-major; control is (n, T)
    np.testing.assert_allclose(got.t, ref.t)
    np.testing.assert_allclose(got.y, ref.y.T, atol=1e-12)
    np.testing.assert_allclose(got.x, ref.x.T, atol=1e-12)


def test_continuous_zoh_matches_scipy_lsim_and_disturbance_enters_through_E():
    s = random_plant(0)
    rng = np.random.default_rng(2)
    u, d, x0 = rng.normal(size=(41, 2)), rng.normal(size=(41, 1)), rng.normal(size=3)
    got = forced_response(s, u, x0, T_VEC, d=d)
    A, B, C, D = np_mats(s)
    BE, D0 = np.hstack([B, np.asarray(s.E)]), np.hstack([D, np.zeros((2, 1))])
    _, y, x = sig.lsim((A, BE, C, D0), np.hstack([u, d]), T_VEC, x0, interp=False)
    np.testing.assert_allclose(got.y, y, atol=1e-11)
    np.testing.assert_allclose(got.x, x, atol=1e-11)


def test_discrete_matches_scipy_dlsim_and_control():
    s = random_plant(1, dt=0.1, scale=0.3)
    rng = np.random.default_rng(3)
    u, x0 = rng.normal(size=(30, 2)), rng.normal(size=3)
    got = forced_response(s, u, x0)
    t, y, x = sig.dlsim((*np_mats(s), 0.1), u, x0=x0)
    np.testing.assert_allclose(got.t, t, atol=1e-14)
    np.testing.assert_allclose(got.y, y, atol=1e-12)
    np.testing.assert_allclose(got.x, x, atol=1e-12)
    ref = control.forced_response(control.ss(*np_mats(s), 0.1), t, u.T, x0)
    np.testing.assert_allclose(got.y, ref.y.T, atol=1e-12)


@pytest.mark.filterwarnings("ignore:System has direct feedthrough")
def test_step_and_impulse_match_python_control_mimo():
    for s in plants():
        sc = control.ss(*np_mats(s), 0 if s.dt is None else s.dt)
        t = T_VEC if s.dt is None else np.arange(25) * s.dt
        T = T_VEC if s.dt is None else 25  # continuous: time vector; discrete: number of samples
        for ours, theirs in (
            (step_response, control.step_response),
            (impulse_response, control.impulse_response),
        ):
            got, ref = ours(s, T), theirs(sc, t)
            assert got.y.shape == (len(t), 2, 2)  # (T, n_y, n_u); control: (n_y, n_u, T)
            np.testing.assert_allclose(got.y, np.moveaxis(ref.y, -1, 0), atol=1e-12)
            np.testing.assert_allclose(got.x, np.moveaxis(ref.x, -1, 0), atol=1e-12)
            if s.dt is not None:  # single-input selection (discrete only, to keep compilations few)
                one = ours(s, T, input=1)
                assert one.y.shape == (len(t), 2)
                np.testing.assert_allclose(one.y, got.y[..., 1], atol=1e-14)


def test_step_response_first_order_analytic():
    s = state_space([[-2.0]], [[2.0]], [[1.0]], [[0.0]])
    got = step_response(s, T_VEC, input=0)
    np.testing.assert_allclose(got.y[:, 0], 1 - np.exp(-2 * T_VEC), atol=1e-13)


# ------------------------------------------------------------------------ jit, vmap, grad, compiles
def test_jit_equals_eager_and_second_call_compiles_nothing():
    traces = []

    @jax.jit
    def f(sc, sd, u, x0, t):
        traces.append(1)
        return (
            forced_response(sc, u, x0, t),
            forced_response(sc, u, x0, t, hold="linear"),
            forced_response(sd, u, x0),
            step_response(sd, 41),
            impulse_response(sc, t),
        )

    t = jnp.asarray(T_VEC)
    for seed in (0, 1):
        rng = np.random.default_rng(seed)
        sc, sd = random_plant(seed), random_plant(seed + 5, dt=0.1, scale=0.3)
        u, x0 = jnp.asarray(rng.normal(size=(41, 2))), jnp.asarray(rng.normal(size=3))
        eager = (
            forced_response(sc, u, x0, t),
            forced_response(sc, u, x0, t, hold="linear"),
            forced_response(sd, u, x0),
            step_response(sd, 41),
            impulse_response(sc, t),
        )
        for g, e in zip(jax.tree.leaves(f(sc, sd, u, x0, t)), jax.tree.leaves(eager)):
            np.testing.assert_allclose(g, e, atol=1e-12)
    assert len(traces) == 1


def test_vmap_over_systems_equals_loop():
    systems = [random_plant(20 + i) for i in range(4)]
    batch = jax.tree.map(lambda *x: jnp.stack(x), *systems)
    u = jnp.asarray(np.random.default_rng(4).normal(size=(41, 2)))
    t = jnp.asarray(T_VEC)
    out = jax.vmap(lambda s: forced_response(s, u, None, t).y)(batch)
    steps = jax.vmap(lambda s: step_response(s, t).y)(batch)
    for i, s in enumerate(systems):
        np.testing.assert_allclose(out[i], forced_response(s, u, None, t).y, atol=1e-12)
        np.testing.assert_allclose(steps[i], step_response(s, t).y, atol=1e-12)


def test_grad_of_step_response_cost_matches_central_differences():
    s = random_plant(6)
    W = jnp.asarray(np.random.default_rng(5).normal(size=(41, 2, 2)))

    def cost(A, h):
        sys = state_space(A, s.B, s.C, s.D, s.E)
        return jnp.sum(W * step_response(sys, jnp.arange(41.0) * h).y)

    vg = jax.jit(jax.value_and_grad(cost, argnums=(0, 1)))
    A, h = s.A, jnp.asarray(0.1)
    gA, gh = vg(A, h)[1]
    eps = 1e-6
    for i, j in [(0, 0), (2, 1)]:
        dA = jnp.zeros_like(A).at[i, j].set(eps)
        fd = (vg(A + dA, h)[0] - vg(A - dA, h)[0]) / (2 * eps)
        np.testing.assert_allclose(gA[i, j], fd, rtol=1e-6)
    np.testing.assert_allclose(gh, (vg(A, h + eps)[0] - vg(A, h - eps)[0]) / (2 * eps), rtol=1e-6)


# ------------------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    "call,match",
    [
        (lambda sc, sd: forced_response(sc, np.ones((41, 2))), "needs a time vector"),
        (lambda sc, sd: forced_response(sc, np.ones((41, 3)), t=T_VEC), r"u must have shape"),
        (lambda sc, sd: forced_response(sc, np.ones((40, 2)), t=T_VEC), r"t must have shape"),
        (lambda sc, sd: forced_response(sc, np.ones((41, 2)), t=T_VEC**2), "uniformly spaced"),
        (lambda sc, sd: forced_response(sc, np.ones((41, 2)), np.ones(2), T_VEC), "x0 must have"),
        (lambda sc, sd: forced_response(sc, np.ones((41, 2)), t=T_VEC, d=np.ones((41, 2))), "d must"),
        (lambda sc, sd: forced_response(sc, np.ones((41, 2)), t=T_VEC, hold="foh"), "hold must be"),
        (lambda sc, sd: forced_response(sd, np.ones((41, 2)), t=2 * T_VEC), "discrete plant has dt"),
        (lambda sc, sd: forced_response((sc.A, sc.B), np.ones((41, 2))), "StateSpace"),
        (lambda sc, sd: step_response(sc, 41), "continuous plant needs a time vector"),
        (lambda sc, sd: step_response(sd, 0), "must be >= 1"),
        (lambda sc, sd: step_response(sd, 10, input=2), "input must be"),
        (lambda sc, sd: impulse_response(sd, np.ones((3, 3))), "1-D time vector"),
    ],
)
def test_bad_inputs_raise(call, match):
    sc, sd = plants()
    with pytest.raises(ValueError, match=match):
        call(sc, sd)
