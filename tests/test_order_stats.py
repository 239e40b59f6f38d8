"""The analysis's median is np.median's value."""

from __future__ import annotations

import math

import numpy as np

from onboard.analysis.order_stats import median


def test_median_equals_numpy() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 4, 7, 8, 60, 61, 500):
        for _ in range(20):
            x = rng.normal(size=n) * rng.uniform(0.1, 1e4)
            assert median(x) == float(np.median(x))
    assert math.isnan(median(np.array([1.0, np.nan, 2.0])))
    assert math.isnan(median(np.zeros(0)))
