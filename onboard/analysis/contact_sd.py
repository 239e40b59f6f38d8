"""The contact time's own uncertainty from the final soil fit (pure).

The onset fit's sd (kinematics) says how well the first rise places the contact; once the soil
fit has moved the contact (and the kinematics were measured again from there, second_pass), the
contact is the fit's, and so is its uncertainty: the curvature of the fit's chi2 in the contact,
the soil's linear parameters solved again (beta held).
"""

from __future__ import annotations

import math

import numpy as np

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
    """1 sd (s) of the contact ``fit`` found on ``data``: a depth offset c of the contact enters
    the model as -c dB/dz x, so the fit's chi2 has curvature 2 S in c with the soil's free linear
    parameters solved again (S the Schur complement of the normal equations' [B | dB/dz x]
    block at the fit's beta), and sd = sqrt(s2 / S) over the impact velocity (s2 the fit's
    effective noise variance). None where the fit has no model or S is not positive."""
    if not (fit.success and math.isfinite(fit.beta) and v0_mps > 0 and dt_s > 0):
        return None
    if fit.model_accel_mps2.size != data.t_s.size:
        return None
    rho_w = cfg.medium.overburden_offset_kgm3
    prob = BetaProblem(data, cfg.probe, cfg.gravity_mps2, cfg.rho0_kgm3, rho_w)
    prob.a_tilde = fit.model_accel_mps2  # the added-mass term as the fit had it
    phi = fit.phi_deg if math.isfinite(fit.phi_deg) else 0.0
    x = np.array([fit.rho_f_kgm3, fit.sigma_c_pa,
                  (fit.rho0_kgm3 - rho_w) * math.tan(math.radians(phi))])
    g6 = prob.normal(fit.beta, with_shift=True).g6
    free = [c for c in fit.law.columns if not (c == 0 and cfg.rho0_kgm3 is not None)]
    h_cc = float(x @ g6[3:, 3:] @ x)
    h_xc = -(g6[:3, 3:] @ x)[free]
    try:
        schur = h_cc - float(h_xc @ np.linalg.solve(g6[np.ix_(free, free)], h_xc))
    except np.linalg.LinAlgError:
        return None
    s2 = fit.sigma_eff_mps2 ** 2
    if not (math.isfinite(schur) and schur > 0 and math.isfinite(s2)):
        return None
    return math.sqrt(s2 / schur) / v0_mps
