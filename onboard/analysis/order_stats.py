"""np.median's value at a fraction of its cost on the small arrays of the analysis (pure).

np.median goes through numpy's generic reduction machinery, about 15 us a call whatever the size;
the analysis takes hundreds of medians of a few dozen samples per impact (noise levels, the spike
test's windows). A sort of the few samples gives the same value.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def median(x: FloatArray) -> float:
    """The median of ``x`` as np.median gives it (the mean of the two middle values for an even
    size; NaN if ``x`` holds a NaN or is empty)."""
    n = x.size
    if n == 0:
        return math.nan
    s = np.sort(x, axis=None)
    if math.isnan(float(s[-1])):  # a sort puts NaNs last
        return math.nan
    h = n // 2
    return float(s[h]) if n % 2 else float((s[h - 1] + s[h]) / 2.0)


def robust_std(x: FloatArray) -> float:
    """The standard deviation of normal noise in ``x`` from its median absolute deviation
    (1.4826 MAD): what a few outliers or a step leave alone; not below the quantisation's own
    (:func:`quantum` / sqrt(12)). NaN for an empty ``x``."""
    if not x.size:
        return math.nan
    # noise under one step of the ADC leaves most samples on one code: the MAD reads 0 there
    return max(1.4826 * median(np.abs(x - median(x))), quantum(x) / math.sqrt(12.0))


def quantum(x: FloatArray) -> float:
    """The step of the grid the values of ``x`` lie on (the ADC's least significant bit, in the
    units of ``x``): the smallest gap between distinct values. 0 for fewer than two distinct
    values; for values on no grid, a gap far under their noise."""
    u = np.unique(x)
    return float(np.min(np.diff(u))) if u.size > 1 else 0.0
