"""Grain-contact spikes in the residual of a smooth model fit, and the grain size they imply (pure).

Coarse grains meet the tip one by one: each contact is a short positive impulse on top of the smooth
resistance of the matrix. Spikes are the peaks of the fit residual (high-passed by a running median, so
a slow model mismatch does not count) that stand clear of the sensor noise; their depths come from the
measured kinematics, so the spacing in depth (time between peaks times probe speed) estimates the grain
size directly.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from onboard.analysis.order_stats import median
from onboard.units import RHO_SOLID_KGM3

FloatArray = NDArray[np.float64]

#: Effective mass of a contact over the grain's own mass: the grain and the added mass of a sphere
#: moving through the matrix (half the displaced volume).
GRAIN_MASS_FACTOR = 1.5


@dataclass(frozen=True, slots=True)
class Spikes:
    depth_m: FloatArray  # depth of each spike
    height_mps2: FloatArray  # its height above the smooth residual
    threshold_mps2: float
    spikiness: float  # share of the residual energy in the spikes (0..1)
    mask: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))  # samples in spikes
    area_mps: FloatArray = field(default_factory=lambda: np.zeros(0))  # each spike's integral (m/s)
    speed_mps: FloatArray = field(default_factory=lambda: np.zeros(0))  # probe speed at each spike
    steps: int = 0  # pulses too large to be grains, left out (Spikes.without_steps)
    at_stop: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))  # per spike

    @property
    def count(self) -> int:
        return int(self.depth_m.size)

    @property
    def gaps_m(self) -> FloatArray:
        """Depth between consecutive contacts (m)."""
        return np.diff(np.sort(self.depth_m))

    def close_gap_m(self) -> float | None:
        """The lower-quartile gap (m): contacts too weak to see only ever widen a gap, so the closer
        gaps are the spacing of the grains. None with fewer than two spikes."""
        gaps = self.gaps_m
        return float(np.quantile(gaps, 0.25)) if gaps.size else None

    def grain_size_m(self, diameter_m: float | None = None) -> float | None:
        """Median spacing in depth of consecutive contacts, or None with fewer than 3 spikes. Given
        a diameter (from the impulses), a gap spanning about k diameters counts as k spacings (the
        contacts between were too weak to see)."""
        if self.depth_m.size < 3:
            return None
        gaps = self.gaps_m
        if diameter_m is not None and diameter_m > 0:
            # a gap counts as k spacings only once it reaches about k diameters (spacings scatter)
            gaps = gaps / np.maximum(np.floor(gaps / diameter_m + 0.1), 1.0)
        return float(np.median(gaps))

    def impulse_diameter_m(self, probe_mass_kg: float) -> float | None:
        """Median grain diameter from the spikes' impulses: a contact brings a grain (with the added
        mass of a sphere, half its volume) to the probe speed, J = 1.5 rho_s (pi/6) d^3 v, and J is
        the probe mass times the spike's area. None without spikes."""
        d = self.diameters_m(probe_mass_kg)
        d = d[np.isfinite(d)]
        return float(np.median(d)) if d.size else None

    def diameters_m(self, probe_mass_kg: float) -> FloatArray:
        """Each spike's grain diameter from its impulse (m), as :meth:`impulse_diameter_m` reads
        it; inf where the spike has no positive area or speed."""
        ok = (self.area_mps > 0) & (self.speed_mps > 0)
        d = np.full(self.count, np.inf)
        j = probe_mass_kg * self.area_mps[ok]
        d[ok] = np.cbrt(6.0 * j / (GRAIN_MASS_FACTOR * RHO_SOLID_KGM3 * math.pi * self.speed_mps[ok]))
        return d

    def without_steps(self, probe_mass_kg: float, max_grain_m: float) -> Spikes:
        """These spikes less those whose own impulse, at the probe's speed there, would take a
        grain larger than ``max_grain_m`` (m): a contact's impulse is the grain's momentum, so a big
        pulse at a low speed (a stiff layer met near the stop) is no grain. ``steps`` counts them.
        A pulse just before the stop (``at_stop``) is a step or nothing: no grain either."""
        big = self.diameters_m(probe_mass_kg) > max_grain_m
        at_stop = self.at_stop if self.at_stop.size == big.size else np.zeros(big.size, dtype=bool)
        if not (big | at_stop).any():
            return self
        keep = ~(big | at_stop)
        return dataclasses.replace(self, depth_m=self.depth_m[keep], height_mps2=self.height_mps2[keep],
                                   area_mps=self.area_mps[keep], speed_mps=self.speed_mps[keep],
                                   steps=self.steps + int(big.sum()), at_stop=at_stop[keep])  # fmt: skip

    def spacing_ratio(self, probe_mass_kg: float) -> float | None:
        """Lower-quartile spacing of contacts over the impulse diameter: about 1 where grains touch
        (a grain-supported gravel), several where the matrix keeps them apart (a mixed soil)."""
        d, gap = self.impulse_diameter_m(probe_mass_kg), self.close_gap_m()
        if d is None or not d > 0 or gap is None:
            return None
        return gap / d


#: A spike stands this many noise rms clear, and this share of the mean deceleration.
SPIKE_NOISE_RMS = 5.0
SPIKE_SHARE = 0.025
#: The noise is taken as at least this share of the smooth model's peak: the fit's own error (the
#: filter's smear of a slope break, the contact's placing) is of that order, and a sensor quieter
#: than it would show it as grains (noise-free sands: up to 2.4 % of the peak at the cone's
#: burial). The accepted distribution's sensors lie above it (0.2-1 % of the peak).
MODEL_NOISE_SHARE = 0.002
#: ... and twice as clear near the stage boundaries (cone buried, the compacted zone's rim
#: reached) and within GUARD_S of the stop, where the force's slope breaks and the fit, which does
#: not know the sensor's anti-alias filter, leaves a bump; within GUARD_S of contact, ENTRY_FACTOR
#: as clear (over the thirteen main draws no pulse there at 1.25 bars was a smooth soil's, while
#: 2 bars had hidden 33 of 220 grains there)
GUARD_FACTOR, ENTRY_FACTOR = 2.0, 1.25
GUARD_S = 0.001
#: No spike is taken within this of the stop: half the running base's 3 ms window (which the
#: strength's fall at the stop drags down) and the stop's lateness through the filter's smear.
END_GUARD_S = 0.002
#: ... around the stage boundaries: the longer of this many samples (the filter's smear of the
#: slope break) and this depth at the spike's speed (the fit's miss of the break), within
#: STAGE_GUARD_MIN_S and GUARD_S.
STAGE_GUARD_SAMPLES, STAGE_GUARD_MIN_S, STAGE_GUARD_M = 8, 0.0003, 0.004
#: A grain contact's pulse lasts 0.2-1 ms: the residual is back down within this of its peak.
PULSE_MAX_S = 0.0015
#: Two peaks are one contact unless the residual between them falls below this share of the lower.
VALLEY_SHARE = 0.35


def find_spikes(t_s: FloatArray, depth_m: FloatArray, v_mps: FloatArray, residual_mps2: FloatArray,
                noise_mps2: float, scale_mps2: float, boundaries_m: tuple[float, ...] = (),
                peak_mps2: float = 0.0) -> Spikes:
    """Spikes in ``residual_mps2`` (measured minus smooth model, on the kinematics grid).

    ``noise_mps2`` is the sensor's white noise; ``scale_mps2`` the typical soil deceleration, against
    which a spike must also be large (a few per cent) so that model error in a smooth soil is not read
    as grains; near contact and the stage ``boundaries_m`` (depths) the bar is higher still.
    ``peak_mps2``: the smooth model's peak, whose MODEL_NOISE_SHARE the noise is taken as at least.
    """
    n = residual_mps2.size
    if n < 16:
        return Spikes(np.zeros(0), np.zeros(0), math.inf, 0.0)
    dt = float(np.median(np.diff(t_s)))
    v0 = float(v_mps[0]) if v_mps.size else 0.0
    moving = v_mps > 0.05 * v0
    win = max(5, int(round(0.003 / dt)) | 1)
    # the base under the spikes: the lower quartile of a 3 ms window (a gravel's pulses can fill
    # half of it and lift a median), moved up by what the quartile sits below the noise's centre
    base = _running_median(residual_mps2, win, rank=win // 4) + 0.674 * noise_mps2
    hp = residual_mps2 - base
    thr = max(SPIKE_NOISE_RMS * max(noise_mps2, MODEL_NOISE_SHARE * peak_mps2), SPIKE_SHARE * scale_mps2)
    # spikes closer than ~0.2 ms are one contact smeared by the anti-alias filter
    dist = max(1, int(round(0.0002 / dt)))
    peaks = _peaks(np.where(moving, hp, 0.0), thr, dist)
    # the stop: the last moving sample (the kinematics may run on a few ms past it, where the
    # speed integrated back from the rest hovers about 0)
    t_end = float(t_s[moving][-1]) if moving.any() else float(t_s[-1])
    # near contact, and in the last instants before the stop (where the strength lets go)
    at_entry = t_s[peaks] < t_s[0] + GUARD_S
    guard = t_s[peaks] > t_end - GUARD_S
    # a stage boundary's bump: the anti-alias filter's smear of the slope break (a few samples:
    # its corner lies above 0.15 of the rate) and the smooth fit's miss of the break itself (a
    # few mm of depth), 0.3-1 ms: a fixed 1 ms hid a 12 m/s gravel's grains between the two
    v_pk = np.maximum(v_mps[peaks], 1e-3)
    stage_guard = np.clip(np.maximum(STAGE_GUARD_SAMPLES * dt, STAGE_GUARD_M / v_pk),
                          STAGE_GUARD_MIN_S, GUARD_S)
    # pulses at entry under the bar still leave the fits (for a grainy soil, Spikes.mask): a
    # grain met as the cone enters, left in, pulls the fitted contact early
    entry = peaks[at_entry & (hp[peaks] < ENTRY_FACTOR * thr)]
    for zb in boundaries_m:
        tb = float(np.interp(zb, depth_m, t_s)) if depth_m[-1] > zb else math.inf
        guard |= np.abs(t_s[peaks] - tb) < stage_guard
    bar = np.where(guard, GUARD_FACTOR, np.where(at_entry, ENTRY_FACTOR, 1.0)) * thr
    peaks = peaks[hp[peaks] >= bar]
    peaks = _one_per_contact(hp, peaks)
    # a contact lasts 0.2 ms or more and the anti-alias filter widens it: a lone sample is noise;
    # and it is a pulse: the residual falls back within PULSE_MAX_S on both sides (a step, where
    # the model lets go at the stop or a layer, stays up)
    half = max(1, int(round(0.0003 / dt)))
    span = max(2, int(round(PULSE_MAX_S / dt)))

    def is_pulse(p: int) -> bool:
        wide = int(np.sum(hp[max(p - half, 0):p + half + 1] > 0.5 * hp[p])) >= 2
        # the residual itself (not the high-passed one, whose base catches up with a step)
        before = residual_mps2[max(p - span, 0):max(p - 2 * half, 0)]
        after = residual_mps2[p + 2 * half:p + span + 1]
        if after.size == 0:
            return False
        if before.size:
            level, height = median(before), float(hp[p])
        else:
            # a grain met as the cone enters has no samples before it on the grid: before it the
            # probe fell free, where the soil's share (so the residual) is nil; the pulse must
            # stand above that too (the running base's edge can lift a residual that is not)
            level, height = 0.0, min(float(hp[p]), float(residual_mps2[p]))
        return wide and height > 0 and median(after) - level < VALLEY_SHARE * height

    peaks = peaks[np.array([is_pulse(int(p)) for p in peaks], dtype=bool)] if peaks.size else peaks
    energy = float(np.sum(hp[moving] ** 2))
    in_spikes = float(np.sum(np.clip(hp[moving], 0, None)[np.abs(hp[moving]) > thr] ** 2))
    # each spike's extent: where it stays above a quarter of the threshold, plus the filter's smear
    above = hp > 0.25 * thr
    mask = np.zeros(n, dtype=bool)
    pad = max(1, int(round(0.0002 / dt)))
    areas = np.zeros(peaks.size)

    def extent(pk: int) -> slice:
        lo = pk
        while lo > 0 and above[lo - 1]:
            lo -= 1
        hi = pk
        while hi < n - 1 and above[hi + 1]:
            hi += 1
        return slice(max(lo - pad, 0), hi + pad + 1)

    for k, pk in enumerate(peaks):
        seg = extent(int(pk))
        mask[seg] = True
        areas[k] = float(np.sum(np.clip(hp[seg], 0.0, None))) * dt
    for pk in entry:
        mask[extent(int(pk))] = True
    # just before the stop the strength lets go: the reading falls by the whole plateau within
    # the filter's smear, the speed integrated through that smear ends a little late, and the
    # residual's running base, dragged down by the fall, raises a "pulse" before it (a clay's
    # stop read as a 0.1 m grain); a grain there meets a probe too slow to show it. Such a pulse
    # is a step (a stiff layer met at the stop) or nothing (Spikes.without_steps)
    at_stop = t_s[peaks] > t_end - END_GUARD_S
    return Spikes(depth_m[peaks], hp[peaks], thr,
                  in_spikes / energy if energy > 0 else 0.0, mask, areas, v_mps[peaks],
                  at_stop=at_stop)


def _one_per_contact(hp: FloatArray, peaks: NDArray[np.intp]) -> NDArray[np.intp]:
    """Merge neighbouring peaks the residual does not fall between (noise on one pulse's top): the
    higher one stands for the contact."""
    if peaks.size < 2:
        return peaks
    peaks = np.sort(peaks)
    keep = [int(peaks[0])]
    for p in peaks[1:]:
        q = keep[-1]
        valley = float(np.min(hp[q:p + 1]))
        if valley > VALLEY_SHARE * min(hp[q], hp[p]):
            if hp[p] > hp[q]:
                keep[-1] = int(p)
        else:
            keep.append(int(p))
    return np.array(keep, dtype=np.intp)


_MEDIAN_ROWS = 1024


def _running_median(x: FloatArray, win: int, rank: int | None = None) -> FloatArray:
    """Median (or the ``rank``-th order statistic) over a centred window of ``win`` (odd) samples,
    edges padded with the end values. (numpy only: the service avoids scipy.signal and
    scipy.ndimage, ~50 MB of imports.)"""
    h = win // 2
    k = h if rank is None else rank
    padded = np.concatenate([np.full(h, x[0]), x, np.full(h, x[-1])])
    windows = sliding_window_view(padded, win)
    if rank is None and (win % 2 == 0 or not bool(np.isfinite(x).all())):
        out: FloatArray = np.median(windows, axis=1)
        return out
    # The middle order statistic of each window (what np.median returns for an odd window, at a
    # fifth of its cost), in slices: the partition copies the windows it sorts, win times the
    # trace at once otherwise (several MB for a long impact, the service's peak memory).
    out = np.empty(x.size)
    for i in range(0, x.size, _MEDIAN_ROWS):
        out[i:i + _MEDIAN_ROWS] = np.partition(windows[i:i + _MEDIAN_ROWS], k, axis=1)[:, k]
    return out


def _peaks(y: FloatArray, height: float, distance: int) -> NDArray[np.intp]:
    """Local maxima of ``y`` at least ``height`` high and ``distance`` samples apart (the higher
    peak wins a conflict), like scipy.signal.find_peaks(y, height=, distance=)."""
    if y.size < 3:
        return np.zeros(0, dtype=np.intp)
    mid = y[1:-1]
    cand = np.flatnonzero((mid > y[:-2]) & (mid >= y[2:]) & (mid >= height)) + 1
    if cand.size == 0 or distance <= 1:
        return cand
    keep = np.ones(cand.size, dtype=bool)
    for i in np.argsort(-y[cand], kind="stable"):
        if not keep[i]:
            continue
        close = np.abs(cand - cand[i]) < distance
        close[i] = False
        keep &= ~close
    return cand[keep]
