"""MRAC / R-MRAC / MR-MRAC: NumPy transcription of the law, ideal gains, jit/vmap/grad, Rohrs' example."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import TraceCounter, central_difference

import jaxctl
from jaxctl.controllers._mrac import MRACVariables, mrac, mrac_params, mrac_rates

# A 2-output, 3-input plant shaped like the plasma-spray case (n = 2, m = 3), time in ms.
A_PLANT = np.diag([-0.4, -0.25])
B_PLANT = np.array([[0.556, 0.232, 0.0156], [-3.675, 2.375, 0.26]])
A_M = -0.5 * np.eye(2)
B_M = np.array([[0.5, 0.0, 0.5], [0.0, 0.5, 0.5]])
DT = 0.01


def numpy_rates(A_m, B_m, Lam, P, sigma, lam, sgn, ym, K, L, Kf, Lf, y, r):
    """Plain transcription of eqs. (2), (10) and (13) (with eq. 9's sgn(l))."""
    e = y - ym
    dym = A_m @ ym + B_m @ r
    dK = Lam @ (sgn * B_m.T @ P @ e[:, None] @ y[None, :] - sigma * (K - Kf))
    dL = Lam @ (-sgn * B_m.T @ P @ e[:, None] @ r[None, :] - sigma * (L - Lf))
    return dym, dK, dL, lam * (K - Kf), lam * (L - Lf)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rates_match_numpy(seed):
    rng = np.random.default_rng(seed)
    n, m = 2 + seed % 2, 3
    M = rng.normal(size=(n, n))
    A_m = M - (np.max(np.linalg.eigvals(M).real) + 0.5) * np.eye(n)  # Hurwitz
    B_m = rng.normal(size=(n, m))
    R = rng.normal(size=(m, m))
    Lam = R @ R.T + 0.1 * np.eye(m)
    sigma, lam, sgn = rng.uniform(0, 2), rng.uniform(0, 3), (-1.0) ** seed
    params = mrac_params(A_m, B_m, Lam, sigma=sigma, lam=lam, sgn_l=sgn)
    P = np.asarray(params.P)
    np.testing.assert_allclose(A_m.T @ P + P @ A_m, -np.eye(n), atol=1e-12)  # eq. (7), Q = I
    ym, y, r = rng.normal(size=n), rng.normal(size=n), rng.normal(size=m)
    K, Kf = rng.normal(size=(m, n)), rng.normal(size=(m, n))
    L, Lf = rng.normal(size=(m, m)), rng.normal(size=(m, m))
    got = mrac_rates(
        params, MRACVariables(*map(jnp.asarray, (ym, K, L, Kf, Lf))), jnp.asarray(y), jnp.asarray(r)
    )
    want = numpy_rates(A_m, B_m, Lam, P, sigma, lam, sgn, ym, K, L, Kf, Lf, y, r)
    for g, w in zip(got, want):
        np.testing.assert_allclose(np.asarray(g), w, rtol=1e-12, atol=1e-12)


def test_default_P_is_identity_for_plasma_reference_model():
    np.testing.assert_allclose(np.asarray(mrac_params(A_M, B_M, 1.0).P), np.eye(2), atol=1e-14)


def test_ideal_gains_reproduce_reference_model():
    """Known plant and ideal gains (eq. 3, K* = B^+ (A - A_m), L* = B^+ B_m): y follows y_m (eq. 4)."""
    Bp = np.linalg.pinv(B_PLANT)
    K_star, L_star = Bp @ (A_PLANT - A_M), Bp @ B_M
    np.testing.assert_allclose(A_PLANT - B_PLANT @ K_star, A_M, atol=1e-12)
    plant = jaxctl.state_space(A_PLANT, B_PLANT)
    ctrl = mrac(A_M, B_M, np.diag([1e-2, 1e-3, 1e-3]), DT, K0=K_star, L0=L_star)
    ref = jaxctl.signals.step(2.0, [1.0, -2.0, 0.0], [3.0, 1.0, 0.0])
    traj = jaxctl.simulate(plant, ctrl, jnp.array([3.0, 1.0]), ref, dt=DT, steps=1000)
    cs = traj.controller_state
    # e_k = y_k - y_m(t_k): only the zero-order hold of y inside one sample separates them.
    assert float(jnp.max(jnp.abs(cs.e))) < 2e-3 * float(jnp.max(jnp.abs(traj.y)))
    np.testing.assert_allclose(np.asarray(cs.K[-1]), K_star, atol=1e-4)  # drift from the hold only
    np.testing.assert_allclose(np.asarray(cs.L[-1]), L_star, atol=1e-4)
    # the reference model inside the controller is eq. (2): from its steady state (3, 1) a step at
    # t = 2 to r = (4, -1, 0) moves it to (4, -1) with time constant 2; cs.y_m[-1] is y_m(t = 10).
    y0, y_ss = np.array([3.0, 1.0]), np.array([4.0, -1.0])
    np.testing.assert_allclose(np.asarray(cs.y_m[-1]), y_ss + (y0 - y_ss) * np.exp(-0.5 * 8.0), rtol=1e-9)


def _loop(steps=300):
    """Closed loop on the plasma-shaped plant with an input step disturbance; returns ``run(g, s, l)``."""
    plant = jaxctl.state_space(A_PLANT, B_PLANT, E=np.eye(2))
    ref = jaxctl.signals.constant([3.0, 1.0, 0.0])
    dist = jaxctl.signals.step(1.0, [0.2, -0.5])
    L0 = np.linalg.pinv(B_PLANT) @ B_M * 0.7

    def run(gamma, sigma, lam):
        ctrl = mrac(A_M, B_M, gamma * jnp.array([1e-1, 1e-2, 1e-2]), DT, sigma=sigma, lam=lam, L0=L0)
        traj = jaxctl.simulate(plant, ctrl, jnp.zeros(2), ref, dist, dt=DT, steps=steps)
        e = traj.controller_state.e
        return jnp.sum(e**2) * DT + 1e-3 * jnp.sum(traj.u**2) * DT, traj

    return run


def test_jit_equals_eager_and_no_recompile():
    run = _loop(steps=10)
    counter = TraceCounter(lambda g, s, lam: run(g, s, lam)[0])
    jitted = jax.jit(counter)
    with jax.disable_jit():
        eager = run(2.0, 1.5, 0.5)[0]
    np.testing.assert_allclose(float(jitted(2.0, 1.5, 0.5)), float(eager), rtol=1e-12)
    jitted(3.0, 0.5, 1.0).block_until_ready()
    assert counter.count == 1


def test_vmap_equals_loop():
    run = _loop()
    f = jax.jit(lambda g, s, lam: run(g, s, lam)[1].controller_state.K[-1])
    g = jnp.array([1.0, 5.0, 20.0])
    s = jnp.array([0.0, 1.0, 3.0])
    lam = jnp.array([0.0, 0.0, 2.0])
    batched = jax.jit(jax.vmap(f))(g, s, lam)
    for i in range(3):
        np.testing.assert_allclose(np.asarray(batched[i]), np.asarray(f(g[i], s[i], lam[i])), rtol=1e-10)


def test_grad_matches_central_differences():
    run = _loop()

    @jax.jit
    def cost(logp):
        return run(jnp.exp(logp[0]), jnp.exp(logp[1]), jnp.exp(logp[2]))[0]

    x0 = np.log(np.array([5.0, 1.0, 0.5]))
    g = np.asarray(jax.grad(cost)(jnp.asarray(x0)))
    fd = central_difference(lambda x: cost(jnp.asarray(x)), x0, eps=1e-5)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-10)
    assert np.all(np.abs(g) > 0)


def test_saturation_and_projection():
    plant = jaxctl.state_space(A_PLANT, B_PLANT)
    ctrl = mrac(A_M, B_M, np.array([1.0, 1.0, 1.0]), DT, u_min=-0.5, u_max=[0.5, 0.5, 0.3],
                K_bounds=(-0.1, 0.1), L_bounds=(None, 0.2))  # fmt: skip
    traj = jaxctl.simulate(plant, ctrl, jnp.array([1.0, -1.0]), jaxctl.signals.constant([5.0, 5.0, 0.0]),
                           dt=DT, steps=300)  # fmt: skip
    cs = traj.controller_state
    assert float(jnp.min(traj.u)) >= -0.5 and float(jnp.max(traj.u[:, 2])) <= 0.3
    assert float(jnp.max(jnp.abs(cs.K))) <= 0.1 + 1e-15 and float(jnp.max(cs.L)) <= 0.2
    assert float(jnp.max(jnp.abs(cs.K))) == pytest.approx(0.1)  # the bound is active


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"A_m": np.eye(2)}, "Hurwitz"),
        ({"A_m": -np.eye(3)}, "B_m must be"),
        ({"A_m": np.ones(2)}, "square"),
        ({"Lambda": np.array([1.0, -1.0, 1.0])}, "positive definite"),
        ({"Lambda": np.ones((2, 2))}, "Lambda"),
        ({"Lambda": np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])}, "symmetric"),
        ({"sigma": -1.0}, "sigma"),
        ({"lam": -0.1}, "lam"),
        ({"lam": np.nan}, "lam"),
        ({"sgn_l": 0.5}, "sgn_l"),
        ({"K0": np.zeros((2, 3))}, "K0"),
        ({"L0": np.zeros((3, 2))}, "L0"),
        ({"dt": 0.0}, "dt"),
        ({"Q": -np.eye(2)}, "Q"),
        ({"P": np.array([[1.0, 0.0], [0.0, -1.0]])}, "P"),
        ({"K_bounds": (1.0, -1.0)}, "K_bounds"),
        ({"u_min": [1.0, 1.0, 1.0], "u_max": 0.0}, "u_min"),
    ],
)
def test_bad_inputs_raise(kwargs, match):
    args = {"A_m": A_M, "B_m": B_M, "Lambda": 1.0, "dt": DT, **kwargs}
    with pytest.raises(ValueError, match=match):
        mrac(**args)


def test_bad_init_shapes_raise():
    ctrl = mrac(A_M, B_M, 1.0, DT)
    with pytest.raises(ValueError, match="y0"):
        ctrl.init(jnp.zeros(3), jnp.zeros(3))
    with pytest.raises(ValueError, match="r0"):
        ctrl.init(jnp.zeros(2), jnp.zeros(2))


# Rohrs' counterexample: plant 2/(s+1) * 229/(s^2+30s+229), reference model 3/(s+3), time in s.
# Output feedback u = -k y + l r is the SISO case n = m = 1 of the same controller.
ROHRS = jaxctl.tf2ss([458.0], [1.0, 31.0, 259.0, 229.0])
ROHRS_DT, ROHRS_STEPS = 0.01, 2500


@jax.jit
def _rohrs(sigma):
    # B_m P~ = 3 * (1/6) = 1/2, so Lambda = 2 gives Rohrs' dk/dt = e y, dl/dt = -e r (gamma = 1);
    # initial gains k = 0.65, l = 1.14 (Rohrs et al. 1985); the leakage pulls towards them (lam = 0).
    ctrl = mrac([[-3.0]], [[3.0]], 2.0, ROHRS_DT, sigma=sigma, K0=[[0.65]], L0=[[1.14]])
    r = jaxctl.signals.sine(1.85, 16.1, offset=0.3)
    traj = jaxctl.simulate(ROHRS, ctrl, jnp.zeros(3), r, dt=ROHRS_DT, steps=ROHRS_STEPS)
    return traj.y[:, 0], traj.controller_state.K[:, 0, 0], traj.controller_state.L[:, 0, 0]


def test_rohrs_plain_mrac_drifts_and_diverges():
    """Measured: k drifts 0.65 -> 1.7 (10 s) -> 8 (19 s), crosses the closed-loop stability limit
    k = (31*259 - 229)/458 = 17.0 near 20 s and the loop diverges (|y| > 100 at t ~ 21 s)."""
    y, k, _ = (np.asarray(a) for a in _rohrs(0.0))
    per_s = int(1 / ROHRS_DT)
    assert 1.3 < k[10 * per_s] < 2.5  # slow drift, while |y| is still ~1
    assert np.max(np.abs(y[: 10 * per_s])) < 1.2
    blown = ~np.isfinite(y) | (np.abs(y) > 100)
    assert blown.any()
    t_blow = np.argmax(blown) * ROHRS_DT
    assert 15.0 < t_blow < 25.0
    k_before = k[: np.argmax(blown)]
    assert np.nanmax(k_before) > 17.0  # past the stability limit of the frozen loop


def test_rohrs_sigma_modification_stays_bounded():
    y, k, l_gain = (np.asarray(a) for a in _rohrs(0.1))
    assert np.all(np.isfinite(y))
    assert np.max(np.abs(y)) < 1.0
    assert np.max(k) < 1.5 and np.max(l_gain) < 3.0
    per_s = int(1 / ROHRS_DT)
    # no drift: the last 5 s look like the 5 s before them
    assert abs(np.max(k[-5 * per_s :]) - np.max(k[-10 * per_s : -5 * per_s])) < 0.05


def _random_law(rng, n, m):
    M = rng.normal(size=(n, n))
    A_m = M - (np.max(np.linalg.eigvals(M).real) + 0.5) * np.eye(n)
    R = rng.normal(size=(m, m))
    return mrac_params(A_m, rng.normal(size=(n, m)), R @ R.T + 0.1 * np.eye(m), sigma=0.7, lam=1.3)


@pytest.mark.parametrize(("n", "m"), [(2, 3), (10, 3), (3, 12)])
def test_rates_batch_last_equal_a_loop_over_members(n, m):
    """Trailing batch axes (batch-last): batched leaves and shared leaves mixed; n = 10 and m = 12 take
    the einsum path of the products, (2, 3) the written-out one."""
    rng = np.random.default_rng(n + m)
    S = (4, 2)  # two batch axes
    base = _random_law(rng, n, m)
    Lam = np.stack([np.asarray(_random_law(rng, n, m).Lambda) for _ in range(8)], -1).reshape(m, m, *S)
    params = base._replace(Lambda=jnp.asarray(Lam), sigma=jnp.asarray(rng.uniform(0, 2, S)))
    batched = [False, True, True, False, False]  # y_m, K_f, L_f shared: the y_m rate is unbatched
    shapes = [(n,), (m, n), (m, m), (m, n), (m, m)]
    x = MRACVariables(*(jnp.asarray(rng.normal(size=s + S if b else s)) for s, b in zip(shapes, batched)))
    y, r = jnp.asarray(rng.normal(size=(n,) + S)), jnp.asarray(rng.normal(size=(m,)))
    got = mrac_rates(params, x, y, r)
    assert [g.shape for g in got] == [(n,) + S, (m, n) + S, (m, m) + S, (m, n) + S, (m, m) + S]
    for idx in np.ndindex(*S):
        at = (Ellipsis,) + idx
        p_i = params._replace(Lambda=params.Lambda[at], sigma=params.sigma[idx])
        x_i = MRACVariables(*(v[at] if b else v for v, b in zip(x, batched)))
        want = mrac_rates(p_i, x_i, y[at], r)
        ref = numpy_rates(*(np.asarray(a) for a in (p_i.A_m, p_i.B_m, p_i.Lambda, p_i.P, p_i.sigma, p_i.lam,
                          p_i.sgn_l, *x_i, y[at], r)))  # fmt: skip
        for g, w, o in zip(got, want, ref):
            np.testing.assert_allclose(np.asarray(g[at]), np.asarray(w), rtol=1e-13, atol=1e-13)
            np.testing.assert_allclose(np.asarray(w), o, rtol=1e-11, atol=1e-11)


def test_rates_reject_partial_batch_axes():
    params = mrac_params(A_M, B_M, 1.0)
    x = MRACVariables(jnp.zeros((2, 5)), jnp.zeros((3, 2, 5)), jnp.zeros((3, 3)), jnp.zeros((3, 2)),
                      jnp.zeros((3, 3)))  # fmt: skip
    with pytest.raises(ValueError, match="trailing batch axes"):
        mrac_rates(params, x, jnp.zeros((2, 4, 5)), jnp.zeros(3))
