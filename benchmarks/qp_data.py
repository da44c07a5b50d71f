"""Test-set loaders and reference solvers (Clarabel, OSQP) shared by the QP tests and benchmark.

The public test sets live in ``../shared/qp`` beside the repository clone (see its README):
``mpc_qpbenchmark`` (60 ``.npz``) and ``maros_meszaros`` (36 small ``.mat``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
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


def refine_solution(P, q, A, l, u, x, y, act_tol=1e-6, kkt_tol=1e-9):
    """Exact active-set KKT solve from an accurate solution ``(x, y)`` (e.g. Clarabel's).

    Interior-point solvers stop on a relative duality gap, which bounds the objective error, so on
    flat cost directions (a small eigenvalue of ``P``) ``x`` is only about ``sqrt(gap / lambda)``
    accurate: ~1e-3 on the four-tank MPC QPs at ``tol = 1e-10``. Rows within ``act_tol`` of a bound
    are taken as active, ``[P A_a'; A_a 0] [x; y_a] = [-q; b_a]`` is solved (least squares, so
    dependent active rows are fine), rows whose multiplier has the wrong sign are dropped, violated
    rows are added and the solve is repeated (a few active-set steps). The result is returned only
    if it satisfies the KKT conditions to ``kkt_tol`` (primal feasibility, stationarity, dual
    signs); otherwise ``(x, y)`` unchanged.

    Returns:
        ``(x, y, refined)``.
    """
    n = q.size
    Ax = A @ x
    up = np.isfinite(u) & (u - Ax <= act_tol * (1 + np.abs(np.where(np.isfinite(u), u, 0))))
    lo = np.isfinite(l) & (Ax - l <= act_tol * (1 + np.abs(np.where(np.isfinite(l), l, 0)))) & ~up
    eq = np.isfinite(l) & np.isfinite(u) & (l == u)
    for _ in range(10):
        idx = np.flatnonzero(up | lo)
        b = np.where(up, u, l)[idx]
        k = idx.size
        K = np.block([[P, A[idx].T], [A[idx], np.zeros((k, k))]])
        w = np.linalg.lstsq(K, np.concatenate([-q, b]), rcond=None)[0]
        xr, yr = w[:n], np.zeros(A.shape[0])
        yr[idx] = w[n:]
        wrong = (up & ~eq & (yr < -kkt_tol)) | (lo & (yr > kkt_tol))
        Axr = A @ xr
        over = ~up & (Axr > u + kkt_tol * (1 + np.abs(Axr)))
        under = ~lo & ~up & (Axr < l - kkt_tol * (1 + np.abs(Axr)))
        if not (wrong.any() or over.any() or under.any()):
            break
        up, lo = (up & ~wrong) | over, (lo & ~wrong) | under
    scale = 1.0 + max(np.abs(q).max(), np.abs(P @ xr).max())
    Axr = A @ xr
    viol = max(0.0, np.max(Axr - u, initial=0.0), np.max(l - Axr, initial=0.0))
    stat = np.abs(P @ xr + q + A.T @ yr).max()
    ok = viol <= kkt_tol * (1 + np.abs(Axr).max()) and stat <= kkt_tol * scale and not wrong.any()
    if ok:
        return xr, yr, True
    return x, y, False


def reference_solve(P, q, A, l, u):
    """Clarabel at tolerance 1e-10 refined by :func:`refine_solution`: ``(x, y, status, refined)``."""
    x, y, status, _ = clarabel_solve(P, q, A, l, u)
    if status != "Solved":
        return x, y, status, False
    x, y, ok = refine_solution(P, q, A, l, u, x, y)
    return x, y, status, ok


# Four-tank plant of seed 002 (Farina & Scattolini, distributed predictive control), Sec. 5.2: the
# discrete model printed there (mE-ZOH of Johansson's quadruple tank, h = 1 s, around
# v = 3 V, h = (12.263, 1.409, 12.783, 1.634) cm); states are level deviations [cm], inputs pump
# voltage deviations [V].
FOUR_TANK_A = np.array(
    [[0.98, 0.0, 0.0, 0.04], [0.0, 0.97, 0.0, 0.0], [0.0, 0.03, 0.99, 0.0], [0.0, 0.0, 0.0, 0.96]]
)
FOUR_TANK_B = np.array([[0.08, 0.0], [0.03, 0.0], [0.0, 0.06], [0.0, 0.05]])
FOUR_TANK_X_MIN = -np.array([12.263, 1.409, 12.783, 1.634])
FOUR_TANK_X_MAX = FOUR_TANK_X_MIN + 40.0
FOUR_TANK_U_MAX = 3.0


def four_tank_mpc(n_qp=1024, N=20, seed=0):
    """Condensed MPC QPs of the four-tank plant: ``(P, A, q (B, n), l (B, m), u (B, m))``.

    Decision variables are the inputs ``u_0..u_{N-1}`` (``n = 2N``); the cost is
    ``sum_k x_k' Q x_k + u_k' R u_k + x_N' P_f x_N`` with ``Q = I``, ``R = 0.01 I`` and ``P_f``
    from the discrete algebraic Riccati equation; rows are the input boxes ``|u| <= 3 V`` (2N)
    and the state boxes ``x_min <= x_k <= x_max``, ``k = 1..N`` (4N): ``m = 6N``. Initial states
    are uniform in ``[x_min, x_min + 20]`` (tank levels 0-20 cm): the inputs saturate on about
    three quarters of the rows and the lower level bounds of tanks 2 and 4 are active in about
    8% of the problems (draining them with the opposite pump at -3 V).
    """
    import scipy.linalg

    Ad, Bd = FOUR_TANK_A, FOUR_TANK_B
    nx, nu = Bd.shape
    Q, R = np.eye(nx), 0.01 * np.eye(nu)
    Pf = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    powers = [np.linalg.matrix_power(Ad, k) for k in range(N + 1)]
    Sx = np.vstack(powers[1:])
    Su = np.zeros((N * nx, N * nu))
    for k in range(N):
        for j in range(k + 1):
            Su[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = powers[k - j] @ Bd
    Qb = scipy.linalg.block_diag(*([Q] * (N - 1) + [Pf]))
    P = Su.T @ Qb @ Su + np.kron(np.eye(N), R)
    P = 0.5 * (P + P.T)
    A = np.vstack([np.eye(N * nu), Su])
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(FOUR_TANK_X_MIN, FOUR_TANK_X_MIN + 20.0, size=(n_qp, nx))
    free = x0 @ Sx.T  # free response x_1..x_N
    q = free @ Qb @ Su
    u_box = np.full((n_qp, N * nu), FOUR_TANK_U_MAX)
    l = np.hstack([-u_box, np.tile(FOUR_TANK_X_MIN, N) - free])
    u = np.hstack([u_box, np.tile(FOUR_TANK_X_MAX, N) - free])
    return P, A, q, l, u
