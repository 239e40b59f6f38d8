"""Ground the homogeneous model cannot explain: structure left in the residual, and a two-layer fit
(pure).

* Misfit. The residual of the final fit, averaged over depth bins, should be noise: each bin mean over
  its own standard error (sigma_eff / sqrt(samples)) is a z-score, and the sum of their squares follows
  chi2 with one degree of freedom a bin. Far above that, the trace has structure the model lacks.
* Two layers. The model's force at a depth depends only on the local depth, speed, deceleration and the
  compaction beta, so a layered ground is fitted as two data sets: the samples above a trial interface
  and those below (the points at the interface in neither), each with its own beta, density and
  strength law. The interface is searched over the whole penetration; two layers are reported when
  they lower chi2 by more than the Bayesian information criterion charges for the extra
  parameters (k ln n, in units of the residual variance), on the trace and on the trace less its
  spikes.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.beta_problem import (
    NO_COV,
    BetaFit,
    BetaProblem,
    added_mass_dvdt,
    coarse_layers,
)
from onboard.analysis.classify import softest_clay_pa
from onboard.analysis.contact_sd import contact_sd_m
from onboard.analysis.fitdata import FitData
from onboard.analysis.inversion import (
    COARSE_GRID,
    MIN_FIT_POINTS,
    InversionResult,
    StrengthLaw,
    coarse_best,
    invert,
)
from onboard.analysis.normal import NormalSums, RunSums
from onboard.physics.medium import AIR, Medium
from onboard.physics.params import Probe

FloatArray = NDArray[np.float64]

#: Depth bins of the misfit test, and the statistic per bin above which the residual has structure:
#: chi2 per degree of freedom at p ~ 1e-4 for 8 dof is ~3.7; the margin covers what an independent
#: sensor chain leaves (calibrated on validation/set's homogeneous traces).
MISFIT_BINS = 8
MISFIT_PER_BIN = 6.0
#: ... and the structure must also be large: its RMS over this share of the mean soil deceleration
#: (an independent sensor chain leaves a small systematic residual at high signal-to-noise).
MISFIT_SHARE = 0.02
#: Trial interfaces: this many depths over the penetration (each layer at least MIN_LAYER_POINTS
#: fit points), then halved steps around the best down to a sample's depth.
INTERFACE_TRIALS = 12
MIN_LAYER_POINTS = 16
#: Samples within this many sample intervals of the interface's time belong to neither layer: the
#: anti-alias filter smears the step over a few samples, and the contact's error moves it by one
#: or two.
GUARD_SAMPLES = 4
_LAWS = (StrengthLaw.FRICTIONAL, StrengthLaw.COHESIVE)  # a layer's laws


@dataclass(frozen=True, slots=True)
class Layer:
    """One layer of a two-layer fit: its depth range (m) and fitted soil (SI)."""

    top_m: float
    bottom_m: float
    law: StrengthLaw
    rho_f_kgm3: float
    rho0_kgm3: float
    beta: float
    sigma_c_pa: float
    phi_deg: float
    top_interval_m: tuple[float, float]  # 90 % range of the top (the interface); (0, 0) at the surface
    intervals: dict[str, tuple[float, float]]  # 90 % ranges of the soil's properties (as the report's)

    def as_dict(self) -> dict[str, Any]:
        return {"top_m": self.top_m, "bottom_m": self.bottom_m,
                "soil_class": "cohesive" if self.law is StrengthLaw.COHESIVE else "frictional",
                "rho_f_kgm3": self.rho_f_kgm3, "rho0_kgm3": self.rho0_kgm3, "beta": self.beta,
                "sigma_c_pa": self.sigma_c_pa, "phi_deg": self.phi_deg,
                "top_interval_m": list(self.top_interval_m),
                "intervals": {k: list(v) for k, v in self.intervals.items()}}


@dataclass(frozen=True, slots=True)
class TwoLayerFit:
    layers: tuple[Layer, Layer]
    interface_m: float
    delta_chi2_sigma2: float  # chi2 drop over the single layer, in units of the residual variance
    penalty_sigma2: float  # what the information criterion asks for the extra parameters
    #: how much deeper the top layer's fit put the contact (m, in the data's depth frame), and its
    #: 1 sd (m; None where the fit has none)
    contact_shift_m: float = 0.0
    contact_sd_m: float | None = None


def misfit_statistic(data: FitData, model_mps2: FloatArray, noise_mps2: float,
                     n_bins: int = MISFIT_BINS) -> tuple[float, float]:
    """(mean over depth bins of (bin-mean residual / its standard error)^2, RMS of the bin means in
    m/s^2). The first is about 1 where the model explains the trace and large where structure is left
    (a layer, a missing term); ``noise_mps2`` is the sensor noise per sample, inflated for its
    correlation (from the quiet segments, not from the residual, which would absorb the structure)."""
    if data.t_s.size < 2 * n_bins or not noise_mps2 > 0 or model_mps2.size != data.t_s.size:
        return math.nan, math.nan
    r = data.accel_mps2 - model_mps2
    w = data.weight
    edges = np.searchsorted(np.cumsum(w), np.linspace(0, float(np.sum(w)), n_bins + 1)[1:-1])
    stats, means = [], []
    for idx in np.split(np.arange(r.size), edges):
        if idx.size == 0:
            continue
        wb = float(np.sum(w[idx]))
        mean = float(np.sum(w[idx] * r[idx])) / wb
        stats.append(mean * mean * wb / (noise_mps2 * noise_mps2))
        means.append(mean)
    if not stats:
        return math.nan, math.nan
    return float(np.mean(stats)), float(np.sqrt(np.mean(np.square(means))))


def _subset(d: FitData, keep: NDArray[np.bool_]) -> FitData:
    return FitData(d.t_s[keep], d.depth_m[keep], d.v_mps[keep], d.accel_mps2[keep], d.weight[keep],
                   d.a_smooth_mps2[keep], d.fluid_mps2[keep] if d.fluid_mps2 is not None else None)


@dataclass(frozen=True, slots=True)
class _Side:
    """One layer's coarse fit at a trial interface: the law chosen and its fit."""

    law: StrengthLaw
    fit: BetaFit

    @property
    def chi2(self) -> float:
        return self.fit.chi2


def _best_law(d: FitData, probe: Probe, g: float, medium: Medium = AIR,
              sums: NormalSums | None = None) -> _Side | None:
    """The better of the two laws' coarse fits (rho0 free), or None if neither has a chi2; a
    cohesive fit weaker than the softest clay is a sand's (as for a homogeneous ground, classify).
    ``sums``: the normal sums of ``d``, made already."""
    if d.t_s.size < MIN_FIT_POINTS:
        return None
    prob = BetaProblem(d, probe, g, None, medium.overburden_offset_kgm3, sums=sums)
    fits = coarse_best(prob, _LAWS)
    fric, coh = fits[StrengthLaw.FRICTIONAL], fits[StrengthLaw.COHESIVE]
    if math.isfinite(fric.chi2) and float(coh.x[1]) < softest_clay_pa(medium):
        return _Side(StrengthLaw.FRICTIONAL, fric)
    ok = [_Side(law, f) for law, f in fits.items() if math.isfinite(f.chi2)]
    return min(ok, key=lambda s: s.chi2) if ok else None


def fit_two_layers(data: FitData, probe: Probe, gravity_mps2: float, rho0_kgm3: float | None,
                   single_chi2: float, noise2_mps2: float, medium: Medium = AIR,
                   check: tuple[FitData, float] | None = None) -> TwoLayerFit | None:
    """The best two-layer fit, or None when none explains the trace markedly better: by the BIC, in
    units of the sensor noise variance ``noise2_mps2`` (per sample, inflated for its correlation), and
    by halving chi2 at least (the unit is strict: small systematic misfits must not pass for layers).

    ``single_chi2`` is the homogeneous fit's chi2. ``check``: other data (the trace less its
    spikes) and their homogeneous chi2, on which the layers must win as well: a grain's pulse
    near the surface is explained by two layers too, but without the pulse no step is left. The
    interface is searched with coarse fits (a grid over the whole penetration, then halved steps
    around the best), and each layer then fitted in full; the top layer's intervals are kept."""
    z, t = data.depth_m, data.t_s
    if z.size < 2 * MIN_LAYER_POINTS + 2 or not noise2_mps2 > 0:
        return None
    dt = float(np.median(np.diff(t) / data.weight[1:]))  # the sensor's sample interval (s)
    scan = _Scan(data, probe, gravity_mps2, medium, dt)
    # the cone must have entered the lower layer whole: a layer the tip has only touched is not
    # the model's (its cone-entry stage, where beta shows, is missing)
    z_lo = float(z[MIN_LAYER_POINTS])
    z_hi = min(float(z[-MIN_LAYER_POINTS - 1]), float(z[-1]) - probe.cone_length_m)
    if not z_hi > z_lo:
        return None
    grid = np.linspace(z_lo, z_hi, INTERFACE_TRIALS)
    scan.at_all([float(zi) for zi in grid])
    best = scan.best()
    if best is None:
        return None
    step = float(grid[1] - grid[0])
    # halve the step around the best until it is a sample's depth (at the interface's speed)
    while True:
        zb = best[1]
        res = max(float(np.interp(zb, z, data.v_mps)) * dt, 1e-5)
        if step <= res:
            break
        step *= 0.5
        scan.at_all([zi for zi in (zb - step, zb + step) if z_lo <= zi <= z_hi])
        best = scan.best()
        assert best is not None
    zi = best[1]
    upper, lower = scan.masks(zi)
    if check is not None and not _wins_on(check, zi, scan, noise2_mps2):
        return None
    top = _subset(data, upper)
    fu = _final(top, best[2], probe, gravity_mps2, rho0_kgm3, medium, True)
    fl = _final(_subset(data, lower), best[3], probe, gravity_mps2, rho0_kgm3, medium, False)
    if not (math.isfinite(fu.chi2) and math.isfinite(fl.chi2)):
        return None
    chi2 = fu.chi2 + fl.chi2
    gain, penalty = _gain(data, single_chi2, chi2, noise2_mps2)
    if not _wins(gain, penalty, chi2, single_chi2):
        return None
    v_i = float(np.interp(zi, z, data.v_mps))
    top_iv = scan.interval(zi, max(step, v_i * scan.guard_s), _sigma2(fu, fl))
    # the lower layer's intervals are left out: without the cone's entry, its beta and density
    # rest on the trace's shape alone, which the sensor chain biases beyond them (on 24 layered
    # drops of the reference generator they held 13 of 24 truths, the top layer's 21 of 24)
    layers = (_layer(0.0, zi, fu, (0.0, 0.0), dict(fu.intervals)),
              _layer(zi, float(z[-1]), fl, top_iv, {}))
    sd = contact_sd_m(top, fu, probe, gravity_mps2, rho0_kgm3, medium.overburden_offset_kgm3)
    return TwoLayerFit(layers, zi, gain, penalty, fu.contact_shift_m, sd)


def shifted(two: TwoLayerFit, c_m: float) -> TwoLayerFit:
    """The layers' depths measured from a contact ``c_m`` deeper along the path (m)."""
    upper, lower = two.layers
    lo, hi = lower.top_interval_m
    return dataclasses.replace(two, interface_m=two.interface_m - c_m, layers=(
        dataclasses.replace(upper, bottom_m=upper.bottom_m - c_m),
        dataclasses.replace(lower, top_m=lower.top_m - c_m, bottom_m=lower.bottom_m - c_m,
                            top_interval_m=(lo - c_m, hi - c_m))))


def with_depth_error(two: TwoLayerFit, depth_m: float, depth_iv_m: tuple[float, float],
                     contact_half_m: float) -> TwoLayerFit:
    """The interface's range widened by the depth scale's own error there: the penetration depth's
    90 % half-width (m) less the contact's share ``contact_half_m``, pro rata to the depth, plus
    the contact's share whole (it moves every depth alike)."""
    half = 0.5 * (depth_iv_m[1] - depth_iv_m[0])
    if not (math.isfinite(half) and depth_m > 0):
        return two
    upper, lower = two.layers
    lo, hi = lower.top_interval_m
    extra = contact_half_m + max(half - contact_half_m, 0.0) * lower.top_m / depth_m
    return dataclasses.replace(two, layers=(upper, dataclasses.replace(
        lower, top_interval_m=(lo - extra, hi + extra))))


def _gain(data: FitData, single_chi2: float, chi2: float, noise2: float) -> tuple[float, float]:
    """(chi2 drop of two layers over one in units of the noise variance, what the BIC charges)."""
    n = max(float(np.sum(data.weight)), 2.0)
    # the second layer's beta, density and strength, and the interface
    return (single_chi2 - chi2) / noise2, 4.0 * math.log(n)


def _wins(gain: float, penalty: float, chi2: float, single_chi2: float) -> bool:
    """Do two layers (``chi2``, their ``gain`` and BIC ``penalty`` from :func:`_gain`) explain the
    data markedly better than one: past the penalty, and at most half the single chi2?"""
    return gain > penalty and chi2 <= 0.5 * single_chi2


def _wins_on(check: tuple[FitData, float], zi: float, scan: _Scan, noise2: float) -> bool:
    """Whether two layers split at ``zi`` beat one on the check data as well (coarse fits)."""
    other, single = check
    on_other = _Scan(other, scan.probe, scan.g, scan.medium, scan.dt_s)
    on_other.at(zi)
    best = on_other.best()
    return best is not None and _wins(*_gain(other, single, best[0], noise2), best[0], single)


def _run_of(keep: NDArray[np.bool_]) -> tuple[int, int] | None:
    """The rows ``keep`` as (start, stop) where they are a head or a tail of the data's rows."""
    n, k = keep.size, int(np.count_nonzero(keep))
    start = 0 if keep[0] else n - k
    ok = 0 < k and keep[start:start + k].all() and (start == 0 or start + k == n)
    return (start, start + k) if ok else None


def _side_of(got: tuple[FloatArray, NDArray[np.int64]], r: int) -> _Side | None:
    """Run ``r``'s layer from beta_problem.coarse_layers' rows (law, beta, chi2, rho_f, sigma_c,
    X); None where neither law's fit has a chi2."""
    row = got[0][r]
    if row[0] < 0:
        return None
    law = StrengthLaw.FRICTIONAL if row[0] == 0 else StrengthLaw.COHESIVE
    return _Side(law, BetaFit(float(row[1]), float(row[2]), row[3:6].copy(), NO_COV))


def _layer(top_m: float, bottom_m: float, f: InversionResult, top_iv: tuple[float, float],
           intervals: dict[str, tuple[float, float]]) -> Layer:
    return Layer(top_m, bottom_m, f.law, f.rho_f_kgm3, f.rho0_kgm3, f.beta, f.sigma_c_pa, f.phi_deg,
                 top_iv, intervals)


def _sigma2(fu: InversionResult, fl: InversionResult) -> float:
    """The two layers' residual variance, inflated for its correlation (m^2/s^4)."""
    return max(fu.sigma_eff_mps2, fl.sigma_eff_mps2) ** 2


def _final(d: FitData, coarse: _Side, probe: Probe, g: float, rho0: float | None,
           medium: Medium, top: bool) -> InversionResult:
    """A layer's full fit of the law its coarse fit chose, from that fit's beta; the contact is free
    in the top layer's only (the lower one's depths are the contact's)."""
    beta = coarse.fit.beta
    start = beta if rho0 is None and math.isfinite(beta) else None
    # the lower layer too gets the full search the intervals need (a quick fit settles near its
    # start: its phi erred 5.2 deg at the median on 11 drops, 1.4 with the search), but not the
    # profile beyond it: its intervals are not reported (fit_two_layers)
    return invert(d, probe, g, coarse.law, rho0, intervals=top, start_beta=start, medium=medium,
                  contact_free=top, full_search=True)


class _Scan:
    """Trial interfaces and their coarse two-layer chi2, remembered for the interval."""

    def __init__(self, data: FitData, probe: Probe, g: float, medium: Medium, dt_s: float
                 ) -> None:
        """``dt_s``: the sensor's sample interval (s)."""
        self.data, self.probe, self.g, self.medium, self.dt_s = data, probe, g, medium, dt_s
        self.guard_s = GUARD_SAMPLES * dt_s
        self.tried: dict[float, tuple[float, float, _Side, _Side]] = {}
        self._runs: RunSums | None = None  # made at the first trial

    def masks(self, zi: float) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """The samples of the upper and the lower layer: those within the guard of the interface's
        time (a block mean's half span added) belong to neither (the sensor's filter smears the
        step over a few samples)."""
        d = self.data
        t_i = float(np.interp(zi, d.depth_m, d.t_s))
        near = np.abs(d.t_s - t_i) < self.guard_s + 0.5 * d.weight * self.dt_s
        return (d.depth_m < zi) & ~near, (d.depth_m >= zi) & ~near

    def at(self, zi: float) -> None:
        """One trial interface, its layers fitted one by one (a single trial does not pay for the
        running sums: the check on the data less its spikes)."""
        self.at_all([zi], batched=False)

    def at_all(self, zis: list[float], batched: bool = True) -> None:
        """Each trial interface in turn: the coarse fits of its two layers and their chi2. With
        ``batched``, the layers of all of them in one compiled call where the kernels are built
        (from the data's running sums, made at the first); a layer it leaves, by
        :func:`_best_law`."""
        todo: list[tuple[float, NDArray[np.bool_], NDArray[np.bool_]]] = []
        for zi in zis:
            if zi in self.tried or any(zi == x[0] for x in todo):
                continue
            upper, lower = self.masks(zi)
            if upper.sum() >= MIN_LAYER_POINTS and lower.sum() >= MIN_LAYER_POINTS:
                todo.append((zi, upper, lower))
        runs = [_run_of(keep) for _, upper, lower in todo for keep in (upper, lower)]
        got = None
        if batched and todo and all(r is not None for r in runs):
            starts = np.array([r[0] for r in runs if r is not None], dtype=np.int64)
            stops = np.array([r[1] for r in runs if r is not None], dtype=np.int64)
            got = coarse_layers(self._run_table(), starts, stops, COARSE_GRID,
                                self.medium.overburden_offset_kgm3, softest_clay_pa(self.medium))
        for i, (zi, upper, lower) in enumerate(todo):
            fu = _side_of(got, 2 * i) if got is not None and got[1][2 * i] else self._side(upper)
            fl = _side_of(got, 2 * i + 1) if got is not None and got[1][2 * i + 1] else \
                self._side(lower)
            if fu is not None and fl is not None:
                self.tried[zi] = (fu.chi2 + fl.chi2, zi, fu, fl)

    def _side(self, keep: NDArray[np.bool_]) -> _Side | None:
        return _best_law(_subset(self.data, keep), self.probe, self.g, self.medium,
                         self._run_sums(keep))

    def _run_table(self) -> RunSums:
        if self._runs is None:
            d = self.data  # the added-mass term as a fresh BetaProblem of the layer takes it
            self._runs = RunSums(d.depth_m, d.v_mps,
                                 added_mass_dvdt(self.g, d.a_smooth_mps2, d.fluid_mps2), d.weight,
                                 d.accel_mps2, self.probe, self.g)
        return self._runs

    def _run_sums(self, keep: NDArray[np.bool_]) -> NormalSums | None:
        """The normal sums of the rows ``keep`` from the data's Psi where they are a head or a
        tail of its rows (a layer's always are), else None (the fit makes its own)."""
        run = _run_of(keep)
        return None if run is None else self._run_table().run(*run)[0]

    def best(self) -> tuple[float, float, _Side, _Side] | None:
        return min(self.tried.values(), key=lambda x: x[0]) if self.tried else None

    def interval(self, zi: float, half_m: float, sigma2: float) -> tuple[float, float]:
        """90 % range of the interface (m): the trials within 2.71 sigma^2 of the best chi2, each
        out to the fit points either side of it (the interface lies somewhere between them), and at
        least ``half_m`` either side of the best."""
        best = min(x[0] for x in self.tried.values())
        lo, hi = zi - half_m, zi + half_m
        z = self.data.depth_m
        for zt, x in self.tried.items():
            if x[0] - best <= 2.71 * sigma2:
                upper, lower = self.masks(zt)
                lo, hi = min(lo, float(z[upper][-1])), max(hi, float(z[lower][0]))
        return lo, hi
