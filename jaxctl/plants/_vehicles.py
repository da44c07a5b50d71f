"""Ground vehicles: kinematic and dynamic bicycle models (seed 000, chapter 6, eqs 3-6) and the unicycle
robot with its feedback-linearising input map (seed 002, Sec. 5.4, eqs 24-26)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from .._plant import Plant, StateSpace, pytree_dataclass

__all__ = ["DynamicBicycle", "KinematicBicycle", "PacejkaTyre", "Unicycle"]

_G = 9.81
# Rajamani, "Vehicle Dynamics and Control", 2nd ed. (2012), the passenger car of Sec. 2.3 / 3.2
_M, _IZ, _LF, _LR, _CALPHA = 1573.0, 2873.0, 1.1, 1.58, 80000.0


@pytree_dataclass
class KinematicBicycle(Plant):
    r"""Kinematic bicycle, seed 000 ch. 6 eq. (3), reference point at the centre of gravity.

    .. math::
        \dot x = v\cos(\psi + \beta),\ \dot y = v\sin(\psi + \beta),\ \dot\psi = \frac{v}{l_r}\sin\beta,\
        \dot v = a,\qquad \beta = \arctan\!\left(\frac{l_r}{l_f + l_r}\tan\delta_f\right).

    The text prints the slip angle as ``beta_dot = arctan(...)``; the standard model (Rajamani 2012,
    eq. 2.12; Kong et al. 2015) has the algebraic ``beta`` used here. State ``x = (x, y, psi, v)``
    (m, m, rad, m/s), input ``u = (a, delta_f)`` (m/s^2, rad), no disturbance, ``y = x``. Time in s.
    Defaults ``l_f = 1.1``, ``l_r = 1.58`` m (Rajamani's passenger car). Equilibria: :meth:`equilibrium`
    (standing still, any pose); straight driving at constant speed is a relative equilibrium.
    """

    l_f: float = _LF
    l_r: float = _LR

    state_names: ClassVar[tuple[str, ...]] = ("x", "y", "psi", "v")
    input_names: ClassVar[tuple[str, ...]] = ("a", "delta_f")
    n_x: ClassVar[int] = 4
    n_u: ClassVar[int] = 2
    n_y: ClassVar[int] = 4
    n_d: ClassVar[int] = 0

    def slip_angle(self, delta):
        """``beta = arctan(l_r tan(delta) / (l_f + l_r))`` in rad."""
        return jnp.arctan(self.l_r / (self.l_f + self.l_r) * jnp.tan(delta))

    def dynamics(self, x, u, t=0.0, d=None):
        """``dx/dt``. Shapes: ``x (4,)``, ``u (2,)`` -> ``(4,)``."""
        psi, v = x[2], x[3]
        beta = self.slip_angle(u[1])
        return jnp.stack(
            [v * jnp.cos(psi + beta), v * jnp.sin(psi + beta), v / self.l_r * jnp.sin(beta), u[0]]
        )

    def output(self, x, u, t=0.0):
        return x

    def equilibrium(self, pose=(0.0, 0.0, 0.0)):
        """At rest at ``pose = (x, y, psi)``: ``(x_eq (4,), u_eq (2,))``."""
        dtype = jnp.result_type(float, self.l_f)
        return jnp.concatenate([jnp.asarray(pose, dtype), jnp.zeros((1,), dtype)]), jnp.zeros((2,), dtype)


@pytree_dataclass
class PacejkaTyre:
    r"""Pacejka "magic formula" lateral tyre force, seed 000 ch. 6 eq. (4).

    ``F_y = D sin(C arctan(B a - E (B a - arctan(B a)))) + S_v`` with ``a = alpha + S_h`` (N, ``alpha`` in
    rad). The cornering stiffness (slope at the origin, eq. 5's ``C_y``) is ``B C D``. The text gives no
    coefficients; :meth:`for_axle` picks the "dry tarmac" shape factors ``C = 1.9``, ``E = 0.97`` commonly
    quoted from Pacejka's *Tyre and Vehicle Dynamics*, ``D = mu F_z`` and ``B`` so that ``B C D`` equals a
    given cornering stiffness.
    """

    B: float = 10.0
    C: float = 1.9
    D: float = 5000.0
    E: float = 0.97
    S_h: float = 0.0
    S_v: float = 0.0

    def __call__(self, alpha):
        a = alpha + self.S_h
        Ba = self.B * a
        return self.D * jnp.sin(self.C * jnp.arctan(Ba - self.E * (Ba - jnp.arctan(Ba)))) + self.S_v

    @property
    def cornering_stiffness(self):
        """``B C D`` in N/rad."""
        return self.B * self.C * self.D

    @classmethod
    def for_axle(cls, normal_load, cornering_stiffness, mu=1.0, C=1.9, E=0.97) -> PacejkaTyre:
        """Tyre with peak force ``D = mu F_z`` and slope ``B C D = cornering_stiffness``."""
        D = mu * normal_load
        return cls(B=cornering_stiffness / (C * D), C=C, D=D, E=E)


def _axle_tyre(front: bool):
    load = _M * _G * (_LR if front else _LF) / (_LF + _LR)
    return dataclasses.field(default_factory=lambda: PacejkaTyre.for_axle(load, _CALPHA))


@pytree_dataclass
class DynamicBicycle(Plant):
    r"""Dynamic bicycle with Pacejka tyres (seed 000 ch. 6 Sec. 3.2, eq. 4), as in Liniger et al. (2015).

    .. math::
        \dot X &= v_x\cos\psi - v_y\sin\psi,\quad \dot Y = v_x\sin\psi + v_y\cos\psi,\quad \dot\psi = r,\\
        \dot v_x &= a - \tfrac{1}{m} F_{yf}\sin\delta + v_y r,\quad
        \dot v_y = \tfrac{1}{m}(F_{yr} + F_{yf}\cos\delta) - v_x r,\quad
        \dot r = \tfrac{1}{I_z}(l_f F_{yf}\cos\delta - l_r F_{yr}),

    with slip angles ``alpha_f = delta - arctan((v_y + l_f r) / v_x)``,
    ``alpha_r = -arctan((v_y - l_r r) / v_x)`` and ``F_y = tyre(alpha)`` (eq. 4). State
    ``x = (X, Y, psi, v_x, v_y, r)`` (m, m, rad, m/s, m/s, rad/s), input ``u = (a, delta)``
    (longitudinal acceleration m/s^2, steering rad), no disturbance, ``y = x``. Needs ``v_x > 0``.

    Defaults: Rajamani's (2012) passenger car, ``m = 1573`` kg, ``I_z = 2873`` kg m^2,
    ``l_f = 1.1``, ``l_r = 1.58`` m, cornering stiffness 80 000 N/rad per axle, tyres from
    :meth:`PacejkaTyre.for_axle` with ``mu = 1`` and the static axle loads. Linearised about straight
    driving at speed ``u`` it is eq. (6), :meth:`linear_lateral_model` (test: the Jacobian matches).
    Equilibrium: :meth:`equilibrium` (straight line at constant speed, ``a = 0``; a relative equilibrium in
    ``X``).
    """

    m: float = _M
    I_z: float = _IZ
    l_f: float = _LF
    l_r: float = _LR
    tyre_f: PacejkaTyre = _axle_tyre(True)
    tyre_r: PacejkaTyre = _axle_tyre(False)

    state_names: ClassVar[tuple[str, ...]] = ("X", "Y", "psi", "v_x", "v_y", "r")
    input_names: ClassVar[tuple[str, ...]] = ("a", "delta")
    n_x: ClassVar[int] = 6
    n_u: ClassVar[int] = 2
    n_y: ClassVar[int] = 6
    n_d: ClassVar[int] = 0

    def dynamics(self, x, u, t=0.0, d=None):
        """``dx/dt``. Shapes: ``x (6,)``, ``u (2,)`` -> ``(6,)``."""
        psi, vx, vy, r = x[2], x[3], x[4], x[5]
        a, delta = u[0], u[1]
        alpha_f = delta - jnp.arctan2(vy + self.l_f * r, vx)
        alpha_r = -jnp.arctan2(vy - self.l_r * r, vx)
        Ff, Fr = self.tyre_f(alpha_f), self.tyre_r(alpha_r)
        c, s = jnp.cos(delta), jnp.sin(delta)
        return jnp.stack(
            [
                vx * jnp.cos(psi) - vy * jnp.sin(psi),
                vx * jnp.sin(psi) + vy * jnp.cos(psi),
                r,
                a - Ff * s / self.m + vy * r,
                (Fr + Ff * c) / self.m - vx * r,
                (self.l_f * Ff * c - self.l_r * Fr) / self.I_z,
            ]
        )

    def output(self, x, u, t=0.0):
        return x

    def equilibrium(self, speed=10.0):
        """Straight driving along ``X`` at ``speed`` m/s: ``(x_eq (6,), u_eq (2,))`` (zero tyre shifts)."""
        dtype = jnp.result_type(float, self.m, speed)
        return jnp.zeros((6,), dtype).at[3].set(speed), jnp.zeros((2,), dtype)

    def linear_lateral_model(self, speed) -> StateSpace:
        r"""Linear lateral dynamics, seed 000 ch. 6 eq. (6), at longitudinal speed ``u = speed``.

        With ``C_f``, ``C_r`` the cornering stiffnesses (``B C D`` of the tyres, eq. 5), ``a_1 = l_f``,
        ``a_2 = l_r``, state ``(v, r)`` (lateral speed, yaw rate), input ``delta_f``, output ``r``:

        ``A = [[-(C_f + C_r)/(m u), -u - (C_f a_1 - C_r a_2)/(m u)],
        [-(C_f a_1 - C_r a_2)/(I_z u), -(C_f a_1^2 + C_r a_2^2)/(I_z u)]]``, ``B = [C_f/m, C_f a_1/I_z]``.

        The text's print has ``C_1/m`` for ``C_f/m`` and the signs inside the second row swapped
        (``C_f a_1 + C_r a_2`` and ``C_f a_1^2 - C_r a_2^2``); the standard form (Rajamani 2012,
        eq. 2.31) used here is the Jacobian of :meth:`dynamics`.
        """
        Cf, Cr = self.tyre_f.cornering_stiffness, self.tyre_r.cornering_stiffness
        m, Iz, a1, a2, u = self.m, self.I_z, self.l_f, self.l_r, speed
        A = jnp.stack(
            [
                jnp.stack([-(Cf + Cr) / (m * u), -u - (Cf * a1 - Cr * a2) / (m * u)]),
                jnp.stack([-(Cf * a1 - Cr * a2) / (Iz * u), -(Cf * a1**2 + Cr * a2**2) / (Iz * u)]),
            ]
        )
        B = jnp.stack([Cf / m, Cf * a1 / Iz])[:, None]
        C = jnp.array([[0.0, 1.0]], A.dtype)
        return StateSpace(A, B, C, jnp.zeros((1, 1), A.dtype), jnp.zeros((2, 0), A.dtype))


@pytree_dataclass
class Unicycle(Plant):
    r"""Unicycle robot with acceleration input, seed 002 Sec. 5.4 eq. (24).

    ``xdot = v cos(phi)``, ``ydot = v sin(phi)``, ``phidot = omega``, ``vdot = a``. State
    ``x = (x, y, phi, v)`` (m, m, rad, m/s), input ``u = (omega, a)`` (rad/s, m/s^2; eq. 26's order), no
    disturbance, output ``y = (x, y)`` (the camera measures positions). The text works in cm; the model
    is unit-agnostic and has no parameters.

    Feedback linearisation (eqs. 25-26): with ``eta = (x, xdot, y, ydot)`` (:meth:`flat_state`) and
    fictitious inputs ``(a_x, a_y)``, :meth:`input_map` returns ``(omega, a)`` such that
    ``eta`` obeys two decoupled double integrators (:meth:`double_integrator`, printed with
    ``tau = 5`` s). Singular at ``v = 0``.
    """

    state_names: ClassVar[tuple[str, ...]] = ("x", "y", "phi", "v")
    input_names: ClassVar[tuple[str, ...]] = ("omega", "a")
    n_x: ClassVar[int] = 4
    n_u: ClassVar[int] = 2
    n_y: ClassVar[int] = 2
    n_d: ClassVar[int] = 0

    def dynamics(self, x, u, t=0.0, d=None):
        """Eq. (24). Shapes: ``x (4,)``, ``u (2,) = (omega, a)`` -> ``(4,)``."""
        phi, v = x[2], x[3]
        return jnp.stack([v * jnp.cos(phi), v * jnp.sin(phi), u[0], u[1]])

    def output(self, x, u, t=0.0):
        return x[:2]

    def equilibrium(self, pose=(0.0, 0.0, 0.0)):
        """At rest at ``pose = (x, y, phi)``: ``(x_eq (4,), u_eq (2,))``."""
        pose = jnp.asarray(pose, jnp.result_type(float, *pose))
        return jnp.concatenate([pose, jnp.zeros((1,), pose.dtype)]), jnp.zeros((2,), pose.dtype)

    @staticmethod
    def flat_state(x):
        """``eta = (x, v cos(phi), y, v sin(phi))``, eq. (25)."""
        return jnp.stack([x[0], x[3] * jnp.cos(x[2]), x[1], x[3] * jnp.sin(x[2])])

    @staticmethod
    def input_map(x, a_xy):
        """Eq. (26): ``(omega, a) = (1/v) [[-sin, cos], [v cos, v sin]] (a_x, a_y)``; needs ``v != 0``."""
        phi, v = x[2], x[3]
        s, c = jnp.sin(phi), jnp.cos(phi)
        return jnp.stack([(-s * a_xy[0] + c * a_xy[1]) / v, c * a_xy[0] + s * a_xy[1]])

    @staticmethod
    def double_integrator(tau: float = 5.0) -> StateSpace:
        """The discrete double integrators of Sec. 5.4 (``A_ii``, ``B_ii``, sample time ``tau``).

        ``y = (x, y)`` (positions). Returns a discrete :class:`~jaxctl.StateSpace` with ``dt = tau``.
        """
        A = jnp.array([[1.0, tau, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, tau], [0, 0, 0, 1.0]])
        B = jnp.array([[tau**2 / 2, 0], [tau, 0], [0, tau**2 / 2], [0, tau]])
        C = jnp.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
        return StateSpace(A, B, C, jnp.zeros((2, 2)), jnp.zeros((4, 0)), dt=float(tau))
