"""Amine gas-sweetening absorber (seed 000, chapter 7): the FOPDT matrix of Table 1 and its state space."""

from __future__ import annotations

import functools
from typing import ClassVar

import jax
import jax.numpy as jnp

from .._plant import Plant, StateSpace, pytree_dataclass, static_field
from ..lti import c2d, fopdt_matrix, linearize

__all__ = ["GasSweeteningAbsorber"]


def _delay_steps(theta: float, dt: float) -> int:
    n = theta / dt
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise ValueError(f"dead time {theta} is not a multiple of dt = {dt}")
    return int(round(n))


@functools.partial(jax.jit, static_argnums=(3,))
def _append_input_delays(Ad, BE, C, N):
    """Shift registers of ``N[j]`` unit delays in front of input column ``j`` of ``BE`` (2 inputs + d)."""
    n0 = Ad.shape[0]
    n = n0 + sum(N)
    dtype = Ad.dtype
    A = jnp.zeros((n, n), dtype).at[:n0, :n0].set(Ad)
    Bfull = jnp.zeros((n, BE.shape[1]), dtype)
    off = n0
    for j, Nj in enumerate(N):
        if Nj == 0:
            Bfull = Bfull.at[:n0, j].set(BE[:, j])
            continue
        Bfull = Bfull.at[off, j].set(1.0)
        for k in range(1, Nj):
            A = A.at[off + k, off + k - 1].set(1.0)
        A = A.at[:n0, off + Nj - 1].set(BE[:, j])
        off += Nj
    Cfull = jnp.zeros((C.shape[0], n), dtype).at[:, :n0].set(C)
    return A, Bfull[:, :2], Cfull, Bfull[:, 2:]


@pytree_dataclass
class GasSweeteningAbsorber(Plant):
    r"""2x2 FOPDT model of the MDEA absorber of seed 000 ch. 7, Table 1 (time in minutes).

    .. math::
        \begin{bmatrix} y_1 \\ y_2 \end{bmatrix} =
        \begin{bmatrix} \frac{K_{11} e^{-6s}}{12 s + 1} & \frac{K_{12} e^{-3s}}{6 s + 1} \\
                        \frac{K_{21} e^{-6s}}{12 s + 1} & \frac{K_{22} e^{-3s}}{30 s + 1} \end{bmatrix}
        \begin{bmatrix} u_1 \\ u_2 \end{bmatrix} +
        \begin{bmatrix} 0 \\ \frac{K_d e^{-3s}}{6 s + 1} \end{bmatrix} d

    with ``K11 = -2.5957``, ``K12 = -0.0053``, ``K21 = -1.445``, ``K22 = 0.00175``, ``K_d = 0.0069``.
    ``u = (solvent flow rate, solvent concentration)`` (deviations), ``y = (sweet-gas acid-gas
    concentration, sweet-gas throughput)`` (deviations), ``d = (natural-gas flow rate,)``. The dead
    times are per input (6 min for ``u1``, 3 min for ``u2`` and ``d``), so the model is a delay-free state
    space plus input delays, the form of Sec. 3.3.3. The entries are indexed ``G_ij``: input ``j`` to output
    ``i`` (the only reading consistent with the input delays (6, 3) and the printed state space); the
    table's verbal descriptions swap some of them. The disturbance ``d12`` ("natural-gas flow to
    throughput of sweet gas") is taken to act on ``y2`` (the throughput); it has no state-space form in
    the text.

    As a :class:`~jaxctl.Plant`, ``dynamics`` is the **delay-free** continuous part
    (``x = (x1, x2, x3, x4)``, one state per pole: ``x1`` the shared ``u1`` lag (12 min), ``x2`` the
    ``u2 -> y1`` lag (6 min), ``x3`` the ``u2 -> y2`` lag (30 min), ``x4`` the disturbance lag (6 min)),
    ``dx_i/dt = (input - x_i) / T_i``, ``y = K x``. Use :meth:`discretize` (input delays as shift
    registers) or :meth:`fopdt` (``jaxctl.fopdt_matrix``) for a simulation with the dead times.

    The text's printed matrices (:meth:`paper_state_space`) have the poles of the table
    (``A = diag(-1/12, -1/6, -1/30)``) and ``|C B T|`` matches ``|K11|, |K21|, |K22|`` to 0.05 %, but the
    signs of ``K11, K12, K21`` are lost and ``C[0, 1] = 0.02827`` gives ``|K12| = 0.053``, ten times the
    table's 0.0053 (a misprinted 0.002827); this class is built from Table 1.
    """

    K11: float = -2.5957
    K12: float = -0.0053
    K21: float = -1.445
    K22: float = 0.00175
    Kd: float = 0.0069
    T1: float = 12.0
    T12: float = 6.0
    T22: float = 30.0
    Td: float = 6.0
    input_delays: tuple[float, float] = static_field(default=(6.0, 3.0))
    disturbance_delay: float = static_field(default=3.0)

    input_names: ClassVar[tuple[str, ...]] = ("solvent_flow", "solvent_concentration")
    output_names: ClassVar[tuple[str, ...]] = ("acid_gas_concentration", "sweet_gas_throughput")
    disturbance_names: ClassVar[tuple[str, ...]] = ("natural_gas_flow",)
    units: ClassVar[dict[str, str]] = {"t": "min", "y1": "mol/m^3 (set point 2.5)"}

    n_x: ClassVar[int] = 4
    n_u: ClassVar[int] = 2
    n_y: ClassVar[int] = 2
    n_d: ClassVar[int] = 1

    def _time_constants(self):
        return jnp.stack(jnp.broadcast_arrays(self.T1, self.T12, self.T22, self.Td))

    def dynamics(self, x, u, t=0.0, d=None):
        """Delay-free lags ``dx_i/dt = (w_i - x_i) / T_i``, ``w = (u1, u2, u2, d)``; per minute."""
        w_d = jnp.zeros((), x.dtype) if d is None else d[0]
        w = jnp.stack([u[0], u[1], u[1], w_d])
        return (w - x) / self._time_constants()

    def output(self, x, u, t=0.0):
        """``y = (K11 x1 + K12 x2, K21 x1 + K22 x3 + K_d x4)``, ``(2,)``."""
        return jnp.stack(
            [self.K11 * x[0] + self.K12 * x[1], self.K21 * x[0] + self.K22 * x[2] + self.Kd * x[3]]
        )

    def equilibrium(self, u, d=None):
        """Steady state for constant inputs: ``x = (u1, u2, u2, d)``. Returns ``(x_eq (4,), u)``."""
        u = jnp.asarray(u)
        w_d = jnp.zeros((), u.dtype) if d is None else jnp.asarray(d)[0]
        return jnp.stack([u[0], u[1], u[1], w_d]), u

    @property
    def static_gain(self):
        """``(2, 2)`` steady-state gain matrix ``K`` (Table 1)."""
        return jnp.stack(
            [
                jnp.stack([self.K11 + 0 * self.K12, self.K12 + 0 * self.K11]),
                jnp.stack([self.K21 + 0 * self.K22, self.K22 + 0 * self.K21]),
            ]
        )

    def state_space(self) -> StateSpace:
        """The delay-free continuous part as a :class:`~jaxctl.StateSpace` (``E`` is the disturbance).

        Exact (the plant is linear): ``A = -diag(1/T1, 1/T12, 1/T22, 1/Td)``, ``C = K`` per state.
        """
        x0 = jnp.zeros((4,), jnp.result_type(float, self.K11))
        return linearize(self, x0, jnp.zeros((2,), x0.dtype), jnp.zeros((1,), x0.dtype))

    def discretize(self, dt: float = 1.0) -> StateSpace:
        """Exact ZOH discretisation with the input dead times as shift registers.

        The delay-free part is discretised with ``jaxctl.c2d(..., "zoh")``; each input ``j`` (and the
        disturbance) then passes through ``N_j = theta_j / dt`` unit delays (states appended after the four
        lag states, input ``j``'s register first-in first). Dead times must be multiples of ``dt``.

        Returns:
            Discrete :class:`~jaxctl.StateSpace`, ``n_x = 4 + N_1 + N_2 + N_d`` (16 at ``dt = 1`` min).
        """
        base = c2d(self.state_space(), dt, "zoh")
        N = tuple(_delay_steps(th, dt) for th in (*self.input_delays, self.disturbance_delay))
        A, B, C, E = _append_input_delays(base.A, jnp.concatenate([base.B, base.E], axis=1), base.C, N)
        return StateSpace(A, B, C, jnp.zeros((2, 2), A.dtype), E, dt=float(dt))

    def fopdt(self, dt: float = 1.0) -> StateSpace:
        """Table 1 through :func:`jaxctl.fopdt_matrix` (disturbance as its third, ``n_d = 1`` column)."""
        z = 0.0 * self.K11
        K = [[self.K11, self.K12, z], [self.K21, self.K22, self.Kd]]
        T = [[self.T1, self.T12, 1.0 + z], [self.T1, self.T22, self.Td]]
        th1, th2 = self.input_delays
        theta = [[th1, th2, 0.0], [th1, th2, self.disturbance_delay]]
        K = jnp.stack([jnp.stack(jnp.broadcast_arrays(*r)) for r in K])
        T = jnp.stack([jnp.stack(jnp.broadcast_arrays(*r)) for r in T])
        return fopdt_matrix(K, T, theta, dt, n_d=1)

    @staticmethod
    def paper_state_space() -> tuple[StateSpace, tuple[float, float]]:
        """The matrices printed in Sec. 3.3.3 and their input delays (6, 3); see the class docstring."""
        A = jnp.diag(jnp.array([-0.08333, -0.1667, -0.03333]))
        B = jnp.array([[0.5, 0.0], [0.0, 0.3125], [0.0, 0.007813]])
        C = jnp.array([[0.4328, 0.02827, 0.0], [0.2408, 0.0, 0.007467]])
        return StateSpace(A, B, C, jnp.zeros((2, 2)), jnp.zeros((3, 0))), (6.0, 3.0)


def fopdt_step(K, T, theta, t):
    """Analytic unit-step response of ``K e^{-theta s} / (T s + 1)`` at times ``t`` (helper for tests)."""
    t = jnp.asarray(t)
    return jnp.where(t >= theta, K * (1.0 - jnp.exp(-(t - theta) / T)), 0.0 * t)
