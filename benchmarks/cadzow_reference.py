"""Plain NumPy Cadzow iteration: the oracle of the filter tests and the baseline of benchmarks/lowrank.py."""

import numpy as np


def cadzow_numpy(x, window, rank, iters):
    """Reference: SVD truncation of the Hankel matrix and anti-diagonal averaging, ``iters`` times."""
    x = np.asarray(x, float)
    L = x.shape[0]
    K = L - window + 1
    idx = np.arange(K)[:, None] + np.arange(window)[None, :]
    counts = np.convolve(np.ones(K), np.ones(window))
    for _ in range(iters):
        U, s, Vt = np.linalg.svd(x[idx], full_matrices=False)
        Hr = (U[:, :rank] * s[:rank]) @ Vt[:rank]
        out = np.zeros(L)
        for j in range(window):
            out[j : j + K] += Hr[:, j]
        x = out / counts
    return x
