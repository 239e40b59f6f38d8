"""Small linearly constrained least squares on normal equations (2-4 unknowns), for the inversion.

The problem is chi2(x) = yy - 2 x.h + x.G.x with box bounds and at most one tie x[j] <= ratio x[i].
Unknowns are few, so every face of the feasible set (each unknown free or at one of its bounds, the
tie active or not) is solved at once in one stacked solve, and the lowest feasible face minimiser is the
optimum of this convex problem: no iteration, no tolerance to tune.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dposv as _dposv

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


def solve_normal(g: FloatArray, h: FloatArray) -> FloatArray | None:
    """G x = h for a symmetric G (normal equations): Cholesky (LAPACK dposv, a fifth of the cost of
    np.linalg.solve at this size), LU where G is not positive definite; None if G is singular."""
    _, x, info = _dposv(g, h)
    if info == 0:
        return np.asarray(x, dtype=np.float64)
    try:
        return np.asarray(np.linalg.solve(g, h), dtype=np.float64)
    except np.linalg.LinAlgError:
        return None


def solve_bounded(g: FloatArray, h: FloatArray, yy: float, lo: FloatArray, hi: FloatArray,
                  ties: tuple[Tie, ...] = (), exact: bool = True) -> LinearSolution:
    """Minimise yy - 2 x.h + x.G.x subject to lo <= x <= hi and the ties.

    ``exact=False`` returns the unconstrained minimiser projected onto the box when it is infeasible:
    a feasible point whose chi2 is an upper bound, enough for bracketing a search.
    """
    n = h.size
    xu = solve_normal(g, h)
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
    if xu is not None:
        sol = _violated_face(g, h, yy, lo, hi, ties, xu)
        if sol is not None:
            return sol
    return _best_face(g, h, yy, lo, hi, ties)


def _violated_face(g: FloatArray, h: FloatArray, yy: float, lo: FloatArray, hi: FloatArray,
                   ties: tuple[Tie, ...], xu: FloatArray) -> LinearSolution | None:
    """The usual answer, checked: what the unconstrained minimiser ``xu`` violates (bounds, the
    tie) made active, the rest solved. It is the optimum if it is feasible and satisfies the KKT
    conditions (every active constraint pushed against, never pulled); None otherwise."""
    n = h.size
    below, above = xu < lo, xu > hi
    tie = ties[0] if len(ties) == 1 and xu[ties[0].j] > ties[0].ratio * xu[ties[0].i] else None
    if len(ties) > 1 or (tie is not None and (below[tie.j] or above[tie.j])):
        return None
    active = [("lo", int(k)) for k in np.flatnonzero(below)] + [
        ("hi", int(k)) for k in np.flatnonzero(above)] + ([("tie", 0)] if tie is not None else [])
    built = _affine(n, tuple(active), lo.tolist(), hi.tolist(), ties)
    if built is None:
        return None
    t_list, x0_list, free = built
    t = np.array(t_list, dtype=np.float64).reshape(n, len(free))
    x = np.array(x0_list, dtype=np.float64)
    a = t.T @ g @ t
    if free:
        phi = solve_normal(a, t.T @ (h - g @ x))
        if phi is None:
            return None
        x = x + t @ phi
    tol = 1e-9 * (1 + np.abs(lo)), 1e-9 * (1 + np.abs(hi))
    if not (bool((x >= lo - tol[0]).all()) and bool((x <= hi + tol[1]).all())):
        return None
    if any(x[tc.j] > tc.ratio * x[tc.i] * (1 + 1e-9) + 1e-12 for tc in ties):
        return None
    # KKT: grad + lam (e_j - r e_i) for the tie (lam = -grad_j >= 0); the held unknowns' gradient
    # must point out of the box
    eff = g @ x - h  # half the gradient of chi2
    scale = 1e-9 * (1.0 + float(np.max(np.abs(g) @ np.abs(x) + np.abs(h))))
    if tie is not None:
        lam = -float(eff[tie.j])
        if lam < -scale:
            return None
        eff = eff.copy()
        eff[tie.j] += lam
        eff[tie.i] -= tie.ratio * lam
    if bool((eff[below] < -scale).any()) or bool((eff[above] > scale).any()):
        return None
    if tie is None and any(x[tc.j] >= tc.ratio * x[tc.i] * (1 - 1e-9) for tc in ties):
        return None  # the tie came to rest on its limit: the full search decides
    return LinearSolution(x, float(yy - 2 * x @ h + x @ g @ x), free, t, a)


def _frozen_eye(n: int) -> FloatArray:
    m = np.eye(n)
    m.setflags(write=False)
    return m


_EYES = tuple(_frozen_eye(n) for n in range(6))  # read-only identities, reused by the fast path


def _eye_np(n: int) -> FloatArray:
    return _EYES[n] if n < len(_EYES) else np.eye(n)


@functools.lru_cache(maxsize=64)
def _faces(n: int, lo_finite: tuple[bool, ...], hi_finite: tuple[bool, ...], tie_j: int | None
           ) -> tuple[NDArray[np.int8], NDArray[np.bool_]]:
    """Every face of the feasible set: per unknown free (0), at its lower (1) or upper (2) bound;
    and whether the tie is active (only where its x[j] is free). Shapes (faces, n) and (faces,)."""
    choices = [[0] + ([1] if lo_finite[k] else []) + ([2] if hi_finite[k] else []) for k in range(n)]
    states: list[tuple[int, ...]] = []
    tie_on: list[bool] = []
    for st in itertools.product(*choices):
        for on in (False, True) if tie_j is not None and st[tie_j] == 0 else (False,):
            states.append(st)
            tie_on.append(on)
    return np.array(states, dtype=np.int8).reshape(len(states), n), np.array(tie_on, dtype=bool)


def _best_face(g: FloatArray, h: FloatArray, yy: float, lo: FloatArray, hi: FloatArray,
               ties: tuple[Tie, ...]) -> LinearSolution:
    """The exact constrained minimum: the minimiser of chi2 on every face at once (one stacked
    solve), and of those that are feasible the lowest. For a convex problem that is the optimum:
    it is the minimiser of its own face, and no feasible point lies below it."""
    if len(ties) > 1:
        raise ValueError(f"solve_bounded takes at most one tie, got {len(ties)}")
    n = h.size
    tie = ties[0] if ties else None
    state, tie_on = _faces(n, tuple(np.isfinite(lo).tolist()), tuple(np.isfinite(hi).tolist()),
                           None if tie is None else tie.j)  # fmt: skip
    nf = state.shape[0]
    fixed = state > 0
    a = np.repeat(g[None], nf, axis=0)
    b = np.repeat(h[None], nf, axis=0)
    eye = _eye_np(n)
    if tie is not None:
        j, i, r = tie.j, tie.i, tie.ratio
        # x[j] = r x[i]: x[i]'s equation becomes d chi2 / d x[i] along the tie
        sub = tie_on & ~fixed[:, i]
        a[sub, i, :] += r * a[sub, j, :]
        b[sub, i] += r * b[sub, j]
    a = np.where(fixed[:, :, None], eye[None], a)
    b = np.where(fixed, np.where(state == 1, lo, hi), b)
    if tie is not None:
        a[tie_on, j, :] = eye[j] - r * eye[i]
        b[tie_on, j] = 0.0
    try:
        x = np.linalg.solve(a, b[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a degenerate face: its least-squares point is still a point
        x = (np.linalg.pinv(a) @ b[..., None])[..., 0]
    ok = ((x >= lo - 1e-9 * (1 + np.abs(lo))) & (x <= hi + 1e-9 * (1 + np.abs(hi)))).all(axis=1)
    if tie is not None:
        ok &= x[:, tie.j] <= tie.ratio * x[:, tie.i] * (1 + 1e-9) + 1e-12
    chi2 = yy - 2.0 * (x @ h) + np.einsum("pi,ij,pj->p", x, g, x)
    if not ok.any():  # numerically no feasible face: the box point nearest zero
        xc = np.clip(np.zeros(n), lo, hi)
        return LinearSolution(xc, float(yy - 2 * xc @ h + xc @ g @ xc), (), np.zeros((n, 0)),
                              np.zeros((0, 0)))
    best = int(np.argmin(np.where(ok, chi2, np.inf)))
    active = [("lo" if state[best, k] == 1 else "hi", k) for k in range(n) if state[best, k]]
    if tie_on[best]:
        active.append(("tie", 0))
    built = _affine(n, tuple(active), lo.tolist(), hi.tolist(), ties)
    assert built is not None  # every face above is consistent by construction
    t, _, free = built
    tt = np.array(t, dtype=np.float64).reshape(n, len(free))
    return LinearSolution(x[best].copy(), float(chi2[best]), free, tt, tt.T @ g @ tt)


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
