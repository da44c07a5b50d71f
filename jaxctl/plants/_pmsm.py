"""External-rotor permanent-magnet synchronous motor, dq frame (seed 000, chapter 2, eqs 1-7, Table 1)."""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp

from .._plant import Plant, pytree_dataclass
from ..lti import TransferFunction, tf

__all__ = ["PMSM"]


@pytree_dataclass
class PMSM(Plant):
    r"""dq model of the ER-PMSM of seed 000 ch. 2 (Table 1), with cogging and a load torque.

    Electrical (eqs 1-3 / 5 of the text, which shows only their ``i_d = 0`` reduction (5)-(6); the full
    dq equations are the standard ones), with the electrical speed ``omega_e = p omega``:

    .. math::
        L_d \dot i_d &= v_d - R_s i_d + \omega_e L_q i_q,\\
        L_q \dot i_q &= v_q - R_s i_q - \omega_e L_d i_d - \omega_e \lambda_{pm},\\
        T_e &= \tfrac32 p \left(\lambda_{pm} i_q + (L_d - L_q) i_d i_q\right),\\
        J \dot\omega &= T_e - b\,\omega - A_{cog} \sin(N_{cog} \theta) - T_L,\qquad \dot\theta = \omega.

    Eq. (6) is the torque with ``i_d = 0`` (torque constant ``K_t = 1.5 p lambda_pm``); the reluctance
    term ``1.5 p (L_d - L_q) i_d i_q`` matters because ``L_d != L_q`` (interior magnets). With ``i_d = 0``
    and no cogging the q-axis voltage to position transfer function is eq. (7),
    :meth:`position_transfer_function`.

    State ``x = (i_d, i_q, omega, theta)`` (A, A, rad/s mechanical, rad mechanical), input
    ``u = (v_d, v_q)`` (V), disturbance ``d = (T_L,)`` load torque (N m), output
    ``y = (i_d, i_q, theta)`` (the measured currents and encoder position; the text differentiates
    the position for the speed). Time in s.

    Defaults (Table 1): ``Rs = 91`` mOhm, ``Ld = 57`` uH, ``Lq = 78`` uH, ``lambda_pm = 2.9`` mWb,
    ``p = 21`` pole pairs, ``J = 1.33e-4`` kg m^2. **Not in the text** (choices, kept as parameters):
    ``b = 1.4e-2`` N m s/rad (viscous friction; ``b = J Ki / Kp`` if the velocity PI of Table 3 was tuned
    by pole-zero cancellation on eq. 12, a guess), cogging ``A_cog sin(N_cog theta)`` with
    ``N_cog = 252`` periods per revolution (the least common multiple of 42 poles and an assumed 36 slots,
    the usual drone-motor stator) and ``A_cog = 0.01`` N m (about 0.5 % of the torque at 20 A; a guess
    sized for the few-mrad ripple of Sec. 3.1).
    """

    Rs: float = 0.091
    Ld: float = 57e-6
    Lq: float = 78e-6
    lambda_pm: float = 2.9e-3
    p: float = 21.0
    J: float = 1.33e-4
    b: float = 1.4e-2
    cogging_amplitude: float = 0.01
    cogging_periods: float = 252.0

    state_names: ClassVar[tuple[str, ...]] = ("i_d", "i_q", "omega", "theta")
    input_names: ClassVar[tuple[str, ...]] = ("v_d", "v_q")
    output_names: ClassVar[tuple[str, ...]] = ("i_d", "i_q", "theta")
    disturbance_names: ClassVar[tuple[str, ...]] = ("T_load",)
    units: ClassVar[dict[str, str]] = {
        "i": "A",
        "omega": "rad/s",
        "theta": "rad",
        "v": "V",
        "T": "N m",
        "t": "s",
    }

    n_x: ClassVar[int] = 4
    n_u: ClassVar[int] = 2
    n_y: ClassVar[int] = 3
    n_d: ClassVar[int] = 1

    @property
    def torque_constant(self):
        """``K_t = 1.5 p lambda_pm`` in N m/A (eq. 6)."""
        return 1.5 * self.p * self.lambda_pm

    @property
    def electrical_time_constants(self):
        """``(L_d / R_s, L_q / R_s)`` in s."""
        return self.Ld / self.Rs, self.Lq / self.Rs

    def torque(self, x):
        """Electromagnetic torque ``T_e`` in N m, including the reluctance torque."""
        i_d, i_q = x[0], x[1]
        return 1.5 * self.p * (self.lambda_pm * i_q + (self.Ld - self.Lq) * i_d * i_q)

    def cogging_torque(self, theta):
        """``A_cog sin(N_cog theta)`` in N m."""
        return self.cogging_amplitude * jnp.sin(self.cogging_periods * theta)

    def dynamics(self, x, u, t=0.0, d=None):
        """``dx/dt``. Shapes: ``x (4,)``, ``u (2,)`` V, ``d (1,)`` N m -> ``(4,)``."""
        i_d, i_q, w, th = x[0], x[1], x[2], x[3]
        we = self.p * w
        load = 0.0 if d is None else d[0]
        di_d = (u[0] - self.Rs * i_d + we * self.Lq * i_q) / self.Ld
        di_q = (u[1] - self.Rs * i_q - we * self.Ld * i_d - we * self.lambda_pm) / self.Lq
        dw = (self.torque(x) - self.b * w - self.cogging_torque(th) - load) / self.J
        return jnp.stack([di_d, di_q, dw, w])

    def output(self, x, u, t=0.0):
        """``y = (i_d, i_q, theta)``."""
        return jnp.stack([x[0], x[1], x[3]])

    def equilibrium(self, theta=0.0, load=0.0, i_d=0.0):
        """Standstill equilibrium at position ``theta`` holding ``load`` (N m) and the cogging torque.

        ``i_q`` solves ``T_e(i_d, i_q) = T_L + A_cog sin(N_cog theta)``; the voltages are the resistive
        drops ``v = R_s i``. Returns ``(x_eq (4,), u_eq (2,))``; pass ``d = (load,)`` to ``dynamics``.
        """
        dtype = jnp.result_type(float, self.Rs, theta, load, i_d)
        theta, load, i_d = (jnp.asarray(v, dtype) for v in (theta, load, i_d))
        k = 1.5 * self.p * (self.lambda_pm + (self.Ld - self.Lq) * i_d)
        i_q = (load + self.cogging_torque(theta)) / k
        x = jnp.stack([i_d, i_q, jnp.zeros((), dtype), theta])
        return x, jnp.stack([self.Rs * i_d, self.Rs * i_q])

    def position_transfer_function(self) -> TransferFunction:
        r"""Eq. (7), the q-axis voltage to position transfer function of the motor.

        ``theta / v_q = 1.5 p lambda / (Lq J s^3 + (Rs J + Lq b) s^2 + (1.5 (p lambda)^2 + Rs b) s)``.

        Derived from the dq model with ``i_d = 0``, no cogging and no load: ``i_q = (v_q - p lambda omega)
        / (Lq s + Rs)`` and ``(J s + b) omega = 1.5 p lambda i_q``.
        """
        Kt = self.torque_constant
        den = [
            self.Lq * self.J,
            self.Rs * self.J + self.Lq * self.b,
            1.5 * (self.p * self.lambda_pm) ** 2 + self.Rs * self.b,
            0.0 * self.J,
        ]
        return tf(jnp.stack(jnp.broadcast_arrays(Kt)), jnp.stack(jnp.broadcast_arrays(*den)))

    def carima_polynomials(self, Ts: float = 1e-3):
        """Eqs. (38)-(43): Tustin form ``b(z) / a(z)`` of eq. (7), coefficients highest power first.

        Returns ``(a (4,), b (4,))`` with ``a = (a_3, a_2, a_1, a_0)`` and
        ``b = 1.5 p lambda Ts^3 (1, 3, 3, 1)``.
        """
        P = 4.0 * Ts * (self.Rs * self.J + self.Lq * self.b)
        Q = 8.0 * self.Lq * self.J
        S = 2.0 * Ts**2 * (1.5 * (self.p * self.lambda_pm) ** 2 + self.Rs * self.b)
        a = jnp.stack([P + Q + S, -P - 3.0 * Q + S, -P + 3.0 * Q - S, P - Q - S])
        b = self.torque_constant * Ts**3 * jnp.array([1.0, 3.0, 3.0, 1.0])
        return a, b
