r"""Controller 3's numba kernels: the packed layout (named rows) and one sample of the law.

The law (SPEC §4 with corrections; in full in docs/controllers.md, "C3's law in full"):
C2's link signals, the regressor jet, (44) τ̂_d and θ̂_d, the friction observers (38) and τ̂_f
(37), (34) u, then the update laws (46) by explicit Euler and the projections. The Python side
(options, validation, :class:`~flexjoint.control.adaptive.AdaptiveController`) is in
``control/adaptive.py``; every packed row has a name (``Params``, ``Options``, ``State``,
``Estimates``, ``Bodies``, ``Internals``) and the kernels index them by name, so ``P[PR.k_P, i]`` is
K_P of joint i and ``X[XR.Phi0_hat, i]`` is Φ̂₀ of joint i.
"""

from __future__ import annotations

import math
from collections import namedtuple


from ..robot import rbd
from ..robot.friction import lugre_psi
from . import composite as CM
from . import inertial as IN
from ..compiler.packed import N, N10, layout, seg_all, segment_ids, view1, view2, view3
from ..robot.rbd import unpack_tree
from .kernels import runtime_flag, saturate_phi, zstep
from .packed_step import packed_entry_points
from .cascaded import DR, N_D, joint_core, link_signals
from ..compiler import warmup
from ..compiler.kernels import kernel

#: rows of P: per-joint parameters — C2's gains, J, K, Λ, ε; the effective adaptation gains
#: Γ_θ, Γ₀, Γ₁, Γ₂ (friction_gain_metric applied); κ of z1_observer="scaled" [1/s]
Params = namedtuple("Params", "J K k_I k_P k_D k_T k_S k_q lam eps gamma_theta gamma_0 gamma_1 gamma_2 kappa")
#: entries of opt (scalars; flags 0.0/1.0): T, Γ_q, S(φ) mode, friction compensation, box projection
#: of Ĵ/Φ̂, box projection of γ̂_q, adaptation, ι (friction_injection), ẑ₁ form (0 corrected, 1 paper,
#: 2 scaled), integrator="e_theta", max κ, low-pass α of the ẑ₁ injection (0 = off), bound of the ẑ₁
#: injection [rad/s] (0 = off), psi_source="desired", observer_velocity="desired", coulomb_level="adapted"
Options = namedtuple("Options", "T gamma_q saturation friction project project_gamma_q adapt injection z1_form "
                                "integrate_e kappa_max inj_alpha inj_bound psi_desired velocity_desired "
                                "coulomb_adapt")
#: rows of X: state (φ̂, ẑ₀, ẑ₁, Ĵ, Φ̂₀, Φ̂₁, Φ̂₂), the boxes of Ĵ, Φ̂₀₋₂ (lower, then upper), the
#: previous e_θ and the started flag (column 0) of integrator="e_theta", the ẑ₁ injection's low-pass,
#: the Coulomb scale ĉ of Ψ (coulomb_level="adapted"; 1 otherwise)
State = namedtuple("State", "phi z0_hat z1_hat J_hat Phi0_hat Phi1_hat Phi2_hat J_lo Phi0_lo Phi1_lo Phi2_lo "
                            "J_hi Phi0_hi Phi1_hi Phi2_hi e_theta_prev started inj_lp coulomb")
#: rows of G3 (10n columns): γ̂_q, its box, γ̂̇_q, γ̂̈_q
Estimates = namedtuple("Estimates", "gamma_q lo hi dot ddot")
#: rows of AB (per body): adapted flag, m_ref, L, δ (inertial.py), s_q weight of the γ̂_q law
Bodies = namedtuple("Bodies", "on m_ref L delta w")
#: PAYLOAD_INTERNALS: scalar internals (column 0 of the I rows after INTERNALS): the payload
#: learned on the tool body (γ̂_q − π₀ of that body): mass [kg], centre of mass (tool joint frame) [m]
PAYLOAD_INTERNALS = ("payload_mass", "payload_com_x", "payload_com_y", "payload_com_z")
#: rows of I: the internals (n,), then the payload (column 0)
Internals = namedtuple("Internals", "theta_d dtheta_d tau_d e_theta e_q s_theta s_q tau_f_hat phi J_hat Phi0_hat "
                                    "Phi1_hat Phi2_hat " + " ".join(PAYLOAD_INTERNALS))
INTERNALS = Internals._fields[:13]
#: the packed segments after the tree (compiler.packed.Packed), in order, and their shapes (N: n
#: joints, N10: 10 n rigid-body parameters; (): sized at allocation); S_<NAME> is each one's segment
#: number (the composite law's segments CO … AIX: control/composite.py)
LAYOUT = layout("AdaptiveLayout", P=(len(Params._fields), N), fp=(7, N), opt=(len(Options._fields),),
                X=(len(State._fields), N), G3=(len(Estimates._fields), N10), D=(N_D, N), W5=(5, 3, N), Yj=(3, N, N10),
                I=(len(Internals._fields), N), LW=(N, N), JW=(), J2=(4, 2, N), GB=(N, 10, 10),
                AB=(len(Bodies._fields), N), MO=(4,), PW=(2, 4, 4), PI0=(N10,), R2=(2, 10), CO=(CM.N_CO,), CR=(1, N),
                CF=(CM.N_CF, N), PL=(N10, N10), PL0=(N10, N10), PT=(N10, N10), PF=(N, 4, 4),
                PFL=(N, 4, 4), WY=(1, N, N10), CJ=(3, 1, N), CV=(4, N10), AIX=(N10,), end=(1,), DP=())
SEGMENTS = LAYOUT._fields
(S_P, S_FP, S_OPT, S_X, S_G3, S_D, S_W5, S_YJ, S_I, S_LW, S_JW, S_J2, S_GB, S_AB, S_MO, S_PW, S_PI0, S_R2,
 S_CO, S_CR, S_CF, S_PL, S_PL0, S_PT, S_PF, S_PFL, S_WY, S_CJ, S_CV, S_AIX, S_END, S_DP) = segment_ids(SEGMENTS)

# row numbers from the same names (Python side)
N_P, N_OPT, N_X, N_I = len(Params._fields), len(Options._fields), len(State._fields), len(Internals._fields)
_J, _K, _KI, _KP, _KD, _KT, _KS, _KQ, _LAM, _EPS, _GT, _G0, _G1, _G2, _KAP = range(N_P)
(_T, _GQ, _SAT, _FRIC, _PROJ, _GPROJ, _ADAPT, _INJ, _Z1P, _INT, _KAPPA, _LPA, _IBND, _PSID,
 _OBSV, _COUL) = range(N_OPT)
X_PHI, X_Z0, X_Z1, X_JH, X_P0, X_P1, X_P2 = range(7)
X_LO, X_HI = State._fields.index("J_lo"), State._fields.index("J_hi")  # boxes of rows X_JH..X_P2
X_EP, X_INIT, X_LP, X_CS = range(15, N_X)
G_GAM, G_LO, G_HI, G_DOT, G_DDOT = range(len(Estimates._fields))
A_ON, A_MREF, A_L, A_DEL, A_W = range(len(Bodies._fields))
_R_PAY = len(INTERNALS)  # first payload row of I
# MO entries: model terms from γ̂_q (1) or nominal (0), consistency projection (0 off, 1 Frobenius
# projection of P̄, 2 second moments only: the composite law), tool body,
# number of consistency projections so far
M_MODEL, M_CONS, M_TOOL, M_NPROJ = range(4)
#: the row numbers by name, for the kernels: ``P[PR.k_P, i]`` is K_P of joint i, ``X[XR.Phi0_hat, i]``
#: Φ̂₀ of joint i (numba folds these global constants: the same code as literal row numbers);
#: D's rows are C2's (``cascaded.DR``)
PR, OI, XR, GR, AR, IR = (t(*range(len(t._fields))) for t in (Params, Options, State, Estimates, Bodies, Internals))


@kernel
def _adaptive_signals(tree, P, opt, meas, ref, G3, D, W5, LW, J2, JW, Yj, GB, AB, R2, CO, PT, CV):
    """Link signals, regressor jet, γ̂̇/γ̂̈ (into G3) and τ̂_d⁽⁰⁻²⁾, θ̂_d⁽⁰⁻²⁾ (into D).

    ``tree`` carries the model C3 uses for q̈, q⃛ (the current γ̂_q, or the nominal model);
    gradient law: γ̂̇ = Γ_b Y_bᵀ (w s_q) per adapted body b with the gain blocks GB (n, 10, 10)
    (R2 (2, 10) work); composite law (CO on, control/composite.py): r = Y_aᵀ(w s_q) of the adapted
    parameters into CV[0], γ̂̇_a = P(r − CV[1]) with CV[1] = Wᵀ R ε of this sample, γ̂̈_a ≈ P CV[2],
    CV[2] = Ẏ_aᵀ(w s_q) + Y_aᵀ(w ṡ_q) (Ṗ and the prediction term's derivative neglected); P is the
    previous sample's, applied through the Cholesky factor of its Λ in PT (CV[2] and CV[3] are
    overwritten with the solutions).
    """
    n = P.shape[1]
    np_ = G3.shape[1]
    K = P[PR.K]
    link_signals(tree, K, P[PR.lam], meas, ref, runtime_flag(True), D, W5, LW, J2, JW)
    # the regressor jet's work in JW, free again after the link signals (C3's JW is sized for both)
    rbd.slotine_li_regressor_jet_ws(tree, W5[0], W5[1], W5[2], W5[3], Yj, JW)
    adapt = opt[OI.adapt] != 0.0
    gam = G3[GR.gamma_q]
    gd = G3[GR.dot]
    gdd = G3[GR.ddot]
    sq = D[DR.s_q0]
    dsq = D[DR.s_q1]
    wq = AB[AR.w]
    comp = CO[CM.CO_.on] != 0.0
    ja = 0  # local index of the adapted parameters (composite law)
    # γ̂̇_q = Γ Y_qᵀ s_q, γ̂̈_q = Γ (Ẏ_qᵀ s_q + Y_qᵀ ṡ_q) per adapted body (s_q weighted by w)
    for bd in range(n):
        off = 10 * bd
        if not adapt or AB[AR.on, bd] == 0.0:
            for c in range(10):
                gd[off + c] = 0.0
                gdd[off + c] = 0.0
            continue
        # (each sum in the written order; the 10 sums advance together, so the CPU overlaps them
        # instead of waiting on one dependent chain after another: same bits, ~2x less time)
        for c in range(10):
            R2[0, c] = 0.0
            R2[1, c] = 0.0
        for i in range(n):
            for c in range(10):
                R2[0, c] += Yj[0, i, off + c] * wq[i] * sq[i]
                R2[1, c] += (Yj[1, i, off + c] * sq[i] + Yj[0, i, off + c] * dsq[i]) * wq[i]
        if comp:
            for c in range(10):
                CV[0, ja + c] = R2[0, c]
                CV[2, ja + c] = R2[1, c]
            ja += 10
            continue
        Gb = GB[bd]
        for r in range(10):
            gd[off + r] = 0.0
            gdd[off + r] = 0.0
        for c in range(10):
            a = R2[0, c]
            b = R2[1, c]
            for r in range(10):
                gd[off + r] += Gb[r, c] * a
                gdd[off + r] += Gb[r, c] * b
    if comp and adapt:
        # γ̂̇_a = P (r − Wᵀ R ε), γ̂̈_a ≈ P (Ẏᵀ w s_q + Yᵀ w ṡ_q), scattered to the adapted columns
        ja = 0
        ma = int(CO[CM.CO_.m])
        Lt = PT[:ma, :ma]
        xa = CV[3, :ma]
        xb = CV[2, :ma]
        for l in range(ma):
            xa[l] = CV[0, l] - CV[1, l]
        rbd.cholesky_factored_solve_into(Lt, xa, xa)  # P (r − Wᵀ R ε)
        rbd.cholesky_factored_solve_into(Lt, xb, xb)  # P CV[2]
        for bd in range(n):
            if AB[AR.on, bd] == 0.0:
                continue
            for r in range(10):
                gd[10 * bd + r] = xa[ja + r]
                gdd[10 * bd + r] = xb[ja + r]
            ja += 10
    # (44) τ̂_d = Y_q γ̂_q + K_q s_q and its derivatives; θ̂_d⁽ⁱ⁾ = q_d⁽ⁱ⁾ + K⁻¹τ̂_d⁽ⁱ⁾
    for i in range(n):
        f0 = 0.0
        f1 = 0.0
        f2 = 0.0
        for c in range(np_):
            y0 = Yj[0, i, c]
            y1 = Yj[1, i, c]
            gc = gam[c]
            f0 += y0 * gc
            f1 += y1 * gc + y0 * gd[c]
            f2 += 2.0 * Yj[2, i, c] * gc + 2.0 * y1 * gd[c] + y0 * gdd[c]
        kq = P[PR.k_q, i]
        D[DR.tau_d0, i] = f0 + kq * D[DR.s_q0, i]
        D[DR.tau_d1, i] = f1 + kq * D[DR.s_q1, i]
        D[DR.tau_d2, i] = f2 + kq * D[DR.s_q2, i]
        iK = 1.0 / K[i]
        D[DR.theta_d0, i] = ref[0, i] + iK * D[DR.tau_d0, i]
        D[DR.theta_d1, i] = ref[1, i] + iK * D[DR.tau_d1, i]
        D[DR.theta_d2, i] = ref[2, i] + iK * D[DR.tau_d2, i]


@kernel
def _clip(x, lo, hi):
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@kernel
def _coulomb_transfer(X, CF, PF, PFL, fp, i, a0, d0, d1, d2, d3, kap, L4, e4, proj):
    """coulomb_level="adapted": move joint i's learned Coulomb scale from Φ̂₀ into Ψ; returns the new Φ̂₀.

    s = Φ̂₀/σ₀ (the factor by which the data scale the model's Coulomb level) goes into
    ĉ ← ĉ s (clipped to Φ̂₀'s box relative to 1), and every quantity is rescaled so that τ̂_f and the
    prediction are unchanged at this instant: Φ̂₀ ← Φ̂₀/s, ẑ₀, ẑ₁, z_m and the filter states of z_m
    × s (Ψ/s · s z = Ψz), the data part Δ of the motor information Λ = Λ₀ + Δ in the Φ₀
    coordinate × s (Δ ← SΔS, S = diag(1, s, 1, 1): Λ ⪰ Λ₀ kept), P = Λ⁻¹ again.
    """
    s0 = fp[3, i]
    c = X[XR.coulomb, i]
    cn = c * a0 / s0
    if proj:
        cn = _clip(cn, X[XR.Phi0_lo, i] / s0, X[XR.Phi0_hi, i] / s0)
    s = cn / c
    if s == 1.0:
        return a0
    X[XR.coulomb, i] = cn
    X[XR.z0_hat, i] *= s
    X[XR.z1_hat, i] *= s
    CF[CM.CF_.zm, i] *= s
    CF[CM.CF_.z, i] *= s
    CF[CM.CF_.z1, i] *= s
    Lm = PFL[i]
    l0 = 1.0 / CM.prior_gain(d1)  # Λ₀ of Φ₀ (motor_update's prior)
    for b in range(4):
        if b != 1:
            Lm[1, b] *= s
            Lm[b, 1] *= s
    Lm[1, 1] = l0 + (Lm[1, 1] - l0) * s * s
    if kap > 0.0:
        # the data were fitted with the old Ψ: their information × exp(−κ|ln s|) (Δ ← βΔ ⪰ 0)
        beta = math.exp(-kap * abs(math.log(s)))
        for a in range(4):
            for b in range(4):
                Lm[a, b] *= beta
        Lm[0, 0] += (1.0 - beta) * (1.0 / CM.prior_gain(d0))
        Lm[1, 1] += (1.0 - beta) * l0
        Lm[2, 2] += (1.0 - beta) * (1.0 / CM.prior_gain(d2))
        Lm[3, 3] += (1.0 - beta) * (1.0 / CM.prior_gain(d3))
    CM._spd_inverse(Lm, L4, e4, PF[i])
    return a0 / s


@kernel
def _adaptive_step(tree, P, fp, opt, meas, ref, X, G3, D, W5, LW, J2, JW, Yj, I, GB, AB, MO, PW, PI0, R2,
                   raw, CO, CR, CF, PL, PL0, PT, PF, PFL, WY, CJ, CV, AIX):
    """One sample of Controller 3; u into D's row u, internals into I, state X/G3 advanced.

    ``meas`` is what the law sees (the delay predictor's output when declared), ``raw`` the
    measurement itself, which the composite law's prediction errors use (control/composite.py).
    """
    n = P.shape[1]
    np_ = G3.shape[1]
    comp = CO[CM.CO_.on] != 0.0 and opt[OI.adapt] != 0.0
    if comp:
        CM.link_prediction(tree, P[PR.K], CO, CF, raw, WY, CJ, JW, G3[GR.gamma_q], AIX, CV)
    _adaptive_signals(tree, P, opt, meas, ref, G3, D, W5, LW, J2, JW, Yj, GB, AB, R2, CO, PT, CV)
    tau = meas[1]
    dth = meas[2]
    T = opt[OI.T]
    sat = int(opt[OI.saturation])
    fric = opt[OI.friction] != 0.0
    adapt = opt[OI.adapt] != 0.0
    proj = opt[OI.project] != 0.0
    phi_x = X[XR.phi]  # rows taken once (a view made in the loop costs reference counts per joint)
    ep_x = X[XR.e_theta_prev]
    started = X[XR.started, 0] != 0.0
    integrate_e = opt[OI.integrate_e] != 0.0
    comp_m = comp and CO[CM.CO_.motor] != 0.0 and fric
    dx = R2[0]  # free after the signals: the composite step of one joint's (Ĵ, Φ̂₀, Φ̂₁, Φ̂₂)
    e4 = R2[1, 0:4]  # and its work (PW is free until the consistency projection)
    L4 = PW[0]
    for i in range(n):
        K = P[PR.K, i]
        L = P[PR.lam, i]
        eth, deth, sth, dvth, etau, detau, phi = joint_core(D, meas, i, L, T, phi_x, ep_x, started, integrate_e)
        S = saturate_phi(phi, P[PR.eps, i], sat)
        Jh = X[XR.J_hat, i]
        tf = 0.0
        psi = 0.0
        vf = 0.0
        if fric:
            # Ψ = σ₀|θ̇|/(ĉ h_z): ĉ = 1 unless coulomb_level="adapted" (the learned Coulomb scale)
            if opt[OI.psi_desired] != 0.0:
                # psi_source="desired": Ψ from θ̂̇_d and τ̂_d instead of the measured θ̇, τ
                psi = lugre_psi(fp, i, D[DR.theta_d1, i], D[DR.tau_d0, i]) / X[XR.coulomb, i]
            else:
                psi = lugre_psi(fp, i, dth[i], tau[i]) / X[XR.coulomb, i]
            # observer_velocity="desired": the friction model runs on θ̂̇_d instead of the measured θ̇
            vel = D[DR.theta_d1, i] if opt[OI.velocity_desired] != 0.0 else dth[i]
            si = opt[OI.injection] * sth
            # (38) ẑ̇₀ = θ̇ − Ψẑ₀ + ιŝ_θ
            z0 = zstep(X[XR.z0_hat, i], vel + si, psi, T)
            # ẑ̇₁ = θ̇ − Ψẑ₁ − j₁ with j₁ = Ψŝ_θ (SPEC, corrected), ŝ_θ (paper) or (Ψ/κ)ŝ_θ (scaled),
            # then optionally low-passed and bounded (control/stability.py analyses each form)
            zmode = int(opt[OI.z1_form])
            if zmode == 1:
                j1 = si
            elif zmode == 2:
                j1 = psi / P[PR.kappa, i] * si
            else:
                j1 = psi * si
            if opt[OI.inj_alpha] > 0.0:
                j1 = X[XR.inj_lp, i] + opt[OI.inj_alpha] * (j1 - X[XR.inj_lp, i])
                X[XR.inj_lp, i] = j1
            if opt[OI.inj_bound] > 0.0:
                j1 = _clip(j1, -opt[OI.inj_bound], opt[OI.inj_bound])
            z1 = zstep(X[XR.z1_hat, i], vel - j1, psi, T)
            X[XR.z0_hat, i] = z0
            X[XR.z1_hat, i] = z1
            vf = vel + si  # = v̂_θ for injection 1 (paper), θ̇ for 0
            # (37) τ̂_f = Φ̂₀ẑ₀ − Φ̂₁Ψẑ₁ + Φ̂₂v̂_θ
            tf = X[XR.Phi0_hat, i] * z0 - X[XR.Phi1_hat, i] * psi * z1 + X[XR.Phi2_hat, i] * vf
        # (34) u = Ĵ v̂̇_θ + K_I S(φ̂) + K_P ê_θ + K_D ê̇_θ + K_T K⁻¹ê_τ + K_S K⁻¹ê̇_τ + τ̂_d + τ̂_f
        D[DR.u, i] = (Jh * dvth + P[PR.k_I, i] * S + P[PR.k_P, i] * eth + P[PR.k_D, i] * deth
                      + P[PR.k_T, i] / K * etau + P[PR.k_S, i] / K * detau + D[DR.tau_d0, i] + tf)
        if adapt:
            # (46) with w = A⁻¹K ŝ_θ: Ĵ̇ = Γ_θ v̂̇_θ w, Φ̂̇₀ = Γ₀ ẑ₀ w, Φ̂̇₁ = −Γ₁ Ψ ẑ₁ w, Φ̂̇₂ = Γ₂ v̂_θ w
            wa = K / (P[PR.k_T, i] + K) * sth
            if comp_m:
                # composite law (control/composite.py): P_i (tracking terms − W_mᵀ R ε_m), forgetting
                CM.motor_prediction(CO, CF, fp, raw, i, T, Jh, X[XR.Phi0_hat, i], X[XR.Phi1_hat, i],
                                    X[XR.Phi2_hat, i], X[XR.coulomb, i])
                CM.motor_update(CO, CF, CR, PF, PFL, i, T, dvth * wa, X[XR.z0_hat, i] * wa,
                                -psi * X[XR.z1_hat, i] * wa, vf * wa, P[PR.gamma_theta, i], P[PR.gamma_0, i],
                                P[PR.gamma_1, i], P[PR.gamma_2, i], dx, L4, e4)
                Jn = Jh + dx[0]
                a0 = X[XR.Phi0_hat, i] + dx[1]
                a1 = X[XR.Phi1_hat, i] + dx[2]
                a2 = X[XR.Phi2_hat, i] + dx[3]
                if proj:
                    Jn = _clip(Jn, X[XR.J_lo, i], X[XR.J_hi, i])
                    a0 = _clip(a0, X[XR.Phi0_lo, i], X[XR.Phi0_hi, i])
                    a1 = _clip(a1, X[XR.Phi1_lo, i], X[XR.Phi1_hi, i])
                    a2 = _clip(a2, X[XR.Phi2_lo, i], X[XR.Phi2_hi, i])
                if opt[OI.coulomb_adapt] != 0.0:
                    a0 = _coulomb_transfer(X, CF, PF, PFL, fp, i, a0, P[PR.gamma_theta, i], P[PR.gamma_0, i],
                                           P[PR.gamma_1, i], P[PR.gamma_2, i], CO[CM.CO_.cforget], L4, e4, proj)
                X[XR.J_hat, i] = Jn
                X[XR.Phi0_hat, i] = a0
                X[XR.Phi1_hat, i] = a1
                X[XR.Phi2_hat, i] = a2
            else:
                Jn = Jh + T * P[PR.gamma_theta, i] * dvth * wa
                if proj:
                    Jn = _clip(Jn, X[XR.J_lo, i], X[XR.J_hi, i])
                X[XR.J_hat, i] = Jn
            if fric and not comp_m:
                a0 = X[XR.Phi0_hat, i] + T * P[PR.gamma_0, i] * X[XR.z0_hat, i] * wa
                a1 = X[XR.Phi1_hat, i] - T * P[PR.gamma_1, i] * psi * X[XR.z1_hat, i] * wa
                a2 = X[XR.Phi2_hat, i] + T * P[PR.gamma_2, i] * vf * wa
                if proj:
                    a0 = _clip(a0, X[XR.Phi0_lo, i], X[XR.Phi0_hi, i])
                    a1 = _clip(a1, X[XR.Phi1_lo, i], X[XR.Phi1_hi, i])
                    a2 = _clip(a2, X[XR.Phi2_lo, i], X[XR.Phi2_hi, i])
                X[XR.Phi0_hat, i] = a0
                X[XR.Phi1_hat, i] = a1
                X[XR.Phi2_hat, i] = a2
        I[IR.theta_d, i] = D[DR.theta_d0, i]
        I[IR.dtheta_d, i] = D[DR.theta_d1, i]
        I[IR.tau_d, i] = D[DR.tau_d0, i]
        I[IR.e_theta, i] = eth
        I[IR.e_q, i] = D[DR.e_q0, i]
        I[IR.s_theta, i] = sth
        I[IR.s_q, i] = D[DR.s_q0, i]
        I[IR.tau_f_hat, i] = tf
        I[IR.phi, i] = phi
        I[IR.J_hat, i] = X[XR.J_hat, i]
        I[IR.Phi0_hat, i] = X[XR.Phi0_hat, i] * X[XR.coulomb, i]
        I[IR.Phi1_hat, i] = X[XR.Phi1_hat, i]
        I[IR.Phi2_hat, i] = X[XR.Phi2_hat, i]
    X[XR.started, 0] = 1.0
    if adapt:
        gproj = opt[OI.project_gamma_q] != 0.0
        if comp:
            # composite law: least-squares step of the adapted γ̂_q (control/composite.py)
            CM.link_update(CO, CF, WY, PL, PL0, AIX, PT, CV, G3[GR.gamma_q], T)
            if gproj:
                for c in range(np_):
                    G3[GR.gamma_q, c] = _clip(G3[GR.gamma_q, c], G3[GR.lo, c], G3[GR.hi, c])
        else:
            # γ̂_q ← γ̂_q + T γ̂̇_q, then the box and the consistency projection
            for c in range(np_):
                gc = G3[GR.gamma_q, c] + T * G3[GR.dot, c]
                if gproj:
                    gc = _clip(gc, G3[GR.lo, c], G3[GR.hi, c])
                G3[GR.gamma_q, c] = gc
        _consistent_model(tree, G3[GR.gamma_q], AB, MO, PW)
    if comp:
        for i in range(n):
            CF[CM.CF_.u_prev, i] = D[DR.u, i]
        CF[CM.CF_.started, 0] = 1.0
    _payload_internals(G3[GR.gamma_q], PI0, MO, AB, I)


@kernel
def _consistent_model(tree, gam, AB, MO, PW):
    """Project each adapted body's γ̂ onto the consistent set (inertial.py); sync the model tree."""
    n = AB.shape[1]
    for bd in range(n):
        if AB[AR.on, bd] == 0.0:
            continue
        pb = gam[10 * bd:10 * bd + 10]
        if MO[M_CONS] == 1.0:
            if IN.project_body(pb, AB[AR.m_ref, bd], AB[AR.L, bd], AB[AR.delta, bd], PW[0], PW[1]):
                MO[M_NPROJ] += 1.0
        elif MO[M_CONS] == 2.0:  # composite law: only the second moments change (inertial.py)
            if IN.project_body_second_moments(pb, AB[AR.m_ref, bd], AB[AR.L, bd], AB[AR.delta, bd], PW[0],
                                              PW[1]):
                MO[M_NPROJ] += 1.0
        if MO[M_MODEL] != 0.0:
            IN.write_body_inertial(pb, bd, tree.mass, tree.com, tree.Ic)


@kernel
def _payload_internals(gam, PI0, MO, AB, I):
    """Learned payload on the tool body: Δm = m̂ − m₀, c = Δh/Δm (tool joint frame).

    c is reported once Δm ≥ 5 % of the tool body's nominal mass (0 before: the centre of mass of
    a vanishing mass is not defined and would spike where Δm crosses zero).
    """
    b = int(MO[M_TOOL])
    off = 10 * b
    dm = gam[off] - PI0[off]
    I[IR.payload_mass, 0] = dm
    ok = dm >= 0.05 * AB[A_MREF, b]
    I[IR.payload_com_x, 0] = (gam[off + 1] - PI0[off + 1]) / dm if ok else 0.0
    I[IR.payload_com_y, 0] = (gam[off + 2] - PI0[off + 2]) / dm if ok else 0.0
    I[IR.payload_com_z, 0] = (gam[off + 3] - PI0[off + 3]) / dm if ok else 0.0


@kernel
def _adaptive_entry0(buf, ints, meas, ref, raw):
    """Packed-buffer entry point of :func:`_adaptive_step` (fast dispatch)."""
    L = LAYOUT
    _adaptive_step(unpack_tree(buf, ints), view2(buf, ints, S_P, L.P), view2(buf, ints, S_FP, L.fp),
                   view1(buf, ints, S_OPT, L.opt), meas, ref, view2(buf, ints, S_X, L.X),
                   view2(buf, ints, S_G3, L.G3), view2(buf, ints, S_D, L.D), view3(buf, ints, S_W5, L.W5),
                   view2(buf, ints, S_LW, L.LW), view3(buf, ints, S_J2, L.J2), seg_all(buf, ints, S_JW),
                   view3(buf, ints, S_YJ, L.Yj), view2(buf, ints, S_I, L.I), view3(buf, ints, S_GB, L.GB),
                   view2(buf, ints, S_AB, L.AB), view1(buf, ints, S_MO, L.MO), view3(buf, ints, S_PW, L.PW),
                   view1(buf, ints, S_PI0, L.PI0), view2(buf, ints, S_R2, L.R2), raw,
                   view1(buf, ints, S_CO, L.CO), view2(buf, ints, S_CR, L.CR), view2(buf, ints, S_CF, L.CF),
                   view2(buf, ints, S_PL, L.PL), view2(buf, ints, S_PL0, L.PL0),
                   view2(buf, ints, S_PT, L.PT), view3(buf, ints, S_PF, L.PF), view3(buf, ints, S_PFL, L.PFL),
                   view3(buf, ints, S_WY, L.WY), view3(buf, ints, S_CJ, L.CJ), view2(buf, ints, S_CV, L.CV),
                   view1(buf, ints, S_AIX, L.AIX))


#: the step with the delay predictor, and the compiled loop's kernel (one factory: control/packed_step.py)
_adaptive_entry, _adaptive_compiled = packed_entry_points(_adaptive_entry0, "_adaptive", LAYOUT, u=("D", DR.u),
                                                          tau_f_hat=("I", IR.tau_f_hat), raw=True)


def _regressor_jet_item(tree):
    """rbd.slotine_li_regressor_jet_into (C3's Y_q jet), which C3's kernel reaches late in its
    compile: a cold run's helper compiles it first (compiler/warmup.py)."""
    from numba import typeof
    from numba.core import types

    a2 = types.Array(types.float64, 2, "C")
    return rbd.slotine_li_regressor_jet_into, (typeof(tree), a2, a2, a2, a2, types.Array(types.float64, 3, "C"))


warmup.compile_first(__name__, _regressor_jet_item)
