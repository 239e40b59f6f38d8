"""The impact detector's test for rest (onboard.detect): where the probe reads +g, steadily,
for a whole rest window (pure: arrays in, numbers out).

Rest reads +g plus the sensor's bias. A free fall before the trigger reads the bias itself. At
low gravity a bias of 0.5 m/s^2 is a third of the Moon's g, so after a free fall the rest is
looked for around +g plus the bias, not +g.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np
from numpy.typing import NDArray

from onboard.detect_config import DetectorConfig
from onboard.units import G0_MPS2

FloatArray = NDArray[np.float64]

#: The largest bias the pre-trigger level may move the rest's centre by (m/s^2): item 6's
#: envelope is +-0.5 m/s^2; past 1 m/s^2 the level is something else (a swing, a slope).
MAX_BIAS_MPS2 = 1.0
#: Per-sample tolerance: the chance that noise alone breaks a rest window anywhere in it.
WINDOW_BREAK_P = 5e-4
MIN_SAMPLE_SD = 4.5
#: The least change between a rest window's halves (g) that is taken for a trend, not rest.
TREND_G = 0.05


def rest_center_mps2(gravity_mps2: float, level_mps2: float) -> float:
    """What rest reads (m/s^2): +g plus the bias a free fall's pre-trigger ``level_mps2`` shows.
    After a hang or a steady descent (a level near +g) the centre stays +g: a descent short of
    its terminal speed reads g - dv/dt, not g plus the bias. NaN: no level, +g."""
    g = gravity_mps2
    if not (math.isfinite(level_mps2) and abs(level_mps2) < 0.5 * g):
        return g
    return g + min(max(level_mps2, -MAX_BIAS_MPS2), MAX_BIAS_MPS2)


def sample_sd(n_win: int) -> float:
    """Noise sd a rest sample may stray: the larger of MIN_SAMPLE_SD and the two-sided bound that
    white noise passes with probability WINDOW_BREAK_P somewhere in ``n_win`` samples (a 30 ms
    window at 50 kHz holds 1500)."""
    return max(MIN_SAMPLE_SD, -NormalDist().inv_cdf(0.5 * WINDOW_BREAK_P / max(n_win, 1)))


def rest_tolerances(config: DetectorConfig, noise_mps2: float, n_win: int
                    ) -> tuple[float, float, float]:
    """(per-sample, window-mean, trend) tolerances of rest around its centre, m/s^2. Each sample
    of a rest window lies within the larger of ``rest_tol_g`` and :func:`sample_sd` noise rms,
    and the window's mean within ``rest_tol_g`` (or the mean's own noise): on a noisy sensor
    single samples stray, but a slow braking plateau still shows in the mean. At low gravity the
    last braking is weak too: never accept more than half of g. The trend: the window's second
    half's mean exceeds the first's by at most the larger of TREND_G and 4 sd of that
    difference. A probe sliding through a weak layer at about constant speed reads +g too, but
    its reading climbs as the layer's strength grows with depth; a rest's does not."""
    g = config.gravity_mps2
    base = min(config.rest_tol_g * G0_MPS2, 0.5 * g) if g > 0 else config.rest_tol_g * G0_MPS2
    # band-limited noise: about a quarter of the window's samples are independent
    independent = max(n_win / 4.0, 1.0)
    mean_noise = 3.0 * noise_mps2 / math.sqrt(independent)
    trend_noise = 4.0 * noise_mps2 * 2.0 / math.sqrt(independent)  # two halves: sd x sqrt(2 x 2)
    return (max(base, sample_sd(n_win) * noise_mps2), max(base, mean_noise),
            max(TREND_G * G0_MPS2, trend_noise))


def rest_windows(run_a: FloatArray, n_win: int, center_mps2: float, tol_mean_mps2: float,
                 tol_trend_mps2: float = math.inf) -> NDArray[np.intp]:
    """Start indices of the windows of ``n_win`` samples of a rest-candidate run whose mean lies
    within ``tol_mean_mps2`` of ``center_mps2`` and whose second half's mean exceeds the first's
    by at most ``tol_trend_mps2``, ascending."""
    cs = np.concatenate([[0.0], np.cumsum(run_a - center_mps2)])
    means = (cs[n_win:] - cs[:-n_win]) / n_win
    h = n_win // 2
    first = (cs[h:h + means.size] - cs[:means.size]) / h if h else means
    second = (cs[n_win:] - cs[h:h + means.size]) / (n_win - h)
    # one-sided: a slide reads ever more as the layer strengthens; a probe settling, rocking or
    # toppling over (its axial reading falls as cos tilt) is no slide
    return np.flatnonzero((np.abs(means) <= tol_mean_mps2) & (second - first <= tol_trend_mps2))


def first_rest(earlier_t: list[FloatArray], earlier_a: list[FloatArray], run_t: FloatArray,
               run_a: FloatArray, n_win: int, center_mps2: float, tol_mean_mps2: float,
               tol_trend_mps2: float) -> tuple[int, float] | None:
    """Where, in a block's part (``run_t``, ``run_a``) of a rest-candidate run whose earlier
    blocks' parts are ``earlier_t``, ``earlier_a``, a rest window (:func:`rest_windows`) first
    completes: an index into the block's part past its last sample, and the window's first time
    (s); None if none does. A window that ended in an earlier block was checked there already."""
    prev = sum(p.size for p in earlier_a)
    if prev + run_a.size < n_win:
        return None
    r = np.concatenate([*earlier_a, run_a]) if earlier_a else run_a
    rt = np.concatenate([*earlier_t, run_t]) if earlier_t else run_t
    ok = rest_windows(r, n_win, center_mps2, tol_mean_mps2, tol_trend_mps2)
    ok = ok[ok + n_win > prev]
    if ok.size == 0:
        return None
    j = int(ok[0])
    return j + n_win - prev, float(rt[j])


#: This many equal readings in a row, on a sensor whose quiet stream showed noise, are no rest: the
#: held rest ends where they began (a stuck sensor; a replay's padding of exact +g between files).
STUCK_SAMPLES = 32


def stuck_start(x: FloatArray, prev_value: float, prev_run: int) -> tuple[int | None, float, int]:
    """Where, in the next samples ``x`` of a run-length count carried over from earlier ones
    (``prev_value`` read ``prev_run`` times in a row just before), STUCK_SAMPLES equal readings in a
    row began: an index into ``x``, negative for that many samples before it, or None. With the
    last value and its run length, to carry into the next samples."""
    same = np.empty(x.size, dtype=bool)
    same[0] = x[0] == prev_value
    same[1:] = x[1:] == x[:-1]
    idx = np.arange(x.size)
    began = np.maximum.accumulate(np.where(same, -1, idx))  # where the run at each sample began
    run = np.where(began >= 0, idx - began + 1, idx + 1 + prev_run)
    hit = np.flatnonzero(run >= STUCK_SAMPLES)
    start = int(hit[0]) - STUCK_SAMPLES + 1 if hit.size else None
    return start, float(x[-1]), int(run[-1])
