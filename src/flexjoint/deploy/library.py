"""``flexjoint.deploy.load(DIR)``: a deployed controller library through ctypes (tests, notebooks)."""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

__all__ = ["DeployedController", "load", "LibraryError", "ERRORS"]

#: fj_step / fj_reset return codes (flexjoint_controller.h)
ERRORS = {0: "FJ_OK", -1: "FJ_EARG", -2: "FJ_ENONFINITE", -3: "FJ_ETIME", -4: "FJ_ESKIP", -5: "FJ_ERESET",
          -6: "FJ_EKERNEL", -7: "FJ_ENOREF"}

_dp = ctypes.POINTER(ctypes.c_double)


class LibraryError(RuntimeError):
    """``fj_create`` refused the params file, or a call returned an error (message from fj_last_error)."""


def _bind(lib):
    lib.fj_create.restype = ctypes.c_void_p
    lib.fj_create.argtypes = [ctypes.c_char_p]
    lib.fj_last_error.restype = ctypes.c_char_p
    lib.fj_last_error.argtypes = []
    lib.fj_n_joints.restype = ctypes.c_int
    lib.fj_n_joints.argtypes = [ctypes.c_void_p]
    lib.fj_period.restype = ctypes.c_double
    lib.fj_period.argtypes = [ctypes.c_void_p]
    lib.fj_reset.restype = ctypes.c_int
    lib.fj_reset.argtypes = [ctypes.c_void_p, ctypes.c_double, _dp, _dp]
    lib.fj_step.restype = ctypes.c_int
    lib.fj_step.argtypes = [ctypes.c_void_p, ctypes.c_double, _dp, _dp, _dp, _dp]
    lib.fj_destroy.restype = None
    lib.fj_destroy.argtypes = [ctypes.c_void_p]
    lib.fj_hold.restype = ctypes.c_int
    lib.fj_hold.argtypes = [ctypes.c_void_p, ctypes.c_double]
    lib.fj_warm.restype = ctypes.c_int
    lib.fj_warm.argtypes = [ctypes.c_void_p, _dp]
    lib.fj_trajectory_samples.restype = ctypes.c_long
    lib.fj_trajectory_samples.argtypes = [ctypes.c_void_p]
    lib.fj_controller_name.restype = ctypes.c_char_p
    lib.fj_controller_name.argtypes = [ctypes.c_void_p]
    lib.fj_robot_name.restype = ctypes.c_char_p
    lib.fj_robot_name.argtypes = [ctypes.c_void_p]
    return lib


def _ptr(a):
    return a.ctypes.data_as(_dp)


class DeployedController:
    """A controller of a deployed library: ``reset(t0, theta, tau)``, ``step(t, theta, tau, ref=None) -> u``.

    Parameters
    ----------
    directory : path
        A ``flexjoint deploy`` output directory.
    params : path, optional
        Another params file (default ``DIRECTORY/controller.params``).
    """

    def __init__(self, directory, params=None):
        d = Path(directory)
        self.directory = d
        self.lib = _bind(ctypes.CDLL(str((d / "libflexjoint_controller.so").resolve())))
        p = Path(params) if params is not None else d / "controller.params"
        h = self.lib.fj_create(str(p).encode())
        if not h:
            raise LibraryError(self.lib.fj_last_error().decode())
        self._h = ctypes.c_void_p(h)
        self.n = int(self.lib.fj_n_joints(self._h))
        self.period = float(self.lib.fj_period(self._h))
        self.name = self.lib.fj_controller_name(self._h).decode()
        self.robot = self.lib.fj_robot_name(self._h).decode()
        self.trajectory_samples = int(self.lib.fj_trajectory_samples(self._h))
        self._u = np.zeros(self.n)
        self._th = np.zeros(self.n)
        self._tau = np.zeros(self.n)
        self._ref = np.zeros((5, self.n))

    def last_error(self) -> str:
        """``fj_last_error()``."""
        return self.lib.fj_last_error().decode()

    def _load(self, theta, tau):
        self._th[:] = theta
        self._tau[:] = tau

    def reset(self, t0: float, theta, tau) -> int:
        """``fj_reset``; returns its code (raises :class:`LibraryError` on a negative one).

        Parameters
        ----------
        t0 : float
            Start time [s].
        theta, tau : (n,) array_like
            The first measurement: motor angles [rad], joint torques [Nm] (the robot at rest).
        """
        self._load(theta, tau)
        rc = self.lib.fj_reset(self._h, float(t0), _ptr(self._th), _ptr(self._tau))
        if rc < 0:
            raise LibraryError(f"fj_reset: {ERRORS.get(rc, rc)}: {self.last_error()}")
        return rc

    def step_code(self, t: float, theta, tau, ref=None) -> tuple[int, np.ndarray]:
        """``fj_step``: (return code, u copy); never raises.

        Parameters
        ----------
        t : float
            Sample time t0 + k·T [s].
        theta, tau : (n,) array_like
            Measured motor angles [rad] and joint torques [Nm].
        ref : (5, n) array_like, optional
            Reference q_d … q_d⁽⁴⁾; None: the built-in trajectory.
        """
        self._load(theta, tau)
        rp = None
        if ref is not None:
            self._ref[...] = np.asarray(ref, float).reshape(5, self.n)
            rp = _ptr(self._ref)
        rc = self.lib.fj_step(self._h, float(t), _ptr(self._th), _ptr(self._tau), rp, _ptr(self._u))
        return rc, self._u.copy()

    def hold(self, t: float) -> int:
        """``fj_hold``: a period without a measurement (state held, clock advanced); its code.

        Parameters
        ----------
        t : float
            Sample time t0 + k·T [s] of the missing measurement.
        """
        return int(self.lib.fj_hold(self._h, float(t)))

    def warm(self, ref=None) -> int:
        """``fj_warm``: the next step on a scratch copy of the state, its result discarded (nothing
        changes): the step's code and data are in the caches for the :meth:`step` that follows.

        Parameters
        ----------
        ref : (5, n) array_like, optional
            Reference q_d … q_d⁽⁴⁾ of the next sample; None: the built-in trajectory (or, without
            one, the last reference given to :meth:`step`).
        """
        rp = None
        if ref is not None:
            self._ref[...] = np.asarray(ref, float).reshape(5, self.n)
            rp = _ptr(self._ref)
        return int(self.lib.fj_warm(self._h, rp))

    def step(self, t: float, theta, tau, ref=None) -> np.ndarray:
        """``fj_step``; returns u (n,) [Nm]; raises :class:`LibraryError` on a negative code.

        Parameters
        ----------
        t : float
            Sample time t0 + k·T [s].
        theta, tau : (n,) array_like
            Measured motor angles [rad] and joint torques [Nm].
        ref : (5, n) array_like, optional
            Reference q_d … q_d⁽⁴⁾; None: the built-in trajectory.
        """
        rc, u = self.step_code(t, theta, tau, ref)
        if rc < 0:
            raise LibraryError(f"fj_step: {ERRORS.get(rc, rc)}: {self.last_error()}")
        return u

    def replay(self, t, theta, tau) -> tuple[np.ndarray, np.ndarray]:
        """``fj_reset(t[0], theta[0], tau[0])`` then ``fj_step`` over every sample: (u (N, n), codes (N,)).

        Parameters
        ----------
        t : (N,) array_like
            Sample times [s].
        theta, tau : (N, n) array_like
            The measurements the controller received (``theta_meas``, ``tau_meas``).
        """
        N = len(t)
        U = np.zeros((N, self.n))
        codes = np.zeros(N, np.int64)
        self.reset(t[0], theta[0], tau[0])
        th = np.ascontiguousarray(theta, float)
        ta = np.ascontiguousarray(tau, float)
        step, h, up = self.lib.fj_step, self._h, _ptr(self._u)
        for k in range(N):
            codes[k] = step(h, float(t[k]), _ptr(th[k]), _ptr(ta[k]), None, up)
            U[k] = self._u
        return U, codes

    def close(self) -> None:
        """``fj_destroy``."""
        if self._h is not None:
            self.lib.fj_destroy(self._h)
            self._h = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def load(directory, params=None) -> DeployedController:
    """The controller of a ``flexjoint deploy`` directory, through ctypes (see :class:`DeployedController`).

    Parameters
    ----------
    directory : path
        A ``flexjoint deploy`` output directory.
    params : path, optional
        Another params file (default ``directory/controller.params``).

    Returns
    -------
    DeployedController
    """
    return DeployedController(directory, params)
