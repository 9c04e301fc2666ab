r"""Numba rigid-body dynamics kernels for revolute kinematic trees (package; one idea per module).

Fast, allocation-light ``@njit(cache=True)`` kernels for the hot path of the simulator and of
the controllers (3 kHz). Pinocchio is the *reference* (tests only); no kernel calls it.

Layout
------
==============  ===================================================================
module          what it holds
==============  ===================================================================
``tree``        :class:`Tree` and its dynamic parameters π (``tree_params`` …)
``rnea``        plain RNEA, bias, gravity, Slotine–Li by polarisation
``crba``        joint-space inertia M(q) (CRBA), M and the bias from one pass
``aba``         forward dynamics (articulated-body algorithm; CRBA variant)
``cholesky``    small dense Cholesky factor / solves
``energy``      kinetic and potential energy
``jets``        the Taylor-mode RNEA / Slotine–Li kernel :func:`fused_jet`, link jerk
``regressors``  Y (RNEA) and Y_q (Slotine–Li) regressors and their jets
==============  ===================================================================

Every public name is importable from here (``from flexjoint.robot.rbd import rnea``).

Symbols (SPEC §1, §3)
---------------------
========  =========  ==================================================================
symbol    shape      meaning [unit]
========  =========  ==================================================================
n         --         number of (revolute, 1-dof) joints
q         (n,)       link positions [rad]
v, w      (n,)       link velocities [rad/s] (``w`` = first velocity slot of Slotine–Li)
a         (n,)       link accelerations [rad/s²]
tau       (n,)       joint torques [N m]
M         (n, n)     joint-space inertia matrix M(q) [kg m²]            (2)
C(q,w)v   (n,)       Christoffel-consistent Coriolis/centrifugal torque [N m]  (2)
g         (n,)       gravity torque g(q) = dV/dq [N m]                  (2)
F         (n,)       Slotine–Li F(q,w,v,a) = M a + C(q,w) v + g [N m]     (22), SPEC §3.5
Y         (n, 10n)   joint-torque regressor, Y π = RNEA(q, v, a) [N m / param unit]
Y_q       (n, 10n)   Slotine–Li regressor, Y_q π = F(q, w, v, a)          (40), (44)
π         (10n,)     dynamic parameters per body, Pinocchio order
                     [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]
                     (inertia about the joint origin, joint-frame axes) [kg, kg m, kg m²]
========  =========  ==================================================================

Conventions
-----------
* Joint frames follow Pinocchio: ``oMi = oMparent · jointPlacement_i · exp(axis_i q_i)``,
  so joint ``i``'s frame relative to its parent's is the rotation ``R0_i Rot(axis_i, q_i)`` and
  the translation ``p0_i``. Joints are numbered so that ``parent[i] < i`` (-1 = base).
* Spatial vectors are (linear, angular) at the joint-frame origin in joint-frame axes, as in
  Pinocchio's local-frame RNEA; the base acceleration is ``-gravity``.
* Taylor jets (DESIGN.md): ``x[k] = x^(k)(t) / k!``, shape ``(K+1, n)``; the argument curves
  are independent (a velocity jet need not be the derivative of the position jet).

Hot-path use
------------
Every public kernel is an ``njit`` function taking a :class:`Tree`, so numba-compiled callers
call them directly (no Python dispatch). ``*_into`` variants write into a caller-owned ``out``.
Calling from Python adds the numba dispatch cost (about 1–3 µs, mostly unboxing the Tree).
Constant flags are passed through :func:`tree._nl` (a runtime int): numba would otherwise compile
one specialisation per literal constant.
"""

from __future__ import annotations

from .aba import (aba, aba_into, fd_crba_workspace, fd_workspace, forward_dynamics,
                  forward_dynamics_crba_ws, forward_dynamics_into, forward_dynamics_ws)
from .cholesky import cholesky_factor_into, cholesky_factored_solve_into, cholesky_solve_into
from .energy import kinetic_energy, potential_energy
from .jets import (JET_K1, fused_jet, fused_jet_work_size, jerk_rhs_into, jet_work_size, link_jerk, link_jerk_into,
                   rnea_jet, rnea_jet_into, slotine_li_jet, slotine_li_jet_into)
from .regressors import (regressor, regressor_jet_work_size, regressor_ws, slotine_li_regressor, slotine_li_regressor_jet,
                         slotine_li_regressor_jet_into, slotine_li_regressor_jet_ws)
from .crba import crba, crba_into, mass_bias_work_size, mass_bias_ws
from .rnea import bias, bias_into, gravity_torque, gravity_torque_into, rnea, rnea_into, slotine_li, slotine_li_into
from .tree import Tree, tree_from_params, tree_from_pinocchio, tree_params, tree_with_point_mass, unpack_tree

__all__ = [
    "Tree",
    "tree_from_pinocchio",
    "tree_with_point_mass",
    "unpack_tree",
    "tree_params",
    "tree_from_params",
    "rnea",
    "rnea_into",
    "crba",
    "crba_into",
    "bias",
    "bias_into",
    "mass_bias_ws",
    "mass_bias_work_size",
    "gravity_torque",
    "gravity_torque_into",
    "forward_dynamics",
    "forward_dynamics_into",
    "forward_dynamics_ws",
    "fd_workspace",
    "forward_dynamics_crba_ws",
    "fd_crba_workspace",
    "aba",
    "aba_into",
    "kinetic_energy",
    "potential_energy",
    "rnea_jet",
    "rnea_jet_into",
    "slotine_li",
    "slotine_li_into",
    "slotine_li_jet",
    "slotine_li_jet_into",
    "fused_jet",
    "fused_jet_work_size",
    "jet_work_size",
    "JET_K1",
    "link_jerk",
    "jerk_rhs_into",
    "link_jerk_into",
    "regressor",
    "regressor_ws",
    "slotine_li_regressor",
    "slotine_li_regressor_jet",
    "slotine_li_regressor_jet_into",
    "slotine_li_regressor_jet_ws",
    "regressor_jet_work_size",
    "cholesky_solve_into",
    "cholesky_factor_into",
    "cholesky_factored_solve_into",
]
