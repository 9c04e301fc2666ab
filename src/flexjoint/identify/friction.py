r"""Motor-side LuGre friction with the load term, identified from logs of elastic joints.

Per joint, from the motor equation (1) u = J θ̈ + τ + τ_f, the measured "motor torque minus
joint torque" y = u − τ is

    y = J θ̈ + σ₀ z + σ₁ ż + f_v θ̇,   ż = θ̇ − σ₀ |θ̇| z / h_z,
    h_z = f_c + (f_s − f_c) exp(−(θ̇/v_s)²) + f_l |τ|                 (SPEC §1, eqs. (5)–(6))

Symbols: ``y`` [Nm], ``J`` link-side motor inertia [kg m²], ``z`` bristle state [rad],
``f_c`` [Nm], ``f_l`` [-], ``f_v`` [Nm s/rad], ``sigma0`` [Nm/rad], ``sigma1`` [Nm s/rad],
``f_s`` [Nm], ``v_s`` [rad/s].

Method
------
1. θ, y and τ are low-passed by the same zero-phase filter; θ̇, θ̈ are central differences
   of the filtered θ (no lag between the signals).
2. *Static part* (starting values): on steady sliding samples (|θ̇| above ``v_slide`` and far
   enough from the last reversal for z to have settled), z = sign(θ̇) h_z/σ₀, ż ≈ 0 and
   y = J θ̈ + sign(θ̇)(f_c + f_l|τ|) + f_v θ̇ is *linear* in (J, f_c, f_l, f_v): robust (Huber)
   least squares. Columns that the log cannot separate (e.g. |τ| that does not vary, so f_l
   is collinear with f_c) are detected by the scaled regressor's singular values and reported
   as not identifiable (NaN), never fitted to noise.
3. *Dynamic part* (simulate and fit): the LuGre ODE is integrated along the measured θ̇, τ
   with the exact exponential step, and all parameters (σ₀, σ₁, the Stribeck f_s, v_s, and
   the static ones as refinements) are fitted to y over the whole log — presliding motions
   and velocity reversals carry σ₀, σ₁; slow steady segments carry f_s, v_s.
4. *Command delay*: a logged u is a zero-order-held command acting after its time stamp; the
   delay minimising the residual of all joints (first-pass parameters, −0.5…1 samples) shifts
   u for a second, warm-started fit (``u_delay``).
5. *Uncertainty*: a cluster-robust (block sandwich) covariance of the nonlinear fit, blocks of
   ``block_s`` seconds, because the filtered residuals are correlated in time. A parameter
   whose relative standard error exceeds ``max_rel_se`` is reported as NaN with the reason.

The robot file's J is used when ``fit_J=False``; by default J is identified as well (the
``paper`` scenario's plant has J = 1.1 × nominal: with the nominal J the error J θ̈ would go
into the friction estimates during accelerations).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.optimize import least_squares

from ..robot.friction import lugre_z_step_exact
from .logs import Log, LogError
from .signals import derivatives, lowpass

__all__ = ["FrictionOptions", "JointFriction", "FrictionResult", "identify_friction", "PARAMS"]

#: fitted parameters, in the order of the solver vector
PARAMS = ("J", "f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s")


@dataclass(frozen=True)
class FrictionOptions:
    """Settings of :func:`identify_friction`.

    Parameters
    ----------
    cutoff_hz : float
        Zero-phase low-pass of θ, u − τ and τ [Hz].
    v_slide : float
        Smallest |θ̇| of the steady sliding samples of the static fit [rad/s].
    settle : float
        Motor displacement after a reversal before a sample counts as steady [rad] (only for
        the linear static fit that gives the starting values; the final fit uses every sample).
    fit_J : bool
        Identify J (default) or use the robot file's.
    stribeck : bool
        Fit the Stribeck bump f_s, v_s (default) or keep f_s = f_c.
    block_s : float
        Block length of the cluster-robust covariance [s].
    max_rel_se : float
        A parameter with a larger relative standard error is reported as not identifiable.
    skip_s : float
        Initial part of each log not used in the cost (unknown initial bristle state) [s].
    u_delay : float or None
        Delay of the logged command u relative to θ and τ [s]. None (default) estimates it from
        the data: a command held by a zero-order hold acts half a hold period later than its time
        stamp (1/6 ms in a 3 kHz loop), which a log sees as a shift of u against θ̈; the delay
        minimising the residual of all joints over −0.5…1 samples is used for a second,
        warm-started fit. 0 switches this off.
    """

    cutoff_hz: float = 40.0
    v_slide: float = 0.1
    settle: float = 0.05
    fit_J: bool = True
    stribeck: bool = True
    block_s: float = 0.5
    max_rel_se: float = 0.3
    skip_s: float = 0.5
    u_delay: float | None = None


@dataclass
class JointFriction:
    """The identified friction of one joint.

    Attributes
    ----------
    values : dict[str, float]
        ``J f_c f_l f_v sigma0 sigma1 f_s v_s``; NaN where not identifiable.
    se : dict[str, float]
        Standard errors (cluster-robust), NaN where not available.
    notes : list of str
        Why a parameter is NaN or was fixed, and other remarks.
    rms_residual : float
        RMS of y − model over the fitted samples [Nm].
    rms_y : float
        RMS of y [Nm].
    n_samples : int
    curve : dict
        Binned steady-state data for the Stribeck plot: ``v`` [rad/s], ``tau_f`` [Nm], model.
    """

    values: dict
    se: dict
    notes: list = field(default_factory=list)
    rms_residual: float = float("nan")
    rms_y: float = float("nan")
    n_samples: int = 0
    curve: dict = field(default_factory=dict)
    residual_trace: dict = field(default_factory=dict)
    internal: dict = field(default_factory=dict, repr=False)


@dataclass
class FrictionResult:
    """Friction of every joint; :meth:`table` gives ``{"f_c": [per joint], ...}`` for JSON."""

    joints: list
    options: FrictionOptions
    u_delay_s: float = 0.0
    u_delay_cost: dict = field(default_factory=dict)

    def table(self, key="values") -> dict:
        """``{param: [per joint]}`` of ``values`` or ``se`` (NaN → None for JSON).

        Parameters
        ----------
        key : {"values", "se"}
            The identified values or their standard errors.
        """
        out = {}
        for p in PARAMS:
            vals = [getattr(j, key)[p] for j in self.joints]
            out[p] = [None if not np.isfinite(v) else float(v) for v in vals]
        return out


# --------------------------------------------------------------------------------------------
# model kernel
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _lugre_response(dtheta, ddtheta, tau_abs, T, p, out):
    """y = J θ̈ + σ₀ z + σ₁ ż + f_v θ̇ along measured θ̇, |τ| (z(0) = 0, exact z step).

    ``p = [J, f_c, f_l, f_v, σ₀, σ₁, f_s − f_c, v_s]``.
    """
    J, f_c, f_l, f_v, s0, s1, dfs, v_s = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    z = 0.0
    for k in range(dtheta.shape[0]):
        v = dtheta[k]
        x = v / v_s
        h = f_c + dfs * np.exp(-x * x) + f_l * tau_abs[k]
        psi = s0 * abs(v) / h
        zd = v - psi * z
        out[k] = J * ddtheta[k] + s0 * z + s1 * zd + f_v * v
        z = lugre_z_step_exact(z, v, psi, T)


@njit(cache=True)
def _since_reversal(theta, dtheta, v_min):
    """Motor displacement since the last reversal (sign change of θ̇ at |θ̇| > v_min) [rad]."""
    N = theta.shape[0]
    out = np.zeros(N)
    s = 0.0
    ref = theta[0]
    for k in range(N):
        v = dtheta[k]
        sg = 0.0
        if v > v_min:
            sg = 1.0
        elif v < -v_min:
            sg = -1.0
        if sg != 0.0 and sg != s:
            s = sg
            ref = theta[k]
        out[k] = abs(theta[k] - ref) if s != 0.0 else 0.0
    return out


# --------------------------------------------------------------------------------------------
# data preparation
# --------------------------------------------------------------------------------------------
@dataclass
class _Segment:
    T: float
    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    ddtheta: np.ndarray
    y: np.ndarray
    tau_abs: np.ndarray
    w: np.ndarray  # 1 = in the cost
    disp: np.ndarray


def _prepare(logs: list[Log], i: int, opt: FrictionOptions, delay: float = 0.0) -> list[_Segment]:
    segs = []
    for log in logs:
        lg = log.resampled()
        T = float(lg.t[1] - lg.t[0])
        th, dth, ddth = derivatives(lg.theta[:, i], T, opt.cutoff_hz, 2)
        u = lg.u[:, i] if delay == 0.0 else np.interp(lg.t - delay, lg.t, lg.u[:, i])
        y = lowpass(u - lg.tau[:, i], T, opt.cutoff_hz)
        ta = np.abs(lowpass(lg.tau[:, i], T, opt.cutoff_hz))
        w = (lg.t - lg.t[0] >= opt.skip_s).astype(float)
        # the filter's edge transients
        edge = int(round(2.0 / (opt.cutoff_hz * T)))
        w[-edge:] = 0.0
        segs.append(_Segment(T, lg.t, th, dth, ddth, y, ta, w, _since_reversal(th, dth, 0.2 * opt.v_slide)))
    return segs


def _huber_lstsq(X, y, iters=20, c=1.345):
    beta = np.linalg.lstsq(X, y, rcond=None)[0]
    w = np.ones(y.size)
    for _ in range(iters):
        r = y - X @ beta
        s = 1.4826 * np.median(np.abs(r - np.median(r))) + 1e-12
        a = np.abs(r) / (c * s)
        w = np.where(a <= 1.0, 1.0, 1.0 / np.maximum(a, 1e-12))
        sw = np.sqrt(w)
        nb = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]
        if np.allclose(nb, beta, rtol=1e-9, atol=1e-12):
            beta = nb
            break
        beta = nb
    return beta, w


def _static_fit(segs, J_fixed, opt, settle, notes):
    """Linear robust fit on steady sliding samples → dict of J, f_c, f_l, f_v and the mask info."""
    rows, ys = [], []
    for s in segs:
        m = (np.abs(s.dtheta) >= opt.v_slide) & (s.disp >= settle) & (s.w > 0)
        sg = np.sign(s.dtheta[m])
        X = np.column_stack([s.ddtheta[m], sg, sg * s.tau_abs[m], s.dtheta[m]])
        rows.append(X)
        ys.append(s.y[m])
    X = np.concatenate(rows) if rows else np.zeros((0, 4))
    y = np.concatenate(ys) if ys else np.zeros(0)
    names = ["J", "f_c", "f_l", "f_v"]
    if y.size < 100:
        raise LogError(f"too few steady sliding samples ({y.size}) with |dtheta| >= {opt.v_slide} rad/s: "
                       "the log needs constant-velocity segments (see `flexjoint excite friction`)")
    if not opt.fit_J:
        y = y - J_fixed * X[:, 0]
        X, names = X[:, 1:], names[1:]
    # identifiability of the columns: drop those the data cannot separate
    keep = list(range(X.shape[1]))
    while True:
        Xs = X[:, keep] / (np.linalg.norm(X[:, keep], axis=0) + 1e-300)
        sv, V = np.linalg.svd(Xs, full_matrices=False)[1:]
        if sv[-1] / sv[0] > 1e-3 or len(keep) == 1:
            break
        # of the columns in the near-null direction, drop the least fundamental one first
        load = np.abs(V[-1])
        involved = [keep[j] for j in range(len(keep)) if load[j] > 0.1 * load.max()]
        prio = {"f_l": 0, "J": 1, "f_v": 2, "f_c": 3}
        worst = min(involved, key=lambda j: prio[names[j]])
        notes.append(f"{names[worst]}: not identifiable from the steady sliding samples (its column is "
                     f"collinear with the others: scaled singular value ratio {sv[-1] / sv[0]:.1e}); "
                     "the log needs more variation" + (" of |tau| at constant velocity" if names[worst] == "f_l" else ""))
        keep.remove(worst)
    beta, _ = _huber_lstsq(X[:, keep], y)
    out = {k: float("nan") for k in names}
    for j, b in zip(keep, beta):
        out[names[j]] = float(b)
    if not opt.fit_J:
        out["J"] = float(J_fixed)
    return out, int(y.size)


#: internal solver coordinates: the Stribeck bump as df_s = f_s − f_c ≥ 0
_X = ("J", "f_c", "f_l", "f_v", "sigma0", "sigma1", "df_s", "v_s")
_LO = {"J": 1e-6, "f_c": 1e-6, "f_l": 0.0, "f_v": 0.0, "sigma0": 1e-3, "sigma1": 0.0, "df_s": 0.0, "v_s": 1e-3}
_HI = {"J": np.inf, "f_c": np.inf, "f_l": np.inf, "f_v": np.inf, "sigma0": np.inf, "sigma1": np.inf,
       "df_s": np.inf, "v_s": 1.0}


def _vector(d):
    return np.array([d[k] for k in _X], float)


def _residuals(p, segs, buf):
    r = []
    for s, b in zip(segs, buf):
        _lugre_response(s.dtheta, s.ddtheta, s.tau_abs, s.T, p, b)
        r.append((b - s.y)[s.w > 0])
    return np.concatenate(r)


def _solve(p0: dict, free: list, segs, buf, f_scale, max_nfev):
    """Huber least squares over the ``free`` coordinates, the others fixed at ``p0``."""
    idx = [_X.index(k) for k in free]
    scale = np.array([0.02 if k == "v_s" else max(abs(p0[k]), 1e-2 * max(abs(p0["f_c"]), 1e-3)) for k in free])
    base = _vector(p0)

    def full(xs):
        p = base.copy()
        p[idx] = xs * scale
        return p

    def fun(xs):
        return _residuals(full(xs), segs, buf)

    lo = np.array([_LO[k] for k in free]) / scale
    hi = np.array([_HI[k] for k in free]) / scale
    x0 = np.clip(base[idx] / scale, lo, hi)
    sol = least_squares(fun, x0, bounds=(lo, hi), loss="huber", f_scale=f_scale, max_nfev=max_nfev,
                        xtol=1e-10, ftol=1e-10, gtol=1e-10)
    return dict(zip(_X, full(sol.x).tolist())), sol.x, scale, fun


def _fit_joint(logs, i, J_robot, opt: FrictionOptions, delay: float = 0.0, init: dict | None = None) -> JointFriction:
    notes: list[str] = []
    segs = _prepare(logs, i, opt, delay)
    buf = [np.empty_like(s.y) for s in segs]
    st, n_static = _static_fit(segs, J_robot, opt, opt.settle, notes)
    static_unident = [k for k, v in st.items() if not np.isfinite(v)]
    # initial values; a non-identifiable static parameter is fixed at a neutral value (0 / robot J)
    p0 = {"J": st["J"] if np.isfinite(st["J"]) else J_robot,
          "f_c": max(st["f_c"], 1e-3) if np.isfinite(st["f_c"]) else 1.0,
          "f_l": max(st["f_l"], 0.0) if np.isfinite(st["f_l"]) else 0.0,
          "f_v": max(st["f_v"], 0.0) if np.isfinite(st["f_v"]) else 0.0,
          "sigma0": 1.0, "sigma1": 0.0, "df_s": 0.0, "v_s": 0.02}
    free = [k for k in _X if k not in static_unident]
    if not opt.fit_J:
        free.remove("J")
    if not opt.stribeck:
        free = [k for k in free if k not in ("df_s", "v_s")]

    def cost(p):
        return float(np.sum(_residuals(_vector(p), segs, buf) ** 2))

    if init is not None:  # warm start (second pass with the identified command delay)
        p0 = dict(init)
    # starting point of the dynamic fit: grid over σ₀ (σ₁ = 0.06 σ₀, Table I's ratio), then over
    # the Stribeck bump, then σ₀, σ₁, bump alone, then everything together
    if init is None:
        best = min(((cost(dict(p0, sigma0=s0, sigma1=0.06 * s0)), s0) for s0 in np.logspace(1, 5.5, 19)))
        p0.update(sigma0=best[1], sigma1=0.06 * best[1])
    if "df_s" in free and init is None:
        grid = [(cost(dict(p0, df_s=a * p0["f_c"], v_s=v)), a, v) for a in (0.0, 0.25, 0.5, 1.0)
                for v in (0.005, 0.01, 0.02, 0.05, 0.1)]
        c, a, v = min(grid)
        p0.update(df_s=a * p0["f_c"], v_s=v)
    r0 = _residuals(_vector(p0), segs, buf)
    f_scale = max(3.0 * 1.4826 * float(np.median(np.abs(r0 - np.median(r0)))), 1e-6)
    dyn = [k for k in ("sigma0", "sigma1", "df_s", "v_s") if k in free]
    if init is None:
        p0, *_ = _solve(p0, dyn, segs, buf, f_scale, 60)
    r0 = _residuals(_vector(p0), segs, buf)
    f_scale = max(3.0 * 1.4826 * float(np.median(np.abs(r0 - np.median(r0)))), 1e-6)
    vals, xs, scale, fun = _solve(p0, free, segs, buf, f_scale, 100)
    p = _vector(vals)
    internal = dict(vals)
    # cluster-robust covariance (blocks of block_s seconds) at the solution, Huber weights
    r = fun(xs)
    rho_w = np.where(np.abs(r) <= f_scale, 1.0, f_scale / np.maximum(np.abs(r), 1e-300))
    Jraw = _num_jac(fun, xs)
    A = (Jraw * rho_w[:, None]).T @ Jraw
    Bm = np.zeros_like(A)
    off = 0
    for s in segs:
        nk = int(np.sum(s.w > 0))
        L = max(1, int(round(opt.block_s / s.T)))
        for b0 in range(0, nk, L):
            sl = slice(off + b0, off + min(nk, b0 + L))
            g = (Jraw[sl] * (rho_w[sl] * r[sl])[:, None]).sum(axis=0)
            Bm += np.outer(g, g)
        off += nk
    cov = np.full((len(_X), len(_X)), np.nan)
    Ai = np.linalg.pinv(A, rcond=1e-12)
    cf = Ai @ Bm @ Ai * np.outer(scale, scale)
    ii = [_X.index(k) for k in free]
    cov[np.ix_(ii, ii)] = cf
    se = {k: float(np.sqrt(max(cov[_X.index(k), _X.index(k)], 0.0))) if k in free else float("nan") for k in _X}
    # report f_s = f_c + df_s with its standard error
    out = {k: vals[k] for k in PARAMS if k != "f_s"}
    out["f_s"] = vals["f_c"] + vals["df_s"]
    se_out = {k: se[k] for k in PARAMS if k != "f_s"}
    jc, jd = _X.index("f_c"), _X.index("df_s")
    se_out["f_s"] = float(np.sqrt(max(cov[jc, jc] + cov[jd, jd] + 2 * cov[jc, jd], 0.0))) \
        if "df_s" in free else se["f_c"]
    # identifiability verdicts
    tau_max = max(float(np.max(np.concatenate([s.tau_abs for s in segs]))), 1e-9)
    for k in [k for k in free if k in PARAMS and k not in ("v_s",)]:
        v = out[k]
        rel = se_out[k] / abs(v) if v != 0 else np.inf
        if not np.isfinite(se_out[k]) or rel > opt.max_rel_se:
            if k == "f_l" and se_out[k] * tau_max < 0.05 * out["f_c"]:
                continue  # f_l ≈ 0 with a small absolute effect: a real zero, not an unknown
            notes.append(f"{k}: not identifiable from this log (relative standard error {rel:.2g} > "
                         f"{opt.max_rel_se:g})")
            out[k] = float("nan")
    for k in static_unident:
        out[k] = float("nan")
    if "df_s" in free:
        d, sd = vals["df_s"], se["df_s"]
        if not (d > 3.0 * sd) or not (se["v_s"] < opt.max_rel_se * vals["v_s"]):
            vmin = min(float(np.min(np.abs(s.dtheta[(s.disp >= opt.settle)]), initial=np.inf)) for s in segs)
            notes.append(f"f_s, v_s: no Stribeck effect identifiable (f_s − f_c = {d:.3g} ± {sd:.2g} Nm, "
                         f"v_s = {vals['v_s']:.3g} ± {se['v_s']:.2g} rad/s); f_s reported = f_c, v_s not "
                         "identifiable" + (" (the log has no steady motion below a few v_s)" if vmin > 0.05 else ""))
            out["f_s"], se_out["f_s"] = out["f_c"], se_out["f_c"]
            out["v_s"], se_out["v_s"] = float("nan"), float("nan")
    else:
        out["f_s"], out["v_s"] = out["f_c"], float("nan")
        notes.append("Stribeck fit switched off: f_s = f_c")
    if not opt.fit_J:
        notes.append(f"J fixed at the robot file's {J_robot:g} kg m^2")
        se_out["J"] = float("nan")
    res_all = _residuals(p, segs, buf)
    y_all = np.concatenate([s.y[s.w > 0] for s in segs])
    curve = _stribeck_curve(segs, p, opt)
    s0 = segs[0]
    _lugre_response(s0.dtheta, s0.ddtheta, s0.tau_abs, s0.T, p, buf[0])
    step = max(1, s0.t.size // 4000)
    trace = {"t": s0.t[::step].tolist(), "y": s0.y[::step].tolist(), "model": buf[0][::step].tolist()}
    return JointFriction(values=out, se=se_out, notes=notes, rms_residual=float(np.sqrt(np.mean(res_all ** 2))),
                         rms_y=float(np.sqrt(np.mean(y_all ** 2))), n_samples=int(y_all.size), curve=curve,
                         residual_trace=trace, internal=internal)


def _num_jac(fun, x, rel=1e-6):
    f0 = fun(x)
    Jm = np.empty((f0.size, x.size))
    for j in range(x.size):
        h = rel * max(abs(x[j]), 1.0)
        xp = x.copy()
        xp[j] += h
        xm = x.copy()
        xm[j] -= h
        Jm[:, j] = (fun(xp) - fun(xm)) / (2 * h)
    return Jm


def _stribeck_curve(segs, p, opt):
    """Steady-state friction τ_f = y − J θ̈ binned over |θ̇| per direction, with the model curve."""
    J, f_c, f_l, f_v, s0, s1, dfs, v_s = p
    f_s = f_c + dfs
    v_all, tf_all, ta_all = [], [], []
    for s in segs:
        zss = (f_s if np.isfinite(f_s) else f_c) / max(s0, 1e-9)
        m = (s.disp >= 7 * zss) & (s.w > 0) & (np.abs(s.ddtheta) < 0.2 * np.maximum(np.abs(s.dtheta), 0.05) * 10)
        v_all.append(s.dtheta[m])
        tf_all.append(s.y[m] - J * s.ddtheta[m])
        ta_all.append(s.tau_abs[m])
    v = np.concatenate(v_all)
    tf = np.concatenate(tf_all)
    ta = np.concatenate(ta_all)
    edges = np.logspace(-3, 1, 41)
    out = {"v": [], "tau_f": [], "tau_f_std": [], "tau_abs": []}
    for sgn in (1.0, -1.0):
        for a, b in zip(edges[:-1], edges[1:]):
            m = (sgn * v >= a) & (sgn * v < b)
            if m.sum() < 20:
                continue
            out["v"].append(float(np.mean(v[m])))
            out["tau_f"].append(float(np.median(tf[m])))
            out["tau_f_std"].append(float(np.std(tf[m])))
            out["tau_abs"].append(float(np.mean(ta[m])))
    vm = np.array(out["v"])
    tam = np.array(out["tau_abs"])
    fs = f_s if np.isfinite(f_s) else f_c
    vs = v_s if np.isfinite(v_s) else 1.0
    h = f_c + (fs - f_c) * np.exp(-(vm / vs) ** 2) + (f_l if np.isfinite(f_l) else 0.0) * tam
    out["model"] = (np.sign(vm) * h + (f_v if np.isfinite(f_v) else 0.0) * vm).tolist()
    return out


def identify_friction(logs, J, opt: FrictionOptions | None = None, joints=None, progress=None) -> FrictionResult:
    """Identify LuGre friction (with the load term) of every joint from one or more logs.

    Parameters
    ----------
    logs : Log or list of Log
        Logs with ``theta`` and ``u`` (elastic joints). Each is resampled to a uniform step.
    J : array_like (n,)
        The robot file's link-side motor inertias [kg m²] (initial value, or fixed with
        ``fit_J=False``).
    opt : FrictionOptions, optional
    joints : iterable of int, optional
        0-based joints to identify (default all).
    progress : callable(i, n), optional
        Called after each joint.

    Returns
    -------
    FrictionResult

    Raises
    ------
    LogError
        A log without motor columns, or without steady sliding segments.
    """
    opt = opt or FrictionOptions()
    if isinstance(logs, Log):
        logs = [logs]
    for lg in logs:
        if not lg.has_motor:
            raise LogError(f"{lg.source}: friction identification needs the motor side: columns 'theta1'.. and "
                           "'u1'.. are missing (a rigid-joint log has no motor-side friction to identify)")
    n = logs[0].n
    J = np.broadcast_to(np.asarray(J, float), (n,))
    joints = range(n) if joints is None else joints
    joints = list(joints)
    delay0 = 0.0 if opt.u_delay is None else float(opt.u_delay)
    out = []
    for k, i in enumerate(joints):
        try:
            out.append(_fit_joint(logs, i, float(J[i]), opt, delay0))
        except LogError as e:
            raise LogError(f"joint {i + 1}: {e}") from None
        if progress is not None:
            progress(k + 1, len(joints))
    if opt.u_delay is not None:
        return FrictionResult(out, opt, delay0)
    # command delay: the residual of every joint (parameters of the first pass) over a grid
    T = float(np.median(np.diff(logs[0].t)))
    grid = np.arange(-0.5, 1.0001, 0.05) * T
    costs = np.zeros(grid.size)
    for j, i in zip(out, joints):
        p = _vector(j.internal)
        for g, d in enumerate(grid):
            segs = _prepare(logs, i, opt, float(d))
            buf = [np.empty_like(s.y) for s in segs]
            costs[g] += float(np.sum(_residuals(p, segs, buf) ** 2))
    g = int(np.argmin(costs))
    d = float(grid[g])
    if 0 < g < grid.size - 1:  # parabola through the minimum and its neighbours
        c0, c1, c2 = costs[g - 1], costs[g], costs[g + 1]
        den = c0 - 2 * c1 + c2
        if den > 0:
            d += 0.5 * (c0 - c2) / den * (grid[1] - grid[0])
    info = {"delay_s": grid.tolist(), "cost": costs.tolist()}
    if abs(d) < 0.02 * T:
        return FrictionResult(out, opt, 0.0, info)
    out2 = []
    for k, (j, i) in enumerate(zip(out, joints)):
        out2.append(_fit_joint(logs, i, float(J[i]), opt, d, init=j.internal))
        out2[-1].notes.append(f"command u shifted by the identified delay {1e3 * d:.3f} ms (residual minimum)")
    return FrictionResult(out2, opt, d, info)
