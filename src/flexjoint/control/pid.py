r"""Controller 1: motor-side PID with LuGre friction compensation (baseline, SPEC §5).

    θ_d = q_d + K⁻¹ g(q_d),   θ̇_d = q̇_d + K⁻¹ ġ(q_d),   ġ = (∂g/∂q) q̇_d
    u = k_P e_θ + k_I ∫e_θ dt + k_D ė_θ + g(q_d) + s_f τ̂_f,   e_θ = θ_d − θ,  ė_θ = θ̇_d − θ̇

No link-side feedback (no use of τ except inside the friction model's h_z and Ψ). θ̇_d is the
exact time derivative of θ_d along the reference: ġ by a first-order Taylor-mode RNEA jet of
g(q_d(t)) with zero velocity/acceleration curves (rbd.fused_jet, the jet kernel of rbd.rnea_jet), so ė_θ is
the true error rate (q̇_d alone would leave a velocity error K⁻¹ġ on gravity-loaded joints).

Gains: by default :func:`flexjoint.control.gains.pid_gains` with ``m = diag M(q_home)`` and the
cascaded controller's default gains as the reference (same integrator time constant and
bandwidth as Controller 2's dominant poles; the rule text is in ``describe()["gains"]["rule"]``).
∫e_θ is integrated as ``∫ ← ∫ + T e_θ`` before u is evaluated (same order as φ in Controller 2).
Friction observer and compensation as in Controller 2 (identified parameters, measured θ̇, τ,
exact exponential step, τ̂_f with the updated ẑ).

Internals: ``theta_d, dtheta_d, tau_d (= g(q_d)), e_theta, e_q, tau_f_hat, phi (= ∫e_θ)``.
State: ``phi`` [rad s], ``z_hat`` [rad].
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..compiler.kernels import kernel
from . import delay as DL
from . import gains as G
from ..compiler.packed import N, Packed, layout, layout_shapes, seg_all, segment_ids, view1, view2, view3
from ..robot.rbd import fused_jet, fused_jet_work_size, unpack_tree
from .base import Controller
from .gains.defaults import default_cascaded_gains, resolve_cascaded_gains
from .kernels import lugre_compensation
from .options import ControllerOptions, delay_option, option, rate_option
from .packed_step import packed_entry_points

__all__ = ["PIDController", "PIDOptions"]

# Packed layout: named rows (the kernel indexes them by name: ``P[PR.k_P, i]``).
#: rows of P: per-joint stiffness K and PID gains
Params = namedtuple("Params", "K k_P k_I k_D")
#: entries of opt: T, friction compensation flag, s_f (friction_scale), observer timing
Options = namedtuple("Options", "T friction friction_scale observer_timing")
#: rows of X: state ∫e_θ (phi), ẑ
State = namedtuple("State", "phi z_hat")
#: rows of I: the internals
Internals = namedtuple("Internals", "theta_d dtheta_d tau_d e_theta e_q tau_f_hat phi")
INTERNALS = Internals._fields
W_TF, W_PSI = 6, 7  # rows of the work W (8, n): τ̂_f, Ψ
#: the packed segments after the tree (compiler.packed.Packed), in order, and their shapes (N: n
#: joints; (): sized at allocation); S_<NAME> is each one's segment number
LAYOUT = layout("PIDLayout", P=(len(Params._fields), N), fp=(7, N), opt=(len(Options._fields),),
                X=(len(State._fields), N), W=(8, N), I=(len(INTERNALS), N), u=(N,), J3=(3, 2, N), JW=(), end=(1,),
                DP=())
SEGMENTS = LAYOUT._fields
S_P, S_FP, S_OPT, S_X, S_W, S_I, S_U, S_J3, S_JW, S_END, S_DP = segment_ids(SEGMENTS)
_K, _KP, _KI, _KD = range(len(Params._fields))
_T, _FRIC, _FS, _OBS = range(len(Options._fields))
#: the row numbers by name, for the kernel (``P[PR.k_P, i]``; numba folds these global constants)
PR, OI, XR, IR = (t(*range(len(t._fields))) for t in (Params, Options, State, Internals))


@kernel
def _pid_step(tree, P, fp, opt, meas, ref, X, W, J3, JW, I, u):
    """One PID sample. W (8, n) work: rows W_TF τ̂_f, W_PSI Ψ; J3 (3, 2, n): q_d jet, zero jet, g jet."""
    n = P.shape[1]
    th = meas[0]
    tau = meas[1]
    dth = meas[2]
    dtau = meas[3]
    T = opt[OI.T]
    for i in range(n):
        J3[0, 0, i] = ref[0, i]
        J3[0, 1, i] = ref[1, i]
        J3[1, 0, i] = 0.0
        J3[1, 1, i] = 0.0
    # g(q_d(t)) and its rate: RNEA jet with zero velocity and acceleration curves
    fused_jet(tree, J3[0], J3[1], J3[1], J3[1], False, J3[2], JW)
    if opt[OI.friction] != 0.0:
        lugre_compensation(fp, X[XR.z_hat], dth, tau, T, opt[OI.observer_timing], W[W_TF], W[W_PSI])
    else:
        for i in range(n):
            W[W_TF, i] = 0.0
    for i in range(n):
        K = P[PR.K, i]
        g = J3[2, 0, i]
        # θ_d = q_d + K⁻¹g(q_d), θ̇_d = q̇_d + K⁻¹ġ
        thd = ref[0, i] + g / K
        dthd = ref[1, i] + J3[2, 1, i] / K
        eth = thd - th[i]
        deth = dthd - dth[i]
        integ = X[XR.phi, i] + T * eth
        X[XR.phi, i] = integ
        tf = opt[OI.friction_scale] * W[W_TF, i]
        # u = k_P e_θ + k_I ∫e_θ + k_D ė_θ + g(q_d) + s_f τ̂_f
        u[i] = P[PR.k_P, i] * eth + P[PR.k_I, i] * integ + P[PR.k_D, i] * deth + g + tf
        I[IR.theta_d, i] = thd
        I[IR.dtheta_d, i] = dthd
        I[IR.tau_d, i] = g
        I[IR.e_theta, i] = eth
        I[IR.e_q, i] = ref[0, i] - (th[i] - tau[i] / K)
        I[IR.tau_f_hat, i] = tf
        I[IR.phi, i] = integ


@kernel
def _pid_entry0(buf, ints, meas, ref):
    """Packed-buffer entry point of :func:`_pid_step` (fast dispatch)."""
    L = LAYOUT
    _pid_step(unpack_tree(buf, ints), view2(buf, ints, S_P, L.P), view2(buf, ints, S_FP, L.fp),
              view1(buf, ints, S_OPT, L.opt), meas, ref, view2(buf, ints, S_X, L.X), view2(buf, ints, S_W, L.W),
              view3(buf, ints, S_J3, L.J3), seg_all(buf, ints, S_JW), view2(buf, ints, S_I, L.I),
              view1(buf, ints, S_U, L.u))


#: the step with the delay predictor, and the compiled loop's kernel (one factory: control/packed_step.py)
_pid_entry, _pid_compiled = packed_entry_points(_pid_entry0, "_pid", LAYOUT, u=("u", 0), tau_f_hat=("I", IR.tau_f_hat))


@dataclass(frozen=True)
class PIDOptions(ControllerOptions):
    """Options of :class:`PIDController` (Controller 1)."""

    rate_hz: float = rate_option()
    friction_compensation: bool = option(True, "add the LuGre friction compensation s_f tau_f_hat")
    friction_scale: float = option(1.0, "factor s_f on tau_f_hat", lo=0.0)
    observer_timing: float = option(1.0, "where in the hold interval z_hat is evaluated for tau_f_hat "
                                         "(0: the sample, 1: the updated state)", lo=0.0, hi=1.0)
    zeta: float = option(1.0, "damping ratio of the gain rule's dominant pair", lo=0.0, lo_open=True)
    delay_samples: int = delay_option()


class PIDController(Controller):
    """Controller 1: motor PID + gravity feed-forward at q_d + LuGre compensation (SPEC §5).

    Parameters
    ----------
    model : RobotModel
        Nominal robot.
    gains : PIDGains, mapping {k_P, k_I, k_D}, CascadedGains, or None
        PID gains; a :class:`CascadedGains` (or None: the cascaded defaults) is taken as the
        reference of the :func:`gains.pid_gains` rule.
    options : PIDOptions, optional
        The options (default: :class:`PIDOptions`' defaults).
    **kwargs
        Options by name (:class:`PIDOptions` fields: ``rate_hz``, ``friction_compensation``,
        ``friction_scale``, ``observer_timing``, ``zeta``, ``delay_samples``), replacing those of
        ``options``.
    """

    name = "pid"
    _compiled_kernel = staticmethod(_pid_compiled)
    _entry = staticmethod(_pid_entry)
    options_class = PIDOptions
    OPTIONS = PIDOptions.names()

    def __init__(self, model, gains=None, options: PIDOptions | None = None, **kwargs):
        o = self.options = PIDOptions.from_kwargs(options, **kwargs)
        super().__init__(model, o.rate_hz)
        self.delay_samples = o.delay_samples
        n = self.n
        self.zeta = o.zeta
        if isinstance(gains, G.PIDGains):
            pg, src = gains, "user"
        elif isinstance(gains, Mapping) and set(gains) <= {"k_P", "k_I", "k_D"}:
            missing = [f for f in ("k_P", "k_I", "k_D") if f not in gains]
            if missing:
                raise ValueError(f"PID gains: missing fields {missing}; expected k_P, k_I, k_D")
            try:
                pg = G.PIDGains(**{f: np.broadcast_to(np.asarray(gains[f], float), (n,)).copy()
                                   for f in ("k_P", "k_I", "k_D")}, rule="user-given")
            except ValueError as e:
                raise ValueError(f"PID gains: {e}") from None
            src = "user"
        else:
            if gains is None:
                ref, rsrc = default_cascaded_gains(model)
            else:
                ref, rsrc = resolve_cascaded_gains(model, gains), "user cascaded gains"
            md = np.diag(model.M(model.q_home))
            pg = G.pid_gains(model.J, md, model.K, ref, zeta=self.zeta)
            src = f"gains.pid_gains rule with reference cascaded gains from {rsrc}"
        if pg.n != n:
            raise ValueError(f"PID gains have n = {pg.n} joints, robot {model.name!r} has {n}")
        self.gains, self.gains_source = pg, src
        self.friction_compensation = o.friction_compensation
        self.friction_scale = o.friction_scale
        self.observer_timing = o.observer_timing
        self._pk = Packed(model.tree, layout_shapes(LAYOUT, n, JW=(fused_jet_work_size(n),),
                                                    DP=(DL.segment_size(n, self.delay_samples),)))
        V = self._pk.views
        self._dp = V["DP"]
        DL.init_segment(self._dp, n, self.delay_samples, self.T, model.J, model.K)
        self._P, self._X, self._W, self._u, self._opt = V["P"], V["X"], V["W"], V["u"], V["opt"]
        self._P[...] = np.stack([np.asarray(model.K, float), pg.k_P, pg.k_I, pg.k_D])
        V["fp"][...] = self.fp
        self.fp = V["fp"]
        self._opt[...] = [self.T, 1.0 if self.friction_compensation else 0.0, self.friction_scale,
                          self.observer_timing]
        self._make_internals(INTERNALS, V["I"])
        self._state_views = {"phi": self._X[0], "z_hat": self._X[1]}
        self.reset()

    def _reset_state(self):
        self._X[...] = 0.0
        self._W[...] = 0.0
        self._u[...] = 0.0

    def describe(self) -> dict:
        """JSON-able description (name, gains with the rule text, options)."""
        return {
            **self._describe_head(),
            "options": self.options.to_dict(),
            "notes": "theta_d = q_d + K^-1 g(q_d); dtheta_d = dq_d + K^-1 dg/dt exact (RNEA jet); "
                     "no link-side feedback",
        }
