"""np.median's value at a fraction of its cost on the small arrays of the analysis (pure).

np.median goes through numpy's generic reduction machinery, about 15 us a call whatever the size;
the analysis takes hundreds of medians of a few dozen samples per impact (noise levels, the spike
test's windows). A sort of the few samples gives the same value.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.quantisation import quantised_sd, quantum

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
    (1.4826 MAD): what a few outliers or a step leave alone. On a grid coarser than that
    (an ADC step the noise does not cover), the sd of the values near the median, at least the
    step over sqrt(12) (onboard.quantisation). NaN for an empty ``x``."""
    if not x.size:
        return math.nan
    centre = median(x)
    mad_sd = 1.4826 * median(np.abs(x - centre))
    return quantised_sd(x, centre, mad_sd, quantum(x))
