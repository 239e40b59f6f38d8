"""Second passes over an impact's kinematics (pure), once a soil fit exists: a clipped peak filled
with what the fitted model reads there, and the kinematics measured again from the contact the fit
moved to (on layered ground, the contact the top layer's fit found). Each pass measures, prepares
and fits again, and keeps the last round that fitted."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.clipping import Clipping, refill
from onboard.analysis.config import AnalysisConfig
from onboard.analysis.contact_sd import reaching_sd_s
from onboard.analysis.fitdata import FitData, prepare
from onboard.analysis.inversion import InversionResult, invert
from onboard.analysis.kinematics import MeasuredImpact, measure, sample_interval_s
from onboard.analysis.layers import TwoLayerFit
from onboard.analysis.model_curve import model_curve
from onboard.analysis.shares import other_share, soil_accel
from onboard.impact import Impact

__all__ = ["at_layers_contact", "clip_time", "data_of", "excluded", "measured", "on_grid",
           "reanchored", "refilled", "refit"]

FloatArray = NDArray[np.float64]


#: Rounds of a clipped peak filled by the fitted model (each: fill, kinematics, fit).
CLIP_REFILLS = 5
#: The model's fill of a clipped peak is known to this share of the area it adds (1 sd).
CLIP_MODEL_SD_SHARE = 0.25


def refilled(raw0: FloatArray, impact: Impact, m: MeasuredImpact, fit: InversionResult,
             data: FitData, clip: Clipping, cfg: AnalysisConfig,
             grains: NDArray[np.bool_] | None
             ) -> tuple[Impact, MeasuredImpact, InversionResult, FitData, Clipping]:
    """A clipped peak filled with what the fit, made on the samples clear of it, reads there
    (never below the rail), then the kinematics and the fit again, until the speed settles: the
    fill is the model's, no longer a parabola's guess. ``grains`` (on ``m``'s grid) stay out of
    the fits. Returns the last round that fitted."""
    m0 = m
    swung, last_dv = False, 0.0
    for _ in range(CLIP_REFILLS):
        kin, soil_a = m.kinematics, soil_accel(m, cfg)
        other = other_share(m, cfg, soil_a)
        curve = model_curve(fit, kin.depth_m, kin.v_mps, cfg, other)
        if other is not None:
            curve = curve + other  # the reading, not the soil's share alone
        model_raw = np.interp(impact.t_s, kin.t_s + m.t_contact_s, curve) * m.scale + m.bias_mps2
        if swung:
            # halfway from the last fill to the model's: a larger fill raises the speed, and the
            # fit to the faster kinematics reads less in the clip, so the plain iteration can
            # swing between two fills (a 2 kHz clay clipped for 11 ms: 223, 179, 221, 180 m/s^2)
            model_raw = 0.5 * (model_raw + clip.accel_mps2)
        new_clip = refill(impact.t_s, raw0, clip, model_raw, CLIP_MODEL_SD_SHARE)
        new_imp = dataclasses.replace(impact, accel_mps2=new_clip.accel_mps2)
        try:
            m2 = measured(new_imp, cfg, like=m)
        except (ValueError, IndexError, FloatingPointError):
            break
        data2 = data_of(m2, cfg, excluded(new_clip, impact.t_s, m2, grains, m0))
        fit2 = refit(data2, fit, cfg)
        if not fit2.success:
            break
        dv = m2.impact_velocity_mps - m.impact_velocity_mps
        settled = abs(dv) < 1e-3 * m2.impact_velocity_mps
        swung = swung or dv * last_dv < 0.0  # the speed turned back: damp from here on
        last_dv = dv
        impact, m, fit, data, clip = new_imp, m2, fit2, data2, new_clip
        if settled:
            break
    return impact, m, fit, data, clip


#: Rounds of the kinematics measured again from the contact the soil fit moved to.
REANCHOR_ROUNDS = 3
#: ... where it moved it by more than this (s) and a sample interval: the fit's shift is a
#: first-order step from the onset's contact, which falls short when that was far off (a slow
#: rise under the noise, a grain at entry), and the samples it moved over were not in the fit.
REANCHOR_MIN_S = 5e-5
#: A round is kept only where it leaves the fit moving the contact by at most this share of the
#: move before it (converging rounds on the validation set left 5-45 %), or where it fits its
#: points markedly better (chi2 per point down by this share at least): a contact far off moves
#: by the fit's whole bound (4.5 mm) two rounds running, but each round fits better (a gravel on
#: Mars whose onset came 1.9 ms early: chi2 per point 33 -> 4.0), while a shift soaking up a
#: misfit (a layered ground) fits hardly better (1 %).
REANCHOR_SHRINK = 0.7
REANCHOR_BETTER = 0.2


def reanchored(impact: Impact, m: MeasuredImpact, fit: InversionResult, data: FitData,
               clip: Clipping, cfg: AnalysisConfig, grains: NDArray[np.bool_] | None,
               m_grains: MeasuredImpact | None = None
               ) -> tuple[MeasuredImpact, InversionResult, FitData]:
    """The kinematics measured again from the contact the fit found (the onset fit's 1 sd kept),
    and the fit made again on them, while the fit moves the contact by more than REANCHOR_MIN_S
    and each round by less (REANCHOR_SHRINK) than the last or fits better (REANCHOR_BETTER).
    ``grains`` (on the grid of ``m_grains``, None: ``m``'s) stay out of the fits. Returns the
    last round that fitted."""
    dt = sample_interval_s(impact.t_s)
    m0 = m if m_grains is None else m_grains
    for _ in range(REANCHOR_ROUNDS):
        if not moves_contact(m, fit, dt):
            break
        again = _from_contact(impact, m, fit, clip, cfg, grains, m0,
                              (m.contact_moved_s(fit.contact_shift_m), m.contact_sd_s))
        if again is None:
            break
        m2, data2, fit2 = again
        # a fit that agrees with the model moves the contact less each round, or fits better;
        # where it moves it as far again and fits no better, the shift soaks up a misfit
        shrinks = abs(fit2.contact_shift_m) <= REANCHOR_SHRINK * abs(fit.contact_shift_m)
        better = fit2.chi2 / data2.t_s.size <= (1 - REANCHOR_BETTER) * fit.chi2 / data.t_s.size
        if not fit2.success or not (shrinks or better):
            break
        m, fit, data = m2, fit2, data2
    return m, fit, data


def at_layers_contact(impact: Impact, m: MeasuredImpact, fit: InversionResult, data: FitData,
                      clip: Clipping, cfg: AnalysisConfig, grains: NDArray[np.bool_] | None,
                      m_layers: MeasuredImpact, two: TwoLayerFit
                      ) -> tuple[MeasuredImpact, InversionResult, FitData, float] | None:
    """The kinematics measured again from the contact the top layer's fit of ``two`` found, and
    ``fit``'s law fitted again on them (its contact free: the report keeps the measurement's,
    pipeline); the contact's sd is the top layer's, widened to reach the onset's contact. On
    layered ground the homogeneous fit's contact soaks up the layers' misfit: on the 12 of 24
    drops of validation/layered_set where two layers won, it erred up to 4.5 tolerances (3 of
    12 beyond 4), the top layer's 0.2 at most. (The homogeneous fit made with the contact held
    there read a falsely layered sand's rho_f 49 % off, its own fit 14 %.)
    ``m_layers``: the measurement the layers were fitted on (its contact their depth origin;
    ``grains`` on its grid). Returns the measurement, fit, data and how much deeper the contact
    went (m, in m_layers' depths), or None where the measurement or the fit fails."""
    t_c = m_layers.contact_moved_s(two.contact_shift_m)
    again = _from_contact(impact, m, fit, clip, cfg, grains, m_layers,
                          (t_c, m_layers.contact_sd_s))
    if again is None or not again[2].success:
        return None
    m2, data2, fit2 = again
    own = m_layers.contact_sd_s if two.contact_sd_m is None else \
        two.contact_sd_m / m2.impact_velocity_mps
    # the top layer's sd is the noise's alone; the onset places the contact too, and where the two
    # disagree the 90 % interval reaches the onset's (validation/set o01, a clay crust 0.076 m
    # thick at 4.2 m/s: the top layer's contact 0.94 tolerances late, its own range 0.45 wide)
    m2 = dataclasses.replace(m2, contact_sd_s=reaching_sd_s(own, t_c, m_layers.t_contact_s))
    return m2, fit2, data2, two.contact_shift_m


def _from_contact(impact: Impact, m: MeasuredImpact, fit: InversionResult, clip: Clipping,
                  cfg: AnalysisConfig, grains: NDArray[np.bool_] | None, m_grains: MeasuredImpact,
                  contact: tuple[float, float]
                  ) -> tuple[MeasuredImpact, FitData, InversionResult] | None:
    """The kinematics measured from ``contact`` (s, its 1 sd; the gain as ``m`` has it), their
    fit data (the clipped samples and ``grains``, on ``m_grains``' grid, left out) and ``fit``'s
    law fitted again on them; None where the measurement fails or leaves no penetration."""
    try:
        m2 = measured(impact, cfg, contact=contact, like=m)
    except (ValueError, IndexError, FloatingPointError):
        return None
    if m2.kinematics.t_s.size < 20 or not m2.impact_velocity_mps > 0:
        return None
    data2 = data_of(m2, cfg, excluded(clip, impact.t_s, m2, grains, m_grains))
    return m2, data2, refit(data2, fit, cfg)


def moves_contact(m: MeasuredImpact, fit: InversionResult, dt_s: float) -> bool:
    """Does ``fit`` move the contact of ``m`` by more than REANCHOR_MIN_S and a sample interval
    ``dt_s``? :func:`reanchored` measures again while it does. Still true after it, its rounds
    stopped because the shift neither shrank nor fitted better: on a trace the homogeneous model
    does not explain (a layered ground) the shift soaks up the misfit, and the onset's contact is
    the better one (on validation/set's four layered drops 0.2-2.1 tolerances off against 2.4-8.5
    with the shift)."""
    return abs(fit.contact_shift_m) / max(m.impact_velocity_mps, 1e-6) > max(REANCHOR_MIN_S, dt_s)


def measured(impact: Impact, cfg: AnalysisConfig, contact: tuple[float, float] | None = None,
             like: MeasuredImpact | None = None) -> MeasuredImpact:
    """:func:`onboard.analysis.kinematics.measure` as the analysis configures it (gravity, the
    cone's length, the medium, the gain's stated sd); ``contact`` (s, its 1 sd) instead of the
    onset fit's; the gain of ``like`` where that was read off its penetration (a measurement
    again keeps it). Raises what measure raises."""
    gain = (like.scale, like.scale_sd) if like is not None and like.gain_from_trace else None
    return measure(impact, cfg.gravity_mps2, cfg.probe.cone_length_m,
                   descent_reads_g=not cfg.medium.water, gain_sd=cfg.uncertainty.gain_rel,
                   contact=contact, gain=gain)


def refit(data: FitData, fit: InversionResult, cfg: AnalysisConfig) -> InversionResult:
    """``fit``'s law fitted again on ``data``, its beta the start where rho0 is free."""
    start = fit.beta if cfg.rho0_kgm3 is None else None
    return invert(data, cfg.probe, cfg.gravity_mps2, fit.law, cfg.rho0_kgm3, start_beta=start,
                  medium=cfg.medium)


def data_of(m: MeasuredImpact, cfg: AnalysisConfig, exclude: NDArray[np.bool_] | None
            ) -> FitData:
    """The fit's data from a measurement: the soil's share, ``exclude``'s samples left out."""
    soil = soil_accel(m, cfg)
    return prepare(m.kinematics, cfg.probe, soil, exclude=exclude,
                   fluid_mps2=other_share(m, cfg, soil))


def excluded(clip: Clipping, t_s: FloatArray, m: MeasuredImpact,
             grains: NDArray[np.bool_] | None, m_grains: MeasuredImpact
             ) -> NDArray[np.bool_] | None:
    """The samples on ``m``'s grid the fits leave out: the clipped ones and ``grains`` (a mask on
    ``m_grains``' grid, carried over in sensor time)."""
    mask = on_grid(clip, t_s, m)
    if grains is None:
        return mask
    t_from = m_grains.kinematics.t_s + m_grains.t_contact_s
    on_new: NDArray[np.bool_] = np.interp(m.kinematics.t_s + m.t_contact_s, t_from,
                                          grains.astype(float)) > 0.5
    return on_new if mask is None else mask | on_new


def clip_time(clip: Clipping, t_s: FloatArray, m: MeasuredImpact) -> float | None:
    """The middle of the clipped samples, as time from contact (s), or None."""
    mask = on_grid(clip, t_s, m)
    return float(np.mean(m.kinematics.t_s[mask])) if mask is not None and mask.any() else None


def on_grid(clip: Clipping, t_s: FloatArray, m: MeasuredImpact) -> NDArray[np.bool_] | None:
    """The clipped samples as a mask on the kinematics grid (time from contact), or None."""
    if not clip.clipped:
        return None
    t_abs = m.kinematics.t_s + m.t_contact_s
    mask = np.zeros(t_abs.size, dtype=bool)
    half = 0.5 * float(np.median(np.diff(t_s)))
    for i0, i1 in clip.runs:
        mask |= (t_abs >= t_s[i0] - half) & (t_abs <= t_s[i1 - 1] + half)
    return mask
