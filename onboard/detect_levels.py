"""The quiet-level statistics of the impact detector (onboard.detect), one window at a time or for
many whole windows at once, the level they keep (QuietLevel), and the samples a time base misses
(pure: arrays in, numbers out).

The detector stops every level window (~20 ms) of a quiet stream for the window's median (the
level) and its split noise. In a long block of quiet stream, :func:`window_stats` gives the same
figures for all its whole windows with a handful of array operations instead of five per window:
each figure is an order statistic (a value of the window, not an average), so the bulk and the
per-window forms agree exactly, bit for bit.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import NDArray

from onboard.quantisation import quantised_sd, quantum

FloatArray = NDArray[np.float64]

#: The split noise's scale: the rms of white Gaussian noise per unit of median absolute deviation.
MAD_TO_RMS = 1.4826


def median(x: FloatArray) -> float:
    """The middle order statistic (the upper of the two for an even size): a robust level at a
    fraction of np.median's cost, which the stream pays every 20 ms of samples."""
    k = x.size // 2
    return float(np.partition(x, k)[k])


def split_noise(x: FloatArray, step: float = 0.0) -> float:
    """Robust noise rms of a quiet window (m/s^2): the smaller of its two halves' median absolute
    deviations, so a release (a step from +g to 0) inside the window does not pass for noise. On
    an ADC ``step`` the noise does not cover, each half's is the sd of its values near its median
    (onboard.quantisation.quantised_sd): the MAD reads 0 there."""
    if x.size < 8:
        return 0.0
    h = x.size // 2
    out = math.inf
    for p in (x[:h], x[h:]):
        c = median(p)
        out = min(out, quantised_sd(p, c, MAD_TO_RMS * median(np.abs(p - c)), step))
    return out


def _row_medians(x: FloatArray, scratch: bool = False) -> FloatArray:
    """:func:`median` of every row of ``x`` (``scratch``: ``x`` may be reordered in place)."""
    k = x.shape[1] // 2
    y = x if scratch else x.copy()
    y.partition(k, axis=1)
    return y[:, k]


def _row_mads(x: FloatArray) -> FloatArray:
    """The median absolute deviation (from the row's :func:`median`) of every row of ``x``."""
    return _row_medians(np.abs(x - _row_medians(x)[:, None]), scratch=True)


def window_stats(x: FloatArray, window: int, step: float = 0.0
                 ) -> tuple[list[float], list[float], list[float]]:
    """For each whole ``window`` of ``x`` (``x.size`` a multiple of it, ``window`` >= 8): its
    maximum, its :func:`median` and its :func:`split_noise` (on the ADC ``step``), as floats equal
    to the per-window ones."""
    rows = x.reshape(-1, window)
    h = window // 2
    if window % 2 == 0:  # the halves of equal size: all of them as the rows of one array
        noise = MAD_TO_RMS * _row_mads(x.reshape(-1, h)).reshape(-1, 2).min(axis=1)
    else:
        noise = MAD_TO_RMS * np.minimum(_row_mads(rows[:, :h]), _row_mads(rows[:, h:]))
    out = noise.tolist()
    if step > 0:
        # a half under one step takes the per-window path (the MAD may read 0 there)
        for i in np.flatnonzero(noise < step):
            out[i] = split_noise(rows[i], step)
    return rows.max(axis=1).tolist(), _row_medians(rows).tolist(), out


#: A slow onset is measured from the lowest level of this many windows (~100 ms) before it.
SLOW_BASE_WINDOWS = 5


class QuietLevel:
    """The quiet stream's level (m/s^2: the median of its last level window), that window's split
    noise, the levels of the last SLOW_BASE_WINDOWS windows before it (a slow onset is measured
    from the lowest: the level may follow the first part of its rise), and the ADC's step, read
    off the stream's first level window once (None: not yet; onboard.quantisation)."""

    __slots__ = ("level", "noise", "recent", "step")

    def __init__(self) -> None:
        self.level = math.nan
        self.noise = 0.0
        self.recent: deque[float] = deque(maxlen=SLOW_BASE_WINDOWS)
        self.step: float | None = None

    def follows(self, new: float, trigger_mps2: float) -> bool:
        """Is a window's median ``new`` taken as the level? A rise of more than a quarter of the
        trigger is not followed, so a slow onset cannot drag the level up until it never
        triggers; a fall (release into free fall) is followed at once."""
        return not math.isfinite(self.level) or new <= self.level + 0.25 * trigger_mps2

    def take(self, new: float, noise: float) -> None:
        """``new`` is the level now, ``noise`` its noise; the last level joins the recent ones."""
        if math.isfinite(self.level):
            self.recent.append(self.level)
        self.level, self.noise = new, noise

    def take_window(self, x: FloatArray, new: float) -> None:
        """:meth:`take` a window's samples ``x`` (their median ``new``), their split noise on the
        stream's ADC step (the first window reads it)."""
        if self.step is None:
            self.step = quantum(x)
        self.take(new, split_noise(x, self.step))

    def base(self) -> float:
        """The lowest of the level and the recent ones (m/s^2)."""
        return min([self.level, *self.recent])

    def restart(self) -> None:
        """No level (the rest after an impact will be the new one); the step stays the stream's."""
        self.level = math.nan
        self.recent.clear()


def count_missing(t_s: FloatArray) -> int:
    """Samples missing in time gaps longer than 1.5 sample periods (median period)."""
    if t_s.size < 3:
        return 0
    dt = np.diff(t_s)
    period = float(np.median(dt))
    gaps = dt[dt > 1.5 * period]
    return int(np.sum(np.rint(gaps / period) - 1))
