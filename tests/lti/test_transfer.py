"""Tests for jaxctl.lti (transfer): tf, tf2ss (SISO/MIMO), ss2tf, fopdt, fopdt_matrix."""

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal as sig
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxctl._plant import state_space
from jaxctl.lti import TransferFunction, fopdt, fopdt_matrix, ss2tf, tf, tf2ss


def freqresp(sys, s):
    """(p, m) frequency response C (sI - A)^{-1} B + D of a StateSpace, in NumPy."""
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    return C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D


def markov(sys, k=6):
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    out, Ak = [D], np.eye(A.shape[0])
    for _ in range(k):
        out.append(C @ Ak @ B)
        Ak = A @ Ak
    return np.stack(out)


S_POINTS = [0.3j, 1.0 + 2.0j, -0.7 + 0.1j]


# ------------------------------------------------------------------------------------------ tf2ss
def test_siso_tf2ss_matches_scipy_layout_exactly():
    num, den = [2.0, 1.0, 3.0], [4.0, 12.0, 8.0]
    got = tf2ss(num, den)
    for g, r in zip((got.A, got.B, got.C, got.D), sig.tf2ss(num, den)):
        np.testing.assert_allclose(g, r, atol=1e-14)
    assert got.dt is None and got.n_d == 0


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 3), rel=st.integers(0, 2), lead=st.booleans())
def test_random_proper_tf_same_markov_parameters_as_python_control(seed, n, rel, lead):
    rng = np.random.default_rng(seed)
    den = np.concatenate([[rng.uniform(0.5, 2.0)], rng.normal(size=n)])
    num = rng.normal(size=max(n + 1 - rel, 1))
    if lead:  # leading zeros in the numerator are stripped
        num = np.concatenate([[0.0], num])
    got = tf2ss(num, den)
    ref = control.tf2ss(control.tf(num, den))
    assert got.n_x == n
    np.testing.assert_allclose(markov(got), markov(ref), rtol=1e-9, atol=1e-9)


def test_mimo_tf2ss_by_blocks_matches_entries_and_python_control():
    num = [[[1.0], [1.0, 2.0]], [[3.0, 1.0], [1.0, 0.0, 4.0]]]
    den = [[[1.0, 1.0], [1.0, 3.0, 1.0]], [[2.0, 1.0], [1.0, 5.0, 6.0]]]
    G = tf(num, den)
    sys = tf2ss(G)
    assert (sys.n_x, sys.n_u, sys.n_y) == (6, 2, 2)
    ref = control.tf(num, den)  # (MIMO control.tf2ss needs slycot: compare frequency responses)
    for s in S_POINTS:
        np.testing.assert_allclose(freqresp(sys, s), np.asarray(G(s)), atol=1e-12)
        np.testing.assert_allclose(freqresp(sys, s), ref(s), atol=1e-12)
    # block structure: entry (0, 1) (2 states) only reaches output 0 from input 1
    np.testing.assert_array_equal(sys.B[1:3, 0], 0.0)
    np.testing.assert_array_equal(sys.C[1, 1:3], 0.0)


def test_static_gain_and_discrete_tf():
    g = tf2ss([3.0], [2.0])
    assert g.n_x == 0 and float(g.D[0, 0]) == 1.5
    d = tf2ss(tf([1.0, 0.5], [1.0, -0.5], dt=0.1))
    assert d.dt == 0.1
    np.testing.assert_allclose(freqresp(d, np.exp(0.3j)), (np.exp(0.3j) + 0.5) / (np.exp(0.3j) - 0.5))


# ------------------------------------------------------------------------------------------ ss2tf
def random_plant(seed, n=3, m=2, p=2):
    rng = np.random.default_rng(seed)
    return state_space(
        rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m))
    )


def test_ss2tf_matches_scipy_per_input():
    sys = random_plant(0, n=4, m=2, p=3)
    G = ss2tf(sys)
    assert G.shape == (3, 2)
    mats = [np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D)]
    for j in range(2):
        num, den = sig.ss2tf(*mats, input=j)
        np.testing.assert_allclose(np.stack([G.num[i][j] for i in range(3)]), num, atol=1e-11)
        np.testing.assert_allclose(G.den[0][j], den, atol=1e-12)


def test_ss2tf_tf2ss_round_trip_frequency_response():
    sys = random_plant(1)
    back = tf2ss(ss2tf(sys))
    for s in S_POINTS:
        np.testing.assert_allclose(freqresp(back, s), freqresp(sys, s), rtol=1e-9)


# ----------------------------------------------------------------------------------------- fopdt
def test_fopdt_step_is_exact_at_samples():
    K, T, theta, dt = 2.0, 3.0, 1.5, 0.5
    sys = fopdt(K, T, theta, dt)
    N = 3
    assert sys.dt == dt and sys.n_x == 1 + N
    x, y = np.zeros(sys.n_x), []
    for _ in range(20):
        y.append(float((sys.C @ x)[0]))
        x = np.asarray(sys.A @ x + sys.B[:, 0])
    t = np.arange(20) * dt
    np.testing.assert_allclose(y, np.where(t >= theta, K * (1 - np.exp(-(t - theta) / T)), 0.0), atol=1e-13)


def test_fopdt_matches_python_control_zoh_times_delay():
    sys = fopdt(-1.3, 4.0, 2.0, 1.0)
    ref = control.c2d(control.tf([-1.3], [4.0, 1.0]), 1.0) * control.tf([1.0], [1.0, 0.0, 0.0], 1.0)
    for w in (0.1, 0.7, 2.0):
        z = np.exp(1j * w)
        np.testing.assert_allclose(freqresp(sys, z)[0, 0], ref(z), rtol=1e-12)


def test_fopdt_matrix_gas_sweetening_absorber():
    """Case study G, Table 1 (time in minutes), disturbance d12 as a third column moved to E."""
    K = [[-2.5957, -0.0053, 0.0], [-1.445, 0.00175, 0.0069]]
    T = [[12.0, 6.0, 1.0], [12.0, 30.0, 6.0]]
    theta = [[6.0, 3.0, 0.0], [6.0, 3.0, 3.0]]
    sys = fopdt_matrix(K, T, theta, dt=1.0, n_d=1)
    assert (sys.n_u, sys.n_d, sys.n_y, sys.n_x) == (2, 1, 2, 6 + 6 + 3 + 3)
    for j in range(3):
        x, y = np.zeros(sys.n_x), []
        col = np.concatenate([np.asarray(sys.B), np.asarray(sys.E)], axis=1)[:, j]
        for _ in range(40):
            y.append(np.asarray(sys.C @ x))
            x = np.asarray(sys.A @ x) + col
        t = np.arange(40.0)[:, None]
        Kj, Tj, thj = (np.asarray(M)[:, j] for M in (K, T, theta))
        np.testing.assert_allclose(
            np.stack(y), np.where(t >= thj, Kj * (1 - np.exp(-(t - thj) / Tj)), 0.0), atol=1e-13
        )


def test_dead_time_rounds_to_nearest_sample():
    assert fopdt(1.0, 1.0, 0.74, 0.5).n_x == 2  # 1.48 samples -> 1
    assert fopdt(1.0, 1.0, 0.75, 0.5).n_x == 3  # 1.5 samples -> 2 (half up)
    assert fopdt(1.0, 1.0, 0.0, 0.5).n_x == 1
    np.testing.assert_allclose(fopdt(2, 1, 1, 1).A, fopdt(2.0, 1.0, 1.0, 1.0).A)  # integer inputs


# ------------------------------------------------------------------------ jit, vmap, grad, compiles
def test_jit_equals_eager_and_compiles_once():
    traces = []

    @jax.jit
    def f(num, den, K, T):
        traces.append(1)
        G = ss2tf(tf2ss(num, den))
        s = fopdt_matrix(K, T, [[2.0, 0.0]], dt=0.5)
        return G.num[0][0], G.den[0][0], s.A, s.B

    for seed in (0, 1):
        rng = np.random.default_rng(seed)
        args = (
            jnp.asarray(rng.normal(size=3)),
            jnp.asarray([1.0, *rng.normal(size=2)]),
            jnp.asarray(rng.normal(size=(1, 2))),
            jnp.asarray(rng.uniform(1, 2, size=(1, 2))),
        )
        eager_G = ss2tf(tf2ss(*args[:2]))
        eager_s = fopdt_matrix(*args[2:], [[2.0, 0.0]], dt=0.5)
        want = (eager_G.num[0][0], eager_G.den[0][0], eager_s.A, eager_s.B)
        for g, e in zip(f(*args), want):
            np.testing.assert_allclose(g, e, atol=1e-12)
    assert len(traces) == 1


def test_vmap_over_batch_equals_loop():
    plants = [random_plant(10 + i) for i in range(4)]
    batch = jax.tree.map(lambda *x: jnp.stack(x), *plants)
    out = jax.vmap(ss2tf)(batch)
    for i, p in enumerate(plants):
        for g, e in zip(jax.tree.leaves(out), jax.tree.leaves(ss2tf(p))):
            np.testing.assert_allclose(g[i], e, atol=1e-12)
    dens = jnp.asarray([[1.0, 2.0, 3.0], [2.0, 1.0, 0.5], [1.0, 0.1, 4.0]])
    sys_b = jax.vmap(lambda d: tf2ss(jnp.asarray([1.0, 1.0]), d))(dens)
    for i in range(3):
        np.testing.assert_allclose(sys_b.A[i], tf2ss([1.0, 1.0], dens[i]).A)
    Ks = jnp.asarray([1.0, -2.0])
    fb = jax.vmap(lambda k: fopdt(k, 2.0, 1.0, 0.5).A)(Ks)
    for i in range(2):
        np.testing.assert_allclose(fb[i], fopdt(Ks[i], 2.0, 1.0, 0.5).A)


def test_grad_matches_central_differences():
    sys = random_plant(2)
    W = jnp.asarray(np.random.default_rng(3).normal(size=(2, 4)))

    def cost(A, K, T, den):
        G = ss2tf(state_space(A, sys.B, sys.C, sys.D))
        c1 = jnp.sum(W[0] * G.den[0][0]) + jnp.sum(W[1] * G.num[1][0])
        f = fopdt(K, T, 1.0, 0.5)  # step response cost of the FOPDT block
        x = jnp.zeros(f.n_x)
        c2 = 0.0
        for _ in range(8):
            x = f.A @ x + f.B[:, 0]
            c2 = c2 + (f.C @ x)[0] ** 2
        c3 = jnp.sum(tf2ss(jnp.asarray([1.0, 2.0]), den).C ** 2)
        return c1 + c2 + c3

    vg = jax.jit(jax.value_and_grad(cost, argnums=(0, 1, 2, 3)))
    args = [sys.A, jnp.asarray(1.5), jnp.asarray(2.0), jnp.asarray([2.0, 3.0, 1.0])]
    grads = vg(*args)[1]
    eps = 1e-6

    def fd(k, delta):
        plus = [a + delta if i == k else a for i, a in enumerate(args)]
        minus = [a - delta if i == k else a for i, a in enumerate(args)]
        return (vg(*plus)[0] - vg(*minus)[0]) / (2 * eps)

    E = jnp.zeros((3, 3)).at[1, 2].set(eps)
    np.testing.assert_allclose(grads[0][1, 2], fd(0, E), rtol=1e-6)
    np.testing.assert_allclose(grads[1], fd(1, eps), rtol=1e-6)
    np.testing.assert_allclose(grads[2], fd(2, eps), rtol=1e-6)
    np.testing.assert_allclose(grads[3][0], fd(3, jnp.asarray([eps, 0.0, 0.0])), rtol=1e-6)


# ------------------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    "call,match",
    [
        (lambda: tf2ss([1.0, 2.0, 3.0], [1.0, 1.0]), "improper"),
        (lambda: tf2ss([1.0], [0.0, 0.0]), "identically zero"),
        (lambda: tf2ss([1.0], []), "non-empty"),
        (lambda: tf2ss([1.0], [1.0, np.nan]), "non-finite"),
        (lambda: tf([[[1.0], [1.0]]], [[[1.0, 1.0]]]), "nested layouts"),
        (lambda: tf([[[1.0]]], [1.0, 1.0]), "den is not"),
        (lambda: tf([1.0], [1.0, 1.0], dt=0.0), "dt must be positive"),
        (lambda: tf2ss(tf([1.0], [1.0, 1.0]), [1.0]), "not both"),
        (lambda: ss2tf((1.0, 2.0)), "StateSpace"),
        (lambda: fopdt(1.0, 1.0, -0.5, 0.1), "dead time must be"),
        (lambda: fopdt(1.0, 0.0, 0.5, 0.1), "time constants must be positive"),
        (lambda: fopdt(1.0, 1.0, 0.5, 0.0), "dt must be a positive"),
        (lambda: fopdt(1.0, 1.0, 0.5, -1.0), "dt must be a positive"),
        (lambda: fopdt_matrix([[1.0, 2.0]], [[1.0]], [[0.0, 0.0]], 1.0), "share one"),
        (lambda: fopdt_matrix([[1.0, 2.0]], [[1.0, 1.0]], [[0.0, 0.0]], 1.0, n_d=2), "n_d must be"),
        (lambda: jax.jit(lambda th: fopdt(1.0, 1.0, th, 0.1).A)(0.5), "concrete"),
    ],
)
def test_bad_inputs_raise(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_transfer_function_is_a_pytree():
    G = tf([1.0, 2.0], [1.0, 3.0, 2.0])
    assert isinstance(G, TransferFunction)
    G2 = jax.tree.map(lambda c: 2 * c, G)
    np.testing.assert_allclose(G2(1j), G(1j))  # scaling num and den leaves G unchanged
