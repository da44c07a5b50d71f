"""Three-zone kiln of the multi-agent Q-learning study (seed 000, chapter 4, eqs 1 and 32, Table 6)."""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp

from .._plant import Plant, StateSpace, pytree_dataclass
from ..lti import fopdt_matrix

__all__ = ["KILN_RANGES", "Kiln"]

#: Operating ranges of Table 6: material quantity d (%), belt speed v (m/min), heating-zone temperature
#: T (deg C), product luminance (0-255 grey level; tolerance band 167-178 in the study).
KILN_RANGES = {"d": (10.0, 50.0), "v": (3.0, 7.0), "T": (180.0, 340.0), "luminance": (155.0, 195.0)}


@pytree_dataclass
class Kiln(Plant):
    r"""Preheating, heating and reducing zones of the kiln of seed 000 ch. 4.

    **Preheating and reducing zones** (eq. 1): the material temperature ``theta_i`` follows the zone
    temperature ``T_i`` (held at its set point by the zone's PID loop) through a first-order lag with dead
    time, ``G_i(s) = k_i e^{-tau_i s} / (T_i s + 1)``. In this continuous-time plant the dead time is a
    first-order Pade approximant ``e^{-tau s} ~ (1 - tau s/2) / (1 + tau s/2)``
    (``z_i' = (2/tau_i)(T_i - z_i)``, delayed temperature ``2 z_i - T_i``); :meth:`zones_fopdt` gives the
    exact discrete FOPDT of both zones (``jaxctl.fopdt_matrix``).

    **Heating zone** (eq. 32): the product luminance is the static regression of the text,
    ``Y = 170.34 + 5.97 d + 2.87 v - 0.894 T_2``, with ``d`` the material quantity (%), ``v`` the belt speed
    (m/min) and ``T_2`` the heating-zone temperature (deg C).

    **Material quantity** ``d`` is the disturbance input; since the output map has no disturbance argument
    (plant convention), it reaches eq. (32) through a short first-order lag ``m' = (d - m) / T_m``
    (the camera's estimate of the material on the belt).

    State ``x = (theta_1, z_1, theta_3, z_3, m)`` (deg C, deg C, deg C, deg C, %), input
    ``u = (T_1, T_2, T_3, v)`` (deg C, deg C, deg C, m/min), disturbance ``d = (d,)`` (%), output
    ``y = (theta_1, Y, theta_3)``. Time in minutes.

    **Not in the text** (choices, kept as parameters): ``k_1 = k_3 = 0.95`` (the material leaves a zone
    at 95 % of its temperature), ``T_1 = 4``, ``T_3 = 5`` min (time constants), ``tau_1 = tau_3 = 1`` min
    (dead times), ``T_m = 0.2`` min (a sixth of the 1.2 min material-variation cycle of Sec. 2.2).
    The speed ``v`` acts only through eq. (32): the zones' passing-time dependence on ``v`` is not modelled.
    """

    k1: float = 0.95
    T1: float = 4.0
    tau1: float = 1.0
    k3: float = 0.95
    T3: float = 5.0
    tau3: float = 1.0
    T_m: float = 0.2
    c0: float = 170.34
    c_d: float = 5.97
    c_v: float = 2.87
    c_T: float = -0.894

    state_names: ClassVar[tuple[str, ...]] = ("theta_1", "z_1", "theta_3", "z_3", "m")
    input_names: ClassVar[tuple[str, ...]] = ("T_1", "T_2", "T_3", "v")
    output_names: ClassVar[tuple[str, ...]] = ("theta_1", "luminance", "theta_3")
    disturbance_names: ClassVar[tuple[str, ...]] = ("material_quantity",)
    units: ClassVar[dict[str, str]] = {"T": "degC", "v": "m/min", "d": "%", "t": "min"}
    ranges: ClassVar[dict[str, tuple[float, float]]] = KILN_RANGES

    n_x: ClassVar[int] = 5
    n_u: ClassVar[int] = 4
    n_y: ClassVar[int] = 3
    n_d: ClassVar[int] = 1

    def luminance(self, d, v, T2):
        """Eq. (32): ``Y = 170.34 + 5.97 d + 2.87 v - 0.894 T_2``."""
        return self.c0 + self.c_d * d + self.c_v * v + self.c_T * T2

    def dynamics(self, x, u, t=0.0, d=None):
        """``dx/dt`` per minute. Shapes: ``x (5,)``, ``u (4,)``, ``d (1,)`` -> ``(5,)``."""
        th1, z1, th3, z3, m = x[0], x[1], x[2], x[3], x[4]
        T1, T3 = u[0], u[2]
        d0 = jnp.zeros((), x.dtype) if d is None else d[0]
        w1, w3 = 2.0 * z1 - T1, 2.0 * z3 - T3  # Pade-delayed zone temperatures
        return jnp.stack(
            [
                (self.k1 * w1 - th1) / self.T1,
                2.0 * (T1 - z1) / self.tau1,
                (self.k3 * w3 - th3) / self.T3,
                2.0 * (T3 - z3) / self.tau3,
                (d0 - m) / self.T_m,
            ]
        )

    def output(self, x, u, t=0.0):
        """``(theta_1, Y, theta_3)``: material temperatures and luminance (eq. 32)."""
        return jnp.stack([x[0], self.luminance(x[4], u[3], u[1]), x[2]])

    def equilibrium(self, u, d=30.0):
        """Steady state for constant ``u`` and material quantity ``d`` (%): ``(x_eq (5,), u (4,))``."""
        u = jnp.asarray(u)
        d = jnp.reshape(jnp.asarray(d, u.dtype), (-1,))[0]
        return jnp.stack([self.k1 * u[0], u[0], self.k3 * u[2], u[2], d]), u

    def zones_fopdt(self, dt: float = 0.1) -> StateSpace:
        """Exact discrete FOPDT of the preheating and reducing zones (dead times as shift registers).

        ``u = (T_1, T_3)``, ``y = (theta_1, theta_3)``; ``tau_i`` must be concrete (it fixes the size).
        """
        z = 0.0 * self.k1
        K = jnp.stack(
            [jnp.stack(jnp.broadcast_arrays(self.k1, z)), jnp.stack(jnp.broadcast_arrays(z, self.k3))]
        )
        T = jnp.stack(
            [
                jnp.stack(jnp.broadcast_arrays(self.T1, 1.0 + z)),
                jnp.stack(jnp.broadcast_arrays(1.0 + z, self.T3)),
            ]
        )
        return fopdt_matrix(K, T, [[float(self.tau1), 0.0], [0.0, float(self.tau3)]], dt)
