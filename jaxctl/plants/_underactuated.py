"""Underactuated mechanical benchmarks of the optimal-control review (seed 001): the cart-pole of the
PSO-tuned LQR (Sec. 2.1) and the 12-state quadcopter of the DeePC study (Sec. 2.3.11)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from .._plant import Plant, pytree_dataclass

__all__ = ["CartPole", "Quadcopter"]


@pytree_dataclass
class CartPole(Plant):
    r"""Cart-pole with a uniform pole, Barto, Sutton & Anderson (1983) as corrected by Florian (2007).

    Seed 001 (Sec. 2.1, Fig. 7, the PSO-tuned LQR of Howimanporn et al.) calls the inverted pendulum "a
    very classic control problem" and gives no equations or parameters; this is the standard model
    (frictionless, force on the cart), with ``theta = 0`` the pole upright:

    .. math::
        \ddot\theta &= \frac{g \sin\theta + \cos\theta\,\frac{-F - m l \dot\theta^2 \sin\theta}{M + m}}
                          {l\left(\frac43 - \frac{m \cos^2\theta}{M + m}\right)},\qquad
        \ddot p = \frac{F + m l (\dot\theta^2 \sin\theta - \ddot\theta \cos\theta)}{M + m}.

    State ``x = (p, p_dot, theta, theta_dot)`` (m, m/s, rad, rad/s), input ``u = (F,)`` (N), no
    disturbance input (``n_d = 0``), output ``y = x`` (full state, for LQR). Time in s.

    Defaults: the classic benchmark values ``M = 1.0`` kg (cart), ``m = 0.1`` kg (pole), ``l = 0.5`` m
    (half the pole length), ``g = 9.8`` m/s^2 (Barto et al. 1983; also OpenAI Gym's ``CartPole``).
    Equilibria: :meth:`equilibrium` (upright, unstable) at any cart position with ``F = 0``.
    """

    M: float = 1.0
    m: float = 0.1
    l: float = 0.5
    g: float = 9.8

    state_names: ClassVar[tuple[str, ...]] = ("p", "p_dot", "theta", "theta_dot")
    input_names: ClassVar[tuple[str, ...]] = ("F",)
    units: ClassVar[dict[str, str]] = {"p": "m", "theta": "rad", "F": "N", "t": "s"}

    n_x: ClassVar[int] = 4
    n_u: ClassVar[int] = 1
    n_y: ClassVar[int] = 4
    n_d: ClassVar[int] = 0

    def dynamics(self, x, u, t=0.0, d=None):
        """``dx/dt``. Shapes: ``x (4,)``, ``u (1,)`` -> ``(4,)``."""
        _, p_dot, th, th_dot = x[0], x[1], x[2], x[3]
        F = u[0]
        total = self.M + self.m
        s, c = jnp.sin(th), jnp.cos(th)
        tmp = (F + self.m * self.l * th_dot**2 * s) / total
        th_acc = (self.g * s - c * tmp) / (self.l * (4.0 / 3.0 - self.m * c**2 / total))
        p_acc = tmp - self.m * self.l * th_acc * c / total
        return jnp.stack([p_dot, p_acc, th_dot, th_acc])

    def output(self, x, u, t=0.0):
        """Full state, ``(4,)``."""
        return x

    def equilibrium(self, position=0.0, upright=True):
        """``(x_eq (4,), u_eq (1,))``: pole upright (``theta = 0``) or hanging (``theta = pi``), at rest."""
        dtype = jnp.result_type(float, position, self.M)
        th = 0.0 if upright else jnp.pi
        x = jnp.stack(
            [jnp.asarray(position, dtype), jnp.zeros((), dtype), jnp.asarray(th, dtype), jnp.zeros((), dtype)]
        )
        return x, jnp.zeros((1,), dtype)


def _rotation(eta):
    """Body-to-world rotation ``R = R_z(psi) R_y(theta) R_x(phi)`` (ZYX Euler angles), ``(3, 3)``."""
    phi, th, psi = eta[0], eta[1], eta[2]
    cf, sf, ct, st, cp, sp = jnp.cos(phi), jnp.sin(phi), jnp.cos(th), jnp.sin(th), jnp.cos(psi), jnp.sin(psi)
    return jnp.stack(
        [
            jnp.stack([cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf]),
            jnp.stack([sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf]),
            jnp.stack([-st, ct * sf, ct * cf]),
        ]
    )


def _euler_rate_map(eta):
    """``W(eta)`` with body rates ``omega = W(eta) d(eta)/dt`` (ZYX Euler angles), ``(3, 3)``."""
    phi, th = eta[0], eta[1]
    cf, sf, ct, st = jnp.cos(phi), jnp.sin(phi), jnp.cos(th), jnp.sin(th)
    z, o = jnp.zeros_like(phi), jnp.ones_like(phi)
    return jnp.stack([jnp.stack([o, z, -st]), jnp.stack([z, cf, sf * ct]), jnp.stack([z, -sf, cf * ct])])


def _euler_rate_map_inv(eta):
    """``W(eta)^{-1}`` in closed form (singular at ``theta = +-pi/2``), ``(3, 3)``."""
    phi, th = eta[0], eta[1]
    cf, sf, ct, tt = jnp.cos(phi), jnp.sin(phi), jnp.cos(th), jnp.tan(th)
    z, o = jnp.zeros_like(phi), jnp.ones_like(phi)
    return jnp.stack(
        [jnp.stack([o, sf * tt, cf * tt]), jnp.stack([z, cf, -sf]), jnp.stack([z, sf / ct, cf / ct])]
    )


@pytree_dataclass
class Quadcopter(Plant):
    r"""Rigid-body quadcopter in "+" configuration with the rotor thrusts as inputs.

    Seed 001 (Sec. 2.3.11, after Elokda et al.) gives only the state (positions and their velocities,
    three angles and their rates) and the inputs (the four rotor thrusts); the model is the standard
    Newton-Euler one of Luukkonen (2011), "Modelling and control of quadcopter", Aalto University:

    .. math::
        m \ddot\xi &= R(\eta) \begin{bmatrix}0\\0\\\textstyle\sum_i f_i\end{bmatrix} - m g e_z - A_d \dot\xi,
        \qquad \omega = W(\eta)\dot\eta,\\
        I \dot\omega &= \tau - \omega \times I\omega,\quad
        \tau = \big(l (f_4 - f_2),\ l (f_3 - f_1),\ \kappa (f_1 - f_2 + f_3 - f_4)\big),\\
        \ddot\eta &= W(\eta)^{-1}\big(\dot\omega - \dot W(\eta)\,\dot\eta\big),

    with ZYX Euler angles ``eta = (phi, theta, psi)`` (roll, pitch, yaw), ``R = R_z R_y R_x`` and
    ``W = [[1, 0, -s_theta], [0, c_phi, s_phi c_theta], [0, -s_phi, c_phi c_theta]]``.
    State (the seed's order) ``x = (x, y, z, xdot, ydot, zdot, phi, theta, psi, phidot, thetadot,
    psidot)`` (m, m/s, rad, rad/s), input ``u = (f1, f2, f3, f4)`` rotor thrusts (N; rotor 1 on the
    +x arm, 2 on +y, 3 on -x, 4 on -y; 1 and 3 spin opposite to 2 and 4), no disturbance input, output
    ``y = (x, y, z, phi, theta, psi)`` (positions and angles, as measured for DeePC). Time in s.

    Defaults (Luukkonen 2011, Table 1): ``mass = 0.468`` kg, ``arm = 0.225`` m,
    ``inertia = (4.856e-3, 4.856e-3, 8.801e-3)`` kg m^2, ``kappa = b/k = 1.140e-7 / 2.980e-6 = 0.03826`` m
    (yaw torque per unit thrust), ``drag = (0.25, 0.25, 0.25)`` kg/s (linear translational drag),
    ``g = 9.81`` m/s^2. Singular at ``theta = +-pi/2`` (Euler angles). Equilibrium: :meth:`hover`.
    """

    mass: float = 0.468
    arm: float = 0.225
    inertia: jax.Array = dataclasses.field(default_factory=lambda: jnp.array([4.856e-3, 4.856e-3, 8.801e-3]))
    kappa: float = 1.140e-7 / 2.980e-6
    drag: jax.Array = dataclasses.field(default_factory=lambda: jnp.array([0.25, 0.25, 0.25]))
    g: float = 9.81

    input_names: ClassVar[tuple[str, ...]] = ("f1", "f2", "f3", "f4")
    output_names: ClassVar[tuple[str, ...]] = ("x", "y", "z", "phi", "theta", "psi")
    units: ClassVar[dict[str, str]] = {"position": "m", "angle": "rad", "thrust": "N", "t": "s"}

    n_x: ClassVar[int] = 12
    n_u: ClassVar[int] = 4
    n_y: ClassVar[int] = 6
    n_d: ClassVar[int] = 0

    def torques(self, u):
        """Body torques ``(tau_phi, tau_theta, tau_psi)`` in N m from the thrusts ``u (4,)``."""
        return jnp.stack(
            [self.arm * (u[3] - u[1]), self.arm * (u[2] - u[0]), self.kappa * (u[0] - u[1] + u[2] - u[3])]
        )

    def dynamics(self, x, u, t=0.0, d=None):
        """``dx/dt``. Shapes: ``x (12,)``, ``u (4,)`` -> ``(12,)``."""
        vel, eta, eta_dot = x[3:6], x[6:9], x[9:12]
        thrust = jnp.sum(u)
        acc = _rotation(eta)[:, 2] * thrust / self.mass - self.drag * vel / self.mass
        acc = acc - jnp.stack([0.0 * self.g, 0.0 * self.g, self.g + 0.0 * thrust])
        omega = _euler_rate_map(eta) @ eta_dot
        Iw = self.inertia * omega
        omega_dot = (self.torques(u) - jnp.cross(omega, Iw)) / self.inertia
        W_dot_eta_dot = jax.jvp(lambda e: _euler_rate_map(e) @ eta_dot, (eta,), (eta_dot,))[1]
        eta_ddot = _euler_rate_map_inv(eta) @ (omega_dot - W_dot_eta_dot)
        return jnp.concatenate([vel, acc, eta_dot, eta_ddot])

    def output(self, x, u, t=0.0):
        """Positions and Euler angles, ``(6,)``."""
        return jnp.concatenate([x[0:3], x[6:9]])

    def hover(self, position=(0.0, 0.0, 1.0), yaw=0.0):
        """Hover equilibrium ``(x_eq (12,), u_eq (4,))``: at rest, level, each rotor carrying ``m g / 4``."""
        dtype = jnp.result_type(float, self.mass)
        x = jnp.zeros((12,), dtype).at[0:3].set(jnp.asarray(position, dtype)).at[8].set(yaw)
        return x, jnp.full((4,), 1.0, dtype) * (self.mass * self.g / 4.0)

    equilibrium = hover
