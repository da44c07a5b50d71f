"""jaxctl.linearize: exact for linear plants, keeps dt, validates inputs, compiles once."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import TraceCounter

import jaxctl
from jaxctl.lti import linearize
from jaxctl.plants import FourTank


def test_linear_plant_is_reproduced_and_dt_kept():
    A = jnp.array([[0.0, 1.0], [-2.0, -0.3]])
    B = jnp.array([[0.0], [1.0]])
    C = jnp.array([[1.0, 0.5]])
    E = jnp.array([[0.1], [0.2]])
    for dt in (None, 0.1):
        sys = jaxctl.state_space(A, B, C, [[0.2]], E, dt=dt)
        lin = linearize(sys, jnp.array([1.0, -1.0]), jnp.array([0.3]), jnp.array([2.0]))
        for name in "ABCDE":
            np.testing.assert_allclose(getattr(lin, name), getattr(sys, name), rtol=1e-15)
        assert lin.dt == dt


def test_bad_inputs_raise():
    tank = FourTank()
    x, u = tank.equilibrium(jnp.array([3.0, 3.0]))
    with pytest.raises(ValueError, match="x must have shape"):
        linearize(tank, x[:3], u)
    with pytest.raises(ValueError, match="u must have shape"):
        linearize(tank, x, jnp.ones(3))
    with pytest.raises(ValueError, match="d must have shape"):
        linearize(tank, x, u, jnp.ones(1))
    with pytest.raises(ValueError, match="non-finite"):
        linearize(tank, jnp.zeros(4), u)  # sqrt(h) at an empty tank


def test_grad_through_linearisation_and_no_recompile():
    tank = FourTank()
    x, u = tank.equilibrium(jnp.array([3.0, 3.0]))
    counter = TraceCounter(lambda p: linearize(p, x, u).A[0, 0])
    f = jax.jit(counter)
    f(tank)
    f(dataclasses.replace(tank, a1=0.08, A1=30.0))
    assert counter.count == 1
    g = jax.grad(lambda a1: linearize(dataclasses.replace(tank, a1=a1), x, u).A[0, 0])(0.071)
    h = 1e-7
    fd = (f(dataclasses.replace(tank, a1=0.071 + h)) - f(dataclasses.replace(tank, a1=0.071 - h))) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-6)
