"""The inversion's inner loops (pure): the normal sums at one beta, the Psi columns, the model, and
the linear solve at one beta; and a whole coarse fit (grid and parabola step) in one call.

Each runs some forty times per fit on arrays of 23 x 6 or 4 x 4, where numpy's per-call cost is
most of the time. They are compiled C (``_kernels.c`` and ``_coarse.c``, built with the package;
loaded with ctypes, no Python API) and, where the package was built without a compiler, the same
computations in numpy below, a few times slower (the coarse fit: its steps in Python,
inversion._coarse_python). tests/test_kernels.py and tests/test_coarse_kernel.py hold the two
equal. ``COMPILED`` says which runs.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

# the linear step's record and status values are the kernels' as well (re-exported)
from onboard.analysis.linear_numpy import BOUND_MET as BOUND_MET
from onboard.analysis.linear_numpy import INSIDE as INSIDE
from onboard.analysis.linear_numpy import NOT_DEFINITE as NOT_DEFINITE
from onboard.analysis.linear_numpy import PROJECTED as PROJECTED
from onboard.analysis.linear_numpy import LinearStep as LinearStep
from onboard.analysis.linear_numpy import linear_step_python

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

ROWS = 23  # columns of Psi
_VERSION = 10  # soilprobe_kernels_version() of the C source this module expects


_P, _I = ctypes.c_void_p, ctypes.c_int64
_D = ctypes.c_double


def _load() -> ctypes.CDLL | None:
    """The built C kernels beside this module, if present and of this module's version."""
    for path in sorted(Path(__file__).parent.glob("_kernels*.so")) + sorted(
            Path(__file__).parent.glob("_kernels*.pyd")):
        try:
            lib = ctypes.CDLL(str(path))
        except OSError as exc:
            log.warning("analysis kernels %s not loaded (%s): numpy instead", path.name, exc)
            continue
        if lib.soilprobe_kernels_version() != _VERSION:
            log.warning("analysis kernels %s are of another version: numpy instead (reinstall)",
                        path.name)
            continue
        lib.psi_columns.argtypes = [_P, _P, _P, _I, _D, _D, _D, _I, _I, _I, _P]
        lib.psi_columns.restype = None
        lib.normal_step.argtypes = [_P, _P, _P, _P, _I, _P, _P, _P, _P, _P, _I, _P, _P, _P]
        lib.normal_step.restype = None
        lib.model_accel.argtypes = [_P, _I, _P, _P, _I, _I, _P, _P, _I, _P, _P, _P]
        lib.model_accel.restype = None
        lib.linear_step.argtypes = [_P, _P, _D, _D, _P, _I, _I, _P, _P, _I, _D, _D, ctypes.c_int,
                                    ctypes.c_int, _P, _P, _P, _P, _P]
        lib.linear_step.restype = ctypes.c_int
        lib.onset_costs.argtypes = [_P, _P, _I, _D, _P, _I, ctypes.c_int, _P]
        lib.onset_costs.restype = None
        lib.bounded_solve.argtypes = [_P, _P, _D, _P, _P, _I, _I, _D, _D, _P, _P, _P, _P]
        lib.bounded_solve.restype = ctypes.c_int
        lib.coefficients.argtypes = [_P, _D, _P]
        lib.coefficients.restype = None
        lib.normal_beta.argtypes = [_P, _D, _P, _P, _P, _I, _P, _P, _P, _P, _P, _I, _P]
        lib.normal_beta.restype = None
        lib.coarse_fit.argtypes = [_P, _P, _P, _P, _I, _P, _P, _P, _P, _P, _I, _D, _P, _I, _I, _P,
                                   _P, _P, _P, _P, _D, _D, _P, _P]
        lib.coarse_fit.restype = ctypes.c_int
        lib.exact_step.argtypes = [_P, _P, _D, _D, _P, _I, _I, _P, _P, _I, _D, _D, _P, _P, _P, _P,
                                   _P, _P, _P]
        lib.exact_step.restype = ctypes.c_int
        lib.beta_step.argtypes = [_P, _D, _P, _P, _P, _I, _P, _P, _P, _P, _P, _I, _D, _D, _P, _I,
                                  _I, _P, _P, _I, _D, _D, ctypes.c_int, _P, _P]
        lib.beta_step.restype = ctypes.c_int
        lib.run_sums.argtypes = [_P, _P, _P, _P, _I, _P, _P]
        lib.run_sums.restype = None
        lib.coarse_runs.argtypes = [_P, _P, _P, _I, _P, _I, _P, _P, _P, _P, _P, _I, _I, _P, _I,
                                    _P, _P, _P, _P, _P, _D, _D, _D, _P, _P, _I, _P, _P]
        lib.coarse_runs.restype = None
        return lib
    return None


_LIB = _load()
COMPILED = _LIB is not None


def _addr(a: NDArray[np.generic]) -> int:
    """The address of a C-contiguous array's first element (through the buffer protocol, a third
    of the cost of ``a.ctypes.data``; that one for a read-only array)."""
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(a))  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return int(a.ctypes.data)


def library() -> ctypes.CDLL | None:
    """The loaded C kernels (None where the package was built without them), for the modules that
    call their whole steps (kernel_steps)."""
    return _LIB


def address(a: NDArray[np.generic]) -> int:
    """The address of a C-contiguous array's first element (what the kernels take)."""
    return _addr(a)


class Arrays:
    """Arrays handed to the kernels many times (a data set's sums, a layout's bounds), made
    C-contiguous with their addresses taken once: taking one costs about as much as a kernel."""

    __slots__ = ("arrays", "addrs")

    def __init__(self, *arrays: NDArray[np.generic]) -> None:
        self.arrays = tuple(np.ascontiguousarray(a) for a in arrays)
        self.addrs = tuple(_addr(a) for a in self.arrays)

    @classmethod
    def joined(cls, first: Arrays, then: Arrays) -> Arrays:
        """Both sets in turn, their addresses as they were taken (what changes beside what does
        not: a run's sums beside its stage-2 rows, normal.RunSums)."""
        out = cls.__new__(cls)
        out.arrays, out.addrs = first.arrays + then.arrays, first.addrs + then.addrs
        return out


def psi_columns(z: FloatArray, v: FloatArray, a: FloatArray, lc: float, lp: float, c_aft: float,
                stages: tuple[int, int, int]) -> FloatArray:
    """Psi (n x 23): the beta-independent columns of [B | dB/dz] at depths ``z`` (m), speeds ``v``
    (m/s) and the added-mass acceleration ``a`` (m/s^2), the stages starting at rows ``stages``
    (1, 2, 3; onboard.analysis.normal); the aftbody's area 2 pi r min(u, Lp) is ``c_aft`` min(u, Lp)
    where u = z - ``lc`` > 0."""
    n = z.size
    i1, i2, i3 = stages
    if _LIB is not None:
        psi = np.empty((n, ROWS))  # the kernel zeroes it
        _LIB.psi_columns(_addr(z), _addr(v), _addr(a), n, lc, lp, c_aft, i1, i2, i3, _addr(psi))
        return psi
    psi = np.zeros((n, ROWS))
    v2 = v * v
    s1, s2, s3 = slice(i1, i2), slice(i2, i3), slice(i3, None)
    z1, zz1 = z[s1], z[s1] * z[s1]
    psi[s1, 0] = 3.0 * zz1 * v2[s1] + zz1 * z1 * a[s1]  # F v^2 + V dv/dt per unit b1
    psi[s1, 1] = zz1
    psi[s1, 2] = zz1 * z1
    psi[s1, 3] = 6.0 * z1 * v2[s1] + 3.0 * zz1 * a[s1]  # its d/dz
    psi[s1, 4] = z1
    u2 = z[s2] - lc
    for k in range(3):
        psi[s2, 5 + k] = u2**k * v2[s2]
    for k in range(4):
        psi[s2, 8 + k] = u2**k * a[s2]
    psi[s2, 20] = z[s2] ** 2
    psi[s2, 21] = z[s2] ** 3
    psi[s2, 22] = z[s2]
    psi[s3, 12] = v2[s3]
    psi[s3, 13] = a[s3]
    psi[s3, 14] = 1.0
    psi[s3, 15] = z[s3]
    u = z - lc
    aft = c_aft * np.clip(u, 0.0, lp)
    daft = np.where((u > 0.0) & (u < lp), c_aft, 0.0)
    psi[:, 16] = aft
    psi[:, 17] = z * aft
    psi[:, 18] = daft
    psi[:, 19] = z * daft
    return psi


def _m(cells: IntArray, values: FloatArray) -> FloatArray:
    m = np.zeros((ROWS, 6))
    m[cells[:, 0], cells[:, 1]] = values
    return m


def _frustum(fr: FloatArray, u: FloatArray) -> tuple[FloatArray, FloatArray]:
    """A4's frustum term f and its slope at u (fr: e0, e1, d0, d1, s0, s1, K pi, K pi g K0)."""
    le, ld, side = fr[0] + fr[1] * u, fr[2] + fr[3] * u, fr[4] + fr[5] * u
    root = np.sqrt(le * le + ld * ld)
    return side * root, fr[5] * root + side * (fr[1] * le + fr[3] * ld) / root


def sums_arrays(p: FloatArray, q: FloatArray, cells: IntArray, psi2_w: FloatArray, u2: FloatArray,
                z2: FloatArray, w2: FloatArray, wy2: FloatArray) -> Arrays:
    """A data set's inputs of :func:`normal_step`: P = Psi^T W Psi (23 x 23), q = Psi^T W y, the
    cells of M (row, column pairs), and on the stage-2 rows Psi W, u = Z - Lc, Z, W and W y."""
    return Arrays(p, q, cells, psi2_w, u2, z2, w2, wy2)


def normal_beta(sums: Arrays, probe: Arrays, beta: float
                ) -> tuple[FloatArray, FloatArray, int] | None:
    """:func:`normal_step` with :func:`coefficients` at ``beta``, in one compiled call: B^T W B,
    B^T W y and the address of the buffer that holds them (for :func:`linear_step`'s ``g6_addr``);
    None without the compiled kernels."""
    if _LIB is None:
        return None
    a = sums.addrs
    out = np.empty(42)
    o = _addr(out)
    _LIB.normal_beta(probe.addrs[0], beta, a[0], a[1], a[2], sums.arrays[2].shape[0], a[3], a[4],
                     a[5], a[6], a[7], sums.arrays[4].size, o)  # fmt: skip
    return out[:36].reshape(6, 6), out[36:], o


def normal_step(sums: Arrays, coef: FloatArray) -> tuple[FloatArray, FloatArray]:
    """B^T W B (6 x 6) and B^T W y (6) of [B | dB/dz] at one beta: ``coef`` holds M's values at
    the cells (one per cell), then the 8 constants (e0, e1, d0, d1, s0, s1, K pi, K pi g K0) of
    A4's frustum term, whose three lines in u give its share on the stage-2 rows."""
    p, q, cells, psi2_w, u2, z2, w2, wy2 = sums.arrays
    nc = cells.shape[0]
    if _LIB is not None:
        a = sums.addrs
        out = np.empty(42)
        c, o = _addr(coef), _addr(out)
        _LIB.normal_step(a[0], a[1], a[2], c, nc, a[3], a[4], a[5], a[6], a[7], u2.size, c + 8 * nc,
                         o, o + 8 * 36)  # fmt: skip
        return out[:36].reshape(6, 6), out[36:]
    values, frustum = coef[:nc], coef[nc:]
    m = _m(cells, values)
    g6 = m.T @ p @ m
    h6 = m.T @ q
    if u2.size:
        f, fp = _frustum(frustum, u2)
        k, kg = frustum[6], frustum[7]
        e = np.zeros((u2.size, 6))
        e[:, 1], e[:, 2] = k * f, kg * z2 * f
        e[:, 4], e[:, 5] = k * fp, kg * (z2 * fp + f)
        cross = m.T @ (psi2_w.T @ e)
        g6 += cross + cross.T + e.T @ (e * w2[:, None])
        h6 += e.T @ wy2
    return g6, h6


def model_accel(psi: Arrays, i2: int, cells: IntArray, coef: FloatArray, x: FloatArray) -> FloatArray:
    """B x (m/s^2 per unit probe mass) at every row from ``psi`` (Arrays of Psi, the stage-2 rows'
    u and Z) and beta's ``coef`` (as for :func:`normal_step`), A4's frustum term added on the
    stage-2 rows, which start at row ``i2``."""
    ps, u2, z2 = psi.arrays
    nc = cells.shape[0]
    if _LIB is not None:
        out = np.empty(ps.shape[0])
        c = _addr(coef)
        _LIB.model_accel(psi.addrs[0], ps.shape[0], _addr(cells), c, nc, i2, psi.addrs[1],
                         psi.addrs[2], u2.size, c + 8 * nc, _addr(x), _addr(out))  # fmt: skip
        return out
    values, frustum = coef[:nc], coef[nc:]
    out = ps @ (_m(cells, values)[:, :3] @ x)
    if u2.size:
        f, _ = _frustum(frustum, u2)
        out[i2:i2 + u2.size] += frustum[6] * f * x[1] + frustum[7] * z2 * f * x[2]
    return out


def layout_arrays(idx4: IntArray, lo: FloatArray, hi: FloatArray) -> Arrays:
    """A layout's inputs of :func:`linear_step`: the unknowns (indices into rho_f, sigma_c,
    X = rho0 tan phi, the shift) and their bounds."""
    return Arrays(np.asarray(idx4, dtype=np.int64), np.asarray(lo, dtype=np.float64),
                  np.asarray(hi, dtype=np.float64))


def g6_pointers(g6: FloatArray, h6: FloatArray, g6_addr: int) -> tuple[int, int]:
    """The addresses of g6 and h6 for a step kernel: where :func:`normal_beta` put them
    (``g6_addr``, h6 right after it), else their own."""
    return (g6_addr, g6_addr + 8 * 36) if g6_addr else (_addr(g6), _addr(h6))


def hint_ints(hint: tuple[tuple[int, ...], bool] | None, n: int) -> IntArray:
    """The face solver's int buffer over ``n`` unknowns: the face to try first (each unknown's
    state, then the tie's flag; -1: none), then room for the face it finds."""
    ints = np.full(2 * (n + 1), -1, dtype=np.int64)
    if hint is not None:
        ints[:n] = hint[0]
        ints[n] = int(hint[1])
    return ints


def face_of(ints: IntArray, n: int) -> tuple[tuple[int, ...], bool]:
    """The face the solver wrote into :func:`hint_ints`'s buffer: the states, the tie's flag."""
    got = ints[n + 1:].tolist()
    return tuple(got[:n]), bool(got[n] == 1)


def step_buffer(n: int, lead: int = 0) -> tuple[FloatArray, tuple[int, int, int, int, int]]:
    """A buffer for a step kernel's outputs over ``n`` unknowns, after ``lead`` values of
    another's (beta_step's normal equations), and the addresses of its parts: the cut system g
    (n x n) and h (n), x4 (4), cov (3 x 3) and (yy, chi2)."""
    buf = np.empty(lead + n * n + n + 4 + 9 + 2)
    b, k = _addr(buf) + 8 * lead, n * n + n
    return buf, (b, b + 8 * n * n, b + 8 * k, b + 8 * (k + 4), b + 8 * (k + 13))


def step_views(buf: FloatArray, n: int
               ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, float]:
    """:func:`step_buffer`'s parts: g, h, x4, cov, yy, chi2."""
    k = n * n + n
    return (buf[:n * n].reshape(n, n), buf[n * n:k], buf[k:k + 4], buf[k + 4:k + 13].reshape(3, 3),
            float(buf[k + 13]), float(buf[k + 14]))


def linear_step(g6: FloatArray, h6: FloatArray, yy: float, rho_f: float, layout: Arrays, n0: int,
                tie_j: int, ratio: float, offset: float, exact: bool, want_cov: bool,
                g6_addr: int = 0) -> LinearStep:
    """Solve chi2 = yy - 2 x.h + x.G.x at one beta for the ``layout``'s unknowns (the first ``n0``
    of them the strength law's, any after them the contact shift) within its bounds and, if
    ``tie_j`` >= 0, the tie x[tie_j] <= ``ratio`` rho_f + ``offset``; ``rho_f`` > 0 is a given
    rho_f (rho0 known).

    The strength law's system is cut from the 6 x 6 normal equations (rho_f's column moved to the
    right-hand side where it is given); the contact-shift row comes from the unshifted, unbounded
    solution x0 (the shift column is (dB/dz) x0); the result is solved by Cholesky.
    ``g6_addr``: where :func:`normal_beta` put g6 and h6 (h6 right after it), else 0."""
    idx4, lo, hi = layout.arrays
    n = idx4.size
    if _LIB is not None:
        buf, outs = step_buffer(n)
        status = _LIB.linear_step(*g6_pointers(g6, h6, g6_addr), yy, rho_f, layout.addrs[0], n,
                                  n0, layout.addrs[1], layout.addrs[2], tie_j, ratio, offset,
                                  int(exact), int(want_cov), *outs)  # fmt: skip
        g, h, x4, cov, yy_cut, chi2 = step_views(buf, n)
        return LinearStep(int(status), g, h, yy_cut, x4, chi2, cov)
    return linear_step_python(np.ascontiguousarray(g6), np.ascontiguousarray(h6), yy, rho_f,
                              idx4, n0, lo, hi, tie_j, ratio, offset, exact, want_cov)


def onset_costs(tt: Arrays, scale: float, tcs: FloatArray, free_fit: bool) -> FloatArray | None:
    """The onset fit's residual sum of squares (m/s^2)^2 for each trial contact ``tcs`` (s) on
    the samples ``tt`` = Arrays(times s, readings m/s^2 less the level); ``free_fit``: alpha tau^2
    + gamma tau^3 + delta tau^4 any sign, else alpha, gamma >= 0 (NNLS), tau = (t - t_c)+ / scale.
    NaN for a trial whose free system is singular. None without the C kernels (the caller has
    the numpy form: onboard.analysis.onset)."""
    if _LIB is None:
        return None
    t, y = tt.arrays
    tcs = np.ascontiguousarray(tcs, dtype=np.float64)
    out = np.empty(tcs.size)
    _LIB.onset_costs(tt.addrs[0], tt.addrs[1], t.size, scale, _addr(tcs), tcs.size, int(free_fit),
                     _addr(out))
    return out


#: bounded_solve's outcomes: a face by its KKT conditions, the lowest feasible face of all, the
#: unconstrained minimum (feasible), no feasible face (the box point nearest zero)
ON_FACE, BEST_FACE, UNCONSTRAINED, NO_FACE = 1, 2, 3, 0


class BoundedStep(NamedTuple):
    """What :func:`bounded_solve` found: ``status`` (ON_FACE, BEST_FACE, UNCONSTRAINED, NO_FACE),
    the minimiser ``x`` and its ``chi2``; ``state`` per unknown free (0), at its lower (1) or
    upper (2) bound, and ``tie_on``, for ON_FACE and BEST_FACE."""

    status: int
    x: FloatArray
    chi2: float
    state: tuple[int, ...]
    tie_on: bool


def bounded_solve(g: FloatArray, h: FloatArray, yy: float, lo: FloatArray, hi: FloatArray,
                  tie_j: int, ratio: float, offset: float,
                  hint: tuple[tuple[int, ...], bool] | None) -> BoundedStep | None:
    """The exact minimum of yy - 2 x.h + x.G.x over 1-4 unknowns within lo..hi and, if ``tie_j``
    >= 0, the tie x[tie_j] <= ``ratio`` x[0] + ``offset``, compiled (the steps of
    onboard.analysis.linsolve.solve_bounded with exact=True; ``hint`` a face to try first). None
    without the compiled kernels, or where a face's system is singular: linsolve decides those."""
    if _LIB is None:
        return None
    n = h.size
    g = np.ascontiguousarray(g, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    lo = np.ascontiguousarray(lo, dtype=np.float64)
    hi = np.ascontiguousarray(hi, dtype=np.float64)
    ints = hint_ints(hint, n)
    out = np.empty(n + 1)  # x, chi2
    i, o = _addr(ints), _addr(out)
    status = int(_LIB.bounded_solve(_addr(g), _addr(h), yy, _addr(lo), _addr(hi), n, tie_j, ratio,
                                    offset, i, o, o + 8 * n, i + 8 * (n + 1)))  # fmt: skip
    if status < 0:
        return None
    state, tie_on = face_of(ints, n)
    return BoundedStep(status, out[:n], float(out[n]), state, tie_on)


def coefficients(probe: Arrays, beta: float) -> FloatArray | None:
    """M's values and A4's frustum constants at ``beta`` (onboard.analysis.normal.Coefficients.at
    of onboard.physics.geometry.Constants.of in one compiled call), for ``probe`` = Arrays of
    (theta rad, radius m, mass kg, mu, K0 g); None without the compiled kernels. The pipeline
    takes them inside :func:`normal_beta`; this call alone is what tests/test_kernels.py checks."""
    if _LIB is None:
        return None
    out = np.empty(40)
    _LIB.coefficients(probe.addrs[0], beta, _addr(out))
    return out
