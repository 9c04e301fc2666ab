r"""The controller protocol and :class:`Controller`, the base class of the three controllers.

Protocol (docs/DESIGN.md; Drake-like discrete-time semantics)
------------------------------------------------------------
A controller is built from the *nominal* :class:`~flexjoint.robot.model.RobotModel` (what the
controller knows) and gains. It runs at a fixed period ``T = 1/rate_hz``:

* ``reset(t0, measurement)`` — restore the initial state (integrators 0, friction observer 0,
  estimates at their initial values) and clear the internals. Deterministic: after ``reset``
  the same inputs give bit-identical outputs.
* ``step(t, measurement, reference) -> u`` — one sample: ``measurement`` has ``theta, tau,
  dtheta, dtau`` (n,) (see :class:`flexjoint.sim.Measurement`; nothing of it is kept),
  ``reference`` is ``(5, n)`` (row k = k-th derivative of q_d). Returns a fresh ``(n,)`` array of
  motor torques [Nm]. The state is advanced by one period ``T`` (``t`` is only recorded).
* ``internals`` — dict of ``(n,)`` (or 0-d) arrays, updated *in place* by ``step`` (the simulator
  keeps references to them and copies them every sample): e.g. ``theta_d, tau_d, e_theta, e_q,
  s_theta, s_q, tau_f_hat, phi``.
* ``state`` — dict of named *views* of the state arrays (integrators, observers, estimates).
  Writing into them changes the controller (used by tests); ``reset`` restores them.
* ``describe()`` — JSON-able dict: name, gains, options, active projections, notes.

Every step runs as ONE numba ``@njit(cache=True)`` kernel over preallocated arrays; the Python
``step`` only forwards buffers. The rigid-body parts call :mod:`flexjoint.robot.rbd` (Taylor-mode
jets for exact time derivatives, SPEC §3.6).

Symbols (SPEC §1–§5): ``theta`` motor angle [rad], ``tau`` joint torque [Nm], ``q = theta −
K⁻¹tau`` link angle, ``z_hat`` LuGre observer state [rad], ``Psi = σ₀|θ̇|/h_z`` [1/s] (8),
``tau_f_hat`` friction compensation [Nm] (5)/(37), ``phi = ∫ s_θ dt`` [rad s] (17).
"""

from __future__ import annotations

import numpy as np

from ..compiler import aot as _aot
from ..compiler.runner import CompiledStep
from .delay import reset_segment
from .options import check_choice, check_scalar  # noqa: F401 - (also used by the subclasses)

__all__ = ["Controller", "as_measurement_buffer", "check_choice", "check_scalar"]


def as_measurement_buffer(measurement, n: int) -> np.ndarray:
    """The (4, n) ``[theta, tau, dtheta, dtau]`` buffer of a measurement (no copy if possible).

    Parameters
    ----------
    measurement : Measurement or object
        Anything with ``buf`` (4, n) or ``theta, tau, dtheta, dtau`` (n,).
    n : int
        Number of joints.
    """
    buf = getattr(measurement, "buf", None)
    if buf is not None and buf.shape == (4, n) and buf.dtype == np.float64:
        return buf
    b = np.empty((4, n))
    b[0] = measurement.theta
    b[1] = measurement.tau
    b[2] = measurement.dtheta
    b[3] = measurement.dtau
    return b


class Controller:
    """Base class of the flexjoint controllers (see the module docstring for the protocol).

    Subclasses set ``name``, ``_entry`` and ``_compiled_kernel`` (their packed-buffer step and
    compiled-loop kernel, :func:`flexjoint.control.packed_step.packed_entry_points`), allocate
    their arrays in ``__init__`` (one :class:`flexjoint.compiler.packed.Packed` as ``_pk``) and
    implement ``_reset_state``.

    Parameters
    ----------
    model : RobotModel
        Nominal robot (what the controller knows).
    rate_hz : float
        Control rate [Hz]; the period T = 1/rate_hz is the integration step of every internal
        state.
    """

    name = "controller"
    #: names of the constructor options (checked by :func:`make_controller`)
    OPTIONS: tuple[str, ...] = ("rate_hz",)

    def __init__(self, model, rate_hz: float = 3000.0):
        self.model = model
        self.n = int(model.n)
        self.rate_hz = check_scalar("rate_hz", rate_hz, 0.0, lo_open=True)
        self.T = 1.0 / self.rate_hz
        self.tree = model.tree
        self.fp = np.ascontiguousarray(model.friction.packed())
        self._rshape = (5, self.n)
        self.internals: dict[str, np.ndarray] = {}
        self.t = None

    # -- protocol ----------------------------------------------------------------------------
    def reset(self, t0: float = 0.0, measurement=None) -> None:
        """Restore the initial state; ``measurement`` (optional) is checked for its shape only.

        Parameters
        ----------
        t0 : float
            Start time [s].
        measurement : Measurement, optional
            The first measurement (its shape is checked).
        """
        if measurement is not None:
            as_measurement_buffer(measurement, self.n)
        self._reset_state()
        dp = getattr(self, "_dp", None)
        if dp is not None:  # delay predictor: forget the command history
            reset_segment(dp)
        for v in self.internals.values():
            v[...] = 0.0
        self.t = float(t0)

    def step(self, t: float, measurement, reference) -> np.ndarray:
        """One control sample; returns the motor torque u (n,) [Nm] (a new array).

        Parameters
        ----------
        t : float
            Time of the sample [s] (recorded only).
        measurement : Measurement
            θ, τ, θ̇, τ̇ (n,) of the sample.
        reference : (5, n) array_like
            q_d and its derivatives up to the 4th.
        """
        r = reference
        if r.shape != self._rshape or r.dtype != np.float64:
            r = np.asarray(r, dtype=float)
            if r.shape != self._rshape:
                raise ValueError(f"reference must have shape (5, {self.n}) (q_d..q_d''''), got {r.shape}")
        self.t = t
        self._kernel_step(as_measurement_buffer(measurement, self.n), r)
        return self._u.copy()

    #: numba kernel ``(t, meas, ref, u, state)`` of the compiled loop (set by subclasses)
    _compiled_kernel = None
    #: numba entry ``(buf, ints, meas, ref)`` of one step on the packed buffer (set by subclasses;
    #: both made by :func:`flexjoint.control.packed_step.packed_entry_points`)
    _entry = None

    #: the entry :meth:`step` calls for a measurement and a reference of the layout flexjoint makes
    #: (C-contiguous, aligned, writeable): ahead-of-time compiled if built
    #: (:func:`flexjoint.compiler.aot.resolve`, on the first such call)
    _step_fn = None

    def __getstate__(self):
        state = self.__dict__.copy()  # the resolved entry is found again after unpickling
        state.pop("_step_fn", None)
        return state

    def _kernel_step(self, meas, ref):
        pk = self._pk
        if meas.flags.carray and ref.flags.carray:
            fn = self._step_fn
            if fn is None:
                fn = self._step_fn = _aot.resolve(type(self)._entry, (pk.buf, pk.ints, meas, ref))
            fn(pk.buf, pk.ints, meas, ref)
        else:  # another layout: numba's dispatcher, which types (and compiles) it
            type(self)._entry(pk.buf, pk.ints, meas, ref)

    def compiled(self):
        """The step as a :class:`flexjoint.compiler.runner.CompiledStep` for the fully compiled loop.

        The compiled kernel calls the very kernel :meth:`step` calls, on the same buffers, so a
        run gives identical results in both loops.
        """
        if self._compiled_kernel is None:
            raise NotImplementedError(f"{type(self).__name__} has no compiled kernel")
        I = self._I
        names = [""] * I.shape[0]
        scalars = []
        for name, v in self.internals.items():
            for r in range(I.shape[0]):
                if np.shares_memory(v, I[r]):
                    if v.ndim == 0:
                        scalars.append((name, r))
                    else:
                        names[r] = name
                    break
            else:
                raise RuntimeError(f"internal {name!r} is not a row of the internals buffer")
        return CompiledStep(type(self)._compiled_kernel, (self._pk.buf, self._pk.ints, self._u), I,
                            tuple(names), tuple(scalars))

    @property
    def state(self) -> dict[str, np.ndarray]:
        """Named views of the controller state (integrators, observers, estimates)."""
        return dict(self._state_views)

    def describe(self) -> dict:
        """JSON-able description: name, gains, options, notes."""
        raise NotImplementedError

    def _describe_head(self) -> dict:
        """The first entries of every ``describe()``: name, class, robot, gains and their source."""
        return {"name": self.name, "class": type(self).__name__, "robot": self.model.name,
                "gains": self.gains.to_dict(), "gains_source": self.gains_source}

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} on {self.model.name!r}, {self.rate_hz:g} Hz>"

    # -- helpers -----------------------------------------------------------------------------
    def _make_internals(self, names, I):
        """Internals are the row views of the (≥ len(names), n) buffer ``I`` (kept as ``_I``)."""
        self._I = I
        self.internals = {nm: I[k] for k, nm in enumerate(names)}
