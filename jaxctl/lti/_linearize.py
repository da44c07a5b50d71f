"""Linearisation of any plant at an operating point by forward-mode automatic differentiation.

:func:`linearize` turns a (nonlinear) jaxctl plant into the :class:`~jaxctl.StateSpace` of its deviation
variables ``dx = x - x0``, ``du = u - u0``, ``dd = d - d0``, ``dy = y - y0``; discretise the result with
:func:`~jaxctl.c2d`. It is jittable and differentiable (the Jacobians are ``jax.jacfwd`` of the plant's own
``dynamics`` and ``output``), so ``jax.grad`` through a linearisation with respect to the plant's parameters
works.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._internal.checks import _is_traced
from .._plant import StateSpace

__all__ = ["linearize"]


def _vector(v, n: int, name: str, dtype) -> jax.Array:
    v = jnp.asarray(v)
    if v.ndim == 0 and n == 1:
        v = v[None]
    if v.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {v.shape}")
    return v.astype(dtype)


@jax.jit
def _jacobians(plant, x, u, d, t):
    # jitted so that eager calls compile once per plant type and shape (inlined inside an outer jit)
    n_x, n_u, n_d = x.shape[0], u.shape[0], d.shape[0]
    A, B, E = jax.jacfwd(lambda x_, u_, d_: plant.dynamics(x_, u_, t, d_), argnums=(0, 1, 2))(x, u, d)
    C, D = jax.jacfwd(lambda x_, u_: plant.output(x_, u_, t), argnums=(0, 1))(x, u)
    mats = tuple(jnp.asarray(M, x.dtype) for M in (A, B, C, D, E))
    n_y = mats[2].shape[0] if mats[2].ndim == 2 else 1
    shapes = ((n_x, n_x), (n_x, n_u), (n_y, n_x), (n_y, n_u), (n_x, n_d))
    return tuple(M.reshape(s) for M, s in zip(mats, shapes))


def linearize(plant, x, u, d=None, t=0.0) -> StateSpace:
    r"""Jacobian linearisation of ``plant`` at ``(x, u, d, t)``.

    With :math:`f` = ``plant.dynamics`` and :math:`g` = ``plant.output``:

    .. math::
        A = \partial f/\partial x,\quad B = \partial f/\partial u,\quad E = \partial f/\partial d,\quad
        C = \partial g/\partial x,\quad D = \partial g/\partial u,

    all evaluated at the operating point (``jax.jacfwd``). For a continuous plant (``plant.dt is None``)
    the result is the continuous model :math:`\dot{\delta x} = A\,\delta x + B\,\delta u + E\,\delta d`;
    for a discrete plant it is the linearised map :math:`\delta x_{k+1} = A\,\delta x_k + \dots` with the
    same ``dt``. The affine term ``f(x, u, d, t)`` (zero at an equilibrium) is *not* included: the model is
    in deviation variables. ``plant.output`` does not take ``d``, so there is no disturbance feed-through.

    Args:
        plant: any jaxctl plant (``dynamics(x, u, t, d)``, ``output(x, u, t)``, ``n_x``, ``n_u``, ``n_d``,
            ``dt``).
        x: ``(n_x,)`` operating state.
        u: ``(n_u,)`` operating input.
        d: ``(n_d,)`` operating disturbance (default zeros).
        t: time (scalar) at which time-varying plants are linearised.

    Returns:
        :class:`~jaxctl.StateSpace` with ``A (n_x, n_x)``, ``B (n_x, n_u)``, ``C (n_y, n_x)``,
        ``D (n_y, n_u)``, ``E (n_x, n_d)`` and ``dt = plant.dt``.

    Raises:
        ValueError: ``x``, ``u`` or ``d`` of the wrong shape, or (outside ``jit``) non-finite Jacobians,
            e.g. a square root linearised at zero.

    Example:
        >>> import jax.numpy as jnp
        >>> from jaxctl.lti import linearize
        >>> from jaxctl.plants import FourTank
        >>> tank = FourTank()
        >>> x0, u0 = tank.equilibrium(jnp.array([3.0, 3.0]))
        >>> lin = linearize(tank, x0, u0)
        >>> lin.A.shape, lin.B.shape
        ((4, 4), (4, 2))
    """
    n_x, n_u, n_d = int(plant.n_x), int(plant.n_u), int(plant.n_d)
    dtype = jnp.result_type(float, jnp.asarray(x))
    x = _vector(x, n_x, "x", dtype)
    u = _vector(u, n_u, "u", dtype)
    d = jnp.zeros((n_d,), dtype) if d is None else _vector(d, n_d, "d", dtype)
    t = jnp.asarray(t, dtype)
    if t.ndim != 0:
        raise ValueError(f"t must be a scalar, got shape {t.shape}")
    mats = _jacobians(plant, x, u, d, t)
    for name, M in zip("ABCDE", mats):
        if not _is_traced(M) and not np.all(np.isfinite(np.asarray(M))):
            raise ValueError(
                f"the Jacobian {name} has non-finite entries at this operating point (a square root or "
                "division evaluated at zero?)"
            )
    return StateSpace(*mats, dt=plant.dt)
