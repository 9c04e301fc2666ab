r"""Rigid-body parameters from logs: base parameters, physically consistent full parameters, payload.

Model (SPEC §1 (2), link side): τ = Y(q, q̇, q̈) π (+ per-joint terms), with the project's
regressor :func:`flexjoint.robot.rbd.regressor` (equal to Pinocchio's
``computeJointTorqueRegressor``; π has 10 entries per body ``[m, mc_x, mc_y, mc_z, Ixx, Ixy,
Iyy, Ixz, Iyz, Izz]``, inertia about the joint origin). For an elastic-joint robot τ is the joint
torque sensor and q = θ − τ/K (the log's ``q``); link-side friction does not exist there. For a
rigid-joint robot (a log with q, dq, tau only) each joint gets Coulomb, viscous and offset terms
τ_i += f_c,i sign(q̇_i) + f_v,i q̇_i + o_i, as real torque sensors need.

Steps
-----
1. q is low-passed (zero phase) and differentiated twice; τ is low-passed by the same filter.
2. *Base parameters*: QR with column pivoting of the regressor at random states gives the
   structurally independent columns (``base_columns``) and the linear map π → β
   (β = π_b + K_d π_d); β by weighted least squares (weights 1/σ_i per joint, from a first
   ordinary fit — Gautier's method), with standard errors.
3. *Physically consistent full parameters*: per body the pseudo-inertia
   P = [[½tr(I)E − I, h], [hᵀ, m]] = U Uᵀ with U upper triangular, U = e^α [[e^{d₁}, s₁₂, s₁₃, t₁],
   [0, e^{d₂}, s₂₃, t₂], [0, 0, e^{d₃}, t₃], [0, 0, 0, 1]] (log-Cholesky, Rucker & Wensing 2022):
   every θ ∈ ℝ¹⁰ gives P ≻ 0 (mass > 0, triangle inequalities). Solved with
   ``scipy.optimize.least_squares`` on the QR-reduced data term plus a weak prior toward the
   nominal parameters (which fixes the directions the data cannot see).
4. *Payload only*: a point mass m at the tool point, τ − Y π_nom = (Y φ(p)) m, m ≥ 0.
5. *Validation*: ``holdout`` keeps the last fraction of the log; NRMSE_i = RMS(τ̂_i − τ_i)/RMS(τ_i)
   on it, for the identified and for the nominal model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.optimize import least_squares

from ..robot import rbd
from .logs import Log, LogError
from .signals import derivatives, lowpass

__all__ = ["RigidOptions", "RigidResult", "identify_rigid", "base_columns", "stacked_regressor",
           "params_to_pseudo", "pseudo_to_params", "logchol_to_params", "params_to_logchol", "base_map"]


@njit(cache=True)
def _stack(tree, q, dq, ddq, out):
    N, n = q.shape
    for k in range(N):
        out[k * n:(k + 1) * n] = rbd.regressor(tree, q[k], dq[k], ddq[k])


def stacked_regressor(tree, q, dq, ddq) -> np.ndarray:
    """Stacked regressor (N·n, 10n): rows k·n … k·n + n − 1 are Y(q_k, q̇_k, q̈_k).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q, dq, ddq : (N, n) float64
        Link positions [rad], velocities [rad/s] and accelerations [rad/s²] of N samples.
    """
    q = np.ascontiguousarray(q, float)
    N, n = q.shape
    out = np.empty((N * n, 10 * n))
    _stack(tree, q, np.ascontiguousarray(dq, float), np.ascontiguousarray(ddq, float), out)
    return out


def _random_regressor(tree, m=300, seed=0):
    n = tree.parent.shape[0]
    rng = np.random.default_rng(seed)
    return stacked_regressor(tree, rng.uniform(-np.pi, np.pi, (m, n)), rng.standard_normal((m, n)),
                             rng.standard_normal((m, n)))


def base_map(tree, tol=1e-8):
    """Structural base parameters: (independent column indices, K_d, dependent indices).

    β = π[ind] + K_d π[dep] is the vector of base parameters (Y π = Y[:, ind] β for every state).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    tol : float
        Relative tolerance of the rank decision (singular values of a random regressor).
    """
    from scipy.linalg import qr

    W = _random_regressor(tree)
    _, R, piv = qr(W, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > tol * d[0]))
    ind, dep = piv[:r], piv[r:]
    Kd = np.linalg.solve(R[:r, :r], R[:r, r:]) if dep.size else np.zeros((r, 0))
    order = np.argsort(ind)
    return ind[order], Kd[order], dep


def base_columns(tree) -> np.ndarray:
    """Indices of the structurally independent regressor columns (sorted).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    """
    return base_map(tree)[0]


# --------------------------------------------------------------------------------------------
# physical consistency: pseudo-inertia and log-Cholesky
# --------------------------------------------------------------------------------------------
def params_to_pseudo(p) -> np.ndarray:
    """Pseudo-inertia (4, 4) of one body's 10 parameters.

    Parameters
    ----------
    p : (10,) float64
        One body's inertial parameters in Pinocchio's order (m, h, I).
    """
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = p
    I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    S = 0.5 * np.trace(I) * np.eye(3) - I
    P = np.zeros((4, 4))
    P[:3, :3] = S
    P[:3, 3] = P[3, :3] = (hx, hy, hz)
    P[3, 3] = m
    return P


def pseudo_to_params(P) -> np.ndarray:
    """10 parameters of a pseudo-inertia.

    Parameters
    ----------
    P : (4, 4) float64
        A pseudo-inertia matrix.
    """
    S = P[:3, :3]
    I = np.trace(S) * np.eye(3) - S
    return np.array([P[3, 3], P[0, 3], P[1, 3], P[2, 3], I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def logchol_to_params(th) -> np.ndarray:
    """Body parameters from log-Cholesky coordinates θ = (α, d₁, d₂, d₃, s₁₂, s₂₃, s₁₃, t₁, t₂, t₃).

    Parameters
    ----------
    th : (10,) float64
        Log-Cholesky coordinates θ.
    """
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = th
    a, d1, d2, d3 = (min(max(x, -40.0), 40.0) for x in (a, d1, d2, d3))  # no overflow in trial steps
    U = np.array([[np.exp(d1), s12, s13, t1], [0, np.exp(d2), s23, t2], [0, 0, np.exp(d3), t3], [0, 0, 0, 1.0]])
    U = np.exp(a) * U
    return pseudo_to_params(U @ U.T)


def params_to_logchol(p, floor=1e-9) -> np.ndarray:
    """Inverse of :func:`logchol_to_params` (a tiny multiple of the identity makes P ≻ 0 if needed).

    Parameters
    ----------
    p : (10,) float64
        One body's inertial parameters.
    floor : float
        Multiple of the identity added when P is not positive definite.
    """
    P = params_to_pseudo(p)
    w = np.linalg.eigvalsh(P)
    if w[0] <= floor * max(w[-1], 1.0):
        P = P + (floor * max(w[-1], 1.0) - min(w[0], 0.0)) * np.eye(4)
    Pi = np.eye(4)[::-1]
    L = np.linalg.cholesky(Pi @ P @ Pi)
    U = Pi @ L @ Pi
    a = np.log(U[3, 3])
    U = U / U[3, 3]
    return np.array([a, np.log(U[0, 0]), np.log(U[1, 1]), np.log(U[2, 2]), U[0, 1], U[1, 2], U[0, 2],
                     U[0, 3], U[1, 3], U[2, 3]])


def min_pseudo_eig(pi) -> np.ndarray:
    """Smallest eigenvalue of each body's pseudo-inertia (≥ 0 ⇔ physically consistent)."""
    n = pi.size // 10
    return np.array([np.linalg.eigvalsh(params_to_pseudo(pi[10 * b:10 * b + 10]))[0] for b in range(n)])


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RigidOptions:
    """Settings of :func:`identify_rigid`.

    Parameters
    ----------
    mode : {"full", "payload"}
        Base + physically consistent full parameters, or a point-mass payload at the tool only.
    holdout : float
        Fraction of the log (at its end) kept for validation, 0 ≤ holdout < 1.
    cutoff_hz : float
        Zero-phase low-pass of q and τ [Hz].
    joint_terms : {"auto", "none", "friction"}
        Per-joint Coulomb + viscous + offset terms: "auto" = only for logs without motor columns
        (rigid-joint robots; the link side of an elastic joint has no friction).
    max_rows : int
        Samples used for the fit at most (evenly decimated).
    prior_rel : float
        Prior standard deviation of the consistent fit, relative to each parameter's scale.
    coulomb_eps : float
        Velocity scale of the smoothed sign tanh(q̇/ε) of the Coulomb column [rad/s].
    """

    mode: str = "full"
    holdout: float = 0.0
    cutoff_hz: float = 8.0
    joint_terms: str = "auto"
    max_rows: int = 4000
    prior_rel: float = 1.0
    coulomb_eps: float = 0.01


@dataclass
class RigidResult:
    """Outcome of :func:`identify_rigid` (JSON-able via :meth:`to_dict`)."""

    mode: str
    pi: np.ndarray                 # (10n,) identified full parameters (consistent), or nominal + payload
    pi_nominal: np.ndarray
    base_columns: np.ndarray
    beta: np.ndarray | None
    beta_se: np.ndarray | None
    joint_terms: dict              # {"f_c": [...], "f_v": [...], "offset": [...]} (+ "_se")
    payload_kg: float | None
    payload_se: float | None
    validation: dict
    notes: list = field(default_factory=list)
    condition_number: float = float("nan")
    min_pseudo_eig: list = field(default_factory=list)
    traces: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-able summary."""
        def f(x):
            if x is None:
                return None
            a = np.asarray(x, float)
            return [None if not np.isfinite(v) else float(v) for v in a.reshape(-1)] if a.ndim else (
                None if not np.isfinite(a) else float(a))
        return {
            "mode": self.mode,
            "parameters": f(self.pi),
            "parameters_nominal": f(self.pi_nominal),
            "parameter_order": "per body [m, mc_x, mc_y, mc_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz] (inertia about the joint origin)",
            "base_columns": [int(c) for c in self.base_columns],
            "base_parameters": f(self.beta),
            "base_parameters_se": f(self.beta_se),
            "joint_terms": {k: f(v) for k, v in self.joint_terms.items()},
            "payload_kg": f(self.payload_kg),
            "payload_kg_se": f(self.payload_se),
            "condition_number_scaled": f(self.condition_number),
            "min_pseudo_inertia_eig": f(self.min_pseudo_eig),
            "validation": self.validation,
            "notes": list(self.notes),
        }


def _prepare(log: Log, opt: RigidOptions, n_joint_terms: bool):
    lg = log.resampled()
    T = float(lg.t[1] - lg.t[0])
    q, dq, ddq = derivatives(lg.q, T, opt.cutoff_hz, 2)
    tau = lowpass(lg.tau, T, opt.cutoff_hz)
    edge = int(round(2.0 / (opt.cutoff_hz * T))) + 1
    sl = slice(edge, lg.t.size - edge)
    return lg.t[sl], q[sl], dq[sl], ddq[sl], tau[sl]


def _extra_columns(dq, eps):
    """Per-joint [tanh(q̇/ε), q̇, 1] columns, stacked like the regressor: (N·n, 3n)."""
    N, n = dq.shape
    X = np.zeros((N, n, 3 * n))
    for i in range(n):
        X[:, i, 3 * i] = np.tanh(dq[:, i] / eps)
        X[:, i, 3 * i + 1] = dq[:, i]
        X[:, i, 3 * i + 2] = 1.0
    return X.reshape(N * n, 3 * n)


def _nrmse(pred, meas):
    rms = np.sqrt(np.mean(meas ** 2, axis=0))
    return (np.sqrt(np.mean((pred - meas) ** 2, axis=0)) / np.where(rms > 0, rms, np.nan))


def _scales(pi_nom, n):
    s = np.empty(10 * n)
    P = pi_nom.reshape(n, 10)
    mm = max(float(np.mean(np.abs(P[:, 0]))), 1e-3)
    hm = max(float(np.mean(np.abs(P[:, 1:4]))), 1e-4)
    im = max(float(np.mean(np.abs(P[:, [4, 6, 9]]))), 1e-5)
    for b in range(n):
        s[10 * b] = max(abs(P[b, 0]), 0.1 * mm)
        s[10 * b + 1:10 * b + 4] = np.maximum(np.abs(P[b, 1:4]), 0.3 * hm)
        s[10 * b + 4:10 * b + 10] = np.maximum(np.abs(P[b, 4:10]), 0.3 * im)
    return s


def identify_rigid(log: Log, model, opt: RigidOptions | None = None) -> RigidResult:
    """Identify rigid-body parameters (or a payload) of ``model`` from a log.

    Parameters
    ----------
    log : Log
        q, tau (dq optional and not used: derivatives come from the filtered q).
    model : RobotModel
        Nominal model (structure, nominal parameters, tool point).
    opt : RigidOptions, optional

    Returns
    -------
    RigidResult

    Raises
    ------
    LogError
        Joint count mismatch, a log too short for the filter, a training part with no motion.
    """
    opt = opt or RigidOptions()
    if log.n != model.n:
        raise LogError(f"{log.source}: the log has {log.n} joints, robot {model.name!r} has {model.n}")
    if not 0.0 <= opt.holdout < 1.0:
        raise ValueError(f"holdout must be in [0, 1), got {opt.holdout}")
    terms = opt.joint_terms
    if terms == "auto":
        terms = "none" if log.has_motor else "friction"
    n = model.n
    notes = []
    t, q, dq, ddq, tau = _prepare(log, opt, terms == "friction")
    N = t.size
    if N < 20:
        raise LogError(f"{log.source}: too short for identification after filtering ({N} samples)")
    n_tr = int(round(N * (1.0 - opt.holdout)))
    tr, va = slice(0, n_tr), slice(n_tr, N)
    if opt.holdout > 0 and N - n_tr < 10:
        raise LogError(f"{log.source}: holdout {opt.holdout} leaves only {N - n_tr} validation samples")
    step = max(1, n_tr // opt.max_rows)
    idx = np.arange(0, n_tr, step)
    dt = float(t[1] - t[0])
    corr = max(1.0, 1.0 / (2.0 * opt.cutoff_hz * dt) / step)
    if np.max(np.ptp(q[idx], axis=0)) < 1e-3:
        raise LogError(f"{log.source}: the joints do not move in the training part of the log (range < 1e-3 rad)")
    tree = model.tree
    W = stacked_regressor(tree, q[idx], dq[idx], ddq[idx])
    y = tau[idx].reshape(-1)
    X = _extra_columns(dq[idx], opt.coulomb_eps) if terms == "friction" else np.zeros((W.shape[0], 0))
    pi_nom = np.asarray(rbd.tree_params(tree), float)
    ind, Kd, dep = base_map(tree)
    nb = ind.size
    ne = X.shape[1]

    def wls(A, b):
        # Gautier's weighting: 1/σ_i per joint from a first ordinary fit
        x0 = np.linalg.lstsq(A, b, rcond=None)[0]
        r = (b - A @ x0).reshape(-1, n)
        sig = np.sqrt(np.sum(r ** 2, axis=0) / max(r.shape[0] - A.shape[1] / n, 1.0))
        sig = np.maximum(sig, 1e-9)
        wrow = np.tile(1.0 / sig, A.shape[0] // n)
        Aw, bw = A * wrow[:, None], b * wrow
        x, *_ = np.linalg.lstsq(Aw, bw, rcond=None)
        rw = bw - Aw @ x
        s2 = float(rw @ rw) / max(bw.size - A.shape[1], 1)
        # the filtered residuals are correlated over ~1/(2 f_c): count independent samples only
        cov = s2 * corr * np.linalg.pinv(Aw.T @ Aw)
        return x, np.sqrt(np.maximum(np.diag(cov), 0)), wrow, sig

    beta = beta_se = None
    payload = payload_se = None
    jt = {}
    if opt.mode == "payload":
        from ..robot.rbd import tree_with_point_mass

        tp = tree_with_point_mass(tree, model.tool_joint, 1.0, np.asarray(model.tool_point))
        phi = np.asarray(rbd.tree_params(tp), float) - pi_nom  # parameters of 1 kg at the tool point
        A = np.column_stack([W @ phi, X])
        x, se, _, _ = wls(A, y - W @ pi_nom)
        payload, payload_se = float(x[0]), float(se[0])
        if payload < 0:
            notes.append(f"payload estimate {payload:.4g} kg < 0 (no payload detectable); reported 0")
            payload = 0.0
        if payload_se > max(abs(payload), 1e-3) and payload_se > 0.05:
            notes.append(f"payload not identifiable from this log (standard error {payload_se:.3g} kg > estimate "
                         f"{payload:.3g} kg): reported as null, identified.toml keeps the nominal inertials")
            payload = float("nan")
        pi = pi_nom + (0.0 if not np.isfinite(payload) else payload) * phi
        e = x[1:]
        ese = se[1:]
        cond = float("nan")
    else:
        Wb = W[:, ind]
        A = np.column_stack([Wb, X])
        An = A / (np.linalg.norm(A, axis=0) + 1e-300)
        sv = np.linalg.svd(An, compute_uv=False)
        cond = float(sv[0] / max(sv[-1], 1e-300))
        if cond > 1e6:
            notes.append(f"the log excites the base parameters poorly (scaled condition number {cond:.3g}); "
                         "use `flexjoint excite rigid`; directions the data do not see come from the prior")
        x, se, wrow, sig = wls(A, y)
        beta, beta_se = x[:nb], se[:nb]
        bad = np.flatnonzero(beta_se > 10 * np.maximum(np.abs(beta), 1e-9))
        beta_fit = beta.copy()
        if bad.size:
            notes.append(f"base parameters {bad.tolist()} (0-based, of {nb}) are not identifiable from this log "
                         "(standard error > 10x value): reported as null; the consistent full parameters take "
                         "those directions from the prior (the nominal model)")
            beta = beta.copy()
            beta[bad] = np.nan
        # physically consistent full parameters: QR-reduce the weighted data term
        Aw = np.column_stack([W, X]) * wrow[:, None]
        yw = y * wrow
        Q, R = np.linalg.qr(Aw)
        c = Q.T @ yw
        sc = _scales(pi_nom, n)
        lam = 1.0 / opt.prior_rel

        def unpack(z):
            th = z[:10 * n]
            pi_ = np.concatenate([logchol_to_params(th[10 * b:10 * b + 10]) for b in range(n)])
            return pi_, z[10 * n:]

        def res(z):
            pi_, e_ = unpack(z)
            return np.concatenate([R @ np.concatenate([pi_, e_]) - c, lam * (pi_ - pi_nom) / sc])

        def jac(z):
            # dπ/dθ is block diagonal (10 x 10 per body): central differences per body
            D = np.zeros((10 * n, 10 * n))
            for b in range(n):
                th = z[10 * b:10 * b + 10]
                for j in range(10):
                    h = 1e-6 * max(1.0, abs(th[j]))
                    tp, tm = th.copy(), th.copy()
                    tp[j] += h
                    tm[j] -= h
                    D[10 * b:10 * b + 10, 10 * b + j] = (logchol_to_params(tp) - logchol_to_params(tm)) / (2 * h)
            top = np.column_stack([R[:, :10 * n] @ D, R[:, 10 * n:]])
            bot = np.column_stack([lam * D / sc[:, None], np.zeros((10 * n, ne))])
            return np.vstack([top, bot])

        # start: nominal full parameters, joint terms from the base fit
        th0 = np.concatenate([params_to_logchol(pi_nom[10 * b:10 * b + 10]) for b in range(n)])
        z0 = np.concatenate([th0, x[nb:]])
        sol = least_squares(res, z0, jac=jac, method="lm", max_nfev=400, xtol=1e-12, ftol=1e-12)
        pi, e = unpack(sol.x)
        # the joint terms' standard errors from the base fit
        ese = se[nb:]
    if ne:
        jt = {"f_c": e[0::3], "f_v": e[1::3], "offset": e[2::3],
              "f_c_se": ese[0::3], "f_v_se": ese[1::3], "offset_se": ese[2::3]}

    # validation on the held-out part (or the training part when holdout = 0)
    vs = va if opt.holdout > 0 else tr
    Wv = stacked_regressor(tree, q[vs], dq[vs], ddq[vs])
    Xv = _extra_columns(dq[vs], opt.coulomb_eps) if ne else np.zeros((Wv.shape[0], 0))
    meas = tau[vs]
    pred = (Wv @ pi + (Xv @ e if ne else 0.0)).reshape(-1, n)
    pred_nom = (Wv @ pi_nom).reshape(-1, n)
    val = {"nrmse_per_joint": _nrmse(pred, meas).tolist(),
           "nominal_nrmse_per_joint": _nrmse(pred_nom, meas).tolist(),
           "on": "held-out last %.0f %% of the log" % (100 * opt.holdout) if opt.holdout > 0
           else "training data (no --holdout given)",
           "samples": int(meas.shape[0]),
           "tau_rms_per_joint": np.sqrt(np.mean(meas ** 2, axis=0)).tolist()}
    if beta is not None:
        predb = (Wv[:, ind] @ beta_fit + (Xv @ x[nb:] if ne else 0.0)).reshape(-1, n)
        val["base_nrmse_per_joint"] = _nrmse(predb, meas).tolist()
    stepv = max(1, meas.shape[0] // 3000)
    traces = {"t": t[vs][::stepv].tolist(), "tau": meas[::stepv].T.tolist(), "identified": pred[::stepv].T.tolist(),
              "nominal": pred_nom[::stepv].T.tolist()}
    return RigidResult(mode=opt.mode, pi=pi, pi_nominal=pi_nom, base_columns=ind, beta=beta, beta_se=beta_se,
                       joint_terms=jt, payload_kg=payload, payload_se=payload_se, validation=val, notes=notes,
                       condition_number=cond, min_pseudo_eig=min_pseudo_eig(pi).tolist(), traces=traces)
