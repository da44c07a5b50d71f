"""Element-wise ``sin`` that XLA:CPU vectorises in float64.

XLA:CPU evaluates float64 ``jnp.sin`` by calling the scalar libm routine once per element (measured
~12 ns each on this project's CPUs), so a sweep whose disturbances are sums of sines spends most of
its time there. :func:`sin` uses plain arithmetic instead: ``x = k pi + r`` with ``k = round(x / pi)``
(Cody-Waite reduction with pi in three parts, fdlibm's pi/2 split doubled: ``k * PI[0]`` is exact for
``|k| < 2^20``), then ``sin x = (-1)^k sin r`` with the Taylor polynomial of degree 21 on
``|r| <= pi/2`` (truncation below 1.2e-18). Within a few ``eps`` of ``np.sin`` for ``|x| < 1e5``;
beyond ``|x| ~ 3e6`` the reduction error grows like ``eps |x|``, the size of the rounding of ``x``
itself. Other dtypes use ``jnp.sin`` (float32 ``sin`` is already vectorised by XLA).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

__all__ = ["sin"]

_PI = (3.14159265346825122833e00, 1.21542010126079319532e-10, 4.04453249759190126308e-21)
_TAYLOR = tuple((-1) ** i / math.factorial(2 * i + 1) for i in range(1, 11))  # sin(r)/r - 1 in r^2


def sin(x) -> jax.Array:
    """``sin(x)``, element-wise; the vectorisable form for float64 (module docstring)."""
    x = jnp.asarray(x)
    if x.dtype != jnp.float64:
        return jnp.sin(x)
    k = jnp.round(x * (1 / math.pi))
    r = x - k * _PI[0] - k * _PI[1] - k * _PI[2]
    z = r * r
    p = jnp.zeros_like(z)
    for c in reversed(_TAYLOR):
        p = c + z * p
    s = r + r * z * p
    return jnp.where(k - 2 * jnp.floor(k / 2) == 0, s, -s)
