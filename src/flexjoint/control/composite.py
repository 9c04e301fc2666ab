r"""Composite adaptation of Controller 3: torque prediction errors + least squares with bounded gain.

C3's tracking-error laws (SPEC §4, (46)) learn only as fast as the tracking errors they feed on,
which shrink as the estimates improve: the payload's mass is found in seconds, its centre of mass
and the friction in tens of seconds. The robot *measures* the joint torque τ, and two equations
are linear in the unknown parameters and need no acceleration once both sides are filtered:

* link side, τ = M(q)q̈ + C(q, q̇)q̇ + g(q) = Y(q, q̇, q̈) γ_q (the rigid-body parameters);
* motor side, u − τ = J θ̈ + τ_f = [θ̈, z, −Ψz, θ̇]·[J, Φ₀, Φ₁, Φ₂] (LuGre (10) with z₀ = z₁ = z).

Filtering (state-variable filter)
---------------------------------
Every signal x goes through the same critically damped low-pass H(s) = a²/(s + a)² (ZOH-exact
discretisation at T), whose states give the filtered signal *and its first two derivatives*
exactly: x_f, ẋ_f, ẍ_f = a²(x − x_f) − 2aẋ_f. So the link prediction error is

    ε = Y(q_f, q̇_f, q̈_f) γ̂_q − τ_f        (n,) [Nm], q = θ − K⁻¹τ from the raw measurements,

with W = Y(q_f, q̇_f, q̈_f) the RNEA regressor of the filtered motion; H[Y(q, q̇, q̈)γ] and
Y(H[q], …)γ differ by O((ω/a)²) of the torque's variation at motion frequency ω (5 Hz filter, the
10 s fig8 period: 4·10⁻⁵). The motor prediction error per joint is

    ε_m = W_m x̂ − (u − τ)_f,   W_m = [θ̈_f, (z_m)_f, −(Ψz_m)_f, θ̇_f],   x̂ = [Ĵ, Φ̂₀, Φ̂₁, Φ̂₂],

with z_m the LuGre state of the identified model (ż_m = θ̇ − Ψz_m, the measured θ̇ and τ, no
injection) and u the command of the previous sample (the one held over it). Ĵθ̈_f enters ε_m as a
known term, but J is not regressed (its column of W_m is 0 in the law: Ĵ keeps SPEC's tracking
law with Γ_θ): on fig8 θ̈ is small (J θ̈ ≈ 0.6 Nm on joint 2) and correlates with what the
friction model cannot represent (the Stribeck bump), and regressing it made Ĵ wander by 10–45 %
in 45 s, the wrong way (the plant's J is 1.1 × nominal; measured).

Both prediction errors use the raw measurement (not the delay predictor's output) and the last
command: with an undeclared transport delay of d samples the command is dT newer than the
measurement (1 ms at d = 3), a small shift against the filter's time constant 1/a = 32 ms.

The law (Slotine & Li's composite adaptation; least squares with forgetting toward the prior)
--------------------------------------------------------------------------------------------
For each parameter vector (γ̂_q of the adapted bodies; x̂ per joint) with its tracking
regressor term r (Y_qᵀ s_q for γ̂_q; [v̂̇_θ, ẑ₀, −Ψẑ₁, v̂_θ]ᵀ A⁻¹K ŝ_θ for x̂, exactly SPEC's (46)):

    γ̂̇ = P (r − Wᵀ R ε),   P = Λ⁻¹,   Λ = Λ₀ + Δ,   Δ̇ = Wᵀ R W − F,   Δ(0) = 0,   Λ₀ = Γ⁻¹,

with Γ the gradient law's gain (Table III's Γ in its normalised metric: pseudo-inertia for γ_q,
relative for J and friction), R ⪰ 0 the weight of the prediction error and F ⪰ 0 the forgetting,
at the rate λ = λ₀·g ≥ 0 with g ∈ [0, 1] the excitation gate. Λ is the information matrix: it
starts at the gradient law's Γ⁻¹, grows with the data W, and forgets back *toward Λ₀* (not
toward 0). Two forgettings:

* uniform (the link side; the motor side with ``composite_forgetting_mode="uniform"``):
  F = λΔ, every direction forgets at the rate λ;
* directional (the motor side, default): F = λ (Δw)(Δw)ᵀ / (wᵀΔw) for the regressor row w
  (F = 0 when wᵀΔw = 0). Only the information along the direction the data excite at this sample is
  forgotten; a vector v with vᵀΔw = 0 keeps vᵀΔv. This is what the friction regressor needs
  (below).

Why the motor side forgets directionally. In x = (Φ₀, Φ₁, Φ₂) the regressor is
[z, −Ψz, θ̇]; since −Ψz = ż − θ̇ it is z·e₁ + ż·e₂ + θ̇·(e₃ − e₂): (Φ₀, Φ₁, f_v = Φ₂ − Φ₁) have the
regressors (z, ż, θ̇). In steady sliding ż = 0, so the Φ₁ and Φ₂ columns are collinear
(cos = 1.00000 between −(Ψz)_f and θ̇_f while |θ̇| > 0.15 rad/s on fig8) and the data give Φ₀ and
f_v only; the combination Φ₁ + Φ₂ at constant f_v (σ₁, the weakest eigenvector of the information,
(0.72, 0.69) in the relative metric) is excited only in presliding, where ż ≠ 0: at the velocity
reversals, |θ̇| < 0.03 rad/s, where σ₁ż carries 3.9 Nm rms on miro3 joint 2 against 0.08 Nm in
sliding. The reversals of fig8 are 5 s apart; with uniform forgetting at λ₀ = 1/s the σ₁
information a reversal gives is gone within a second or two of sliding, P returns to Γ along σ₁,
and every reversal moves Φ̂₁, Φ̂₂ again (they span 3.5–6 % over 45–60 s of fig8, 1.1 kg). With directional
forgetting the sliding data, which excite only (Φ₀, f_v), forget only there, the σ₁ information
accumulates over the reversals, and between reversals and at rest the estimates stay.

Lyapunov argument. Replace SPEC §4's ½γ̃ᵀΓ⁻¹γ̃ in V by ½γ̃ᵀΛγ̃ (γ̃ = γ̂ − γ, γ constant). Then

    d/dt ½γ̃ᵀΛγ̃ = γ̃ᵀr − γ̃ᵀWᵀRε + ½γ̃ᵀWᵀRWγ̃ − ½γ̃ᵀFγ̃.

The γ̃ᵀr term cancels the tracking cross term exactly as Γ's did (ΛP = 1, for any symmetric
P ≻ 0), and with ε = Wγ̃ (the filtered equation) the rest is −½γ̃ᵀWᵀRWγ̃ − ½γ̃ᵀFγ̃ ≤ 0 for any
F ⪰ 0. Both forgettings are ⪰ 0 and keep Δ ⪰ 0, i.e. Λ ⪰ Λ₀: uniform because Δ̇ = WᵀRW − λΔ
starts at 0; directional because its step Δ − TF = Δ^{1/2}(1 − Tλ Π)Δ^{1/2}, Π the projector on
Δ^{1/2}w, is ⪰ 0 for Tλ ≤ 1. So V̇ ≤ 0 keeps every conclusion of Theorem 2 and adds
∫‖Wγ̃‖²_R dt < ∞ (the prediction errors go to zero), for any λ(t) ≥ 0 and R(t) ⪰ 0 — which is what
lets the excitation gate scale both. Bounded gain: Λ ⪰ Λ₀ means P ⪯ Γ: in no direction is the law
faster than the gradient law, and in directions the data do not excite P stays at or below Γ (no
covariance wind-up; with the plain exponential forgetting Λ̇ = WᵀRW − λΛ, P grew without bound
along the Φ₁ + Φ₂ direction that steady sliding does not excite, and Φ̂₁, Φ̂₂ drifted together by
30–50 % in 60 s — measured on fig8 with that form). In excited directions Λ ≈ Λ₀ + (1/λ)·mean(WᵀRW):
the convergence rate is set by the data, the same in every parameter direction whatever its units
(the least-squares metric).

The rates of the two sides: R = ``composite_rate``/τ_ref² on the link side and R =
``composite_motor_rate``/f_c² on the motor side (f_c the identified Coulomb level; 500 and 5000
1/s). The estimate is the information-weighted mean of the prior (x̂(0), weight Λ₀) and the data,
so a prior that is off keeps its share until the data outweigh it. Along σ₁ the motor side's data
are few and gated (presliding, |θ̇| ≪ v_g): with the rate 500 the first 5 s of
fig8 give 1.4–3.4 against the prior's 1/3 in the relative metric, and Φ̂₁ at 5 s is a compromise
between the identified σ₁ (the plant's is 0.9 ×) and the data, 1.8/3.4/1.8 % from its 60 s value on
joints 1/2/3 (1.1 kg). With 5000 the same data weigh ten times more (the prior ≤ 2.3 % of the σ₁
information at 5 s), and the distance is 2.2/1.7/1.1 %; a higher rate changes it by < 0.2 %. The
rate does not change the bound P ⪯ Γ nor the argument above (any R ⪰ 0), and in excited directions
the data and the forgetting set P, not R.

The start of the link side (``composite_start_s`` T_s, 0.1 s): R rises from 0 as ρ(t) =
smoothstep(t/T_s) (3x² − 2x³). At the start P = Γ, and an unknown payload's gravity is a prediction
error at once (3.5 Nm on miro3 joint 2 for 1.1 kg). With the full R the exact least-squares step
learns it within a few samples, and τ̂_d then moves by ~1 Nm per sample. θ̂̇_d = q̇_d + K⁻¹τ̂̇_d asks
the motor for −0.7 rad/s at rest, and the first command is −418 Nm (1448/2430 Nm on panda's joints
2/4 with 1 kg). With the ramp, the largest command of the first 0.1 s is 16/16 Nm on miro3 (C2:
12/13 Nm) and 11/32 Nm on panda (C2: 4/21 Nm), and the mass is found as fast (1.094 kg at 2 s).
A longer ramp lowers the start further but learns the payload later: on the point-to-point
motion of ``paper`` (0.5 kg), e_θ RMSE on joint 3 is 1.78/1.88/2.05/2.55·10⁻³° with T_s =
0/0.05/0.1/0.3 s. The argument holds for any R(t) ⪰ 0.

The Coulomb level of Ψ (``coulomb_level="adapted"``, the default with this law). Sliding gives Φ̂₀
within seconds, and Φ̂₀/σ₀ is the factor by which the data scale the model's Coulomb level h_z.
After every update that factor moves into Ψ = σ₀|θ̇|/(ĉ h_z): ĉ ← ĉ Φ̂₀/σ₀, Φ̂₀ ← σ₀, and ẑ₀, ẑ₁,
z_m, z_m's filter states and Λ's data part along Φ₀ are rescaled, so that τ̂_f and ε_m are
unchanged at that instant (adaptive_law._coulomb_transfer). Ψ sets the time scale of the
presliding transition at a reversal. With the identified h_z in Ψ, a plant with a higher Coulomb
level (1.2 × in ``paper``) makes the model's transition too fast, and the σ₁ fit absorbs the
difference in a way that depends on the reversal's acceleration. With ĉ the reversals agree
except for what the model has not (a Stribeck bump). On fig8 Φ̂₁ then settles into ±2 % of its
60 s value at 2–8 s instead of 28–48 s, near the plant's σ₁ (docs/controllers.md). The argument
below holds for any constant ĉ. ĉ moves only while the Coulomb level is learned, and that phase
is outside it, as the projections are.

Data fitted while ĉ moves (``composite_coulomb_forgetting`` κ, default 0). The motor-side data of
the first seconds are fitted with the Ψ of a ĉ that is still moving, and Λ keeps them (directional
forgetting does not forget σ₁ in sliding), so later reversals outweigh them only as a running
mean. With κ > 0 the transfer also multiplies the data part by β = exp(−κ|ln s|): Λ ← Λ₀ + β(Λ −
Λ₀), which keeps Λ ⪰ Λ₀ and can only lower ½γ̃ᵀΛγ̃ (the argument above holds for it as for any
forgetting). On a plant the model represents (no Stribeck bump, the model's σ₀) joint 1's Φ̂₁
is then within 0.4 % of its 60 s value after 5 s instead of 5.2 %; with the Stribeck bump of
``paper`` it is 3.8 % instead of 2.2 %, so it is off by default (docs/controllers.md).

The excitation gate g: the motor-side equation is weighted by g_i = min(1, |θ̇_f,i/v_g|^p) (R_i and
λ_i), p = ``composite_gate_exponent`` (2), i.e. switched off near standstill, where the stiction
state of the plant is not the model's z_m (an estimate fed by it at rest would learn the presliding
mismatch, not the friction) and where a Stribeck bump, which the model has not, lives (v_g = 0.15
rad/s: docs/controllers.md). The gate is a weight of the model's validity: a Stribeck mismatch
falls off like exp(−(θ̇/v_s)²), so the data nearest the reversals are the least valid, but the σ₁
information is there too (presliding, |θ̇| < 0.03 rad/s), and p sets the trade-off. fig8,
``paper``, 1.1 kg, the largest distance of Φ̂₁ or Φ̂₂ from its 60 s value after 5 s on joints
1/2/3: 2.2/1.7/1.1 % with p = 2, 1.9/1.0/0.4 % with 2.5, 1.8/0.4/0.3 % with 3, 1.9/0.5/0.6 % with
3.5, 2.0/0.7/1.3 % with 4; with 6 and 8 joint 3 keeps too little σ₁ information (5.3 and 7.8 %).
The steeper gate costs tracking where the friction differs more: with p = 3, e_θ of joints 2–3 is
0.0017/0.0017° against 0.0014/0.0015° with friction × 0.7, 0.0019/0.0016° against 0.0014/0.0016°
with the per-joint friction variation of studies/README.md, and on the 24 random plants 6–7 %
higher on average (0.0027/0.0021° against 0.0025/0.0019°). p = 2.5 costs half of that (1.2 % on
average over the 28 rows of the robustness tables, 8 % with friction × 0.7; 3.6 % on the random
plants) and, on six plants (``paper`` and five variations of its friction), brings the estimates
closer to their final value after 5 s in 13 of the 18 joint-plant pairs, further in 4. Where the
model's presliding is right, it weighs valid data less: in ``ideal`` with the plant's f_c × 0.7,
|τ_f − τ̂_f| on joint 2 is 0.152 Nm against 0.120 Nm. So the default stays 2. The link side
keeps its information at rest (gravity identifies mass and first moments there) but forgets only in
proportion to g = min(1, ‖q̇_f‖²/v_g²). At standstill λ = 0 on both sides: Λ cannot shrink, P
cannot grow, and the estimates stay.

Discrete time (what the kernels do at every sample, after u): Λ⁺ = Λ − TF + T WᵀRW (uniform:
(1 − Tλ)Λ + TλΛ₀ + T WᵀRW), P⁺ = (Λ⁺)⁻¹ (Cholesky; m = 10 per adapted body, 4 per joint; on
the link side P⁺ is applied through the factor of Λ⁺, never formed),
γ̂⁺ = γ̂ + T P⁺(r − WᵀRε). For the prediction part this is the exact regularised least-squares
step: γ̃⁺ = P⁺(Λ − TF)γ̃, and with A = Λ − TF ⪰ 0, γ̃⁺ᵀΛ⁺γ̃⁺ = γ̃ᵀA(A + TWᵀRW)⁻¹Aγ̃ ≤ γ̃ᵀAγ̃ ≤ γ̃ᵀΛγ̃:
a contraction in the Λ metric (no step-size limit). Projections after the step (the (0.5, 2) box
of Ĵ, Φ̂; physical consistency of γ̂_q, which for this law changes only the second moments,
:func:`flexjoint.control.inertial.project_body_second_moments`) are not projections in the Λ
metric: they are safety bounds outside the argument while active. The consistency projection acts
in the first seconds while a payload's mass and first moments are learned faster than its
second moments (``consistency_projections`` of the controller counts it: ≈ 5300 samples in the
first 4 s of fig8 with 1.1 kg, none after).

Layout: the composite segments of C3's packed buffer (adaptive_law.SEGMENTS): ``CO`` scalars
(rows of :data:`CompositeOptions`), ``CR`` per-joint motor weights, ``CF`` filter states and
per-sample signals (rows :data:`CompositeState`), ``PL``, ``PL0`` (10n, 10n) the link
Λ and Λ₀ (their leading m × m blocks; adapted parameters in the order of ``AIX``), ``PT``
(10n, 10n) Cholesky work, ``PF``, ``PFL`` (n, 4, 4) the motor P and Λ per joint, ``WY``
(1, n, 10n) the regressor W, ``CJ`` (3, 1, n) the filtered jets, ``CV`` (4, 10n) the tracking
term r, Wᵀ R ε, the second-derivative term (local order) and a solve vector.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ..robot import rbd
from ..robot.friction import lugre_psi
from ..compiler.kernels import kernel
from .kernels import zstep

#: scalars of CO: composite on, the filter's ZOH matrices (Ad 2×2 row-major, Bd), a², 2a,
#: λ₀ [1/s], R of the link side [1/(N m s)], v_g [rad/s], m (adapted link parameters),
#: motor side on, Φ₁ regressed (1) or not (0), the motor side's forgetting directional (1) or uniform (0),
#: the exponent p of the motor side's excitation gate min(1, |θ̇_f/v_g|^p), κ of the Coulomb
#: forgetting, the samples N of the link side's start ramp
CompositeOptions = namedtuple("CompositeOptions", "on a00 a01 a10 a11 b0 b1 a2 a2x lam0 rq vgate m motor phi1 "
                                                  "dirf gexp cforget nstart")
#: rows of CF (n columns): filter states (x_f, ẋ_f) of q, τ, θ, z_m, Ψz_m, u − τ; z_m; the previous
#: u; ε (link), ε_m (motor); W_m (4 rows); the started flag (column 0); the gates (link in column 0
#: of ``gate_q``, motor per joint); the previous q and θ (the second derivative's half-sample correction, :func:`_svf_dd`);
#: the samples since the start and the start ramp ρ of the link side's R (column 0)
CompositeState = namedtuple("CompositeState", "q q1 tau tau1 th th1 z z1 pz pz1 ut ut1 zm u_prev eps eps_m "
                                              "wm0 wm1 wm2 wm3 started gate_q gate_m q_prev th_prev age ramp")
N_CO = len(CompositeOptions._fields)
N_CF = len(CompositeState._fields)
CO_ = CompositeOptions(*range(N_CO))
CF_ = CompositeState(*range(N_CF))

__all__ = ["CompositeOptions", "CompositeState", "N_CO", "N_CF", "svf_matrices", "link_prediction",
           "motor_prediction", "motor_update", "link_update", "composite_rates", "prior_gain"]


def svf_matrices(a: float, T: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH-exact discretisation of ẋ = [[0, 1], [−a², −2a]] x + [0, a²] u (H = a²/(s + a)²).

    Parameters
    ----------
    a : float
        Filter pole [rad/s].
    T : float
        Sample time [s].
    """
    e = np.exp(-a * T)
    Ad = e * np.array([[1.0 + a * T, T], [-a * a * T, 1.0 - a * T]])
    A = np.array([[0.0, 1.0], [-a * a, -2.0 * a]])
    Bd = np.linalg.solve(A, (Ad - np.eye(2)) @ np.array([0.0, a * a]))
    return Ad, Bd


@kernel
def _svf(CO, X, r, i, u):
    """One step of the state-variable filter in rows r, r+1 of X (column i) with input u."""
    x1 = X[r, i]
    x2 = X[r + 1, i]
    X[r, i] = CO[CO_.a00] * x1 + CO[CO_.a01] * x2 + CO[CO_.b0] * u
    X[r + 1, i] = CO[CO_.a10] * x1 + CO[CO_.a11] * x2 + CO[CO_.b1] * u


@kernel
def _svf_dd(CO, X, r, i, u, u_prev):
    """ẍ_f of the filter in rows r, r+1 (column i) after its step with input u.

    The ZOH step holds u over the sample just ended, so the filter states lead the continuous
    signal's by half a sample; a²(u − x_f) − 2aẋ_f alone then misses ẍ_f by a²u̇T/2 (0.05 rad/s²
    on fig8 at 5 Hz, i.e. ≈ 0.1 Nm of M q̈: the largest error of the prediction). Evaluating the
    input half a sample ahead, u + ½(u − u_prev), removes it (measured along fig8 with exact
    signals: max |ε| 0.12 → 0.0025 Nm on joint 2).
    """
    return CO[CO_.a2] * (u + 0.5 * (u - u_prev) - X[r, i]) - CO[CO_.a2x] * X[r + 1, i]


@kernel
def link_prediction(tree, K, CO, CF, raw, WY, CJ, JW, gam, AIX, CV):
    """Filters of q and τ, W = Y(q_f, q̇_f, q̈_f) into WY, ε = Wγ̂ − τ_f, Wᵀ R ε (adapted) into CV[1].

    Also starts every filter of CF at its input on the first sample (x_f = x, ẋ_f = 0).

    Parameters
    ----------
    tree : Tree
        The controller's model tree.
    K : (n,) float64
        Joint stiffness [N m/rad].
    CO : float64 array
        Composite scalars (rows :data:`CompositeOptions`).
    CF : (N_CF, n) float64
        Filter states and per-sample signals (rows :data:`CompositeState`).
    raw : (4, n) float64
        The raw measurement θ [rad], τ [N m], θ̇ [rad/s], τ̇ [N m/s].
    WY : (1, n, 10n) float64
        Receives the regressor W.
    CJ : (3, 1, n) float64
        Receives the filtered jets (q_f, q̇_f, q̈_f).
    JW : float64 array
        Work of the regressor jet.
    gam : (10n,) float64
        The estimate γ̂_q.
    AIX : float64 array
        Indices of the adapted parameters in γ̂_q.
    CV : (4, 10n) float64
        Vectors of the law; row 1 receives Wᵀ R ε.
    """
    n = K.shape[0]
    np_ = gam.shape[0]
    th = raw[0]
    tau = raw[1]
    started = CF[CF_.started, 0] != 0.0
    g2 = 0.0
    for i in range(n):
        q = th[i] - tau[i] / K[i]
        if not started:
            CF[CF_.q, i] = q
            CF[CF_.q1, i] = 0.0
            CF[CF_.tau, i] = tau[i]
            CF[CF_.tau1, i] = 0.0
            CF[CF_.th, i] = th[i]
            for r in (CF_.th1, CF_.z, CF_.z1, CF_.pz, CF_.pz1, CF_.ut, CF_.ut1, CF_.zm):
                CF[r, i] = 0.0
            CF[CF_.u_prev, i] = tau[i]
            CF[CF_.q_prev, i] = q
            CF[CF_.th_prev, i] = th[i]
        else:
            _svf(CO, CF, CF_.q, i, q)
            _svf(CO, CF, CF_.tau, i, tau[i])
        CJ[0, 0, i] = CF[CF_.q, i]
        CJ[1, 0, i] = CF[CF_.q1, i]
        CJ[2, 0, i] = _svf_dd(CO, CF, CF_.q, i, q, CF[CF_.q_prev, i])
        CF[CF_.q_prev, i] = q
        g2 += CF[CF_.q1, i] * CF[CF_.q1, i]
    vg = CO[CO_.vgate]
    CF[CF_.gate_q, 0] = min(1.0, g2 / (vg * vg))
    # start ramp of the link side's R: ρ = smoothstep(k/N) over the first N samples (module docstring)
    age = CF[CF_.age, 0] + 1.0 if started else 0.0
    CF[CF_.age, 0] = age
    ns = CO[CO_.nstart]
    if ns > 0.0 and age < ns:
        x = age / ns
        CF[CF_.ramp, 0] = x * x * (3.0 - 2.0 * x)
    else:
        CF[CF_.ramp, 0] = 1.0
    rbd.regressor_ws(tree, CJ[0], CJ[1], CJ[2], WY, JW)
    for i in range(n):
        e = -CF[CF_.tau, i]
        for c in range(np_):
            e += WY[0, i, c] * gam[c]
        CF[CF_.eps, i] = e
    m = int(CO[CO_.m])
    rq = CO[CO_.rq] * CF[CF_.ramp, 0]
    for j in range(m):
        c = int(AIX[j])
        s = 0.0
        for i in range(n):
            s += WY[0, i, c] * CF[CF_.eps, i]
        CV[1, j] = rq * s


@kernel
def motor_prediction(CO, CF, fp, raw, i, T, xj, x0, x1, x2, cs):
    """Joint i: model LuGre state z_m, the filters of θ, z_m, Ψz_m, u − τ; W_m and ε_m into CF.

    ``xj, x0, x1, x2`` are joint i's current Ĵ, Φ̂₀, Φ̂₁, Φ̂₂, ``cs`` the Coulomb scale ĉ of Ψ
    (Ψ = σ₀|θ̇|/(ĉ h_z), as the control law's observers).

    Parameters
    ----------
    CO : float64 array
        Composite scalars (rows :data:`CompositeOptions`).
    CF : (N_CF, n) float64
        Filter states and per-sample signals (rows :data:`CompositeState`).
    fp : (7, n) float64
        Identified LuGre parameters (packed).
    raw : (4, n) float64
        The raw measurement θ [rad], τ [N m], θ̇ [rad/s], τ̇ [N m/s].
    i : int
        Joint index (0-based).
    T : float
        Control period [s].
    xj, x0, x1, x2 : float
        Joint i's current Ĵ, Φ̂₀, Φ̂₁, Φ̂₂.
    cs : float
        The Coulomb scale ĉ of Ψ (1: the identified Coulomb level).
    """
    th = raw[0, i]
    tau = raw[1, i]
    dth = raw[2, i]
    psi = lugre_psi(fp, i, dth, tau) / cs
    zm = zstep(CF[CF_.zm, i], dth, psi, T)
    CF[CF_.zm, i] = zm
    if CF[CF_.started, 0] != 0.0:
        _svf(CO, CF, CF_.th, i, th)
        _svf(CO, CF, CF_.z, i, zm)
        _svf(CO, CF, CF_.pz, i, psi * zm)
        _svf(CO, CF, CF_.ut, i, CF[CF_.u_prev, i] - tau)
    w0 = _svf_dd(CO, CF, CF_.th, i, th, CF[CF_.th_prev, i])
    CF[CF_.th_prev, i] = th
    w1 = CF[CF_.z, i]
    w2 = -CF[CF_.pz, i]
    w3 = CF[CF_.th1, i]
    CF[CF_.wm0, i] = w0
    CF[CF_.wm1, i] = w1
    CF[CF_.wm2, i] = w2
    CF[CF_.wm3, i] = w3
    CF[CF_.eps_m, i] = w0 * xj + w1 * x0 + w2 * x1 + w3 * x2 - CF[CF_.ut, i]
    vg = CO[CO_.vgate]
    r2 = CF[CF_.th1, i] * CF[CF_.th1, i] / (vg * vg)  # (θ̇_f/v_g)²
    p = CO[CO_.gexp]
    if r2 >= 1.0:
        CF[CF_.gate_m, i] = 1.0
    elif p == 2.0:
        CF[CF_.gate_m, i] = r2
    elif p == 4.0:
        CF[CF_.gate_m, i] = r2 * r2
    else:
        CF[CF_.gate_m, i] = r2 ** (0.5 * p)


@kernel
def _spd_inverse(A, L, e, out):
    """out = A⁻¹ for a symmetric positive definite A (m, m): Cholesky factor into L, m solves
    (e: (m,) work). All arguments are (m, m) / (m,) views of the caller's buffers."""
    m = A.shape[0]
    for j in range(m):
        for k in range(m):
            L[j, k] = A[j, k]
    rbd.cholesky_factor_into(L)
    for j in range(m):
        for k in range(m):
            e[k] = 0.0
        e[j] = 1.0
        rbd.cholesky_factored_solve_into(L, e, out[j])  # row j of A⁻¹ (= column j: symmetric)


@kernel
def prior_gain(d):
    """Γ_eff of a motor-side parameter as the prior Λ₀ = 1/gain uses it: ``d``, or 1 for a frozen
    parameter (d ≤ 0; its W_m column and step are 0, and Λ's diagonal entry 1 keeps Λ invertible).

    Parameters
    ----------
    d : float
        Γ_eff of the parameter.
    """
    return d if d > 0.0 else 1.0


@kernel
def motor_update(CO, CF, CR, PF, PFL, i, T, y0, y1, y2, y3, d0, d1, d2, d3, dx, L4, e4):
    """Composite step of joint i's (Ĵ, Φ̂₀, Φ̂₁, Φ̂₂) into ``dx`` (4,): information update
    Λ ← Λ − TF + T r W_mᵀW_m with the directional forgetting F = λ(Δw)(Δw)ᵀ/(wᵀΔw), Δ = Λ − Λ₀
    (``CO_.dirf``; else the uniform Λ ← (1 − Tλ)Λ + TλΛ₀ + T r W_mᵀW_m), P = Λ⁻¹,
    dx = T P (y − r W_mᵀ ε_m), with the tracking
    terms y = [v̂̇_θ, ẑ₀, −Ψẑ₁, v̂_θ] · A⁻¹Kŝ_θ and Λ₀ = diag(1/d0, …, 1/d3) (d = Γ_eff of joint i);
    r and λ are scaled by the excitation gate of the joint (module docstring). A parameter with
    Γ_eff = 0 is frozen (its W_m column and step are 0; Λ's diagonal entry 1 keeps Λ invertible).

    Parameters
    ----------
    CO : float64 array
        Composite scalars (rows :data:`CompositeOptions`).
    CF : (N_CF, n) float64
        Filter states and per-sample signals (rows :data:`CompositeState`).
    CR : (1, n) float64
        Motor-side weights R per joint.
    PF, PFL : (n, 4, 4) float64
        The motor P and Λ per joint (updated).
    i : int
        Joint index (0-based).
    T : float
        Control period [s].
    y0, y1, y2, y3 : float
        The tracking terms y (see above).
    d0, d1, d2, d3 : float
        Γ_eff of Ĵ, Φ̂₀, Φ̂₁, Φ̂₂ of the joint (0 freezes the parameter).
    dx : (4,) float64
        Receives the step.
    L4, e4 : float64 arrays
        Work of the 4 × 4 inversion.
    """
    g = CF[CF_.gate_m, i]
    r = CR[0, i] * g
    lam = min(CO[CO_.lam0] * g, 1.0 / T)  # Tλ ≤ 1: Λ' a convex combination of Λ and Λ₀ (uniform)
    Lm = PFL[i]
    if r > 0.0 or lam > 0.0:
        w0 = 0.0  # Ĵ: known term of the prediction, not regressed (module docstring)
        w1 = CF[CF_.wm1, i] if d1 > 0.0 else 0.0
        w2 = CF[CF_.wm2, i] * CO[CO_.phi1] if d2 > 0.0 else 0.0
        w3 = CF[CF_.wm3, i] if d3 > 0.0 else 0.0
        if CO[CO_.dirf] != 0.0:
            # directional forgetting (module docstring): Δ = Λ − Λ₀ loses the fraction Tλ of its
            # information along the regressor only, Δ ← Δ − Tλ (Δw)(Δw)ᵀ / (wᵀΔw); a direction
            # w does not excite (Φ₁ + Φ₂ in sliding) keeps what the reversals gave it
            if lam > 0.0:
                for a in range(4):
                    e4[a] = 0.0
                    for b in range(4):
                        e4[a] += Lm[a, b] * (w0 if b == 0 else (w1 if b == 1 else (w2 if b == 2 else w3)))
                e4[0] -= w0 / prior_gain(d0)
                e4[1] -= w1 / prior_gain(d1)
                e4[2] -= w2 / prior_gain(d2)
                e4[3] -= w3 / prior_gain(d3)
                s = w0 * e4[0] + w1 * e4[1] + w2 * e4[2] + w3 * e4[3]
                if s > 0.0:
                    c = T * lam / s
                    for a in range(4):
                        for b in range(4):
                            Lm[a, b] -= c * e4[a] * e4[b]
            for a in range(4):
                wa = w0 if a == 0 else (w1 if a == 1 else (w2 if a == 2 else w3))
                for b in range(4):
                    wb = w0 if b == 0 else (w1 if b == 1 else (w2 if b == 2 else w3))
                    Lm[a, b] += T * r * wa * wb
        else:
            f = 1.0 - T * lam
            for a in range(4):
                wa = w0 if a == 0 else (w1 if a == 1 else (w2 if a == 2 else w3))
                for b in range(4):
                    wb = w0 if b == 0 else (w1 if b == 1 else (w2 if b == 2 else w3))
                    Lm[a, b] = f * Lm[a, b] + T * r * wa * wb
            Lm[0, 0] += T * lam / prior_gain(d0)
            Lm[1, 1] += T * lam / prior_gain(d1)
            Lm[2, 2] += T * lam / prior_gain(d2)
            Lm[3, 3] += T * lam / prior_gain(d3)
        _spd_inverse(Lm, L4, e4, PF[i])
    Pi = PF[i]
    re = r * CF[CF_.eps_m, i]
    z0 = y0
    z1 = y1 - re * CF[CF_.wm1, i] if d1 > 0.0 else 0.0
    z2 = y2 - re * CF[CF_.wm2, i] * CO[CO_.phi1] if d2 > 0.0 else 0.0
    z3 = y3 - re * CF[CF_.wm3, i] if d3 > 0.0 else 0.0
    for a in range(4):
        dx[a] = T * (Pi[a, 0] * z0 + Pi[a, 1] * z1 + Pi[a, 2] * z2 + Pi[a, 3] * z3)
    if d0 <= 0.0:
        dx[0] = 0.0
    if d1 <= 0.0:
        dx[1] = 0.0
    if d2 <= 0.0:
        dx[2] = 0.0
    if d3 <= 0.0:
        dx[3] = 0.0


@kernel
def link_update(CO, CF, WY, PL, PL0, AIX, PT, CV, gam, T):
    """Composite step of the adapted γ̂_q (in place): Λ ← (1 − Tλ)Λ + TλΛ₀ + T R W_aᵀW_a,
    Λ's Cholesky factor into PT (P = Λ⁻¹ is applied through it, here and in the next sample's
    signals), γ̂_a += T P (r − Wᵀ R ε) with r = CV[0], Wᵀ R ε = CV[1] (module docstring).

    Parameters
    ----------
    CO : float64 array
        Composite scalars (rows :data:`CompositeOptions`).
    CF : (N_CF, n) float64
        Filter states and per-sample signals (rows :data:`CompositeState`).
    WY : (1, n, 10n) float64
        The regressor W.
    PL, PL0 : (10n, 10n) float64
        The link Λ (updated) and Λ₀.
    AIX : float64 array
        Indices of the adapted parameters in γ̂_q.
    PT : (10n, 10n) float64
        Cholesky work.
    CV : (4, 10n) float64
        r (row 0), Wᵀ R ε (row 1) and work.
    gam : (10n,) float64
        The estimate γ̂_q, updated in place.
    T : float
        Control period [s].
    """
    n = WY.shape[1]
    m = int(CO[CO_.m])
    rq = CO[CO_.rq] * CF[CF_.ramp, 0]
    lam = min(CO[CO_.lam0] * CF[CF_.gate_q, 0], 1.0 / T)  # Tλ ≤ 1 (as motor_update)
    f = 1.0 - T * lam
    for j in range(m):
        cj = int(AIX[j])
        for l in range(j + 1):
            cl = int(AIX[l])
            s = 0.0
            for i in range(n):
                s += WY[0, i, cj] * WY[0, i, cl]
            v = f * PL[j, l] + T * lam * PL0[j, l] + T * rq * s
            PL[j, l] = v
            PL[l, j] = v
    Lt = PT[:m, :m]
    for j in range(m):
        for l in range(m):
            Lt[j, l] = PL[j, l]
    rbd.cholesky_factor_into(Lt)
    x = CV[3, :m]
    for j in range(m):
        x[j] = CV[0, j] - CV[1, j]
    rbd.cholesky_factored_solve_into(Lt, x, x)  # P (r − Wᵀ R ε)
    for j in range(m):
        gam[int(AIX[j])] += T * x[j]


def composite_rates(rate: float, tau_ref_q: float, h_ref, motor_rate: float | None = None) -> tuple[float, np.ndarray]:
    """R of the link side (scalar) and of each joint's motor side from the dimensionless rates
    [1/s]: R = ``rate`` / τ_ref² with the link torque scale τ_ref = m_ref g L of the adapted bodies,
    and R = ``motor_rate`` / f_c² with the identified Coulomb level f_c of each joint [N m].

    Parameters
    ----------
    rate : float
        The dimensionless adaptation rate of the link side [1/s].
    tau_ref_q : float
        Link torque scale τ_ref [N m].
    h_ref : (n,) array_like
        Identified Coulomb level f_c per joint [N m].
    motor_rate : float, optional
        The dimensionless adaptation rate of the motor side [1/s] (None: ``rate``).
    """
    mr = rate if motor_rate is None else motor_rate
    return rate / tau_ref_q ** 2, mr / np.asarray(h_ref, float) ** 2
