"""Zero-phase filtering and differentiation of uniformly sampled logs (time-first (N, n) arrays).

Identification differentiates measured positions twice; a zero-phase Butterworth low-pass
(``scipy.signal.sosfiltfilt``, no lag) followed by central differences keeps the derivatives
aligned with the torques, which are filtered by the *same* filter ("parallel filtering"), so a
relation that is linear in the signals holds for the filtered signals too.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

__all__ = ["lowpass", "derivatives"]


def lowpass(x: np.ndarray, dt: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0.

    Parameters
    ----------
    x : ndarray (N,) or (N, n)
    dt : float
        Sample step [s].
    cutoff_hz : float
        Cut-off [Hz]; at or above Nyquist the signal is returned unchanged.
    order : int
        Filter order (applied forwards and backwards: effective 2·order).
    """
    nyq = 0.5 / dt
    if cutoff_hz >= 0.99 * nyq:
        return np.array(x, float, copy=True)
    sos = butter(order, cutoff_hz / nyq, output="sos")
    return sosfiltfilt(sos, np.asarray(x, float), axis=0)


def derivatives(x: np.ndarray, dt: float, cutoff_hz: float, order: int = 2) -> list[np.ndarray]:
    """``[x_f, ẋ_f, ẍ_f, ...]`` up to ``order``: the low-passed signal and its central differences.

    Parameters
    ----------
    x : (N, ...) ndarray
        Uniformly sampled signal, time first.
    dt : float
        Sample time [s].
    cutoff_hz : float
        Cut-off of the zero-phase low-pass [Hz].
    order : int
        Highest derivative (default 2).
    """
    xf = lowpass(x, dt, cutoff_hz)
    out = [xf]
    for _ in range(order):
        out.append(np.gradient(out[-1], dt, axis=0))
    return out
