"""Measures of a forced, near-resonant response from a run's series, robust to what one
run's largest value is not: a start-up overshoot, a single noisy sample, a response that
beats instead of settling.

Every function takes plain arrays (the series' time, the signal, the ground displacement)
and the forcing frequency, so that a user's script can apply them to any column. The
forcing's cycles are counted from t = 0: cycle k spans [k T, (k + 1) T), T = 1 / f.
"""

import math

import numpy as np

STEADY_CYCLES = 6  # the steady window: the last N whole cycles of the forcing
STARTUP_CYCLES = 2  # the start-up window: the first N cycles
CUTOFF_FACTOR = 10.0  # the low-pass filter's cut-off, in forcing frequencies


def whole_cycles(t: np.ndarray, frequency: float) -> int:
    """The number of whole forcing cycles the series spans from t = 0."""
    return int(math.floor(float(t[-1]) * frequency + 1e-6))


def cycle_windows(t, frequency: float, cycles: int = STEADY_CYCLES) -> list[tuple[float, float]]:
    """(start, end) of the last `cycles` whole forcing cycles, oldest first; fewer where
    the series spans fewer."""
    n = whole_cycles(t, frequency)
    first = max(n - cycles, 0)
    return [(k / frequency, (k + 1) / frequency) for k in range(first, n)]


def _in(t, a, b):
    """The samples of [a, b), the end's sample kept where b is the series' last time."""
    tol = 1e-9 * max(abs(b), 1.0)
    return (t >= a - tol) & ((t < b - tol) | (abs(t - t[-1]) <= tol) & (abs(b - t[-1]) <= tol))


def per_cycle_peaks(t, y, frequency: float, cycles: int = STEADY_CYCLES):
    """(times, values) of the largest |y| in each of the last `cycles` whole cycles; the
    values keep their sign."""
    times, values = [], []
    for a, b in cycle_windows(t, frequency, cycles):
        k = np.flatnonzero(_in(t, a, b))
        if k.size:
            j = k[np.argmax(np.abs(y[k]))]
            times.append(float(t[j]))
            values.append(float(y[j]))
    return np.array(times), np.array(values)


def lowpass(t, y, cutoff: float) -> np.ndarray:
    """y through a zero-phase low-pass filter (4th-order Butterworth, forward and back,
    cut-off in Hz): motion kept, single-sample spikes smoothed; y itself where the cut-off
    is at or above the series' Nyquist frequency."""
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / float(np.median(np.diff(t)))
    if cutoff >= 0.5 * fs or len(y) < 16:
        return np.asarray(y, dtype=float).copy()
    sos = butter(4, cutoff, btype="low", fs=fs, output="sos")
    return sosfiltfilt(sos, y)


def dominant_frequency(t, y, start: float = 0.0) -> float:
    """The frequency of the largest peak of y's spectrum over t >= start (mean removed,
    Hann window, zero-padded 16 times, the peak's place refined by a parabola through its
    three bins); 0 for a constant, NaN for fewer than 4 samples."""
    k = t >= start
    if k.sum() < 4:
        return math.nan  # too short a series after `start`
    tt, yy = t[k], y[k] - y[k].mean()
    if not np.any(yy):
        return 0.0
    dt = float(np.median(np.diff(tt)))
    n = 16 * len(yy)
    spectrum = np.abs(np.fft.rfft(yy * np.hanning(len(yy)), n))
    j = int(np.argmax(spectrum[1:])) + 1
    shift = 0.0
    if 1 <= j < len(spectrum) - 1:
        a, b, c = spectrum[j - 1], spectrum[j], spectrum[j + 1]
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
    return float((j + shift) / (n * dt))


def fundamental(t, y, frequency: float, a: float, b: float) -> complex:
    """y's complex amplitude at the forcing frequency over [a, b) (whole cycles):
    y ~ Re(Y exp(i 2 pi f t)), by the trapezoidal rule."""
    k = _in(t, a, b)
    tt, yy = t[k], y[k]
    w = np.exp(-2j * np.pi * frequency * tt)
    return complex(2.0 * np.trapezoid(yy * w, tt) / (tt[-1] - tt[0]))


def fundamental_phase(t, y, ground, frequency: float, cycles: int = STEADY_CYCLES) -> float:
    """The phase [deg] of y's fundamental against the ground displacement's, over the last
    `cycles` whole cycles, in (-180, 180]: positive where y leads."""
    windows = cycle_windows(t, frequency, cycles)
    if not windows:
        return math.nan
    a, b = windows[0][0], windows[-1][1]
    ratio = fundamental(t, y, frequency, a, b) / fundamental(t, ground, frequency, a, b)
    deg = math.degrees(math.atan2(ratio.imag, ratio.real))
    return 180.0 if deg == -180.0 else deg


def upward_crossings(t, ground) -> np.ndarray:
    """The times at which the ground displacement crosses zero going up (linear between
    samples)."""
    g0, g1 = ground[:-1], ground[1:]
    k = np.flatnonzero((g0 < 0.0) & (g1 >= 0.0))
    return t[k] + (t[k + 1] - t[k]) * (-g0[k]) / (g1[k] - g0[k])


def ground_cycle_phase(t, ground, times, frequency: float) -> np.ndarray:
    """Where in the ground motion's cycle each of `times` falls [deg]: 0 at the ground's
    upward zero crossing, 90 at its largest displacement, 180 at its downward crossing,
    270 at its most negative. The crossing before each time, the period 1 / f."""
    up = upward_crossings(t, ground)
    out = np.full(len(times), math.nan)
    for i, tp in enumerate(times):
        before = up[up <= tp + 1e-12]
        if before.size:
            out[i] = (360.0 * (tp - before[-1]) * frequency) % 360.0
    return out


def circular_mean_deg(angles) -> float:
    """The mean direction of angles [deg], in [0, 360)."""
    a = np.radians(np.asarray(angles, dtype=float))
    a = a[np.isfinite(a)]
    if not a.size:
        return math.nan
    return float(math.degrees(math.atan2(np.sin(a).mean(), np.cos(a).mean())) % 360.0)


def _angle_between(a, b):
    return np.abs((np.asarray(a) - b + 180.0) % 360.0 - 180.0)


def circular_median_deg(angles) -> float:
    """The one of `angles` [deg] nearest the others in the sum of the angles between
    them (the circular median: an outlier does not move it), in [0, 360)."""
    a = np.asarray(angles, dtype=float)
    a = a[np.isfinite(a)]
    if not a.size:
        return math.nan
    cost = [_angle_between(a, x).sum() for x in a]
    return float(a[int(np.argmin(cost))] % 360.0)


def circular_spread_deg(angles, centre: float) -> float:
    """The largest angle [deg] between any of `angles` and `centre`."""
    a = np.asarray(angles, dtype=float)
    a = a[np.isfinite(a)]
    return float(_angle_between(a, centre).max()) if a.size else math.nan


def response_measures(
    t,
    y,
    ground,
    frequency: float,
    cycles: int = STEADY_CYCLES,
    cutoff_factor: float = CUTOFF_FACTOR,
    startup_cycles: int = STARTUP_CYCLES,
) -> dict:
    """The measures of signal y (in its own unit) forced by the ground displacement at
    `frequency`:
    - max, t_max: the largest |y| of the run and its time; max_phase_deg: where in the
      ground's cycle it falls (ground_cycle_phase);
    - startup, t_startup: the largest |y| in the first `startup_cycles` cycles;
    - steady, steady_min, steady_max: the median, smallest and largest of the per-cycle
      peaks |y| over the last `cycles` whole cycles; rms: y's RMS over that window;
    - filtered_max: the largest |y| after the zero-phase low-pass at cutoff_factor * f;
    - frequency: y's dominant frequency after the start-up; phase_deg: its
      fundamental's phase against the ground displacement's (positive: y leads);
    - peak_phase_deg, peak_phase_spread_deg: where in the ground's cycle the steady
      peaks of the low-passed y fall (a negative peak counted half a cycle on, so that
      each reads as a positive peak does: 0 or 180 the ground passing its start, 90 the
      ground at its extreme on the tip's side, 270 at the opposite extreme), their
      circular median (a cycle with a spike does not move it) and the largest angle of
      one from it;
    - ground_at_peak: the mean over the steady peaks of the ground displacement there,
      over its amplitude, on the peak's side (+1: the ground at its extreme on the peak's
      side, 0: passing its start, -1: at the opposite extreme)."""
    t, y, ground = (np.asarray(v, dtype=float) for v in (t, y, ground))
    k = int(np.argmax(np.abs(y)))
    smooth = lowpass(t, y, cutoff_factor * frequency)
    early = t < startup_cycles / frequency - 1e-9
    ks = int(np.argmax(np.where(early, np.abs(y), -1.0)))
    windows = cycle_windows(t, frequency, cycles)
    out = {
        "max": float(abs(y[k])),
        "t_max": float(t[k]),
        "max_phase_deg": float(ground_cycle_phase(t, ground, [t[k]], frequency)[0]),
        "startup": float(abs(y[ks])),
        "t_startup": float(t[ks]),
        "filtered_max": float(np.abs(smooth).max()),
        "frequency": dominant_frequency(t, y, start=startup_cycles / frequency),
        "cycles": len(windows),
    }
    times, peaks = per_cycle_peaks(t, y, frequency, cycles)
    nan = math.nan
    if not len(peaks):
        return out | dict.fromkeys(
            ("steady", "steady_min", "steady_max", "rms", "phase_deg", "peak_phase_deg",
             "peak_phase_spread_deg", "ground_at_peak"), nan)  # fmt: skip
    window = _in(t, windows[0][0], windows[-1][1])
    times_s, peaks_s = per_cycle_peaks(t, smooth, frequency, cycles)
    phases = ground_cycle_phase(t, ground, times_s, frequency) + np.where(peaks_s < 0, 180.0, 0)
    amplitude = float(np.abs(ground[window]).max())
    at_peak = np.interp(times_s, t, ground) * np.sign(peaks_s) / amplitude if amplitude else nan
    return out | {
        "steady": float(np.median(np.abs(peaks))),
        "steady_min": float(np.abs(peaks).min()),
        "steady_max": float(np.abs(peaks).max()),
        "rms": float(np.sqrt(np.mean(y[window] ** 2))),
        "phase_deg": fundamental_phase(t, y, ground, frequency, cycles),
        "peak_phase_deg": (centre := circular_median_deg(phases % 360.0)),
        "peak_phase_spread_deg": circular_spread_deg(phases % 360.0, centre),
        "ground_at_peak": float(np.mean(at_peak)),
    }
