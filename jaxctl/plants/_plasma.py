"""Atmospheric plasma spray process (seed 000, chapter 1, eq. 1): in-flight particle velocity, temperature."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from .._plant import Plant, StateSpace, pytree_dataclass

__all__ = ["PLASMA_U_MAX", "PLASMA_U_MIN", "PlasmaSpray"]

#: Input limits of the text (Ar flow P in slm, H2 flow Q in slm, arc current I in A).
PLASMA_U_MIN = (20.0, 0.0, 300.0)
PLASMA_U_MAX = (60.0, 20.0, 600.0)


def _array(*rows):
    return dataclasses.field(default_factory=lambda: jnp.array(rows if len(rows) > 1 else rows[0], float))


@pytree_dataclass
class PlasmaSpray(Plant):
    r"""Linear MIMO plasma-spray plant, seed 000 ch. 1 eq. (1), about a nominal operating point.

    .. math::
        \dot y = A (y - \bar y) + B (u - \bar u) + d, \qquad A = \mathrm{diag}(a_v, a_T),\quad B = -A G,

    i.e. eq. (1) ``dy/dt = A y + B u + d(t)`` with the constant ``-A ybar - B ubar`` absorbed into the
    disturbance. ``y = (v, T)``: mean particle velocity (m/s) and temperature (K); ``u = (P, Q, I)``: argon
    flow (slm), hydrogen flow (slm), arc current (A); ``d (2,)`` additive disturbance (m/s/ms, K/ms).
    **Time is in ms** (sampling 0.01 ms; disturbances die out within 50 ms; the reference model
    ``A_m = -0.5 I`` has a 2 ms time constant).

    The text gives neither ``A``, ``B`` nor the operating point; the defaults are **choices**, documented
    in ``CASE_STUDIES.md`` section A and kept as parameters:

    - ``G`` (static gain, ``(2, 3)``): the rough fit of the companion papers' (Guduri et al.) operating
      points, ``dv/d(P, Q, I) = (1.39, 0.58, 0.039)``, ``dT/d(P, Q, I) = (-14.7, 9.5, 1.04)``;
    - ``a_v = -1/2.5``, ``a_T = -1/4`` per ms: time constants of "a few ms", the particle temperature
      (heat transfer) slower than its velocity (drag); both Hurwitz as the text requires;
    - ``u_nominal = (40, 10, 500)`` and ``y_nominal = (105.5, 2784)``: the ZrO2 operating point of the
      companion papers (I = 500 A, Ar 40 slm, H2 10 slm give v ~ 105.5 m/s, T ~ 2784 K).

    With these, the steady states reachable inside the input limits :data:`PLASMA_U_MIN` /
    :data:`PLASMA_U_MAX` (20-60 slm, 0-20 slm, 300-600 A) cover the study's targets (v 85-110 m/s,
    T 2500-2800 K) except the slow-and-cold corner (85 m/s with 2500 K), and the initial feed-forward
    ``L0 r`` of eq. (31) at ``r = (100, 2700, 0)`` (``u = (33.3, 8.4, 387)``) settles at
    ``y = (90.8, 2750)``, the scale the text's ``L0`` implies.
    """

    a_v: float = -0.4
    a_T: float = -0.25
    G: jnp.ndarray = _array([1.39, 0.58, 0.039], [-14.7, 9.5, 1.04])
    y_nominal: jnp.ndarray = _array([105.5, 2784.0])
    u_nominal: jnp.ndarray = _array([40.0, 10.0, 500.0])

    state_names: ClassVar[tuple[str, ...]] = ("v", "T")
    input_names: ClassVar[tuple[str, ...]] = ("P_Ar", "Q_H2", "I_arc")
    units: ClassVar[dict[str, str]] = {
        "v": "m/s",
        "T": "K",
        "P_Ar": "slm",
        "Q_H2": "slm",
        "I_arc": "A",
        "t": "ms",
    }
    u_min: ClassVar[tuple[float, ...]] = PLASMA_U_MIN
    u_max: ClassVar[tuple[float, ...]] = PLASMA_U_MAX

    n_x: ClassVar[int] = 2
    n_u: ClassVar[int] = 3
    n_y: ClassVar[int] = 2
    n_d: ClassVar[int] = 2

    @property
    def A(self):
        """``(2, 2)`` state matrix ``diag(a_v, a_T)`` in 1/ms."""
        return jnp.diag(jnp.stack(jnp.broadcast_arrays(self.a_v, self.a_T)))

    @property
    def B(self):
        """``(2, 3)`` input matrix ``-A G``."""
        return -self.A @ self.G

    def dynamics(self, x, u, t=0.0, d=None):
        """``dy/dt`` per ms. Shapes: ``x (2,)``, ``u (3,)``, ``d (2,)`` -> ``(2,)``."""
        dx = self.A @ (x - self.y_nominal) + self.B @ (u - self.u_nominal)
        return dx if d is None else dx + d

    def output(self, x, u, t=0.0):
        """Both outputs measured, ``y = x``."""
        return x

    def equilibrium(self, u, d=None):
        """Steady outputs ``y = ybar + G (u - ubar) - A^{-1} d``. Returns ``(x_eq (2,), u (3,))``."""
        u = jnp.asarray(u)
        y = self.y_nominal + self.G @ (u - self.u_nominal)
        if d is not None:
            y = y - jnp.asarray(d) / jnp.diag(self.A)
        return y, u

    def operating_point(self):
        """The nominal ``(y_nominal (2,), u_nominal (3,))``."""
        return self.y_nominal, self.u_nominal

    def state_space(self) -> StateSpace:
        """Deviation model ``d(dy)/dt = A dy + B du + d`` (``E = I``, ``C = I``), continuous, per ms."""
        A = self.A
        return StateSpace(
            A, self.B, jnp.eye(2, dtype=A.dtype), jnp.zeros((2, 3), A.dtype), jnp.eye(2, dtype=A.dtype)
        )
