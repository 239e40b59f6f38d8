"""The contact time's own uncertainty from the final soil fit (pure).

The onset fit's sd (kinematics) says how well the first rise places the contact; once the soil
fit has moved the contact (and the kinematics were measured again from there, second_pass), the
contact is the fit's, and so is its uncertainty: the fit's chi2 as the contact moves, the soil's
linear parameters solved again at each trial (beta held), read at its curvature.
"""

from __future__ import annotations

import math

from onboard.analysis.beta_problem import BetaProblem
from onboard.analysis.config import AnalysisConfig
from onboard.analysis.fitdata import FitData
from onboard.analysis.inversion import InversionResult
from onboard.analysis.kinematics import MeasuredImpact


def contact_sd_s(data: FitData, fit: InversionResult, cfg: AnalysisConfig, m: MeasuredImpact,
                 onset: MeasuredImpact, dt_s: float) -> float:
    """1 sd (s) of the contact the fit found on ``data`` (measured as ``m``): the fit's own
    (fitted_contact_sd_s), at most the onset fit's sd (``onset``, the first measurement)
    stretched to reach the fitted contact: where the fit barely pins the contact (a grain's mask
    over the cone's shoulder) the onset still places it. The onset's alone if the fit has none."""
    t_fit = m.t_contact_s + fit.contact_shift_m / max(m.impact_velocity_mps, 1e-6)
    cap = math.hypot(onset.contact_sd_s, t_fit - onset.t_contact_s)
    own = fitted_contact_sd_s(data, fit, cfg, m.impact_velocity_mps, dt_s)
    return cap if own is None else min(own, cap)


def fitted_contact_sd_s(data: FitData, fit: InversionResult, cfg: AnalysisConfig,
                        v0_mps: float, dt_s: float) -> float | None:
    """1 sd (s) of the contact ``fit`` found on ``data``: the depth offset at which the fit's chi2
    rises by two effective noise variances per unit curvature (sd = sqrt(2 s2 / chi2'')), over
    the impact velocity. None where the fit has no model or the curvature is not positive."""
    if not (fit.success and math.isfinite(fit.beta) and v0_mps > 0 and dt_s > 0):
        return None
    if fit.model_accel_mps2.size != data.t_s.size:
        return None
    prob = BetaProblem(data, cfg.probe, cfg.gravity_mps2, cfg.rho0_kgm3,
                       cfg.medium.overburden_offset_kgm3)
    prob.a_tilde = fit.model_accel_mps2  # the added-mass term as the fit had it
    h = 0.5 * v0_mps * dt_s  # half a sample's depth
    chi2 = []
    for step in (-h, h, h):  # at -h, 0, +h
        prob.shift_contact(step)
        chi2.append(prob.solve(fit.beta, fit.law, prob.normal(fit.beta)).chi2)
    curv = (chi2[0] + chi2[2] - 2.0 * chi2[1]) / (h * h)
    s2 = fit.sigma_eff_mps2 ** 2
    if not (math.isfinite(curv) and curv > 0 and math.isfinite(s2)):
        return None
    return math.sqrt(2.0 * s2 / curv) / v0_mps
