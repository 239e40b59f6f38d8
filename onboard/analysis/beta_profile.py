"""The 90 % intervals of the inversion (pure): the profile over beta (delta chi2 <= 2.71
sigma_eff^2) joined with the linear covariance of x at each beta in that range, sigma_eff^2 the
residual variance inflated by the residuals' correlation time; then the systematic floors.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.beta_problem import BETA_MAX, BETA_MIN, BetaFit, BetaProblem, StrengthLaw

FloatArray = NDArray[np.float64]

Z90_1D = 1.6449  # two-sided 90 % normal quantile
#: Systematic floor of the 90 % intervals: what the processing chain (anti-alias filter, quantisation,
#: contact fit, integration) leaves even at high signal-to-noise, measured on a calibration set of
#: synthetic impacts (seed 777 of tests/accuracy_set.py) apart from the accuracy test's own set.
FLOOR_BETA_REL = 0.003  # rho0 free
#: ... and, rho0 unknown, the model error along the rho0/beta valley that independent traces show
#: (the other sensor chain and grain model of validation/): a relative sd of beta, rho_f and rho0
#: added in quadrature. Calibrated on the even-numbered traces of validation/set (beta coverage
#: 0.70 -> 0.88), checked on the odd ones (0.72 -> 0.79).
MODEL_SD_BETA_REL = 0.05
FLOOR_BETA_REL_RHO0 = 0.0008  # rho0 given
FLOOR_SIGMA_C_REL, FLOOR_SIGMA_C_PA = 0.0005, 5.0
FLOOR_PHI_DEG = 0.01
#: The same model error for the other properties, where a probe file states its constants exact
#: (what the default 20 % on mu and K0 had hidden): relative sd of beta and rho_f with rho0 given,
#: of sigma_c (rho0 unknown, given), and sd of phi (deg). Calibrated on the even-numbered traces of
#: validation/set with the constants stated exact (coverage beta 58 -> 95 %, rho_f 58 -> 100 %,
#: sigma_c 64 -> 88 % / 80 -> 100 %, phi 71 -> 89 % / 89 -> 97 %), checked on the odd ones
#: (67 -> 88 %, 67 -> 97 %, 70 -> 95 % / 70 -> 95 %, 78 -> 88 % / 92 -> 95 %).
MODEL_SD_BETA_REL_RHO0, MODEL_SD_RHO_F_REL_RHO0 = 0.005, 0.001
MODEL_SD_SIGMA_C_REL, MODEL_SD_SIGMA_C_REL_RHO0 = 0.04, 0.015
MODEL_SD_PHI_DEG = 0.75
DCHI2_90 = 2.7055  # 90 % quantile of chi2 with 1 degree of freedom


def sigma_eff2(prob: BetaProblem, best: BetaFit, n_params: int) -> tuple[float, float, FloatArray]:
    """Residual variance per raw sample, inflated by the correlation time; and the model."""
    model = prob.model(best.beta, best.x)
    r = prob.y - model
    # a block mean of k samples has variance sigma^2/k and weight k: each fit point contributes
    # sigma^2 to chi2, so the degrees of freedom count fit points, not raw samples
    dof = max(prob.w.size - n_params - 1, 1.0)
    s2 = float(r @ (prob.w * r)) / dof
    zr = r * np.sqrt(prob.w)
    zr = zr - zr.mean()
    den = float(zr @ zr)
    tau = 1.0
    if den > 0:
        for lag in range(1, min(60, zr.size // 4)):
            rho = float(zr[:-lag] @ zr[lag:]) / den
            if rho <= 0:
                break
            tau += 2 * rho
    return s2, s2 * tau, model


def with_floor(iv: dict[str, tuple[float, float]], best: BetaFit, rho0_given: float | None,
                rho_w: float = 0.0) -> dict[str, tuple[float, float]]:
    """Widen each interval to at least the systematic floor around the estimate."""
    out = dict(iv)

    def join(name: str, lo: float, hi: float) -> None:
        a, b = out.get(name, (lo, hi))
        out[name] = (max(min(a, lo), 0.0), max(b, hi))

    f_b = FLOOR_BETA_REL if rho0_given is None else FLOOR_BETA_REL_RHO0
    b_lo, b_hi = best.beta * (1 - f_b), best.beta * (1 + f_b)
    join("beta", b_lo, b_hi)
    rho_f = float(best.x[0])
    if rho0_given is not None:
        join("rho_f_kgm3", rho0_given / (1 - b_lo), rho0_given / (1 - b_hi))
        _model_error(out, "beta", best.beta, MODEL_SD_BETA_REL_RHO0 * best.beta)
        _model_error(out, "rho_f_kgm3", rho_f, MODEL_SD_RHO_F_REL_RHO0 * rho_f)
    else:  # along the valley rho_f and rho0 move with beta
        join("rho_f_kgm3", rho_f * (1 - FLOOR_BETA_REL), rho_f * (1 + FLOOR_BETA_REL))
        r0 = rho_f * (1 - best.beta)
        join("rho0_kgm3", r0 * (1 - FLOOR_BETA_REL), r0 * (1 + FLOOR_BETA_REL))
        for name, c in (("beta", best.beta), ("rho_f_kgm3", rho_f), ("rho0_kgm3", r0)):
            _model_error(out, name, c, MODEL_SD_BETA_REL * c)
    sig = float(best.x[1])
    d_sig = FLOOR_SIGMA_C_REL * sig + FLOOR_SIGMA_C_PA
    join("sigma_c_pa", sig - d_sig, sig + d_sig)
    _model_error(out, "sigma_c_pa", sig, sig * (MODEL_SD_SIGMA_C_REL if rho0_given is None
                                                else MODEL_SD_SIGMA_C_REL_RHO0))
    r0 = (rho0_given if rho0_given is not None else rho_f * (1 - best.beta)) - rho_w
    if r0 > 0:
        phi = math.degrees(math.atan(float(best.x[2]) / r0))
        join("phi_deg", phi - FLOOR_PHI_DEG, phi + FLOOR_PHI_DEG)
        _model_error(out, "phi_deg", phi, MODEL_SD_PHI_DEG)
    return out


def _model_error(out: dict[str, tuple[float, float]], name: str, c: float, sd: float) -> None:
    """Widen ``out[name]`` about ``c`` by Z90_1D x ``sd`` on each side, in quadrature (not below 0)."""
    lo, hi = out[name]
    h = Z90_1D * sd
    out[name] = (max(c - math.hypot(max(c - lo, 0.0), h), 0.0), c + math.hypot(max(hi - c, 0.0), h))


def interval_profile(prob: BetaProblem, law: StrengthLaw, best: BetaFit, s2_eff: float,
                      searched: list[BetaFit]) -> list[BetaFit]:
    """Fits (contact shift free) on both sides of the optimum until the profile leaves the 90 %
    range; the first point outside is kept for interpolation. The first step on each side is where
    a parabola through the search's own evaluations puts the crossing."""
    centre = best  # solved with the final added-mass acceleration, like every step below
    thr = centre.chi2 + DCHI2_90 * s2_eff
    lb0 = math.log(best.beta)
    near = sorted(searched, key=lambda f: abs(math.log(f.beta) - lb0))[:5]
    step = 0.02
    if len(near) >= 3:
        x = np.array([math.log(f.beta) - lb0 for f in near])
        y = np.array([f.chi2 for f in near])
        if np.ptp(x) > 0:
            curv = float(np.polyfit(x, y, 2)[0])
            if curv > 0:
                # a third of the way to the predicted crossing, then doubling: the parabola
                # is a guide, the profile itself decides
                step = min(max(math.sqrt(DCHI2_90 * s2_eff / curv) / 3.0, 0.002), 0.2)
    pts = [centre]
    for direction in (-1.0, 1.0):
        d = step
        for _ in range(9):
            beta = math.exp(lb0 + direction * d)
            if not BETA_MIN <= beta <= BETA_MAX:
                break
            f = prob.fit_at(beta, law, with_shift=True, with_cov=True)
            pts.append(f)
            if f.chi2 > thr:
                break
            d *= 2.0
    return sorted(pts, key=lambda f: f.beta)


def profile_intervals(profile: list[BetaFit], s2_eff: float, rho0_given: float | None, rho_w: float = 0.0
               ) -> dict[str, tuple[float, float]]:
    """Join, over the betas inside the profile range, each parameter's +-1.645 sd linear interval;
    the range's ends are interpolated (in log beta) to where the profile crosses the threshold."""
    centre = min(profile, key=lambda f: f.chi2)
    thr = centre.chi2 + DCHI2_90 * s2_eff
    inside: list[BetaFit] = [f for f in profile if f.chi2 <= thr] or [centre]
    for f1, f2 in zip(profile, profile[1:], strict=False):
        if (f1.chi2 <= thr) != (f2.chi2 <= thr):
            a_in, a_out = (f1, f2) if f1.chi2 <= thr else (f2, f1)
            # near the optimum chi2 is a parabola in log beta: interpolate its square root
            c0 = centre.chi2
            r_in, r_out = (math.sqrt(max(a.chi2 - c0, 0.0)) for a in (a_in, a_out))
            w = (math.sqrt(thr - c0) - r_in) / (r_out - r_in) if r_out > r_in else 1.0
            lb = math.log(a_in.beta) + w * (math.log(a_out.beta) - math.log(a_in.beta))
            x = a_in.x + w * (a_out.x - a_in.x)
            inside.append(BetaFit(math.exp(lb), thr, x, a_in.cov_unit, a_in.shift_m))
    # each parameter: its spread of point values over the profile range (what beta's uncertainty
    # does to it), combined in quadrature with its linear +-1.645 sd at the optimum
    def values(f: BetaFit) -> dict[str, tuple[float, float]]:
        sd = np.sqrt(np.clip(np.diag(f.cov_unit) * s2_eff, 0, None))
        rho_f, sig, xx = (float(v) for v in f.x)
        if rho0_given is None:
            r0, r0_sd = rho_f * (1 - f.beta), float(sd[0]) * (1 - f.beta)
        else:
            r0, r0_sd = rho0_given, 0.0
        out = {"beta": (f.beta, 0.0), "rho_f_kgm3": (rho_f, float(sd[0])),
               "sigma_c_pa": (sig, float(sd[1])), "rho0_kgm3": (r0, r0_sd)}
        r_eff = r0 - rho_w  # the overburden's density (effective in water)
        if r_eff > 0:  # phi = atan(X / rho0): first-order propagation of both
            tphi = xx / r_eff
            dphi = math.sqrt((sd[2] / r_eff) ** 2 + (tphi * r0_sd / r_eff) ** 2) / (1 + tphi * tphi)
            out["phi_deg"] = (math.degrees(math.atan(tphi)), math.degrees(dphi))
        return out

    at_best = values(centre)
    spread = [values(f) for f in inside]
    result: dict[str, tuple[float, float]] = {}
    for name, (c, sd_c) in at_best.items():
        pts = [v[name][0] for v in spread if name in v] + [c]
        h = Z90_1D * sd_c
        lo = c - math.hypot(c - min(pts), h)
        hi = c + math.hypot(max(pts) - c, h)
        result[name] = (max(lo, 0.0), min(hi, 90.0) if name == "phi_deg" else hi)
    return result
