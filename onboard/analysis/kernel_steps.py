"""Whole steps of the inversion in one compiled call each (pure): the exact solve at a trial beta
where it meets a bound, and a search's trial beta whole (``_step.c``); a coarse fit of both
strength laws over the bracketing grid of beta, and the coarse fits of many runs of one data
set's rows (``_coarse.c``: the two-layer scan's layers). Each takes the steps the Python path
takes, in its order and arithmetic, and returns None where the kernels are not built or leave a
step to that path; tests/test_kernel_paths.py holds them equal to it."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.kernels import (
    ROWS,
    Arrays,
    address,
    face_of,
    g6_pointers,
    hint_ints,
    library,
    step_buffer,
    step_views,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class ExactStep(NamedTuple):
    """What :func:`exact_step` found: ``status`` INSIDE, ON_A_FACE (``face`` holds it),
    OFF_FACES (the face solver's minimum is unconstrained after all, or on no face), or, where the
    caller decides, BOUND_MET (a singular face) or NOT_DEFINITE, with ``g``, ``h``, ``yy`` the
    cut system as :func:`linear_step` gives it."""

    status: int
    g: FloatArray
    h: FloatArray
    yy: float
    x4: FloatArray
    chi2: float
    face: tuple[tuple[int, ...], bool] | None


ON_A_FACE, OFF_FACES = 3, 4  # ExactStep.status values beyond linear_step's


def exact_step(g6: FloatArray, h6: FloatArray, yy: float, rho_f: float, layout: Arrays, n0: int,
               tie_j: int, ratio: float, offset: float,
               hint: tuple[tuple[int, ...], bool] | None, g6_addr: int = 0) -> ExactStep | None:
    """:func:`linear_step` (exact, no covariance) and, where it meets a bound, the face solver of
    :func:`bounded_solve` on its cut system (``hint`` tried first), in one compiled call; None
    without the compiled kernels."""
    lib = library()
    if lib is None:
        return None
    idx4 = layout.arrays[0]
    n = idx4.size
    buf, outs = step_buffer(n)
    ints = hint_ints(hint, n)
    i = address(ints)
    status = int(lib.exact_step(*g6_pointers(g6, h6, g6_addr), yy, rho_f, layout.addrs[0], n, n0,
                                 layout.addrs[1], layout.addrs[2], tie_j, ratio, offset, i,
                                 *outs, i + 8 * (n + 1)))  # fmt: skip
    face = face_of(ints, n) if status == ON_A_FACE else None
    g, h, x4, _, yy_cut, chi2 = step_views(buf, n)
    return ExactStep(status, g, h, yy_cut, x4, chi2, face)


class TrialStep(NamedTuple):
    """What :func:`beta_step` found at one beta: the normal equations ``g6``, ``h6`` (and the
    address of the buffer holding them, for the steps of the Python path), the step's ``status``
    and outputs as :func:`exact_step` or kernels.linear_step gives them (``cov`` with the
    covariance only), and the face found (on a face only)."""

    status: int
    g6: FloatArray
    h6: FloatArray
    addr: int
    x4: FloatArray
    chi2: float
    cov: FloatArray
    face: tuple[tuple[int, ...], bool] | None


def beta_step(sums: Arrays, probe: Arrays, beta: float, yy: float, rho_f: float, layout: Arrays,
              n0: int, tie_j: int, ratio: float, offset: float, with_cov: bool,
              hint: tuple[tuple[int, ...], bool] | None) -> TrialStep | None:
    """One trial beta in one compiled call: kernels.normal_beta on ``sums`` (a data set's, as
    kernels.sums_arrays packs them) and ``probe``, then :func:`exact_step` on them, or with
    ``with_cov`` kernels.linear_step (exact, with the covariance); the other arguments as those
    take them. None without the compiled kernels."""
    lib = library()
    if lib is None:
        return None
    n = layout.arrays[0].size
    buf, _ = step_buffer(n, lead=42)  # g6 (6 x 6) and h6 first, as normal_beta writes them
    ints = hint_ints(hint, n)
    a, b = sums.addrs, address(buf)
    status = int(lib.beta_step(probe.addrs[0], beta, a[0], a[1], a[2], sums.arrays[2].shape[0],
                               a[3], a[4], a[5], a[6], a[7], sums.arrays[4].size, yy, rho_f,
                               layout.addrs[0], n, n0, layout.addrs[1], layout.addrs[2], tie_j,
                               ratio, offset, int(with_cov), address(ints), b))  # fmt: skip
    face = face_of(ints, n) if status == ON_A_FACE and not with_cov else None
    _, _, x4, cov, _, chi2 = step_views(buf[42:], n)
    return TrialStep(status, buf[:36].reshape(6, 6), buf[36:42], b, x4, chi2, cov, face)


class CoarseLayouts(NamedTuple):
    """Strength laws' layouts packed for :func:`coarse_fit`: per law (at most 2) its unknowns
    (4 slots), how many, their bounds and the tie's unknown (-1: none)."""

    arrays: Arrays  # idx (laws x 4), nidx, lo (laws x 4), hi (laws x 4), tj
    n_laws: int


def coarse_layouts(layouts: list[tuple[IntArray, FloatArray, FloatArray, int]]) -> CoarseLayouts:
    """Pack (unknowns, lo, hi, tie's unknown) per law for :func:`coarse_fit`."""
    k = len(layouts)
    idx = np.zeros((k, 4), dtype=np.int64)
    lo, hi = np.zeros((k, 4)), np.zeros((k, 4))
    for i, (ix, lw, hg, _) in enumerate(layouts):
        idx[i, :ix.size], lo[i, :ix.size], hi[i, :ix.size] = ix, lw, hg
    nidx = np.array([ix.size for ix, *_ in layouts], dtype=np.int64)
    tj = np.array([t for *_, t in layouts], dtype=np.int64)
    return CoarseLayouts(Arrays(idx, nidx, lo, hi, tj), k)


def coarse_fit(sums: Arrays, probe: Arrays, yy: float, grid: Arrays, layouts: CoarseLayouts,
               tan_max: float, offset: float) -> tuple[FloatArray, int] | None:
    """Each law's coarse fit (rho0 free, no shift) in one compiled call: the bounded solve at every
    beta of ``grid`` (Arrays of the betas), then at the vertex of the parabola (in log beta) through
    the best grid point and its neighbours where that is better; the tie is X <= ``tan_max``
    (1 - beta) rho_f + ``offset``. Returns the rows (beta, chi2, rho_f, sigma_c, X) per law and the
    normal equations made, or None without the compiled kernels or where a solve needs the Python
    path (a system that is not positive definite, a singular face)."""
    lib = library()
    if lib is None or layouts.n_laws > 2 or grid.arrays[0].size > 16:
        return None
    a, la = sums.addrs, layouts.arrays.addrs
    out = np.empty((layouts.n_laws, 5))
    evals = np.zeros(1, dtype=np.int64)
    ok = lib.coarse_fit(probe.addrs[0], a[0], a[1], a[2], sums.arrays[2].shape[0], a[3], a[4],
                         a[5], a[6], a[7], sums.arrays[4].size, yy, grid.addrs[0],
                         grid.arrays[0].size, layouts.n_laws, la[0], la[1], la[2], la[3], la[4],
                         tan_max, offset, address(out), address(evals))  # fmt: skip
    return (out, int(evals[0])) if ok else None


RUN_ROW = ROWS * ROWS + ROWS + 1  # a row of run_sums: P, q, y.W.y


def run_sums(psi: FloatArray, psi_w: FloatArray, y: FloatArray, wy: FloatArray
             ) -> tuple[FloatArray, FloatArray] | None:
    """(head, tail), each (n + 1) x RUN_ROW: row i of head sums P = Psi^T W Psi, q = Psi^T W y and
    y.W.y over rows 0 .. i-1, row i of tail over rows i .. n-1 (``psi_w`` = Psi W, ``wy`` = W y);
    None without the compiled kernels."""
    lib = library()
    if lib is None:
        return None
    n = psi.shape[0]
    head, tail = np.empty((n + 1, RUN_ROW)), np.empty((n + 1, RUN_ROW))
    ins = [np.ascontiguousarray(x, dtype=np.float64) for x in (psi, psi_w, y, wy)]  # held
    lib.run_sums(*(address(x) for x in ins), n, address(head), address(tail))
    return head, tail


def coarse_runs(probe: Arrays, tables: Arrays, stage2: Arrays, s2: tuple[int, int], grid: Arrays,
                layouts: CoarseLayouts, tan_max: float, offset: float, softest_pa: float,
                starts: IntArray, stops: IntArray) -> tuple[FloatArray, NDArray[np.int64]] | None:
    """The coarse fit of each run of rows starts[r] .. stops[r] - 1 (a head or a tail) of one data
    set and the law its layer takes (layers._best_law: 0 frictional, 1 cohesive, -1 none), from
    ``tables`` (Arrays of run_sums' head and tail) and the data's stage-2 rows ``stage2`` (Arrays
    of cells, Psi W, u, Z, W and W y there), which are rows s2[0] .. s2[1] - 1. Rows (law, beta,
    chi2, rho_f, sigma_c, X) and a flag per run, 0 where the run needs the Python path; None
    without the compiled kernels or for other than the two laws."""
    lib = library()
    if lib is None or layouts.n_laws != 2 or grid.arrays[0].size > 16:
        return None
    k = starts.size
    out, ok = np.zeros((k, 6)), np.zeros(k, dtype=np.int64)
    st, sp = np.ascontiguousarray(starts, dtype=np.int64), np.ascontiguousarray(stops, dtype=np.int64)
    t, c, la = tables.addrs, stage2.addrs, layouts.arrays.addrs
    lib.coarse_runs(probe.addrs[0], t[0], t[1], tables.arrays[0].shape[0] - 1, c[0],
                    stage2.arrays[0].shape[0], c[1], c[2], c[3], c[4], c[5], s2[0], s2[1],
                    grid.addrs[0], grid.arrays[0].size, la[0], la[1], la[2], la[3], la[4],
                    tan_max, offset, softest_pa, address(st), address(sp), k, address(out),
                    address(ok))  # fmt: skip
    return out, ok
