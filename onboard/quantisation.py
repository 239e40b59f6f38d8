"""The noise of a quantised reading (pure): an ADC step the noise does not cover leaves most quiet
samples on one code, where the median absolute deviation reads 0 or one step. Shared by the
detector (onboard.detect_levels) and the analysis (onboard.analysis.order_stats)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Values this many steps from the centre still count as the quiet reading's own flicker (farther
#: ones are what the MAD was there to leave out: a knock, a step).
NEAR_STEPS = 3.5


def quantum(x: FloatArray) -> float:
    """The step of the grid the values of ``x`` lie on (the ADC's least significant bit, in the
    units of ``x``): the smallest gap between distinct values. 0 for fewer than two distinct
    values; for values on no grid, a gap far under their noise."""
    u = np.unique(x)
    return float(np.min(np.diff(u))) if u.size > 1 else 0.0


def quantised_sd(x: FloatArray, centre: float, mad_sd: float, step: float) -> float:
    """The noise sd of ``x`` (its median ``centre``, its MAD-based sd ``mad_sd``) read on a grid
    of ``step``: ``mad_sd`` where that is at least one step; else the sd of the values within
    NEAR_STEPS steps of the centre, and not under the quantisation's own, step / sqrt(12)."""
    if not step > 0 or mad_sd >= step or not x.size:
        return mad_sd
    near = x[np.abs(x - centre) <= NEAR_STEPS * step]
    sd = float(np.std(near)) if near.size > 1 else 0.0
    return max(sd, mad_sd, step / math.sqrt(12.0))
