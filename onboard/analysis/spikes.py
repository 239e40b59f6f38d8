"""Grain-contact spikes in the residual of a smooth model fit, and the grain size they imply (pure).

Coarse grains meet the tip one by one: each contact is a short positive impulse on top of the smooth
resistance of the matrix. Spikes are the peaks of the fit residual (high-passed by a running median, so
a slow model mismatch does not count) that stand clear of the sensor noise; their depths come from the
measured kinematics, so the spacing in depth (time between peaks times probe speed) estimates the grain
size directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter
from scipy.signal import find_peaks

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Spikes:
    depth_m: FloatArray  # depth of each spike
    height_mps2: FloatArray  # its height above the smooth residual
    threshold_mps2: float
    spikiness: float  # share of the residual energy in the spikes (0..1)
    mask: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))  # samples in spikes

    @property
    def count(self) -> int:
        return int(self.depth_m.size)

    def grain_size_m(self) -> float | None:
        """Median spacing in depth of consecutive spikes, or None with fewer than 3 spikes."""
        if self.depth_m.size < 3:
            return None
        gaps = np.diff(np.sort(self.depth_m))
        return float(np.median(gaps))


def find_spikes(t_s: FloatArray, depth_m: FloatArray, v_mps: FloatArray, residual_mps2: FloatArray,
                noise_mps2: float, scale_mps2: float) -> Spikes:
    """Spikes in ``residual_mps2`` (measured minus smooth model, on the kinematics grid).

    ``noise_mps2`` is the sensor's white noise; ``scale_mps2`` the typical soil deceleration, against
    which a spike must also be large (a few per cent) so that model error in a smooth soil is not read
    as grains.
    """
    n = residual_mps2.size
    if n < 16:
        return Spikes(np.zeros(0), np.zeros(0), math.inf, 0.0)
    dt = float(np.median(np.diff(t_s)))
    v0 = float(v_mps[0]) if v_mps.size else 0.0
    moving = v_mps > 0.05 * v0
    win = max(5, int(round(0.003 / dt)) | 1)
    base = median_filter(residual_mps2, size=win, mode="nearest")
    hp = residual_mps2 - base
    thr = max(8.0 * noise_mps2, 0.04 * scale_mps2)
    # spikes closer than ~0.2 ms are one contact smeared by the anti-alias filter
    dist = max(1, int(round(0.0002 / dt)))
    peaks, props = find_peaks(np.where(moving, hp, 0.0), height=thr, distance=dist)
    energy = float(np.sum(hp[moving] ** 2))
    in_spikes = float(np.sum(np.clip(hp[moving], 0, None)[np.abs(hp[moving]) > thr] ** 2))
    # each spike's extent: where it stays above a quarter of the threshold, plus the filter's smear
    above = hp > 0.25 * thr
    mask = np.zeros(n, dtype=bool)
    pad = max(1, int(round(0.0002 / dt)))
    for pk in peaks:
        lo = pk
        while lo > 0 and above[lo - 1]:
            lo -= 1
        hi = pk
        while hi < n - 1 and above[hi + 1]:
            hi += 1
        mask[max(lo - pad, 0):hi + pad + 1] = True
    return Spikes(depth_m[peaks], props["peak_heights"], thr,
                  in_spikes / energy if energy > 0 else 0.0, mask)
