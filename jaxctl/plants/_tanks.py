"""Level-control benchmarks of the DPC overview (seed 002): the four-tank process and the flotation tanks.

Both are nonlinear (Torricelli outflows through square roots) continuous-time plants with their physical
parameters as pytree leaves. Their linearisation (:func:`jaxctl.linearize`) discretised with the
mixed Euler-ZOH (``jaxctl.c2d(..., "mezoh", blocks=...)``) reproduces the discrete models printed in the
text; the printed matrices themselves are available as :meth:`FourTank.paper_model` and
:meth:`FlotationTanks.paper_model` for reproducing the paper's numbers.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import jax
import jax.numpy as jnp

from .._plant import Plant, StateSpace, pytree_dataclass

__all__ = ["FlotationTanks", "FourTank"]


def _sqrt_pos(h):
    # Torricelli outflow sqrt(h) for h >= 0; an empty tank gives no outflow (and no NaN).
    return jnp.sqrt(jnp.maximum(h, jnp.zeros((), jnp.result_type(h))))


@pytree_dataclass
class FourTank(Plant):
    r"""Johansson's quadruple-tank process in the coupling of seed 002, Sec. 5.2, eq. (22).

    .. math::
        \dot h_1 &= -\tfrac{a_1}{A_1}\sqrt{2 g h_1} + \tfrac{a_4}{A_4}\sqrt{2 g h_4}
                    + \tfrac{\gamma_1 k_1}{A_1}(v_1 + w_1)\\
        \dot h_2 &= -\tfrac{a_2}{A_2}\sqrt{2 g h_2} + \tfrac{(1-\gamma_1) k_1}{A_2}(v_1 + w_1)\\
        \dot h_3 &= -\tfrac{a_3}{A_3}\sqrt{2 g h_3} + \tfrac{a_2}{A_2}\sqrt{2 g h_2}
                    + \tfrac{\gamma_2 k_2}{A_3}(v_2 + w_2)\\
        \dot h_4 &= -\tfrac{a_4}{A_4}\sqrt{2 g h_4} + \tfrac{(1-\gamma_2) k_2}{A_4}(v_2 + w_2)

    Note the paper's coupling (followed here, not Johansson's original): tank 1 is fed by the outflow of
    tank 4 and tank 3 by the outflow of tank 2. (The text writes the coupling flows as
    ``(a_4/A_4) sqrt(2 g h_4)``, i.e. with the *source* tank's area; kept verbatim.)

    Units: levels ``h`` in cm, pump voltages ``v`` in V, time in s. State ``x = (h1, h2, h3, h4)``,
    input ``u = (v1, v2)``, disturbance ``d = (w1, w2)`` (voltage disturbance added to the pumps, as in
    the text), output ``y = x`` (all levels measured).

    Defaults (from [Johansson 2000] as quoted in seed 002): ``A1 = A4 = 28``, ``A2 = A3 = 32`` cm^2,
    ``a1 = a4 = 0.071``, ``a2 = a3 = 0.057`` cm^2, ``k1 = 3.35``, ``k2 = 3.33`` cm^3/(V s),
    ``gamma1 = 0.7``, ``gamma2 = 0.6``. The gravity ``g = 981`` cm/s^2 is not printed (standard value).
    At ``v = (3, 3)`` V the equilibrium is ``h = (12.30, 1.43, 12.73, 1.61)`` cm, within 1.3 % of the
    text's ``(12.263, 1.409, 12.783, 1.634)``.

    Equilibrium: :meth:`equilibrium` (closed form). Discretisation as in the text: linearise and use
    ``c2d(lin, 1.0, "mezoh", blocks=FourTank.blocks)``.
    """

    A1: float = 28.0
    A2: float = 32.0
    A3: float = 32.0
    A4: float = 28.0
    a1: float = 0.071
    a2: float = 0.057
    a3: float = 0.057
    a4: float = 0.071
    k1: float = 3.35
    k2: float = 3.33
    gamma1: float = 0.7
    gamma2: float = 0.6
    g: float = 981.0

    state_names: ClassVar[tuple[str, ...]] = ("h1", "h2", "h3", "h4")
    input_names: ClassVar[tuple[str, ...]] = ("v1", "v2")
    disturbance_names: ClassVar[tuple[str, ...]] = ("w1", "w2")
    units: ClassVar[dict[str, str]] = {"x": "cm", "u": "V", "d": "V", "t": "s"}
    blocks: ClassVar[tuple[tuple[int, ...], ...]] = ((0, 1), (2, 3))
    """Subsystem partition of the text: ``x[1] = (h1, h2)``, ``x[2] = (h3, h4)``."""

    n_x: ClassVar[int] = 4
    n_u: ClassVar[int] = 2
    n_y: ClassVar[int] = 4
    n_d: ClassVar[int] = 2

    def _outflow(self, h):
        """Outflows ``a_i sqrt(2 g h_i)`` in cm^3/s, ``(4,)``."""
        a = jnp.stack(jnp.broadcast_arrays(self.a1, self.a2, self.a3, self.a4))
        return a * _sqrt_pos(2.0 * self.g * h)

    def dynamics(self, x, u, t=0.0, d=None):
        """``dh/dt`` in cm/s, eq. (22). Shapes: ``x (4,)``, ``u (2,)``, ``d (2,)`` -> ``(4,)``."""
        v = u if d is None else u + d
        q = self._outflow(x)
        return jnp.stack(
            [
                (-q[0] + q[3] + self.gamma1 * self.k1 * v[0]) / self.A1,
                (-q[1] + (1.0 - self.gamma1) * self.k1 * v[0]) / self.A2,
                (-q[2] + q[1] + self.gamma2 * self.k2 * v[1]) / self.A3,
                (-q[3] + (1.0 - self.gamma2) * self.k2 * v[1]) / self.A4,
            ]
        )

    def output(self, x, u, t=0.0):
        """All four levels, ``(4,)`` cm."""
        return x

    def equilibrium(self, u, d=None):
        """Steady levels for constant pump voltages (closed form, eq. 22 with ``dh/dt = 0``).

        Args:
            u: ``(2,)`` pump voltages in V (``>= 0``).
            d: ``(2,)`` constant voltage disturbance (default zero).

        Returns:
            ``(x_eq (4,) cm, u (2,) V)``.
        """
        u = jnp.asarray(u)
        v = u if d is None else u + d
        two_g = 2.0 * self.g
        q2 = (1.0 - self.gamma1) * self.k1 * v[0]  # outflow of tank 2 = its inflow
        q4 = (1.0 - self.gamma2) * self.k2 * v[1]
        q1 = q4 + self.gamma1 * self.k1 * v[0]
        q3 = q2 + self.gamma2 * self.k2 * v[1]
        h = jnp.stack([(q1 / self.a1) ** 2, (q2 / self.a2) ** 2, (q3 / self.a3) ** 2, (q4 / self.a4) ** 2])
        return h / two_g, u

    @staticmethod
    def paper_model() -> StateSpace:
        """The discrete model printed in seed 002 Sec. 5.2 (mE-ZOH, ``h = 1`` s), 2 decimals.

        Returns:
            Discrete :class:`~jaxctl.StateSpace` (deviation variables), ``A (4, 4)``, ``B (4, 2)``,
            ``E = B`` (the text's ``d = B w``), ``C = I``, ``dt = 1``.
        """
        A = jnp.array([[0.98, 0, 0, 0.04], [0, 0.97, 0, 0], [0, 0.03, 0.99, 0], [0, 0, 0, 0.96]], dtype=float)
        B = jnp.array([[0.08, 0], [0.03, 0], [0, 0.06], [0, 0.05]], dtype=float)
        return StateSpace(A, B, jnp.eye(4), jnp.zeros((4, 2)), B, dt=1.0)

    #: Operating point of the text: ``v = (3, 3)`` V and the printed levels (cm).
    paper_levels: ClassVar[tuple[float, ...]] = (12.263, 1.409, 12.783, 1.634)


def _vec5(value: float):
    return dataclasses.field(default_factory=lambda: jnp.full((5,), value))


@pytree_dataclass
class FlotationTanks(Plant):
    r"""Five cascade-coupled flotation tanks, seed 002 Sec. 5.3, eq. (23).

    .. math::
        \pi r^2 \dot y_1 &= q - k_1 v_1 \sqrt{y_1 - y_2 + h_1}\\
        \pi r^2 \dot y_i &= k_{i-1} v_{i-1}\sqrt{y_{i-1} - y_i + h_{i-1}} - k_i v_i\sqrt{y_i - y_{i+1} + h_i}
            \quad (i = 2, 3, 4)\\
        \pi r^2 \dot y_5 &= k_4 v_4 \sqrt{y_4 - y_5 + h_4} - k_5 v_5 \sqrt{y_5 + h_5}

    with inflow ``q = q_nominal + w``. Units: levels ``y`` in m, valve commands ``v`` in V, flows in
    m^3/s, time in s. State ``x = (y1..y5)``, input ``u = (v1..v5)``, disturbance ``d = (w,)`` (inflow
    perturbation, m^3/s), output ``y = x``.

    Defaults (seed 002): ``r = 1`` m, ``k_i = 0.1`` m^2.5/(V s), ``h_i = 0.5`` m (height differences),
    ``q_nominal = 0.1`` m^3/s. At ``y_i = 2`` m the equilibrium valve commands are ``v_i = 1.4142`` V
    (``i <= 4``) and ``v_5 = 0.6325`` V (:meth:`equilibrium_inputs`).

    Row 5 of the printed discrete model: linearising eq. (23) correctly and discretising with mE-ZOH
    (``h = 5`` s, one tank per block) reproduces rows 1-4 of the printed ``A``, ``B`` and
    ``Bd = (1.4714, 0, 0, 0, 0)``; row 5 comes out ``A[4, 3:] = (0.145, 0.826)``,
    ``B[4, 3:] = (0.102, -0.229)``, whereas the printed ``(0.157, 0.969)`` and ``(0.111, -0.248)`` follow
    only if the ``y5``-dependence of tank 4's outflow ``k4 v4 sqrt(y4 - y5 + h4)`` is dropped from
    ``dy5/dt``. :meth:`paper_model` returns the printed matrices for reproducing the paper's numbers.
    """

    r: float = 1.0
    k: jax.Array = _vec5(0.1)
    h: jax.Array = _vec5(0.5)
    q_nominal: float = 0.1

    state_names: ClassVar[tuple[str, ...]] = ("y1", "y2", "y3", "y4", "y5")
    input_names: ClassVar[tuple[str, ...]] = ("v1", "v2", "v3", "v4", "v5")
    disturbance_names: ClassVar[tuple[str, ...]] = ("w",)
    units: ClassVar[dict[str, str]] = {"x": "m", "u": "V", "d": "m^3/s", "t": "s"}
    blocks: ClassVar[tuple[tuple[int, ...], ...]] = ((0,), (1,), (2,), (3,), (4,))

    n_x: ClassVar[int] = 5
    n_u: ClassVar[int] = 5
    n_y: ClassVar[int] = 5
    n_d: ClassVar[int] = 1

    def _heads(self, x):
        """Heads across the valves ``(y_i - y_{i+1} + h_i, ..., y5 + h5)``, ``(5,)`` m."""
        nxt = jnp.concatenate([x[1:], jnp.zeros((1,), x.dtype)])
        return x - nxt + self.h

    def dynamics(self, x, u, t=0.0, d=None):
        """``dy/dt`` in m/s, eq. (23). Shapes: ``x (5,)``, ``u (5,)``, ``d (1,)`` -> ``(5,)``."""
        q_in = self.q_nominal if d is None else self.q_nominal + d[0]
        flow = self.k * u * _sqrt_pos(self._heads(x))  # outflow of tank i, m^3/s
        inflow = jnp.concatenate([jnp.reshape(q_in, (1,)).astype(flow.dtype), flow[:-1]])
        return (inflow - flow) / (math.pi * self.r**2)

    def output(self, x, u, t=0.0):
        """All five levels, ``(5,)`` m."""
        return x

    def equilibrium(self, u, d=None):
        """Steady levels for constant valve commands (closed form, solved from tank 5 upwards).

        Every valve passes the inflow ``q``: ``y5 = (q / (k5 v5))^2 - h5`` and
        ``y_i = y_{i+1} - h_i + (q / (k_i v_i))^2``. Returns ``(x_eq (5,) m, u (5,) V)``.
        """
        u = jnp.asarray(u)
        q = self.q_nominal if d is None else self.q_nominal + jnp.asarray(d)[0]
        drop = (q / (self.k * u)) ** 2 - self.h  # y_i - y_{i+1} (with y_6 = 0)
        y = jnp.cumsum(drop[::-1])[::-1]
        return y, u

    def equilibrium_inputs(self, y=2.0, d=None):
        """Valve commands that hold the levels ``y`` (scalar or ``(5,)`` m) steady.

        ``v_i = q / (k_i sqrt(y_i - y_{i+1} + h_i))``; at ``y = 2`` m this gives the text's
        ``v = (1.4142, 1.4142, 1.4142, 1.4142, 0.6325)`` V. Returns ``(x_eq (5,), u_eq (5,))``.
        """
        y = jnp.broadcast_to(jnp.asarray(y, jnp.result_type(float, self.k)), (5,))
        q = self.q_nominal if d is None else self.q_nominal + jnp.asarray(d)[0]
        return y, q / (self.k * jnp.sqrt(self._heads(y)))

    @staticmethod
    def paper_model() -> StateSpace:
        """The discrete model printed in seed 002 Sec. 5.3 (mE-ZOH, ``h = 5`` s), 3 decimals.

        See the class docstring for why row 5 differs from a correct linearisation.

        Returns:
            Discrete :class:`~jaxctl.StateSpace`, ``A (5, 5)``, ``B (5, 5)``, ``E = Bd (5, 1)``,
            ``C = I``, ``dt = 5``.
        """
        A = jnp.array(
            [
                [0.853, 0.147, 0, 0, 0],
                [0.136, 0.727, 0.136, 0, 0],
                [0, 0.136, 0.727, 0.136, 0],
                [0, 0, 0.136, 0.727, 0.136],
                [0, 0, 0, 0.157, 0.969],
            ],
            dtype=float,
        )
        B = jnp.array(
            [
                [-0.104, 0, 0, 0, 0],
                [0.096, -0.096, 0, 0, 0],
                [0, 0.096, -0.096, 0, 0],
                [0, 0, 0.096, -0.096, 0],
                [0, 0, 0, 0.111, -0.248],
            ],
            dtype=float,
        )
        E = jnp.array([[1.4714], [0], [0], [0], [0]], dtype=float)
        return StateSpace(A, B, jnp.eye(5), jnp.zeros((5, 5)), E, dt=5.0)
