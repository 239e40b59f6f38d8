"""The linear part of the inversion (pure): at a trial beta, the normal equations of the weighted
least-squares problem (from beta-independent sums, onboard.analysis.normal) and their bounded solve
for the soil's linear parameters x = (rho_f, sigma_c, rho0 tan phi), the contact shift free or not.

In water the strength law's overburden is effective, (rho0 - rho_w) g Z: the third unknown is then
(rho0 - rho_w) tan(phi), and phi and its bounds follow from it; in air rho_w is 0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.fitdata import FitData
from onboard.analysis.linsolve import Face, LinearSolution, Tie, solve_bounded
from onboard.analysis.normal import NormalSums
from onboard.physics.force import force_basis
from onboard.physics.geometry import Constants
from onboard.physics.params import Probe
from onboard.units import RHO_SOLID_KGM3

FloatArray = NDArray[np.float64]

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

    @property
    def g(self) -> FloatArray:
        return self.g6[:3, :3]

    @property
    def h(self) -> FloatArray:
        return self.h6[:3]


class BetaProblem:
    """Normal equations per beta for one data set, shared by every strength law."""

    def __init__(self, data: FitData, probe: Probe, gravity_mps2: float, rho0_kgm3: float | None,
                 rho_w_kgm3: float = 0.0):
        self.data, self.probe, self.g, self.rho0 = data, probe, gravity_mps2, rho0_kgm3
        self.rho_w = rho_w_kgm3  # taken off rho0 in the overburden (water); 0 in air
        self.w = data.weight
        self.y = data.accel_mps2
        self.yy = float(self.y @ (self.w * self.y))
        self._a_tilde = data.a_smooth_mps2
        self._sums: NormalSums | None = None  # for the current data and a_tilde
        self.n_evals = 0
        self._layouts: dict[tuple[StrengthLaw, bool], tuple[list[int], FloatArray, FloatArray]] = {}
        self._faces: dict[tuple[StrengthLaw, bool], Face] = {}  # last constrained optimum, by layout
        self._bounds_lists: dict[tuple[StrengthLaw, bool], tuple[list[float], list[float]]] = {}

    def basis(self, beta: float) -> FloatArray:
        """B at beta, explicitly (n x 3, per unit probe mass): for the model, not the search."""
        d = self.data
        self.n_evals += 1
        return force_basis(d.depth_m, d.v_mps, self._dvdt(), self.probe, beta,
                           self.g) / self.probe.mass_kg  # fmt: skip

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
        """The probe's dv/dt for the added-mass term: g - a_tilde, less the water's share."""
        fluid = self.data.fluid_mps2
        out: FloatArray = self.g - self._a_tilde if fluid is None else self.g - self._a_tilde - fluid
        return out

    @property
    def a_tilde(self) -> FloatArray:
        """The specific force (m/s^2) the added-mass term uses, dv/dt = g - a_tilde."""
        return self._a_tilde

    @a_tilde.setter
    def a_tilde(self, value: FloatArray) -> None:
        self._a_tilde = value
        self._sums = None

    def shift_contact(self, c_m: float) -> None:
        """Move the contact c_m deeper along the measured path (the data's depth origin)."""
        d = self.data
        self.data = dataclasses.replace(d, depth_m=d.depth_m - c_m)
        self._sums = None

    def normal(self, beta: float, with_shift: bool = False) -> NormalAtBeta:
        """Normal equations at beta; with the depth derivative of the basis for the contact shift."""
        self.n_evals += 1
        g6, h6 = self._current_sums().normal(Constants.of(self.probe, beta))
        return NormalAtBeta(g6, h6, with_shift)

    def solve(self, beta: float, law: StrengthLaw, nrm: NormalAtBeta, exact: bool = True,
              with_cov: bool = False) -> BetaFit:
        """Linear solve at beta. If the normal equations carry dB/dz, solve once more with the contact
        shift c as a fourth unknown (model B x - c dB/dz x, the first-order effect of a depth offset c,
        bounded by SHIFT_MAX_M).

        The systems have 1-4 unknowns: they are built and, while no bound is met (most trial
        betas), solved in plain Python floats, as numpy's per-call cost would be most of the
        time; a bound or the tie goes to the exact face solver (onboard.analysis.linsolve)."""
        gl: list[list[float]] = nrm.g6.tolist()
        hl: list[float] = nrm.h6.tolist()
        yy = self.yy
        rho_f = 0.0
        if self.rho0 is not None:  # rho_f known: its column moves to the right-hand side
            rho_f = self.rho0 / (1.0 - beta)
            yy = yy - 2.0 * rho_f * hl[0] + rho_f * rho_f * gl[0][0]
            hl = [hl[r] - rho_f * gl[r][0] for r in range(6)]
        idx, lo, hi = self._layout(law, False)
        g = [[gl[r][c] for c in idx] for r in idx]
        h = [hl[r] for r in idx]
        if nrm.with_shift:
            # d(model)/dz at the linear solution without the shift (unbounded: it only sets the
            # direction in which a depth offset moves the model)
            xs = _cholesky_solve(g, h)
            if xs is None:
                xs = self._bounded(beta, law, False, g, h, yy, exact, False).x[idx].tolist()
            x0 = [rho_f, 0.0, 0.0]
            for a, r in enumerate(idx):
                x0[r] = xs[a]
            # the shift column is u = (dB/dz) x0: its sums follow from those of [B | dB/dz]
            gu = [gl[r][3] * x0[0] + gl[r][4] * x0[1] + gl[r][5] * x0[2] for r in range(3)]
            guu = sum(x0[c] * (gl[3 + c][3] * x0[0] + gl[3 + c][4] * x0[1] + gl[3 + c][5] * x0[2])
                      for c in range(3))
            hu = -(hl[3] * x0[0] + hl[4] * x0[1] + hl[5] * x0[2])
            g = [row + [-gu[r]] for row, r in zip(g, idx, strict=True)]
            g.append([-gu[r] for r in idx] + [guu])
            h = h + [hu]
        return self._bounded(beta, law, nrm.with_shift, g, h, yy, exact, with_cov, rho_f)

    def _bounded(self, beta: float, law: StrengthLaw, shift: bool, g: list[list[float]],
                 h: list[float], yy: float, exact: bool, with_cov: bool, rho_f: float = 0.0
                 ) -> BetaFit:
        """min yy - 2 x.h + x.G.x over the layout's unknowns within their bounds and the tie."""
        idx, lo, hi = self._layout(law, shift)
        lol, hil = self._bounds_lists[(law, shift)]
        n = len(h)
        tie = self.rho0 is None and 2 in idx
        tj = idx.index(2) if tie else -1
        ratio, offset = TAN_PHI_MAX * (1 - beta), -TAN_PHI_MAX * self.rho_w
        xu = _cholesky_solve(g, h)
        if xu is not None and all(lol[a] <= xu[a] <= hil[a] for a in range(n)) and not (
                tie and xu[tj] > ratio * xu[0] + offset):
            # at the unconstrained minimum G x = h, so chi2 = yy - x.h
            chi2 = yy - sum(xu[a] * h[a] for a in range(n))
            cov = _embed_cov(_cholesky_inverse(g), idx) if with_cov else NO_COV
            return _fit(beta, chi2, xu, idx, rho_f, cov)
        if not exact and xu is not None:  # a feasible point whose chi2 bounds the optimum's
            xc = [min(max(xu[a], lol[a]), hil[a]) for a in range(n)]
            if tie:
                xc[tj] = min(xc[tj], ratio * xc[0] + offset)
            chi2 = yy - 2.0 * sum(xc[a] * h[a] for a in range(n)) + sum(
                xc[a] * g[a][b] * xc[b] for a in range(n) for b in range(n))
            return _fit(beta, chi2, xc, idx, rho_f, NO_COV)
        ties = (Tie(j=tj, i=0, ratio=ratio, offset=offset),) if tie else ()
        key = (law, shift)
        # the face the last solve of this layout ended on is the likeliest at a nearby beta
        sol = solve_bounded(np.array(g), np.array(h), yy, lo, hi, ties, exact, self._faces.get(key))
        if sol.face is not None:
            self._faces[key] = sol.face
        cov = _cov_full(sol, idx)[:3, :3].copy() if with_cov else NO_COV
        return _fit(beta, sol.chi2, sol.x.tolist(), idx, rho_f, cov)

    def _layout(self, law: StrengthLaw, shift: bool) -> tuple[list[int], FloatArray, FloatArray]:
        """Unknowns (indices into rho_f, sigma_c, X, c) and their bounds, cached per law."""
        key = (law, shift)
        if key not in self._layouts:
            cols = list(law.columns) + ([3] if shift else [])
            tan_max = math.tan(math.radians(PHI_MAX_DEG))
            bound = {0: _rho_f_bounds(self.rho_w),
                     1: (0.0, SIGMA_C_MAX_PA), 3: (-SHIFT_MAX_M, SHIFT_MAX_M),
                     2: (0.0, math.inf) if self.rho0 is None else
                     (0.0, max(self.rho0 - self.rho_w, 0.0) * tan_max)}
            idx = cols if self.rho0 is None else cols[1:]
            self._layouts[key] = (idx, np.array([bound[c][0] for c in idx]),
                                  np.array([bound[c][1] for c in idx]))
            self._bounds_lists[key] = ([bound[c][0] for c in idx], [bound[c][1] for c in idx])
        return self._layouts[key]

def _cholesky_solve(a: list[list[float]], b: list[float]) -> list[float] | None:
    """a x = b for a small symmetric positive definite a (Cholesky, plain floats); None if a is
    not positive definite (to rounding)."""
    n = len(b)
    low = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            acc = a[i][j] - sum(low[i][k] * low[j][k] for k in range(j))
            if i == j:
                if not acc > 1e-14 * abs(a[i][i]):
                    return None
                low[i][i] = math.sqrt(acc)
            else:
                low[i][j] = acc / low[j][j]
    y = [0.0] * n
    for i in range(n):
        y[i] = (b[i] - sum(low[i][k] * y[k] for k in range(i))) / low[i][i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (y[i] - sum(low[k][i] * x[k] for k in range(i + 1, n))) / low[i][i]
    return x


def _cholesky_inverse(a: list[list[float]]) -> list[list[float]] | None:
    """The inverse of a small symmetric positive definite a, column by column; None if singular."""
    n = len(a)
    cols = [_cholesky_solve(a, [1.0 if r == c else 0.0 for r in range(n)]) for c in range(n)]
    if any(col is None for col in cols):
        return None
    return [[cols[c][r] for c in range(n)] for r in range(n)]  # type: ignore[index]


def _embed_cov(inv: list[list[float]] | None, idx: list[int]) -> FloatArray:
    """The covariance of (rho_f, sigma_c, X) per unit noise variance from the inverse of the
    solved unknowns' G (``idx``: which unknowns those were; 3 is the contact shift)."""
    cov = np.zeros((3, 3))
    if inv is None:
        cov[:] = np.nan
        return cov
    for a, r in enumerate(idx):
        for b, c in enumerate(idx):
            if r < 3 and c < 3:
                cov[r, c] = inv[a][b]
    return cov


def _fit(beta: float, chi2: float, xs: list[float], idx: list[int], rho_f: float, cov: FloatArray
         ) -> BetaFit:
    """The BetaFit of solved unknowns ``xs`` at ``idx`` (rho_f, sigma_c, X, shift), rho_f given
    where it is not among them."""
    x = [rho_f, 0.0, 0.0, 0.0]
    for a, r in enumerate(idx):
        x[r] = xs[a]
    return BetaFit(beta, max(chi2, 0.0), np.array(x[:3]), cov, x[3])


def _rho_f_bounds(rho_w: float) -> tuple[float, float]:
    """rho_f's range (kg/m^3): solid fractions 0.2-0.72 of dry grains; under water (rho_w > 0) a
    saturated soil's, from just above the water to 0.72 grains + 0.28 pore water."""
    if rho_w > 0:
        return rho_w, RHO_F_MAX_FRACTION * RHO_SOLID_KGM3 + (1.0 - RHO_F_MAX_FRACTION) * rho_w
    return RHO_F_MIN_FRACTION * RHO_SOLID_KGM3, RHO_F_MAX_FRACTION * RHO_SOLID_KGM3


NO_COV = np.full((3, 3), np.nan)  # read-only placeholder where no covariance was asked for
NO_COV.setflags(write=False)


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
