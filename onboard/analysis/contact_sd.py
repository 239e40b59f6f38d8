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
from onboard.analysis.uncertainty import Z90
from onboard.physics.params import Probe


def contact_sd_s(data: FitData, fit: InversionResult, cfg: AnalysisConfig, m: MeasuredImpact,
                 onset: MeasuredImpact, dt_s: float) -> float:
    """1 sd (s) of the contact the fit found on ``data`` (measured as ``m``): the fit's own
    (fitted_contact_sd_s), at most the onset fit's sd (``onset``, the first measurement)
    stretched to reach the fitted contact: where the fit barely pins the contact (a grain's mask
    over the cone's shoulder) the onset still places it. The onset's alone if the fit has none."""
    t_fit = m.contact_moved_s(fit.contact_shift_m)
    cap = math.hypot(onset.contact_sd_s, t_fit - onset.t_contact_s)
    own = fitted_contact_sd_s(data, fit, cfg, m.impact_velocity_mps, dt_s)
    return cap if own is None else min(own, cap)


def reaching_sd_s(sd_s: float, t_s: float, other_t_s: float) -> float:
    """A contact's 1 sd (s) at ``t_s`` widened so that its 90 % range reaches another estimate of
    the same contact at ``other_t_s``: where two estimates disagree beyond their sds, the model
    behind one of them errs, and which one the trace alone does not tell."""
    return math.hypot(sd_s, abs(t_s - other_t_s) / Z90)


def fitted_contact_sd_s(data: FitData, fit: InversionResult, cfg: AnalysisConfig,
                        v0_mps: float, dt_s: float) -> float | None:
    """1 sd (s) of the contact ``fit`` found on ``data`` (:func:`contact_sd_m` over the impact
    velocity); None where it has none."""
    if not (v0_mps > 0 and dt_s > 0):
        return None
    sd = contact_sd_m(data, fit, cfg.probe, cfg.gravity_mps2, cfg.rho0_kgm3,
                      cfg.medium.overburden_offset_kgm3)
    return None if sd is None else sd / v0_mps


def contact_sd_m(data: FitData, fit: InversionResult, probe: Probe, gravity_mps2: float,
                 rho0_kgm3: float | None, rho_w_kgm3: float) -> float | None:
    """1 sd (m) of the contact's depth offset that ``fit`` found on ``data``: an offset c enters
    the model as -c dB/dz x, so the fit's chi2 has curvature 2 S in c with the soil's free linear
    parameters solved again (S the Schur complement of the normal equations' [B | dB/dz x]
    block at the fit's beta), and sd = sqrt(s2 / S) (s2 the fit's effective noise variance).
    None where the fit has no model or S is not positive."""
    if not (fit.success and math.isfinite(fit.beta)):
        return None
    if fit.model_accel_mps2.size != data.t_s.size:
        return None
    prob = BetaProblem(data, probe, gravity_mps2, rho0_kgm3, rho_w_kgm3)
    prob.a_tilde = fit.model_accel_mps2  # the added-mass term as the fit had it
    phi = fit.phi_deg if math.isfinite(fit.phi_deg) else 0.0
    x = np.array([fit.rho_f_kgm3, fit.sigma_c_pa,
                  (fit.rho0_kgm3 - rho_w_kgm3) * math.tan(math.radians(phi))])
    g6 = prob.normal(fit.beta, with_shift=True).g6
    free = [c for c in fit.law.columns if not (c == 0 and rho0_kgm3 is not None)]
    h_cc = float(x @ g6[3:, 3:] @ x)
    h_xc = -(g6[:3, 3:] @ x)[free]
    try:
        schur = h_cc - float(h_xc @ np.linalg.solve(g6[np.ix_(free, free)], h_xc))
    except np.linalg.LinAlgError:
        return None
    s2 = fit.sigma_eff_mps2 ** 2
    if not (math.isfinite(schur) and schur > 0 and math.isfinite(s2)):
        return None
    return math.sqrt(s2 / schur)
