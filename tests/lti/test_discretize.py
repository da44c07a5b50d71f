"""Tests for jaxctl.lti (discretize): c2d (zoh, tustin/bilinear + prewarp, euler, backward_diff, mezoh)."""

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as sig
from hypothesis import given, settings
from hypothesis import strategies as st

from jaxctl._plant import state_space
from jaxctl.lti import c2d, c2d_matrices

SCIPY = {"zoh": "zoh", "tustin": "bilinear", "bilinear": "bilinear", "euler": "euler"}
SCIPY["backward_diff"] = "backward_diff"
BLOCKS = [[0, 2], [1]]  # one permuted mE-ZOH partition shared by the tests (fewer compilations)


def random_plant(seed, n=3, m=2, p=2, nd=1):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) - 1.5 * np.eye(n)
    return state_space(
        A, rng.normal(size=(n, m)), rng.normal(size=(p, n)), rng.normal(size=(p, m)), rng.normal(size=(n, nd))
    )


def mats(s):
    return [np.asarray(M) for M in (s.A, s.B, s.C, s.D)]


# ----------------------------------------------------------------------------------------- oracles
@pytest.mark.parametrize("method", list(SCIPY))
def test_matches_scipy_cont2discrete(method):
    s = random_plant(0)
    ref = sig.cont2discrete(tuple(mats(s)), 0.2, method=SCIPY[method])
    got = c2d(s, 0.2, method)
    assert got.dt == 0.2
    for g, r in zip(mats(got), ref[:4]):
        np.testing.assert_allclose(g, r, atol=1e-13)


def test_disturbance_discretised_like_input_columns():
    # swap the disturbance column with input column 0: E_d must come out as that plant's B_d[:, 0]
    s = random_plant(1)
    swapped = state_space(s.A, jnp.concatenate([s.E, s.B[:, 1:]], 1), s.C, s.D, s.B[:, :1])
    for method, kw in [("zoh", {}), ("tustin", {"prewarp": 2.0}), ("mezoh", {"blocks": BLOCKS})]:
        got, ref = c2d(s, 0.2, method, **kw), c2d(swapped, 0.2, method, **kw)
        np.testing.assert_allclose(got.E[:, 0], ref.B[:, 0], atol=1e-14)
        np.testing.assert_allclose(got.B[:, 0], ref.E[:, 0], atol=1e-14)


@pytest.mark.parametrize("w", [0.5, 3.0, 10.0])
def test_tustin_prewarp_matches_python_control(w):
    s = random_plant(2)
    ref = control.c2d(control.ss(*mats(s)), 0.1, "tustin", prewarp_frequency=w)
    got = c2d(s, 0.1, "tustin", prewarp=w)
    for g, r in zip(mats(got), (ref.A, ref.B, ref.C, ref.D)):
        np.testing.assert_allclose(g, r, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), h=st.floats(0.01, 1.0))
def test_random_plants_zoh_tustin_vs_python_control(seed, h):
    s = random_plant(seed)
    sc = control.ss(*mats(s))
    for method in ("zoh", "tustin"):
        ref, got = control.c2d(sc, h, method), c2d(s, h, method)
        for g, r in zip(mats(got), (ref.A, ref.B, ref.C, ref.D)):
            np.testing.assert_allclose(g, r, rtol=1e-9, atol=1e-11)


# ------------------------------------------------------------------------------------------ mE-ZOH
def four_tank():
    """Linearised four-tank model of seed 002 Sec. 5.2, eq (22), Johansson's parameters (cm, s, V)."""
    g = 981.0
    area = np.array([28.0, 32.0, 32.0, 28.0])
    hole = np.array([0.071, 0.057, 0.057, 0.071])
    k1, k2, g1, g2 = 3.35, 3.33, 0.7, 0.6
    hbar = np.array([12.263, 1.409, 12.783, 1.634])
    q = hole / area * np.sqrt(g / (2 * hbar))  # d/dh of (a/A) sqrt(2 g h)
    A = np.diag(-q)
    A[0, 3], A[2, 1] = q[3], q[1]
    B = np.array(
        [
            [g1 * k1 / area[0], 0],
            [(1 - g1) * k1 / area[1], 0],
            [0, g2 * k2 / area[2]],
            [0, (1 - g2) * k2 / area[3]],
        ]
    )
    return state_space(A, B)


def test_mezoh_reproduces_printed_four_tank_matrices():
    A_txt = np.array([[0.98, 0, 0, 0.04], [0, 0.97, 0, 0], [0, 0.03, 0.99, 0], [0, 0, 0, 0.96]])
    B_txt = np.array([[0.08, 0], [0.03, 0], [0, 0.06], [0, 0.05]])
    for blocks in ([2, 2], [[0, 1], [2, 3]]):
        d = c2d(four_tank(), 1.0, "mezoh", blocks=blocks)
        np.testing.assert_array_equal(np.round(np.asarray(d.A), 2), A_txt)
        np.testing.assert_array_equal(np.round(np.asarray(d.B), 2), B_txt)
        # zero blocks preserved exactly (plain ZOH fills them in)
        assert np.all(np.asarray(d.A)[A_txt == 0] == 0) and np.all(np.asarray(d.B)[B_txt == 0] == 0)
    z = c2d(four_tank(), 1.0, "zoh")
    assert abs(float(z.B[0, 1])) > 1e-4 and abs(float(z.B[2, 0])) > 1e-4


def mezoh_numpy(A, B, h, groups):
    """Direct NumPy transcription of Farina et al. (2013): blockwise A_ij^d, B_i^d."""
    Ad, Bd = np.zeros_like(A), np.zeros_like(B)
    for gi in groups:
        Aii = A[np.ix_(gi, gi)]
        k = len(gi)
        Gi = sla.expm(np.block([[Aii, np.eye(k)], [np.zeros((k, 2 * k))]]) * h)[:k, k:]
        for gj in groups:
            Ad[np.ix_(gi, gj)] = sla.expm(Aii * h) if gj is gi else Gi @ A[np.ix_(gi, gj)]
        Bd[gi, :] = Gi @ B[gi, :]
    return Ad, Bd


def test_mezoh_numpy_transcription_permuted_groups():
    s = random_plant(3)
    d = c2d(s, 0.4, "mezoh", blocks=BLOCKS)
    Ad, Bd = mezoh_numpy(np.asarray(s.A), np.asarray(s.B), 0.4, BLOCKS)
    np.testing.assert_allclose(d.A, Ad, atol=1e-13)
    np.testing.assert_allclose(d.B, Bd, atol=1e-13)
    np.testing.assert_array_equal(d.C, s.C)
    np.testing.assert_array_equal(d.D, s.D)


def test_mezoh_one_block_is_zoh_and_converges_to_zoh():
    s = random_plant(4)
    one, zoh = c2d(s, 0.3, "mezoh", blocks=[3]), c2d(s, 0.3, "zoh")
    np.testing.assert_allclose(one.A, zoh.A, atol=1e-13)
    np.testing.assert_allclose(one.B, zoh.B, atol=1e-13)
    errs = []
    for h in (0.1, 0.05, 0.025):
        m, z = c2d(s, h, "mezoh", blocks=BLOCKS), c2d(s, h, "zoh")
        errs.append(float(jnp.max(jnp.abs(m.A - z.A)) + jnp.max(jnp.abs(m.B - z.B))))
    assert errs[-1] < 1e-2
    # both are h*A + O(h^2) consistent: difference is O(h^2)
    assert 3.5 < errs[0] / errs[1] < 4.5 and 3.5 < errs[1] / errs[2] < 4.5


# ----------------------------------------------------------------------- jit, vmap, grad, compiles
CASES = [("zoh", {}), ("tustin", {"prewarp": 2.0}), ("euler", {}), ("mezoh", {"blocks": BLOCKS})]


@pytest.mark.parametrize("method,kw", CASES)
def test_jit_equals_eager_and_second_call_compiles_nothing(method, kw):
    traces = []

    @jax.jit
    def f(s):
        traces.append(1)  # runs only while tracing
        return c2d(s, 0.2, method, **kw)

    for seed in (5, 6):  # new parameter values, same shapes
        s = random_plant(seed)
        for g, e in zip(jax.tree.leaves(f(s)), jax.tree.leaves(c2d(s, 0.2, method, **kw))):
            np.testing.assert_allclose(g, e, atol=1e-14)
    assert f(s).dt == 0.2
    assert len(traces) == 1


@pytest.mark.parametrize("method,kw", CASES)
def test_vmap_equals_loop(method, kw):
    plants = [random_plant(10 + i) for i in range(4)]
    batch = jax.tree.map(lambda *x: jnp.stack(x), *plants)
    out = jax.vmap(lambda s: c2d(s, 0.2, method, **kw))(batch)
    for i, s in enumerate(plants):
        ref = c2d(s, 0.2, method, **kw)
        for g, e in zip(jax.tree.leaves(out), jax.tree.leaves(ref)):
            np.testing.assert_allclose(g[i], e, atol=1e-13)


@pytest.mark.parametrize("method,kw", CASES)
def test_grad_wrt_A_B_dt_matches_central_differences(method, kw):
    s = random_plant(6)
    W = jnp.asarray(np.random.default_rng(0).normal(size=(3, 3)))

    def cost(A, B, h):
        dm = c2d_matrices(state_space(A, B, s.C, s.D, s.E), h, method, **kw)
        return jnp.sum(W * dm.A) + jnp.sum(dm.B**2) + jnp.sum(dm.C) + jnp.sum(dm.E)

    vg = jax.jit(jax.value_and_grad(cost, argnums=(0, 1, 2)))  # one compilation for value and gradient

    def f(*args):
        return vg(*args)[0]

    A, B, h = s.A, s.B, jnp.asarray(0.2)
    gA, gB, gh = vg(A, B, h)[1]
    eps = 1e-6
    for i, j in [(0, 0), (1, 2), (2, 1)]:
        dA = jnp.zeros_like(A).at[i, j].set(eps)
        np.testing.assert_allclose(gA[i, j], (f(A + dA, B, h) - f(A - dA, B, h)) / (2 * eps), rtol=1e-6)
    dB = jnp.zeros_like(B).at[1, 0].set(eps)
    np.testing.assert_allclose(gB[1, 0], (f(A, B + dB, h) - f(A, B - dB, h)) / (2 * eps), rtol=1e-6)
    np.testing.assert_allclose(gh, (f(A, B, h + eps) - f(A, B, h - eps)) / (2 * eps), rtol=1e-6)


# -------------------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"dt": 0.1, "method": "foh"}, "unknown discretisation method"),
        ({"dt": 0.0}, "dt must be a positive"),
        ({"dt": -1.0}, "dt must be a positive"),
        ({"dt": float("nan")}, "dt must be a positive"),
        ({"dt": 0.1, "method": "mezoh"}, "needs `blocks`"),
        ({"dt": 0.1, "method": "mezoh", "blocks": [1, 1]}, "sum to n_x"),
        ({"dt": 0.1, "method": "mezoh", "blocks": [[0, 1], [1, 2]]}, "do not partition"),
        ({"dt": 0.1, "method": "mezoh", "blocks": [[0], [2]]}, "do not partition"),
        ({"dt": 0.1, "method": "mezoh", "blocks": [[0, 1], []]}, "non-empty group"),
        ({"dt": 0.1, "method": "zoh", "blocks": [3]}, "only used by method='mezoh'"),
        ({"dt": 0.1, "method": "zoh", "prewarp": 1.0}, "prewarp is only meaningful"),
        ({"dt": 0.1, "method": "tustin", "prewarp": -1.0}, "prewarp frequency must be positive"),
    ],
)
def test_bad_inputs_raise(kwargs, match):
    s = random_plant(9)
    with pytest.raises(ValueError, match=match):
        c2d(s, **kwargs)


def test_bad_system_and_traced_dt_raise():
    s = random_plant(9)
    with pytest.raises(ValueError, match="already discrete"):
        c2d(c2d(s, 0.1), 0.1)
    with pytest.raises(ValueError, match="StateSpace"):
        c2d((s.A, s.B), 0.1)
    with pytest.raises(ValueError, match="concrete dt"):
        jax.jit(lambda h: c2d(s, h).A)(0.1)
