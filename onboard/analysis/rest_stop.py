"""Where an impact's rest begins, and which of it holds still (pure): the detector closes an
impact at a rest window and holds the rest after it (onboard.detect); a last slow creep can pass
that window for rest, and a probe at rest can tilt or be lifted within the hold. These find the
step down from a last braking to rest, the steady part of the rest that gives the bias, and the
sample the speed integrates back from (onboard.analysis.kinematics).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.level_change import last_level_start
from onboard.analysis.order_stats import robust_std
from onboard.detect_config import WATER_REST_WINDOW_S
from onboard.units import G0_MPS2

FloatArray = NDArray[np.float64]

#: The detector's rest start is moved where the samples after it step down from a last braking to
#: the rest's level by this many sd of the step (the largest of a whole record's trial steps: pure
#: noise reaches 3.5 sd about one time in a thousand).
STOP_STEP_SD = 4.0
#: ... and the samples before the step read this many sd above what rest reads after a free fall.
BRAKING_SD = 2.0
#: The least rest left after a moved stop (s, and at least MIN_REST_SAMPLES).
MIN_REST_S, MIN_REST_SAMPLES = 0.005, 20
#: The rest the speed is integrated back from (s past the stop): the rest's integrated noise
#: enters the speed, so no more of it than the detector's window in air, and under water its whole
#: bias-giving window.
REST_INTEGRATED_S = 0.03


def integration_end(n: int, i_stop: int, dt: float, water: bool, no_rest: bool) -> int:
    """The sample the speed integrates back from, of ``n``: REST_INTEGRATED_S (WATER_REST_WINDOW_S
    under water) past the stop, or the record's end. Counted in samples of ``dt`` (s), not timed:
    the stream's time stamps must not move it."""
    if no_rest:
        return n - 1
    span = WATER_REST_WINDOW_S if water else REST_INTEGRATED_S
    return min(i_stop + int(round(span / dt)), n - 1)


def first_stop(raw: FloatArray, i_stop: int, dt: float, descent_reads_g: bool = True,
               rest_ref: tuple[float, float] | None = None) -> int:
    """The rest's start: the detector's, or later where the samples after it step down (the
    likeliest single step in level, and a clear one) from a last braking to what rest reads,
    whatever the bias and the gain. The detector's rest start comes early where the last braking
    is weak (low gravity, or a noisy sensor), which would put braking samples into the rest.
    ``rest_ref``: what rest reads after a free fall (its level plus g, m/s^2) and its 1 sd; the
    samples before the step must read clearly above it too (braking), not the rest before a
    probe tilts or is lifted (whose reading steps down as well). ``dt``: the sample interval (s)."""
    x = raw[i_stop:]
    n = x.size
    m = max(MIN_REST_SAMPLES, int(MIN_REST_S / dt)) if dt > 0 else MIN_REST_SAMPLES
    if n < 2 * m or not descent_reads_g:
        # under water the descent need not read +g and the bias rests on the rest alone, which a
        # preliminary speed would need first: the detector's rest window is the rest
        return i_stop
    cs = np.cumsum(x)
    k = np.arange(1, n - m + 1)
    step = cs[k - 1] / k - (cs[-1] - cs[k - 1]) / (n - k)  # braking reads more than rest
    # the step over its sd (band-limited noise: about two samples per independent one)
    score = step * np.sqrt(k * (n - k) / n)
    best = int(np.argmax(score))
    noise = robust_std(x[n // 2:])
    if noise <= 0 or score[best] < STOP_STEP_SD * noise * math.sqrt(2.0):
        return i_stop
    kb = int(k[best])
    if rest_ref is not None:
        above = float(cs[kb - 1]) / kb - rest_ref[0]
        if above < BRAKING_SD * math.hypot(noise * math.sqrt(2.0 / kb), rest_ref[1]):
            return i_stop
    return i_stop + kb


#: The rest's level is followed in windows of this many seconds: it ends, for the bias, at the first
#: window whose mean leaves the first's by STEADY_SD sd of that difference (a lift, a tilt).
STEADY_WINDOW_S, STEADY_SD = 0.03, 4.0


def steady_end(x: FloatArray, dt: float, corr: float) -> int:
    """How many of the rest's samples ``x`` (from its start) keep its first window's level: the
    held rest may end in a lift or a tilt the detector's sample bound lets through. ``corr``: how
    many samples of the noise count as one independent one."""
    w = max(int(round(STEADY_WINDOW_S / dt)), 10)
    if x.size < 2 * w:
        return x.size
    first = x[:w]
    ref, noise = float(np.mean(first)), robust_std(first)
    tol = STEADY_SD * noise * math.sqrt(2.0 * corr / w)  # two windows' means' difference
    for i in range(w, x.size - w + 1, w):
        if abs(float(np.mean(x[i:i + w])) - ref) > tol:
            # the change may have begun within the window before, short of its tolerance
            return max(i - w, w)
    return x.size


#: A record that ends soon after the stop (no rest window) still gives the speed, integrated back
#: from its end, where its last samples read +g within the noise: at least this long (s) and this
#: many samples after the stop, the last step down in the level of the record's last
#: STILL_SEARCH_S (the braking's end), less STILL_SETTLE_SAMPLES for the anti-alias filter's
#: tail. A probe still braking at the end of the record reads well above +g there.
STILL_TAIL_S = 3e-4
STILL_TAIL_SAMPLES = 4
STILL_SETTLE_SAMPLES = 2
STILL_SEARCH_S = 0.01


def ends_still(raw_mps2: FloatArray, dt_s: float, bias_mps2: float, scale: float,
               noise_mps2: float, noise_corr_samples: float, g: float) -> bool:
    """Does a record without a full rest window (``raw_mps2``, as read, ``dt_s`` apart; the
    sensor's bias, gain ``scale``, noise and its correlation in samples as measured) still end
    with the probe still, its samples after the braking's end reading +g within the noise? Then
    the integration back from the end holds."""
    n_min = max(STILL_TAIL_SAMPLES, int(round(STILL_TAIL_S / dt_s)))
    last = (raw_mps2[-max(int(STILL_SEARCH_S / dt_s), 4 * n_min):] - bias_mps2) / scale - g
    tail = last[last_level_start(last, dt_s, noise_corr_samples, (n_min, 0.0))
                + STILL_SETTLE_SAMPLES:]
    if tail.size < n_min:
        return False
    tol = max(0.1 * G0_MPS2, 4.0 * noise_mps2 * math.sqrt(noise_corr_samples / tail.size))
    return abs(float(np.mean(tail))) <= tol
