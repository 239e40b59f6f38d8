"""A clipped peak: where the ADC sat at its rail, and a bounded estimate of what it missed (pure).

Samples pinned at full scale under-read the deceleration, so the velocity integrated back from the rest
comes out low by the missing area. Each pinned run is filled with the parabola through the samples on
either side (a peak is locally parabolic), never below the rail, and the filled area is reported: the
impact velocity's interval is widened by it (the truth lies between the rail and a sharper peak), and
the pinned samples are left out of the model fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.intp]


@dataclass(frozen=True, slots=True)
class Clipping:
    """Pinned runs as [start, stop) sample indices, the filled trace, the area added (m/s), and the
    area under the rail over the pinned samples (m/s of specific force above zero)."""

    runs: tuple[tuple[int, int], ...]
    accel_mps2: FloatArray
    added_mps: float
    rail_area_mps: float = 0.0
    #: the fill's own 1 sd (m/s) where a fitted model made it (None: the parabola's)
    model_sd_mps: float | None = None

    @property
    def velocity_sd_mps(self) -> float:
        """1 sd of the speed the clipping hides. A parabola's fill: the filled area, and at least
        half the area under the rail (a long pinned run hides a peak of unknown height, not a
        parabola's cap). A fitted model's fill: its own sd."""
        if self.model_sd_mps is not None:
            return self.model_sd_mps
        return max(self.added_mps, self.rail_sd_mps)

    @property
    def rail_sd_mps(self) -> float:
        """1 sd of the speed a pinned run hides where no model can say: half the area under the
        rail (the peak above it may be as high again, or a parabola's cap)."""
        return 0.5 * self.rail_area_mps

    @property
    def clipped(self) -> bool:
        return bool(self.runs)

    def mask(self, n: int) -> NDArray[np.bool_]:
        m = np.zeros(n, dtype=bool)
        for i0, i1 in self.runs:
            m[i0:i1] = True
        return m


RAIL_CODES_SHARE = 2.0 / 32768.0


def pinned_runs(raw: FloatArray, full_scale_mps2: float | None) -> list[tuple[int, int]]:
    """Runs of samples at the sensor's rail. With the full scale known (the wire's scale x 32767): at
    it, within two 16-bit codes (RAIL_CODES_SHARE). Without: three or more samples pinned at the
    maximum and entered and left by a jump of several quantisation steps, at most one sample off
    the run (a smooth peak sampled finely also repeats its top value, but creeps up to it). A
    sample or two just under the rail between pinned ones belong to the run (_near_rail_gaps)."""
    if raw.size < 5:
        return []
    if full_scale_mps2 is not None:
        # within two codes of a 16-bit rail: a full scale stated as 32768 codes tops at 32767
        at = np.abs(raw) >= full_scale_mps2 * (1.0 - RAIL_CODES_SHARE)
        return _runs(at | _near_rail_gaps(raw, at, full_scale_mps2), 1)
    hi = float(np.max(raw))
    if hi <= 0:
        return []
    at = raw >= hi - 1e-9 * max(abs(hi), 1.0)
    steps = np.abs(np.diff(raw))
    lsb = float(np.min(steps[steps > 0])) if np.any(steps > 0) else 0.0
    out = []
    for i0, i1 in _runs(at | _near_rail_gaps(raw, at, hi), 3):
        # where three or more samples sit at the rail itself, the jump may be one sample off the
        # run: the sample that leaves the rail (or reaches it) can read a code or two under it (a
        # fresh draw's 32 samples pinned, the 33rd at two codes under, then 91 m/s^2 down); a
        # noisy smooth peak touches its top once or twice, and its neighbours creep on
        off = int(np.count_nonzero(at[i0:i1])) >= 3
        a0 = i0 - 1 if off and i0 > 1 and hi - raw[i0 - 1] <= 4 * lsb else i0
        b1 = i1 + 1 if off and i1 + 1 < raw.size and hi - raw[i1] <= 4 * lsb else i1
        if a0 > 0 and b1 < raw.size and hi - raw[a0 - 1] > 4 * lsb and hi - raw[b1] > 4 * lsb:
            out.append((i0, i1))
    return out


#: A pinned run's samples may dip just below the rail for a sample or two (an ADC that clips ahead
#: of a digital anti-alias filter rings there): gaps this short and this near the rail are the run's.
RAIL_GAP_SAMPLES, RAIL_GAP_SHARE = 2, 0.01


def _near_rail_gaps(raw: FloatArray, at: NDArray[np.bool_], rail: float) -> NDArray[np.bool_]:
    """Samples within RAIL_GAP_SHARE of ``rail`` that lie in a gap of at most RAIL_GAP_SAMPLES
    between samples at it."""
    near = np.abs(raw) >= abs(rail) * (1.0 - RAIL_GAP_SHARE)
    idx = np.flatnonzero(at)
    out = np.zeros(raw.size, dtype=bool)
    for j0, j1 in zip(idx[:-1], idx[1:], strict=True):
        if 1 < j1 - j0 <= RAIL_GAP_SAMPLES + 1 and near[j0 + 1:j1].all():
            out[j0 + 1:j1] = True
    return out


def _runs(at: NDArray[np.bool_], min_len: int) -> list[tuple[int, int]]:
    idx = np.flatnonzero(at)
    if idx.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1) + 1
    return [(int(r[0]), int(r[-1]) + 1) for r in np.split(idx, cuts) if r.size >= min_len]


def _beyond_rail(est: FloatArray, rail: float) -> FloatArray:
    """``est`` held at the rail or beyond it (the truth of a pinned sample is never inside it)."""
    return np.maximum(est, rail) if rail > 0 else np.minimum(est, rail)


def fill_clipped(t_s: FloatArray, raw: FloatArray, runs: list[tuple[int, int]]) -> Clipping:
    """Fill each pinned run with the parabola through its neighbours (at least the rail)."""
    a = raw.copy()
    added = rail_area = 0.0
    dt = float(np.median(np.diff(t_s))) if t_s.size > 2 else 0.0
    for i0, i1 in runs:
        k = max(3, i1 - i0)
        left = np.arange(max(i0 - k, 0), i0)
        right = np.arange(i1, min(i1 + k, raw.size))
        nb = np.concatenate([left, right])
        rail = raw[i0]
        if nb.size >= 3 and left.size and right.size:
            tc = t_s[nb] - t_s[i0]
            coef = np.polyfit(tc, raw[nb], 2)
            est = _beyond_rail(np.polyval(coef, t_s[i0:i1] - t_s[i0]), rail)
        else:
            est = np.full(i1 - i0, rail)
        a[i0:i1] = est
        added += float(np.sum(np.abs(est - rail))) * dt
        rail_area += abs(float(rail)) * (i1 - i0) * dt
    return Clipping(tuple(runs), a, added, rail_area)


def refill(t_s: FloatArray, raw: FloatArray, clip: Clipping, model_raw: FloatArray,
           sd_share: float) -> Clipping:
    """The pinned runs of ``raw`` (the reading as the ADC gave it) filled with ``model_raw`` (a
    fitted model's reading at the same samples, in the same units), never below the rail. The
    fill's sd is ``sd_share`` of the area it adds above the rail, and at least the rail's own
    (:attr:`Clipping.rail_sd_mps`) times the share of pinned samples the model reads inside the
    rail: a pinned sample's truth lies beyond it, so there the data refute the model, which then
    cannot say what was hidden (a layered Mars sand pinned for 3.3 ms: the model read under the
    rail throughout, added nothing, and the speed came out 13.6 % low inside +-2.7 %)."""
    a = clip.accel_mps2.copy()
    dt = float(np.median(np.diff(t_s))) if t_s.size > 2 else 0.0
    added = 0.0
    inside = pinned = 0
    for i0, i1 in clip.runs:
        rail = raw[i0]
        seg = model_raw[i0:i1]
        inside += int(np.sum(seg < rail) if rail > 0 else np.sum(seg > rail))
        pinned += i1 - i0
        est = _beyond_rail(seg, rail)
        a[i0:i1] = est
        added += float(np.sum(np.abs(est - rail))) * dt
    refuted = inside / pinned if pinned else 0.0
    sd = max(sd_share * added, refuted * clip.rail_sd_mps)
    return Clipping(clip.runs, a, added, clip.rail_area_mps, sd)
