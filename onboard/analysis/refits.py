"""The intervals' share of what the analysis takes as known (pure): one quick refit per constant
(mu, K0, the gain) moved by its stated sd, and the kinematics' own intervals."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.beta_problem import PHI_MAX_DEG, rho_f_bounds
from onboard.analysis.config import AnalysisConfig
from onboard.analysis.estimates import estimates
from onboard.analysis.fitdata import FitData
from onboard.analysis.inversion import (
    InversionResult,
    StrengthLaw,
    invert,
)
from onboard.analysis.kinematics import MeasuredImpact, sample_interval_s
from onboard.analysis.reporting import without_soil
from onboard.analysis.uncertainty import Z90, combine_sd, kinematic_spread, widen
from onboard.analysis.water import pore_density_kgm3
from onboard.impact import Impact
from onboard.physics import Probe
from onboard.report import SoilReport
from onboard.units import RHO_SOLID_KGM3

FloatArray = NDArray[np.float64]


#: A changed constant's refit searches beta within its start / span .. start x span.
CONSTANT_SEARCH_SPAN = 1.5
#: A clipped peak that hides more than this share of the impact velocity (1 sd) voids the soil fit
#: where the fit cannot say how far the hidden area moves it, ...
UNTRUSTED_CLIP_SHARE = 0.01
#: ... and more than this share where the fit ends on a physical bound of rho_f or phi: the fill
#: (made from the model) and the bound then decide the soil, not the data (a 3 m/s clay on a
#: 2 kHz 18 g logger, 23 of its 54 samples pinned, read rho_f 532, phi 50, sigma_c 11 kPa against
#: 1842, 0 and 40 kPa, each interval a few per cent wide)
BOUND_CLIP_SHARE = 0.005
_CONSTANT_FIELDS = ("rho_f_kgm3", "rho0_kgm3", "beta", "sigma_c_pa", "phi_deg")


def _fit_values(fit: InversionResult) -> dict[str, float]:
    return {"rho_f_kgm3": fit.rho_f_kgm3, "rho0_kgm3": fit.rho0_kgm3, "beta": fit.beta,
            "sigma_c_pa": fit.sigma_c_pa, "phi_deg": fit.phi_deg}


def with_constants(report: SoilReport, impact: Impact, m: MeasuredImpact, fit: InversionResult,
                    data: FitData, cfg: AnalysisConfig, clipped_mps: float,
                    clip_t_s: float | None = None) -> SoilReport:
    """Widen the intervals for mu, K0 and the gain known only to their stated sd, and give the
    kinematics (impact velocity, depth, contact time) intervals of their own; a clipped peak's
    hidden area (``clipped_mps``, 1 sd, at ``clip_t_s`` from contact) widens the speed and depth by
    as much, and the soil's properties by what two more refits with it moved either way show."""
    unc, probe, g = cfg.uncertainty, cfg.probe, cfg.gravity_mps2
    # the same quick refit with the constants as given is the base each change is measured from
    # (the quick and the full fit differ by their search tolerance, which is not a constant's effect)
    span = CONSTANT_SEARCH_SPAN

    def quick(d: FitData, p: Probe) -> InversionResult:
        return invert(d, p, g, fit.law, cfg.rho0_kgm3, intervals=False, start_beta=fit.beta,
                      search_span=span, medium=cfg.medium)

    ref = quick(data, probe)
    base_fit = ref if ref.success else fit
    base, base_shift_m = _fit_values(base_fit), base_fit.contact_shift_m
    v0 = m.impact_velocity_mps
    deltas: list[dict[str, float]] = []

    def moved(alt: InversionResult) -> dict[str, float]:
        if not alt.success:
            return {}
        vals = _fit_values(alt)
        out = {k: vals[k] - base[k] for k in _CONSTANT_FIELDS}
        # the fitted contact moves with the constants too, and the depth measured from it
        dc_m = alt.contact_shift_m - base_shift_m
        out["t_contact_s"], out["penetration_depth_m"] = dc_m / max(v0, 1e-6), -dc_m
        return out

    for field_name, rel in (("friction_coefficient", unc.friction_rel), ("k0", unc.k0_rel)):
        if rel > 0:
            # a stated "20 %" is a lognormal sd of 0.2 (a factor known to within x / 1.22, as
            # the perturbed constants are drawn); both ways, and as far as the 90 %
            # interval reaches (x and / exp(Z90 sd)): the properties do not move linearly with a
            # 20-40 % change, and the larger of the two changes, per sd, is what it can do
            c = getattr(probe, field_name)
            f90 = math.exp(Z90 * rel)
            deltas.append({k: v / Z90 for k, v in _larger(*(
                moved(quick(data, dataclasses.replace(probe, **{field_name: c * f})))
                for f in (f90, 1 / f90))).items()})
    e = m.scale_sd  # the gain's sd after the quiet segments' and the penetration's readings
    if e > 0:
        # a gain off by one sd scales the whole measurement, to first order: the specific force,
        # and the speed and depth integrated from it
        deltas.append(moved(quick(data.scaled(1 + e), probe)))
    clip_ok = True
    if clipped_mps > 0 and clip_t_s is not None:
        # the area the clipping hides is known to clipped_mps (1 sd): the speed before the clip,
        # and the depth it carries, moved by it either way (the larger change of each property)
        both = [moved(quick(_clip_shifted(data, sign * clipped_mps, clip_t_s), probe))
                for sign in (1.0, -1.0)]
        clip_ok = all(both)
        deltas.append(_larger(*both))
    extra = combine_sd(*deltas)
    if fit.law is StrengthLaw.FRICTIONAL:
        extra.pop("sigma_c_pa", None)
    if fit.law is StrengthLaw.COHESIVE:
        extra.pop("phi_deg", None)
    if "rho_f_kgm3" in extra:
        extra["fractional_density"] = extra["rho_f_kgm3"] / (RHO_SOLID_KGM3 - pore_density_kgm3(cfg.medium))
    kin = _kinematic_sd(report, impact, m, clipped_mps, e)
    for name in ("t_contact_s", "penetration_depth_m"):  # the measurement's and the fit's shares
        kin[name] = math.hypot(kin[name], extra.get(name, 0.0))
    extra.update(kin)
    values = {f.name: getattr(report, f.name) for f in dataclasses.fields(report)
              if isinstance(getattr(report, f.name), float)}
    iv = widen(report.intervals, values, extra)
    if "sigma_c_pa" in iv:  # the estimates follow the widened strength
        est = estimates(report.sigma_c_pa, report.soil_class, (iv["sigma_c_pa"][0], iv["sigma_c_pa"][1]))
        for key, e_iv in (("cbr", est.cbr_interval), ("resilient_modulus_mpa",
                                                      est.resilient_modulus_interval_mpa)):
            if e_iv is not None:
                iv[key] = list(e_iv)
    out = dataclasses.replace(report, intervals=iv)
    if (clipped_mps > UNTRUSTED_CLIP_SHARE * v0 and not clip_ok) or \
            (clipped_mps > BOUND_CLIP_SHARE * v0 and _confident_at_bound(fit, cfg, iv)):
        # the clipped peak hides too much of the speed, and the fit cannot say how far that moves
        # the soil's properties (or a bound took them): they mean nothing
        return without_soil(out)
    return out


#: ... a bound the interval hugs: rho_f's within this factor, phi's within this many degrees.
BOUND_RHO_F_FACTOR, BOUND_PHI_DEG = 1.5, 5.0


def _confident_at_bound(fit: InversionResult, cfg: AnalysisConfig,
                        iv: dict[str, list[float]]) -> bool:
    """Did the fit end on rho_f's range's edge or phi's largest value (within 1 %), with a 90 %
    interval that stays near it (a confident number the bound, not the data, set)?"""
    lo, hi = rho_f_bounds(cfg.medium.overburden_offset_kgm3, fit.law)
    rho_f, r_iv, p_iv = fit.rho_f_kgm3, iv.get("rho_f_kgm3"), iv.get("phi_deg")
    if not lo * 1.01 < rho_f < hi / 1.01 and r_iv is not None and r_iv[0] > 0 \
            and r_iv[1] / r_iv[0] < BOUND_RHO_F_FACTOR:
        return True
    return fit.phi_deg >= PHI_MAX_DEG / 1.01 and p_iv is not None \
        and p_iv[1] - p_iv[0] < BOUND_PHI_DEG


def _clip_shifted(data: FitData, dv_mps: float, clip_t_s: float) -> FitData:
    """The fit points with ``dv_mps`` more (or less) area in a clipped peak at ``clip_t_s`` (time
    from contact): the speed before it higher by as much, the depth after it by dv x clip_t_s."""
    before = data.t_s < clip_t_s
    v = data.v_mps + dv_mps * before
    z = data.depth_m + dv_mps * np.minimum(data.t_s, clip_t_s)
    return FitData(data.t_s, z, v, data.accel_mps2, data.weight, data.a_smooth_mps2, data.fluid_mps2)


def _larger(*sides: dict[str, float]) -> dict[str, float]:
    """Name by name, the largest magnitude of the changes (a failed refit's empty dict adds none)."""
    out: dict[str, float] = {}
    for d in sides:
        for k, v in d.items():
            if math.isfinite(v):
                out[k] = max(out.get(k, 0.0), abs(v))
    return out


def with_kinematics(report: SoilReport, impact: Impact, m: MeasuredImpact, cfg: AnalysisConfig,
                     clipped_mps: float) -> SoilReport:
    """The report with 90 % intervals of the contact time, impact velocity and depth alone (where
    the soil fit failed: they do not rest on it), as :func:`with_constants` gives them."""
    extra = _kinematic_sd(report, impact, m, clipped_mps, m.scale_sd)
    values = {k: getattr(report, k) for k in extra}
    return dataclasses.replace(report, intervals=widen(report.intervals, values, extra))


def _kinematic_sd(report: SoilReport, impact: Impact, m: MeasuredImpact, clipped_mps: float,
                  gain_rel: float) -> dict[str, float]:
    """1 sd of the impact velocity (m/s), depth (m) and contact time (s): the kinematics' own
    spread (onboard.analysis.uncertainty.kinematic_spread) and a clipped peak's filled area."""
    dt = sample_interval_s(impact.t_s)
    # the noise's correlation length as the quiet segments measure it (white noise: 1 sample;
    # the default of 4 made the main set's speed intervals cover 99 % with |error|/sd at 0.77
    # for the 90th percentile)
    ks = kinematic_spread(m.impact_velocity_mps, report.penetration_depth_m, m.integration_s,
                          m.contact_sd_s, m.bias_sd_mps2, m.noise_mps2, dt, gain_rel,
                          max(m.noise_corr_samples, 1.0))
    return {"impact_velocity_mps": math.hypot(ks.impact_velocity_mps, clipped_mps),
            "penetration_depth_m": math.hypot(ks.penetration_depth_m, clipped_mps * m.duration_s),
            "t_contact_s": ks.t_contact_s}
