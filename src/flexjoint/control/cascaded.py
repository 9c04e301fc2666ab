r"""Controller 2: cascaded state feedback with integrator terms and known parameters (Sec. III).

Implements SPEC §2–§3 (Remark 4) exactly, at every sample k (period T):

1. q = θ − K⁻¹τ,  q̇ = θ̇ − K⁻¹τ̇
2. q̈ = M⁻¹(τ − C q̇ − g)                               (rbd.crba, rbd.bias, Cholesky)
3. M q⃛ = τ̇ − (∂RNEA/∂q) q̇ − (∂RNEA/∂q̇) q̈            (order-1 rbd.rnea_jet, same factor)
4. e_q⁽ⁱ⁾ = q_d⁽ⁱ⁾ − q⁽ⁱ⁾, v_q⁽ⁱ⁾ = q_d⁽ⁱ⁺¹⁾ + Λe_q⁽ⁱ⁾, s_q⁽ⁱ⁾ = e_q⁽ⁱ⁺¹⁾ + Λe_q⁽ⁱ⁾
5. (22) τ_d = s_m F(q, q̇, v_q, v̇_q) + K_q s_q, F = M a + C(q,w) v + g (Slotine–Li)
6. τ̇_d, τ̈_d exact by Taylor-mode jets of F along (q, q̇, v_q, v̇_q)(t) (order 2; the math of
   rbd.slotine_li_jet: the one jet kernel rbd.fused_jet, with the controller's work buffer);
   (23) θ_d⁽ⁱ⁾ = q_d⁽ⁱ⁾ + K⁻¹τ_d⁽ⁱ⁾
7. e_θ = θ_d − θ, ė_θ = θ̇_d − θ̇, s_θ = ė_θ + Λe_θ, v̇_θ = θ̈_d + Λė_θ, e_τ = τ_d − τ,
   ė_τ = τ̇_d − τ̇
8. φ ← φ + T s_θ (17); friction observer; (16)
   u = J v̇_θ + K_I S(φ) + K_P e_θ + K_D ė_θ + K_T K⁻¹e_τ + K_S K⁻¹ė_τ + τ_d + s_f τ̂_f

``s_m`` = ``model_scale`` (paper Fig. 5), ``s_f`` = ``friction_scale`` (Fig. 6).

Options
-------
derivatives : ``"exact"`` (default) or ``"numerical"``
    ``"numerical"``: τ̇_d and τ̈_d by backward differences of τ_d in time, each followed by a
    first-order low-pass ``y += α(x − y)``, ``α = 1 − exp(−2π f_c T)``, ``f_c =
    derivative_cutoff_hz`` (default 100 Hz; ``inf`` = no filter, pure differences). τ̈_d is the
    filtered difference of the *filtered* τ̇_d. At the first sample after ``reset`` both are 0
    (no history). q̈ and q⃛ are then not needed (not computed).
eps, saturation : S(φ) of (17)
    ``eps = inf`` (default): S(φ) = φ (the paper's choice). ``saturation="paper"``: S = φ if
    |φ| ≤ ε else 0 (discontinuous; outside the proof). ``"smooth"``: S = ε tanh(φ/ε)
    (continuous, odd, slope 1 at 0). φ itself always integrates s_θ.
friction_compensation : bool
    τ̂_f = σ₀ẑ + σ₁(θ̇ − Ψẑ) + f_vθ̇ with the identified (nominal) parameters, Ψ and the observer
    ż = θ̇ − Ψẑ driven by the *measured* θ̇, τ; ẑ advanced by the exact exponential step.
    As in SPEC step 8, the observer is updated first and τ̂_f uses the updated ẑ_k+1
    (``observer_timing=1``; 0 = the sample's ẑ_k, 0.5 = the exact half step, mean of the hold
    interval). On ``ideal`` (periodic, 10 s) the e_θ RMSE is ~2e-5° with 1, ~3e-5° with 0.5
    and ~4e-5° with 0: the prediction best offsets the observer's lag and the hold.
monitor : bool
    Log the Lyapunov function W of SPEC §2 (scalar internal ``W``; needs M(q), one CRBA).

Internals: ``theta_d, dtheta_d, tau_d, e_theta, e_q, s_theta, s_q, tau_f_hat, phi`` (+ ``W``).
State: ``phi`` [rad s], ``z_hat`` [rad] (+ numerical-derivative history).
"""

from __future__ import annotations

import dataclasses
from collections import namedtuple
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..robot import rbd
from ..compiler import warmup
from ..compiler.kernels import kernel
from . import delay as DL
from . import gains as G
from ..compiler.packed import N, Packed, layout, layout_shapes, seg_all, segment_ids, view1, view2, view3
from ..robot.rbd import fused_jet, fused_jet_work_size, unpack_tree
from .base import Controller, as_measurement_buffer
from .gains.defaults import default_cascaded_gains, default_predictor_samples, gains_source_of, resolve_cascaded_gains
from .kernels import lugre_compensation, saturate_phi
from .options import ControllerOptions, delay_option, option, rate_option
from .packed_step import packed_entry_points

__all__ = ["CascadedController", "CascadedOptions"]

# Packed layout. Each 2-D segment's rows (and opt's entries) have names: the kernels index them
# by name (``P[PR.k_P, i]``, ``D[DR.theta_d1, i]``, below) and read like SPEC §3; the row numbers
# (``_KP``, ``D_THD1``) are derived from the same names.
#: rows of P: per-joint parameters (gains of (16), J, K, Λ, ε of S(φ))
Params = namedtuple("Params", "J K k_I k_P k_D k_T k_S k_q lam eps")
#: entries of opt (scalars; flags 0.0/1.0): T, s_m, s_f, S(φ) mode, numerical derivatives,
#: friction compensation, monitor W, α of the derivative filter, observer timing, integrator="e_theta"
Options = namedtuple("Options", "T model_scale friction_scale saturation numerical friction monitor alpha "
                                "observer_timing integrate_e")
#: rows of X: state — φ, ẑ, numerical-derivative history (τ_d, filtered τ̇_d, τ̈_d, sample count in
#: column 0), previous e_θ and the started flag (column 0) of integrator="e_theta"
State = namedtuple("State", "phi z_hat tau_d_prev dtau_d_f ddtau_d_f count e_theta_prev started")
#: rows of D: the signals of one sample (q…q⃛, e_q⁽⁰⁻³⁾, v_q⁽⁰⁻³⁾, s_q⁽⁰⁻²⁾, τ_d⁽⁰⁻²⁾, θ_d⁽⁰⁻²⁾, Ψ, τ̂_f,
#: u, scratch)
Work = namedtuple("Work", "q dq ddq d3q e_q0 e_q1 e_q2 e_q3 v_q0 v_q1 v_q2 v_q3 s_q0 s_q1 s_q2 "
                          "tau_d0 tau_d1 tau_d2 theta_d0 theta_d1 theta_d2 psi tau_f u tmp")
#: rows of I: internals (the first 9 are INTERNALS), W (column 0)
Internals = namedtuple("Internals", "theta_d dtheta_d tau_d e_theta e_q s_theta s_q tau_f_hat phi W")
_J, _K, _KI, _KP, _KD, _KT, _KS, _KQ, _LAM, _EPS = range(len(Params._fields))
_T, _MS, _FS, _SAT, _DER, _FRIC, _MON, _ALPHA, _OBS, _INT = range(len(Options._fields))
N_P, N_OPT, N_X = len(Params._fields), len(Options._fields), len(State._fields)
X_PHI, X_Z, X_TDP, X_DTF, X_DDTF, X_CNT, X_EP, X_INIT = range(N_X)
(D_Q, D_DQ, D_DDQ, D_D3Q, D_E0, D_E1, D_E2, D_E3, D_V0, D_V1, D_V2, D_V3, D_S0, D_S1, D_S2,
 D_TD0, D_TD1, D_TD2, D_THD0, D_THD1, D_THD2, D_PSI, D_TF, D_U, D_TMP) = range(len(Work._fields))
N_D = len(Work._fields)
INTERNALS = Internals._fields[:9]
(I_THD, I_DTHD, I_TD, I_ETH, I_EQ, I_STH, I_SQ, I_TF, I_PHI, I_W) = range(len(Internals._fields))
N_I = len(Internals._fields)
#: the packed segments after the tree (compiler.packed.Packed), in order, and their shapes (N: n
#: joints; (): sized at allocation); S_<NAME> is each one's segment number
LAYOUT = layout("CascadedLayout", P=(N_P, N), fp=(7, N), opt=(N_OPT,), X=(N_X, N), D=(N_D, N), W5=(5, 3, N),
                I=(N_I, N), LW=(N, N), JW=(), J2=(4, 2, N), J1=(5, 1, N), end=(1,), DP=())
SEGMENTS = LAYOUT._fields
(S_P, S_FP, S_OPT, S_X, S_D, S_W5, S_I, S_LW, S_JW, S_J2, S_J1, S_END, S_DP) = segment_ids(SEGMENTS)
#: the row numbers by name, for the kernels: ``P[PR.k_P, i]`` is K_P of joint i, ``D[DR.theta_d1, i]``
#: is θ̇_d of joint i (numba folds these global constants: the same code as literal row numbers)
PR, OI, XR, DR, IR = (t(*range(len(t._fields))) for t in (Params, Options, State, Work, Internals))


def link_work_size(n: int) -> int:
    """Length of the work buffer JW of :func:`link_signals` (the jets', then the CRBA's and bias's)."""
    return max(fused_jet_work_size(n), rbd.mass_bias_work_size(n))


@kernel
def _link_accelerations(tree, q, dq, tau, dtau, M, tmp, ddq, d3q, J2, JW):
    """q̈ = M⁻¹(τ − C q̇ − g) and q⃛ (SPEC §3.3) into ``ddq``, ``d3q``; ``M`` (n, n) is left
    holding the Cholesky factor of M(q). The jet work JW serves the CRBA and the bias first
    (:func:`rbd.mass_bias_ws`: it is free until the jerk's jet uses it), so it is
    :func:`link_work_size` long."""
    n = q.shape[0]
    rbd.mass_bias_ws(tree, q, dq, M, tmp, JW)
    rbd.cholesky_factor_into(M)
    for i in range(n):
        tmp[i] = tau[i] - tmp[i]
    rbd.cholesky_factored_solve_into(M, tmp, ddq)
    rbd.cholesky_factored_solve_into(M, rbd.jerk_rhs_into(tree, q, dq, ddq, dtau, J2, JW, tmp), d3q)


@kernel
def link_signals(tree, K, lam, meas, ref, exact, D, W5, LW, J2, JW):
    """Steps 1–4 of SPEC §3 into D (q…q⃛, e_q⁽⁰⁻³⁾, v_q⁽⁰⁻³⁾, s_q⁽⁰⁻²⁾) and the jets into W5.

    W5[0..3] are the order-2 jets (q, w = q̇, v = v_q, a = v̇_q) for rbd's ``*_jet`` kernels.
    q̈ and q⃛ share one CRBA + Cholesky factor (LW (n, n) = M, then its factor); J2 (4, 2, n)
    holds the order-1 jets (q, q̇), (q̇, q̈), (q̈, 0) and the RNEA jet for q⃛, SPEC §3.3, as
    rbd.link_jerk does (jet by :func:`rbd.fused_jet` with work JW). With ``exact = False``
    q̈ = q⃛ = 0 are not computed.
    """
    n = K.shape[0]
    th = meas[0]
    tau = meas[1]
    dth = meas[2]
    dtau = meas[3]
    q = D[DR.q]
    dq = D[DR.dq]
    ddq = D[DR.ddq]
    d3q = D[DR.d3q]
    tmp = D[DR.tmp]
    for i in range(n):
        q[i] = th[i] - tau[i] / K[i]
        dq[i] = dth[i] - dtau[i] / K[i]
    if exact:
        _link_accelerations(tree, q, dq, tau, dtau, LW, tmp, ddq, d3q, J2, JW)
    else:
        for i in range(n):
            ddq[i] = 0.0
            d3q[i] = 0.0
    for i in range(n):
        e0 = ref[0, i] - q[i]
        e1 = ref[1, i] - dq[i]
        e2 = ref[2, i] - ddq[i]
        e3 = ref[3, i] - d3q[i]
        L = lam[i]
        D[DR.e_q0, i] = e0
        D[DR.e_q1, i] = e1
        D[DR.e_q2, i] = e2
        D[DR.e_q3, i] = e3
        D[DR.v_q0, i] = ref[1, i] + L * e0
        D[DR.v_q1, i] = ref[2, i] + L * e1
        D[DR.v_q2, i] = ref[3, i] + L * e2
        D[DR.v_q3, i] = ref[4, i] + L * e3
        D[DR.s_q0, i] = e1 + L * e0
        D[DR.s_q1, i] = e2 + L * e1
        D[DR.s_q2, i] = e3 + L * e2
        # jets: x[k] = x^(k)/k!
        W5[0, 0, i] = q[i]
        W5[0, 1, i] = dq[i]
        W5[0, 2, i] = 0.5 * ddq[i]
        W5[1, 0, i] = dq[i]
        W5[1, 1, i] = ddq[i]
        W5[1, 2, i] = 0.5 * d3q[i]
        W5[2, 0, i] = D[DR.v_q0, i]
        W5[2, 1, i] = D[DR.v_q1, i]
        W5[2, 2, i] = 0.5 * D[DR.v_q2, i]
        W5[3, 0, i] = D[DR.v_q1, i]
        W5[3, 1, i] = D[DR.v_q2, i]
        W5[3, 2, i] = 0.5 * D[DR.v_q3, i]


@kernel
def _cascaded_signals(tree, P, opt, meas, ref, X, D, W5, LW, J2, J1, JW, commit):
    """Steps 1–6: q…q⃛, errors, τ_d⁽⁰⁻²⁾ and θ_d⁽⁰⁻²⁾ into D (numerical mode: uses/updates X)."""
    n = P.shape[1]
    K = P[PR.K]
    exact = opt[OI.numerical] == 0.0
    link_signals(tree, K, P[PR.lam], meas, ref, exact, D, W5, LW, J2, JW)
    ms = opt[OI.model_scale]
    if exact:
        # F = M v̇_q + C(q, q̇) v_q + g and its derivatives along the jets (the order-2 jet W5[4])
        fused_jet(tree, W5[0], W5[1], W5[2], W5[3], True, W5[4], JW)
        for i in range(n):
            kq = P[PR.k_q, i]
            D[DR.tau_d0, i] = ms * W5[4, 0, i] + kq * D[DR.s_q0, i]
            D[DR.tau_d1, i] = ms * W5[4, 1, i] + kq * D[DR.s_q1, i]
            D[DR.tau_d2, i] = ms * 2.0 * W5[4, 2, i] + kq * D[DR.s_q2, i]
    else:
        # order-0 jet only
        for k in range(5):
            for i in range(n):
                J1[k, 0, i] = W5[k, 0, i]
        fused_jet(tree, J1[0], J1[1], J1[2], J1[3], True, J1[4], JW)
        T = opt[OI.T]
        a = opt[OI.alpha]
        first = X[XR.count, 0] == 0.0
        for i in range(n):
            td = ms * J1[4, 0, i] + P[PR.k_q, i] * D[DR.s_q0, i]
            D[DR.tau_d0, i] = td
            if first:
                y1 = 0.0
                y2 = 0.0
            else:
                y1o = X[XR.dtau_d_f, i]
                y1 = y1o + a * ((td - X[XR.tau_d_prev, i]) / T - y1o)
                y2 = X[XR.ddtau_d_f, i] + a * ((y1 - y1o) / T - X[XR.ddtau_d_f, i])
                if X[XR.count, 0] == 1.0:
                    y2 = 0.0  # the first difference of τ̇_d is not defined yet
            D[DR.tau_d1, i] = y1
            D[DR.tau_d2, i] = y2
            if commit:
                X[XR.tau_d_prev, i] = td
                X[XR.dtau_d_f, i] = y1
                X[XR.ddtau_d_f, i] = y2
        if commit:
            X[XR.count, 0] += 1.0
    for i in range(n):
        # (23) θ_d⁽ⁱ⁾ = q_d⁽ⁱ⁾ + K⁻¹τ_d⁽ⁱ⁾
        iK = 1.0 / K[i]
        D[DR.theta_d0, i] = ref[0, i] + iK * D[DR.tau_d0, i]
        D[DR.theta_d1, i] = ref[1, i] + iK * D[DR.tau_d1, i]
        D[DR.theta_d2, i] = ref[2, i] + iK * D[DR.tau_d2, i]


@njit(cache=True, inline="always")
def joint_core(D, meas, i, L, T, phi, e_prev, started, integrate_e):
    """The per-joint core of C2's and C3's laws (SPEC §3): from D's desired rows and the
    measurement (rows θ, τ, θ̇, τ̇), e_θ, ė_θ, s_θ = ė_θ + Λe_θ, v̇_θ = θ̈_d + Λė_θ, e_τ, ė_τ, and
    the integrator φ ← φ + T s_θ (``integrate_e``: φ = e_θ − e_θ(0) + Λ∫e_θ, integrator="e_theta",
    with ``e_prev`` the previous e_θ) written back into ``phi[i]``.
    Returns (e_θ, ė_θ, s_θ, v̇_θ, e_τ, ė_τ, φ)."""
    eth = D[DR.theta_d0, i] - meas[0, i]
    deth = D[DR.theta_d1, i] - meas[2, i]
    sth = deth + L * eth
    dvth = D[DR.theta_d2, i] + L * deth
    etau = D[DR.tau_d0, i] - meas[1, i]
    detau = D[DR.tau_d1, i] - meas[3, i]
    if integrate_e:
        ep = e_prev[i] if started else eth
        ph = phi[i] + (eth - ep) + T * L * eth
        e_prev[i] = eth
    else:
        ph = phi[i] + T * sth
    phi[i] = ph
    return eth, deth, sth, dvth, etau, detau, ph


@kernel
def _quadratic_in_mass(tree, q, dq, s, M, b, wk):
    """sᵀ M(q) s, with M(q) by :func:`rbd.mass_bias_ws` into the work ``M`` (n, n), ``b`` (n,), ``wk``.

    Called at the end of a step, when the link work (the Cholesky factor of M), the bias row
    and the jet work are free again."""
    n = q.shape[0]
    rbd.mass_bias_ws(tree, q, dq, M, b, wk)
    acc = 0.0
    for i in range(n):
        for j in range(n):
            acc += s[i] * M[i, j] * s[j]
    return acc


@kernel
def _cascaded_step(tree, P, fp, opt, meas, ref, X, D, W5, LW, J2, J1, JW, I):
    """One sample of Controller 2 (SPEC §3 steps 1–8); u into D's row u, internals into I."""
    n = P.shape[1]
    _cascaded_signals(tree, P, opt, meas, ref, X, D, W5, LW, J2, J1, JW, True)
    tau = meas[1]
    dth = meas[2]
    T = opt[OI.T]
    # friction observer and compensation (Ψ, τ̂_f into D rows)
    if opt[OI.friction] != 0.0:
        lugre_compensation(fp, X[XR.z_hat], dth, tau, T, opt[OI.observer_timing], D[DR.tau_f], D[DR.psi])
    else:
        for i in range(n):
            D[DR.tau_f, i] = 0.0
    fs = opt[OI.friction_scale]
    sat = int(opt[OI.saturation])
    Wv = 0.0
    phi_x = X[XR.phi]  # rows taken once (a view made in the loop costs reference counts per joint)
    ep_x = X[XR.e_theta_prev]
    started = X[XR.started, 0] != 0.0
    integrate_e = opt[OI.integrate_e] != 0.0
    for i in range(n):
        K = P[PR.K, i]
        L = P[PR.lam, i]
        eth, deth, sth, dvth, etau, detau, phi = joint_core(D, meas, i, L, T, phi_x, ep_x, started, integrate_e)
        S = saturate_phi(phi, P[PR.eps, i], sat)
        tf = fs * D[DR.tau_f, i]
        # (16) u = J v̇_θ + K_I S(φ) + K_P e_θ + K_D ė_θ + K_T K⁻¹e_τ + K_S K⁻¹ė_τ + τ_d + s_f τ̂_f
        D[DR.u, i] = (P[PR.J, i] * dvth + P[PR.k_I, i] * S + P[PR.k_P, i] * eth + P[PR.k_D, i] * deth
                      + P[PR.k_T, i] / K * etau + P[PR.k_S, i] / K * detau + D[DR.tau_d0, i] + tf)
        I[IR.theta_d, i] = D[DR.theta_d0, i]
        I[IR.dtheta_d, i] = D[DR.theta_d1, i]
        I[IR.tau_d, i] = D[DR.tau_d0, i]
        I[IR.e_theta, i] = eth
        I[IR.e_q, i] = D[DR.e_q0, i]
        I[IR.s_theta, i] = sth
        I[IR.s_q, i] = D[DR.s_q0, i]
        I[IR.tau_f_hat, i] = tf
        I[IR.phi, i] = phi
        if opt[OI.monitor] != 0.0:
            a = K / (P[PR.k_T, i] + K)
            d = eth - D[DR.e_q0, i]
            e0 = D[DR.e_q0, i]
            Wv += (0.5 * a * P[PR.J, i] * sth * sth + 0.5 * K * d * d
                   + 0.5 * a * (P[PR.k_P, i] + L * P[PR.k_D, i] + L * P[PR.k_S, i]) * eth * eth
                   + P[PR.k_q, i] * L * e0 * e0 + 0.5 * a * P[PR.k_I, i] * S * S)
    X[XR.started, 0] = 1.0
    if opt[OI.monitor] != 0.0:
        I[IR.W, 0] = Wv + 0.5 * _quadratic_in_mass(tree, D[DR.q], D[DR.dq], D[DR.s_q0], LW, D[DR.tmp], JW)


@kernel
def _cascaded_entry0(buf, ints, meas, ref):
    """Packed-buffer entry point of :func:`_cascaded_step` (4 array arguments: fast dispatch)."""
    L = LAYOUT
    _cascaded_step(unpack_tree(buf, ints), view2(buf, ints, S_P, L.P), view2(buf, ints, S_FP, L.fp),
                   view1(buf, ints, S_OPT, L.opt), meas, ref, view2(buf, ints, S_X, L.X),
                   view2(buf, ints, S_D, L.D), view3(buf, ints, S_W5, L.W5), view2(buf, ints, S_LW, L.LW),
                   view3(buf, ints, S_J2, L.J2), view3(buf, ints, S_J1, L.J1), seg_all(buf, ints, S_JW),
                   view2(buf, ints, S_I, L.I))


#: the step with the delay predictor, and the compiled loop's kernel (one factory: control/packed_step.py)
_cascaded_entry, _cascaded_compiled = packed_entry_points(_cascaded_entry0, "_cascaded", LAYOUT, u=("D", D_U),
                                                          tau_f_hat=("I", I_TF))


def _sym_jet_item(tree):
    """rbd.fused_jet with ``sym`` = literal True (the Slotine–Li jet), which C2's kernel reaches late
    in its compile: a cold run's helper compiles it first (compiler/warmup.py)."""
    from numba import typeof
    from numba.core import types

    a2 = types.Array(types.float64, 2, "C")
    return fused_jet, (typeof(tree), a2, a2, a2, a2, types.literal(True), a2, types.Array(types.float64, 1, "C"))


warmup.compile_first(__name__, _sym_jet_item)


@dataclass(frozen=True)
class CascadedOptions(ControllerOptions):
    """Options of :class:`CascadedController` (Controller 2)."""

    rate_hz: float = rate_option()
    derivatives: str = option("exact", "how dtau_d, ddtau_d are obtained: exact Taylor-mode RNEA jets, or "
                                        "filtered backward differences of tau_d", choices=("exact", "numerical"))
    derivative_cutoff_hz: float = option(100.0, "low-pass cut-off of the numerical derivatives (inf: none)",
                                         unit="Hz", lo=0.0, lo_open=True, allow_inf=True)
    eps: float = option(np.inf, "epsilon of the integrator saturation S(phi) (inf: no saturation, S(phi) = phi)",
                        unit="rad s", lo=0.0, lo_open=True, allow_inf=True)
    saturation: str = option("paper", "kind of S(phi) for a finite eps: the paper's cut-off or a smooth "
                                      "eps tanh(phi/eps)", choices=("paper", "smooth"))
    model_scale: float = option(1.0, "factor on F, the model part of tau_d (paper Fig. 5: 1.0, 0.8, 0.6, 0.4)",
                                lo=0.0)
    friction_scale: float = option(1.0, "factor on tau_f_hat (paper Fig. 6: 1.0, 0.7, 0.3, 0)", lo=0.0)
    friction_compensation: bool = option(True, "add tau_f_hat (LuGre with observer)")
    observer_timing: float = option(1.0, "where in the hold interval z_hat is evaluated for tau_f_hat "
                                         "(0: the sample, 1: the updated state, the SPEC order)", lo=0.0, hi=1.0)
    monitor: bool = option(False, "log the Lyapunov function W (internal 'W')")
    integrator: str = option("s_theta", "how phi is formed: phi += T s_theta (the paper), or "
                                        "e_theta - e_theta(0) + lam int e_theta (no steady-state error with a "
                                        "wrong model)", choices=("s_theta", "e_theta"))
    delay_samples: int = delay_option()


class CascadedController(Controller):
    """Controller 2 of the paper (cascaded state feedback with integrator terms), SPEC §2–§3.

    Parameters
    ----------
    model : RobotModel
        Nominal robot (its dynamics, J, K and identified friction are used).
    gains : CascadedGains or mapping, optional
        Default: the robot file's gains (miro3: Table II) or the documented pole placement of
        :func:`flexjoint.control.gains.defaults.default_cascaded_gains`.
    options : CascadedOptions, optional
        The options (default: :class:`CascadedOptions`' defaults; each field documents itself).
        With the default gains and neither ``options`` nor a ``delay_samples`` keyword,
        ``delay_samples`` is the horizon the default design assumes
        (:func:`flexjoint.control.gains.defaults.default_predictor_samples`: 0 unless a joint's
        elastic mode lies above the derivative filters).
    **kwargs
        Options by name (the :class:`CascadedOptions` fields), replacing those of ``options``.

    Notes
    -----
    ``integrator``: ``"s_theta"`` (default, the paper): φ ← φ + T s_θ with s_θ = ė_θ + Λe_θ and
    ė_θ = θ̇_d − θ̇ from the model-based θ̇_d (SPEC §3); ``"e_theta"``: φ = e_θ − e_θ(0) + Λ∫e_θ,
    identical when ė_θ is exact. With a wrong model (an unknown payload) the model-based q̈ is not
    zero at rest, θ̇_d carries a constant bias, and ``"s_theta"`` settles at e_θ = −bias/Λ (a
    steady-state error); ``"e_theta"`` removes it.
    """

    name = "cascaded"
    _compiled_kernel = staticmethod(_cascaded_compiled)
    _entry = staticmethod(_cascaded_entry)
    options_class = CascadedOptions
    OPTIONS = CascadedOptions.names()

    def __init__(self, model, gains=None, options: CascadedOptions | None = None, **kwargs):
        o = self.options = CascadedOptions.from_kwargs(options, **kwargs)
        super().__init__(model, o.rate_hz)
        if gains is None:
            self.gains, self.gains_source = default_cascaded_gains(model)
            if options is None and "delay_samples" not in kwargs:
                # the default design may rely on the predictor's phase lead (control/rigid_gains.py)
                pred = default_predictor_samples(model)
                if pred:
                    o = self.options = dataclasses.replace(o, delay_samples=pred)
                    self.gains_source += f"; cascaded controller: delay_samples = {pred} (the design's predictor)"
        else:
            self.gains, self.gains_source = resolve_cascaded_gains(model, gains), gains_source_of(model, gains)
        self.delay_samples = o.delay_samples
        g = self.gains
        self.derivatives = o.derivatives
        self.derivative_cutoff_hz = o.derivative_cutoff_hz
        self.eps = o.eps
        self.saturation = o.saturation
        self.model_scale = o.model_scale
        self.friction_scale = o.friction_scale
        self.friction_compensation = o.friction_compensation
        self.observer_timing = o.observer_timing
        self.monitor = o.monitor
        self.integrator = o.integrator
        self.condition25 = G.condition25(g, model.K)

        n = self.n
        self._pk = Packed(model.tree, layout_shapes(LAYOUT, n, JW=(link_work_size(n),),
                                                    DP=(DL.segment_size(n, self.delay_samples),)))
        V = self._pk.views
        self._dp = V["DP"]
        DL.init_segment(self._dp, n, self.delay_samples, self.T, model.J, model.K)
        self._P, self._X, self._D, self._W5, self._opt = V["P"], V["X"], V["D"], V["W5"], V["opt"]
        self._LW, self._J2, self._J1, self._JW = V["LW"], V["J2"], V["J1"], V["JW"]
        self._P[...] = np.stack([
            np.asarray(model.J, float), np.asarray(model.K, float), g.k_I, g.k_P, g.k_D, g.k_T,
            g.k_S, g.k_q, g.lam, np.full(n, self.eps)])
        V["fp"][...] = self.fp
        self.fp = V["fp"]
        sat_mode = 0 if np.isinf(self.eps) else (1 if self.saturation == "paper" else 2)
        fc = self.derivative_cutoff_hz
        alpha = 1.0 if np.isinf(fc) else 1.0 - np.exp(-2.0 * np.pi * fc * self.T)
        self._opt[...] = [self.T, self.model_scale, self.friction_scale, sat_mode,
                          0.0 if self.derivatives == "exact" else 1.0,
                          1.0 if self.friction_compensation else 0.0,
                          1.0 if self.monitor else 0.0, alpha, self.observer_timing,
                          1.0 if self.integrator == "e_theta" else 0.0]
        self._make_internals(INTERNALS, V["I"])
        self._u = self._D[D_U]
        if self.monitor:
            self.internals["W"] = self._I[I_W, 0:1].reshape(())
        self._state_views = {"phi": self._X[X_PHI], "z_hat": self._X[X_Z]}
        if self.derivatives == "numerical":
            self._state_views.update(tau_d_prev=self._X[X_TDP], dtau_d_filtered=self._X[X_DTF],
                                     ddtau_d_filtered=self._X[X_DDTF])
        self.reset()

    def _reset_state(self):
        self._X[...] = 0.0
        self._D[...] = 0.0
        self._W5[...] = 0.0
        self._I[...] = 0.0

    def derivatives_at(self, measurement, reference) -> dict[str, np.ndarray]:
        """Signals of SPEC §3 steps 1–6 at one sample, without changing the state (for tests).

        Parameters
        ----------
        measurement : Measurement or (4, n) array_like
            θ [rad], τ [N m], θ̇ [rad/s], τ̇ [N m/s] of the sample.
        reference : (5, n) array_like
            Reference jets q_d, q̇_d, …, q_d⁽⁴⁾ [rad, rad/s, ...].

        Returns
        -------
        dict
            ``q, dq, ddq, d3q`` (link), ``e_q`` (4, n) = e_q⁽⁰⁻³⁾, ``v_q`` (4, n), ``s_q`` (3, n),
            ``tau_d`` (3, n) = τ_d, τ̇_d, τ̈_d, ``theta_d`` (3, n) = θ_d, θ̇_d, θ̈_d.
        """
        D = np.zeros_like(self._D)
        W5 = np.zeros_like(self._W5)
        X = self._X.copy()
        _cascaded_signals(self.tree, self._P, self._opt, as_measurement_buffer(measurement, self.n),
                          np.ascontiguousarray(reference, float), X, D, W5, np.zeros_like(self._LW),
                          np.zeros_like(self._J2), np.zeros_like(self._J1), np.zeros_like(self._JW), False)
        return _signals_dict(D)

    def describe(self) -> dict:
        """JSON-able description (name, gains, options, condition (25), notes)."""
        c = self.condition25
        return {
            **self._describe_head(),
            "condition25": {"rhs": c.rhs.tolist(), "k_q": c.k_q.tolist(),
                            "margin": c.margin.tolist(), "holds": bool(c.all_hold)},
            "options": {**self.options.to_dict(),  # (JSON: inf as None; S(phi) = phi when eps is inf)
                        "derivative_cutoff_hz": (None if np.isinf(self.derivative_cutoff_hz)
                                                 else self.derivative_cutoff_hz),
                        "eps": None if np.isinf(self.eps) else self.eps,
                        "saturation": "none (S = phi)" if np.isinf(self.eps) else self.saturation},
            "notes": ("tau_d, dtau_d, ddtau_d exact by Taylor-mode RNEA jets" if self.derivatives == "exact"
                      else "dtau_d, ddtau_d by filtered backward differences of tau_d"),
        }


def _signals_dict(D):
    return {
        "q": D[D_Q].copy(), "dq": D[D_DQ].copy(), "ddq": D[D_DDQ].copy(), "d3q": D[D_D3Q].copy(),
        "e_q": D[D_E0:D_E3 + 1].copy(), "v_q": D[D_V0:D_V3 + 1].copy(),
        "s_q": D[D_S0:D_S2 + 1].copy(),
        "tau_d": D[D_TD0:D_TD2 + 1].copy(), "theta_d": D[D_THD0:D_THD2 + 1].copy(),
    }
