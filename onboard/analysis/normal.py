"""Normal equations of the linear soil model at any beta, from sums that do not depend on beta (pure).

With beta fixed, the soil's specific force is B(beta) x (onboard.physics.force.force_basis, per unit
probe mass) and the fit needs only the weighted sums B^T W B and B^T W y, together with the same sums
for dB/dz when the contact shift is free. Almost all of B is a fixed function of the data times a
coefficient of beta: by stage, the geometry is a polynomial in depth (stage 1), a polynomial in
u = Z - Lc (stage 2 volume and flux) or a constant (stages 3 and 4), and the aftbody area does not
depend on beta at all. So

    [B | dB/dz] = Psi M(beta) + E(beta)

where the 20 columns of Psi are functions of the data only (built once per data set), M is a 20 x 6
matrix of beta's coefficients, and E holds the one part that is not a polynomial, the stage-2 strength
area A4, on the few stage-2 rows. The sums then cost a few 20 x 20 products per beta instead of a pass
over every fit point. Units: SI; the basis is per unit probe mass (m/s^2 per unit parameter).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from onboard.physics.force import axial_factor
from onboard.physics.geometry import Constants
from onboard.physics.params import Probe

FloatArray = NDArray[np.float64]

_M_ROWS = 20
#: (row of Psi, column of [B | dB/dz]) of each entry that NormalSums.normal sets in M, in its order.
_M_CELLS = (
    (0, 0), (5, 0), (6, 0), (7, 0), (8, 0), (9, 0), (10, 0), (11, 0), (12, 0), (13, 0),
    (3, 3), (5, 3), (6, 3), (8, 3), (9, 3), (10, 3),
    (1, 1), (14, 1), (16, 1), (2, 2), (15, 2), (17, 2), (4, 4), (18, 4), (1, 5), (14, 5), (16, 5),
    (19, 5),
)  # fmt: skip
_M_INDEX = np.array([r * 6 + c for r, c in _M_CELLS])


class NormalSums:
    """The beta-independent part for depths ``z_m`` (increasing), speeds ``v_mps``, the added-mass
    acceleration ``dvdt_mps2``, weights ``w`` and the fitted specific force ``y_mps2``."""

    def __init__(self, z_m: FloatArray, v_mps: FloatArray, dvdt_mps2: FloatArray, w: FloatArray,
                 y_mps2: FloatArray, probe: Probe, gravity_mps2: float) -> None:
        th = probe.theta_rad
        lc = probe.cone_length_m
        self.probe = probe
        self._kk = axial_factor(probe)
        self._s = math.sin(th)
        self._kg = probe.k0 * gravity_mps2
        z23 = lc / math.cos(th) ** 2
        i1, i2, i3 = (int(i) for i in np.searchsorted(z_m, (0.0, lc, z23), side="right"))
        z, v2, a = z_m, v_mps * v_mps, dvdt_mps2
        n = z.size
        psi = np.zeros((n, _M_ROWS))
        s1 = slice(i1, i2)
        z1, zz1 = z[s1], z[s1] * z[s1]
        psi[s1, 0] = 3.0 * zz1 * v2[s1] + zz1 * z1 * a[s1]  # F v^2 + V dv/dt per unit b1
        psi[s1, 1] = zz1
        psi[s1, 2] = zz1 * z1
        psi[s1, 3] = 6.0 * z1 * v2[s1] + 3.0 * zz1 * a[s1]  # its d/dz
        psi[s1, 4] = z1
        s2 = slice(i2, i3)
        u2 = z[s2] - lc
        for p in range(3):
            psi[s2, 5 + p] = u2**p * v2[s2]
        for p in range(4):
            psi[s2, 8 + p] = u2**p * a[s2]
        s3 = slice(i3, None)
        psi[s3, 12] = v2[s3]
        psi[s3, 13] = a[s3]
        psi[s3, 14] = 1.0
        psi[s3, 15] = z[s3]
        u = z - lc
        lp = probe.aftbody_length_m
        aft = (2.0 * math.pi * probe.radius_m) * np.clip(u, 0.0, lp)
        daft = np.where((u > 0.0) & (u < lp), 2.0 * math.pi * probe.radius_m, 0.0)
        psi[:, 16] = aft
        psi[:, 17] = z * aft
        psi[:, 18] = daft
        psi[:, 19] = z * daft
        psi_w = psi * w[:, None]
        self._p = psi.T @ psi_w
        self._q = psi_w.T @ y_mps2
        # stage 2, for the strength area A4 (not a polynomial)
        self._u2 = u2
        self._z2 = z[s2]
        self._w2 = w[s2]
        self._y2 = y_mps2[s2]
        self._psi2_w = psi_w[s2]

    def normal(self, k: Constants) -> tuple[FloatArray, FloatArray]:
        """B^T W B and B^T W y for [B | dB/dz] at the beta of ``k``: a 6 x 6 matrix and a 6-vector
        (the columns of B per unit rho_f, sigma_c and rho0 tan(phi), then their depth derivatives)."""
        mp = self.probe.mass_kg
        mu = self.probe.friction_coefficient / mp
        k0 = self._kk * self._s / mp  # inertia: K sin(theta) (F v^2 + V dv/dt)
        k1 = self._kk / mp  # strength area: K A
        kg = self._kg
        c3, c2, c1, c0 = k.v2c
        f2, f1, f0 = k.f2c
        s1, s3 = k1 * k.a1c, k1 * k.a3
        m = np.zeros(_M_ROWS * 6)
        # one scatter into M (row-major, 6 columns): see _M_INDEX for where each value goes
        m[_M_INDEX] = (
            # B0 (rho_f): K sin(theta) (F v^2 + V dv/dt), stage by stage; then its slope
            k0 * k.b1, k0 * f0, k0 * f1, k0 * f2, k0 * c0, k0 * c1, k0 * c2, k0 * c3, k0 * k.f3,
            k0 * k.v3,
            k0 * k.b1, k0 * f1, 2.0 * k0 * f2, k0 * c1, 2.0 * k0 * c2, 3.0 * k0 * c3,
            # B1 (sigma_c): K A + mu A_aft; B2 (rho0 tan phi) = K0 g Z B1; their slopes
            s1, s3, mu, kg * s1, kg * s3, kg * mu, 2.0 * s1, mu, 3.0 * kg * s1, kg * s3, kg * mu, kg * mu,
        )  # fmt: skip
        m6 = m.reshape(_M_ROWS, 6)
        g6: FloatArray = m6.T @ self._p @ m6
        h6: FloatArray = m6.T @ self._q
        if self._z2.size:
            e = self._stage2_area(k, k1, kg)
            cross = m6.T @ (self._psi2_w.T @ e)
            g6 += cross + cross.T + e.T @ (e * self._w2[:, None])
            h6 += e.T @ (self._w2 * self._y2)
        return g6, h6

    def _stage2_area(self, k: Constants, k1: float, kg: float) -> FloatArray:
        """The A4 parts of B1, B2 and their slopes on the stage-2 rows, as columns 1, 2, 4, 5 of
        [B | dB/dz] (n2 x 6).

        A4 = pi r_beta sqrt(r_beta^2 + Z3^2) + pi (r_beta1 + r_beta) sqrt((r_beta1 - r_beta)^2 +
        (Z1 - Z3)^2), every point linear in u: the cone term is a1 Z^2, the frustum term
        pi (s0 + s1 u) sqrt(Q(u)) with Q quadratic."""
        ar, a3z = k.s * k.c / k.q, 1.0 - k.s * k.s / k.q
        lc, rp = k.lc, k.rp
        e0, e1 = rp - ar * lc, k.k - ar  # r_beta1 - r_beta
        d0, d1 = lc * (1.0 - a3z), (1.0 - 1.0 / k.q) - a3z  # Z1 - Z3
        s0, s1 = rp + ar * lc, k.k + ar  # r_beta1 + r_beta
        a1 = math.pi * ar * math.hypot(ar, a3z)
        u, z = self._u2, self._z2
        lin_e, lin_d = e0 + e1 * u, d0 + d1 * u
        root = np.sqrt(lin_e * lin_e + lin_d * lin_d)
        side = s0 + s1 * u
        area = a1 * z * z + math.pi * side * root
        slope = 2.0 * a1 * z + math.pi * (s1 * root + side * (e1 * lin_e + d1 * lin_d) / root)
        out = np.zeros((u.size, 6))
        out[:, 1] = k1 * area
        out[:, 2] = kg * z * out[:, 1]
        out[:, 4] = k1 * slope
        out[:, 5] = kg * (z * out[:, 4] + out[:, 1])
        return out
