"""From an impact's samples to the measured penetration: bias, contact, velocity and depth (pure).

* The sensor's bias (and scale) come from the quiet segments: free fall reads 0, rest reads +g; a steady
  descent (tether, drogue, water) reads +g before contact like the rest.
* Velocity is integrated backwards from the rest at the end (the probe ends still), so the impact velocity
  comes from the trace itself: v(t) = integral from t to the end of (a - g).
* Contact is located to a fraction of a sample by fitting the onset: during cone entry the soil force
  grows as (t - t_c)^2 (plus a cubic term), so a(t) = L + c2 (t - t_c)_+^2 + c3 (t - t_c)_+^3 is fitted
  with t_c profiled (linear least squares inside a bounded scalar search).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import cumulative_trapezoid

from onboard.analysis.level_change import last_level_start
from onboard.analysis.onset import robust_onset
from onboard.analysis.order_stats import median, robust_std
from onboard.analysis.quiet_gain import (
    GAIN_FLOOR,
    calibrated_gain,
    quiet_difference,
    rest_reads_high,
    rest_reads_low,
)
from onboard.analysis.rest_stop import first_stop, integration_end, steady_end
from onboard.analysis.result import Kinematics
from onboard.impact import Flag, Impact
from onboard.units import G0_MPS2

FloatArray = NDArray[np.float64]


class Descent(StrEnum):
    FREE_FALL = "free_fall"
    STEADY = "steady"
    UNKNOWN = "unknown"


@dataclass(frozen=True, slots=True)
class MeasuredImpact:
    """Kinematics of one impact, with the figures the report quotes (SI)."""

    kinematics: Kinematics  # contact to stop
    t_contact_s: float  # sensor time of contact
    impact_velocity_mps: float
    penetration_depth_m: float
    duration_s: float
    peak_decel_g: float  # peak soil specific force, in g (9.80665 m/s^2)
    bias_mps2: float
    scale: float
    noise_mps2: float  # white-noise level estimated on the quiet segments
    pre_level_mps2: float  # corrected specific force before contact (0 free fall, g steady)
    descent: Descent
    flags: frozenset[Flag]
    contact_sd_s: float = 0.0  # 1 sd of the contact time from the onset fit
    bias_sd_mps2: float = 0.0  # 1 sd of the bias estimate
    #: 1 sd of the gain (relative) after the quiet segments' calibration, or the penetration's
    #: reading (analysis/trace_gain.py)
    scale_sd: float = 0.0
    gain_from_trace: bool = False  # the gain was read off the penetration (a re-measurement)
    integration_s: float = 0.0  # contact to where the velocity integrates back from
    noise_corr_samples: float = 1.0  # the noise's correlation length (samples): 1 + 2 sum of rho

    def contact_moved_s(self, shift_m: float) -> float:
        """The contact time (s) where a fit that moved the contact ``shift_m`` deeper along the
        path (m) puts it: that depth at the impact velocity after this measurement's contact."""
        return self.t_contact_s + shift_m / max(self.impact_velocity_mps, 1e-6)


def sample_interval_s(t_s: FloatArray, default_s: float = 1e-4) -> float:
    """A trace's sample interval (s): the median step of ``t_s``, ``default_s`` with fewer than
    three samples."""
    return float(np.median(np.diff(t_s))) if t_s.size > 2 else default_s


#: The longest lag the noise's correlation is summed over (samples).
CORR_MAX_LAG = 40


def _correlation_samples(x: FloatArray, max_lag: int = CORR_MAX_LAG) -> float:
    """1 + 2 x the sum of the autocorrelation up to its first non-positive lag: how many samples of
    band-limited (anti-aliased) noise count as one independent sample."""
    if x.size < 4 * max_lag:
        return 2.0
    y = x - np.median(x)
    lim = 5 * robust_std(y) + 1e-12
    y = np.clip(y, -lim, lim)
    y = y - y.mean()
    den = float(y @ y)
    if den <= 0:
        return 1.0
    tau = 1.0
    for lag in range(1, max_lag):
        rho = float(y[:-lag] @ y[lag:]) / den
        if rho <= 0:
            break
        tau += 2.0 * rho
    return tau


def _descent_of(pre_raw: FloatArray, g: float) -> Descent:
    """Free fall (reads about 0), a steady descent (about +g), or neither, from the median of the
    samples before contact: nearer 0 than g is free fall. A short, noisy segment's median strays
    (47 samples of 2.7 g noise: 5 m/s^2 is one sd), so below 0 it may stray by four of its sd."""
    if pre_raw.size == 0:
        return Descent.UNKNOWN
    level = median(pre_raw)
    se = 1.2533 * robust_std(pre_raw) / math.sqrt(pre_raw.size)  # the median's standard error
    if -0.5 * g - 4.0 * se < level < 0.5 * g:
        return Descent.FREE_FALL
    if abs(level - g) < 0.5 * g:
        return Descent.STEADY
    return Descent.UNKNOWN


#: The probe has stopped where the speed left is within this many sd of the noise that the speed,
#: integrated back over the rest, carries there.
STOP_SPEED_SD = 2.0
#: An onset fit whose contact's own 1 sd spans more than this many samples does not place it.
ONSET_VAGUE_SAMPLES = 5.0


def _after_release(x: FloatArray, dt: float, g: float) -> FloatArray:
    """The samples of ``x`` after its last step in level where those read free fall: a probe that
    hung (+g) before it was let go. A steady descent (+g throughout, or trending towards it) is
    kept whole."""
    cut = x[last_level_start(x, dt):]
    return cut if cut.size < x.size and _descent_of(cut, g) is Descent.FREE_FALL else x


def _onset_guess(raw: FloatArray, i_trig: int, dt: float, g: float | None = None) -> int:
    """Index where the smoothed trace, walked back from the trigger, meets the quiet level: with
    ``g`` (m/s^2), that of the free fall after a release (:func:`_after_release`)."""
    w = max(int(0.0005 / dt), 1)
    quiet = raw[: max(i_trig - int(0.01 / dt), w + 8)]
    if g is not None:
        quiet = _after_release(quiet, dt, g)
    head = quiet[: max(quiet.size // 2, 8)]
    level, noise = float(np.median(head)), robust_std(head)
    seg = raw[: i_trig + 1]
    smooth = np.convolve(seg, np.ones(w) / w, mode="same")
    thr = level + 3.0 * max(noise, 1e-6) / math.sqrt(w)
    below = np.flatnonzero(smooth[: i_trig] <= thr)
    return int(below[-1]) if below.size else 0


def _water_bias(pre_raw: FloatArray, rest_raw: FloatArray, g: float, n_skip: int
                ) -> tuple[float, float]:
    """(bias, descent level) of a drop through water (m/s^2): the rest reads +g, a descent short
    of its terminal speed g - dv/dt, a little less (so it cannot give the bias). The rest past its
    first ``n_skip`` samples (at most half of it): its start may still hold the rebound's swing."""
    rest = rest_raw[min(n_skip, rest_raw.size // 2):]
    bias = float(np.mean(rest)) - g
    return bias, float(np.mean(pre_raw)) - bias if pre_raw.size else g


def measure(impact: Impact, gravity_mps2: float, cone_length_m: float,
            descent_reads_g: bool = True, gain_sd: float = 0.0,
            contact: tuple[float, float] | None = None,
            gain: tuple[float, float] | None = None) -> MeasuredImpact:
    """Correct, locate and integrate one impact. ``cone_length_m`` sizes the onset-fit window;
    ``gain_sd`` is the stated 1-sd relative uncertainty of the accelerometer's gain (0: exact),
    which a free fall and a rest calibrate (:func:`calibrated_gain`). ``contact`` (sensor time
    and its 1 sd, s) is taken instead of the onset fit's: a contact the soil fit has moved.
    ``gain`` (relative to the nominal, and its 1 sd) is taken instead of the quiet segments'
    calibration: a gain the penetration itself has read (onboard.analysis.trace_gain).
    ``descent_reads_g`` False (a drop through water): a steady descent need not be at its terminal
    speed yet, so it reads g - dv/dt, not exactly +g: the bias then comes from the rest alone (where
    there is one) and the descent's level is measured."""
    t, raw = impact.t_s, impact.accel_mps2
    g = gravity_mps2
    flags = set(impact.flags)
    i_trig, i_stop = impact.i_contact, impact.i_stop
    dt = float(np.median(np.diff(t)))

    # Quiet segments: before the onset and after the stop. The onset is found walking back from the
    # trigger on a smoothed trace to where it meets the quiet level; contact lies a little before it.
    i_onset = _onset_guess(raw, i_trig, dt, g if descent_reads_g else None)
    lead = max(int(0.25 * (i_trig - i_onset)), int(0.001 / dt))
    # only the last 50 ms before contact: earlier the probe may still have hung (+g) before release
    pre_end = max(i_onset - lead, 0)
    pre_raw = raw[max(pre_end - int(0.05 / dt), 0): pre_end]
    if descent_reads_g:
        # ... and after the release where it hung within them (it read +g there, not 0)
        pre_raw = _after_release(pre_raw, dt, g)
    descent = _descent_of(pre_raw, g)
    rest_ref = None
    if descent is Descent.FREE_FALL and pre_raw.size >= 10:
        # after a free fall rest reads its level plus g (the gain as stated, and its floor)
        ref_sd = math.hypot(robust_std(pre_raw) * math.sqrt(2.0 / pre_raw.size),
                            g * math.hypot(gain_sd, GAIN_FLOOR))
        rest_ref = (float(np.mean(pre_raw)) + g, ref_sd)
    i_stop = first_stop(raw, i_stop, dt, descent_reads_g, rest_ref)
    i_rest = i_stop + int(0.003 / dt) if Flag.NO_REST not in flags else raw.size
    # the noise's correlation from the free fall where it is long enough: the rest, held past the
    # stop, may end in a lift or a tilt
    long_pre = pre_raw.size >= 4 * CORR_MAX_LAG or pre_raw.size >= raw.size - i_rest
    corr = _correlation_samples(pre_raw) if long_pre else 2.0
    rest_raw = raw[i_rest:i_rest + steady_end(raw[i_rest:], dt, corr)]
    if not long_pre:
        corr = _correlation_samples(rest_raw if rest_raw.size > pre_raw.size else pre_raw)
    pre_med = float(np.median(pre_raw)) if pre_raw.size else math.nan
    rest_mean = float(np.mean(rest_raw)) if rest_raw.size >= 10 else math.nan
    scale, scale_sd = (1.0, gain_sd) if gain is None else gain
    n_quiet = pre_raw.size + rest_raw.size
    tilted = False
    if descent is Descent.FREE_FALL:
        # free fall (0) and rest (+g) both measure the bias, and their difference the gain
        # (read where both hold 10 samples or more)
        qd = quiet_difference(pre_raw, rest_raw, corr) \
            if math.isfinite(rest_mean) and pre_raw.size >= 10 else None
        if qd is not None and rest_reads_high(*qd, g, g * gain_sd):
            # the "rest" still brakes (a slow last creep at low gravity): the free fall alone
            # gives the bias, which the whole penetration integrates, and no gain is read
            quiet, n_quiet = pre_raw, pre_raw.size
        elif qd is not None and rest_reads_low(*qd, g, g * gain_sd):
            # a tilted rest: the free fall alone gives the bias, no gain is read, and the speed
            # integrates back from the rest's start (below)
            quiet, n_quiet, tilted = pre_raw, pre_raw.size, True
        elif math.isfinite(rest_mean):
            if qd is not None and gain is None:
                scale, scale_sd = calibrated_gain(*qd, g, gain_sd)
            quiet = np.concatenate([pre_raw, rest_raw - g * scale])
        else:
            quiet = pre_raw
        bias, pre_level = float(np.mean(quiet)), 0.0
    elif descent is Descent.STEADY:
        quiet = np.concatenate([pre_raw, rest_raw])
        bias, pre_level = float(np.mean(quiet)) - g * scale, g
        if not descent_reads_g and rest_raw.size >= 20:
            bias, pre_level = _water_bias(pre_raw, rest_raw, g, int(0.02 / dt))
    else:
        bias = rest_mean - g * scale if math.isfinite(rest_mean) else 0.0
        pre_level = pre_med if math.isfinite(pre_med) else 0.0
    a = (raw - bias) / scale
    # a tilted rest is still at its own level, not at +g
    rest_level = (rest_mean - bias) / scale if tilted else g
    quiet_c = np.concatenate([(pre_raw - bias) / scale - pre_level,
                              a[i_rest:i_rest + rest_raw.size] - rest_level])
    noise = robust_std(quiet_c)

    # Velocity backwards from rest; positive down. dv/dt = g - a.
    i_end = integration_end(t.size, i_stop, dt, not descent_reads_g, Flag.NO_REST in flags)
    cum = cumulative_trapezoid(a - g, t, initial=0.0)
    v = cum[i_end] - cum  # v(t) = integral from t to t[i_end] of (a - g) dt'
    if tilted:  # still from the rest's start on: the speed integrates back from there
        v = cum[i_rest] - cum
        v[i_rest:] = 0.0
    # contact: fit the onset, within the samples between the quiet stream and the trigger
    v_guess = float(np.interp(t[i_trig], t, v))
    burial_s = cone_length_m / max(v_guess, 0.05)
    t_trig, t_on = float(t[i_trig]), float(t[i_onset])
    t_lo = float(t[max(i_onset - 2 * lead, 0)])
    # the polynomial onset holds over the first part of cone entry only (stage 1 ends at Lc)
    t_end = max(t_on + 0.4 * burial_s, t_trig + 5 * dt)
    t_end2 = max(t_on + 0.8 * burial_s, t_trig + 10 * dt)  # twice the window (below)
    pre_noise = robust_std((pre_raw - bias) / scale)
    onset_noise = max(pre_noise, 1e-9)
    # the smooth onset, grain spikes left out of its fit
    onset = robust_onset(t, a, pre_level, t_lo, t_trig, t_end, onset_noise) \
        if contact is None else (contact[0], 0.0, contact[1])
    if onset is None or (contact is None and onset[2] > ONSET_VAGUE_SAMPLES * dt):
        # a grain's pulse took most of the window's rise (or left an onset that its own sd does
        # not place): twice the window leaves more smooth rise to fit around it (the cone is still
        # entering); the sharper of the two onsets stands
        wider = robust_onset(t, a, pre_level, t_lo, t_trig, t_end2, onset_noise)
        if onset is None or (wider is not None and wider[2] < onset[2]):
            onset = wider
    t_c_sd = 2.0 * dt
    if onset is not None:
        t_c, _, t_c_sd = onset
    else:
        # the spikes took most of the rise. The first sample clear of the noise, searched from the
        # smoothed guess on, bounds the contact (a grain spike rises within a sample or two);
        # a smooth onset that holds between the spikes (the matrix's rise before a grain, about 2
        # samples off where that sample came 3-9 late) stands where it is sharp and before it.
        # The inversion refines either.
        thr = pre_level + 6.0 * max(pre_noise, 1e-6)
        clear = np.flatnonzero(a[i_onset:i_trig + 1] > thr)
        t_c = float(t[i_onset + int(clear[0]) - 1]) if clear.size and clear[0] > 0 else t_on
        t_clear = float(t[i_onset + int(clear[0])]) if clear.size else t_trig
        loose = [robust_onset(t, a, pre_level, t_lo, t_trig, te, onset_noise, need_rise=False)
                 for te in (t_end, t_end2)]
        ok = [x for x in loose
              if x is not None and x[0] < t_clear and x[2] <= ONSET_VAGUE_SAMPLES * dt]
        if ok:
            t_c, _, t_c_sd = min(ok, key=lambda x: x[2])
    v0 = float(np.interp(t_c, t, v))

    # stop: first zero crossing of v after the peak speed loss
    i_c = int(np.searchsorted(t, t_c))
    peak_i = i_c + int(np.argmax(a[i_c:i_stop + 1])) if i_stop > i_c else i_c
    # the bias is a mean over the quiet samples, each correlated over a few samples (anti-alias)
    bias_sd = noise * math.sqrt(corr / n_quiet) if n_quiet else math.inf
    sd_b = bias_sd if math.isfinite(bias_sd) else 0.0
    if not descent_reads_g:
        # under water the bias comes from little quiet: where the speed left is within 3 sd of
        # what the bias's own error integrates to by the end of the record, the probe has stopped
        v_at = v - 3.0 * sd_b * (float(t[i_end]) - t)
    else:
        # the speed integrated back over the rest hovers about 0 (its noise, the bias's error):
        # in the rest, where what is left is within STOP_SPEED_SD sd of that, the probe has
        # stopped (before it, where the last braking may be slow, only at 0)
        n_back = np.clip(i_end - np.arange(t.size), 0, None)
        sd_v = np.hypot(sd_b * np.clip(float(t[i_end]) - t, 0.0, None),
                        noise * dt * np.sqrt(corr * n_back))
        sd_v[:i_stop] = 0.0
        v_at = v - STOP_SPEED_SD * sd_v
    after = np.flatnonzero(v_at[peak_i:] <= 0.0)
    if after.size:
        j = peak_i + int(after[0])
        # linear interpolation of the crossing between j-1 and j
        t_stop = float(t[j - 1] + (t[j] - t[j - 1]) * v_at[j - 1] / (v_at[j - 1] - v_at[j])) \
            if j > 0 else t[j]
    else:
        j, t_stop = t.size - 1, float(t[-1])
        flags.add(Flag.NO_REST)
    if after.size and np.min(v[j:], initial=0.0) < -max(0.03 * v0, 0.05):
        flags.add(Flag.REBOUND)

    # the penetration from contact to stop on the sample grid, starting exactly at t_c
    sel = (t > t_c) & (t < t_stop)
    tk = np.concatenate([[t_c], t[sel], [t_stop]])
    ak = np.concatenate([[float(np.interp(t_c, t, a))], a[sel], [float(np.interp(t_stop, t, a))]])
    vk = np.concatenate([[v0], v[sel], [0.0]])
    zk = cumulative_trapezoid(vk, tk, initial=0.0)
    soil_sf = ak - pre_level * (vk / max(v0, 1e-9)) ** 2 if descent is Descent.STEADY else ak
    return MeasuredImpact(
        kinematics=Kinematics(tk - t_c, ak, vk, zk),
        t_contact_s=t_c,
        impact_velocity_mps=v0,
        penetration_depth_m=float(zk[-1]),
        duration_s=t_stop - t_c,
        peak_decel_g=float(np.max(soil_sf)) / G0_MPS2 if soil_sf.size else math.nan,
        bias_mps2=bias,
        scale=scale,
        scale_sd=scale_sd,
        gain_from_trace=gain is not None,
        noise_mps2=noise,
        pre_level_mps2=pre_level,
        descent=descent,
        flags=frozenset(flags),
        contact_sd_s=t_c_sd,
        bias_sd_mps2=bias_sd,
        integration_s=float(t[i_end]) - t_c,
        noise_corr_samples=corr,
    )
