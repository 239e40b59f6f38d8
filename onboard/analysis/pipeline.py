"""An impact in, a soil report out: kinematics -> inversion per strength law -> class -> estimates.

Pure: arrays and dataclasses in and out. ``onboard analyze`` and the live service both call
:func:`analyze_impact`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.classify import MIN_SPIKES, classify, softest_clay_pa
from onboard.analysis.clipping import Clipping, fill_clipped, pinned_runs
from onboard.analysis.config import AnalysisConfig
from onboard.analysis.contact_sd import contact_sd_s, reaching_sd_s
from onboard.analysis.fitdata import FitData, prepare
from onboard.analysis.inversion import (
    InversionResult,
    StrengthLaw,
    coarse_fits,
    invert,
    quick_fits,
)
from onboard.analysis.kinematics import Descent, MeasuredImpact, sample_interval_s
from onboard.analysis.layers import (
    MISFIT_PER_BIN,
    MISFIT_SHARE,
    TwoLayerFit,
    fit_two_layers,
    misfit_statistic,
    shifted,
    with_depth_error,
)
from onboard.analysis.model_curve import model_curve
from onboard.analysis.phi_range import layers_in_range, phi_in_range
from onboard.analysis.refits import CONSTANT_SEARCH_SPAN, with_constants, with_kinematics
from onboard.analysis.reporting import (
    at_onset_contact,
    build_report,
    empty_report,
    on_motion_clock,
    without_soil,
)
from onboard.analysis.rest_stop import ends_still
from onboard.analysis.result import ImpactAnalysis, Kinematics, ModelFit
from onboard.analysis.second_pass import (
    at_layers_contact,
    clip_time,
    data_of,
    excluded,
    measured,
    moves_contact,
    on_grid,
    reanchored,
    refilled,
    refit,
)
from onboard.analysis.shares import other_share, soil_accel
from onboard.analysis.spikes import Spikes, find_spikes
from onboard.analysis.trace_gain import trace_gain
from onboard.analysis.uncertainty import Z90
from onboard.detect import DetectorConfig, detect_impacts
from onboard.impact import Flag, Impact
from onboard.physics import Soil, simulate
from onboard.report import SoilReport

__all__ = ["AnalysisConfig", "analyze_impact", "analyze_impact_stages", "analyze_trace", "model_fit"]

FloatArray = NDArray[np.float64]

def analyze_impact(impact: Impact, cfg: AnalysisConfig) -> ImpactAnalysis:
    """Analyse one impact. Never raises on bad data: problems become flags and ``unknown`` class."""
    *_, final = analyze_impact_stages(impact, cfg)
    return final


def analyze_impact_stages(impact: Impact, cfg: AnalysisConfig) -> Iterator[ImpactAnalysis]:
    """The analysis of one impact in stages, each a complete ImpactAnalysis: once the kinematics
    and a coarse class are known, a preliminary one (class, impact velocity, depth, peak; no soil
    properties, no intervals); then the full one (the final inversion, its intervals, layers; its
    class may differ). An impact that cannot be analysed gives its one (final) analysis at once.
    Every report's contact is on the probe's clock (:func:`on_motion_clock`: the sensor's delay
    taken off where the probe file states it; where not, the accepted filters' median delay
    taken off, reporting.ASSUMED_DELAY_SAMPLES, and the interval reaching a sample earlier)."""
    delay = cfg.uncertainty.sensor_delay_s
    # too few samples for a sample interval: no allowance
    dt = sample_interval_s(impact.t_s) if impact.t_s.size > 2 else 0.0
    for a in _stages(impact, cfg):
        yield dataclasses.replace(a, report=on_motion_clock(a.report, delay, dt))


def _stages(impact: Impact, cfg: AnalysisConfig) -> Iterator[ImpactAnalysis]:
    probe, g = cfg.probe, cfg.gravity_mps2
    flags: set[Flag] = set(impact.flags)
    raw0 = impact.accel_mps2  # as the ADC gave it (the pinned samples at the rail)
    clip = fill_clipped(impact.t_s, impact.accel_mps2,
                        pinned_runs(impact.accel_mps2, cfg.full_scale_mps2))
    if clip.clipped:
        flags.add(Flag.SATURATED)
        impact = dataclasses.replace(impact, accel_mps2=clip.accel_mps2)
    try:
        m = measured(impact, cfg)
    except (ValueError, IndexError, FloatingPointError):
        yield ImpactAnalysis(empty_report(impact, None, flags | {Flag.FIT_POOR}), None, None)
        return
    flags |= m.flags
    kin = m.kinematics
    if cfg.medium.water and m.descent is Descent.FREE_FALL:
        # under water a seabed impact follows a descent (+1 g); after a free fall (0 g) this is the
        # water entry (or the probe stood up on deck): the "rest" after it is the descent
        yield ImpactAnalysis(empty_report(impact, m, flags | {Flag.NOT_AN_IMPACT}), kin, None)
        return
    if m.impact_velocity_mps < MIN_IMPACT_SPEED_MPS:
        # a knock while handled, hanging or at rest (however few its samples), or the probe ended
        # faster than it began (a pull, a water entry): no penetration to analyse
        yield ImpactAnalysis(empty_report(impact, m, flags | {Flag.NOT_AN_IMPACT}), kin, None)
        return
    if kin.t_s.size < 20 or not m.impact_velocity_mps > 0:
        yield ImpactAnalysis(empty_report(impact, m, flags | {Flag.FIT_POOR}), kin, None)
        return
    if Flag.NO_REST in flags and not ends_still(impact.accel_mps2, sample_interval_s(impact.t_s),
                                                m.bias_mps2, m.scale, m.noise_mps2,
                                                m.noise_corr_samples, g):
        # the speed is integrated back from a rest that is not there: nothing of it can be trusted
        blank = dataclasses.replace(m, impact_velocity_mps=math.nan, penetration_depth_m=math.nan,
                                    duration_s=math.nan)
        # the contact needs no rest: it keeps its interval
        rep = with_kinematics(empty_report(impact, blank, flags), impact, blank, cfg, 0.0)
        iv = {k: v for k, v in rep.intervals.items() if all(map(math.isfinite, v))}
        yield ImpactAnalysis(dataclasses.replace(rep, intervals=iv), kin, None)
        return
    soil_a = soil_accel(m, cfg)
    # the pinned samples' true values are unknown: the fits leave them out
    clipped = on_grid(clip, impact.t_s, m)
    fluid = other_share(m, cfg, soil_a)
    data = prepare(kin, probe, soil_a, exclude=clipped, fluid_mps2=fluid)
    # The class comes from the trace alone (rho0 free), so that knowing rho0 cannot change it.
    # Classification needs each law's best chi2, not its intervals: quick fits first (the better
    # smooth one also shows the grain spikes), then the full inversion (with its profile) of the
    # law the class picks.
    med = cfg.medium
    yield from _preliminary(impact, m, data, cfg, flags, soil_a, clipped, fluid)
    fits = quick_fits(data, probe, g, SMOOTH_LAWS, med)
    smooth = _best_fit(fits)
    spikes = _spikes_of(smooth, kin.t_s, kin.depth_m, kin.v_mps, soil_a, m, cfg, clipped, fluid)
    # the fit points less the spikes' samples: the matrix's, between grain contacts (below), and
    # what two layers must explain as well (a grain's pulse is no interface; a step remains)
    without = data if not spikes.count else prepare(
        kin, probe, soil_a, exclude=spikes.mask | clipped if clipped is not None else spikes.mask,
        fluid_mps2=fluid)
    layered = None
    if spikes.count <= FEW_SPIKES or spikes.steps:
        # a layer interface also leaves a bump or two in a smooth fit's residual (or a pulse too
        # large for a grain): where two layers explain the trace, those are not grains
        layered = _layers(data, smooth, m, cfg, flags, without)
        if layered is not None:
            spikes = Spikes(np.zeros(0), np.zeros(0), spikes.threshold_mps2, 0.0)
    min_sc = softest_clay_pa(cfg.medium)
    cls = classify(fits, spikes, 0.5, spikes.spacing_ratio(probe.mass_kg), min_sc)
    if Flag.MODEL_MISFIT in flags:  # the report shows the homogeneous model's doubt
        cls = dataclasses.replace(cls, confidence=min(cls.confidence, MISFIT_CONFIDENCE))
    share = 0.5  # the free split of the strength votes only where a mixed soil is possible
    if spikes.count >= MIN_SPIKES:
        # grains: fit the matrix on the samples between the contacts, both parameters free too
        data = without
        # the smooth fits' betas start these (taking the spikes out moves beta little)
        starts = {law: f.beta for law, f in fits.items()}
        starts[StrengthLaw.COHESIVE_FRICTIONAL] = smooth.beta
        fits = {law: invert(data, probe, g, law, intervals=False,
                            start_beta=starts[law] if math.isfinite(starts[law]) else None, medium=med)
                for law in StrengthLaw}  # fmt: skip
        both = fits[StrengthLaw.COHESIVE_FRICTIONAL]
        z_end = m.penetration_depth_m
        rho_eff = both.rho0_kgm3 - med.overburden_offset_kgm3
        fric_end = probe.k0 * rho_eff * g * z_end * math.tan(math.radians(both.phi_deg)) \
            if math.isfinite(both.phi_deg) else 0.0
        total = both.sigma_c_pa + fric_end
        share = both.sigma_c_pa / total if total > 0 else 0.5
        cls = classify(fits, spikes, share, spikes.spacing_ratio(probe.mass_kg), min_sc)
        if Flag.MODEL_MISFIT in flags:
            cls = dataclasses.replace(cls, confidence=min(cls.confidence, MISFIT_CONFIDENCE))
    quick = fits[cls.law]
    start = quick.beta if cfg.rho0_kgm3 is None and math.isfinite(quick.beta) else None
    fit = invert(data, probe, g, cls.law, cfg.rho0_kgm3, start_beta=start, medium=med)
    # the grains' samples, on the grid of the measurement they were found on
    grains = spikes.mask if spikes.count >= MIN_SPIKES else None
    m_grains = m
    if clip.clipped and fit.success:
        impact, m, fit, data, clip = refilled(raw0, impact, m, fit, data, clip, cfg, grains)
        soil_a = soil_accel(m, cfg)
    dt = sample_interval_s(impact.t_s)
    # on layered ground the contact is the top layer's fit's, and so is its uncertainty
    on_layers = at_layers_contact(impact, m, fit, data, clip, cfg, grains, m_grains, layered) \
        if fit.success and layered is not None else None
    if on_layers is not None:
        m, fit, data, _ = on_layers
        soil_a = soil_accel(m, cfg)
    elif fit.success:
        m, fit, data = reanchored(impact, m, fit, data, clip, cfg, grains, m_grains)
        if not (med.water or clip.clipped or layered is not None):
            # the gain is read off the homogeneous model's fit: not where two layers explain the
            # trace (an interface is a change of slope at a depth of its own), nor where the
            # model's own fill stands in for a clipped peak (the fit would read itself). A trace
            # merely flagged model_misfit keeps its reading, whose sd grows with the residual
            m, fit, data = _gain_read(impact, m, fit, quick, data, clip, cfg, grains, m_grains,
                                      dt)
        soil_a = soil_accel(m, cfg)
        # the contact is the fit's now, and so is its uncertainty; where the model does not
        # explain the trace, the fit's contact may soak up what it misses, and the range reaches
        # the onset's (a fresh draw's clay over sand read as mixed: the fit's contact 1.4
        # tolerances early, its range 1.3 wide, the onset 0.5 late)
        sd = contact_sd_s(data, fit, cfg, m, m_grains, dt)
        if Flag.MODEL_MISFIT in flags:
            sd = reaching_sd_s(sd, m.contact_moved_s(fit.contact_shift_m), m_grains.t_contact_s)
        m = dataclasses.replace(m, contact_sd_s=sd)
    report = build_report(impact, m, fit, cls, spikes, flags, soil_a, cfg)
    if on_layers is not None or (fit.success and Flag.MODEL_MISFIT in flags
                                 and moves_contact(m, fit, dt)):
        # the measurement's contact stands, not the homogeneous fit's: the top layer's, or the
        # onset's where the reanchoring left a shift that soaks up the misfit
        report = at_onset_contact(report, m)
    if fit.success:
        report = with_constants(report, impact, m, fit, data, cfg, clip.velocity_sd_mps,
                                clip_time(clip, impact.t_s, m))
    else:
        # the contact, speed and depth do not rest on the soil fit: they keep their uncertainty
        # without one (in air as under water: a Mars gravel of a fresh draw, its fit at beta's
        # bound, had none). The failed fit's contact and the onset's may each be the wrong one
        # (that gravel's fit 0.04 ms late, its onset 0.24; a sand over a clay the cone barely
        # entered, its fit 0.6 ms early, its onset 0.03 late): the range reaches both
        m = dataclasses.replace(m, contact_sd_s=reaching_sd_s(m.contact_sd_s, report.t_contact_s,
                                                               m.t_contact_s))
        report = with_kinematics(report, impact, m, cfg, clip.velocity_sd_mps)
    report = phi_in_range(report, cfg.phi_range_deg, cfg.uncertainty.k0_rel)
    if layered is not None:
        layered = shifted(layered, on_layers[3]) if on_layers is not None else layered
        lo, hi = report.intervals.get("penetration_depth_m", [math.nan, math.nan])
        c_half = Z90 * m.contact_sd_s * m.impact_velocity_mps
        layered = with_depth_error(layered, m.penetration_depth_m, (lo, hi), c_half)
        layered = layers_in_range(layered, cfg.phi_range_deg, cfg.uncertainty.k0_rel)
        report = dataclasses.replace(report, layers=[x.as_dict() for x in layered.layers])
    resim = model_fit(report, cfg, m.kinematics) if cfg.resimulate and fit.success else None
    yield ImpactAnalysis(report, kin, resim)


#: Slower than this at "contact" the event is a knock or handling, not a drop (a 13 mm fall).
MIN_IMPACT_SPEED_MPS = 0.5
#: The class confidence of a trace the homogeneous model does not explain, at most.
MISFIT_CONFIDENCE = 0.4
#: With this many spikes or fewer, a two-layer ground is tried before grains.
FEW_SPIKES = 2
#: A pulse whose impulse would take a grain larger than this (or twice the probe's diameter) is
#: not a grain contact: five times the accepted gravels' largest grain (30 mm), as near the stop a
#: grain's quasi-static push adds to its momentum (the project's own generator reads 124 mm there).
MAX_GRAIN_M = 0.15
#: The laws whose fits of the whole trace (grains and all) decide the class.
SMOOTH_LAWS = (StrengthLaw.FRICTIONAL, StrengthLaw.COHESIVE)


def _gain_read(impact: Impact, m: MeasuredImpact, fit: InversionResult, quick: InversionResult,
               data: FitData, clip: Clipping, cfg: AnalysisConfig,
               grains: NDArray[np.bool_] | None, m_grains: MeasuredImpact, dt_s: float
               ) -> tuple[MeasuredImpact, InversionResult, FitData]:
    """The kinematics measured again with the gain the penetration reads (trace_gain) at the
    contact ``fit`` moved to, and the fit made and reanchored again on them; as they were where
    nothing is read or the new fit fails. The gain is read with rho0 free (from ``quick``'s beta,
    the class's fit, where rho0 is given): knowing rho0 should not move the speed. ``dt_s``: the
    trace's sample interval (s)."""
    free = fit if cfg.rho0_kgm3 is None else invert(
        data, cfg.probe, cfg.gravity_mps2, fit.law, intervals=False, start_beta=quick.beta,
        search_span=CONSTANT_SEARCH_SPAN, medium=cfg.medium)
    tg = trace_gain(data, free, cfg.probe, cfg.gravity_mps2, m.scale_sd, cfg.medium)
    if tg is None:
        return m, fit, data
    try:
        m2 = measured(impact, cfg, contact=(m.contact_moved_s(fit.contact_shift_m), m.contact_sd_s),
                      like=dataclasses.replace(m, scale=m.scale * tg.gain,
                                               scale_sd=m.scale * tg.sd, gain_from_trace=True))
    except (ValueError, IndexError, FloatingPointError):
        return m, fit, data
    data2 = data_of(m2, cfg, excluded(clip, impact.t_s, m2, grains, m_grains))
    fit2 = refit(data2, fit, cfg)
    # the new gain moves the cone's burial by (gain change) x its length, and the contact the
    # fit wants by as much: a refit that moves it much further (a sample's travel more) has
    # found another optimum, not the gain's (a gravel whose contact then ran 0.7 ms early)
    allowed_m = abs(fit.contact_shift_m) + abs(tg.gain - 1.0) * cfg.probe.cone_length_m \
        + m.impact_velocity_mps * dt_s
    if not fit2.success or abs(fit2.contact_shift_m) > allowed_m:
        return m, fit, data
    return reanchored(impact, m2, fit2, data2, clip, cfg, grains, m_grains)


def _best_fit(fits: dict[StrengthLaw, InversionResult]) -> InversionResult:
    """The fit of least chi2 (a failed one, chi2 NaN, last)."""
    return min(fits.values(), key=lambda f: f.chi2 if math.isfinite(f.chi2) else math.inf)


def _preliminary(impact: Impact, m: MeasuredImpact, data: FitData, cfg: AnalysisConfig,
                 flags: set[Flag], soil_a: FloatArray, clipped: NDArray[np.bool_] | None,
                 fluid: FloatArray | None) -> Iterator[ImpactAnalysis]:
    """The early report: class, impact velocity, depth and peak, the class from each law's coarse
    fit and the grain spikes in the better one's residual (the full analysis may still change it);
    no soil properties, no intervals."""
    coarse = coarse_fits(data, cfg.probe, cfg.gravity_mps2, SMOOTH_LAWS, cfg.medium)
    rough = _best_fit(coarse)
    if not rough.success:
        return
    kin = m.kinematics
    spikes = _spikes_of(rough, kin.t_s, kin.depth_m, kin.v_mps, soil_a, m, cfg, clipped, fluid)
    cls = classify(coarse, spikes, 0.5, spikes.spacing_ratio(cfg.probe.mass_kg),
                   softest_clay_pa(cfg.medium))
    early = without_soil(build_report(impact, m, coarse.get(cls.law, rough), cls, spikes, set(flags),
                                  soil_a, cfg))
    yield ImpactAnalysis(dataclasses.replace(
        early, intervals={}, flags=sorted([*early.flags, Flag.PRELIMINARY.value])), kin, None)


def _layers(data: FitData, fit: InversionResult, m: MeasuredImpact, cfg: AnalysisConfig,
            flags: set[Flag], without: FitData) -> TwoLayerFit | None:
    """Flag structure left in the residual of ``fit`` to ``data`` (``model_misfit``) and, where
    two layers explain it markedly better than one, return them (``layered``); they must do so
    on ``without`` (the data less any spikes) too."""
    # a fit at the edge of beta's range still has a model, and its residual says as much
    if fit.model_accel_mps2.size != data.accel_mps2.size or not math.isfinite(fit.chi2):
        return None
    noise = m.noise_mps2 * math.sqrt(m.noise_corr_samples)
    stat, rms = misfit_statistic(data, fit.model_accel_mps2, noise)
    scale = float(np.average(np.abs(data.accel_mps2), weights=data.weight))
    if not (stat > MISFIT_PER_BIN and rms > MISFIT_SHARE * scale):
        return None
    flags.add(Flag.MODEL_MISFIT)
    check = None if without is data else (without, _best_fit(quick_fits(
        without, cfg.probe, cfg.gravity_mps2, SMOOTH_LAWS, cfg.medium)).chi2)
    two = fit_two_layers(data, cfg.probe, cfg.gravity_mps2, cfg.rho0_kgm3, fit.chi2, noise * noise,
                         cfg.medium, check)
    if two is not None:
        flags.add(Flag.LAYERED)
    return two


def _spikes_of(both: InversionResult, t: FloatArray, z: FloatArray, v: FloatArray,
               soil_a: FloatArray, m: MeasuredImpact, cfg: AnalysisConfig,
               clipped: NDArray[np.bool_] | None = None, fluid: FloatArray | None = None) -> Spikes:
    """Residual of the smooth fit on the full-rate kinematics, searched for grain contacts (not
    where the ADC clipped: the filled peak is a guess)."""
    if not math.isfinite(both.beta):
        return Spikes(np.zeros(0), np.zeros(0), math.inf, 0.0)
    zz = z - both.contact_shift_m
    model = model_curve(both, z, v, cfg, fluid)
    w = max(1, int(round(0.001 / sample_interval_s(t))))
    resid = soil_a - model
    if clipped is not None:
        near = np.convolve(clipped.astype(float), np.ones(2 * w + 1), mode="same") > 0
        resid = np.where(near, 0.0, resid)
    scale = float(np.mean(np.abs(soil_a))) if soil_a.size else 0.0
    lc = cfg.probe.cone_length_m
    found = find_spikes(t, zz, v, resid, m.noise_mps2, scale,
                        (lc, lc / math.cos(cfg.probe.theta_rad) ** 2),
                        float(np.max(model)) if model.size else 0.0)  # fmt: skip
    return found.without_steps(cfg.probe.mass_kg, max(MAX_GRAIN_M, 2.0 * cfg.probe.diameter_m))


def model_fit(report: SoilReport, cfg: AnalysisConfig, kinematics: Kinematics | None = None
              ) -> ModelFit | None:
    """The fitted soil of ``report`` re-simulated forward from its impact velocity (on the
    measurement's sample interval when ``kinematics`` is given, else 50 us): the model against the
    measurement and its partition, for pictures and recordings. None where the report has no
    fitted soil."""
    t = kinematics.t_s if kinematics is not None else np.zeros(0)
    dt_s = sample_interval_s(t, 5e-5)
    rho0, beta, v0 = report.rho0_kgm3, report.beta, report.impact_velocity_mps
    if rho0 is None or beta is None or not (math.isfinite(rho0) and math.isfinite(beta)):
        return None
    if not (math.isfinite(v0) and v0 > 0):
        return None
    try:
        phi = report.phi_deg if report.phi_deg is not None and math.isfinite(report.phi_deg) else 0.0
        soil = Soil(rho0, beta, max(report.sigma_c_pa or 0.0, 0.0), min(max(phi, 0.0), 89.0))
        r = simulate(cfg.probe, soil, v0, cfg.gravity_mps2, weight=True,
                     dt_out_s=max(dt_s, 2e-5), rtol=1e-7, medium=cfg.medium)
    except ValueError:
        return None
    p = r.parts
    # in water the model's reading holds the water's share too, as the measurement does
    sf = r.specific_force_mps2 if r.fluid_mps2 is None else r.specific_force_mps2 + r.fluid_mps2
    return ModelFit(r.t_s, r.depth_m, sf, p.inertia_mps2, p.strength_mps2, p.friction_mps2)


def analyze_trace(t_s: FloatArray, accel_mps2: FloatArray, cfg: AnalysisConfig,
                  detector: DetectorConfig | None = None) -> list[ImpactAnalysis]:
    """Detect every impact of a whole trace (fed block by block, as live) and analyse each."""
    det = detector if detector is not None else DetectorConfig(gravity_mps2=cfg.gravity_mps2)
    out = (analyze_impact(imp, cfg) for imp in detect_impacts(t_s, accel_mps2, det))
    return [a for a in out if Flag.NOT_AN_IMPACT.value not in a.report.flags]
