"""The linear solve at one trial beta, compiled (pure): the usual case of
onboard.analysis.beta_problem.BetaProblem.solve.

The normal equations of [B | dB/dz] (6 x 6) are cut to the strength law's unknowns (rho_f moved to
the right-hand side where rho0 is given), the contact-shift row is added from the unshifted
solution, and the system of 1-4 unknowns is solved by Cholesky. Where that minimum is inside the
bounds and the phi tie (most trial betas) this is the answer, and its covariance comes from the same
factor; where it is not, the cut system goes back to the exact face solver
(onboard.analysis.linsolve), or is projected onto the bounds for a bracketing search. Compiled
with numba: at this size numpy's per-call cost would be most of the time.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: LinearStep.status values
INSIDE, PROJECTED, BOUND_MET, NOT_DEFINITE = 1, 2, 0, -1


class LinearStep(NamedTuple):
    """What :func:`linear_step` found: ``status`` INSIDE (the unconstrained minimum is feasible:
    ``x4``, ``chi2`` and, if asked, ``cov`` hold it), PROJECTED (not exact: the minimum moved onto
    the bounds, an upper bound of chi2), BOUND_MET (the face solver must decide, on ``g``, ``h``,
    ``yy``) or NOT_DEFINITE (the unshifted system is singular)."""

    status: int
    g: FloatArray  # the cut system (unknowns x idx4) ...
    h: FloatArray
    yy: float  # ... and its constant (rho_f's share taken out where rho0 is given)
    x4: FloatArray  # rho_f, sigma_c, X, shift
    chi2: float
    cov: FloatArray  # of (rho_f, sigma_c, X) per unit noise variance, 3 x 3


@njit(cache=True, nogil=True)
def _cholesky(a: Any) -> Any:  # pragma: no cover - compiled
    """The lower Cholesky factor of a, or an empty array if a is not positive definite."""
    n = a.shape[0]
    low = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            acc = a[i, j]
            for k in range(j):
                acc -= low[i, k] * low[j, k]
            if i == j:
                if not acc > 1e-14 * abs(a[i, i]):
                    return np.zeros((0, 0))
                low[i, i] = np.sqrt(acc)
            else:
                low[i, j] = acc / low[j, j]
    return low


@njit(cache=True, nogil=True)
def _back(low: Any, b: Any) -> Any:  # pragma: no cover - compiled
    n = b.shape[0]
    y = np.zeros(n)
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= low[i, k] * y[k]
        y[i] = acc / low[i, i]
    x = np.zeros(n)
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= low[k, i] * x[k]
        x[i] = acc / low[i, i]
    return x


@njit(cache=True, nogil=True)
def _step(g6: Any, h6: Any, yy: float, rho_f: float, idx4: Any, n0: int, lo: Any, hi: Any, tj: int,
          ratio: float, offset: float, exact: bool, want_cov: bool
          ) -> Any:  # pragma: no cover - compiled; run through linear_step
    hl = h6.copy()
    if rho_f != 0.0:  # rho_f given: its column moves to the right-hand side
        yy = yy - 2.0 * rho_f * h6[0] + rho_f * rho_f * g6[0, 0]
        for r in range(6):
            hl[r] = h6[r] - rho_f * g6[r, 0]
    n = idx4.shape[0]
    g = np.zeros((n, n))
    h = np.zeros(n)
    x4 = np.zeros(4)
    x4[0] = rho_f
    cov = np.full((3, 3), np.nan)
    for a in range(n0):
        h[a] = hl[idx4[a]]
        for b in range(n0):
            g[a, b] = g6[idx4[a], idx4[b]]
    if n > n0:
        # the shift column u = (dB/dz) x0 at the unshifted, unbounded solution x0 (it only sets
        # the direction in which a depth offset moves the model)
        low0 = _cholesky(g[:n0, :n0].copy())
        if low0.shape[0] == 0:
            return NOT_DEFINITE, g, h, yy, x4, np.nan, cov
        xs = _back(low0, h[:n0].copy())
        x0 = np.zeros(3)
        x0[0] = rho_f
        for a in range(n0):
            x0[idx4[a]] = xs[a]
        guu = 0.0
        hu = 0.0
        for c in range(3):
            hu -= hl[3 + c] * x0[c]
            for d in range(3):
                guu += x0[c] * g6[3 + c, 3 + d] * x0[d]
        for a in range(n0):
            gu = 0.0
            for c in range(3):
                gu += g6[idx4[a], 3 + c] * x0[c]
            g[a, n0] = -gu
            g[n0, a] = -gu
        g[n0, n0] = guu
        h[n0] = hu
    low = _cholesky(g.copy())
    if low.shape[0] == 0:
        return BOUND_MET, g, h, yy, x4, np.nan, cov
    xu = _back(low, h)
    inside = True
    for a in range(n):
        if not lo[a] <= xu[a] <= hi[a]:
            inside = False
    if tj >= 0 and xu[tj] > ratio * xu[0] + offset:
        inside = False
    if inside:  # at the unconstrained minimum G x = h, so chi2 = yy - x.h
        chi2 = yy
        for a in range(n):
            chi2 -= xu[a] * h[a]
            x4[idx4[a]] = xu[a]
        if want_cov:
            cov[:, :] = 0.0
            for b in range(n):
                e = np.zeros(n)
                e[b] = 1.0
                col = _back(low, e)
                for a in range(n):
                    if idx4[a] < 3 and idx4[b] < 3:
                        cov[idx4[a], idx4[b]] = col[a]
        return INSIDE, g, h, yy, x4, chi2, cov
    if exact:
        return BOUND_MET, g, h, yy, x4, np.nan, cov
    # a feasible point whose chi2 bounds the optimum's: enough to bracket a search
    xc = np.minimum(np.maximum(xu, lo), hi)
    if tj >= 0:
        xc[tj] = min(xc[tj], ratio * xc[0] + offset)
    chi2 = yy
    for a in range(n):
        chi2 -= 2.0 * xc[a] * h[a]
        for b in range(n):
            chi2 += xc[a] * g[a, b] * xc[b]
        x4[idx4[a]] = xc[a]
    return PROJECTED, g, h, yy, x4, chi2, cov


def linear_step(g6: FloatArray, h6: FloatArray, yy: float, rho_f: float, idx4: IntArray, n0: int,
                lo: FloatArray, hi: FloatArray, tie_j: int, ratio: float, offset: float,
                exact: bool, want_cov: bool) -> LinearStep:
    """Solve chi2 = yy - 2 x.h + x.G.x at one beta for the unknowns ``idx4`` (indices into
    rho_f, sigma_c, X = rho0 tan phi, the shift; the first ``n0`` of them are the strength law's,
    any after them the contact shift) within ``lo``..``hi`` and, if ``tie_j`` >= 0, the tie
    x[tie_j] <= ``ratio`` rho_f + ``offset``; ``rho_f`` > 0 is a given rho_f (rho0 known)."""
    return LinearStep(*_step(g6, h6, yy, rho_f, idx4, n0, lo, hi, tie_j, ratio, offset, exact,
                             want_cov))
