"""Temperature control of a four-room building with two apartments (seed 002, Sec. 5.1)."""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp

from .._plant import Plant, StateSpace, pytree_dataclass

__all__ = ["FourRoomBuilding"]


@pytree_dataclass
class FourRoomBuilding(Plant):
    r"""Four rooms A, B (apartment 1) and C, D (apartment 2) heated by radiators, seed 002 Sec. 5.1.

    With :math:`\phi = \rho c V` (the rooms' heat capacity, J/K):

    .. math::
        \phi \dot T_A &= s_r k_2 (T_B - T_A) + s_r k_1 (T_C - T_A) + s_e k_e (T_E - T_A) + q_A\\
        \phi \dot T_B &= s_r k_2 (T_A - T_B) + s_r k_1 (T_D - T_B) + s_e k_e (T_E - T_B) + q_B\\
        \phi \dot T_C &= s_r k_1 (T_A - T_C) + s_r k_2 (T_D - T_C) + s_e k_e (T_E - T_C) + q_C\\
        \phi \dot T_D &= s_r k_1 (T_B - T_D) + s_r k_2 (T_C - T_D) + s_e k_e (T_E - T_D) + q_D

    Units: temperatures in deg C, radiator heats ``q`` in W, time in s. State ``x = (T_A, T_B, T_C, T_D)``,
    input ``u = (q_A, q_B, q_C, q_D)``, disturbance ``d = (T_E,)`` (external temperature), ``y = x``.

    Defaults (seed 002): ``k1 = 1`` (rooms A-C, B-D), ``k2 = 2.5`` (A-B, C-D), ``ke = 0.5`` W/(m^2 K)
    (external walls), ``V = 48`` m^3, ``s_r = 12`` m^2, ``s_e = 24`` m^2, ``rho = 1.225`` kg/m^3,
    ``c = 1005`` J/(kg K). The text's equilibrium is ``T = 20`` deg C everywhere with ``T_E = 0`` and
    ``q = T s_e k_e = 240`` W per room (:meth:`operating_point`).

    The model is linear; the text's state-space form (deviation variables, inputs scaled by
    ``1/(c rho V)`` so that ``B_c = I``) is :meth:`paper_model`. The partition of the text is
    ``x[1] = (T_A, T_B)``, ``x[2] = (T_C, T_D)`` (:attr:`blocks`), discretised with mE-ZOH at
    ``h = 10`` s.
    """

    k1: float = 1.0
    k2: float = 2.5
    ke: float = 0.5
    V: float = 48.0
    s_r: float = 12.0
    s_e: float = 24.0
    rho: float = 1.225
    c: float = 1005.0

    state_names: ClassVar[tuple[str, ...]] = ("T_A", "T_B", "T_C", "T_D")
    input_names: ClassVar[tuple[str, ...]] = ("q_A", "q_B", "q_C", "q_D")
    disturbance_names: ClassVar[tuple[str, ...]] = ("T_E",)
    units: ClassVar[dict[str, str]] = {"x": "degC", "u": "W", "d": "degC", "t": "s"}
    blocks: ClassVar[tuple[tuple[int, ...], ...]] = ((0, 1), (2, 3))

    n_x: ClassVar[int] = 4
    n_u: ClassVar[int] = 4
    n_y: ClassVar[int] = 4
    n_d: ClassVar[int] = 1

    @property
    def heat_capacity(self):
        """``phi = rho c V`` in J/K."""
        return self.rho * self.c * self.V

    def _conductances(self):
        """``(G, g_e)``: the ``(4, 4)`` room-to-room conductance matrix (W/K) and ``s_e k_e`` (W/K)."""
        g1, g2 = self.s_r * self.k1, self.s_r * self.k2
        z = jnp.zeros_like(jnp.asarray(g1 * g2))
        g1, g2 = g1 + z, g2 + z
        G = jnp.stack(
            [
                jnp.stack([z, g2, g1, z]),
                jnp.stack([g2, z, z, g1]),
                jnp.stack([g1, z, z, g2]),
                jnp.stack([z, g1, g2, z]),
            ]
        )
        return G, self.s_e * self.ke

    def dynamics(self, x, u, t=0.0, d=None):
        """``dT/dt`` in K/s. Shapes: ``x (4,)``, ``u (4,)`` W, ``d (1,)`` deg C -> ``(4,)``."""
        G, ge = self._conductances()
        T_E = 0.0 if d is None else d[0]
        heat = G @ x - jnp.sum(G, axis=1) * x + ge * (T_E - x) + u
        return heat / self.heat_capacity

    def output(self, x, u, t=0.0):
        """All four room temperatures, ``(4,)`` deg C."""
        return x

    def equilibrium(self, u, d=None):
        """Steady temperatures for constant heats ``u (4,)`` W and ``T_E = d[0]`` (default 0 deg C).

        Solves the linear system ``(diag(G 1) - G + g_e I) T = u + g_e T_E``. Returns ``(x_eq, u)``.
        """
        u = jnp.asarray(u)
        G, ge = self._conductances()
        T_E = 0.0 if d is None else jnp.asarray(d)[0]
        M = jnp.diag(jnp.sum(G, axis=1)) - G + ge * jnp.eye(4, dtype=G.dtype)
        return jnp.linalg.solve(M, u + ge * T_E), u

    def operating_point(self, T=20.0, T_E=0.0):
        """The text's equilibrium: all rooms at ``T`` with ``q = (T - T_E) s_e k_e`` each.

        Returns ``(x_eq (4,), u_eq (4,), d (1,))``.
        """
        q = (T - T_E) * self.s_e * self.ke
        dtype = jnp.result_type(float, q)
        return (
            jnp.full((4,), T, dtype),
            jnp.full((4,), 1.0, dtype) * q,
            jnp.full((1,), T_E, dtype),
        )

    def paper_model(self) -> StateSpace:
        r"""The continuous model of the text: ``dx = A_c x + B_c u + d`` in deviation variables.

        ``x = T - 20``, ``u = (q - q_bar) / (c rho V)`` (K/s), ``d = sigma_e 1 dT_E`` with
        ``sigma_1 = s_r k_1 / (c rho V)``, ``sigma_2 = s_r k_2 / (c rho V)``,
        ``sigma_3 = sigma_e = s_e k_e / (c rho V)``, ``sigma = sigma_1 + sigma_2 + sigma_3``:
        ``A_c = [[-s, s2, s1, 0], [s2, -s, 0, s1], [s1, 0, -s, s2], [0, s1, s2, -s]]``, ``B_c = I``,
        ``E = sigma_e (1, 1, 1, 1)^T``.
        """
        phi = self.heat_capacity
        s1, s2, s3 = self.s_r * self.k1 / phi, self.s_r * self.k2 / phi, self.s_e * self.ke / phi
        s = s1 + s2 + s3
        z = jnp.zeros_like(jnp.asarray(s))
        A = jnp.stack(
            [
                jnp.stack([-s, s2 + z, s1 + z, z]),
                jnp.stack([s2 + z, -s, z, s1 + z]),
                jnp.stack([s1 + z, z, -s, s2 + z]),
                jnp.stack([z, s1 + z, s2 + z, -s]),
            ]
        )
        E = jnp.full((4, 1), 1.0, A.dtype) * s3
        return StateSpace(A, jnp.eye(4, dtype=A.dtype), jnp.eye(4, dtype=A.dtype), jnp.zeros((4, 4)), E)
