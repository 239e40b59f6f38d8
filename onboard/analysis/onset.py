"""The contact time from a fit of the force onset (pure).

At cone entry the soil force grows as a polynomial in the time since contact tau = t - t_c: the fit
a = alpha tau^2 + gamma tau^3 (+ delta tau^4) is linear once t_c is fixed, so the onset is a 1-D search
over t_c of the least-squares cost. The cost is evaluated for a whole grid of trial contacts at once
(the normal equations of every trial stacked; compiled C in onboard.analysis.kernels, numpy here
without it), and the search zooms in by grids.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.kernels import Arrays, onset_costs

FloatArray = NDArray[np.float64]
Cost = Callable[[FloatArray], FloatArray]

#: The coarse scan's points (the cost is not unimodal far from the onset), then each zoom's.
COARSE_POINTS, ZOOM_POINTS = 41, 11
#: Zooms, each narrowing the bracket fivefold, then the vertex of a parabola through the last
#: grid's best three: a 2 ms window resolved to well under a nanosecond.
ZOOMS = 3


def _tau_powers(tt: FloatArray, tcs: FloatArray, scale: float, powers: tuple[int, ...]
                ) -> FloatArray:
    """(trials, samples, len(powers)): (max(t - t_c, 0) / scale)^p for every trial contact."""
    tau = np.clip(tt[None, :] - tcs[:, None], 0.0, None) / scale
    return np.stack([tau**p for p in powers], axis=2)


def _residual_cost(basis: FloatArray, coef: FloatArray, yy: FloatArray) -> FloatArray:
    r = yy[None, :] - np.einsum("mnk,mk->mn", basis, coef)
    out: FloatArray = np.einsum("mn,mn->m", r, r)
    return out


def free_costs(tt: FloatArray, yy: FloatArray, scale: float) -> Cost:
    """The cost of the free fit (alpha, gamma, delta any sign) for each trial contact."""

    compiled = Arrays(tt, yy)

    def cost(tcs: FloatArray) -> FloatArray:
        fast = onset_costs(compiled, scale, tcs, free_fit=True)
        if fast is not None and bool(np.isfinite(fast).all()):
            return fast
        basis = _tau_powers(tt, tcs, scale, (2, 3, 4))
        gram = np.einsum("mni,mnj->mij", basis, basis)
        rhs = np.einsum("mni,n->mi", basis, yy)
        try:
            coef = np.linalg.solve(gram, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:  # a trial past every sample: least squares row by row
            coef = np.array([np.linalg.lstsq(b, yy, rcond=None)[0] for b in basis])
        return _residual_cost(basis, coef, yy)

    return cost


def signed_costs(tt: FloatArray, yy: FloatArray, scale: float) -> Cost:
    """The cost of the non-negative fit (alpha, gamma >= 0, no quartic) for each trial contact: the
    two-column NNLS optimum is the unconstrained one where that is feasible, else the better of the
    two single columns (each clipped at zero)."""

    compiled = Arrays(tt, yy)

    def cost(tcs: FloatArray) -> FloatArray:
        fast = onset_costs(compiled, scale, tcs, free_fit=False)
        if fast is not None:
            return fast
        basis = _tau_powers(tt, tcs, scale, (2, 3))
        g = np.einsum("mni,mnj->mij", basis, basis)
        r = np.einsum("mni,n->mi", basis, yy)
        det = g[:, 0, 0] * g[:, 1, 1] - g[:, 0, 1] * g[:, 1, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            both = np.stack([(g[:, 1, 1] * r[:, 0] - g[:, 0, 1] * r[:, 1]) / det,
                             (g[:, 0, 0] * r[:, 1] - g[:, 1, 0] * r[:, 0]) / det], axis=1)
            one = np.stack([np.maximum(r[:, 0] / g[:, 0, 0], 0.0), np.zeros(tcs.size)], axis=1)
            two = np.stack([np.zeros(tcs.size), np.maximum(r[:, 1] / g[:, 1, 1], 0.0)], axis=1)
        options = []
        for coef, allowed in ((both, (both >= 0.0).all(axis=1) & np.isfinite(both).all(axis=1)),
                              (np.nan_to_num(one), np.ones(tcs.size, dtype=bool)),
                              (np.nan_to_num(two), np.ones(tcs.size, dtype=bool))):
            c = np.where(allowed[:, None], coef, 0.0)
            options.append(np.where(allowed, _residual_cost(basis, c, yy), np.inf))
        out: FloatArray = np.min(np.stack(options), axis=0)
        return out

    return cost


def search(cost: Cost, t_lo: float, t_hi: float) -> tuple[float, float]:
    """The trial contact in [t_lo, t_hi] of least cost, and that cost: a coarse grid, then zooms
    around its best point."""
    grid = np.linspace(t_lo, t_hi, COARSE_POINTS)
    costs = cost(grid)
    j = int(np.argmin(costs))
    best_t, best_c = float(grid[j]), float(costs[j])
    step = float(grid[1] - grid[0]) if grid.size > 1 else 0.0
    for _ in range(ZOOMS):
        if step <= 0.0:
            break
        lo, hi = max(best_t - step, t_lo), min(best_t + step, t_hi)
        grid = np.linspace(lo, hi, ZOOM_POINTS)
        costs = cost(grid)
        j = int(np.argmin(costs))
        if costs[j] <= best_c:
            best_t, best_c = float(grid[j]), float(costs[j])
        step = float(grid[1] - grid[0])
    if grid.size >= 3 and 0 < j < grid.size - 1:
        # the cost is a parabola this close to its minimum
        c0, c1, c2 = (float(v) for v in costs[j - 1:j + 2])
        den = c0 - 2.0 * c1 + c2
        if den > 0:
            tv = float(grid[j]) + 0.5 * step * (c0 - c2) / den
            cv = float(cost(np.array([tv]))[0])
            if cv <= best_c:
                best_t, best_c = tv, cv
    return best_t, best_c


def fit_onset(t: FloatArray, a: FloatArray, level: float, t_lo: float, t_hi: float,
              t_end: float, noise: float, keep: NDArray[np.bool_] | None = None
              ) -> tuple[float, float, float]:
    """Contact time from a fit of the force onset on samples t in [t_lo, t_end]; t_c within
    [t_lo, t_hi]. Returns (t_c, RMS of the fit residual, 1 sd of t_c for white noise ``noise``
    per sample, from the cost's curvature: delta cost = noise^2 at one sd).

    Two fits of the cone-entry force a = alpha tau^2 + gamma tau^3 (+ delta tau^4) are made: free
    coefficients (sharp when the onset stands well above the noise, but it drifts early at low
    speed, where a shifted onset can hide in the free terms) and non-negative ones without the
    quartic (robust at low speed, but the anti-alias filter's symmetric smear of the onset pulls it
    early at high speed). Both fail early, never late, so the later of the two is kept. ``keep``
    (over t) leaves samples out of the fit: grain spikes (robust_onset)."""
    m = (t >= t_lo) & (t <= t_end)
    if keep is not None:
        m &= keep
    tt, yy = t[m], a[m] - level
    scale = max(float(tt[-1] - t_lo), 1e-6) if tt.size else 1.0
    best_t, best_cost, best_fn = t_lo, math.inf, signed_costs(tt, yy, scale)
    for cost in (free_costs(tt, yy, scale), signed_costs(tt, yy, scale)):
        t_c, c = search(cost, t_lo, t_hi)
        if t_c > best_t or not math.isfinite(best_cost):
            best_t, best_cost, best_fn = t_c, c, cost
    dt = float(np.median(np.diff(tt))) if tt.size > 2 else 1e-4
    h = 0.5 * dt
    c_plus, c_minus = (float(v) for v in best_fn(np.array([best_t + h, best_t - h])))
    curv = (c_plus + c_minus - 2.0 * best_cost) / (h * h)
    # band-limited noise: neighbouring samples are not independent (about 2 per correlation length)
    sd = math.sqrt(2.0 * 2.0 * noise * noise / curv) if curv > 0 else t_hi - t_lo
    return best_t, math.sqrt(best_cost / max(tt.size, 1)), min(sd, t_hi - t_lo)


#: A sample this many noise sd above the smooth onset is a grain's, not the matrix's.
SPIKE_SD = 4.0
#: The smooth onset holds where its residual RMS stays within this many noise sd, and at least this
#: share of the samples after the contact is left to fit.
HOLDS_SD = 6.0
MIN_KEPT = 0.5
#: ... or, in a window long enough to hold several pulses, this many samples and this share.
MIN_KEPT_SAMPLES, MIN_KEPT_MANY = 16, 0.3


def robust_onset(t: FloatArray, a: FloatArray, level: float, t_lo: float, t_hi: float,
                 t_end: float, noise: float, need_rise: bool = True
                 ) -> tuple[float, float, float] | None:
    """The onset fit with grain spikes left out: samples standing more than SPIKE_SD noise sd
    above the smooth fit (and their neighbours, a pulse's width) are dropped and the fit made
    again, up to three times. None if the smooth onset still does not hold (RMS over HOLDS_SD sd,
    or, with ``need_rise``, less than MIN_KEPT of the rise left: grains right at entry, where no
    smooth onset is seen). A contact on the window's start ``t_lo`` is the search's bound: the
    search is made again from as far again before it, and where it stays on that bound too, None
    (the spikes' gaps left only noise, which a vanishing polynomial fits from any start). A
    contact on the window's other bound ``t_hi`` (the trigger) is no onset seen either: None."""
    fit, pinned = _robust_onset(t, a, level, t_lo, t_hi, t_end, noise, need_rise)
    if pinned and t.size and t_lo > float(t[0]):
        # the contact may lie before the window (an onset guess late on a slow, noisy rise)
        fit, pinned = _robust_onset(t, a, level, max(t_lo - (t_hi - t_lo), float(t[0])), t_hi,
                                    t_end, noise, need_rise)
    return None if pinned else fit


def _robust_onset(t: FloatArray, a: FloatArray, level: float, t_lo: float, t_hi: float,
                  t_end: float, noise: float, need_rise: bool
                  ) -> tuple[tuple[float, float, float] | None, bool]:
    """:func:`robust_onset` on one window: the fit (None where it does not hold) and whether its
    contact lies on the window's start."""
    keep = np.ones(t.size, dtype=bool)
    fit = fit_onset(t, a, level, t_lo, t_hi, t_end, noise)
    for _ in range(3):
        m = (t >= t_lo) & (t <= t_end) & keep
        tau = np.clip(t[m] - fit[0], 0.0, None)
        basis = np.column_stack([tau**2, tau**3, tau**4])
        coef, *_ = np.linalg.lstsq(basis, a[m] - level, rcond=None)
        high = np.zeros(t.size, dtype=bool)
        high[np.flatnonzero(m)] = (a[m] - level - basis @ coef) > SPIKE_SD * noise
        # a fit that holds goes on only past a pulse (two samples in a row standing out): the
        # free quartic can bend to one and put the contact late
        if not high.any() or (fit[1] <= HOLDS_SD * noise and not bool((high[1:] & high[:-1]).any())):
            break
        # a pulse's neighbours go too (a grain's force spreads over the anti-alias filter)
        keep &= ~(high | np.roll(high, 1) | np.roll(high, -1) | np.roll(high, 2) | np.roll(high, -2))
        fit = fit_onset(t, a, level, t_lo, t_hi, t_end, noise, keep)
    after = (t >= fit[0]) & (t <= t_end)
    # most of the rise must be left to fit: where the spikes were most of it, no onset is seen
    # (or, in a window long enough to hold several pulses, enough of it between them)
    n_kept = float(np.count_nonzero(after & keep))
    kept = n_kept / max(float(np.count_nonzero(after)), 1.0)
    enough = kept >= MIN_KEPT or (n_kept >= MIN_KEPT_SAMPLES and kept >= MIN_KEPT_MANY)
    pinned = fit[0] <= t_lo + 1e-9 * max(t_end - t_lo, 0.0)
    if fit[0] >= t_hi - 1e-9 * max(t_end - t_lo, 0.0):
        # on the trigger: the rise before it went with a grain's neighbours (validation/cases
        # 777019-097: 0.39 ms late, its sd 0.1 ms), and no onset is seen
        return None, pinned
    # and what is left must rise: where the spikes took every sample that stood clear of the
    # noise, any contact fits the rest (a gravel's first grain at entry, 2 ms early)
    rest = a[after & keep] - level
    rises = rest.size > 0 and float(rest.max()) > SPIKE_SD * noise
    holds = fit[1] <= HOLDS_SD * noise and (enough or not need_rise) and rises
    return (fit if holds else None), pinned
