"""The numpy-only peak finder and running median of onboard.analysis.spikes match scipy's."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import median_filter
from scipy.signal import find_peaks

from onboard.analysis.spikes import _peaks, _running_median, find_spikes


def test_peaks_and_running_median_match_scipy() -> None:
    rng = np.random.default_rng(0)
    for _ in range(30):
        y = rng.normal(size=2000)
        np.testing.assert_array_equal(_peaks(y, 1.5, 7), find_peaks(y, height=1.5, distance=7)[0])
        np.testing.assert_allclose(_running_median(y, 61), median_filter(y, size=61, mode="nearest"))


def test_spikes_found_at_their_depths() -> None:
    t = np.arange(4000) / 20000.0
    v = np.full(t.size, 5.0)
    z = 5.0 * t
    resid = np.random.default_rng(1).normal(0, 0.2, t.size)
    depths = np.arange(0.01, 0.19, 0.015)
    for d in depths:
        i = int(d / 5.0 * 20000)
        resid[i - 2:i + 3] += [20, 60, 100, 60, 20]
    s = find_spikes(t, z, v, resid, noise_mps2=0.2, scale_mps2=100.0)
    assert s.count == depths.size
    np.testing.assert_allclose(s.depth_m, depths, atol=1e-4)
    assert s.grain_size_m() is not None and abs(s.grain_size_m() - 0.015) < 1e-4
    assert s.mask.sum() >= 5 * depths.size


def test_a_pulse_too_large_for_a_grain_is_left_out() -> None:
    """Grain pulses at 5 m/s, and at the end, near the stop (0.2 m/s), one with the impulse of a
    stiff layer: a grain with that momentum would be ~0.2 m across, so it is no grain."""
    t = np.arange(4000) / 20000.0
    v = np.linspace(5.0, 0.2, t.size)
    z = np.cumsum(v) / 20000.0
    resid = np.random.default_rng(1).normal(0, 0.2, t.size)
    for d_i in range(400, 3400, 300):
        resid[d_i - 2:d_i + 3] += [20, 60, 100, 60, 20]
    resid[3700:3760] += 400.0 * np.sin(np.linspace(0.0, np.pi, 60))  # 3 ms at 400 m/s^2
    s = find_spikes(t, z, v, resid, noise_mps2=0.2, scale_mps2=100.0)
    kept = s.without_steps(probe_mass_kg=7.0, max_grain_m=0.1)
    assert kept.steps == 1 and kept.count == s.count - 1
    assert float(kept.depth_m.max()) < float(z[3600])  # the late one is the one left out
    assert kept.without_steps(7.0, 0.1).steps == 1  # nothing more to leave out


def _pulse_at(t: np.ndarray, t_pk: float, height: float) -> np.ndarray:
    """A 0.4 ms half-sine of ``height`` peaking at ``t_pk`` (s)."""
    ph = (t - t_pk) / 0.0004 + 0.5
    return np.where((ph >= 0) & (ph <= 1), height * np.sin(np.pi * np.clip(ph, 0, 1)), 0.0)


def test_a_grain_as_the_cone_enters_needs_a_quarter_more_not_twice() -> None:
    """Within 1 ms of contact a pulse stands 1.25 bars clear (ENTRY_FACTOR), near a stage
    boundary twice (GUARD_FACTOR): a grain met in the cone's first millimetres at 1.6 bars is
    found there and not at a boundary; at 1.1 bars it is found at neither."""
    t = np.arange(4000) / 20000.0
    v = np.full(t.size, 10.0)
    z = 10.0 * t
    noise, scale = 0.2, 10.0  # the bar: 5 noise rms, 1.0 m/s^2
    for height, at_entry, at_stage in ((1.6, 1, 0), (1.1, 0, 0)):
        resid = np.random.default_rng(3).normal(0, noise, t.size)
        resid += _pulse_at(t, 0.0006, height) + _pulse_at(t, 0.0606, height)
        s = find_spikes(t, z, v, resid, noise, scale, boundaries_m=(0.606,))
        assert s.threshold_mps2 == 1.0
        found = np.round(s.depth_m / 10.0, 4)
        assert (0.0006 in found) == bool(at_entry), (height, found)
        assert (0.0606 in found) == bool(at_stage), (height, found)


def test_a_sensor_quieter_than_the_fit_takes_the_fits_error_for_its_noise() -> None:
    """A noise-free residual: a bump of 1 % of the smooth model's 1000 m/s^2 peak at the cone's
    burial (what the fit leaves at a slope break) and a 3 % grain pulse mid-trace. With the peak
    given, the bar is 5 x 0.2 % of it (MODEL_NOISE_SHARE) and only the grain stands; without it
    the bar is 2.5 % of the mean and the bump reads as a second grain."""
    t = np.arange(4000) / 20000.0
    v = np.full(t.size, 10.0)
    z = 10.0 * t
    resid = _pulse_at(t, 0.0606, 10.0) + _pulse_at(t, 0.1206, 30.0)
    quiet = find_spikes(t, z, v, resid, 0.0, 100.0, boundaries_m=(0.606,), peak_mps2=1000.0)
    assert quiet.threshold_mps2 == 10.0
    np.testing.assert_allclose(quiet.depth_m, [1.206], atol=2e-3)
    bare = find_spikes(t, z, v, resid, 0.0, 100.0, boundaries_m=(0.606,))
    assert bare.threshold_mps2 == 2.5 and bare.count == 2
