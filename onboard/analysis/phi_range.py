"""A sand's friction angle within the angles sands take (pure): the trace fixes K0 tan(phi) only,
so with K0 known to 20 % (lognormal, 1 sd) tan(phi) is known to as much, 5 deg either way, and a
K0 given low reads a 42 deg sand as 48. Sands' drained friction angles run from 27-30 deg (loose,
rounded grains) to 40-45 (dense, angular; Das, Principles of Geotechnical Engineering): that range
(AnalysisConfig.phi_range_deg) bounds phi and its 90 % interval where the data leave phi there."""

from __future__ import annotations

import dataclasses
import math

from onboard.analysis.inversion import StrengthLaw
from onboard.analysis.layers import Layer, TwoLayerFit
from onboard.analysis.uncertainty import Z90
from onboard.report import SoilClass, SoilReport


def within_range(phi_deg: float, interval: tuple[float, float] | None,
                 phi_range_deg: tuple[float, float], k0_rel: float
                 ) -> tuple[float, tuple[float, float] | None] | None:
    """(phi, its interval) within ``phi_range_deg`` (deg), or None where they stand as they are.

    Where K0's spread (tan(phi) x exp(+-Z90 ``k0_rel``): the least the interval can be, since a
    fit on its own bound of phi moves nothing when K0 is refitted) or the interval reaches into
    the range, the range bounds phi and its interval. Where both lie wholly outside, the data
    outweigh the prior (K0 stated exact, say): None."""
    lo, hi = phi_range_deg
    if not math.isfinite(phi_deg):
        return None
    t, k = math.tan(math.radians(min(max(phi_deg, 0.0), 89.9))), Z90 * k0_rel
    span = (math.degrees(math.atan(t * math.exp(-k))), math.degrees(math.atan(t * math.exp(k))))
    if interval is not None:
        span = (min(span[0], interval[0]), max(span[1], interval[1]))
    if span[1] < lo or span[0] > hi:
        return None
    if lo <= phi_deg <= hi:
        cut = None if interval is None else (max(interval[0], lo), min(interval[1], hi))
        return phi_deg, cut
    clipped = min(max(phi_deg, lo), hi)
    if interval is None:
        return clipped, None
    return clipped, (min(max(span[0], lo), clipped), max(min(span[1], hi), clipped))


def phi_in_range(report: SoilReport, phi_range_deg: tuple[float, float], k0_rel: float
                 ) -> SoilReport:
    """The report with a frictional soil's phi and its interval :func:`within_range`; other
    classes' reports as they are (a gravel with sand reaches 48 deg)."""
    phi, iv = report.phi_deg, report.intervals.get("phi_deg")
    if report.soil_class is not SoilClass.FRICTIONAL or phi is None:
        return report
    out = within_range(phi, (iv[0], iv[1]) if iv is not None else None, phi_range_deg, k0_rel)
    if out is None:
        return report
    intervals = dict(report.intervals)
    if out[1] is not None:
        intervals["phi_deg"] = list(out[1])
    return dataclasses.replace(report, phi_deg=out[0], intervals=intervals)


def layers_in_range(two: TwoLayerFit, phi_range_deg: tuple[float, float], k0_rel: float
                    ) -> TwoLayerFit:
    """The two-layer fit with each frictional layer's phi and its interval :func:`within_range`."""

    def one(layer: Layer) -> Layer:
        if layer.law is not StrengthLaw.FRICTIONAL:
            return layer
        out = within_range(layer.phi_deg, layer.intervals.get("phi_deg"), phi_range_deg, k0_rel)
        if out is None:
            return layer
        intervals = dict(layer.intervals)
        if out[1] is not None:
            intervals["phi_deg"] = out[1]
        return dataclasses.replace(layer, phi_deg=out[0], intervals=intervals)

    return dataclasses.replace(two, layers=(one(two.layers[0]), one(two.layers[1])))
