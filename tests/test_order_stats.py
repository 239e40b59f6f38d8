"""The analysis's median is np.median's value; its robust noise level sees the ADC's step."""

from __future__ import annotations

import math

import numpy as np

from onboard.analysis.order_stats import median, robust_std
from onboard.quantisation import quantum


def test_median_equals_numpy() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 4, 7, 8, 60, 61, 500):
        for _ in range(20):
            x = rng.normal(size=n) * rng.uniform(0.1, 1e4)
            assert median(x) == float(np.median(x))
    assert math.isnan(median(np.array([1.0, np.nan, 2.0])))
    assert math.isnan(median(np.zeros(0)))


def test_noise_under_one_adc_step_is_not_read_as_none() -> None:
    """White noise of 0.3 and 0.6 LSB on a 16-bit +-500 g ADC leaves most samples on one code: the
    MAD reads 0 (which made a 1-LSB flip 17 ms before contact a clear onset) or one step. The level
    is then the sd of the values near the median, at least LSB/sqrt(12); noise of 3 LSB is read as
    before (MAD), within 5 %; a knock of 40 LSB among them is still left out."""
    lsb = 2 * 500 * 9.80665 / 65536
    rng = np.random.default_rng(4)
    for sd_lsb in (0.3, 0.6, 3.0):
        x = np.rint((0.25 * lsb + sd_lsb * lsb * rng.standard_normal(2000)) / lsb) * lsb
        assert math.isclose(quantum(x), lsb, rel_tol=1e-9)
        mad = 1.4826 * median(np.abs(x - median(x)))
        got = robust_std(x)
        if sd_lsb < 1:
            assert mad < lsb and got >= lsb / math.sqrt(12)
            # measured: 0.41 and 0.66 LSB (the reading's own flicker, quantisation in)
            assert abs(got / lsb - math.hypot(sd_lsb, 1 / math.sqrt(12))) < 0.12
            x[:5] += 40 * lsb
            assert robust_std(x) < 1.1 * got
        else:
            assert got == mad and abs(mad / (sd_lsb * lsb) - 1) < 0.05
    assert quantum(np.full(10, 3.0)) == 0.0 and robust_std(np.full(10, 3.0)) == 0.0
    assert math.isnan(robust_std(np.zeros(0)))
