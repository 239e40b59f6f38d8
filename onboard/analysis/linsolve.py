"""Small linearly constrained least squares on normal equations (2-4 unknowns), for the inversion.

The problem is chi2(x) = yy - 2 x.h + x.G.x with box bounds and at most one tie
x[j] <= ratio x[i] + offset.
Unknowns are few, so every face of the feasible set (each unknown free or at one of its bounds, the
tie active or not) is solved at once in one stacked solve, and the lowest feasible face minimiser is the
optimum of this convex problem: no iteration, no tolerance to tune.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dposv as _dposv

from onboard.analysis.kernels import NO_FACE, UNCONSTRAINED, bounded_solve

FloatArray = NDArray[np.float64]
Matrix = list[list[float]]
Face = tuple[tuple[int, ...], bool]


@dataclass(frozen=True, slots=True)
class Tie:
    """Constraint x[j] <= ratio * x[i] + offset (offset 0 but in water: the effective overburden)."""

    j: int
    i: int
    ratio: float
    offset: float = 0.0


@dataclass(frozen=True, slots=True)
class LinearSolution:
    x: FloatArray
    chi2: float
    free: tuple[int, ...]  # unknowns not held at a bound
    transform: FloatArray  # x = T phi + x0 over the free parameters phi
    reduced_hessian: FloatArray  # T^T G T (its inverse times sigma^2 is the covariance of phi)
    #: the face it lies on: per unknown free (0), at its lower (1) or upper (2) bound, and whether
    #: the tie is active; a hint for the next, similar problem (None: unconstrained or projected)
    face: Face | None = None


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
                  ties: tuple[Tie, ...] = (), exact: bool = True,
                  hint: Face | None = None) -> LinearSolution:
    """Minimise yy - 2 x.h + x.G.x subject to lo <= x <= hi and the ties.

    ``exact=False`` returns the unconstrained minimiser projected onto the box when it is infeasible:
    a feasible point whose chi2 is an upper bound, enough for bracketing a search. ``hint`` (the
    ``face`` of a solution of a similar problem, e.g. at the previous trial beta) is tried first.
    """
    n = h.size
    if exact and len(ties) <= 1 and all(tc.i == 0 for tc in ties):
        fast = _compiled(g, h, yy, lo, hi, ties, hint)
        if fast is not None:
            return fast
    xu = solve_normal(g, h)
    if xu is not None and bool((xu >= lo).all()) and bool((xu <= hi).all()) and all(
            xu[tc.j] <= tc.ratio * xu[tc.i] + tc.offset for tc in ties):
        # at the unconstrained minimum G x = h, so chi2 = yy - x.h
        return LinearSolution(xu, float(yy - xu @ h), tuple(range(n)), _eye_np(n), g)
    if not exact:
        xc = np.clip(np.zeros(n) if xu is None else xu, lo, hi)
        for tc in ties:
            xc[tc.j] = min(xc[tc.j], tc.ratio * xc[tc.i] + tc.offset)
        return LinearSolution(xc, float(yy - 2 * xc @ h + xc @ g @ xc), (), np.zeros((n, 0)),
                              np.zeros((0, 0)))
    if len(ties) > 1:
        raise ValueError(f"solve_bounded takes at most one tie, got {len(ties)}")
    guesses = [hint] if hint is not None else []
    if xu is not None:  # what the unconstrained minimiser violates, made active
        violated = tuple(1 if xu[k] < lo[k] else 2 if xu[k] > hi[k] else 0 for k in range(n))
        tie_out = bool(ties) and xu[ties[0].j] > ties[0].ratio * xu[ties[0].i] + ties[0].offset
        guesses.append((violated, tie_out))
    for face in guesses:
        sol = _on_face(g, h, yy, lo, hi, ties, face)
        if sol is not None:
            return sol
    return _best_face(g, h, yy, lo, hi, ties)


def _compiled(g: FloatArray, h: FloatArray, yy: float, lo: FloatArray, hi: FloatArray,
              ties: tuple[Tie, ...], hint: Face | None) -> LinearSolution | None:
    """solve_bounded's exact search in the compiled kernels (a tie only as x[j] <= r x[0] + c),
    None where they are not built or leave the problem to the code below (a singular face)."""
    tie = ties[0] if ties else None
    step = bounded_solve(g, h, yy, lo, hi, -1 if tie is None else tie.j,
                         0.0 if tie is None else tie.ratio, 0.0 if tie is None else tie.offset, hint)
    if step is None:
        return None
    n = h.size
    if step.status == UNCONSTRAINED:
        return LinearSolution(step.x, step.chi2, tuple(range(n)), _eye_np(n), g)
    if step.status == NO_FACE:
        return LinearSolution(step.x, step.chi2, (), np.zeros((n, 0)), np.zeros((0, 0)))
    return _solution(step.x, step.chi2, g, step.state, tie if step.tie_on else None)


def _on_face(g: FloatArray, h: FloatArray, yy: float, lo: FloatArray, hi: FloatArray,
             ties: tuple[Tie, ...], face: Face) -> LinearSolution | None:
    """The minimiser on ``face`` if it is the optimum: feasible, and the KKT conditions hold (every
    active bound and the tie pushed against, never pulled); None otherwise. Plain Python on lists:
    at 2-4 unknowns numpy's per-call overhead would be most of the cost."""
    state, tie_on = face
    n = len(state)
    gl: Matrix = g.tolist()
    hl: list[float] = h.tolist()
    lol: list[float] = lo.tolist()
    hil: list[float] = hi.tolist()
    tie = ties[0] if ties and tie_on else None
    if tie is not None and state[tie.j]:
        return None
    bound = [lol[k] if state[k] == 1 else hil[k] if state[k] == 2 else 0.0 for k in range(n)]
    if not all(math.isfinite(bound[k]) for k in range(n) if state[k]):
        return None  # a face this box does not have (a hint from another problem)
    # the face's stationarity conditions, one row per unknown (as in _best_face)
    a = [row[:] for row in gl]
    b = hl[:]
    if tie is not None and not state[tie.i]:
        a[tie.i] = [u + tie.ratio * v for u, v in zip(a[tie.i], a[tie.j], strict=True)]
        b[tie.i] += tie.ratio * b[tie.j]
    for k in range(n):
        if state[k]:
            a[k] = [1.0 if c == k else 0.0 for c in range(n)]
            b[k] = bound[k]
    if tie is not None:
        a[tie.j] = [0.0] * n
        a[tie.j][tie.j], a[tie.j][tie.i], b[tie.j] = 1.0, -tie.ratio, tie.offset
    x = _gauss(a, b)
    if x is None:
        return None
    for k in range(n):  # a held unknown is its bound, not a rounding off it (-3e-14 for 0)
        if state[k]:
            x[k] = bound[k]
    for k in range(n):
        if x[k] < lol[k] - 1e-9 * (1 + abs(lol[k])) or x[k] > hil[k] + 1e-9 * (1 + abs(hil[k])):
            return None
    if ties and x[ties[0].j] > (ties[0].ratio * x[ties[0].i] + ties[0].offset) * (1 + 1e-9) + 1e-12:
        return None
    # KKT: grad + lam (e_j - r e_i) + the held bounds' multipliers = 0, every multiplier >= 0
    gx = [sum(gl[r][c] * x[c] for c in range(n)) for r in range(n)]
    eff = [gx[r] - hl[r] for r in range(n)]  # half the gradient of chi2
    scale = 1e-9 * (1.0 + max(sum(abs(gl[r][c] * x[c]) for c in range(n)) + abs(hl[r])
                              for r in range(n)))
    if tie is not None:
        lam = -eff[tie.j]
        if lam < -scale:
            return None
        eff[tie.j] = 0.0
        eff[tie.i] -= tie.ratio * lam
    for k in range(n):
        if (state[k] == 1 and eff[k] < -scale) or (state[k] == 2 and eff[k] > scale):
            return None
    chi2 = yy - 2.0 * sum(x[k] * hl[k] for k in range(n)) + sum(x[k] * gx[k] for k in range(n))
    return _solution(np.array(x), chi2, g, tuple(state), tie)


def _solution(x: FloatArray, chi2: float, g: FloatArray, state: tuple[int, ...], tie: Tie | None
              ) -> LinearSolution:
    """The solution ``x`` on the face ``state`` (with ``tie`` active, or None): its free unknowns,
    x = T phi + x0 over them, and T^T G T."""
    n = len(state)
    free = [k for k in range(n) if not state[k] and not (tie is not None and k == tie.j)]
    t = _eye_np(n)[:, free].copy()
    if tie is not None and tie.i in free:
        t[tie.j, free.index(tie.i)] = tie.ratio
    return LinearSolution(x, chi2, tuple(free), t, t.T @ g @ t, (state, tie is not None))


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
        x[r] = (m[r][n] - sum(m[r][k] * x[k] for k in range(r + 1, n))) / m[r][r]
    return x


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
        b[tie_on, j] = tie.offset
    try:
        x = np.linalg.solve(a, b[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a degenerate face: its least-squares point is still a point
        x = (np.linalg.pinv(a) @ b[..., None])[..., 0]
    x = np.where(fixed, np.where(state == 1, lo, hi), x)  # held unknowns at their bounds exactly
    ok = ((x >= lo - 1e-9 * (1 + np.abs(lo))) & (x <= hi + 1e-9 * (1 + np.abs(hi)))).all(axis=1)
    if tie is not None:
        ok &= x[:, tie.j] <= (tie.ratio * x[:, tie.i] + tie.offset) * (1 + 1e-9) + 1e-12
    chi2 = yy - 2.0 * (x @ h) + np.einsum("pi,ij,pj->p", x, g, x)
    if not ok.any():  # numerically no feasible face: the box point nearest zero
        xc = np.clip(np.zeros(n), lo, hi)
        return LinearSolution(xc, float(yy - 2 * xc @ h + xc @ g @ xc), (), np.zeros((n, 0)),
                              np.zeros((0, 0)))
    best = int(np.argmin(np.where(ok, chi2, np.inf)))
    return _solution(x[best].copy(), float(chi2[best]), g, tuple(int(v) for v in state[best]),
                     tie if tie_on[best] else None)
