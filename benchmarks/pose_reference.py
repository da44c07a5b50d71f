"""NumPy references for the puppet-II fits (eqs 29-33), shared by the tests and benchmarks/pose.py."""

from __future__ import annotations

import numpy as np


def rotation(a):
    """Eq. 29 (with the proper ``R_y``): ``R_x(alpha) R_y(beta) R_z(gamma)`` for ``a (3,)``."""
    ca, cb, cg = np.cos(a)
    sa, sb, sg = np.sin(a)
    Rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    Ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    Rz = np.array([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def stereo_residual(P, ol, orr, f, B, cu, cv):
    """Eq. 30 residuals of points ``P (N, 3)`` against left/right pixels ``(N, 2)``: ``(4 N,)``."""
    x, y, z = P.T
    return np.concatenate(
        [
            cu + f * x / z - ol[:, 0],
            cv + f * y / z - ol[:, 1],
            cu + f * (x - B) / z - orr[:, 0],
            cv + f * y / z - orr[:, 1],
        ]
    )


def limb_points(R, psi, l1, l2, bend, root):
    """Table 1 / eq. 32 with the bend vector ``psi`` (``jaxctl.pose._puppet2``): middle, end ``(2, 3)``."""
    lo = abs(l1 - l2) / (l1 + l2) + 0.02
    n2 = psi @ psi
    r = 1 - (1 - lo) * n2 / (1 + n2)
    d = r * (l1 + l2)
    s = (l1 + l2 + d) / 2
    S = np.sqrt(max(s * (s - l1) * (s - l2) * (s - d), 0.0))  # Heron
    h = 2 * S / d  # eq. 32
    a = (l1**2 + d**2 - l2**2) / (2 * d)
    u = psi / np.sqrt(n2) if n2 > 0 else np.array([0.0, bend])
    mid = np.array([h * u[0], a, h * u[1]])
    return np.stack([mid, [0.0, d, 0.0]]) @ R.T + root
