"""The linear part of the inversion (pure): at a trial beta, the normal equations of the weighted
least-squares problem (from beta-independent sums, onboard.analysis.normal) and their bounded solve
for the soil's linear parameters x = (rho_f, sigma_c, rho0 tan phi), the contact shift free or not.

In water the strength law's overburden is effective, (rho0 - rho_w) g Z: the third unknown is then
(rho0 - rho_w) tan(phi), and phi and its bounds follow from it; in air rho_w is 0.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.fitdata import FitData
from onboard.analysis.kernel_steps import (
    OFF_FACES,
    ON_A_FACE,
    CoarseLayouts,
    coarse_layouts,
    exact_step,
)
from onboard.analysis.kernels import (
    INSIDE,
    NOT_DEFINITE,
    PROJECTED,
    Arrays,
    layout_arrays,
    linear_step,
)
from onboard.analysis.linsolve import Face, LinearSolution, Tie, solve_bounded
from onboard.analysis.normal import NormalSums, RunSums, model_at
from onboard.physics.geometry import Constants
from onboard.physics.params import Probe
from onboard.units import RHO_SOLID_KGM3, RHO_WATER_KGM3

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: rho_f / rho_s stays near or below random close packing (paper §4); a margin above 0.64.
RHO_F_MAX_FRACTION = 0.72
RHO_F_MIN_FRACTION = 0.2
PHI_MAX_DEG = 50.0
TAN_PHI_MAX = math.tan(math.radians(PHI_MAX_DEG))
SIGMA_C_MAX_PA = 5e6
BETA_MIN, BETA_MAX = 0.003, 0.6
#: The fit may move the contact by up to this depth (the onset fit is good to a few um of depth at
#: speed, ~0.2 mm at 3 m/s); the shift enters to first order, then exactly.
SHIFT_MAX_M = 0.0015


class StrengthLaw(StrEnum):
    FRICTIONAL = "frictional"  # sigma_c = 0, phi free
    COHESIVE = "cohesive"  # phi = 0 (undrained), sigma_c free
    COHESIVE_FRICTIONAL = "cohesive_frictional"  # both free

    @property
    def columns(self) -> tuple[int, ...]:
        return {"frictional": (0, 2), "cohesive": (0, 1), "cohesive_frictional": (0, 1, 2)}[self.value]


@dataclass(frozen=True, slots=True)
class BetaFit:
    beta: float
    chi2: float
    x: FloatArray  # rho_f, sigma_c, rho0 tan(phi)
    cov_unit: FloatArray  # covariance of x per unit noise variance (3x3)
    shift_m: float = 0.0  # depth offset of the contact found by the fit (m)


@dataclass(frozen=True, slots=True)
class NormalAtBeta:
    """Normal equations at one beta: B^T W B and B^T W y (``g6``, ``h6``) of [B | dB/dz]; the
    contact shift is free in the solve if ``with_shift``."""

    g6: FloatArray
    h6: FloatArray
    with_shift: bool
    addr: int = 0  # where the compiled kernels hold g6 (h6 after it), 0 if not known

    @property
    def g(self) -> FloatArray:
        return self.g6[:3, :3]

    @property
    def h(self) -> FloatArray:
        return self.h6[:3]


class BetaProblem:
    """Normal equations per beta for one data set, shared by every strength law."""

    def __init__(self, data: FitData, probe: Probe, gravity_mps2: float, rho0_kgm3: float | None,
                 rho_w_kgm3: float = 0.0, contact_free: bool = True,
                 sums: NormalSums | None = None):
        self.data, self.probe, self.g, self.rho0 = data, probe, gravity_mps2, rho0_kgm3
        # False: the depth origin is fixed (a lower layer's data, whose depths the contact set)
        self.contact_free = contact_free
        self.rho_w = rho_w_kgm3  # taken off rho0 in the overburden (water); 0 in air
        self.w = data.weight
        self.y = data.accel_mps2
        self.yy = float(self.y @ (self.w * self.y))
        self._a_tilde = data.a_smooth_mps2
        # for the current data and a_tilde; ``sums``: made already for these data (RunSums)
        self._sums: NormalSums | None = sums
        self.n_evals = 0
        self._layouts: dict[tuple[StrengthLaw, bool], tuple[list[int], FloatArray, FloatArray]] = {}
        self._faces: dict[tuple[StrengthLaw, bool], Face] = {}  # last constrained optimum, by layout
        self._arrays: dict[tuple[StrengthLaw, bool], tuple[Arrays, int, int]] = {}

    def model(self, beta: float, x: FloatArray) -> FloatArray:
        """The model's specific force B(beta) x at every fit point (m/s^2), from the normal sums
        of the current data (what ``basis(beta) @ x`` gives, without building B)."""
        self.n_evals += 1
        return self._current_sums().model(Constants.of(self.probe, beta), x)

    def _current_sums(self) -> NormalSums:
        if self._sums is None:
            d = self.data
            self._sums = NormalSums(d.depth_m, d.v_mps, self._dvdt(), self.w, self.y,
                                    self.probe, self.g)  # fmt: skip
        return self._sums

    def _dvdt(self) -> FloatArray:
        return added_mass_dvdt(self.g, self._a_tilde, self.data.fluid_mps2)

    @property
    def a_tilde(self) -> FloatArray:
        """The specific force (m/s^2) the added-mass term uses, dv/dt = g - a_tilde."""
        return self._a_tilde

    @a_tilde.setter
    def a_tilde(self, value: FloatArray) -> None:
        self._a_tilde = value
        self._sums = None

    def consistent_accel(self, beta: float, x: FloatArray) -> FloatArray:
        """The specific force (m/s^2) the soil ``x`` at ``beta`` gives when the added-mass term
        takes its own dv/dt: a = A + B dv/dt with dv/dt = g - a (less the water's share) solved
        for a, a = (A + B dv/dt(a = 0)) / (1 + B), from the model at dv/dt = 0 and 1. Feeding the
        model back as a_tilde instead multiplies the noise it holds by B (the added mass over the
        probe's: 2.6 in validation/cases/5151-058's loose sand) at every pass; this carries none."""
        d, k = self.data, Constants.of(self.probe, beta)
        self.n_evals += 2
        zero = np.zeros_like(d.depth_m)
        a0 = model_at(d.depth_m, d.v_mps, zero, self.probe, self.g, k, x)
        b = model_at(d.depth_m, d.v_mps, zero + 1.0, self.probe, self.g, k, x) - a0
        dvdt0 = self.g if d.fluid_mps2 is None else self.g - d.fluid_mps2  # at a = 0
        out: FloatArray = (a0 + b * dvdt0) / (1.0 + b)
        return out

    def shift_contact(self, c_m: float) -> None:
        """Move the contact c_m deeper along the measured path (the data's depth origin)."""
        d = self.data
        self.data = dataclasses.replace(d, depth_m=d.depth_m - c_m)
        self._sums = None

    def normal(self, beta: float, with_shift: bool = False) -> NormalAtBeta:
        """Normal equations at beta; with the depth derivative of the basis for the contact shift."""
        self.n_evals += 1
        g6, h6, addr = self._current_sums().normal_at(beta)
        return NormalAtBeta(g6, h6, with_shift and self.contact_free, addr)

    def fit_at(self, beta: float, law: StrengthLaw, with_shift: bool = False,
               with_cov: bool = False) -> BetaFit:
        """``solve(beta, law, normal(beta, with_shift), with_cov=with_cov)`` (exact): a search's
        trial beta, in one compiled call where the kernels are built and the solve needs no more
        than the step (it is inside, or the face solver settles it); else those two calls."""
        shift = with_shift and self.contact_free
        idx_arr, n0, tj, rho_f, ratio, offset = self._step_inputs(beta, law, shift)
        key = (law, shift)
        got = self._current_sums().trial(beta, self.yy, rho_f, idx_arr, n0, tj, ratio, offset,
                                         with_cov, None if with_cov else self._faces.get(key))
        if got is None:
            return self.solve(beta, law, self.normal(beta, with_shift), with_cov=with_cov)
        self.n_evals += 1
        if with_cov and got.status in (INSIDE, PROJECTED):
            return _linear_fit(beta, got.x4, got.chi2, got.cov)
        if not with_cov and got.status in (INSIDE, ON_A_FACE, OFF_FACES):
            return self._exact_fit(beta, key, got.x4, got.chi2, got.face)
        # a bound met or a singular system: the Python path's steps, on these normal equations
        return self.solve(beta, law, NormalAtBeta(got.g6, got.h6, shift, got.addr), with_cov=with_cov)

    def solve(self, beta: float, law: StrengthLaw, nrm: NormalAtBeta, exact: bool = True,
              with_cov: bool = False) -> BetaFit:
        """Linear solve at beta. If the normal equations carry dB/dz, solve once more with the contact
        shift c as a fourth unknown (model B x - c dB/dz x, the first-order effect of a depth offset c,
        bounded by SHIFT_MAX_M).

        The usual case, the unconstrained minimum inside the bounds, is solved compiled
        (onboard.analysis.kernels); a bound or the tie goes to the exact face solver."""
        shift = nrm.with_shift
        idx4 = self._layout(law, shift)[0]
        idx_arr, n0, tj, rho_f, ratio, offset = self._step_inputs(beta, law, shift)
        if exact and not with_cov:
            fast = exact_step(nrm.g6, nrm.h6, self.yy, rho_f, idx_arr, n0, tj, ratio, offset,
                              self._faces.get((law, shift)), nrm.addr)
            if fast is not None and fast.status in (INSIDE, ON_A_FACE, OFF_FACES):
                return self._exact_fit(beta, (law, shift), fast.x4, fast.chi2, fast.face)
        step = linear_step(nrm.g6, nrm.h6, self.yy, rho_f, idx_arr, n0, tj, ratio, offset, exact,
                           with_cov, nrm.addr)
        if step.status == INSIDE or step.status == PROJECTED:
            return _linear_fit(beta, step.x4, step.chi2, step.cov if with_cov else NO_COV)
        g, h, yy = step.g, step.h, step.yy
        if step.status == NOT_DEFINITE:  # the unshifted system is singular: its bounded solution
            x0 = self._bounded(beta, law, False, g[:n0, :n0], h[:n0], yy, exact, False, rho_f).x
            gu = nrm.g6[:3, 3:] @ x0
            hl = nrm.h6 - rho_f * nrm.g6[:, 0]
            g[:n0, n0] = g[n0, :n0] = -gu[idx4[:n0]]
            g[n0, n0] = float(x0 @ nrm.g6[3:, 3:] @ x0)
            h[n0] = -float(hl[3:] @ x0)
        return self._bounded(beta, law, shift, g, h, yy, exact, with_cov, rho_f)

    def _exact_fit(self, beta: float, key: tuple[StrengthLaw, bool], x4: FloatArray, chi2: float,
                   face: Face | None) -> BetaFit:
        """The fit a compiled exact step found (x4 = rho_f, sigma_c, X, shift), the face it ended
        on remembered for the layout ``key``'s next solve."""
        if face is not None:
            self._faces[key] = face
        return _linear_fit(beta, x4, chi2, NO_COV)

    def _step_inputs(self, beta: float, law: StrengthLaw, shift: bool
                     ) -> tuple[Arrays, int, int, float, float, float]:
        """What a step kernel takes at ``beta`` for the layout (``law``, ``shift``): its arrays,
        the law's unknowns and the tie's index (:meth:`_layout_arrays`), rho_f where rho0 is
        given (0 where free), and the tie's ratio and offset (:meth:`_tie`)."""
        idx_arr, n0, tj = self._layout_arrays(law, shift)
        rho_f = self.rho0 / (1.0 - beta) if self.rho0 is not None else 0.0
        return (idx_arr, n0, tj, rho_f, *self._tie(beta))

    def coarse(self, laws: tuple[StrengthLaw, ...], grid: Arrays) -> dict[StrengthLaw, BetaFit] | None:
        """Each law's best fit on the beta ``grid`` (Arrays of the betas), or at the vertex of the
        parabola through the best grid point and its neighbours where that is better: what
        :meth:`solve` at each grid beta (not exact) and at the vertex (exact) find, in one compiled
        call (rho0 free, no shift). None where the kernels are not built or leave a solve to the
        Python path: the caller then takes those steps itself."""
        if self.rho0 is not None or len(laws) > 2:
            return None
        got = self._current_sums().coarse(self.yy, grid, _coarse_packed(laws, self.rho_w),
                                          TAN_PHI_MAX, -TAN_PHI_MAX * self.rho_w)
        if got is None:
            return None
        rows, made = got
        self.n_evals += made
        return {law: BetaFit(float(r[0]), float(r[1]), r[2:5].copy(), NO_COV)
                for law, r in zip(laws, rows, strict=True)}

    def _bounded(self, beta: float, law: StrengthLaw, shift: bool, g: FloatArray, h: FloatArray,
                 yy: float, exact: bool, with_cov: bool, rho_f: float = 0.0) -> BetaFit:
        """min yy - 2 x.h + x.G.x over the layout's unknowns within their bounds and the tie."""
        idx, lo, hi = self._layout(law, shift)
        _, _, tj = self._layout_arrays(law, shift)
        ratio, offset = self._tie(beta)
        ties = (Tie(j=tj, i=0, ratio=ratio, offset=offset),) if tj >= 0 else ()
        key = (law, shift)
        # the face the last solve of this layout ended on is the likeliest at a nearby beta
        sol = solve_bounded(g, h, yy, lo, hi, ties, exact, self._faces.get(key))
        if sol.face is not None:
            self._faces[key] = sol.face
        x = np.zeros(4)
        x[0] = rho_f
        x[idx] = sol.x
        cov = _cov_full(sol, idx)[:3, :3].copy() if with_cov else NO_COV
        return _linear_fit(beta, x, sol.chi2, cov)

    def _tie(self, beta: float) -> tuple[float, float]:
        """(ratio, offset) of phi's bound as a tie, X <= ratio rho_f + offset, at beta (X =
        (rho0 - rho_w) tan phi and rho0 = rho_f (1 - beta))."""
        return TAN_PHI_MAX * (1 - beta), -TAN_PHI_MAX * self.rho_w

    def _layout_arrays(self, law: StrengthLaw, shift: bool) -> tuple[Arrays, int, int]:
        """The layout's unknowns and bounds for the kernel, how many unknowns are the law's (not
        the shift), and where X = rho0 tan(phi) is among them if the tie bounds it (rho0 free),
        else -1."""
        key = (law, shift)
        if key not in self._arrays:
            idx, lo, hi = self._layout(law, shift)
            n0 = len(idx) - (1 if shift else 0)
            tj = idx.index(2) if self.rho0 is None and 2 in idx else -1
            self._arrays[key] = (layout_arrays(np.array(idx, dtype=np.int64), lo, hi), n0, tj)
        return self._arrays[key]

    def _layout(self, law: StrengthLaw, shift: bool) -> tuple[list[int], FloatArray, FloatArray]:
        """Unknowns (indices into rho_f, sigma_c, X, c) and their bounds, cached per law."""
        key = (law, shift)
        if key not in self._layouts:
            self._layouts[key] = _layout_of(law, shift, self.rho0, self.rho_w)
        return self._layouts[key]


def _layout_of(law: StrengthLaw, shift: bool, rho0: float | None, rho_w: float
               ) -> tuple[list[int], FloatArray, FloatArray]:
    """BetaProblem's unknowns of ``law`` (the contact ``shift`` too, or not) and their bounds."""
    cols = list(law.columns) + ([3] if shift else [])
    bound = {0: rho_f_bounds(rho_w, law), 1: (0.0, SIGMA_C_MAX_PA), 3: (-SHIFT_MAX_M, SHIFT_MAX_M),
             2: (0.0, math.inf) if rho0 is None else (0.0, max(rho0 - rho_w, 0.0) * TAN_PHI_MAX)}
    idx = cols if rho0 is None else cols[1:]
    return idx, np.array([bound[c][0] for c in idx]), np.array([bound[c][1] for c in idx])


@functools.lru_cache(maxsize=16)
def _coarse_packed(laws: tuple[StrengthLaw, ...], rho_w: float) -> CoarseLayouts:
    """The laws' layouts (rho0 free, no shift) as kernel_steps.coarse_fit takes them, made once."""
    rows = []
    for law in laws:
        idx, lo, hi = _layout_of(law, False, None, rho_w)
        rows.append((np.array(idx, dtype=np.int64), lo, hi, idx.index(2) if 2 in idx else -1))
    return coarse_layouts(rows)


def coarse_layers(runs: RunSums, starts: IntArray, stops: IntArray, grid: Arrays,
                  rho_w_kgm3: float, softest_pa: float) -> tuple[FloatArray, IntArray] | None:
    """RunSums.coarse_runs with a coarse fit's layouts of the two laws (frictional, cohesive; rho0
    free): each run's fit and the law its layer takes (layers._best_law), or None."""
    laws = (StrengthLaw.FRICTIONAL, StrengthLaw.COHESIVE)
    return runs.coarse_runs(starts, stops, grid, _coarse_packed(laws, rho_w_kgm3), TAN_PHI_MAX,
                            -TAN_PHI_MAX * rho_w_kgm3, softest_pa)


def added_mass_dvdt(g: float, a_tilde_mps2: FloatArray, fluid_mps2: FloatArray | None
                    ) -> FloatArray:
    """The probe's dv/dt for the added-mass term (m/s^2): g - a_tilde, less the water's share."""
    out: FloatArray = g - a_tilde_mps2 if fluid_mps2 is None else g - a_tilde_mps2 - fluid_mps2
    return out


def rho_f_bounds(rho_w: float, law: StrengthLaw | None = None) -> tuple[float, float]:
    """rho_f's range (kg/m^3): solid fractions 0.2-0.72 of dry grains; under water (rho_w > 0) a
    saturated soil's, from just above the water to 0.72 grains + 0.28 pore water. A soil with
    cohesion (the cohesive ``law``, or the mixed soil's, whose matrix may be a clay) holds water
    in its pores in air too: up to 0.72 grains + 0.28 water."""
    if rho_w > 0:
        return rho_w, RHO_F_MAX_FRACTION * RHO_SOLID_KGM3 + (1.0 - RHO_F_MAX_FRACTION) * rho_w
    top = RHO_F_MAX_FRACTION * RHO_SOLID_KGM3
    if law in (StrengthLaw.COHESIVE, StrengthLaw.COHESIVE_FRICTIONAL):
        # half the accepted clays compact past the dry packing (a rho0 of 1956 and a beta of 0.1
        # make 2171): capped there, their rho_f erred 9.3 % at the median, the others' 3.6 %;
        # a mixed soil's clay matrix as much (two fresh draws' 19 past 1915: 4 of 19 ranges held
        # them at the dry packing's cap)
        top += (1.0 - RHO_F_MAX_FRACTION) * RHO_WATER_KGM3
    return RHO_F_MIN_FRACTION * RHO_SOLID_KGM3, top


NO_COV = np.full((3, 3), np.nan)  # read-only placeholder where no covariance was asked for
NO_COV.setflags(write=False)


def _linear_fit(beta: float, x4: FloatArray, chi2: float, cov: FloatArray) -> BetaFit:
    """The fit a linear solve found at ``beta``: x4 = (rho_f, sigma_c, X, shift), chi2 (not below
    0: rounding) and the covariance of the first three (NO_COV where none was asked for)."""
    return BetaFit(beta, max(chi2, 0.0), x4[:3].copy(), cov, float(x4[3]))


def _cov_full(sol: LinearSolution, idx: list[int]) -> FloatArray:
    cov = np.zeros((4, 4))
    if sol.transform.shape[1]:
        try:
            inv = np.linalg.inv(sol.reduced_hessian)
        except np.linalg.LinAlgError:
            inv = np.linalg.pinv(sol.reduced_hessian)
        sub = sol.transform @ inv @ sol.transform.T
        cov[np.ix_(idx, idx)] = sub
    return cov
