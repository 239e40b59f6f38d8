"""The accelerometer's gain read off the penetration itself (pure).

A gain off by a factor k scales the measured specific force, and the speed and depth integrated
from it, by k. The soil's laws alone do not tell such a trace from a denser or stronger soil, but
the probe's geometry does: the cone is buried, and the shaft starts to rub, at a depth known in
metres (the cone's length). A trace whose depths are stretched by k puts that change (k - 1) cone
lengths too deep, which the fit can only follow by moving the contact: a slow clay's gain 1.4 %
off moved its contact 1.15 tolerances late. So the chi2 of the data divided by trial gains, the
contact free in each fit, is least near the gain that undoes the error. Three quick fits (five
where the vertex lies beyond them) give that profile's vertex and curvature, and the curvature,
with the residual variance (inflated by the residuals' correlation) as the noise, the reading's
sd. The reading is combined with the gain in use (as stated, or as the quiet segments calibrated
it) by their variances. Used by onboard.analysis.pipeline, which measures the kinematics again
with the combined gain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from onboard.analysis.fitdata import FitData
from onboard.analysis.inversion import InversionResult, invert
from onboard.analysis.quiet_gain import combined_gain
from onboard.analysis.refits import CONSTANT_SEARCH_SPAN
from onboard.physics.medium import AIR, Medium
from onboard.physics.params import Probe

#: The profile's step in the gain (relative): the documented default sd of a stated gain.
GAIN_STEP = 0.01
#: The reading is no better than this (relative, 1 sd): the cone's own shape (a blunt or worn
#: tip), the onset's sampling and the anti-alias filter's smoothing of the cone's burial.
TRACE_GAIN_FLOOR = 0.005


@dataclass(frozen=True, slots=True)
class TraceGain:
    """What the penetration reads of the gain, relative to the one in use (the data divided by
    it), and that combined with the prior: all dimensionless, 1 sd."""

    reading: float
    reading_sd: float
    gain: float
    sd: float


def trace_gain(data: FitData, fit: InversionResult, probe: Probe, gravity_mps2: float,
               prior_sd: float, medium: Medium = AIR) -> TraceGain | None:
    """The gain the penetration reads (``fit``: a fit of ``data`` with rho0 free, its law and
    beta the profile's; the profile's fits leave rho0 free too, so that knowing it does not move
    the speed), combined with the one in use, known to ``prior_sd`` (relative, 1 sd).
    None where nothing is read: no prior uncertainty, a failed or flat profile, a vertex beyond
    the profile's points (two more towards it once) or GAIN_OUTLIER_SD sd of the prior (the
    model does not explain the trace)."""
    if not (prior_sd > 0 and fit.success and math.isfinite(fit.beta)):
        return None
    h = GAIN_STEP
    chi2: dict[int, tuple[float, float]] = {}  # steps -> (chi2, measurement's units; s2_eff)

    def at(i: int) -> tuple[float, float] | None:
        if i not in chi2:
            d = i * h
            # the data of a measurement whose gain was off by 1 + d: divided by it. Each fit
            # searches beta afresh (a bounded Brent about the start): a fit that settles near its
            # start reads the start's misfit as the gain's
            f = invert(data.scaled(1.0 / (1.0 + d)) if i else data, probe, gravity_mps2, fit.law,
                       None, intervals=False, start_beta=fit.beta,
                       search_span=CONSTANT_SEARCH_SPAN, medium=medium)
            if not (f.success and math.isfinite(f.chi2)):
                return None
            # chi2 of the rescaled data is in their own units: back to the measurement's (x k^2)
            chi2[i] = (f.chi2 * (1.0 + d) ** 2, f.sigma_eff_mps2 ** 2)
        return chi2[i]

    if any(at(j) is None for j in (-1, 0, 1)):
        return None
    vertex, curv = _vertex(chi2, h)
    if curv > 0 and abs(vertex) > h:
        # the vertex lies beyond the points: a parabola is not the profile that far (a chi2
        # rising faster on one side), so two more points are taken towards it, and the parabola
        # is fitted to all five
        side = 1 if vertex > 0 else -1
        if at(2 * side) is None or at(3 * side) is None:
            return None
        vertex, curv = _vertex(chi2, h)
    if not curv > 0 or not min(chi2) * h <= vertex <= max(chi2) * h:
        return None
    centre = min(chi2, key=lambda i: abs(i * h - vertex))
    s2_eff = chi2[centre][1]
    reading_var = 2.0 * s2_eff / curv + TRACE_GAIN_FLOOR**2
    got = combined_gain(vertex, reading_var, prior_sd)
    if got is None:
        return None
    return TraceGain(1.0 + vertex, math.sqrt(reading_var), *got)


def _vertex(chi2: dict[int, tuple[float, float]], h: float) -> tuple[float, float]:
    """The vertex (relative gain) and curvature (d2 chi2 / d gain^2) of the least-squares
    parabola through the profile's points (``chi2``: step index -> chi2, s2_eff; ``h`` the
    step); the curvature is not positive where the points hold no minimum."""
    d = np.array(sorted(chi2), dtype=np.float64) * h
    y = np.array([chi2[i][0] for i in sorted(chi2)])
    c2, c1, _ = np.polyfit(d, y, 2)
    curv = 2.0 * float(c2)
    return (-float(c1) / curv if curv > 0 else math.nan), curv
