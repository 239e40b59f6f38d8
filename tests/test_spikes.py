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
