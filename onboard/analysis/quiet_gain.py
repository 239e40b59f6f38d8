"""What the quiet segments say of the sensor (pure): free fall reads 0 and rest +g, so the rest's
level over the free fall's is g times the gain; or the rest still brakes (it reads high), or it is
not vertical (it reads low: g cos(tilt)). Used by onboard.analysis.kinematics.measure."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.order_stats import robust_std

FloatArray = NDArray[np.float64]

#: A gain read off the quiet segments further than this many sd from the stated one is not used:
#: the rest is not the +g it should be (a tilted or still-settling probe, a hang).
GAIN_OUTLIER_SD = 4.0
#: The quiet segments' reading of the gain is no better than this (relative, 1 sd): the rest's
#: first samples may still hold the last of the settling, the free fall's last the onset's first.
GAIN_FLOOR = 0.003
#: ... and is used only where its sd is at most this share of the stated one: a reading about as
#: uncertain as the stated gain would trade a known gain for a noisier one.
GAIN_READING_MAX_SHARE = 1.0


#: The rest reads this many sd of the difference above +g plus the free fall's bias: the probe is
#: still braking there. One-sided: a tilted probe reads less than g; where the rest wrongly reads
#: high, leaving it out costs only its share of the bias's precision.
REST_HIGH_SD = 2.5
#: ... and by more than this share of g: a rest that reads high by less may hold a gain error the
#: probe file does not state (item 6's envelope: 2 %), and a creep at low gravity reads more.
REST_HIGH_GAIN = 0.02


def quiet_difference(pre_raw: FloatArray, rest_raw: FloatArray, corr: float
                     ) -> tuple[float, float]:
    """The rest's mean less the free fall's (m/s^2: g times the gain, plus any surplus the rest
    holds), and that difference's variance (white noise correlated over ``corr`` samples)."""
    diff = float(np.mean(rest_raw)) - float(np.mean(pre_raw))
    var = corr * (robust_std(pre_raw) ** 2 / pre_raw.size
                  + robust_std(rest_raw) ** 2 / rest_raw.size)
    return diff, var


def rest_reads_high(diff: float, var: float, g_read: float, g_read_sd: float) -> bool:
    """Does the rest read higher than the free fall's level plus ``g_read`` (m/s^2, g as the
    sensor reads it, known to ``g_read_sd``) by more than REST_HIGH_SD sd of that difference and
    REST_HIGH_GAIN of g? ``diff`` and ``var``: the quiet segments' :func:`quiet_difference`."""
    return diff - g_read > REST_HIGH_SD * math.sqrt(var + g_read_sd**2) + REST_HIGH_GAIN * g_read


#: The rest reads this many sd (of the stated gain, the reading and its floor together) below the
#: free fall's level plus g: no gain error the probe file allows, but a rest that is not vertical
#: (an axial sensor reads g cos(tilt): 1.5 % low at 10 deg, 3.4 % at 15, 6 % at 20).
REST_LOW_SD = 2.5


def rest_reads_low(diff: float, var: float, g_read: float, g_read_sd: float) -> bool:
    """Does the rest read lower than the free fall's level plus ``g_read`` by more than REST_LOW_SD
    sd? ``diff`` and ``var``: the quiet segments' :func:`quiet_difference`."""
    sd = math.sqrt(var + g_read_sd**2 + (GAIN_FLOOR * g_read) ** 2)
    return g_read - diff > REST_LOW_SD * sd


def combined_gain(offset: float, var: float, prior_sd: float) -> tuple[float, float] | None:
    """(gain, its 1 sd), relative to the nominal: a reading ``offset`` from it (relative, its
    variance ``var``) combined by their variances with the gain in use (1 +- ``prior_sd``); None
    for a reading that is not finite or lies beyond GAIN_OUTLIER_SD sd of the two together."""
    prior = prior_sd * prior_sd
    if not math.isfinite(offset) or abs(offset) > GAIN_OUTLIER_SD * math.sqrt(prior + var):
        return None
    w = prior / (prior + var)
    return 1.0 + w * offset, math.sqrt(prior * var / (prior + var))


def calibrated_gain(diff: float, diff_var: float, g: float, gain_sd: float) -> tuple[float, float]:
    """(gain, its 1 sd), both relative to the nominal: the stated gain (1 +- ``gain_sd``) combined,
    by their variances, with what the quiet segments read, (rest mean - free-fall mean) / g
    (``diff``, its variance ``diff_var``: :func:`quiet_difference`). A short or noisy quiet
    segment leaves the stated gain almost as it was; a long quiet one measures it. A reading under
    the stated gain keeps that within 1 sd: a rest a little off vertical reads low too."""
    if gain_sd <= 0.0:
        return 1.0, gain_sd
    var = diff_var / (g * g) + GAIN_FLOOR**2
    if var > (GAIN_READING_MAX_SHARE * gain_sd) ** 2:
        return 1.0, gain_sd  # too short or noisy a reading to improve on the stated gain
    got = combined_gain(diff / g - 1.0, var, gain_sd)
    if got is None:
        return 1.0, gain_sd
    gain, sd = got
    if gain < 1.0:
        # a rest that is not quite vertical reads low as well (g cos(tilt)): the stated gain
        # stays within the interval
        sd = math.hypot(sd, 1.0 - gain)
    return gain, sd
