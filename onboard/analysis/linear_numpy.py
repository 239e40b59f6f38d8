"""The linear solve at one beta in plain Python floats: what kernels.linear_step computes where the
package was built without the C kernels (at 1-4 unknowns numpy's per-call cost would be most of
the time), and the record both return. tests/test_kernels.py holds the two equal."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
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
    g: FloatArray  # the cut system (unknowns x unknowns) ...
    h: FloatArray
    yy: float  # ... and its constant (rho_f's share taken out where rho0 is given)
    x4: FloatArray  # rho_f, sigma_c, X, shift
    chi2: float
    cov: FloatArray  # of (rho_f, sigma_c, X) per unit noise variance, 3 x 3


def linear_step_python(g6: FloatArray, h6: FloatArray, yy: float, rho_f: float, idx4: IntArray,
                       n0: int, lo: FloatArray, hi: FloatArray, tie_j: int, ratio: float,
                       offset: float, exact: bool, want_cov: bool) -> LinearStep:
    """:func:`linear_step` without the C kernels, in plain Python floats (at 1-4 unknowns numpy's
    per-call cost would be most of the time)."""
    gl: list[list[float]] = g6.tolist()
    hl: list[float] = h6.tolist()
    if rho_f != 0.0:
        yy = yy - 2.0 * rho_f * hl[0] + rho_f * rho_f * gl[0][0]
        hl = [hl[r] - rho_f * gl[r][0] for r in range(6)]
    idx = idx4.tolist()
    n = len(idx)
    g = [[gl[r][c] for c in idx[:n0]] + [0.0] * (n - n0) for r in idx[:n0]]
    h = [hl[r] for r in idx[:n0]] + [0.0] * (n - n0)
    x4 = [rho_f, 0.0, 0.0, 0.0]
    nan_cov = np.full((3, 3), np.nan)

    def result(status: int, chi2: float, cov: FloatArray = nan_cov) -> LinearStep:
        gg = np.array(g) if g else np.zeros((0, 0))
        return LinearStep(status, gg.reshape(n, n), np.array(h), yy, np.array(x4), chi2, cov)

    if n > n0:
        low0 = _cholesky([row[:n0] for row in g])
        if low0 is None:
            g.append([0.0] * n)
            return result(NOT_DEFINITE, math.nan)
        xs = _back(low0, h[:n0])
        x0 = [rho_f, 0.0, 0.0]
        for a, r in enumerate(idx[:n0]):
            x0[r] = xs[a]
        gu = [sum(gl[r][3 + c] * x0[c] for c in range(3)) for r in idx[:n0]]
        guu = sum(x0[c] * gl[3 + c][3 + d] * x0[d] for c in range(3) for d in range(3))
        for a in range(n0):
            g[a][n0] = -gu[a]
        g.append([-v for v in gu] + [guu])
        h[n0] = -sum(hl[3 + c] * x0[c] for c in range(3))
    low = _cholesky(g)
    if low is None:
        return result(BOUND_MET, math.nan)
    xu = _back(low, h)
    lol, hil = lo.tolist(), hi.tolist()
    inside = all(lol[a] <= xu[a] <= hil[a] for a in range(n)) and not (
        tie_j >= 0 and xu[tie_j] > ratio * xu[0] + offset)
    if inside:
        for a, r in enumerate(idx):
            x4[r] = xu[a]
        cov = nan_cov
        if want_cov:
            cov = np.zeros((3, 3))
            for b in range(n):
                col = _back(low, [1.0 if a == b else 0.0 for a in range(n)])
                for a in range(n):
                    if idx[a] < 3 and idx[b] < 3:
                        cov[idx[a], idx[b]] = col[a]
        return result(INSIDE, yy - sum(xu[a] * h[a] for a in range(n)), cov)
    if exact:
        return result(BOUND_MET, math.nan)
    xc = [min(max(xu[a], lol[a]), hil[a]) for a in range(n)]
    if tie_j >= 0:
        xc[tie_j] = min(xc[tie_j], ratio * xc[0] + offset)
    for a, r in enumerate(idx):
        x4[r] = xc[a]
    chi2 = yy - 2.0 * sum(xc[a] * h[a] for a in range(n)) + sum(
        xc[a] * g[a][b] * xc[b] for a in range(n) for b in range(n))
    return result(PROJECTED, chi2)


def _cholesky(a: list[list[float]]) -> list[list[float]] | None:
    """The lower Cholesky factor of a small symmetric a, None if it is not positive definite (the
    C kernel's test)."""
    n = len(a)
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
    return low


def _back(low: list[list[float]], b: list[float]) -> list[float]:
    """x from low low^T x = b."""
    n = len(b)
    y = [0.0] * n
    for i in range(n):
        y[i] = (b[i] - sum(low[i][k] * y[k] for k in range(i))) / low[i][i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (y[i] - sum(low[k][i] * x[k] for k in range(i + 1, n))) / low[i][i]
    return x
