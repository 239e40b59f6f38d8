"""Where the quiet stretch before contact begins (pure): the last change of level in a trace.

A probe hung from a hand, a frame or a winch reads +g until it is let go, then 0 in free fall; a
knock while it is handled reads anything. Only the free fall sets the bias (it reads 0), so the
samples taken for it must start after the release. The release is a step in the mean: the split
of the segment whose two means differ by the most standard errors (the one-change-point test),
repeated on what follows while a step stands out.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.order_stats import robust_std

FloatArray = NDArray[np.float64]

#: A step counts where the two means differ by more than this many standard errors: on pure white
#: noise of 100-2500 samples none of 10000 trials found one; a hang's +g before 25-40 ms of free
#: fall in a 50 ms window at 10 kHz is found every time up to 1 g rms of noise, 3-8 times in 10
#: at 2 g, 1-2 in 10 at 3 g (there it stands 2-4 sd out, and the data cannot tell).
STEP_SD = 5.0
#: Each side of a split holds at least this many samples (and this long, s).
MIN_SIDE_SAMPLES = 10
MIN_SIDE_S = 0.003
#: At most this many steps are taken off (a knock, then the release).
MAX_STEPS = 3


def _noise_sd(x: FloatArray) -> float:
    """The white noise's sd from the samples' first differences (a step in the level moves one
    difference only), robustly: MAD / sqrt(2)."""
    return robust_std(np.diff(x)) / math.sqrt(2.0) if x.size > 1 else 0.0


def last_level_start(x: FloatArray, dt_s: float, corr_samples: float = 1.0,
                     min_side: tuple[int, float] = (MIN_SIDE_SAMPLES, MIN_SIDE_S)) -> int:
    """Index into ``x`` where its last run at one level begins (0: no step found). ``corr_samples``:
    how many samples of the noise count as one independent one (band-limited noise); ``min_side``:
    the fewest samples, and seconds, either side of a step holds."""
    min_n = max(min_side[0], int(math.ceil(min_side[1] / dt_s)))
    start = 0
    for _ in range(MAX_STEPS):
        seg = x[start:]
        n = seg.size
        if n < 2 * min_n:
            break
        sd = _noise_sd(seg) * math.sqrt(max(corr_samples, 1.0))
        if not sd > 0:
            break
        c = np.cumsum(seg)
        k = np.arange(min_n, n - min_n + 1)
        m1 = c[k - 1] / k
        m2 = (c[-1] - c[k - 1]) / (n - k)
        t = np.abs(m1 - m2) / (sd * np.sqrt(1.0 / k + 1.0 / (n - k)))
        j = int(np.argmax(t))
        if t[j] < STEP_SD:
            break
        start += int(k[j])
    return start
