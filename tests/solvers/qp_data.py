"""Test-set loaders and reference solvers (Clarabel, OSQP) shared by the QP tests and benchmark.

The public test sets live in ``../shared/qp`` beside the repository clone (see its README):
``mpc_qpbenchmark`` (60 ``.npz``) and ``maros_meszaros`` (36 small ``.mat``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
MPC_DIR = SHARED / "qp" / "mpc_qpbenchmark"
MM_DIR = SHARED / "qp" / "maros_meszaros"


def _opt(d, key):
    v = d[key]
    if v.dtype == object and v.shape == () and v.item() is None:
        return None
    return np.asarray(v, dtype=np.float64)


def load_mpc(path) -> tuple:
    """One ``mpc_qpbenchmark`` problem as dense ``(P, q, A, l, u)`` (Gx<=h, Ax=b, lb<=x<=ub)."""
    d = np.load(path, allow_pickle=True)
    P = np.asarray(d["P"], np.float64)
    q = np.asarray(d["q"], np.float64).ravel()
    n = q.size
    rows, lo, hi = [], [], []
    G, h = _opt(d, "G"), _opt(d, "h")
    if G is not None:
        rows.append(G.reshape(-1, n))
        hi.append(h.ravel())
        lo.append(np.full(h.size, -np.inf))
    A, b = _opt(d, "A"), _opt(d, "b")
    if A is not None:
        rows.append(A.reshape(-1, n))
        lo.append(b.ravel())
        hi.append(b.ravel())
    lb, ub = _opt(d, "lb"), _opt(d, "ub")
    if lb is not None or ub is not None:
        rows.append(np.eye(n))
        lo.append(lb.ravel() if lb is not None else np.full(n, -np.inf))
        hi.append(ub.ravel() if ub is not None else np.full(n, np.inf))
    P = 0.5 * (P + P.T)
    return P, q, np.vstack(rows), np.concatenate(lo), np.concatenate(hi)


def load_mm(path) -> tuple:
    """One Maros-Meszaros ``.mat`` as dense ``(P, q, A, l, u, r)``; ``|v| >= 1e20`` is inf."""
    import scipy.io
    import scipy.sparse as sp

    d = scipy.io.loadmat(path)

    def dense(M):
        return M.toarray() if sp.issparse(M) else np.asarray(M, np.float64)

    P = dense(d["P"]).astype(np.float64)
    P = 0.5 * (P + P.T)
    A = dense(d["A"]).astype(np.float64)
    q = np.asarray(d["q"], np.float64).ravel()
    l = np.asarray(d["l"], np.float64).ravel()
    u = np.asarray(d["u"], np.float64).ravel()
    l = np.where(l <= -1e20, -np.inf, l)
    u = np.where(u >= 1e20, np.inf, u)
    r = float(np.asarray(d["r"]).ravel()[0]) if "r" in d else 0.0
    return P, q, A, l, u, r


def mpc_files():
    return sorted(MPC_DIR.glob("*.npz"))


def mm_files():
    return sorted(MM_DIR.glob("*.mat"))


def clarabel_solve(P, q, A, l, u, tol=1e-10):
    """Solve with Clarabel at tight tolerance; returns ``(x, y, status_str, obj)``.

    ``y`` follows the OSQP sign convention (positive at active upper bounds).
    """
    import clarabel
    import scipy.sparse as sp

    n = q.size
    eq = np.isfinite(l) & np.isfinite(u) & (l == u)
    up = np.isfinite(u) & ~eq
    lo = np.isfinite(l) & ~eq
    blocks = [A[eq], A[up], -A[lo]]
    b = np.concatenate([u[eq], u[up], -l[lo]])
    Ac = sp.csc_matrix(np.vstack(blocks)) if b.size else sp.csc_matrix((0, n))
    cones = []
    if eq.sum():
        cones.append(clarabel.ZeroConeT(int(eq.sum())))
    if up.sum() + lo.sum():
        cones.append(clarabel.NonnegativeConeT(int(up.sum() + lo.sum())))
    st = clarabel.DefaultSettings()
    st.verbose = False
    st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = tol
    st.tol_ktratio = 1e-8
    st.max_iter = 400
    solver = clarabel.DefaultSolver(sp.csc_matrix(np.triu(P)), q, Ac, b, cones, st)
    sol = solver.solve()
    x = np.asarray(sol.x)
    z = np.asarray(sol.z)
    y = np.zeros(A.shape[0])
    k_eq, k_up = int(eq.sum()), int(up.sum())
    y[eq] = z[:k_eq]
    y[up] += z[k_eq : k_eq + k_up]
    y[lo] -= z[k_eq + k_up :]
    return x, y, str(sol.status), 0.5 * x @ P @ x + q @ x


def osqp_solve(P, q, A, l, u, **settings):
    """Solve with OSQP (C library) and return ``(x, y, status_str, iterations)``."""
    import osqp
    import scipy.sparse as sp

    s = osqp.OSQP()
    s.setup(sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(A), l, u, verbose=False, **settings)
    r = s.solve()
    return np.asarray(r.x), np.asarray(r.y), r.info.status, r.info.iter
