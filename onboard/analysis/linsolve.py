"""Small linearly constrained least squares on normal equations (2-4 unknowns), for the inversion.

The problem is chi2(x) = yy - 2 x.h + x.G.x with box bounds and optional ties x[j] <= ratio x[i].
Unknowns are few, so the active set is searched exhaustively (smallest sets first) and the first
feasible point that satisfies the KKT conditions is the optimum of this convex problem. Everything is
plain Python on tiny lists: numpy's per-call overhead would dominate at this size.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Matrix = list[list[float]]


@dataclass(frozen=True, slots=True)
class Tie:
    """Constraint x[j] <= ratio * x[i]."""

    j: int
    i: int
    ratio: float


@dataclass(frozen=True, slots=True)
class LinearSolution:
    x: FloatArray
    chi2: float
    free: tuple[int, ...]  # unknowns not held at a bound
    transform: FloatArray  # x = T phi + x0 over the free parameters phi
    reduced_hessian: FloatArray  # T^T G T (its inverse times sigma^2 is the covariance of phi)


def _gauss(a: Matrix, b: list[float]) -> list[float] | None:
    """Solve a x = b by Gaussian elimination with partial pivoting; None if singular."""
    n = len(b)
    m = [row[:] + [b[i]] for i, row in enumerate(a)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(m[r][c]))
        if abs(m[p][c]) < 1e-300:
            return None
        m[c], m[p] = m[p], m[c]
        piv = m[c][c]
        for r in range(c + 1, n):
            f = m[r][c] / piv
            if f:
                row_r, row_c = m[r], m[c]
                for k in range(c, n + 1):
                    row_r[k] -= f * row_c[k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        s = m[r][n] - sum(m[r][k] * x[k] for k in range(r + 1, n))
        x[r] = s / m[r][r]
    return x


def solve_bounded(g: FloatArray, h: FloatArray, yy: float, lo: FloatArray, hi: FloatArray,
                  ties: tuple[Tie, ...] = (), exact: bool = True) -> LinearSolution:
    """Minimise yy - 2 x.h + x.G.x subject to lo <= x <= hi and the ties.

    ``exact=False`` returns the unconstrained minimiser projected onto the box when it is infeasible:
    a feasible point whose chi2 is an upper bound, enough for bracketing a search.
    """
    n = h.size
    try:
        xu: FloatArray | None = np.asarray(np.linalg.solve(g, h), dtype=np.float64)
    except np.linalg.LinAlgError:
        xu = None
    if xu is not None and bool((xu >= lo).all()) and bool((xu <= hi).all()) and all(
            xu[tc.j] <= tc.ratio * xu[tc.i] for tc in ties):
        # at the unconstrained minimum G x = h, so chi2 = yy - x.h
        return LinearSolution(xu, float(yy - xu @ h), tuple(range(n)), _eye_np(n), g)
    if not exact:
        xc = np.clip(np.zeros(n) if xu is None else xu, lo, hi)
        for tc in ties:
            xc[tc.j] = min(xc[tc.j], tc.ratio * xc[tc.i])
        return LinearSolution(xc, float(yy - 2 * xc @ h + xc @ g @ xc), (), np.zeros((n, 0)),
                              np.zeros((0, 0)))
    gl: Matrix = g.tolist()
    hl: list[float] = h.tolist()
    lol: list[float] = lo.tolist()
    hil: list[float] = hi.tolist()
    cons: list[tuple[str, int]] = [("lo", k) for k in range(n) if math.isfinite(lol[k])]
    cons += [("hi", k) for k in range(n) if math.isfinite(hil[k])]
    cons += [("tie", m) for m in range(len(ties))]

    def chi2_of(x: list[float]) -> float:
        quad = sum(x[i] * sum(gl[i][j] * x[j] for j in range(n)) for i in range(n))
        return yy - 2.0 * sum(x[i] * hl[i] for i in range(n)) + quad

    def feasible(x: list[float]) -> bool:
        for k in range(n):
            if x[k] < lol[k] - 1e-9 * (1 + abs(lol[k])) or x[k] > hil[k] + 1e-9 * (1 + abs(hil[k])):
                return False
        return all(x[tc.j] <= tc.ratio * x[tc.i] * (1 + 1e-9) + 1e-12 for tc in ties)

    def normal(c: tuple[str, int]) -> list[float]:
        e = [0.0] * n
        kind, k = c
        if kind == "lo":
            e[k] = -1.0
        elif kind == "hi":
            e[k] = 1.0
        else:
            e[ties[k].j], e[ties[k].i] = 1.0, -ties[k].ratio
        return e

    def kkt(x: list[float], active: tuple[tuple[str, int], ...]) -> bool:
        """grad chi2 + sum lambda_c normal_c = 0 with every lambda_c >= 0? (pure Python)"""
        if not active:
            return True
        grad = [2.0 * (sum(gl[i][j] * x[j] for j in range(n)) - hl[i]) for i in range(n)]
        nms = [normal(c) for c in active]
        m = len(nms)
        ntn = [[sum(nms[a][i] * nms[b][i] for i in range(n)) for b in range(m)] for a in range(m)]
        rhs = [-sum(nms[a][i] * grad[i] for i in range(n)) for a in range(m)]
        lam = _gauss(ntn, rhs)
        if lam is None:
            return False
        scale = 1e-7 * (1.0 + max(abs(v) for v in grad))
        resid = max(abs(grad[i] + sum(lam[a] * nms[a][i] for a in range(m))) for i in range(n))
        return min(lam) >= -scale and resid <= 10 * scale

    def value(c: tuple[str, int], x: list[float]) -> float:
        kind, k = c
        if kind == "lo":
            return lol[k] - x[k]
        if kind == "hi":
            return x[k] - hil[k]
        tc = ties[k]
        return x[tc.j] - tc.ratio * x[tc.i]

    # Active sets to try: none first, then those made of constraints the unconstrained minimiser
    # violates (almost always where the optimum lies), then every other, smallest first.
    x_free, a_free = _solve_face(gl, hl, _eye(n), [0.0] * n)
    if x_free is not None and feasible(x_free):
        return _result(x_free, chi2_of(x_free), tuple(range(n)), _eye(n), a_free)
    violated = [c for c in cons if x_free is None or value(c, x_free) > 0]
    others = [c for c in cons if c not in violated]
    fallback: tuple[float, list[float], tuple[int, ...], Matrix, Matrix] | None = None
    tried: set[tuple[tuple[str, int], ...]] = set()
    for pool in (violated, violated + others):
        for size in range(1, n + 1):
            for active in itertools.combinations(pool, size):
                key = tuple(sorted(active))
                if key in tried:
                    continue
                tried.add(key)
                built = _affine(n, active, lol, hil, ties)
                if built is None:
                    continue
                t, x0, free = built
                x, a = _solve_face(gl, hl, t, x0)
                if x is None or not feasible(x):
                    continue
                chi2 = chi2_of(x)
                if kkt(x, active):
                    return _result(x, chi2, free, t, a)
                if fallback is None or chi2 < fallback[0]:
                    fallback = (chi2, x, free, t, a)
    if fallback is not None:
        return _result(fallback[1], fallback[0], fallback[2], fallback[3], fallback[4])
    x = [min(max(0.0, lol[k]), hil[k]) for k in range(n)]
    return _result(x, chi2_of(x), (), [[] for _ in range(n)], [])


def _frozen_eye(n: int) -> FloatArray:
    m = np.eye(n)
    m.setflags(write=False)
    return m


_EYES = tuple(_frozen_eye(n) for n in range(6))  # read-only identities, reused by the fast path


def _eye_np(n: int) -> FloatArray:
    return _EYES[n] if n < len(_EYES) else np.eye(n)


def _eye(n: int) -> Matrix:
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def _result(x: list[float], chi2: float, free: tuple[int, ...], t: Matrix, a: Matrix
            ) -> LinearSolution:
    tt = np.array(t, dtype=np.float64).reshape(len(x), len(free))
    aa = np.array(a, dtype=np.float64).reshape(len(free), len(free))
    return LinearSolution(np.array(x), chi2, free, tt, aa)


def _solve_face(g: Matrix, h: list[float], t: Matrix, x0: list[float]
                ) -> tuple[list[float] | None, Matrix]:
    """Minimiser over x = T phi + x0: (T^T G T) phi = T^T (h - G x0)."""
    n = len(h)
    m = len(t[0]) if t and t[0] else 0
    if m == 0:
        return x0[:], []
    gx0 = [sum(g[i][j] * x0[j] for j in range(n)) for i in range(n)]
    gt = [[sum(g[i][k] * t[k][c] for k in range(n)) for c in range(m)] for i in range(n)]
    a = [[sum(t[k][r] * gt[k][c] for k in range(n)) for c in range(m)] for r in range(m)]
    b = [sum(t[k][r] * (h[k] - gx0[k]) for k in range(n)) for r in range(m)]
    phi = _gauss(a, b)
    if phi is None:
        return None, a
    x = [x0[i] + sum(t[i][c] * phi[c] for c in range(m)) for i in range(n)]
    return x, a


def _affine(n: int, active: tuple[tuple[str, int], ...], lo: list[float], hi: list[float],
            ties: tuple[Tie, ...]) -> tuple[Matrix, list[float], tuple[int, ...]] | None:
    """x = T phi + x0 for an active set, or None if the set is contradictory."""
    fixed: dict[int, float] = {}
    tied: dict[int, tuple[int, float]] = {}
    for kind, k in active:
        if kind == "lo" or kind == "hi":
            if k in fixed or k in tied:
                return None
            fixed[k] = lo[k] if kind == "lo" else hi[k]
        else:
            tc = ties[k]
            if tc.j in fixed or tc.j in tied or tc.i in tied:
                return None
            tied[tc.j] = (tc.i, tc.ratio)
    free = tuple(k for k in range(n) if k not in fixed and k not in tied)
    col = {k: c for c, k in enumerate(free)}
    t = [[0.0] * len(free) for _ in range(n)]
    x0 = [0.0] * n
    for k in free:
        t[k][col[k]] = 1.0
    for k, val in fixed.items():
        x0[k] = val
    for j, (i, ratio) in tied.items():
        if i in fixed:
            x0[j] = ratio * fixed[i]
        else:
            t[j][col[i]] = ratio
    return t, x0, free
