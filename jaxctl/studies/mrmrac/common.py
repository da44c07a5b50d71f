"""MR-MRAC study (plasma spray): constants, plant start, disturbance model, closed loop and metrics.

Every part of the study (Fig. 4, Sec. 4.2, the sweep and the tuning) imports its shared pieces from here
and from nowhere else in the study; see :mod:`jaxctl.studies.mrmrac` for the choices where the text is
silent.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ... import metrics
from ..._simulate import simulate
from ...controllers._mrac import mrac
from ...plants import PLASMA_U_MAX, PLASMA_U_MIN, PlasmaSpray

DT = 0.01  # ms
A_M = np.array([[-0.5, 0.0], [0.0, -0.5]])  # eq. (30)
B_M = np.array([[0.5, 0.0, 0.5], [0.0, 0.5, 0.5]])  # eq. (30)
L0 = np.array([[0.0004, 0.0123, 0.0], [0.0001, 0.0031, 0.0], [0.0045, 0.1430, 0.0]])  # eq. (31)
LAMBDA_41 = np.array([1e-8, 1e-10, 1e-9])  # eq. (32), times gamma
LAMBDA_42 = np.array([2e-8, 2e-10, 5e-9])  # eq. (33)
R_DES = np.array([100.0, 2700.0, 0.0])  # (v_des m/s, T_des K, 0)
INJECTION_SENSITIVITY = np.array([-0.03, -0.5])  # open-loop (dv m/s, dT K) per cm/s of injection velocity
ARC_SENSITIVITY = np.array([0.4, 8.0])  # open-loop (dv m/s, dT K) per V of arc voltage
INJECTION_STEP = 100.0  # cm/s (Fig. 4, 5)
BAND = 0.1 * np.abs(INJECTION_SENSITIVITY * INJECTION_STEP)  # (0.3 m/s, 5 K)
HF_CUTOFF = 2.0  # rad/ms
PLOT_LABELS = ["v [m/s]", "T [K]", "P Ar [slm]", "Q H2 [slm]", "I [A]"]  # the panels of Figs. 4-6


def require_float64() -> None:
    """Raise ``ValueError`` unless float64 is on: this study refuses float32 (see the message)."""
    if not jax.config.jax_enable_x64:
        raise ValueError(
            "the MR-MRAC plasma-spray study needs float64 (jax.config.update('jax_enable_x64', True)): "
            "its gains (~1e-4..1e-1) change by ~1e-9 per 0.01 ms sample next to outputs of ~1e3, and in "
            "float32 the closed loop stays finite but after 50 ms its gains K, K_f are off by up to 200 % "
            "and its outputs by ~1.5 % (relative to float64, measured by benchmarks/mrac.py)"
        )


def plant_and_start(plant: PlasmaSpray | None = None):
    """The plant and its start ``y0 (2,)``: the steady state under ``u = L0 r`` (see module doc)."""
    plant = PlasmaSpray() if plant is None else plant
    y0, _ = plant.equilibrium(jnp.asarray(L0 @ R_DES))
    return plant, y0


def disturbance(plant, injection=None, arc=None):
    """``d(t) (2,)`` (per ms) from injection-velocity ``dv_inj(t)`` (cm/s) and arc-voltage ``dV(t)`` (V)
    signals (``None``: absent), through ``d = -A dy`` with the module's sensitivities."""
    A = plant.A
    s_inj, s_arc = jnp.asarray(INJECTION_SENSITIVITY), jnp.asarray(ARC_SENSITIVITY)

    def d(t):
        dy = jnp.zeros(2)
        if injection is not None:
            dy = dy + s_inj * injection(t)[0]
        if arc is not None:
            dy = dy + s_arc * arc(t)[0]
        return -A @ dy

    return d


def closed_loop(plant, y0, Lambda, sigma, lam, reference, dist, steps: int):
    """One closed loop (traceable in ``Lambda (3,)``, ``sigma``, ``lam``); returns the Trajectory."""
    ctrl = mrac(A_M, B_M, Lambda, DT, sigma=sigma, lam=lam, L0=L0)
    return simulate(plant, ctrl, y0, reference, dist, DT, steps, u_min=PLASMA_U_MIN, u_max=PLASMA_U_MAX)


def hf_energy(u: jax.Array) -> jax.Array:
    """Oscillation index: energy above ``HF_CUTOFF`` of the range-scaled inputs ``u (T, 3)``, summed."""
    lo, hi = np.asarray(PLASMA_U_MIN), np.asarray(PLASMA_U_MAX)
    z = (u - lo) / (hi - lo)
    z = jnp.concatenate([z, z[::-1]], axis=0)  # even extension: periodic without a jump
    return jnp.sum(metrics.high_frequency_energy(z, DT, HF_CUTOFF)) / 2


def rejection_time(err: jax.Array, t_dist: float) -> jax.Array:
    """Time after ``t_dist`` from which ``|err| <= BAND`` holds to the end (``inf``: never)."""
    k0 = int(round(t_dist / DT))
    outside = jnp.any(jnp.abs(err[k0:]) > jnp.asarray(BAND), axis=1)
    n = outside.shape[0]
    last = n - 1 - jnp.argmax(outside[::-1])
    return jnp.where(
        outside[-1], jnp.inf, jnp.where(jnp.any(outside), (last + 1).astype(err.dtype) * DT, 0.0)
    )
