"""The per-beta step of the normal sums (onboard.analysis.normal), compiled (pure).

At one trial beta the inversion needs B^T W B and B^T W y of [B | dB/dz] from the beta-independent
sums: a few 23 x 6 products and one pass over the stage-2 rows for the frustum term of the strength
area A4. In numpy that is some thirty calls on tiny arrays, whose per-call cost is most of the
time; the inversion makes some forty such steps per fit. numba compiles the loops below once (the
machine code is cached beside this module) and runs the step in a few microseconds, without the
GIL. tests/test_analysis_normal.py checks the sums against the explicit basis.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(cache=True, nogil=True)
def _step(p: Any, q: Any, cells: Any, values: Any, psi2_w: Any, u2: Any, z2: Any, w2: Any,
          wy2: Any, fr: Any) -> Any:  # pragma: no cover - compiled; run through normal_step
    rows = p.shape[0]
    m = np.zeros((rows, 6))
    for k in range(cells.shape[0]):
        m[cells[k, 0], cells[k, 1]] = values[k]
    # P M (rows x 6), then M^T P M and M^T q
    pm = np.zeros((rows, 6))
    for r in range(rows):
        for s in range(rows):
            prs = p[r, s]
            if prs != 0.0:
                for j in range(6):
                    pm[r, j] += prs * m[s, j]
    g6 = np.zeros((6, 6))
    h6 = np.zeros(6)
    for r in range(rows):
        qr = q[r]
        for i in range(6):
            mri = m[r, i]
            if mri != 0.0:
                h6[i] += mri * qr
                for j in range(6):
                    g6[i, j] += mri * pm[r, j]
    n2 = u2.shape[0]
    if n2 == 0:
        return g6, h6
    # A4's frustum term f = pi (r_b1 + r_b) sqrt((r_b1 - r_b)^2 + (Z1 - Z3)^2), each point linear
    # in u: its share of B1, B2 and their slopes (columns 1, 2, 4, 5) on every stage-2 row
    e0, e1, d0, d1, s0, s1, c, ckg = fr[0], fr[1], fr[2], fr[3], fr[4], fr[5], fr[6], fr[7]
    e = np.zeros((n2, 6))
    for i in range(n2):
        u, z = u2[i], z2[i]
        le, ld, side = e0 + e1 * u, d0 + d1 * u, s0 + s1 * u
        root = np.sqrt(le * le + ld * ld)
        f = side * root
        fp = s1 * root + side * (e1 * le + d1 * ld) / root
        e[i, 1] = c * f
        e[i, 2] = ckg * z * f
        e[i, 4] = c * fp
        e[i, 5] = ckg * (z * fp + f)
    # Psi^T W E (rows x 6) -> M^T (Psi^T W E), added with its transpose; then E^T W E, E^T W y
    pe = np.zeros((rows, 6))
    for i in range(n2):
        for r in range(rows):
            a = psi2_w[i, r]
            if a != 0.0:
                for j in (1, 2, 4, 5):
                    pe[r, j] += a * e[i, j]
    for r in range(rows):
        for i in range(6):
            mri = m[r, i]
            if mri != 0.0:
                for j in (1, 2, 4, 5):
                    v = mri * pe[r, j]
                    g6[i, j] += v
                    g6[j, i] += v
    for i in range(n2):
        wi = w2[i]
        for a in (1, 2, 4, 5):
            ea = e[i, a]
            h6[a] += ea * wy2[i]
            for b in (1, 2, 4, 5):
                g6[a, b] += ea * wi * e[i, b]
    return g6, h6


@njit(cache=True, nogil=True)
def _psi(z: Any, v: Any, a: Any, lc: float, lp: float, c_aft: float, i1: int, i2: int, i3: int
         ) -> Any:  # pragma: no cover - compiled; run through psi_columns
    n = z.shape[0]
    psi = np.zeros((n, 23))
    for i in range(n):
        zi, v2, ai = z[i], v[i] * v[i], a[i]
        if i1 <= i < i2:  # stage 1: the cone entering
            zz = zi * zi
            psi[i, 0] = 3.0 * zz * v2 + zz * zi * ai  # F v^2 + V dv/dt per unit b1
            psi[i, 1] = zz
            psi[i, 2] = zz * zi
            psi[i, 3] = 6.0 * zi * v2 + 3.0 * zz * ai  # its d/dz
            psi[i, 4] = zi
        elif i2 <= i < i3:  # stage 2: polynomials in u = Z - Lc, A4's cone term in Z
            u = zi - lc
            up = 1.0
            for k in range(4):
                if k < 3:
                    psi[i, 5 + k] = up * v2
                psi[i, 8 + k] = up * ai
                up *= u
            psi[i, 20] = zi * zi
            psi[i, 21] = zi * zi * zi
            psi[i, 22] = zi
        elif i >= i3:
            psi[i, 12] = v2
            psi[i, 13] = ai
            psi[i, 14] = 1.0
            psi[i, 15] = zi
        u = zi - lc
        if u > 0.0:  # the aftbody's lateral area and its slope
            aft = c_aft * min(u, lp)
            daft = c_aft if u < lp else 0.0
            psi[i, 16] = aft
            psi[i, 17] = zi * aft
            psi[i, 18] = daft
            psi[i, 19] = zi * daft
    return psi


@njit(cache=True, nogil=True)
def _model(psi: Any, cells: Any, values: Any, i2: int, u2: Any, z2: Any, fr: Any, x: Any
           ) -> Any:  # pragma: no cover - compiled; run through model_accel
    rows = psi.shape[1]
    mx = np.zeros(rows)
    for k in range(cells.shape[0]):
        c = cells[k, 1]
        if c < 3:
            mx[cells[k, 0]] += values[k] * x[c]
    n = psi.shape[0]
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for r in range(rows):
            acc += psi[i, r] * mx[r]
        out[i] = acc
    e0, e1, d0, d1, s0, s1, c, ckg = fr[0], fr[1], fr[2], fr[3], fr[4], fr[5], fr[6], fr[7]
    for i in range(u2.shape[0]):
        u, z = u2[i], z2[i]
        le, ld, side = e0 + e1 * u, d0 + d1 * u, s0 + s1 * u
        f = side * np.sqrt(le * le + ld * ld)
        out[i2 + i] += c * f * x[1] + ckg * z * f * x[2]
    return out


def psi_columns(z: FloatArray, v: FloatArray, a: FloatArray, lc: float, lp: float, c_aft: float,
                stages: tuple[int, int, int]) -> FloatArray:
    """Psi (n x 23): the beta-independent columns of [B | dB/dz] at depths ``z`` (m), speeds ``v``
    and the added-mass acceleration ``a``, the stages starting at rows ``stages`` (1, 2, 3); the
    aftbody's area 2 pi r min(u, Lp) is ``c_aft`` min(u, Lp) (see onboard.analysis.normal)."""
    return cast(FloatArray, _psi(z, v, a, lc, lp, c_aft, *stages))


def model_accel(psi: FloatArray, cells: IntArray, values: FloatArray, i2: int, u2: FloatArray,
                z2: FloatArray, frustum: FloatArray, x: FloatArray) -> FloatArray:
    """B x (m/s^2 per unit probe mass) at every row from Psi and beta's ``values`` at ``cells``,
    A4's frustum term added on the stage-2 rows, which start at row ``i2``."""
    return cast(FloatArray, _model(psi, cells, values, i2, u2, z2, frustum, x))


def normal_step(p: FloatArray, q: FloatArray, cells: IntArray, values: FloatArray,
                psi2_w: FloatArray, u2: FloatArray, z2: FloatArray, w2: FloatArray,
                wy2: FloatArray, frustum: FloatArray) -> tuple[FloatArray, FloatArray]:
    """B^T W B (6 x 6) and B^T W y (6) of [B | dB/dz] at one beta: M (rows x 6) holds ``values``
    at ``cells`` (row, column pairs); P, q are the beta-independent sums Psi^T W Psi and Psi^T W y;
    the stage-2 rows (Psi W there, u = Z - Lc, Z, W, W y) carry A4's frustum term with the
    constants ``frustum`` = (e0, e1, d0, d1, s0, s1, K pi, K pi g K0) of its three lines in u."""
    g6, h6 = _step(p, q, cells, values, psi2_w, u2, z2, w2, wy2, frustum)
    return cast(FloatArray, g6), cast(FloatArray, h6)
