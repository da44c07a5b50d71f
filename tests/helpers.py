"""Shared test utilities: finite differences and compile counting."""

from __future__ import annotations

import numpy as np


def central_difference(f, x, eps=1e-6):
    """Gradient of scalar ``f`` at array ``x`` by central differences (NumPy, float64)."""
    x = np.asarray(x, dtype=float)
    g = np.zeros_like(x)
    for i in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[i] = eps
        g[i] = (float(f(x + e)) - float(f(x - e))) / (2 * eps)
    return g


def directional_difference(f, x, d, h):
    """Central difference of scalar ``f`` at ``x`` along the direction ``d`` with step ``h``."""
    return (float(f(x + h * d)) - float(f(x - h * d))) / (2 * h)


class TraceCounter:
    """Wrap a function to count how often JAX traces it (each trace precedes a compilation)."""

    def __init__(self, fn):
        self.fn, self.count = fn, 0

    def __call__(self, *args, **kwargs):
        self.count += 1
        return self.fn(*args, **kwargs)
