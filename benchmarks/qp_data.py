"""Test-set loaders, generators and reference solvers (Clarabel, OSQP) of the QP tests and benchmark.

The public test sets live in ``../shared/qp`` beside the repository clone (see its README):
``mpc_qpbenchmark`` (60 ``.npz``) and ``maros_meszaros`` (36 small ``.mat``). Generated here:
the four-tank MPC QPs (:func:`four_tank_mpc`) and the seeded condensed-MPC families
(:func:`mpc_family`, :data:`FAMILY_D`), both condensed by :func:`condense`.
"""

from __future__ import annotations

import functools
import zlib
from pathlib import Path
from typing import NamedTuple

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


class CondensedMPC(NamedTuple):
    """Condensed linear MPC: the predictions and the cost as functions of the stacked inputs.

    With ``x_{k+1} = A_d x_k + B_d u_k`` and ``U = (u_0, .., u_{N-1})`` stacked (``n = N n_u``), the
    predicted states ``X = (x_1, .., x_N)`` are ``X = S_x x_0 + S_u U`` and the cost
    ``sum_{k=1}^{N-1} x_k'Q x_k + x_N'P_f x_N + sum_{k=0}^{N-1} u_k'R u_k`` is
    ``U'P U + 2 q'U + const`` with ``q = S_u'Q_b S_x x_0``: the QP objective ``1/2 U'P U + q'U``
    is half of it (:func:`free_response` gives ``S_x x_0`` and ``q``).

    Attributes:
        P: ``(n, n)`` Hessian ``S_u'Q_b S_u + I_N (x) R`` (symmetrised).
        Sx: ``(N n_x, n_x)`` free-response matrix ``(A_d; A_d^2; ..; A_d^N)``.
        Su: ``(N n_x, n)`` block lower-triangular prediction matrix, block ``(k, j) = A_d^{k-j} B_d``.
        Qb: ``(N n_x, N n_x)`` block-diagonal state weight ``diag(Q, .., Q, P_f)``.
    """

    P: np.ndarray
    Sx: np.ndarray
    Su: np.ndarray
    Qb: np.ndarray


def condense(Ad, Bd, Q, R, Pf, N) -> CondensedMPC:
    """Condense the MPC of ``Ad (n_x, n_x)``, ``Bd (n_x, n_u)``, ``Q``, ``R``, ``Pf`` over ``N`` steps."""
    import scipy.linalg

    nx, nu = Bd.shape
    powers = [np.linalg.matrix_power(Ad, k) for k in range(N + 1)]
    Sx = np.vstack(powers[1:])
    Su = np.zeros((N * nx, N * nu))
    for k in range(N):
        for j in range(k + 1):
            Su[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = powers[k - j] @ Bd
    Qb = scipy.linalg.block_diag(*([Q] * (N - 1) + [Pf]))
    P = Su.T @ Qb @ Su + np.kron(np.eye(N), R)
    P = 0.5 * (P + P.T)
    return CondensedMPC(P, Sx, Su, Qb)


def free_response(c: CondensedMPC, x0):
    """``(free (B, N n_x), q (B, n))``: the free response ``x_1..x_N`` of ``x0 (B, n_x)`` and ``q``."""
    free = x0 @ c.Sx.T
    return free, free @ c.Qb @ c.Su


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
    c = condense(Ad, Bd, Q, R, Pf, N)
    P, A = c.P, np.vstack([np.eye(N * nu), c.Su])
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(FOUR_TANK_X_MIN, FOUR_TANK_X_MIN + 20.0, size=(n_qp, nx))
    free, q = free_response(c, x0)
    u_box = np.full((n_qp, N * nu), FOUR_TANK_U_MAX)
    l = np.hstack([-u_box, np.tile(FOUR_TANK_X_MIN, N) - free])
    u = np.hstack([u_box, np.tile(FOUR_TANK_X_MAX, N) - free])
    return P, A, q, l, u


# --- seeded condensed-MPC families (set (d) of benchmarks/qp.py) ------------------------------------

KINDS = ("stable", "marginal", "unstable")
BOXES = ("input", "rate", "state")  # the row blocks, in this order
FAMILY_U_MAX = 1.0  # input box |u_k| <= 1, every input (normalised units)
FAMILY_DU_MAX = 0.3  # rate box |u_k - u_{k-1}| <= 0.3 (2 u_max / du_max not an integer: a rate-limited
# swing from one input bound to the other would land exactly on it, a degenerate active set), u_{-1}
# the problem's previous input
FAMILY_X_MAX = 1.0  # state box |x_k| <= 1, k = 1..N, every state
FAMILY_B_SCALE = 0.2  # entries of B_d are N(0, 0.2^2 / n_u)
MAX_DRAWS = 100  # draws of (x0, u_prev) per problem before the generator gives up


class MPCFamily(NamedTuple):
    """Spec of a seeded family of condensed MPC QPs (:func:`mpc_family`).

    Attributes:
        name: the member's name (``--members`` of ``benchmarks/qp.py``; it also seeds the draws).
        n_x: states.
        n_u: inputs.
        N: horizon (steps).
        kind: ``"stable"`` (spectral radius 0.9), ``"marginal"`` (every eigenvalue on the unit
            circle: rotations, and integrators where there are enough inputs to keep a repeated
            eigenvalue 1 controllable) or ``"unstable"`` (one mode of modulus in [1.03, 1.08]).
        boxes: row blocks in :data:`BOXES` order: ``"input"`` (always), ``"rate"``, ``"state"``.
        x0_scale: initial states uniform in ``[-x0_scale, x0_scale]^n_x`` (the state box is
            ``[-1, 1]^n_x``).
    """

    name: str
    n_x: int
    n_u: int
    N: int
    kind: str
    boxes: tuple[str, ...]
    x0_scale: float


class FamilyPlant(NamedTuple):
    """A member's plant and weights: ``Ad (n_x, n_x)``, ``Bd (n_x, n_u)``, diagonal ``Q``, ``R``,
    and ``Pf (n_x, n_x)`` from the discrete algebraic Riccati equation."""

    Ad: np.ndarray
    Bd: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    Pf: np.ndarray


class FamilyBatch(NamedTuple):
    """A member's batch (:func:`family_batch`): the QPs, what they were made from, and references.

    Attributes:
        plant: the :class:`FamilyPlant`.
        P: ``(n, n)`` shared Hessian, ``n = N n_u``.
        A: ``(m, n)`` shared rows: ``I`` (input box), the difference matrix (rate box),
            ``S_u`` (state box), in ``spec.boxes`` order (:func:`family_rows`).
        q: ``(B, n)``.
        l: ``(B, m)``.
        u: ``(B, m)``.
        x0: ``(B, n_x)`` initial states.
        u_prev: ``(B, n_u)`` previous inputs ``u_{-1}`` (used by the rate rows only).
        x_ref: ``(B, n)`` :func:`reference_solve` solutions (all solved and refined).
        draws: ``(B,)`` draws of ``(x0, u_prev)`` each problem took (1: the first was feasible).
    """

    plant: FamilyPlant
    P: np.ndarray
    A: np.ndarray
    q: np.ndarray
    l: np.ndarray
    u: np.ndarray
    x0: np.ndarray
    u_prev: np.ndarray
    x_ref: np.ndarray
    draws: np.ndarray


# At the references of the 1,024 problems of seed 0 (family_activity, family_batch.draws): the
# fraction of active input rows (rate rows), of problems with an active state row, and the mean
# draws per problem (a draw is repeated while its QP is infeasible).
FAMILY_D = (
    # inputs 14% (rate 35%), no state box, 1.00 draws
    MPCFamily("stable-2x1-N30", 2, 1, 30, "stable", ("input", "rate"), 6.0),
    # inputs 6%, state 25%, 1.06 draws
    MPCFamily("stable-12x4-N10", 12, 4, 10, "stable", ("input", "state"), 1.3),
    # inputs 7%, state 23%, 1.12 draws
    MPCFamily("marginal-4x1-N20", 4, 1, 20, "marginal", ("input", "state"), 1.0),
    # inputs 34% (rate 59%), no state box, 1.00 draws
    MPCFamily("marginal-8x3-N15", 8, 3, 15, "marginal", ("input", "rate"), 4.0),
    # inputs 2% (rate 34%), state 7%, 1.97 draws
    MPCFamily("unstable-3x2-N25", 3, 2, 25, "unstable", ("input", "rate", "state"), 1.2),
    # inputs 19%, state 16%, 1.09 draws
    MPCFamily("unstable-6x2-N12", 6, 2, 12, "unstable", ("input", "state"), 1.0),
)
"""Set (d) of ``benchmarks/qp.py``: members nobody tuned the solver for."""


def _check_spec(spec: MPCFamily) -> None:
    if spec.kind not in KINDS:
        raise ValueError(f"{spec.name}: kind must be one of {KINDS}, got {spec.kind!r}")
    if spec.boxes[:1] != ("input",) or list(spec.boxes) != [b for b in BOXES if b in spec.boxes]:
        raise ValueError(f"{spec.name}: boxes must start with 'input' and follow {BOXES}, got {spec.boxes}")


def _family_rng(spec: MPCFamily, seed: int, *key: int) -> np.random.Generator:
    """The generator of one draw: the seed, the member's name (CRC-32) and ``key``."""
    return np.random.default_rng([seed, zlib.crc32(spec.name.encode()), *key])


def _spectrum(kind: str, n_x: int, n_u: int, rng) -> np.ndarray:
    """``(n_x, n_x)`` real block-diagonal matrix with the eigenvalues of a plant of ``kind``.

    ``n_x % 2 + 2 (n_x // 4)`` real modes (for ``"marginal"`` at most ``n_u``: a repeated
    eigenvalue 1 needs as many inputs to stay controllable), the others 2x2 rotation blocks
    ``r [[cos t, -sin t], [sin t, cos t]]``, ``t`` uniform in [0.1, 0.8] rad.
    """
    import scipy.linalg

    n_real = n_x % 2 + 2 * (n_x // 4)
    while kind == "marginal" and n_real > n_u:
        n_real -= 2
    n_pair = (n_x - n_real) // 2
    n_modes = n_real + n_pair
    if kind == "marginal":
        moduli = np.ones(n_modes)
    else:
        moduli = rng.uniform(0.5, 0.9, n_modes) if kind == "stable" else rng.uniform(0.6, 1.0, n_modes)
        moduli[rng.integers(n_modes)] = 0.9 if kind == "stable" else rng.uniform(1.03, 1.08)
    theta = rng.uniform(0.1, 0.8, n_pair)
    blocks = [np.array([[r]]) for r in moduli[:n_real]]
    blocks += [r * np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
               for r, t in zip(moduli[n_real:], theta)]  # fmt: skip
    return scipy.linalg.block_diag(*blocks)


def family_plant(spec: MPCFamily, seed: int = 0) -> FamilyPlant:
    """The member's plant: ``Ad = V T V'`` (``T`` from :func:`_spectrum`, ``V`` random orthogonal),
    ``Bd`` with N(0, 0.2^2 / n_u) entries (redrawn until ``(Ad, Bd)`` is controllable),
    ``Q = diag(10^U(-1, 1))``, ``R = diag(10^U(-2, 0))``, ``Pf`` from ``scipy.linalg.solve_discrete_are``."""
    import scipy.linalg

    _check_spec(spec)
    rng = _family_rng(spec, seed, 0)
    V, upper = np.linalg.qr(rng.normal(size=(spec.n_x, spec.n_x)))
    V = V * np.sign(np.diag(upper))
    Ad = V @ _spectrum(spec.kind, spec.n_x, spec.n_u, rng) @ V.T
    for _ in range(20):
        Bd = FAMILY_B_SCALE / np.sqrt(spec.n_u) * rng.normal(size=(spec.n_x, spec.n_u))
        ctrb = np.hstack([np.linalg.matrix_power(Ad, k) @ Bd for k in range(spec.n_x)])
        sv = np.linalg.svd(ctrb, compute_uv=False)
        if sv[-1] > 1e-8 * sv[0]:
            break
    else:
        raise RuntimeError(f"{spec.name}: no controllable B in 20 draws")
    Q = np.diag(10.0 ** rng.uniform(-1.0, 1.0, spec.n_x))
    R = np.diag(10.0 ** rng.uniform(-2.0, 0.0, spec.n_u))
    return FamilyPlant(Ad, Bd, Q, R, scipy.linalg.solve_discrete_are(Ad, Bd, Q, R))


def family_rows(spec: MPCFamily) -> dict[str, slice]:
    """The row block of each box of ``spec`` in ``A``, ``l``, ``u``: ``{"input": slice, ...}``."""
    n = spec.N * spec.n_u
    sizes = {"input": n, "rate": n, "state": spec.N * spec.n_x}
    rows, start = {}, 0
    for box in spec.boxes:
        rows[box] = slice(start, start + sizes[box])
        start += sizes[box]
    return rows


def _family_qp(spec: MPCFamily, c: CondensedMPC, x0, u_prev):
    """``(A (m, n), q (B, n), l (B, m), u (B, m))`` for ``x0 (B, n_x)``, ``u_prev (B, n_u)``.

    Rows: input box ``-u_max <= u_k <= u_max``; rate box ``-du_max <= u_k - u_{k-1} <= du_max``
    (``D U`` with ``u_{-1}`` moved into the first ``n_u`` bounds); state box
    ``-x_max - S_x x0 <= S_u U <= x_max - S_x x0``.
    """
    n, nu = spec.N * spec.n_u, spec.n_u
    free, q = free_response(c, x0)
    ones = np.ones((x0.shape[0], n))
    prev = np.hstack([u_prev, np.zeros((x0.shape[0], n - nu))])
    blocks = {
        "input": (np.eye(n), -FAMILY_U_MAX * ones, FAMILY_U_MAX * ones),
        "rate": (np.eye(n) - np.eye(n, k=-nu), prev - FAMILY_DU_MAX, prev + FAMILY_DU_MAX),
        "state": (c.Su, -FAMILY_X_MAX - free, FAMILY_X_MAX - free),
    }
    A = np.vstack([blocks[b][0] for b in spec.boxes])
    l = np.hstack([blocks[b][1] for b in spec.boxes])
    u = np.hstack([blocks[b][2] for b in spec.boxes])
    return A, q, l, u


def _family_draw(spec: MPCFamily, seed: int, i: int, draw: int):
    """Problem ``i``'s ``draw``-th ``(x0 (n_x,), u_prev (n_u,))``: independent of the batch size."""
    rng = _family_rng(spec, seed, 1 + i, draw)
    s = spec.x0_scale
    return rng.uniform(-s, s, spec.n_x), rng.uniform(-FAMILY_U_MAX, FAMILY_U_MAX, spec.n_u)


@functools.cache
def family_batch(spec: MPCFamily, n_qp: int = 1024, seed: int = 0) -> FamilyBatch:
    """``n_qp`` QPs of the member ``spec``, all feasible, with their reference solutions.

    Each problem draws ``(x0, u_prev)`` and is solved by :func:`reference_solve`; a problem that
    Clarabel does not solve (infeasible) or whose refinement fails is drawn again from its next
    generator (deterministic: the same seed gives the same batch). Cached per process: the
    reference solves take a while. Do not modify the returned arrays.
    """
    plant = family_plant(spec, seed)
    c = condense(*plant, spec.N)
    n, m = spec.N * spec.n_u, sum(s.stop - s.start for s in family_rows(spec).values())
    x0, u_prev = np.empty((n_qp, spec.n_x)), np.empty((n_qp, spec.n_u))
    q, l, u, x_ref = np.empty((n_qp, n)), np.empty((n_qp, m)), np.empty((n_qp, m)), np.empty((n_qp, n))
    draws = np.zeros(n_qp, dtype=int)
    todo = np.arange(n_qp)
    while todo.size:
        if draws.max() >= MAX_DRAWS:
            raise RuntimeError(f"{spec.name}: problems still infeasible after {MAX_DRAWS} draws")
        for i in todo:
            x0[i], u_prev[i] = _family_draw(spec, seed, i, draws[i])
        A, q[todo], l[todo], u[todo] = _family_qp(spec, c, x0[todo], u_prev[todo])
        draws[todo] += 1
        ok = np.zeros(todo.size, dtype=bool)
        for j, i in enumerate(todo):
            x_ref[i], _, status, refined = reference_solve(c.P, q[i], A, l[i], u[i])
            ok[j] = status == "Solved" and refined
        todo = todo[~ok]
    return FamilyBatch(plant, c.P, A, q, l, u, x0, u_prev, x_ref, draws)


def mpc_family(spec: MPCFamily, n_qp: int = 1024, seed: int = 0) -> tuple:
    """Condensed MPC QPs of the member ``spec``: ``(P (n, n), A (m, n), q (B, n), l (B, m), u (B, m))``.

    ``n = N n_u`` inputs; ``m = N n_u`` input rows, ``+ N n_u`` rate rows, ``+ N n_x`` state rows
    as ``spec.boxes`` says; shared ``P`` and ``A``; every QP feasible (:func:`family_batch`).
    """
    b = family_batch(spec, n_qp, seed)
    return b.P, b.A, b.q, b.l, b.u


def family_activity(spec: MPCFamily, batch: FamilyBatch, tol: float = 1e-7) -> dict[str, float]:
    """Active constraints at the references: ``{box}_rows`` (fraction of the box's rows) and
    ``{box}_problems`` (fraction of problems with an active row of the box), for each box."""
    Ax = batch.x_ref @ batch.A.T
    act = (Ax - batch.l <= tol * (1 + np.abs(batch.l))) | (batch.u - Ax <= tol * (1 + np.abs(batch.u)))
    out = {}
    for box, rows in family_rows(spec).items():
        out[f"{box}_rows"] = float(act[:, rows].mean())
        out[f"{box}_problems"] = float(act[:, rows].any(axis=1).mean())
    return out
