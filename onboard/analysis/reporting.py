"""The soil report made of a fit, a class and the grain spikes (pure): flags, intervals, estimates,
the grain size; and the report with nothing fitted, or with the soil's properties taken out."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.classify import Classification
from onboard.analysis.config import AnalysisConfig
from onboard.analysis.estimates import estimates
from onboard.analysis.inversion import (
    InversionResult,
    StrengthLaw,
)
from onboard.analysis.kinematics import MeasuredImpact
from onboard.analysis.spikes import Spikes
from onboard.analysis.uncertainty import Z90, widen
from onboard.analysis.water import solid_fraction
from onboard.impact import Flag, Impact
from onboard.physics import MODEL_VERSION
from onboard.report import SoilClass, SoilReport
from onboard.units import G0_MPS2

FloatArray = NDArray[np.float64]


#: Fit RMS over the noise (in quadrature) above this share of the mean deceleration marks the fit
#: poor ...
FIT_POOR_SHARE = 0.08
#: ... and above this share of the peak in a gravel or a mixed soil, whose fit points between the
#: grains still hold the pulses too weak to be found. Over the committed main, perturbed and
#: stress sets and four fresh draws (main and perturbed, 952 grainy reports) the RMS stayed
#: under 0.053 of the peak; layered grounds read as grainy leave 0.15-0.25 of it (the 24 layered
#: drops' o09, o19, o21; the committed o02), and a matrix fitted with the wrong law (a clay's
#: plateau with a gravel's frictional law: validation/cases/777001-048 before the clay-matrix
#: rule) 0.57. It was 0.25 until the seventeenth stop, which let o21 pass unflagged.
GRAINY_FIT_POOR_SHARE = 0.12
#: A grainy class whose fit leaves that much is in doubt itself (the "grains" may be a layer's
#: structure): its confidence at most this, as for a trace flagged model_misfit.
GRAINY_POOR_CONFIDENCE = 0.4
#: A gravel's matrix, rho0 unknown, carries this relative sd more of rho0, rho_f and beta (in
#: quadrature with the fit's model error along the rho0/beta valley, beta_profile): the fit rests
#: on the samples between grain contacts, and what the contacts leave in them (a pulse's flanks
#: through the filter, grains unseen at the cone's entry) moves it along the valley, mostly low.
#: Calibrated on four main draws' 120 gravels (the committed set, draws 17-19: their ranges held
#: 77.2 % of those truths, 86.7 % with it), checked on six other subsets (78.1 -> 87.2 %). With
#: rho0 given they held 90 and 86 % without it.
GRAVEL_MODEL_SD_REL = 0.10
LOW_CONFIDENCE = 0.6


_SOIL_FIELDS = ("rho0_kgm3", "rho_f_kgm3", "beta", "fractional_density", "sigma_c_pa", "phi_deg",
                "cbr", "resilient_modulus_mpa", "grain_size_mm")


def gain_interval(m: MeasuredImpact) -> list[float]:
    """The 90 % interval of the gain ``m`` was read with (exact: both ends the gain)."""
    return [m.scale - Z90 * m.scale_sd, m.scale + Z90 * m.scale_sd]


def empty_report(impact: Impact, m: MeasuredImpact | None, flags: set[Flag]) -> SoilReport:
    return SoilReport(
        impact_id=impact.impact_id, t_contact_s=m.t_contact_s if m else impact.t_contact_s,
        soil_class=SoilClass.UNKNOWN, class_confidence=0.0,
        impact_velocity_mps=m.impact_velocity_mps if m else math.nan,
        penetration_depth_m=m.penetration_depth_m if m else math.nan,
        peak_decel_g=m.peak_decel_g if m else math.nan, duration_s=m.duration_s if m else math.nan,
        rho0_kgm3=None, rho_f_kgm3=None, beta=None, fractional_density=None, sigma_c_pa=None,
        phi_deg=None, grain_size_mm=None, cbr=None, resilient_modulus_mpa=None,
        intervals={"accel_gain": gain_interval(m)} if m else {},
        accel_gain=m.scale if m else None,
        flags=sorted(f.value for f in flags), missing_samples=impact.missing_samples,
        model_version=MODEL_VERSION)


def without_soil(report: SoilReport) -> SoilReport:
    """The report with the fitted soil's properties null (the kinematics and class stay)."""
    iv = {k: v for k, v in report.intervals.items() if k not in _SOIL_FIELDS}
    return dataclasses.replace(report, intervals=iv, rho0_kgm3=None, rho_f_kgm3=None, beta=None,
                               fractional_density=None, sigma_c_pa=None, phi_deg=None, cbr=None,
                               resilient_modulus_mpa=None, grain_size_mm=None)


#: The anti-alias filter's delay, where the probe file does not state it, at most this many sample
#: intervals: a Butterworth of order 1 or 2 with its corner at 0.15-0.4 of the rate delays the
#: reading 0.53-1.13 samples (1/(2 pi fc) and sqrt(2)/(2 pi fc)); the contact found on the sensor's
#: clock is late by as much, so its interval reaches that much earlier ...
FILTER_DELAY_SAMPLES = 1.0
#: ... and the contact itself is taken this many samples earlier: every sampled accelerometer has
#: some such filter, and the accepted ones' median delay is 0.73 samples (order 1, fc 0.225 of the
#: rate: 0.71; order 2, fc 0.3: 0.75). Half a sample (the seventh stop's choice, under the least
#: of them) left the contacts late by a quarter sample at the median over twelve fresh draws
#: (2880 drops); taking 0.75 off, those out of tolerance went 7 -> 5 of 1440 perturbed (main:
#: 2 either way). 0 would assume a sensor with no filter at all.
ASSUMED_DELAY_SAMPLES = 0.75


def on_motion_clock(report: SoilReport, delay_s: float | None, dt_s: float) -> SoilReport:
    """The contact time and its interval on the probe's clock (s), where the sensor chain delays
    the reading: by ``delay_s`` where the probe file states it, taken off both (the speed, depth
    and duration do not move: the whole reading lags alike); unknown (None), the contact is taken
    ASSUMED_DELAY_SAMPLES sample intervals ``dt_s`` earlier and its interval's lower end reaches
    FILTER_DELAY_SAMPLES earlier (its upper end stays: no delay at all)."""
    # how far the contact, its interval's lower end and its upper end move earlier (s)
    if delay_s is None:
        at, lo_by, hi_by = ASSUMED_DELAY_SAMPLES * dt_s, FILTER_DELAY_SAMPLES * dt_s, 0.0
    else:
        at = lo_by = hi_by = delay_s
    iv = dict(report.intervals)
    if "t_contact_s" in iv:
        lo, hi = iv["t_contact_s"]
        iv["t_contact_s"] = [lo - lo_by, hi - hi_by]
    return dataclasses.replace(report, t_contact_s=report.t_contact_s - at, intervals=iv)


def at_onset_contact(report: SoilReport, m: MeasuredImpact) -> SoilReport:
    """The report with the contact, depth and duration of the measurement (the onset fit's
    contact) instead of the soil fit's."""
    return dataclasses.replace(report, t_contact_s=m.t_contact_s,
                               penetration_depth_m=m.penetration_depth_m, duration_s=m.duration_s)


#: Grain size from spikes: relative sd of what the spacing (gravel: contacts about one diameter
#: apart) and the impulse (mixed: the effective mass assumed) say of the diameter, beyond their scatter.
GRAIN_SPACING_SD = 0.12
GRAIN_IMPULSE_SD = 0.15


def grain_size(spikes: Spikes, soil_class: SoilClass, mass_kg: float,
                intervals: dict[str, list[float]]) -> float | None:
    """Grain diameter (m) of a grainy soil, its 90 % interval (mm) added to ``intervals``: in a gravel
    the contacts' median spacing, in a mixed soil (grains apart) the impulses' diameter."""
    if soil_class is SoilClass.GRAVEL:
        # the unit a gap is counted in: the impulse diameter, or the closer gaps where they are
        # shorter (where the effective mass is larger than assumed, the impulse reads large)
        d_imp, gap = spikes.impulse_diameter_m(mass_kg), spikes.close_gap_m()
        d = spikes.grain_size_m(min(d_imp, gap) if d_imp and gap is not None else d_imp)
        gaps = spikes.gaps_m
        scatter = 1.2533 * float(np.std(gaps)) / math.sqrt(gaps.size) / d if d else math.inf
        rel = math.hypot(scatter, GRAIN_SPACING_SD)
    elif soil_class is SoilClass.MIXED:
        d = spikes.impulse_diameter_m(mass_kg)
        ok = spikes.area_mps > 0
        ln_d = np.log(np.cbrt(spikes.area_mps[ok] / np.maximum(spikes.speed_mps[ok], 1e-6)))
        scatter = 1.2533 * float(np.std(ln_d)) / math.sqrt(max(ln_d.size, 1))
        rel = math.hypot(scatter, GRAIN_IMPULSE_SD)
    else:
        return None
    if d is None or not math.isfinite(rel):
        return d
    intervals["grain_size_mm"] = [1e3 * d * math.exp(-Z90 * rel), 1e3 * d * math.exp(Z90 * rel)]
    return d


def build_report(impact: Impact, m: MeasuredImpact, fit: InversionResult, cls: Classification,
            spikes: Spikes, flags: set[Flag], soil_a: FloatArray, cfg: AnalysisConfig) -> SoilReport:
    grainy = cls.soil_class in (SoilClass.GRAVEL, SoilClass.MIXED)
    mean_decel = float(np.mean(np.abs(soil_a))) if soil_a.size else 0.0
    # a grainy trace's mean holds its pulses (a few spikes to 100 g over a 10 g matrix): its peak
    # is the scale there
    poor = GRAINY_FIT_POOR_SHARE * m.peak_decel_g * G0_MPS2 if grainy else FIT_POOR_SHARE * mean_decel
    # what the fit leaves over the sensor's noise: a noisy trace fitted down to its noise is no
    # poor fit (over the committed main set's sands flagged so, the RMS was 1.01-1.06 noise)
    noise = m.noise_mps2 if math.isfinite(m.noise_mps2) else 0.0
    confidence = cls.confidence
    if not fit.success or math.sqrt(max(fit.rms_mps2**2 - noise**2, 0.0)) > poor:
        flags.add(Flag.FIT_POOR)
        if grainy:
            confidence = min(confidence, GRAINY_POOR_CONFIDENCE)
    if confidence < LOW_CONFIDENCE:
        flags.add(Flag.LOW_CONFIDENCE_CLASS)
    intervals = {k: [float(a), float(b)] for k, (a, b) in fit.intervals.items()}
    if impact.missing_samples:
        flags.add(Flag.DEGRADED)
        # a gap inside the penetration removes information: widen rather than overstate
        stretch = 1.0 + min(impact.missing_samples / max(m.kinematics.t_s.size, 1) * 5.0, 2.0)
        for key, (lo, hi) in list(intervals.items()):
            mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * stretch
            intervals[key] = [max(mid - half, 0.0), mid + half]
    if cls.soil_class is SoilClass.GRAVEL and cfg.rho0_kgm3 is None:
        valley = {"rho0_kgm3": fit.rho0_kgm3, "rho_f_kgm3": fit.rho_f_kgm3, "beta": fit.beta}
        intervals = widen(intervals, valley, {k: GRAVEL_MODEL_SD_REL * v for k, v in valley.items()
                                              if k in intervals})
    law = fit.law
    sigma_c = fit.sigma_c_pa if law is not StrengthLaw.FRICTIONAL else 0.0
    phi = fit.phi_deg if law is not StrengthLaw.COHESIVE else 0.0
    rho_f = fit.rho_f_kgm3 if fit.success or math.isfinite(fit.rho_f_kgm3) else None
    frac = solid_fraction(rho_f, cfg.medium) if rho_f is not None else None
    if frac is not None and "rho_f_kgm3" in intervals:
        intervals["fractional_density"] = [solid_fraction(v, cfg.medium) for v in intervals["rho_f_kgm3"]]
    sc_iv = intervals.get("sigma_c_pa")
    est = estimates(sigma_c, cls.soil_class, (sc_iv[0], sc_iv[1]) if sc_iv else None)
    if est.cbr_interval is not None:
        intervals["cbr"] = list(est.cbr_interval)
    if est.resilient_modulus_interval_mpa is not None:
        intervals["resilient_modulus_mpa"] = list(est.resilient_modulus_interval_mpa)
    grain = grain_size(spikes, cls.soil_class, cfg.probe.mass_kg, intervals)
    intervals["accel_gain"] = gain_interval(m)
    t_c = m.contact_moved_s(fit.contact_shift_m)
    return SoilReport(
        impact_id=impact.impact_id, t_contact_s=t_c, soil_class=cls.soil_class,
        class_confidence=round(confidence, 4), impact_velocity_mps=m.impact_velocity_mps,
        penetration_depth_m=m.penetration_depth_m - fit.contact_shift_m,
        peak_decel_g=float(np.max(soil_a)) / G0_MPS2 if cfg.medium.water and soil_a.size
        else m.peak_decel_g, duration_s=m.duration_s - (t_c - m.t_contact_s),
        rho0_kgm3=fit.rho0_kgm3, rho_f_kgm3=rho_f, beta=fit.beta, fractional_density=frac,
        sigma_c_pa=sigma_c, phi_deg=phi,
        grain_size_mm=grain * 1e3 if grain is not None else None,
        cbr=est.cbr, resilient_modulus_mpa=est.resilient_modulus_mpa,
        intervals=intervals, fit_rms_g=fit.rms_mps2 / G0_MPS2, accel_gain=m.scale,
        flags=sorted(f.value for f in flags), missing_samples=impact.missing_samples,
        model_version=MODEL_VERSION)
