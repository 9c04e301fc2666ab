"""Run health: does a completed run say "ok" honestly?

Three symptoms, per joint, from the commanded and applied motor torque of a run at the control
rate:

* **saturated** — fraction of samples whose command exceeds the torque limit (|u_cmd| > u_max,
  so the applied u ≠ the commanded one) over the whole run; above :data:`SAT_FRACTION` (1 %).
* **oscillating** — high-frequency level of the applied u: ``hf = u − (centred moving average
  over 20 ms)`` (passes ≳ 50 Hz, removes the trajectory's own content), its *median* |hf| over
  the last quarter of the run (at least 0.5 s) relative to u_max. The median ignores a single
  edge (a step reference) and a limit cycle that sits at ±u_max most of the time still has
  |hf| ≈ u_max. Sustained above :data:`OSC_LEVEL`, or *growing*: above :data:`GROW_LEVEL` and
  more than :data:`GROW_RATIO` × the level of the second quarter; or *bursts*: 20 ms windows of
  the second half with ≥ :data:`BURST_REVERSALS` sign reversals of hf and a peak above
  :data:`BURST_LEVEL` × u_max, at least :data:`BURST_MIN_WINDOWS` of them spread over at least
  :data:`BURST_SPAN_S` (an oscillation that appears only at the speed peaks of a periodic motion;
  the ringing after a step spans ≤ 0.16 s). A burst's peak must also exceed
  :data:`BURST_NOISE_RATIO` × the joint's median |hf| over the second half: what the sensors'
  noise alone produces is broadband and stationary (its window peaks stay ≈ 4–6× its median), so
  a joint with a small limit is not flagged for its noise — panda's wrist joint 7 (12 Nm) under
  the paper-like scenario: median |hf| 0.12–0.22 Nm (C2, C3), no oscillation (noise-free runs:
  |hf| ≤ 2e-7 of the limit, ρ < 1 at the operating point); it was "oscillating" by bursts of
  noise peaks above 0.6 Nm in 10 (C2) and 237 (C3) windows.
* **noisy** — a sustained level above :data:`OSC_LEVEL` whose amplitude distribution is that of
  sensor noise fed through the loop, not of an oscillation: a linear loop driven by Gaussian
  sensor noise has a Gaussian hf (kurtosis 3, median |hf| / rms 0.674, even where a lightly
  damped mode makes it narrow-band), a limit cycle a sine- or square-like one (kurtosis 1–2,
  median/rms 0.9–1; a sine in equal-power noise 2.6). Noise-like: kurtosis within
  :data:`NOISE_KURTOSIS` and median/rms within :data:`NOISE_RATIO_TOL` of 0.674. Such a level is
  not an oscillation; above :data:`NOISE_LEVEL` the run is ``"noisy"`` (the command is dominated
  by noise: its rms is then ≳ 7 % of the limit), below it ``ok``. Measured (last quarter, joint
  with the highest level): panda's wrist, default C3, ``paper``: level 0.017–0.020, kurtosis
  3.0, ratio 0.667–0.676; with 3× the torque noise 0.062 / 3.00 / 0.670 (C2 p2p 0.036 / 2.95 /
  0.669); miro3 with 5× the noise 0.0023 / 3.14 / 0.671. Oscillations: C3 with 3–5 samples of
  delay beyond its predictor 0.57–0.63 / 1.25–1.65 / 0.90–0.97; C2 with 3 samples 0.18 / 2.72 /
  0.577 (recurring bursts: heavy tails).

Calibration (miro3, 5–10 s runs of periodic, point-to-point and step in ``paper``, ``paper``
with 5 × the torque noise, ``paper`` with 2 samples of delay and ``ideal``; C1, C2, C3 with the
paper's ẑ₁ observer, with ι = 0 and with the scaled observer; median-|hf|/u_max, max over
joints): healthy runs in ``paper`` ≤ 6.9e-4, with 5 × the noise ≤ 2.2e-3, ``ideal`` ≤ 5e-5; the
unstable SPEC-law C3 in ``paper`` 0.85–1.13 on joints 2–3 (its command is beyond the limit
44–84 % of the time; healthy runs ≤ 0.05 %). Thresholds: :data:`OSC_LEVEL` = 0.02 (9 × the
noisiest healthy run, 40 × below the limit cycle), :data:`GROW_LEVEL` = 0.005 with
:data:`GROW_RATIO` = 3 (healthy growth ratios 0.8–1.4 where the level is above noise). Bursts:
healthy runs ≤ 8 windows within ≤ 0.16 s (step ringing, joint 1 with delay); C3 with a 20 Hz
low-passed injection (periodic, 40 s; median level only 1e-3, saturated 0.7 % of the time)
38 windows over 15 s — caught by the burst rule only.

:func:`assess` returns the numbers; :func:`flexjoint.sim.simulate` stores them in
``meta["health"]`` and sets ``status`` to ``"oscillating"`` (precedence) or ``"saturated"`` for a
completed run that is not fine, with a message naming the joint(s) and how much.
"""

from __future__ import annotations

import numpy as np

__all__ = ["assess", "SAT_FRACTION", "OSC_LEVEL", "GROW_LEVEL", "GROW_RATIO", "HF_WINDOW_S", "BURST_LEVEL",
           "BURST_REVERSALS", "BURST_MIN_WINDOWS", "BURST_SPAN_S", "BURST_NOISE_RATIO", "NOISE_LEVEL",
           "NOISE_KURTOSIS", "NOISE_RATIO_TOL", "noise_like", "SEGMENT_S", "HealthMonitor"]

#: fraction of samples with |u_cmd| > u_max above which a run is "saturated"
SAT_FRACTION = 0.01
#: median |high-passed u| / u_max over the last quarter above which a run is "oscillating"
OSC_LEVEL = 0.02
#: level and ratio (last quarter / second quarter) for a growing oscillation
GROW_LEVEL = 0.005
GROW_RATIO = 3.0
#: moving-average window of the high-pass [s]
HF_WINDOW_S = 0.02
#: oscillation bursts: peak |hf| / u_max and sign reversals per HF_WINDOW_S window, and the
#: fraction of such windows in the second half of a run above which it is "oscillating"
BURST_LEVEL = 0.05
BURST_REVERSALS = 3
#: bursts make a run "oscillating" when at least this many windows hold one, spread over at
#: least BURST_SPAN_S (one ringing transient after a step spans a few windows only)
BURST_MIN_WINDOWS = 5
BURST_SPAN_S = 0.5
#: a burst's peak must also exceed this multiple of the joint's median |hf| over the second half
#: of the run: sensor noise fed through the gains is a broadband, stationary hf whose window
#: peaks stay below ≈ 6× its median (Gaussian: max of 3·10⁴ samples ≈ 4.1σ, median |x| = 0.67σ);
#: an oscillation at the speed peaks rises far above the quiet parts' median.
BURST_NOISE_RATIO = 8.0
#: a noise-like sustained level (see :func:`noise_like`) above this fraction of the scale makes a
#: run "noisy" (below it, and above OSC_LEVEL, it is ok: sensor noise, not an oscillation)
NOISE_LEVEL = 0.05
#: kurtosis range and tolerance of median|hf|/rms around the Gaussian 0.6745 of a noise-like hf
NOISE_KURTOSIS = (2.7, 3.6)
NOISE_RATIO_TOL = 0.03
_GAUSS_RATIO = 0.6745


def noise_like(hp) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column of the high-passed command ``hp`` (N, n): is its amplitude distribution that of
    Gaussian noise (module docstring)? Returns (flags, kurtosis, median|x|/rms).

    Parameters
    ----------
    hp : (N, n) ndarray
        High-passed command (u minus its moving average) [N m].
    """
    x = hp - hp.mean(axis=0)
    m2 = np.mean(x * x, axis=0)
    z = x / np.sqrt(np.maximum(m2, 1e-300))
    kurt = np.mean(z ** 4, axis=0)
    ratio = np.median(np.abs(z), axis=0)
    ok = (m2 > 0) & (kurt >= NOISE_KURTOSIS[0]) & (kurt <= NOISE_KURTOSIS[1]) \
        & (np.abs(ratio - _GAUSS_RATIO) <= NOISE_RATIO_TOL)
    return ok, kurt, ratio


def _hf_level(u, w):
    ker = np.ones(w) / w
    hp = np.empty_like(u)
    for i in range(u.shape[1]):
        hp[:, i] = u[:, i] - np.convolve(u[:, i], ker, mode="same")
    return hp


def _burst_fraction(hp, scale, w, floor=None):
    """Per joint: fraction of w-sample windows (second half of the run) holding an oscillation
    burst — at least :data:`BURST_REVERSALS` sign reversals of the high-passed u (ignoring |hf|
    below 1 % of the scale) and a peak above :data:`BURST_LEVEL` of the scale (a step edge
    reverses once) — their number, and the span between the first and the last [windows]."""
    N, n = hp.shape
    h = hp[N // 2:]
    nw = h.shape[0] // w
    if nw == 0:
        return np.zeros(n), np.zeros(n, int), np.zeros(n, int)
    h = h[:nw * w].reshape(nw, w, n) / scale
    sg = np.where(np.abs(h) > 0.01, np.sign(h), 0.0)
    ar = np.arange(w)[None, :, None] * (sg != 0)
    idx = np.maximum.accumulate(ar, axis=1)
    filled = np.take_along_axis(sg, idx, axis=1)
    rev = np.sum(filled[:, 1:] * filled[:, :-1] < 0, axis=1)
    peak = np.max(np.abs(h), axis=1)
    level = BURST_LEVEL if floor is None else np.maximum(BURST_LEVEL, floor)
    b = (rev >= BURST_REVERSALS) & (peak > level)
    count = b.sum(axis=0)
    span = np.zeros(n, int)
    for i in range(n):
        k = np.flatnonzero(b[:, i])
        if k.size:
            span[i] = k[-1] - k[0] + 1
    return b.mean(axis=0), count, span


def health_scale(u_max, tau_max) -> np.ndarray:
    """Torque the oscillation levels are relative to [Nm]: the limit, else the rated torque."""
    u_max = np.asarray(u_max, float)
    return np.where(np.isfinite(u_max), u_max, np.broadcast_to(np.asarray(tau_max, float), u_max.shape))


def assess(t, u, u_cmd, u_max, scale=None) -> dict:
    """Health numbers of a run (see the module docstring).

    Parameters
    ----------
    t : ndarray (N,)
        Sample times [s] (uniform, the control rate).
    u, u_cmd : ndarray (N, n)
        Applied (saturated) and commanded motor torque [Nm].
    u_max : array_like (n,)
        Torque limit [Nm] (inf = none).
    scale : array_like (n,), optional
        Torque the oscillation levels are relative to [Nm]; default ``u_max``. Where that is inf
        (no limit), pass the robot's rated torque (``simulate`` passes ``tau_max``); where the
        scale is still inf, the largest max |u| over all joints is used — one number for every
        joint, so that a lightly loaded joint's sensor noise is not read as an oscillation.

    Returns
    -------
    dict
        ``status`` ("ok" | "oscillating" | "noisy" | "saturated", in this precedence), ``message``,
        and per joint lists ``hf_kurtosis``, ``hf_median_rms`` (amplitude distribution of the last
        quarter's hf),
        ``saturated_fraction``, ``hf_level`` (last quarter), ``hf_level_early`` (second
        quarter), ``growth``; plus the thresholds used.
    """
    u = np.asarray(u, float)
    u_cmd = np.asarray(u_cmd, float)
    N, n = u.shape if u.ndim == 2 else (u.shape[0], 1)
    u = u.reshape(N, n)
    u_cmd = u_cmd.reshape(N, n)
    umax = np.broadcast_to(np.asarray(u_max, float), (n,))
    thresholds = {"saturated_fraction": SAT_FRACTION, "hf_level": OSC_LEVEL, "grow_level": GROW_LEVEL,
                  "grow_ratio": GROW_RATIO, "hf_window_s": HF_WINDOW_S, "burst_level": BURST_LEVEL,
                  "burst_reversals": BURST_REVERSALS, "burst_min_windows": BURST_MIN_WINDOWS,
                  "burst_span_s": BURST_SPAN_S, "burst_noise_ratio": BURST_NOISE_RATIO, "noise_level": NOISE_LEVEL,
                  "noise_kurtosis": list(NOISE_KURTOSIS), "noise_ratio_tol": NOISE_RATIO_TOL}
    out = {"status": "ok", "message": "", "thresholds": thresholds}
    if N < 8:
        out.update(saturated_fraction=[0.0] * n, hf_level=[0.0] * n, hf_level_early=[0.0] * n, growth=[1.0] * n,
                   burst_fraction=[0.0] * n, burst_windows=[0] * n, burst_span_s=[0.0] * n,
                   hf_kurtosis=[3.0] * n, hf_median_rms=[_GAUSS_RATIO] * n)
        return out
    T = float(t[1] - t[0])
    sat = np.mean(np.abs(u_cmd) > umax * (1.0 + 1e-12), axis=0)  # False where u_max = inf
    scale = umax if scale is None else np.broadcast_to(np.asarray(scale, float), (n,))
    scale = np.where(np.isfinite(scale), scale, max(float(np.max(np.abs(u))), 1e-300))
    w = max(3, int(round(HF_WINDOW_S / T)))
    q = max(N // 4, min(N // 2, int(round(0.5 / T))))
    if N >= 4 * w:
        hps = _hf_level(u, w)
        noise_floor = BURST_NOISE_RATIO * np.median(np.abs(hps[N // 2:]), axis=0) / scale
        burst, nburst, span = _burst_fraction(hps, scale, w, noise_floor)
        bursty = (nburst >= BURST_MIN_WINDOWS) & (span * w * T >= BURST_SPAN_S)
        hp = np.abs(hps)
        late = np.median(hp[N - q:], axis=0) / scale
        e0 = max(0, N - 3 * q)
        early = np.median(hp[e0:max(e0 + 1, N - 2 * q)], axis=0) / scale
        growth = late / np.maximum(early, 1e-300)
        noisy_like, kurt, ratio = noise_like(hps[N - q:])
        sustained = (late > OSC_LEVEL) & ~noisy_like
        noisy = (late > NOISE_LEVEL) & noisy_like
        osc = sustained | ((late > GROW_LEVEL) & (growth > GROW_RATIO)) | bursty
    else:  # shorter than four averaging windows: too short to judge an oscillation (saturation only)
        z = np.zeros(n)
        burst, nburst, span, late, early, growth = z, z.astype(int), z, z, z, np.ones(n)
        bursty = osc = noisy = np.zeros(n, bool)
        kurt, ratio = np.full(n, 3.0), np.full(n, _GAUSS_RATIO)
    sat_bad = sat > SAT_FRACTION
    out.update(saturated_fraction=sat.tolist(), hf_level=late.tolist(), hf_level_early=early.tolist(),
               growth=growth.tolist(), burst_fraction=burst.tolist(), burst_windows=nburst.tolist(),
               burst_span_s=(span * w * T).tolist(), hf_kurtosis=kurt.tolist(), hf_median_rms=ratio.tolist())
    parts = []
    if np.any(osc):
        out["status"] = "oscillating"
        js = np.flatnonzero(osc)
        parts.append("oscillating on joint(s) " + ", ".join(
            f"{j + 1} (high-frequency torque {late[j] * scale[j]:.3g} Nm = {100 * late[j]:.2g} % of the limit"
            f"{', growing x%.3g' % growth[j] if growth[j] > GROW_RATIO else ''}"
            f"{', bursts in %d windows of %.3g s over %.3g s' % (nburst[j], w * T, span[j] * w * T) if bursty[j] else ''})"
            for j in js)
            + f" over the last {q * T:.3g} s")
    noisy = noisy & ~osc
    if np.any(noisy):
        if out["status"] == "ok":
            out["status"] = "noisy"
        js = np.flatnonzero(noisy)
        parts.append("sensor noise dominates the command on joint(s) " + ", ".join(
            f"{j + 1} (high-frequency torque {late[j] * scale[j]:.3g} Nm = {100 * late[j]:.2g} % of the limit, "
            f"Gaussian: kurtosis {kurt[j]:.2f}, not an oscillation)" for j in js)
            + f" over the last {q * T:.3g} s; lower the torque-loop gains (gains=\"robust\") or the sensor noise")
    if np.any(sat_bad):
        if out["status"] == "ok":
            out["status"] = "saturated"
        js = np.flatnonzero(sat_bad)
        parts.append("command beyond the torque limit on joint(s) " + ", ".join(
            f"{j + 1} ({100 * sat[j]:.3g} % of the time)" for j in js))
    out["message"] = "; ".join(parts)
    return out


#: a run longer than twice this is assessed in consecutive segments of [SEGMENT_S, 2 SEGMENT_S) [s]
#: (:class:`HealthMonitor`): the assessment's memory stays that of a 400 s run (u and u_cmd at
#: the control rate and its copies: ~0.3 GB for 3 joints at 3 kHz) whatever the duration
SEGMENT_S = 200.0


class HealthMonitor:
    """A ``simulate`` sink that assesses a streamed run's health at flat memory.

    It keeps ``u`` and ``u_cmd`` at the control rate for the current segment only. A run of up
    to 2 × ``segment_s`` is one segment: :meth:`result` is then exactly :func:`assess` of the
    whole run. A longer run is cut into segments of [``segment_s``, 2 ``segment_s``), each
    assessed by :func:`assess`; the run is ``oscillating`` (or ``noisy``) if a segment is (the
    message names the segment's time span), ``saturated`` by the fraction of saturated samples
    over the whole run; the per-joint numbers are the worst segment's (highest ``hf_level``),
    with ``segments`` listing each segment's span, status and level.

    Parameters
    ----------
    n_samples : int
        Control samples the run will have (duration × rate).
    rate_hz : float
    u_max, scale : array_like (n,)
        As :func:`assess`.
    segment_s : float
        Segment length [s] (default :data:`SEGMENT_S`).
    assess_fn : callable, optional
        The assessment of one segment (default :func:`assess`).
    """

    def __init__(self, n_samples: int, rate_hz: float, u_max, scale=None, segment_s: float = SEGMENT_S,
                 assess_fn=None):
        self.u_max, self.scale = u_max, scale
        self._fn = assess if assess_fn is None else assess_fn
        S = max(8, int(round(segment_s * rate_hz)))
        nseg = max(1, int(n_samples) // S)
        #: global sample index where each segment starts (and the last one ends)
        self.bounds = np.linspace(0, int(n_samples), nseg + 1).astype(int)
        self.next_k = 0
        self._t, self._u, self._c = [], [], []
        self._start = 0  # global index of the first buffered sample
        self._segs: list[tuple[float, float, dict]] = []
        self._sat = None
        self._count = 0

    def __call__(self, k0: int, t, signals: dict) -> None:
        skip = max(0, self.next_k - int(k0))
        if skip >= len(t):
            return
        self._t.append(np.asarray(t)[skip:])
        self._u.append(np.asarray(signals["u"])[skip:])
        self._c.append(np.asarray(signals["u_cmd"])[skip:])
        self.next_k = int(k0) + len(t)
        # segments that are complete (all but the last: it takes whatever the run has at its end)
        while len(self._segs) < len(self.bounds) - 2 and self.next_k >= self.bounds[len(self._segs) + 1]:
            self._cut(int(self.bounds[len(self._segs) + 1]))

    def _take(self, end: int):
        t, u, c = np.concatenate(self._t), np.concatenate(self._u), np.concatenate(self._c)
        n = end - self._start
        self._t, self._u, self._c = [t[n:]], [u[n:]], [c[n:]]
        self._start = end
        return t[:n], u[:n], c[:n]

    def _cut(self, end: int) -> None:
        t, u, c = self._take(end)
        self._assess(t, u, c)

    def _assess(self, t, u, c) -> None:
        if t.size == 0:
            return
        h = self._fn(t, u, c, self.u_max, scale=self.scale)
        self._segs.append((float(t[0]), float(t[-1]), h))
        uc = np.asarray(c, float).reshape(t.size, -1)
        umax = np.broadcast_to(np.asarray(self.u_max, float), (uc.shape[1],))
        cnt = np.sum(np.abs(uc) > umax * (1.0 + 1e-12), axis=0)
        self._sat = cnt if self._sat is None else self._sat + cnt
        self._count += t.size

    def result(self) -> dict:
        """The assessment of the samples received (call once, after the run)."""
        if self._t:
            self._cut(self.next_k)
        if not self._segs:
            return self._fn(np.zeros(0), np.zeros((0, 1)), np.zeros((0, 1)), self.u_max, scale=self.scale)
        if len(self._segs) == 1:
            return self._segs[0][2]
        return self._combine()

    def _combine(self) -> dict:
        segs = self._segs
        hs = [h for _, _, h in segs]
        n = len(hs[0]["hf_level"])
        lev = np.array([h["hf_level"] for h in hs])  # (segments, n)
        worst = np.argmax(lev, axis=0)
        out = {"status": "ok", "message": "", "thresholds": hs[0]["thresholds"]}
        for k in ("hf_level", "hf_level_early", "growth", "burst_fraction", "burst_windows", "burst_span_s",
                  "hf_kurtosis", "hf_median_rms"):
            out[k] = [hs[worst[j]][k][j] for j in range(n)]
        sat = (self._sat / max(1, self._count)).astype(float)
        out["saturated_fraction"] = sat.tolist()
        out["segments"] = [{"t_s": [a, b], "status": h["status"], "hf_level": h["hf_level"]} for a, b, h in segs]
        out["segment_s"] = [float(segs[0][1] - segs[0][0]), float(max(b - a for a, b, _ in segs))]
        parts = []
        for status in ("oscillating", "noisy"):
            bad = [(a, b, h) for a, b, h in segs if h["status"] == status]
            if bad and out["status"] == "ok":
                out["status"] = status
            for a, b, h in bad:
                parts += [f"{p} (segment {a:.6g}–{b:.6g} s)" for p in h["message"].split("; ")
                          if p and not p.startswith("command beyond the torque limit")]
        sat_bad = sat > SAT_FRACTION
        if np.any(sat_bad):
            if out["status"] == "ok":
                out["status"] = "saturated"
            parts.append("command beyond the torque limit on joint(s) " + ", ".join(
                f"{j + 1} ({100 * sat[j]:.3g} % of the time)" for j in np.flatnonzero(sat_bad)))
        out["message"] = "; ".join(parts)
        return out
