"""The elastic-joint plant: continuous dynamics (1)–(3), (5)–(6) and their integration.

State ``x = [theta, dtheta, q, dq, z]`` (5n,): motor angle and velocity (link-side units), link
angle and velocity, LuGre bristle state. Input ``u`` (n,) motor torque [Nm], held over a sample.

    J θ̈ = u − τ − τ_f,   τ = K (θ − q),   M(q) q̈ + C(q, q̇) q̇ + g(q) = τ,
    ż = θ̇ − Ψ z,   τ_f = σ₀ z + σ₁ ż + f_v θ̇,   Ψ = σ₀ |θ̇| / h_z(θ̇, τ)

Integration: classical RK4 on the full state with ``n_sub`` sub-steps per control period. The
bristle state is stiff (Ψ up to ~10³ 1/s); RK4 is stable for Ψ h < 2.78, so the number of
sub-steps is raised, per sample, until Ψ_max h ≤ 1 (Ψ_max from the current velocities with a
safety factor). Accuracy is checked against scipy's Radau at rtol 1e-10 in the tests.

Coulomb + viscous friction (for comparison) uses τ_f = h_z tanh(θ̇ / v_eps) + f_v θ̇ with
``v_eps = 1e-3`` rad/s — a smoothed sign so that the ODE is integrable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..robot import rbd
from ..robot.friction import lugre_hz
from ..robot.model import RobotModel
from ..compiler.kernels import kernel
from ..robot.rbd.aba import aba_core

__all__ = ["Plant", "plant_rhs", "plant_step", "plant_step_ws", "plant_workspace"]

V_EPS = 1e-3  # rad/s, smoothing velocity of the Coulomb + viscous model


@njit(cache=True)
def plant_rhs(tree, J, K, fp, fkind, friction_on, x, u, dx):
    """Write ẋ into ``dx`` for state ``x`` and held input ``u`` (see module docstring).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree.
    J, K : (n,) float64
        Motor inertia [kg m², link side] and joint stiffness [N m/rad].
    fp : (7, n) float64
        Packed LuGre parameters (``LuGreParams.packed``).
    fkind : (n,) int
        Friction model per joint: 0 = LuGre, otherwise Coulomb + viscous.
    friction_on : bool
        False switches friction off (energy checks).
    x : (5n,) float64
        State ``[theta, dtheta, q, dq, z]``.
    u : (n,) float64
        Motor torque, held over the sample [N m].
    dx : (5n,) float64
        Receives ẋ.
    """
    n = J.shape[0]
    _plant_rhs_ws(tree, J, K, fp, fkind, friction_on, x, u, dx, np.empty(n), np.empty(n), rbd.fd_workspace(n))


@kernel
def _plant_rhs_ws(tree, J, K, fp, fkind, friction_on, x, u, dx, tau, ddq, ws):
    n = J.shape[0]
    # θ = x[i], θ̇ = x[n + i], q, q̇ = the views below, z = x[4n + i] (indexed, not sliced: a view
    # costs reference counts, and this runs four times a sample)
    q = x[2 * n : 3 * n]
    dq = x[3 * n : 4 * n]
    for i in range(n):
        tau[i] = K[i] * (x[i] - q[i])
    aba_core(tree, q, dq, tau, ddq, ws[0])  # rbd.forward_dynamics_ws without its return value
    for i in range(n):
        tau_f = 0.0
        zd = 0.0
        dth = x[n + i]
        if friction_on:
            if fkind[i] == 0:
                z = x[4 * n + i]
                h = lugre_hz(fp, i, dth, tau[i])
                zd = dth - fp[3, i] * abs(dth) / h * z
                tau_f = fp[3, i] * z + fp[4, i] * zd + fp[2, i] * dth
            else:
                h = lugre_hz(fp, i, dth, tau[i])
                tau_f = h * np.tanh(dth / V_EPS) + fp[2, i] * dth
        dx[i] = dth
        dx[n + i] = (u[i] - tau[i] - tau_f) / J[i]
        dx[2 * n + i] = dq[i]
        dx[3 * n + i] = ddq[i]
        dx[4 * n + i] = zd


@kernel
def _n_substeps(J, K, fp, fkind, friction_on, x, T, n_min):
    n = J.shape[0]
    psi_max = 0.0
    if friction_on:
        for i in range(n):
            th = abs(x[n + i])
            tau = K[i] * (x[i] - x[2 * n + i])
            if fkind[i] == 0:
                # 2x margin on the velocity for its change within the sample
                p = fp[3, i] * 2.0 * th / lugre_hz(fp, i, th, tau)
            else:
                p = lugre_hz(fp, i, th, tau) / V_EPS / J[i]
            if p > psi_max:
                psi_max = p
    m = int(np.ceil(psi_max * T))
    return max(n_min, m)


@njit(cache=True)
def plant_workspace(n):
    """Scratch of :func:`plant_step_ws` for ``n`` joints: the RK4 stages k₁…k₄ and the stage
    state (5, 5n); τ, q̈ and the saturated input (3, n) (row 2 is the caller's: the loop's
    applied u); the ABA's work. Allocated once per run, not per sample.

    Parameters
    ----------
    n : int
        Number of joints.
    """
    return np.empty((5, 5 * n)), np.empty((3, n)), rbd.fd_workspace(n)


@njit(cache=True)
def plant_step(tree, J, K, fp, fkind, friction_on, x, u, T, n_min):
    """Advance ``x`` in place over one sample ``T`` [s] with ``u`` held; returns sub-steps used.

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree.
    J, K : (n,) float64
        Motor inertia [kg m², link side] and joint stiffness [N m/rad].
    fp : (7, n) float64
        Packed LuGre parameters (``LuGreParams.packed``).
    fkind : (n,) int
        Friction model per joint: 0 = LuGre, otherwise Coulomb + viscous.
    friction_on : bool
        False switches friction off (energy checks).
    x : (5n,) float64
        State ``[theta, dtheta, q, dq, z]``, advanced in place.
    u : (n,) float64
        Motor torque, held over the sample [N m].
    T : float
        Sample time [s].
    n_min : int
        Minimum number of RK4 sub-steps (raised for stiff friction).
    """
    return plant_step_ws(tree, J, K, fp, fkind, friction_on, x, u, T, n_min, plant_workspace(J.shape[0]))


@kernel
def plant_step_ws(tree, J, K, fp, fkind, friction_on, x, u, T, n_min, pw):
    """:func:`plant_step` with the scratch ``pw`` of :func:`plant_workspace`.

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree.
    J, K : (n,) float64
        Motor inertia [kg m², link side] and joint stiffness [N m/rad].
    fp : (7, n) float64
        Packed LuGre parameters (``LuGreParams.packed``).
    fkind : (n,) int
        Friction model per joint: 0 = LuGre, otherwise Coulomb + viscous.
    friction_on : bool
        False switches friction off (energy checks).
    x : (5n,) float64
        State ``[theta, dtheta, q, dq, z]``, advanced in place.
    u : (n,) float64
        Motor torque, held over the sample [N m].
    T : float
        Sample time [s].
    n_min : int
        Minimum number of RK4 sub-steps (raised for stiff friction).
    pw : tuple
        Scratch from :func:`plant_workspace`.
    """
    m = _n_substeps(J, K, fp, fkind, friction_on, x, T, n_min)
    h = T / m
    N = x.shape[0]
    S, td, ws = pw
    k1 = S[0]
    k2 = S[1]
    k3 = S[2]
    k4 = S[3]
    xt = S[4]
    tau = td[0]
    ddq = td[1]
    for _ in range(m):
        _plant_rhs_ws(tree, J, K, fp, fkind, friction_on, x, u, k1, tau, ddq, ws)
        for j in range(N):
            xt[j] = x[j] + 0.5 * h * k1[j]
        _plant_rhs_ws(tree, J, K, fp, fkind, friction_on, xt, u, k2, tau, ddq, ws)
        for j in range(N):
            xt[j] = x[j] + 0.5 * h * k2[j]
        _plant_rhs_ws(tree, J, K, fp, fkind, friction_on, xt, u, k3, tau, ddq, ws)
        for j in range(N):
            xt[j] = x[j] + h * k3[j]
        _plant_rhs_ws(tree, J, K, fp, fkind, friction_on, xt, u, k4, tau, ddq, ws)
        for j in range(N):
            x[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    # flush physically meaningless tiny values to zero: a velocity decaying at rest would
    # otherwise become subnormal, and subnormal arithmetic is ~30x slower on x86
    for j in range(N):
        if abs(x[j]) < 1e-150:
            x[j] = 0.0
    return m


@dataclass(frozen=True, eq=False)
class Plant:
    """The true robot: an elastic-joint model integrated between control samples.

    The control period is not a parameter of the plant: the simulator gives it, from the
    controller (:func:`flexjoint.sim.simulate`).

    Parameters
    ----------
    model : RobotModel
        The *true* robot (may differ from the controller's nominal model; see scenarios).
    friction : bool
        Friction on (default) or off (for energy checks).
    n_sub : int or None
        Minimum number of RK4 sub-steps per control period (raised automatically for stiff
        friction). ``None`` (default): derived from the period the plant is run at
        (:meth:`sub_steps`): the fewest giving ω_max·h ≤ 0.15 for the fastest elastic mode
        ω_max at the home posture (RK4's energy error per period then stays ~1e-7).
    """

    model: RobotModel
    friction: bool = True
    n_sub: int | None = None

    def __post_init__(self):
        if self.n_sub is not None and (int(self.n_sub) != self.n_sub or self.n_sub < 1):
            raise ValueError(f"n_sub must be an integer >= 1, got {self.n_sub}")
        object.__setattr__(self, "_fp", self.model.friction.packed())
        object.__setattr__(self, "_omega", None)

    def sub_steps(self, rate_hz: float) -> int:
        """RK4 sub-steps per control period at ``rate_hz`` [Hz]: ``n_sub`` if given, else the
        fewest with ω_max·h ≤ 0.15 (at least 1).

        Parameters
        ----------
        rate_hz : float
            The control rate [Hz].
        """
        if self.n_sub is not None:
            return int(self.n_sub)
        if self._omega is None:
            object.__setattr__(self, "_omega", self.omega_max())
        return max(1, int(np.ceil(self._omega / rate_hz / 0.15)))

    def omega_max(self, q=None) -> float:
        """Highest natural frequency of the undamped elastic robot linearised at ``q`` [rad/s].

        Parameters
        ----------
        q : (n,) array_like, optional
            Link angles of the linearisation [rad] (default: the home posture).
        """
        m = self.model
        q = m.q_home if q is None else q
        M = m.M(q)
        Kd = np.diag(m.K)
        Minv = np.linalg.inv(M)
        A = np.block([[Kd / m.J[:, None], -Kd / m.J[:, None]], [-Minv @ Kd, Minv @ Kd]])
        return float(np.sqrt(np.max(np.abs(np.linalg.eigvals(A)))))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.model.n

    def args(self):
        """Arguments of the numba kernels (tree, J, K, packed friction, kinds, friction on)."""
        m = self.model
        return (m.tree, np.asarray(m.J), np.asarray(m.K), self._fp, m.friction_kind, self.friction)

    def initial_state(self, q0=None, dq0=None, equilibrium=True) -> np.ndarray:
        """State at link angles ``q0`` (default home), at rest, θ in static equilibrium, z = 0.

        Parameters
        ----------
        q0 : (n,) array_like, optional
            Link angles [rad] (default: the home posture).
        dq0 : (n,) array_like, optional
            Initial link and motor velocity [rad/s] (default 0).
        equilibrium : bool
            θ in static equilibrium with gravity (default) or θ = q.
        """
        m = self.model
        q0 = m.q_home if q0 is None else np.asarray(q0, float)
        x = np.zeros(5 * m.n)
        x[2 * m.n : 3 * m.n] = q0
        x[0 : m.n] = m.theta_equilibrium(q0) if equilibrium else q0
        if dq0 is not None:
            x[m.n : 2 * m.n] = dq0
            x[3 * m.n : 4 * m.n] = dq0
        return x

    def derivative(self, t, x, u) -> np.ndarray:
        """ẋ(t, x, u) (for reference integrators such as scipy's solve_ivp).

        Parameters
        ----------
        t : float
            Time [s] (unused: the plant is time-invariant).
        x : (5n,) ndarray
            State.
        u : (n,) ndarray
            Motor torque [N m].
        """
        dx = np.empty_like(np.asarray(x, float))
        plant_rhs(*self.args(), np.asarray(x, float), np.asarray(u, float), dx)
        return dx

    def step(self, x, u, T) -> int:
        """Advance state ``x`` (in place) over ``T`` seconds with ``u`` held; returns sub-steps.

        Parameters
        ----------
        x : (5n,) ndarray
            State, advanced in place.
        u : (n,) ndarray
            Motor torque, held [N m].
        T : float
            Duration [s].
        """
        return plant_step(*self.args(), x, np.asarray(u, float), float(T), self.sub_steps(1.0 / T))

    def split(self, x):
        """(theta, dtheta, q, dq, z) views of a state (or of a time-first array of states).

        Parameters
        ----------
        x : (5n,) or (N, 5n) ndarray
            A state (or a time-first array of states).
        """
        n = self.n
        x = np.asarray(x)
        return tuple(x[..., k * n : (k + 1) * n] for k in range(5))

    def joint_torque(self, x) -> np.ndarray:
        """τ = K (θ − q) [Nm].

        Parameters
        ----------
        x : (5n,) or (N, 5n) ndarray
            A state (or a time-first array of states).
        """
        th, _, q, _, _ = self.split(x)
        return self.model.K * (th - q)

    def energy(self, x) -> float:
        """Total mechanical energy [J]: motor and link kinetic, spring, gravity (friction excluded).

        Parameters
        ----------
        x : (5n,) or (N, 5n) ndarray
            A state (or a time-first array of states).
        """
        th, dth, q, dq, _ = self.split(x)
        m = self.model
        return float(
            0.5 * np.sum(m.J * dth**2)
            + rbd.kinetic_energy(m.tree, np.ascontiguousarray(q), np.ascontiguousarray(dq))
            + 0.5 * np.sum(m.K * (th - q) ** 2)
            + rbd.potential_energy(m.tree, np.ascontiguousarray(q))
        )
