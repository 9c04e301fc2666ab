"""Sensors and signal processing of a torque-controlled elastic-joint robot.

What the controller sees at sample k (SPEC.md §3, §8):

- ``theta``: motor encoder, quantised to ``encoder_quantum`` [rad] (round to nearest);
- ``tau``: torque sensor, τ + white noise (σ = ``torque_noise_std`` [Nm]) then quantised to
  ``torque_quantum`` [Nm];
- ``dtheta``, ``dtau``: backward difference of the measured signal, then a first-order low-pass
  with cut-off ``dtheta_cutoff_hz`` / ``dtau_cutoff_hz``, discretised with a matched pole:
  ``y_k = y_{k-1} + α (d_k − y_{k-1})``, ``α = 1 − exp(−2π f_c T)``.
  With ``derivatives="exact"`` the true θ̇ and τ̇ = K(θ̇ − q̇) are passed instead (verification);
- everything delayed by ``delay_samples`` samples (a pure transport delay of the raw signals).

Noise comes only from a ``numpy.random.Generator`` seeded with ``seed``: runs are reproducible.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..compiler import aot as _aot
from ..compiler.kernels import kernel
from ..robot.sensing import Measurement, SensorConfig, lowpass_alpha

__all__ = ["SensorConfig", "Measurement", "Sensors", "lowpass_alpha", "filtered_difference"]


@njit(cache=True, inline="always")
def _quant(x, qs):
    if qs > 0.0:
        return qs * np.round(x / qs)
    return x


@njit(cache=True, inline="always")
def filtered_difference(y, x, x_prev, alpha, T):
    """One step of the filtered backward difference: ``y + α((x − x_prev)/T − y)``.

    The measurement processing of the sensor chain (θ̇ from θ, τ̇ from τ); the deployed
    controller library (:mod:`flexjoint.deploy`) runs this same function on the robot's θ, τ.

    Parameters
    ----------
    y : float
        The previous filtered derivative.
    x, x_prev : float
        The signal at this and at the previous sample.
    alpha : float
        Low-pass gain (:func:`lowpass_alpha`).
    T : float
        Sample period [s].

    Returns
    -------
    float
        The filtered derivative at this sample.
    """
    return y + alpha * ((x - x_prev) / T - y)


@kernel
def sensors_measure(x, K, noise_row, params, ring, state, out):
    """One sample of the sensor chain (numba).

    ``params`` = [enc_q, tau_q, alpha_th, alpha_tau, T, exact, delay]; ``ring`` (d+1, 4, n) raw
    (θ_m, τ_m, θ̇_true, τ̇_true) history; ``state`` (5, n): prev θ_m, prev τ_m, filt θ̇, filt τ̇,
    [0] = ring index / [1] = initialised flag in row 4. Writes (θ, τ, θ̇, τ̇) into ``out``.
    """
    n = K.shape[0]
    enc_q = params[0]
    tau_q = params[1]
    a_th = params[2]
    a_tau = params[3]
    T = params[4]
    exact = params[5] > 0.5
    d = int(params[6])
    idx = int(state[4, 0])
    for i in range(n):
        th = x[i]
        tau = K[i] * (x[i] - x[2 * n + i])
        ring[idx, 0, i] = _quant(th, enc_q)
        ring[idx, 1, i] = _quant(tau + noise_row[i], tau_q)
        ring[idx, 2, i] = x[n + i]
        ring[idx, 3, i] = K[i] * (x[n + i] - x[3 * n + i])
    # the delayed sample
    j = (idx - d) % (d + 1)
    first = state[4, 1] < 0.5
    for i in range(n):
        th_m = ring[j, 0, i]
        tau_m = ring[j, 1, i]
        if exact:
            dth = ring[j, 2, i]
            dtau = ring[j, 3, i]
        else:
            if first:
                # filters start at the true derivatives (a robot starts at rest: zero)
                state[2, i] = ring[j, 2, i]
                state[3, i] = ring[j, 3, i]
            else:
                state[2, i] = filtered_difference(state[2, i], th_m, state[0, i], a_th, T)
                state[3, i] = filtered_difference(state[3, i], tau_m, state[1, i], a_tau, T)
            dth = state[2, i]
            dtau = state[3, i]
        state[0, i] = th_m
        state[1, i] = tau_m
        out[0, i] = th_m
        out[1, i] = tau_m
        out[2, i] = dth
        out[3, i] = dtau
    state[4, 1] = 1.0
    state[4, 0] = (idx + 1) % (d + 1)


class Sensors:
    """The sensor chain of a run: configuration, explicit state, and pre-drawn noise.

    Parameters
    ----------
    config : SensorConfig
    K : ndarray (n,)
        Joint stiffness of the *true* robot (the torque sensor measures K(θ − q)).
    T : float
        Sample period [s].
    n_samples : int
        Number of samples to draw noise for.
    lazy_noise : bool
        Do not draw all the noise now (memory ∝ n_samples): :meth:`noise_block` gives rows
        k0 … k1 in increasing order, equal to the rows of the eager draw.
    """

    def __init__(self, config: SensorConfig, K, T: float, n_samples: int, lazy_noise: bool = False):
        self.config = config
        self.K = np.ascontiguousarray(K, float)
        n = self.K.size
        self.T = float(T)
        d = int(config.delay_samples)
        self.params = np.array(
            [
                config.encoder_quantum,
                config.torque_quantum,
                lowpass_alpha(config.dtheta_cutoff_hz, T),
                lowpass_alpha(config.dtau_cutoff_hz, T),
                T,
                1.0 if config.derivatives == "exact" else 0.0,
                float(d),
            ]
        )
        rng = np.random.default_rng(config.seed)
        self._n_samples = int(n_samples)
        self._stream = None
        if lazy_noise:
            # noise drawn block by block (noise_block) from the same generator: identical rows
            self._stream = (rng, 0)
            self.noise = self.noise_block(0, 0)  # row 0 (for reset)
        elif config.torque_noise_std > 0:
            self.noise = config.torque_noise_std * rng.standard_normal((n_samples, n))
        else:
            self.noise = np.zeros((n_samples, n))
        self.ring = np.zeros((d + 1, 4, n))
        self.state = np.zeros((5, max(n, 2)))  # row 4 holds [ring index, initialised flag]
        self.n = n

    def reset(self, x, out: Measurement) -> None:
        """Start the chain at state ``x``: the delay line is filled with the initial sample.

        Parameters
        ----------
        x : (5n,) ndarray
            Plant state at the start.
        out : Measurement
            Receives the first measurement.
        """
        self.state[:] = 0.0
        d = int(self.config.delay_samples)
        args = (x, self.K, self.noise[0], self.params, self.ring, self.state, out.buf)
        measure = _aot.resolve(sensors_measure, args)  # ahead-of-time compiled if built
        for _ in range(d + 1):
            self.state[4, 1] = 0.0
            measure(*args)

    def measure(self, x, k: int, out: Measurement) -> None:
        """Measurement at sample ``k`` of state ``x`` into ``out``.

        Parameters
        ----------
        x : (5n,) ndarray
            Plant state.
        k : int
            Sample index (selects the noise row).
        out : Measurement
            Receives the measurement.
        """
        sensors_measure(x, self.K, self.noise[k], self.params, self.ring, self.state, out.buf)

    def noise_block(self, k0: int, k1: int) -> np.ndarray:
        """Noise rows k0 … k1 (inclusive, clipped to the run) of a ``lazy_noise`` chain.

        Blocks must be requested in order, each starting at or before the end of the previous
        one (overlapping by the one row a chunk's last sample needs for the next measurement).

        Parameters
        ----------
        k0, k1 : int
            First and last sample index.
        """
        rng, nxt = self._stream
        k1 = min(k1, self._n_samples - 1)
        n = self.n if hasattr(self, "n") else self.K.size
        if k0 < getattr(self, "_block_k0", 0):
            raise ValueError("noise blocks must be requested in increasing order")
        prev = getattr(self, "_block", np.zeros((0, n)))
        pk0 = getattr(self, "_block_k0", 0)
        new_rows = max(0, k1 + 1 - nxt)
        if self.config.torque_noise_std > 0:
            fresh = self.config.torque_noise_std * rng.standard_normal((new_rows, n))
        else:
            fresh = np.zeros((new_rows, n))
        allrows = np.concatenate([prev, fresh]) if prev.size else fresh
        out = np.ascontiguousarray(allrows[k0 - pk0:k1 + 1 - pk0])
        self._block, self._block_k0 = out, k0
        self._stream = (rng, max(nxt, k1 + 1))
        return out
