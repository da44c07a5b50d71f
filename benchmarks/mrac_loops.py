"""MR-MRAC closed loops as continuous-time jaxctl plants, per scenario or many at once batch-last.

The study's loop (:func:`jaxctl.studies.mrmrac.closed_loop`) is sampled-data: the controller samples
every ``DT``, holds ``u`` and integrates its gain ODEs with ``y`` held. For accuracy comparisons with
an ODE solver (``benchmarks/mrac.py``) the *continuous* closed loop is one ODE of 34 states: the plant
(eq. 1) with ``u = sat(-K y + L r)`` (eq. 5), the reference model (eq. 2) and the gain ODEs (eqs. 10,
13), rows in :data:`BLOCKS` order.

- :class:`ClosedLoop`: one loop per plant; ``jax.vmap``/``jaxctl.sweep`` over scenarios.
- :class:`BlockLoop`: ``b`` loops as one plant with the batch in the last (fast) axis, so every
  operation of a step is element-wise over ``b`` and XLA:CPU fuses an RK4 step into a few vectorised
  loops (measured 3.3x faster than the vmap form on 10,000 loops; ``benchmarks/mrac.py``). It uses
  :func:`~jaxctl.controllers.mrac_rates` batch-last and the scenarios' disturbances with the
  vectorisable float64 ``sin`` of :mod:`jaxctl.signals`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import jaxctl
from jaxctl._internal.fastmath import sin as fast_sin
from jaxctl.controllers import MRACVariables, mrac_params, mrac_rates
from jaxctl.plants import PLASMA_U_MAX, PLASMA_U_MIN
from jaxctl.studies import mrmrac as M
from jaxctl.studies.mrmrac import sweep as S

__all__ = ["BLOCKS", "BlockLoop", "ClosedLoop", "block_final_states", "blocks", "continuous_final_state"]

BLOCKS = {"y": (0, 2), "y_m": (2, 4), "K": (4, 10), "L": (10, 19), "K_f": (19, 25), "L_f": (25, 34)}
"""Rows of the 34-state closed loop: name -> (start, stop)."""


class ClosedLoop:
    """The continuous closed loop as a jaxctl plant: state (34,), no input, disturbance d (2,)."""

    discrete, n_u, n_d, n_x, n_y = False, 0, 2, 34, 34

    def __init__(self, theta):
        self.plant, _ = M.plant_and_start()
        gamma, sigma, lam = jnp.exp(theta)
        self.params = mrac_params(M.A_M, M.B_M, gamma * jnp.asarray(M.LAMBDA_41), sigma=sigma, lam=lam)
        self.r = jnp.asarray(M.R_DES)
        self.lo, self.hi = jnp.asarray(PLASMA_U_MIN), jnp.asarray(PLASMA_U_MAX)

    @staticmethod
    def unpack(x):
        b = {k: x[i:j] for k, (i, j) in BLOCKS.items()}
        return b["y"], MRACVariables(b["y_m"], b["K"].reshape(3, 2), b["L"].reshape(3, 3),
                                     b["K_f"].reshape(3, 2), b["L_f"].reshape(3, 3))  # fmt: skip

    def dynamics(self, x, u, t, d):
        y, v = self.unpack(x)
        u = jnp.clip(-v.K @ y + v.L @ self.r, self.lo, self.hi)  # eq. (5), saturated
        dv = mrac_rates(self.params, v, y, self.r)
        return jnp.concatenate([self.plant.dynamics(y, u, t, d)] + [a.reshape(-1) for a in dv])

    def output(self, x, u, t):
        return x


def _mv(a, v):
    """``a @ v`` per batch member for ``a (p, q[, b])`` and batch-last ``v (q, b)``, written out."""
    a = a if a.ndim == 3 else a[..., None]
    return sum(a[:, j] * v[j] for j in range(a.shape[1]))


class BlockLoop:
    """``b`` continuous closed loops as ONE jaxctl plant, batch-last: its state ``(34 b,)`` is the
    ``(34, b)`` array of the loops' states (rows in :data:`BLOCKS` order) flattened, so every operation
    of a step is element-wise over the fast axis ``b`` and XLA fuses a step into a few vectorised loops.

    The same equations as :class:`ClosedLoop`: :func:`jaxctl.controllers.mrac_rates` (eqs. 2, 10, 13)
    evaluated batch-last, the plant of eq. (1) as :meth:`PlasmaSpray.dynamics` (``A (y - ybar) + B (u -
    ubar) + d``, with ``A, B, ybar, ubar`` read from the plant) and the scenarios' disturbances
    (:func:`scenario_disturbance`: the sum of sines of :func:`jaxctl.signals.smooth_random`, same keys)
    with ``sin`` = ``sin_fn``. Random scenarios only (index >= 1).
    """

    discrete, n_u, n_d = False, 0, 0

    def __init__(self, theta, scenario, t_dist=-float("inf"), sin_fn=fast_sin):
        self.b = theta.shape[0]
        self.n_x = self.n_y = 34 * self.b
        self.plant, _ = M.plant_and_start()
        gamma, sigma, lam = jnp.exp(theta).T
        lam_41 = jnp.asarray(np.diag(M.LAMBDA_41))[:, :, None]
        self.params = mrac_params(M.A_M, M.B_M, M.LAMBDA_41)._replace(
            Lambda=lam_41 * gamma, sigma=sigma, lam=lam
        )  # Lambda (3, 3, b) = diag(gamma * LAMBDA_41), sigma (b,), lam (b,): batch-last
        keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.key(0), i))(scenario)
        amps = jnp.array([S.RANDOM_INJECTION, S.RANDOM_ARC])
        sig = jax.vmap(lambda k: jaxctl.signals.smooth_random(k, 2, amps, S.RANDOM_BANDWIDTH, start=t_dist))(
            keys
        )
        self.amp, self.freq, self.phase = (  # (16, b): harmonic h of channel c in row 2 h + c
            jnp.moveaxis(a, 0, -1).reshape(-1, self.b) for a in (sig.amplitude, sig.frequency, sig.phase)
        )
        self.start, self.sin = sig.start, sin_fn
        self.r = jnp.asarray(M.R_DES)
        self.lo, self.hi = jnp.asarray(PLASMA_U_MIN)[:, None], jnp.asarray(PLASMA_U_MAX)[:, None]

    def disturbance(self, t):
        """``d (2, b)`` at ``t``: ``-A (s_inj w_inj + s_arc w_arc)`` (as ``mrmrac.disturbance``)."""
        terms = self.amp * self.sin(self.freq * t + self.phase)  # (16, b): the harmonics
        w = sum(terms[2 * h : 2 * h + 2] for h in range(terms.shape[0] // 2))  # (2, b)
        w = jnp.where(t >= self.start, w, 0.0)
        dy = (
            jnp.asarray(M.INJECTION_SENSITIVITY)[:, None] * w[0]
            + jnp.asarray(M.ARC_SENSITIVITY)[:, None] * w[1]
        )
        return -_mv(self.plant.A, dy)

    def dynamics(self, x, u, t, d):
        X = x.reshape(34, self.b)
        b = {k: X[i:j] for k, (i, j) in BLOCKS.items()}
        y = b["y"]
        v = MRACVariables(b["y_m"], b["K"].reshape(3, 2, -1), b["L"].reshape(3, 3, -1),
                          b["K_f"].reshape(3, 2, -1), b["L_f"].reshape(3, 3, -1))  # fmt: skip
        u = jnp.clip(-_mv(v.K, y) + sum(v.L[:, j] * self.r[j] for j in range(3)), self.lo, self.hi)  # eq. (5)
        p = self.plant
        dy = _mv(p.A, y - p.y_nominal[:, None]) + _mv(p.B, u - p.u_nominal[:, None]) + self.disturbance(t)
        dv = mrac_rates(self.params, v, y, self.r)
        return jnp.concatenate([dy] + [a.reshape(-1, self.b) for a in dv]).reshape(-1)

    def output(self, x, u, t):
        return x


def initial_state(dtype=None):
    _, y0 = M.plant_and_start()
    z, L0 = jnp.zeros(6, y0.dtype), jnp.asarray(M.L0.ravel(), y0.dtype)
    return jnp.concatenate([y0, y0, z, L0, z, L0]).astype(dtype or y0.dtype)


def _null_controller():
    return jaxctl.Controller(lambda y0, r0: (), lambda s, y, r, t: (jnp.zeros((0,), y.dtype), s))


def continuous_final_state(member, steps: int, t_dist: float = -float("inf")) -> jax.Array:
    """Final state ``(34,)`` of one continuous closed loop (:class:`ClosedLoop`), RK4 at ``DT``.

    ``member``: ``{"theta": (3,) log(gamma, sigma, lambda), "scenario": int}`` (a
    :func:`~jaxctl.studies.mrmrac.sweep.scenario_disturbance` index); vmap or sweep it over members.
    """
    plant, _ = M.plant_and_start()
    loop = ClosedLoop(member["theta"])
    dist = S.scenario_disturbance(plant, member["scenario"], t_dist)
    x0 = initial_state(loop.params.A_m.dtype)
    return jaxctl.simulate(loop, _null_controller(), x0, None, dist, M.DT, steps).x_final


def block_final_states(block, steps: int, t_dist: float = -float("inf"), sin_fn=fast_sin) -> jax.Array:
    """Final states ``(b, 34)`` of a block of closed loops simulated batch-last (:class:`BlockLoop`).

    ``block``: ``{"theta": (b, 3), "scenario": (b,)}``, random scenarios only (index >= 1); equal
    to :func:`continuous_final_state` per member to rounding (tested). Sweep it over blocks
    (:func:`blocks`).
    """
    loop = BlockLoop(block["theta"], block["scenario"], t_dist, sin_fn)
    x0 = jnp.tile(initial_state(loop.params.A_m.dtype)[:, None], (1, loop.b)).reshape(-1)
    x = jaxctl.simulate(loop, _null_controller(), x0, None, None, M.DT, steps).x_final
    return x.reshape(34, loop.b).T


def blocks(b: dict[str, np.ndarray], size: int) -> dict[str, np.ndarray]:
    """``b`` cut into blocks of ``size`` members (the last padded with its last member)."""
    n = len(b["scenario"])
    idx = np.minimum(np.arange(-(-n // size) * size), n - 1).reshape(-1, size)
    return {k: v[idx] for k, v in b.items()}
