r"""Controller 3's numba kernels: the packed layout (named rows) and one sample of the law.

The law (SPEC §4 with corrections; in full in docs/controllers.md, "C3's law in full"):
C2's link signals, the regressor jet, (44) τ̂_d and θ̂_d, the friction observers (38) and τ̂_f
(37), (34) u, then the update laws (46) by explicit Euler and the projections. The Python side
(options, validation, :class:`~flexjoint.control.adaptive.AdaptiveController`) is in
``control/adaptive.py``; every packed row has a name (``Params``, ``Options``, ``State``,
``Estimates``, ``Bodies``, ``Internals``) and the kernels take the buffers apart with the accessors
below, so ``p.k_P[i]`` is K_P of joint i and ``x.Phi0_hat[i]`` is Φ̂₀ of joint i.
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from ..robot import rbd
from ..robot.friction import lugre_psi
from ..sim.loop import compiled_runner
from . import delay as DL
from . import inertial as IN
from .base import runtime_flag, saturate_phi, seg1, seg2, seg3, seg_all, segment_ids, unpack_tree, zstep
from .cascaded import N_D, link_signals, work

#: rows of P: per-joint parameters — C2's gains, J, K, Λ, ε; the effective adaptation gains
#: Γ_θ, Γ₀, Γ₁, Γ₂ (friction_gain_metric applied); κ of z1_observer="scaled" [1/s]
Params = namedtuple("Params", "J K k_I k_P k_D k_T k_S k_q lam eps gamma_theta gamma_0 gamma_1 gamma_2 kappa")
#: entries of opt (scalars; flags 0.0/1.0): T, Γ_q, S(φ) mode, friction compensation, box projection
#: of Ĵ/Φ̂, box projection of γ̂_q, adaptation, ι (friction_injection), ẑ₁ form (0 corrected, 1 paper,
#: 2 scaled), integrator="e_theta", max κ, low-pass α of the ẑ₁ injection (0 = off), bound of the ẑ₁
#: injection [rad/s] (0 = off), psi_source="desired", observer_velocity="desired"
Options = namedtuple("Options", "T gamma_q saturation friction project project_gamma_q adapt injection z1_form "
                                "integrate_e kappa_max inj_alpha inj_bound psi_desired velocity_desired")
#: rows of X: state (φ̂, ẑ₀, ẑ₁, Ĵ, Φ̂₀, Φ̂₁, Φ̂₂), the boxes of Ĵ, Φ̂₀₋₂ (lower, then upper), the
#: previous e_θ and the started flag (column 0) of integrator="e_theta", the ẑ₁ injection's low-pass
State = namedtuple("State", "phi z0_hat z1_hat J_hat Phi0_hat Phi1_hat Phi2_hat J_lo Phi0_lo Phi1_lo Phi2_lo "
                            "J_hi Phi0_hi Phi1_hi Phi2_hi e_theta_prev started inj_lp")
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
#: packed segments after the tree (base.Packed), in order; S_<NAME> is each one's segment number
SEGMENTS = ("P", "fp", "opt", "X", "G3", "D", "W5", "Yj", "I", "LW", "JW", "J2", "GB", "AB", "MO", "PW", "PI0",
            "R2", "end", "DP")
(S_P, S_FP, S_OPT, S_X, S_G3, S_D, S_W5, S_YJ, S_I, S_LW, S_JW, S_J2, S_GB, S_AB, S_MO, S_PW, S_PI0, S_R2,
 S_END, S_DP) = segment_ids(SEGMENTS)

# row numbers from the same names (Python side)
N_P, N_OPT, N_X, N_I = len(Params._fields), len(Options._fields), len(State._fields), len(Internals._fields)
_J, _K, _KI, _KP, _KD, _KT, _KS, _KQ, _LAM, _EPS, _GT, _G0, _G1, _G2, _KAP = range(N_P)
(_T, _GQ, _SAT, _FRIC, _PROJ, _GPROJ, _ADAPT, _INJ, _Z1P, _INT, _KAPPA, _LPA, _IBND, _PSID,
 _OBSV) = range(N_OPT)
X_PHI, X_Z0, X_Z1, X_JH, X_P0, X_P1, X_P2 = range(7)
X_LO, X_HI = State._fields.index("J_lo"), State._fields.index("J_hi")  # boxes of rows X_JH..X_P2
X_EP, X_INIT, X_LP = range(15, N_X)
G_GAM, G_LO, G_HI, G_DOT, G_DDOT = range(len(Estimates._fields))
A_ON, A_MREF, A_L, A_DEL, A_W = range(len(Bodies._fields))
_R_PAY = len(INTERNALS)  # first payload row of I
# MO entries: model terms from γ̂_q (1) or nominal (0), consistency projection on, tool body,
# number of consistency projections so far
M_MODEL, M_CONS, M_TOOL, M_NPROJ = range(4)


@njit(cache=True, inline="always")
def params(P):
    """The rows of P by name (views)."""
    return Params(P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9], P[10], P[11], P[12], P[13], P[14])


@njit(cache=True, inline="always")
def options(o):
    """The entries of opt by name."""
    return Options(o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], o[8], o[9], o[10], o[11], o[12], o[13], o[14])


@njit(cache=True, inline="always")
def state(X):
    """The rows of X by name (views)."""
    return State(X[0], X[1], X[2], X[3], X[4], X[5], X[6], X[7], X[8], X[9], X[10], X[11], X[12], X[13], X[14],
                 X[15], X[16], X[17])


@njit(cache=True, inline="always")
def estimates(G3):
    """The rows of G3 by name (views)."""
    return Estimates(G3[0], G3[1], G3[2], G3[3], G3[4])


@njit(cache=True, inline="always")
def bodies(AB):
    """The rows of AB by name (views)."""
    return Bodies(AB[0], AB[1], AB[2], AB[3], AB[4])


@njit(cache=True, inline="always")
def internals(I):
    """The rows of I by name (views)."""
    return Internals(I[0], I[1], I[2], I[3], I[4], I[5], I[6], I[7], I[8], I[9], I[10], I[11], I[12], I[13],
                     I[14], I[15], I[16])


@njit(cache=True)
def _adaptive_signals(tree, P, opt, meas, ref, G3, D, W5, LW, J2, JW, Yj, GB, AB, R2):
    """Link signals, regressor jet, γ̂̇/γ̂̈ (into G3) and τ̂_d⁽⁰⁻²⁾, θ̂_d⁽⁰⁻²⁾ (into D).

    ``tree`` carries the model C3 uses for q̈, q⃛ (the current γ̂_q, or the nominal model);
    γ̂̇ = Γ_b Y_bᵀ (w s_q) per adapted body b with the gain blocks GB (n, 10, 10) (R2 (2, 10) work).
    """
    n = P.shape[1]
    np_ = G3.shape[1]
    p = params(P)
    o = options(opt)
    g = estimates(G3)
    ab = bodies(AB)
    w = work(D)
    K = p.K
    link_signals(tree, K, p.lam, meas, ref, runtime_flag(True), D, W5, LW, J2, JW)
    rbd.slotine_li_regressor_jet_into(tree, W5[0], W5[1], W5[2], W5[3], Yj)
    adapt = o.adapt != 0.0
    gam = g.gamma_q
    gd = g.dot
    gdd = g.ddot
    sq = w.s_q0
    dsq = w.s_q1
    wq = ab.w
    # γ̂̇_q = Γ Y_qᵀ s_q, γ̂̈_q = Γ (Ẏ_qᵀ s_q + Y_qᵀ ṡ_q) per adapted body (s_q weighted by w)
    for bd in range(n):
        off = 10 * bd
        if not adapt or ab.on[bd] == 0.0:
            for c in range(10):
                gd[off + c] = 0.0
                gdd[off + c] = 0.0
            continue
        for c in range(10):
            a = 0.0
            b = 0.0
            for i in range(n):
                a += Yj[0, i, off + c] * wq[i] * sq[i]
                b += (Yj[1, i, off + c] * sq[i] + Yj[0, i, off + c] * dsq[i]) * wq[i]
            R2[0, c] = a
            R2[1, c] = b
        Gb = GB[bd]
        for r in range(10):
            a = 0.0
            b = 0.0
            for c in range(10):
                a += Gb[r, c] * R2[0, c]
                b += Gb[r, c] * R2[1, c]
            gd[off + r] = a
            gdd[off + r] = b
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
        kq = p.k_q[i]
        w.tau_d0[i] = f0 + kq * w.s_q0[i]
        w.tau_d1[i] = f1 + kq * w.s_q1[i]
        w.tau_d2[i] = f2 + kq * w.s_q2[i]
        iK = 1.0 / K[i]
        w.theta_d0[i] = ref[0, i] + iK * w.tau_d0[i]
        w.theta_d1[i] = ref[1, i] + iK * w.tau_d1[i]
        w.theta_d2[i] = ref[2, i] + iK * w.tau_d2[i]


@njit(cache=True)
def _clip(x, lo, hi):
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(cache=True)
def _adaptive_step(tree, P, fp, opt, meas, ref, X, G3, D, W5, LW, J2, JW, Yj, I, GB, AB, MO, PW, PI0, R2):
    """One sample of Controller 3; u into D's row u, internals into I, state X/G3 advanced."""
    n = P.shape[1]
    np_ = G3.shape[1]
    _adaptive_signals(tree, P, opt, meas, ref, G3, D, W5, LW, J2, JW, Yj, GB, AB, R2)
    p = params(P)
    o = options(opt)
    x = state(X)
    g = estimates(G3)
    w = work(D)
    out = internals(I)
    th = meas[0]
    tau = meas[1]
    dth = meas[2]
    dtau = meas[3]
    T = o.T
    sat = int(o.saturation)
    fric = o.friction != 0.0
    adapt = o.adapt != 0.0
    proj = o.project != 0.0
    for i in range(n):
        K = p.K[i]
        L = p.lam[i]
        eth = w.theta_d0[i] - th[i]
        deth = w.theta_d1[i] - dth[i]
        sth = deth + L * eth
        dvth = w.theta_d2[i] + L * deth
        etau = w.tau_d0[i] - tau[i]
        detau = w.tau_d1[i] - dtau[i]
        if o.integrate_e != 0.0:
            # φ = e_θ − e_θ(0) + Λ∫e_θ (integrator="e_theta")
            ep = x.e_theta_prev[i] if x.started[0] != 0.0 else eth
            phi = x.phi[i] + (eth - ep) + T * L * eth
            x.e_theta_prev[i] = eth
        else:
            phi = x.phi[i] + T * sth
        x.phi[i] = phi
        S = saturate_phi(phi, p.eps[i], sat)
        Jh = x.J_hat[i]
        tf = 0.0
        psi = 0.0
        vf = 0.0
        if fric:
            if o.psi_desired != 0.0:
                # psi_source="desired": Ψ from θ̂̇_d and τ̂_d instead of the measured θ̇, τ
                psi = lugre_psi(fp, i, w.theta_d1[i], w.tau_d0[i])
            else:
                psi = lugre_psi(fp, i, dth[i], tau[i])
            # observer_velocity="desired": the friction model runs on θ̂̇_d instead of the measured θ̇
            vel = w.theta_d1[i] if o.velocity_desired != 0.0 else dth[i]
            si = o.injection * sth
            # (38) ẑ̇₀ = θ̇ − Ψẑ₀ + ιŝ_θ
            z0 = zstep(x.z0_hat[i], vel + si, psi, T)
            # ẑ̇₁ = θ̇ − Ψẑ₁ − j₁ with j₁ = Ψŝ_θ (SPEC, corrected), ŝ_θ (paper) or (Ψ/κ)ŝ_θ (scaled),
            # then optionally low-passed and bounded (control/stability.py analyses each form)
            zmode = int(o.z1_form)
            if zmode == 1:
                j1 = si
            elif zmode == 2:
                j1 = psi / p.kappa[i] * si
            else:
                j1 = psi * si
            if o.inj_alpha > 0.0:
                j1 = x.inj_lp[i] + o.inj_alpha * (j1 - x.inj_lp[i])
                x.inj_lp[i] = j1
            if o.inj_bound > 0.0:
                j1 = _clip(j1, -o.inj_bound, o.inj_bound)
            z1 = zstep(x.z1_hat[i], vel - j1, psi, T)
            x.z0_hat[i] = z0
            x.z1_hat[i] = z1
            vf = vel + si  # = v̂_θ for injection 1 (paper), θ̇ for 0
            # (37) τ̂_f = Φ̂₀ẑ₀ − Φ̂₁Ψẑ₁ + Φ̂₂v̂_θ
            tf = x.Phi0_hat[i] * z0 - x.Phi1_hat[i] * psi * z1 + x.Phi2_hat[i] * vf
        # (34) u = Ĵ v̂̇_θ + K_I S(φ̂) + K_P ê_θ + K_D ê̇_θ + K_T K⁻¹ê_τ + K_S K⁻¹ê̇_τ + τ̂_d + τ̂_f
        w.u[i] = (Jh * dvth + p.k_I[i] * S + p.k_P[i] * eth + p.k_D[i] * deth
                  + p.k_T[i] / K * etau + p.k_S[i] / K * detau + w.tau_d0[i] + tf)
        if adapt:
            # (46) with w = A⁻¹K ŝ_θ: Ĵ̇ = Γ_θ v̂̇_θ w, Φ̂̇₀ = Γ₀ ẑ₀ w, Φ̂̇₁ = −Γ₁ Ψ ẑ₁ w, Φ̂̇₂ = Γ₂ v̂_θ w
            wa = K / (p.k_T[i] + K) * sth
            Jn = Jh + T * p.gamma_theta[i] * dvth * wa
            if proj:
                Jn = _clip(Jn, x.J_lo[i], x.J_hi[i])
            x.J_hat[i] = Jn
            if fric:
                a0 = x.Phi0_hat[i] + T * p.gamma_0[i] * x.z0_hat[i] * wa
                a1 = x.Phi1_hat[i] - T * p.gamma_1[i] * psi * x.z1_hat[i] * wa
                a2 = x.Phi2_hat[i] + T * p.gamma_2[i] * vf * wa
                if proj:
                    a0 = _clip(a0, x.Phi0_lo[i], x.Phi0_hi[i])
                    a1 = _clip(a1, x.Phi1_lo[i], x.Phi1_hi[i])
                    a2 = _clip(a2, x.Phi2_lo[i], x.Phi2_hi[i])
                x.Phi0_hat[i] = a0
                x.Phi1_hat[i] = a1
                x.Phi2_hat[i] = a2
        out.theta_d[i] = w.theta_d0[i]
        out.dtheta_d[i] = w.theta_d1[i]
        out.tau_d[i] = w.tau_d0[i]
        out.e_theta[i] = eth
        out.e_q[i] = w.e_q0[i]
        out.s_theta[i] = sth
        out.s_q[i] = w.s_q0[i]
        out.tau_f_hat[i] = tf
        out.phi[i] = phi
        out.J_hat[i] = x.J_hat[i]
        out.Phi0_hat[i] = x.Phi0_hat[i]
        out.Phi1_hat[i] = x.Phi1_hat[i]
        out.Phi2_hat[i] = x.Phi2_hat[i]
    x.started[0] = 1.0
    if adapt:
        # γ̂_q ← γ̂_q + T γ̂̇_q, then the box and the consistency projection
        gproj = o.project_gamma_q != 0.0
        for c in range(np_):
            gc = g.gamma_q[c] + T * g.dot[c]
            if gproj:
                gc = _clip(gc, g.lo[c], g.hi[c])
            g.gamma_q[c] = gc
        _consistent_model(tree, g.gamma_q, AB, MO, PW)
    _payload_internals(g.gamma_q, PI0, MO, AB, I)


@njit(cache=True)
def _consistent_model(tree, gam, AB, MO, PW):
    """Project each adapted body's γ̂ onto the consistent set (inertial.py); sync the model tree."""
    n = AB.shape[1]
    ab = bodies(AB)
    for bd in range(n):
        if ab.on[bd] == 0.0:
            continue
        pb = gam[10 * bd:10 * bd + 10]
        if MO[M_CONS] != 0.0:
            if IN.project_body(pb, ab.m_ref[bd], ab.L[bd], ab.delta[bd], PW[0], PW[1]):
                MO[M_NPROJ] += 1.0
        if MO[M_MODEL] != 0.0:
            IN.write_body_inertial(pb, bd, tree.mass, tree.com, tree.Ic)


@njit(cache=True)
def _payload_internals(gam, PI0, MO, AB, I):
    """Learned payload on the tool body: Δm = m̂ − m₀, c = Δh/Δm (tool joint frame).

    c is reported once Δm ≥ 5 % of the tool body's nominal mass (0 before: the centre of mass of
    a vanishing mass is not defined and would spike where Δm crosses zero).
    """
    b = int(MO[M_TOOL])
    off = 10 * b
    out = internals(I)
    dm = gam[off] - PI0[off]
    out.payload_mass[0] = dm
    ok = dm >= 0.05 * AB[A_MREF, b]
    out.payload_com_x[0] = (gam[off + 1] - PI0[off + 1]) / dm if ok else 0.0
    out.payload_com_y[0] = (gam[off + 2] - PI0[off + 2]) / dm if ok else 0.0
    out.payload_com_z[0] = (gam[off + 3] - PI0[off + 3]) / dm if ok else 0.0


@njit(cache=True, inline="always")
def _adaptive_entry(buf, ints, meas, ref):
    """Packed-buffer entry point: the delay predictor (control/delay.py) if declared, then the step."""
    dp = DL.predictor_segment(buf, ints)
    if dp[0] == 0.0:
        _adaptive_entry0(buf, ints, meas, ref)
    else:
        n = ints[0]
        _adaptive_entry0(buf, ints, DL.predict(dp, n, meas, ref), ref)
        DL.record(dp, n, work(seg2(buf, ints, S_D, N_D, n)).u, internals(seg2(buf, ints, S_I, N_I, n)).tau_f_hat)


@njit(cache=True)
def _adaptive_entry0(buf, ints, meas, ref):
    """Packed-buffer entry point of :func:`_adaptive_step` (fast dispatch)."""
    n = ints[0]
    p = 10 * n
    _adaptive_step(unpack_tree(buf, ints), seg2(buf, ints, S_P, N_P, n), seg2(buf, ints, S_FP, 7, n),
                   seg1(buf, ints, S_OPT, N_OPT), meas, ref, seg2(buf, ints, S_X, N_X, n),
                   seg2(buf, ints, S_G3, 5, p), seg2(buf, ints, S_D, N_D, n), seg3(buf, ints, S_W5, 5, 3, n),
                   seg2(buf, ints, S_LW, n, n), seg3(buf, ints, S_J2, 4, 2, n), seg_all(buf, ints, S_JW),
                   seg3(buf, ints, S_YJ, 3, n, p), seg2(buf, ints, S_I, N_I, n), seg3(buf, ints, S_GB, n, 10, 10),
                   seg2(buf, ints, S_AB, 5, n), seg1(buf, ints, S_MO, 4), seg3(buf, ints, S_PW, 2, 4, 4),
                   seg1(buf, ints, S_PI0, p), seg2(buf, ints, S_R2, 2, 10))


@njit(cache=True, inline="always")
def _adaptive_compiled(t, meas, ref, u, state):
    """Kernel of the compiled loop (:class:`flexjoint.sim.loop.CompiledStep`): same as ``step``."""
    buf, ints, uv = state
    _adaptive_entry(buf, ints, meas, ref)
    for i in range(u.shape[0]):
        u[i] = uv[i]


#: the compiled loop with this module's kernel (one runner pattern: flexjoint.sim.loop.compiled_runner)
_run_adaptive = compiled_runner(_adaptive_compiled)
