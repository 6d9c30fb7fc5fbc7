"""The study's measures (sphfem.study.measures) on synthetic signals whose answers are
known in closed form: a sine forced at f = 2.4 Hz for 5 s, sampled every 5 ms as the
study's series are, with a start-up bump, single-sample spikes, a growing amplitude."""

import math

import numpy as np
import pytest

from sphfem.study import measures as m

F = 2.4
T = 1.0 / F
W = 2 * math.pi * F
A = 0.01  # the steady amplitude
B = 2 * A  # the start-up bump's height
t = np.arange(1001) * 0.005  # 0 ... 5 s: 12 whole cycles
ground = 0.01 * np.sin(W * t)


def bump(tt):
    """(1 - cos(2 pi t / T)) / 2 over the first cycle: B at t = T/2, smooth, 0 after."""
    return np.where(tt < T, 0.5 * B * (1 - np.cos(2 * math.pi * tt / T)), 0.0)


def started():
    """A sin(wt - 90 deg) + the bump: at t = T/2 both peak, y = A + B."""
    return A * np.sin(W * t - math.pi / 2) + bump(t)


def test_a_clean_sine_gives_its_amplitude_rms_frequency_and_phase():
    for lag in (-90.0, 30.0, 150.0):
        y = A * np.sin(W * t + math.radians(lag))
        r = m.response_measures(t, y, ground, F)
        assert r["cycles"] == 6
        # a sampled sine's peak is within 1 - cos(pi f dt) = 7e-4 of its amplitude
        assert r["steady"] == pytest.approx(A, rel=1e-3)
        assert r["steady_min"] == pytest.approx(A, rel=1e-3)
        assert r["steady_max"] <= A * (1 + 1e-12)
        assert r["rms"] == pytest.approx(A / math.sqrt(2), rel=2e-3)
        assert r["frequency"] == pytest.approx(F, abs=0.005)
        assert r["phase_deg"] == pytest.approx(lag, abs=0.1)
        assert r["filtered_max"] == pytest.approx(A, rel=2e-3)  # the low-pass keeps 2.4 Hz


def test_the_start_up_peak_stands_apart_from_the_steady_amplitude_and_spikes_from_motion():
    y = started()
    spikes = {600: 6 * A, 801: -4 * A}  # t = 3.0 and 4.005 s: single samples in the window
    for k, v in spikes.items():
        y[k] += v
    r = m.response_measures(t, y, ground, F)
    assert r["startup"] == pytest.approx(A + B, rel=2e-3)
    assert r["t_startup"] == pytest.approx(T / 2, abs=0.005)
    assert r["max"] == pytest.approx(abs(y[600]), rel=1e-12) and r["t_max"] == t[600]
    # two of the six cycles hold a spike: the median of the per-cycle peaks does not see them
    assert r["steady"] == pytest.approx(A, rel=1e-3)
    assert r["steady_max"] == pytest.approx(abs(y[600]), rel=1e-12)
    # the low-pass (24 Hz) flattens a 5 ms spike to a quarter or so; the bump stays
    assert r["filtered_max"] == pytest.approx(A + B, rel=1e-2)
    assert r["phase_deg"] == pytest.approx(-90.0, abs=2.0)  # a spike's share: 2 6A dt / 2.5 s
    assert r["frequency"] == pytest.approx(F, abs=0.01)
    # the two cycles with a spike do not move the median of the peaks' phases
    assert r["peak_phase_deg"] == pytest.approx(180.0, abs=2.5)


def test_where_the_steady_peaks_fall_in_the_ground_cycle():
    # y = A sin(wt - 90): its crest at wt = 180 (the ground passing its start going back),
    # its trough at wt = 0, read half a cycle on: 180 too
    r = m.response_measures(t, A * np.sin(W * t - math.pi / 2), ground, F)
    assert r["peak_phase_deg"] == pytest.approx(180.0, abs=2.5)  # 2.16 deg between samples
    assert r["peak_phase_spread_deg"] <= 2.2
    assert r["ground_at_peak"] == pytest.approx(0.0, abs=0.04)
    # y = -A sin(wt): its crest at 270 deg, the ground at its opposite extreme
    r = m.response_measures(t, -A * np.sin(W * t), ground, F)
    assert r["peak_phase_deg"] == pytest.approx(270.0, abs=2.5)
    assert r["ground_at_peak"] == pytest.approx(-1.0, abs=1e-3)
    # in phase with the ground: at its extreme on the tip's side
    r = m.response_measures(t, A * np.sin(W * t), ground, F)
    assert r["peak_phase_deg"] == pytest.approx(90.0, abs=2.5)
    assert r["ground_at_peak"] == pytest.approx(1.0, abs=1e-3)


def test_a_growing_response_gives_the_per_cycle_peaks_smallest_median_and_largest():
    """y = A (1 + g (t - 2.5)) sin(wt): in each cycle the later (negative) crest, at
    (k + 3/4) T, is the larger; the window holds cycles 6 to 11."""
    g = 0.1
    y = A * (1 + g * (t - 2.5)) * np.sin(W * t)
    r = m.response_measures(t, y, ground, F)

    def env(k):
        return A * (1 + g * ((k + 0.75) * T - 2.5))

    assert r["steady_min"] == pytest.approx(env(6), rel=2e-3)
    assert r["steady_max"] == pytest.approx(env(11), rel=2e-3)
    assert r["steady"] == pytest.approx(0.5 * (env(8) + env(9)), rel=2e-3)
    assert m.response_measures(t, y, ground, F, cycles=2)["steady_min"] == pytest.approx(
        env(10), rel=2e-3
    )


def test_the_ground_cycle_phase_of_times_and_the_crossings():
    up = m.upward_crossings(t, ground)  # the ground starts at 0 going up: no crossing there
    assert np.allclose(up[:11], np.arange(1, 12) * T, atol=1e-6)
    times = np.array([0.5 * T, 1 * T + 0.25 * T, 3 * T + 0.5 * T, 7 * T + 0.75 * T])
    phase = m.ground_cycle_phase(t, ground, times, F)
    assert math.isnan(phase[0])  # before the first crossing
    assert np.allclose(phase[1:], [90.0, 180.0, 270.0], atol=1e-3)


def test_the_low_pass_is_zero_phase_and_a_short_series_or_high_cut_off_is_left_alone():
    y = np.sin(W * t)
    f = m.lowpass(t, y, 24.0)
    assert np.max(np.abs(f - y)[100:-100]) < 1e-3  # no delay: a causal filter lags
    assert np.array_equal(m.lowpass(t, y, 150.0), y)  # above Nyquist (100 Hz)


def test_circular_mean_and_median_across_the_wrap():
    mean = m.circular_mean_deg([350.0, 10.0])
    assert min(mean, 360.0 - mean) < 1e-9  # 0, not the arithmetic mean's 180
    assert m.circular_median_deg([355.0, 5.0, 2.0, 0.0, 100.0]) == 2.0  # the outlier aside
    assert m.circular_spread_deg([350.0, 10.0], 0.0) == pytest.approx(10.0)


def test_members_parting_finds_when_the_contact_first_decides_differently(tmp_path):
    """Two members whose tips agree to t = 0.02 s and then differ by 2 % of the signal,
    their invader counts differing from that row: the parting's first time is 0.02 s, the
    spread 0 before it and |a - b| / 2 over the RMS after."""
    from sphfem.study.report import Ensemble, Run, members_parting

    tip = A * np.sin(W * t)
    later = t >= 0.02 - 1e-12
    runs = []
    for k, shift in enumerate((0.0, 0.02 * A)):
        series = {"t": t, "baffle_ux_tip": tip + np.where(later, shift, 0.0),
                  "baffle_invaders": np.where(later, k, 0.0)}  # fmt: skip
        runs.append(Run(tmp_path / f"m{k}", None, {"state": "finished"}, series))
    ((e, dx, first, at, one_code),) = members_parting([Ensemble(1e7, 0.003, runs)],
                                                       times=(0.015, 0.05))  # fmt: skip
    assert first == pytest.approx(0.02) and at[0] == 0.0
    u = np.array([r.series["baffle_ux_tip"] for r in runs])
    assert at[1] == pytest.approx(0.01 * A / np.sqrt(np.mean(u**2)), rel=1e-9)
