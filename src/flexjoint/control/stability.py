r"""Stability of Controller 3 as it runs: the extended, sampled-data linearisation.

:func:`flexjoint.control.gains.closed_loop_matrix` is the continuous 5n-state loop of the
paper's proof (exact model, exact derivatives, friction exactly compensated). What a robot
runs differs, and :func:`sampled_loop` models those differences, as the code implements them:

* the plant over one period T with the command held (zero-order hold), discretised exactly
  (matrix exponential of the continuous linear plant, states δθ, δθ̇, δq, δq̇, δz per joint);
* the plant's LuGre friction (5)–(6) linearised about a steady motion with constant motor
  velocity θ̇₀ (z at its steady state sign(θ̇₀)h_z/σ₀, so Ψ = σ₀|θ̇₀|/h_z is a constant), or
  about rest (θ̇₀ = 0, z = 0: the pre-sliding spring σ₀ with damping σ₁ + f_v);
* the sensors of :mod:`flexjoint.sim.sensors`: a transport delay of d samples, backward
  differences followed by the matched-pole first-order low-pass (200/100 Hz in ``paper``),
  or exact derivatives;
* the controller's discrete updates: φ̂ ← φ̂ + T ŝ_θ, the exact-exponential observer steps
  ẑ ← e^{−ΨT}ẑ + (1 − e^{−ΨT})v/Ψ with Ψ, v held (Ψ itself varies with the measured — or,
  ``psi_source="desired"``, the desired — velocity and torque: that term is linearised too),
  the injection j₁ into ẑ₁ in each form of :class:`~flexjoint.control.AdaptiveController`
  (``z1_observer``: corrected Ψŝ_θ, paper ŝ_θ, scaled (Ψ/κ)ŝ_θ; optional low-pass), τ̂_f (37)
  and the law (34), with the controller's *nominal* model (M̂, ĝ) and the plant's *true* one.

Adaptation is frozen (the estimates are constants, at their initial values): the natural first
model — the update laws are slow (Table III) next to the loop dynamics analysed here, and the
check against simulation uses ``adaptation=False``. A bound on the injection
(``injection_bound``) is invisible to a linearisation (it acts only on large signals); the
small-signal loop is that of the unbounded form. Neglected (second order at the speeds of the
paper's trajectories): C(q, q̇₀) terms and the variation of M(q) and g(q) along the motion;
gravity's stiffness ∂g/∂q at q₀ is kept (plant and controller model). Encoder quantisation and
torque noise do not enter a linear model.

The loop is a linear map ``X_{k+1} = A X_k`` of the sample-k state (:attr:`SampledLoop.blocks`
names its blocks of n); it is stable iff the spectral radius ρ(A) < 1. A neutral mode at
exactly 1 exists at rest whenever the plant and the observer both integrate θ̇ (the friction
offset ẑ − z is an equilibrium set); :attr:`SampledLoop.rho` therefore ignores eigenvalues
within ``neutral_tol`` of 1 on the real axis and :attr:`SampledLoop.neutral` reports them.

Lyapunov arguments of the candidate ẑ₁ forms (SPEC §4; V_a holds ½z̃₁ᵀKA⁻¹Φ₁W z̃₁):

* corrected, j₁ = Ψŝ_θ (W = 1 s⁻¹): V̇ exactly (50). But W carries a time unit: the
  injection's size depends on measuring time in seconds.
* scaled, j₁ = (Ψ/κ)ŝ_θ (W = κ, any constant κ > 0 [1/s]): V̇ exactly (50) again, and V_a has
  energy units. κ sets the injected velocity gain Φ₁Ψ/κ; the corrected form is κ = 1.
* paper, j₁ = ŝ_θ (W = Ψ): the cross terms cancel, but ½z̃₁ᵀKA⁻¹Φ₁Ψ̇z̃₁ is left, sign
  indefinite (no proof unless Ψ̇ is bounded and small against Ψ²).
* low-passed or bounded injection: the cancellation is lost by the filter's lag or while
  clipped (a residual z̃₁ᵀKA⁻¹Φ₁(j₁ − Ψŝ_θ)); no proof.
* ``psi_source="desired"``: the observer's Ψ_d ≠ the plant's Ψ leaves (Ψ − Ψ_d)z in z̃̇, a
  perturbation bounded by |θ̇ − θ̂̇_d| (|z| ≤ h_z/σ₀): at best ultimate boundedness with gain
  conditions (as Sadegh–Horowitz desired compensation). ``observer_velocity="desired"`` adds
  θ̂̇_d − θ̇ = ê̇_θ to z̃̇ (same kind of perturbation, linear in the error; local argument only).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.linalg import expm

from ..robot.friction import lugre_hz, lugre_psi
from ..robot.sensing import SensorConfig, lowpass_alpha
from ..trajectory import CallableTrajectory

__all__ = ["SampledLoop", "sampled_loop", "find_boundary", "constant_velocity_trajectory", "PLANT_BLOCKS"]

#: Plant state blocks (deviations, each of n).
PLANT_BLOCKS = ("theta", "dtheta", "q", "dq", "z")


@dataclass(frozen=True, eq=False)
class SampledLoop:
    """The linear sampled-data closed loop ``X_{k+1} = A X_k`` of :func:`sampled_loop`.

    Attributes
    ----------
    A : ndarray (N, N)
        One-sample map of the deviation state.
    blocks : tuple of str
        Names of the N/n blocks of n in X (plant, sensor delay line and filters, controller).
    poles : ndarray of complex (N,)
        Eigenvalues of A (discrete poles), sorted by modulus, largest first.
    rho : float
        Spectral radius without the neutral modes (stable iff < 1).
    neutral : ndarray of complex
        Eigenvalues within ``neutral_tol`` of 1 that ``rho`` ignores (see module docstring).
    T : float
        Sample period [s].
    psi_plant, psi_ctrl : ndarray (n,)
        Ψ of the plant's and of the controller's friction model at the operating point [1/s].
    info : dict
        Operating point and options the loop was built with.
    """

    A: np.ndarray
    blocks: tuple
    poles: np.ndarray
    rho: float
    neutral: np.ndarray
    T: float
    psi_plant: np.ndarray
    psi_ctrl: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def stable(self) -> bool:
        """ρ < 1."""
        return bool(self.rho < 1.0)

    @property
    def margin(self) -> float:
        """Stability margin as a decay rate [1/s]: −ln(ρ)/T (> 0 stable; the slowest mode's rate)."""
        return float(-np.log(self.rho) / self.T) if self.rho > 0 else float("inf")

    def continuous_poles(self) -> np.ndarray:
        """ln(poles)/T [rad/s]: equivalent continuous poles (principal branch)."""
        p = self.poles[np.abs(self.poles) > 0]
        return np.log(p.astype(complex)) / self.T

    def joint_participation(self) -> np.ndarray:
        """(N, n) share of each joint in each mode of ``poles`` (|eigenvector|² summed over a
        joint's states, each block scaled to unit norm first so that units do not dominate)."""
        lam, V = np.linalg.eig(self.A)
        n = self.psi_plant.size
        Vb = np.abs(V).reshape(-1, n, V.shape[1])
        Vb = Vb / np.maximum(np.linalg.norm(Vb, axis=1, keepdims=True), 1e-300)
        p = (Vb ** 2).reshape(-1, V.shape[1])
        p = p / p.sum(axis=0, keepdims=True)
        n = self.psi_plant.size
        joint = p.reshape(-1, n, p.shape[1]).sum(axis=0)
        order = np.argsort(-np.abs(lam), kind="stable")
        return joint[:, order].T


def _zstep_partials(z, v, psi, T):
    """∂/∂(z, v, Ψ) of the exact step F = e^{−ΨT}z + (1 − e^{−ΨT})v/Ψ (friction.lugre_z_step_exact)."""
    x = psi * T
    if x < 1e-8:
        return 1.0 - x, T * (1.0 - 0.5 * x), -T * z - 0.5 * T * T * v
    e = np.exp(-x)
    return e, (1.0 - e) / psi, -T * e * z + T * e * v / psi - (1.0 - e) * v / psi**2


def _psi_partials(fp, i, v, tau):
    """Ψ and ∂Ψ/∂θ̇, ∂Ψ/∂τ of the friction model ``fp`` at (v, τ); zero derivatives at rest."""
    psi = float(lugre_psi(fp, i, v, tau))
    if v == 0.0:
        return psi, 0.0, 0.0  # Ψ = σ₀|θ̇|/h multiplies ẑ = 0 at rest: no first-order effect
    hv = 1e-7 * max(abs(v), 1e-3)
    ht = 1e-6 * max(abs(tau), 1.0)
    dv = (lugre_psi(fp, i, v + hv, tau) - lugre_psi(fp, i, v - hv, tau)) / (2 * hv)
    dt = (lugre_psi(fp, i, v, tau + ht) - lugre_psi(fp, i, v, tau - ht)) / (2 * ht)
    return psi, float(dv), float(dt)


def _plant_friction_partials(fp, i, v, tau):
    """z_ss and ∂ż/∂(z, θ̇, τ) of the plant's LuGre (6) at steady motion v (or rest)."""
    h = float(lugre_hz(fp, i, v, tau))
    s0 = fp[3, i]
    if v == 0.0:
        return 0.0, 0.0, 1.0, 0.0
    zss = np.sign(v) * h / s0

    def zd(z, vv, tt):
        return vv - s0 * abs(vv) / lugre_hz(fp, i, vv, tt) * z

    hv = 1e-7 * max(abs(v), 1e-3)
    ht = 1e-6 * max(abs(tau), 1.0)
    fz = -s0 * abs(v) / h
    fv = (zd(zss, v + hv, tau) - zd(zss, v - hv, tau)) / (2 * hv)
    ft = (zd(zss, v, tau + ht) - zd(zss, v, tau - ht)) / (2 * ht)
    return zss, fz, fv, ft


def _gravity_stiffness(model, q0):
    """G = ∂g/∂q at q0 [Nm/rad] by central differences of the model's g."""
    n = model.n
    G = np.zeros((n, n))
    h = 1e-6
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = h
        G[:, j] = (np.asarray(model.g(q0 + dq)) - np.asarray(model.g(q0 - dq))) / (2 * h)
    return G


def sampled_loop(controller, plant_model, *, dtheta0=0.0, q0=None, tau0=None,
                 sensors: SensorConfig | None = None, delay_samples: int | None = None,
                 compensation: int | None = None, dob_cutoff_hz: float | None = None,
                 neutral_tol: float = 1e-7) -> SampledLoop:
    """Build the linear sampled-data closed loop of an adaptive controller (module docstring).

    Parameters
    ----------
    controller : AdaptiveController
        The controller as constructed (gains, rate, friction model, observer options and its
        initial estimates, which stay frozen). Supports ``integrator`` "s_theta" and "e_theta",
        ``eps = inf``; ``injection_bound`` is ignored (small signals).
    plant_model : RobotModel
        The true robot (e.g. ``scenario.plant_model(nominal)``).
    dtheta0 : float or array_like (n,)
        Motor velocity of the steady motion [rad/s] (0 = about rest).
    q0 : array_like (n,), optional
        Posture (default: the plant's ``q_home``); M, ∂g/∂q are evaluated there.
    tau0 : array_like (n,), optional
        Joint-torque level at which h_z = f_c + f_l|τ| is evaluated [Nm] (default g(q0) of the plant).
    sensors : SensorConfig, optional
        Filters and delay (default: ``SensorConfig()`` = the paper's 200/100 Hz filters, no delay).
    delay_samples : int, optional
        Overrides ``sensors.delay_samples``.
    compensation : int, optional
        Delay [samples] the controller's predictor (:mod:`flexjoint.control.delay`) compensates
        (default: the controller's option ``delay_samples``; 0 = none). It may differ from the
        sensors' true delay (mismatch).
    dob_cutoff_hz : float, optional
        Cut-off of the predictor's disturbance estimate (default :data:`delay.DOB_CUTOFF_HZ`, as
        the controllers; 0 = off).
    neutral_tol : float
        Eigenvalues with |λ − 1| below this are neutral (not counted in ``rho``).

    Returns
    -------
    SampledLoop
    """
    c = controller
    if getattr(c, "name", "") != "adaptive":
        raise TypeError(f"sampled_loop needs an AdaptiveController, got {type(c).__name__}")
    if np.isfinite(c.eps):
        raise ValueError("sampled_loop supports eps = inf (S(φ) = φ) only")
    nom = c.model
    n = nom.n
    T = c.T
    sensors = SensorConfig() if sensors is None else sensors
    d = int(sensors.delay_samples if delay_samples is None else delay_samples)
    if d < 0:
        raise ValueError(f"delay_samples must be >= 0, got {d}")
    dc = int(getattr(c, "delay_samples", 0) if compensation is None else compensation)
    if dc < 0:
        raise ValueError(f"compensation must be >= 0, got {dc}")
    if dc > 0:
        from .delay import DOB_CUTOFF_HZ, dob_beta, dob_update, predict_joint

        beta_p = dob_beta(DOB_CUTOFF_HZ if dob_cutoff_hz is None else dob_cutoff_hz, T)
        Jn = np.asarray(nom.J, float)
        om_p = np.sqrt(np.asarray(nom.K, float) / Jn)
        cs_p, sn_p = np.cos(om_p * T), np.sin(om_p * T)
    exact = sensors.derivatives == "exact"
    a_th = lowpass_alpha(sensors.dtheta_cutoff_hz, T)
    a_tau = lowpass_alpha(sensors.dtau_cutoff_hz, T)
    q0 = np.asarray(plant_model.q_home if q0 is None else q0, float)
    v0 = np.broadcast_to(np.asarray(dtheta0, float), (n,)).copy()
    tau0 = np.asarray(plant_model.g(q0) if tau0 is None else tau0, float) * np.ones(n)

    # --- controller constants (nominal model, frozen estimates) ---
    g = c.gains
    Kc = np.asarray(nom.K, float)
    L = g.lam
    Mh = np.asarray(nom.M(q0), float)
    Mhi = np.linalg.inv(Mh)
    Gh = _gravity_stiffness(nom, q0)
    est = c.initial_estimates()
    Jh, P0, P1, P2 = est["J_hat"], est["Phi0_hat"], est["Phi1_hat"], est["Phi2_hat"]
    fric = c.friction_compensation
    iota = c.friction_injection
    zform = c.z1_observer
    kappa = c.z1_kappa
    a_inj = 0.0 if c.injection_cutoff_hz is None else 1.0 - np.exp(-2.0 * np.pi * c.injection_cutoff_hz * T)
    desired = c.psi_source == "desired"
    obs_desired = c.observer_velocity == "desired"
    e_int = c.integrator == "e_theta"
    fpc = c.fp
    psic = np.zeros(n)
    psi_v = np.zeros(n)
    psi_t = np.zeros(n)
    zc = np.zeros(n)
    Fz = np.zeros(n)
    Fv = np.zeros(n)
    Fp = np.zeros(n)
    for i in range(n):
        # controller's Ψ at the operating point: measured (θ̇₀, τ₀) or desired (θ̂̇_d = θ̇₀, τ̂_d = τ₀)
        psic[i], psi_v[i], psi_t[i] = _psi_partials(fpc, i, v0[i], tau0[i])
        zc[i] = v0[i] / psic[i] if psic[i] > 0 else 0.0
        Fz[i], Fv[i], Fp[i] = _zstep_partials(zc[i], v0[i], psic[i], T)
    if zform == "corrected":
        jgain = psic.copy()
    elif zform == "paper":
        jgain = np.ones(n)
    else:
        jgain = psic / kappa

    # --- plant: continuous linear deviation dynamics, exact ZOH discretisation ---
    Kp = np.asarray(plant_model.K, float)
    Jp = np.asarray(plant_model.J, float)
    Mp = np.asarray(plant_model.M(q0), float)
    Mpi = np.linalg.inv(Mp)
    Gp = _gravity_stiffness(plant_model, q0)
    fpp = plant_model.friction.packed()
    psip = np.zeros(n)
    Ac = np.zeros((5 * n, 5 * n))
    Bc = np.zeros((5 * n, n))
    I = np.arange(n)
    TH, DTH, Q, DQ, Z = (k * n + I for k in range(5))
    for i in range(n):
        zss, fz, fv, ft = _plant_friction_partials(fpp, i, v0[i], tau0[i])
        psip[i] = -fz
        s0, s1, fvis = fpp[3, i], fpp[4, i], fpp[2, i]
        k = Kp[i]
        # ż = fz z + fv θ̇ + ft τ,  τ = k(θ − q)
        zrow = np.zeros(5 * n)
        zrow[Z[i]] = fz
        zrow[DTH[i]] = fv
        zrow[TH[i]] += ft * k
        zrow[Q[i]] -= ft * k
        Ac[Z[i]] = zrow
        # J θ̈ = u − τ − (σ₀ z + σ₁ ż + f_v θ̇)
        r = -s1 * zrow
        r[Z[i]] -= s0
        r[DTH[i]] -= fvis
        r[TH[i]] -= k
        r[Q[i]] += k
        Ac[DTH[i]] = r / Jp[i]
        Bc[DTH[i], i] = 1.0 / Jp[i]
        Ac[TH[i], DTH[i]] = 1.0
        Ac[Q[i], DQ[i]] = 1.0
    # M q̈ = τ − G q
    Ac[np.ix_(DQ, TH)] = Mpi @ np.diag(Kp)
    Ac[np.ix_(DQ, Q)] = -Mpi @ (np.diag(Kp) + Gp)
    E = expm(np.block([[Ac, Bc], [np.zeros((n, 5 * n)), np.zeros((n, n))]]) * T)
    Phi, Gam = E[:5 * n, :5 * n], E[:5 * n, 5 * n:]

    blocks = list(PLANT_BLOCKS)
    for j in range(1, d + 1):
        blocks += [f"ring{j}_theta", f"ring{j}_tau", f"ring{j}_dtheta", f"ring{j}_dtau"]
    blocks += ["prev_theta_m", "prev_tau_m", "dtheta_f", "dtau_f", "phi", "z0_hat", "z1_hat", "inj_lp", "e_prev"]
    if dc > 0:  # predictor: drive j = u − τ̂_f of sample k − j; previous delayed τ, θ̇; F̂
        blocks += [f"drive{j}" for j in range(1, dc + 2)] + ["pred_tau_prev", "pred_dth_prev", "pred_F"]
    idx = {b: k for k, b in enumerate(blocks)}
    N = len(blocks) * n

    def blk(X, name):
        k = idx[name]
        return X[k * n:(k + 1) * n]

    def step(X):
        Y = np.zeros(N)
        th, dth, q, dq = blk(X, "theta"), blk(X, "dtheta"), blk(X, "q"), blk(X, "dq")
        raw = [th, Kp * (th - q), dth, Kp * (dth - dq)]
        if d > 0:
            dl = [blk(X, f"ring{d}_{s}") for s in ("theta", "tau", "dtheta", "dtau")]
            for s, v in zip(("theta", "tau", "dtheta", "dtau"), raw):
                blk(Y, f"ring1_{s}")[:] = v
            for j in range(2, d + 1):
                for s in ("theta", "tau", "dtheta", "dtau"):
                    blk(Y, f"ring{j}_{s}")[:] = blk(X, f"ring{j - 1}_{s}")
        else:
            dl = raw
        th_m, tau_m = dl[0], dl[1]
        if exact:
            dth_m, dtau_m = dl[2], dl[3]
        else:
            dth_m = blk(X, "dtheta_f") + a_th * ((th_m - blk(X, "prev_theta_m")) / T - blk(X, "dtheta_f"))
            dtau_m = blk(X, "dtau_f") + a_tau * ((tau_m - blk(X, "prev_tau_m")) / T - blk(X, "dtau_f"))
            blk(Y, "dtheta_f")[:] = dth_m
            blk(Y, "dtau_f")[:] = dtau_m
        blk(Y, "prev_theta_m")[:] = th_m
        blk(Y, "prev_tau_m")[:] = tau_m
        if dc > 0:
            # the controller's predictor (delay.py), linear about the operating point (q̈_d = 0)
            hist = np.array([blk(X, f"drive{j}") for j in range(dc, 0, -1)])
            Fh = np.array([dob_update(blk(X, "pred_F")[i], blk(X, f"drive{dc + 1}")[i], blk(X, "pred_tau_prev")[i],
                                      blk(X, "pred_dth_prev")[i], dth_m[i], Jn[i], T, beta_p) for i in range(n)])
            blk(Y, "pred_F")[:] = Fh
            blk(Y, "pred_tau_prev")[:] = tau_m
            blk(Y, "pred_dth_prev")[:] = dth_m
            pr = np.array([predict_joint(th_m[i], tau_m[i], dth_m[i], dtau_m[i], 0.0, hist, i, dc, Jn[i],
                                         Kc[i], cs_p[i], sn_p[i], om_p[i], T, Fh[i]) for i in range(n)]).T
            th_m, tau_m, dth_m, dtau_m = pr[0], pr[1], pr[2], pr[3]
        # link signals from the measurements and the nominal model (SPEC §3 steps 1–4)
        qm = th_m - tau_m / Kc
        dqm = dth_m - dtau_m / Kc
        ddqm = Mhi @ (tau_m - Gh @ qm)
        d3qm = Mhi @ (dtau_m - Gh @ dqm)
        e0, e1, e2, e3 = -qm, -dqm, -ddqm, -d3qm
        s0, s1, s2 = e1 + L * e0, e2 + L * e1, e3 + L * e2
        td0 = Mh @ (L * e1) + Gh @ qm + g.k_q * s0
        td1 = Mh @ (L * e2) + Gh @ dqm + g.k_q * s1
        td2 = Mh @ (L * e3) + Gh @ ddqm + g.k_q * s2
        thd0, thd1, thd2 = td0 / Kc, td1 / Kc, td2 / Kc
        eth = thd0 - th_m
        deth = thd1 - dth_m
        sth = deth + L * eth
        dvth = thd2 + L * deth
        etau = td0 - tau_m
        detau = td1 - dtau_m
        if e_int:
            phi = blk(X, "phi") + (eth - blk(X, "e_prev")) + T * L * eth
            blk(Y, "e_prev")[:] = eth
        else:
            phi = blk(X, "phi") + T * sth
        blk(Y, "phi")[:] = phi
        tf = np.zeros(n)
        if fric:
            dpsi = psi_v * thd1 + psi_t * td0 if desired else psi_v * dth_m + psi_t * tau_m
            vel = thd1 if obs_desired else dth_m
            si = iota * sth
            z0 = Fz * blk(X, "z0_hat") + Fv * (vel + si) + Fp * dpsi
            j1 = jgain * si
            if a_inj > 0.0:
                j1 = blk(X, "inj_lp") + a_inj * (j1 - blk(X, "inj_lp"))
                blk(Y, "inj_lp")[:] = j1
            z1 = Fz * blk(X, "z1_hat") + Fv * (vel - j1) + Fp * dpsi
            blk(Y, "z0_hat")[:] = z0
            blk(Y, "z1_hat")[:] = z1
            tf = P0 * z0 - P1 * (psic * z1 + zc * dpsi) + P2 * (vel + si)
        u = (Jh * dvth + g.k_I * phi + g.k_P * eth + g.k_D * deth + g.k_T / Kc * etau
             + g.k_S / Kc * detau + td0 + tf)
        Y[:5 * n] = Phi @ X[:5 * n] + Gam @ u
        if dc > 0:
            blk(Y, "drive1")[:] = u - tf
            for j in range(2, dc + 2):
                blk(Y, f"drive{j}")[:] = blk(X, f"drive{j - 1}")
        return Y

    A = np.empty((N, N))
    e = np.zeros(N)
    for j in range(N):
        e[j] = 1.0
        A[:, j] = step(e)
        e[j] = 0.0
    lam = np.linalg.eigvals(A)
    lam = lam[np.argsort(-np.abs(lam), kind="stable")]
    neutral_mask = np.abs(lam - 1.0) < neutral_tol
    rest = np.abs(lam[~neutral_mask])
    rho = float(rest.max()) if rest.size else 0.0
    info = {"dtheta0": v0.tolist(), "q0": q0.tolist(), "tau0": tau0.tolist(), "delay_samples": d,
            "compensation": dc,
            "derivatives": sensors.derivatives, "dtheta_cutoff_hz": sensors.dtheta_cutoff_hz,
            "dtau_cutoff_hz": sensors.dtau_cutoff_hz, "z1_observer": zform, "z1_kappa": np.asarray(kappa, float).tolist(),
            "friction_injection": iota, "injection_cutoff_hz": c.injection_cutoff_hz,
            "psi_source": c.psi_source, "observer_velocity": c.observer_velocity, "injected_velocity_gain": (P1 * jgain * iota).tolist()}
    return SampledLoop(A=A, blocks=tuple(blocks), poles=lam, rho=rho, neutral=lam[neutral_mask], T=T,
                       psi_plant=psip, psi_ctrl=psic, info=info)


def find_boundary(rho_of: Callable[[float], float], lo: float, hi: float, *, tol: float = 1e-3,
                  log: bool = True, max_iter: int = 60) -> float:
    """The parameter value in [lo, hi] where ``rho_of`` crosses 1 (bisection).

    Parameters
    ----------
    rho_of : callable(float) -> float
        Spectral radius as a function of the parameter (e.g. ``lambda k: sampled_loop(...).rho``).
    lo, hi : float
        Bracket; ``rho_of(lo) - 1`` and ``rho_of(hi) - 1`` must differ in sign.
    tol : float
        Relative (``log=True``, bisection in log space; lo, hi > 0) or absolute tolerance.
    log : bool
        Bisect in log space.
    max_iter : int
        Largest number of bisection steps.

    Returns
    -------
    float
        The boundary value (midpoint of the last bracket).

    Raises
    ------
    ValueError
        If the bracket does not contain a crossing.
    """
    f = lambda x: rho_of(x) - 1.0  # noqa: E731
    a, b = (np.log(lo), np.log(hi)) if log else (lo, hi)
    tr = np.exp if log else (lambda x: x)
    fa, fb = f(tr(a)), f(tr(b))
    if np.sign(fa) == np.sign(fb):
        raise ValueError(f"no stability boundary in [{lo:g}, {hi:g}]: rho - 1 = {fa:.3g} and {fb:.3g}")
    for _ in range(max_iter):
        m = 0.5 * (a + b)
        fm = f(tr(m))
        if np.sign(fm) == np.sign(fa):
            a, fa = m, fm
        else:
            b, fb = m, fm
        if abs(b - a) < tol:
            break
    return float(tr(0.5 * (a + b)))


_B_INT = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 21.0, -60.0, 67.5, -35.0, 7.0])  # ∫ of the C⁴ smoothstep


def constant_velocity_trajectory(q0, velocity, t_ramp: float = 0.5, duration: float = 3.0,
                                 t_start: float = 0.0) -> CallableTrajectory:
    """q_d = q0 + v·∫b: at rest until ``t_start``, C⁴ ramp to constant velocity over ``t_ramp``.

    Parameters
    ----------
    q0 : array_like (n,)
        Start posture [rad].
    velocity : float or array_like (n,)
        Final constant link velocity [rad/s].
    t_ramp, duration, t_start : float
        Ramp time, recommended run length and ramp start [s].

    Returns
    -------
    CallableTrajectory
        Reference with exact derivatives up to the 4th (for checking :func:`sampled_loop`).
    """
    q0 = np.asarray(q0, float)
    n = q0.size
    v = np.broadcast_to(np.asarray(velocity, float), (n,)).copy()
    P = np.polynomial.Polynomial(_B_INT)
    Ps = [P.deriv(k) for k in range(5)]

    def f(ts):
        ts = np.atleast_1d(np.asarray(ts, float))
        x = np.clip((ts - t_start) / t_ramp, 0.0, 1.0)
        out = np.zeros((ts.size, 5, n))
        # position: t_ramp ∫₀ˣ b, plus (t − t_start − t_ramp) after the ramp
        pos = t_ramp * Ps[0](x) + np.maximum(ts - t_start - t_ramp, 0.0)
        out[:, 0] = q0 + pos[:, None] * v
        for k in range(1, 5):
            out[:, k] = (Ps[k](x) * (x < 1.0) * (x > 0.0) if k > 1 else Ps[1](x))[:, None] * v / t_ramp ** (k - 1)
        return out

    return CallableTrajectory(f, n, duration, vectorized=True, check=False,
                              description={"name": "constant_velocity", "velocity": v.tolist(),
                                           "t_ramp": t_ramp, "t_start": t_start})
