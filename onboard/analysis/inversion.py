"""The fast inversion: variable projection over beta with a bounded linear solve inside (pure).

Once beta fixes the geometry, the soil's specific force is linear in x = (rho_f, sigma_c, rho0 tan phi):
a(t) = B(z, v, dv/dt; beta) x / Mp (onboard.physics.force.force_basis). For each trial beta the normal
equations of the weighted least-squares problem are built once and solved for every strength law (the
class decides which strength parameters are free); the 1-D profile chi2(beta) is then searched (grid,
then bounded Brent on log beta). No forward simulation runs inside the loop.

The added-mass term uses dv/dt = g - a. Measured, that a is noisy and correlates with the residual
(errors in variables, which biases beta up), so the term takes a smoothed a first and the model's own
acceleration once a fit exists.

Intervals (90 %): the profile over beta (delta chi2 <= 2.71 sigma_eff^2) joined with the linear
covariance of x at each beta in that range; sigma_eff^2 is the residual variance inflated by the
residuals' correlation time.

In water (``medium``) the strength law's overburden is effective, (rho0 - rho_w) g Z: the third
unknown is then (rho0 - rho_w) tan(phi), and phi and its bounds follow from it; in air rho_w is 0.
"""


from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from onboard.analysis.beta_problem import (
    BETA_MAX,
    BETA_MIN,
    BetaFit,
    BetaProblem,
    StrengthLaw,
)
from onboard.analysis.beta_profile import (
    interval_profile,
    profile_intervals,
    sigma_eff2,
    with_floor,
)
from onboard.analysis.fitdata import FitData
from onboard.analysis.kernels import Arrays
from onboard.physics.medium import AIR, Medium
from onboard.physics.params import Probe

__all__ = ["InversionResult", "StrengthLaw", "coarse_best", "coarse_fits", "invert", "quick_fits", "warm_up"]

FloatArray = NDArray[np.float64]

_GRID = np.geomspace(BETA_MIN, BETA_MAX, 8)  # the bracketing grid of a search without a start
_GRID.setflags(write=False)
COARSE_GRID = Arrays(_GRID)  # the grid as the compiled coarse fit takes it
MIN_FIT_POINTS = 12
CHI2_TOL = 0.005


@dataclass(frozen=True, slots=True)
class InversionResult:
    """Like scipy's OptimizeResult: ``success`` False carries a message, never an exception."""

    success: bool
    message: str
    law: StrengthLaw
    beta: float = math.nan
    rho_f_kgm3: float = math.nan
    rho0_kgm3: float = math.nan
    sigma_c_pa: float = math.nan
    phi_deg: float = math.nan
    intervals: dict[str, tuple[float, float]] = field(default_factory=dict)
    chi2: float = math.nan
    rms_mps2: float = math.nan
    sigma_eff_mps2: float = math.nan
    n_evals: int = 0
    model_accel_mps2: FloatArray = field(default_factory=lambda: np.zeros(0))
    profile: tuple[tuple[float, float], ...] = ()
    contact_shift_m: float = 0.0  # how much deeper than the onset fit the fit put the contact (m)


def _profile_search(prob: BetaProblem, laws: tuple[StrengthLaw, ...], grid: FloatArray
                    ) -> dict[StrengthLaw, list[BetaFit]]:
    out: dict[StrengthLaw, list[BetaFit]] = {law: [] for law in laws}
    for beta in grid:
        gh = prob.normal(float(beta))
        for law in laws:
            out[law].append(prob.solve(float(beta), law, gh, exact=False))
    return out


def _refine(prob: BetaProblem, law: StrengthLaw, lo_beta: float, hi_beta: float, xatol: float,
            keep: list[BetaFit], with_shift: bool = False) -> BetaFit:
    """Bounded Brent on log beta in [lo_beta, hi_beta]; widens the bracket while the optimum sits on
    its edge. Every fit evaluated is appended to ``keep``."""
    lo, hi = math.log(max(lo_beta, BETA_MIN)), math.log(min(hi_beta, BETA_MAX))
    best: BetaFit | None = None
    for _ in range(4):
        seen: list[BetaFit] = []

        def cost(lb: float, seen: list[BetaFit] = seen) -> float:
            beta = math.exp(lb)
            f = prob.fit_at(beta, law, with_shift)
            seen.append(f)
            return f.chi2

        minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
        keep.extend(seen)
        best = min(seen + ([best] if best else []), key=lambda f: f.chi2)
        lb = math.log(best.beta)
        width = hi - lo
        edge = min(2 * xatol, 0.05 * width)
        if lb - lo < edge and lo > math.log(BETA_MIN) + 1e-9:
            lo, hi = lo - width, lo + xatol
        elif hi - lb < edge and hi < math.log(BETA_MAX) - 1e-9:
            lo, hi = hi - xatol, hi + width
        else:
            break
        lo, hi = max(lo, math.log(BETA_MIN)), min(hi, math.log(BETA_MAX))
    assert best is not None
    return best


def coarse_fits(data: FitData, probe: Probe, gravity_mps2: float, laws: tuple[StrengthLaw, ...],
                medium: Medium = AIR) -> dict[StrengthLaw, InversionResult]:
    """Each law's fit (rho0 free) at the best point of the bracketing grid, or at its parabola's
    vertex where that is better: no contact shift, no errors-in-variables step, no search. Chi2s
    good enough to compare laws for a preliminary class, at a fraction of the quick fits' cost
    (the two-layer scan takes the same fits as BetaFits, coarse_best)."""
    if data.t_s.size < MIN_FIT_POINTS:
        return {law: InversionResult(False, f"too few samples in the penetration ({data.t_s.size})",
                                     law) for law in laws}
    prob = BetaProblem(data, probe, gravity_mps2, None, medium.overburden_offset_kgm3)
    bests = coarse_best(prob, laws)
    out: dict[StrengthLaw, InversionResult] = {}
    for law in laws:
        best = bests[law]
        s2, s2_eff, model = sigma_eff2(prob, best, len(law.columns) + 1)
        rho_f = float(best.x[0])
        rho0 = rho_f * (1 - best.beta)
        out[law] = InversionResult(
            success=True, message="coarse", law=law, beta=best.beta, rho_f_kgm3=rho_f,
            rho0_kgm3=rho0, sigma_c_pa=float(best.x[1]),
            phi_deg=_phi_deg(best, rho0, prob.rho_w),
            chi2=best.chi2, rms_mps2=math.sqrt(s2), sigma_eff_mps2=math.sqrt(s2_eff),
            n_evals=prob.n_evals, model_accel_mps2=model)
    return out


def coarse_best(prob: BetaProblem, laws: tuple[StrengthLaw, ...]) -> dict[StrengthLaw, BetaFit]:
    """Each law's coarse fit as a BetaFit (rho0 free): the bracketing grid's best point, or its
    parabola's vertex where that is better (compiled where the kernels are built)."""
    return prob.coarse(laws, COARSE_GRID) or _coarse_python(prob, laws)


def _coarse_python(prob: BetaProblem, laws: tuple[StrengthLaw, ...]) -> dict[StrengthLaw, BetaFit]:
    """BetaProblem.coarse's steps in Python: the grid's best fit per law, or its parabola's."""
    shared = _profile_search(prob, laws, _GRID)
    out = {}
    for law in laws:
        fits = shared[law]
        j = int(np.argmin([f.chi2 for f in fits]))
        out[law] = _grid_parabola(prob, law, _GRID, fits, j) or fits[j]
    return out


def quick_fits(data: FitData, probe: Probe, gravity_mps2: float, laws: tuple[StrengthLaw, ...],
               medium: Medium = AIR) -> dict[StrengthLaw, InversionResult]:
    """``invert(..., intervals=False)`` of each law (rho0 free), their bracketing grid sharing its
    normal equations: what comparing laws for the class needs, the same fits for less."""
    if data.t_s.size < MIN_FIT_POINTS:
        return {law: invert(data, probe, gravity_mps2, law, intervals=False, medium=medium)
                for law in laws}
    prob = BetaProblem(data, probe, gravity_mps2, None, medium.overburden_offset_kgm3)
    shared = _profile_search(prob, laws, _GRID)
    return {law: invert(data, probe, gravity_mps2, law, intervals=False, medium=medium,
                        grid_fits=shared[law]) for law in laws}


def invert(data: FitData, probe: Probe, gravity_mps2: float, law: StrengthLaw,
           rho0_kgm3: float | None = None, intervals: bool = True,
           start_beta: float | None = None, search_span: float | None = None,
           medium: Medium = AIR, grid_fits: list[BetaFit] | None = None,
           contact_free: bool = True, full_search: bool = False) -> InversionResult:
    """Fit beta, rho_f (or beta alone when rho0 is given), and the law's strength parameters.

    ``intervals=False`` skips the profile that the 90 % intervals need: the fit and its chi2 only
    (what comparing strength laws for the class needs), at about half the cost. ``start_beta``
    (a quick fit's beta for the same data and law) skips the bracketing grid. ``search_span`` (> 1)
    makes a quick fit search beta within start / span .. start x span (a bounded Brent) instead of
    settling near the start: what a changed constant needs, whose optimum may lie far off.
    ``medium`` water: the effective overburden (rho0 - rho_w) in the strength law. ``grid_fits``:
    the bracketing grid's fits, already made for these data (quick_fits). ``contact_free`` False
    keeps the data's depth origin (no contact shift): a lower layer's depths were set by the
    contact above it. ``full_search`` with ``intervals=False``: the search the intervals take,
    without the profile beyond it (the same fit, no intervals)."""
    if data.t_s.size < MIN_FIT_POINTS:
        return InversionResult(False, f"too few samples in the penetration ({data.t_s.size})", law)
    rho_w = medium.overburden_offset_kgm3
    prob = BetaProblem(data, probe, gravity_mps2, rho0_kgm3, rho_w, contact_free)
    keep: list[BetaFit] = []
    if start_beta is not None and BETA_MIN <= start_beta <= BETA_MAX:
        best = prob.fit_at(start_beta, law)
    else:
        fits = grid_fits if grid_fits is not None else _profile_search(prob, (law,), _GRID)[law]
        j = int(np.argmin([f.chi2 for f in fits]))
        best = _grid_vertex(prob, law, _GRID, fits, j)
    # errors in variables: the model's own acceleration in the added-mass term from now on
    prob.a_tilde = prob.consistent_accel(best.beta, best.x)
    # the contact, to first order in the depth offset, applied exactly to the data (twice: the
    # first-order step undershoots when the onset fit was far off)
    f4 = prob.fit_at(best.beta, law, with_shift=True)
    prob.shift_contact(f4.shift_m)
    f5 = prob.fit_at(best.beta, law, with_shift=True)
    prob.shift_contact(f5.shift_m)
    # the search proper, with the (residual) contact shift free at every beta (a quick fit, for
    # comparing laws, settles for a coarser tolerance)
    if intervals or full_search:
        best = _parabolic(prob, law, best.beta, 1e-3, keep)
    elif search_span is not None and search_span > 1.0:
        best = _refine(prob, law, best.beta / search_span, best.beta * search_span, 3e-3, keep,
                       with_shift=True)
    else:  # a quick fit (comparing laws): a parabola through three shifted fits is enough
        lb = math.log(best.beta)
        pts = [prob.fit_at(math.exp(lb + d), law, with_shift=True) for d in (-0.03, 0.0, 0.03)]
        keep.extend(pts)
        best = _vertex(prob, law, min(pts, key=lambda f: f.chi2), keep)
    prob.a_tilde = prob.consistent_accel(best.beta, best.x)
    shift_total = f4.shift_m + f5.shift_m + best.shift_m
    n_par = len(law.columns) + (1 if rho0_kgm3 is None else 0)
    best = prob.fit_at(best.beta, law, with_shift=True, with_cov=True)
    s2, s2_eff, model = sigma_eff2(prob, best, n_par)
    profile = interval_profile(prob, law, best, s2_eff, keep) if intervals else [best]
    ranges = with_floor(profile_intervals(profile, s2_eff, rho0_kgm3, rho_w), best, rho0_kgm3, rho_w) \
        if intervals else {}
    rho_f = float(best.x[0])
    rho0 = rho0_kgm3 if rho0_kgm3 is not None else rho_f * (1 - best.beta)
    phi = _phi_deg(best, rho0, rho_w)
    at_bound = []
    if not BETA_MIN * 1.02 < best.beta < BETA_MAX / 1.02:
        at_bound.append("beta at the edge of its range")
    msg = "; ".join(at_bound) or "converged"
    return InversionResult(
        success=not at_bound, message=msg, law=law, beta=best.beta, rho_f_kgm3=rho_f, rho0_kgm3=rho0,
        sigma_c_pa=float(best.x[1]), phi_deg=phi, intervals=ranges, chi2=best.chi2,
        rms_mps2=math.sqrt(s2), sigma_eff_mps2=math.sqrt(s2_eff), n_evals=prob.n_evals,
        model_accel_mps2=model, profile=tuple((f.beta, f.chi2) for f in profile),
        contact_shift_m=shift_total,
    )


def _parabolic(prob: BetaProblem, law: StrengthLaw, start_beta: float, xatol: float,
               keep: list[BetaFit], max_evals: int = 20) -> BetaFit:
    """The profile's minimum over beta (contact shift free), from three points around
    ``start_beta``, by successive parabolic interpolation in log beta: downhill steps (to the
    parabola's vertex, at most four spacings) until the minimum is bracketed, then the vertex of
    the parabola through the best point and its neighbours, until it moves less than ``xatol``.
    Near its minimum the profile is a smooth parabola, so this takes a handful of evaluations
    where a bounded Brent with the same tolerance takes about twenty; where it is not (a bound
    or the tie taking over), the bracket still shrinks on every step. At most ``max_evals``
    fits, every one appended to ``keep``."""
    lo, hi = math.log(BETA_MIN), math.log(BETA_MAX)
    seen: list[tuple[float, BetaFit]] = []

    def at(lb: float) -> None:
        lb = min(max(lb, lo), hi)
        if any(abs(lb - x) < 1e-9 for x, _ in seen):
            return
        beta = math.exp(lb)
        f = prob.fit_at(beta, law, with_shift=True)
        seen.append((lb, f))
        keep.append(f)

    d = 0.03
    lb0 = min(max(math.log(start_beta), lo + d), hi - d)
    for step in (-d, 0.0, d):
        at(lb0 + step)
    # a chi2 change this small moves the 90 % range's threshold (2.71 sigma^2) by under 1 %
    chi2_tol = CHI2_TOL * min(f.chi2 for _, f in seen) / max(prob.w.size - 4, 1)
    creeping = False
    while len(seen) < max_evals:
        seen.sort(key=lambda p: p[0])
        xs = [x for x, _ in seen]
        ys = [f.chi2 for _, f in seen]
        j = min(range(len(ys)), key=ys.__getitem__)
        n_before = len(seen)
        if j in (0, len(xs) - 1):  # not bracketed yet: downhill
            sign = -1.0 if j == 0 else 1.0
            if (sign < 0 and xs[j] <= lo + 1e-9) or (sign > 0 and xs[j] >= hi - 1e-9):
                break  # the minimum is on the edge of beta's range
            k = [0, 1, 2] if j == 0 else [j - 2, j - 1, j]
            spacing = abs(xs[k[1]] - xs[k[0]]) + abs(xs[k[2]] - xs[k[1]])
            step = 1.6 * spacing
            v = _vertex_of([xs[i] for i in k], [ys[i] for i in k])
            if v is not None and sign * (v - xs[j]) > 0:
                step = min(max(sign * (v - xs[j]), 0.5 * spacing), 4.0 * spacing)
            at(xs[j] + sign * step)
        else:
            x3, y3 = xs[j - 1:j + 2], ys[j - 1:j + 2]
            if x3[2] - x3[0] < 2.0 * xatol:
                break
            v = _vertex_of(x3, y3)
            wide = x3[0] if x3[1] - x3[0] > x3[2] - x3[1] else x3[2]
            if v is None or not x3[0] < v < x3[2] or (
                    abs(v - x3[1]) < 0.1 * abs(wide - x3[1]) and abs(wide - x3[1]) > 8 * xatol
                    and creeping):
                # no parabola, or it keeps creeping up on the best point from one side: a golden
                # step into the wider side shrinks the bracket instead (as Brent's method does)
                v = x3[1] + 0.382 * (wide - x3[1])
                creeping = False
            else:
                gain = y3[1] - _parabola_at(x3, y3, v)
                if abs(v - x3[1]) < xatol or gain < chi2_tol:
                    if abs(v - x3[1]) > 0.05 * xatol:
                        at(v)  # the vertex itself: the 90 % range is measured from the minimum
                    break
                creeping = abs(v - x3[1]) < 0.1 * abs(wide - x3[1])
            # never next to a bracket end: the parabola would not shrink the bracket
            v = min(max(v, x3[0] + 0.5 * xatol), x3[2] - 0.5 * xatol)
            at(v)
        if len(seen) == n_before:
            break
    return min((f for _, f in seen), key=lambda f: f.chi2)


def _parabola_at(x: list[float], y: list[float], v: float) -> float:
    """The parabola through three points (x, y), at v."""
    (x0, x1, x2), (y0, y1, y2) = x, y
    d01, d12 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
    return y0 + d01 * (v - x0) + (d12 - d01) / (x2 - x0) * (v - x0) * (v - x1)


def _vertex_of(x: list[float], y: list[float]) -> float | None:
    """The vertex of the parabola through three points, None if it opens downwards or is flat."""
    (x0, x1, x2), (y0, y1, y2) = x, y
    d01, d12 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
    a = (d12 - d01) / (x2 - x0)
    if not a > 0:
        return None
    return 0.5 * (x0 + x1) - d01 / (2.0 * a)


def warm_up() -> None:
    """Run the search once on a small made-up data set, so that the first impact's analysis does
    not pay for what a first run costs (the modules' first calls, numpy's and the kernels' setup)."""
    n = 40
    t = np.linspace(0.0, 0.04, n)
    v = np.linspace(8.0, 0.5, n)
    z = np.cumsum(v) * (t[1] - t[0])
    a = np.full(n, 150.0)
    data = FitData(t, z, v, a, np.ones(n), a.copy())
    probe = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)
    invert(data, probe, 9.81, StrengthLaw.FRICTIONAL)
    invert(data, probe, 9.81, StrengthLaw.COHESIVE, rho0_kgm3=1600.0)


def _phi_deg(fit: BetaFit, rho0_kgm3: float, rho_w_kgm3: float) -> float:
    """phi (deg) from the fit's X = (rho0 - rho_w) tan(phi); NaN without an effective overburden."""
    r_eff = rho0_kgm3 - rho_w_kgm3
    return math.degrees(math.atan(float(fit.x[2]) / r_eff)) if r_eff > 0 else math.nan


def _grid_parabola(prob: BetaProblem, law: StrengthLaw, grid: FloatArray, fits: list[BetaFit],
                   j: int) -> BetaFit | None:
    """The fit at the vertex of the parabola through the best grid point and its neighbours, if
    it is better than the grid point; None otherwise (and with rho0 given: the valley is too sharp
    for the coarse grid)."""
    if 0 < j < grid.size - 1 and prob.rho0 is None:
        x = [math.log(float(b)) for b in grid[j - 1:j + 2]]
        v = _vertex_of(x, [f.chi2 for f in fits[j - 1:j + 2]])
        if v is not None:
            lb = min(max(v, x[0]), x[2])
            f = prob.fit_at(math.exp(lb), law)
            if f.chi2 < fits[j].chi2:
                return f
    return None


def _grid_vertex(prob: BetaProblem, law: StrengthLaw, grid: FloatArray, fits: list[BetaFit], j: int
                 ) -> BetaFit:
    """The grid's parabola vertex where it is better, else a bounded Brent over the best point's
    bracket (a bracket-wide Brent first would cost ten evaluations that the next search repeats)."""
    return _grid_parabola(prob, law, grid, fits, j) or _refine(
        prob, law, grid[max(j - 1, 0)], grid[min(j + 1, grid.size - 1)], 0.08, [])


def _vertex(prob: BetaProblem, law: StrengthLaw, best: BetaFit, keep: list[BetaFit]) -> BetaFit:
    """One more evaluation at the vertex of the parabola through the three lowest points: Brent's
    tolerance is coarser than a sharp profile, whose 90 % range is measured from the minimum."""
    pts = sorted(keep, key=lambda f: f.chi2)[:3]
    if len(pts) < 3:
        return best
    pts = sorted(pts, key=lambda f: f.beta)
    x = [math.log(f.beta) for f in pts]
    if not x[0] < x[1] < x[2]:
        return best
    lb = _vertex_of(x, [f.chi2 for f in pts])
    if lb is None or not x[0] - 1e-9 <= lb <= x[2] + 1e-9:
        return best
    f = prob.fit_at(math.exp(lb), law, with_shift=True)
    keep.append(f)
    return f if f.chi2 < best.chi2 else best
