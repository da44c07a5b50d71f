"""Silent failures found with python-control's test cases: singular Lyapunov operators, non-symmetric Q,
bad ctrb/obsv arguments, impulse responses that drop ``D delta(t)``, and other bad arguments."""

import warnings

import control
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxctl
from jaxctl import LyapunovStatus, SolverError, dlyap, lyap, solve_dlyap, solve_lyap

SINGULAR_C = np.diag([1.0, -1.0])  # lambda_1 + lambda_2 = 0
SINGULAR_D = np.diag([2.0, 0.5])  # lambda_1 lambda_2 = 1
COUPLED_C = np.array([[0.0, 1.0], [1.0, 0.0]])  # eig +-1, not diagonal (rounded pivots)
Q = np.array([[1.0, 0.5], [0.5, 2.0]])


def _control_rejects(f, *args):
    """python-control raises, or (scipy backend for lyap) warns that it perturbed the problem."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            f(*args)
        except Exception:  # noqa: BLE001  (LinAlgError, RuntimeWarning, slycot errors)
            return True
    return False


@pytest.mark.parametrize(
    ("fn", "solve", "A", "cause"),
    [
        (lyap, solve_lyap, SINGULAR_C, r"lambda_i \+ mu_j = 0"),
        (lyap, solve_lyap, COUPLED_C, r"lambda_i \+ mu_j = 0"),
        (dlyap, solve_dlyap, SINGULAR_D, "lambda_i mu_j = 1"),
    ],
)
def test_singular_lyapunov_operator(fn, solve, A, cause):
    assert _control_rejects(control.lyap if fn is lyap else control.dlyap, A, Q)
    with pytest.raises(ValueError, match="operator is singular") as err:
        fn(A, Q)
    assert isinstance(err.value, SolverError)
    assert err.match(cause)
    X = fn(A, Q, check=False)  # no raise, X returned like python-control
    assert X.shape == (2, 2)
    sol = jax.jit(solve)(A, Q)
    assert int(sol.status) == LyapunovStatus.SINGULAR
    assert int(jax.jit(jax.vmap(solve))(jnp.stack([A, -0.5 * jnp.eye(2)]), jnp.stack([Q, Q])).status[1]) == 0
    with pytest.raises(SolverError, match="SINGULAR"):
        jaxctl.raise_if_failed(sol)


def test_singular_sylvester_operator():
    A, B, C = np.diag([1.0, 2.0]), np.diag([-2.0, 3.0]), np.ones((2, 2))  # 2 + (-2) = 0
    assert np.max(np.abs(control.lyap(A, B, C))) > 1e12  # python-control (scipy) returns garbage
    with pytest.raises(ValueError, match="singular"):
        lyap(A, B, C)
    assert int(jax.jit(solve_lyap)(A, B, C).status) == LyapunovStatus.SINGULAR
    with pytest.raises(ValueError, match="singular"):
        dlyap(A, np.diag([0.5, 3.0]), C)  # 2 * 0.5 = 1


def test_lyapunov_success_status_and_values():
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    sol = jax.jit(solve_lyap)(A, Q)
    assert int(sol.status) == LyapunovStatus.SUCCESS
    np.testing.assert_allclose(sol.X, control.lyap(A, Q), rtol=1e-12)
    np.testing.assert_allclose(lyap(A, Q), sol.X)
    sol = jax.jit(solve_dlyap)(0.3 * A, Q)
    assert int(sol.status) == LyapunovStatus.SUCCESS
    np.testing.assert_allclose(sol.X, control.dlyap(0.3 * A, Q), rtol=1e-12)
    g = jax.grad(lambda a: jnp.sum(solve_lyap(a, Q).X))(A)  # implicit derivative through solve_lyap
    np.testing.assert_allclose(g, jax.grad(lambda a: jnp.sum(lyap(a, Q)))(A))


def test_nonfinite_status_under_jit():
    status = jax.jit(lambda a: solve_lyap(a, Q).status)(jnp.full((2, 2), jnp.nan))
    assert int(status) == LyapunovStatus.NONFINITE
    with pytest.raises(ValueError, match="non-finite"):
        lyap(np.full((2, 2), np.nan), Q)


def test_nonsymmetric_q_rejected_for_lyapunov_form_only():
    A, Qn = -np.eye(2), np.array([[1.0, 2.0], [0.0, 1.0]])
    with pytest.raises(control.ControlArgument, match="symmetric"):
        control.lyap(A, Qn)
    for fn in (lyap, dlyap, solve_lyap, solve_dlyap):
        with pytest.raises(ValueError, match="Q must be symmetric"):
            fn(0.5 * A, Qn)
    # Sylvester form: no symmetry requirement (as python-control).
    C = np.ones((2, 2))
    np.testing.assert_allclose(lyap(A, -Qn, C), control.lyap(A, -Qn, C), rtol=1e-12)
    X = np.asarray(dlyap(0.5 * A, Qn, C))  # python-control's scipy backend has no discrete Sylvester
    np.testing.assert_allclose(0.5 * A @ X @ Qn.T - X + C, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("A", "B"),
    [
        (np.array([[2.0]]), 1),  # scalar B, n = 1 (python-control accepts it)
        (np.array([[2.0]]), 3.0),
        (np.array([[1.0, 2.0], [0.0, 3.0]]), np.array([1.0, 1.0])),  # 1-D B is one column
        (np.array([[1.0, 2.0], [0.0, 3.0]]), np.array([[1.0, 0.0], [1.0, 2.0]])),
    ],
)
def test_ctrb_obsv_match_python_control(A, B):
    np.testing.assert_allclose(jaxctl.ctrb(A, B), control.ctrb(A, B))
    C = np.asarray(B).T if np.ndim(B) == 2 else B  # 1-D C is one row
    np.testing.assert_allclose(jaxctl.obsv(A, C), control.obsv(A, C))
    np.testing.assert_allclose(jax.jit(jaxctl.ctrb)(A, B), control.ctrb(A, B))


@pytest.mark.parametrize(
    ("B", "match", "oracle"),
    [
        (1, r"B must have shape \(2, n_u\), got \(\)", True),  # scalar B for n > 1
        (np.ones((3, 1)), r"B must have shape \(2, n_u\), got \(3, 1\)", True),
        (np.ones((2, 1, 1)), "B must have shape", False),
        (np.array([[np.inf], [1.0]]), "B has non-finite entries", False),
        ("ab", "B must be a numeric array", False),
        (None, "B must be a numeric array", False),
    ],
)
def test_ctrb_obsv_bad_arguments_raise_value_error(B, match, oracle):
    A = np.eye(2)
    if oracle:
        with pytest.raises(control.ControlDimension):
            control.ctrb(A, B)
        with pytest.raises(control.ControlDimension):
            control.obsv(A, np.transpose(B))
    with pytest.raises(ValueError, match=match):
        jaxctl.ctrb(A, B)
    with pytest.raises(ValueError, match="C must|C has"):
        jaxctl.obsv(A, np.transpose(B) if np.ndim(B) == 2 else B)


def test_ctrb_obsv_bad_a():
    with pytest.raises(ValueError, match="A must be a square matrix"):
        jaxctl.ctrb(np.ones((2, 3)), np.ones(2))
    with pytest.raises(ValueError, match="A has non-finite"):
        jaxctl.obsv(np.array([[np.nan]]), 1.0)


def _feedthrough_plant(D, dt=None):
    return jaxctl.state_space([[-1.0]], [[1.0]], [[1.0]], [[D]], dt=dt)


def test_impulse_response_warns_on_feedthrough():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.warns(UserWarning, match="System has direct feedthrough"):
        control.impulse_response(control.ss(-1.0, 1.0, 1.0, 2.0), t)
    with pytest.warns(UserWarning, match=r"direct feedthrough: D != 0"):
        r = jaxctl.impulse_response(_feedthrough_plant(2.0), t)
    np.testing.assert_allclose(r.y[:, 0, 0], np.exp(-t), rtol=1e-10)  # C e^{At} B, D delta dropped
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning without D, nor for discrete plants
        jaxctl.impulse_response(_feedthrough_plant(0.0), t)
        jaxctl.impulse_response(_feedthrough_plant(2.0, dt=0.1), 5)
        jax.jit(lambda s: jaxctl.impulse_response(s, t).y)(_feedthrough_plant(0.0))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda s: jaxctl.step_response(s, "ab"), "T must be a real numeric array"),
        (lambda s: jaxctl.step_response(s, True), "T must be a number of steps"),
        (lambda s: jaxctl.step_response(s, 3, input=False), "input must be None or an int"),
        (lambda s: jaxctl.step_response(s, [0.0, np.nan, 0.2]), "T has non-finite"),
        (lambda s: jaxctl.forced_response(s, "abc"), "u must be a real numeric array"),
        (lambda s: jaxctl.forced_response(s, 1j * np.ones(3)), "u must be real"),
        (lambda s: jaxctl.forced_response(s, [1.0, np.nan]), "u has non-finite"),
        (lambda s: jaxctl.forced_response(s, np.ones(3), x0=[np.inf]), "x0 has non-finite"),
    ],
)
def test_response_bad_arguments_raise_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call(_feedthrough_plant(0.0, dt=0.1))


def test_lyapunov_bad_arguments_raise_value_error():
    A = -np.eye(2)
    with pytest.raises(ValueError, match="Q must be a numeric array"):
        lyap(A, None)
    with pytest.raises(ValueError, match="non-empty"):
        lyap(np.zeros((0, 0)), np.zeros((0, 0)))
    with pytest.raises(ValueError, match="C must have shape"):
        solve_lyap(A, np.eye(3), np.ones((3, 3)))
