"""Appendix-A geometry of the compacted zone (model.md §5, reading ``paper``), vectorised over depth.

For a tip depth ``z_m`` (array, m) this gives, stage by stage:

* ``volume_m3``   V: compacted soil moving with the probe (added mass = rho_f V),
* ``flux_m2``     F: the v^2 (momentum-flux) area, dV/dZ plus the soil left behind,
* ``strength_area_m2`` A: the compacted/uncompacted interface where sigma_s acts,
* ``aft_area_m2`` the aftbody's lateral contact area 2 pi rp min(max(Z - Lc, 0), Lp),
* ``stage``       1..4 (0 before contact).

Every formula is the printed closed form (A1-A8) with the ambiguities decided as in model.md §6: k uses
cot(theta), the stage 2/3 boundary is at Lc/cos^2(theta), A7 takes the depth of C below the tip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from onboard.physics.params import Probe

FloatArray = NDArray[np.float64]
#: The formulas below take a Python float (fast scalar path for the ODE) or an array (the inversion).
Num = TypeVar("Num", float, FloatArray)


def _hypot(x: Num, y: Num) -> Num:
    return (x * x + y * y) ** 0.5  # type: ignore[no-any-return]


@dataclass(frozen=True, slots=True)
class Constants:
    """Scalars of the geometry that depend only on the probe and beta."""

    s: float  # sin(theta)
    c: float  # cos(theta)
    t: float  # tan(theta)
    q: float  # sqrt(beta)
    beta: float
    rp: float  # probe radius (m)
    lc: float  # cone length (m)
    lp: float  # aftbody length (m)
    z12: float  # stage 1/2 boundary, Lc (m)
    z23: float  # stage 2/3 boundary, Lc / cos^2 (m)
    z34: float  # stage 3/4 boundary, Lc + Lp (m)
    k: float  # rate of the D point, cot(theta)(1 - q)/q
    b1: float  # A1 coefficient: V_BCD1 = b1 Z^3
    v3: float  # A7, V_BCG3 (m^3)
    a3: float  # A8, A_BC3 (m^2)
    f3: float  # stage 3-4 growth area pi rp^2 (1/beta - 1) (m^2)
    a1c: float  # stage-1 strength area A2 = a1c Z^2 (every length in A2 is proportional to Z)
    v2c: tuple[float, float, float, float]  # stage-2 V as a cubic in u = Z - Lc (A3 is a cubic)
    f2c: tuple[float, float, float]  # stage-2 F_BCDG2 + F_DFG2 as a quadratic in u

    @classmethod
    def of(cls, probe: Probe, beta: float) -> Constants:
        th = probe.theta_rad
        s, c, t = math.sin(th), math.cos(th), math.tan(th)
        q = math.sqrt(beta)
        rp = probe.radius_m
        lc = rp / t
        lp = probe.aftbody_length_m
        k = (c / s) * (1.0 - q) / q
        # (A1) in the printed grouping: (pi s^2/3) [1/beta - (q - s^2)/(q c^2)]
        b1 = (math.pi * s * s / 3.0) * (1.0 / beta - (q - s * s) / (q * c * c))
        rmax = rp / q
        z_c = (lc / (c * c)) * (1.0 - s * s / q)  # height of the stage-3 rim C above the tip (signed)
        z3_depth = -z_c  # (A7) uses the depth of C below the tip
        v3 = (math.pi / 3.0) * (lc * (rmax * rmax + rmax * rp) + z3_depth * (rp * rp + rmax * rp))
        a3 = math.pi * rmax * math.sqrt(rmax * rmax + z_c * z_c)
        f3 = math.pi * rp * rp * (1.0 / beta - 1.0)
        # A2, A3 and A5 + A6 are exact polynomials in Z (all the points move linearly with Z): build
        # their coefficients once per beta, so that the hot path is a few multiply-adds per sample.
        # tests/test_physics_geometry.py checks them against the printed closed forms A1-A8.
        ar, a3z, a4z = s * c / q, 1.0 - s * s / q, s * s / q  # r_beta, Z3, Z4 per unit Z
        a1c = math.pi * ar * math.hypot(ar, a3z) + math.pi * (t + ar) * math.hypot(t - ar, a4z)
        v2c, f2c = _stage2_polynomials(rp, lc, q, k, ar, a3z)
        return cls(s, c, t, q, beta, rp, lc, lp, lc, lc / (c * c), lc + lp, k, b1, v3, a3, f3, a1c,
                   v2c, f2c)


def _stage2_polynomials(rp: float, lc: float, q: float, k: float, ar: float, a3z: float
                        ) -> tuple[tuple[float, float, float, float], tuple[float, float, float]]:
    """V_BCDG2 (A3) as a cubic and F_BCDG2 + F_DFG2 (A5 + A6) as a quadratic in u = Z - Lc, from the
    points of A3, each linear in u: r_beta = ar (Lc + u), Z3 = a3z (Lc + u) (rim C),
    r_beta1 = rp + k u, Z1 = Lc + (1 - 1/q) u (point D), L_HI = (1 - q)/q u. Plain scalar arithmetic:
    it runs once per trial beta of the inversion. Each product (e0 + e1 u)(c0 + c1 u + c2 u^2) is
    written out in ascending powers of u."""
    p3 = math.pi / 3.0
    a0, a1 = ar * lc, ar  # r_beta
    g0, g1 = a3z * lc, a3z  # Z3
    # cone BC: Z3 r_beta^2
    c0, c1, c2 = a0 * a0, 2 * a0 * a1, a1 * a1
    cone = (g0 * c0, g0 * c1 + g1 * c0, g0 * c2 + g1 * c1, g1 * c2)
    # frustum CD: (Z1 - Z3)(r_beta^2 + r_beta1^2 + r_beta r_beta1)
    e0, e1 = lc - g0, (1.0 - 1.0 / q) - g1
    c0 = a0 * a0 + rp * rp + a0 * rp
    c1 = 2 * a0 * a1 + 2 * rp * k + a0 * k + a1 * rp
    c2 = a1 * a1 + k * k + a1 * k
    frustum = (e0 * c0, e0 * c1 + e1 * c0, e0 * c2 + e1 * c1, e1 * c2)
    # ring DG: L_HI (rp^2 + r_beta1^2 + rp r_beta1) = L_HI (3 rp^2 + 3 rp k u + k^2 u^2)
    h1 = (1.0 - q) / q
    ring = (0.0, h1 * 3 * rp * rp, h1 * 3 * rp * k, h1 * k * k)
    v0 = p3 * (cone[0] + frustum[0] + ring[0]) - p3 * lc * rp * rp
    v1 = p3 * (cone[1] + frustum[1] + ring[1])
    v2 = p3 * (cone[2] + frustum[2] + ring[2])
    v3 = p3 * (cone[3] + frustum[3] + ring[3])
    # DFG: u (pi/3)(rp^2 + rp r_beta1 + r_beta1^2) - pi rp^2 u, the soil left behind
    t1 = v1 + p3 * 3 * rp * rp - math.pi * rp * rp
    t2 = v2 + p3 * 3 * rp * k
    t3 = v3 + p3 * k * k
    # F = d(V + V_DFG)/du = d/dZ
    return (v3, v2, v1, v0), (3 * t3, 2 * t2, t1)


@dataclass(frozen=True, slots=True)
class Geometry:
    """Geometry arrays at each depth (see the module docstring for units)."""

    stage: NDArray[np.int8]
    volume_m3: FloatArray
    flux_m2: FloatArray
    strength_area_m2: FloatArray
    aft_area_m2: FloatArray


def _rim(z: Num, k: Constants) -> tuple[Num, Num]:
    """Stage 1-2 rim C: radius r_beta and signed height Z3 above the tip."""
    return z * (k.s * k.c / k.q), z * (1.0 - k.s * k.s / k.q)


def a2_strength_area(z: Num, k: Constants) -> Num:
    """(A2) stage-1 strength area: cone BC plus frustum CE."""
    r_b, z3 = _rim(z, k)
    r_b2 = z * k.t
    z4 = z * (k.s * k.s / k.q)
    return math.pi * r_b * _hypot(r_b, z3) + math.pi * (r_b2 + r_b) * _hypot(r_b2 - r_b, z4)


def _stage2_points(z: Num, k: Constants) -> tuple[Num, Num, Num, Num, Num]:
    r_b, z3 = _rim(z, k)
    u = z - k.lc
    r_b1 = k.rp + u * k.k
    z1 = z - u / k.q
    l_hi = u * (1.0 - k.q) / k.q
    return r_b, z3, r_b1, z1, l_hi


def a3_volume(z: Num, k: Constants) -> Num:
    """(A3) V_BCDG2, the stage-2 moving volume (m^3)."""
    r_b, z3, r_b1, z1, l_hi = _stage2_points(z, k)
    p3 = math.pi / 3.0
    return (
        p3 * z3 * r_b * r_b
        + p3 * (z1 - z3) * (r_b * r_b + r_b1 * r_b1 + r_b * r_b1)
        + p3 * l_hi * (k.rp * k.rp + r_b1 * r_b1 + k.rp * r_b1)
        - p3 * k.lc * k.rp * k.rp
    )


def a4_strength_area(z: Num, k: Constants) -> Num:
    """(A4) A_BCD2: cone BC plus frustum CD."""
    r_b, z3, r_b1, z1, _ = _stage2_points(z, k)
    return math.pi * r_b * _hypot(r_b, z3) + math.pi * (r_b1 + r_b) * _hypot(r_b1 - r_b, z1 - z3)


def _dfg_brace(z: Num, k: Constants) -> Num:
    """The brace shared by A5's last group and A6: d/dZ of (Z - Lc)(rp^2 + rp r_b1 + r_b1^2)."""
    rp, lc, kk = k.rp, k.lc, k.k
    return (
        2 * rp * rp
        + 2 * rp * (2 * z - lc) * kk
        + (3 * z * z - 4 * z * lc + lc * lc) * kk * kk
        + (rp * rp + rp * (2 * z - lc) * kk)
        - lc * (2 * rp * kk + (2 * z - 2 * lc) * kk * kk + rp * kk)
    )


def a5_flux(z: Num, k: Constants) -> Num:
    """(A5) F_BCDG2 = dV_BCDG2/dZ, term by term as printed (with the decided readings)."""
    s2c2_b = (k.s * k.c) ** 2 / k.beta
    sc_q = k.s * k.c / k.q
    rp, lc, kk, q = k.rp, k.lc, k.k, k.q
    g1 = math.pi * z * z * (1.0 - k.s * k.s / q) * s2c2_b
    inner_a = 2 * z * s2c2_b + 2 * rp * kk + (2 * z - 2 * lc) * kk * kk + sc_q * (rp + (2 * z - lc) * kk)
    inner_b = (
        3 * z * z * s2c2_b
        + rp * rp
        + 2 * rp * (2 * z - lc) * kk
        + (3 * z * z - 4 * z * lc + lc * lc) * kk * kk
        + sc_q * (2 * z * rp + (3 * z * z - 2 * z * lc) * kk)
    )
    g2 = (math.pi / 3.0) * (
        lc * (1.0 + (1.0 - q) / q) * inner_a - ((1.0 - q) / q + (1.0 - k.s * k.s / q)) * inner_b
    )
    g3 = (math.pi / 3.0) * _dfg_brace(z, k) * (1.0 - q) / q
    return g1 + g2 + g3


def a6_flux_left_behind(z: Num, k: Constants) -> Num:
    """(A6) F_DFG2: d/dZ of the compacted soil D-F-G left around the aftbody in stage 2."""
    return (math.pi / 3.0) * _dfg_brace(z, k) - math.pi * k.rp * k.rp


def dfg_volume(z: Num, k: Constants) -> Num:
    """Volume of the triangle D-F-G revolved (m^3); A6 is its derivative."""
    u = z - k.lc
    r_b1 = k.rp + u * k.k
    return (math.pi / 3.0) * u * (k.rp**2 + k.rp * r_b1 + r_b1**2) - math.pi * k.rp**2 * u


def geometry(z_m: ArrayLike, probe: Probe, beta: float, k: Constants | None = None) -> Geometry:
    """Stage geometry at tip depths ``z_m`` (m, positive down) for compaction ``beta``.

    ``k`` may pass precomputed constants (the inversion reuses them across many calls)."""
    z = np.atleast_1d(np.asarray(z_m, dtype=np.float64))
    if k is None:
        k = Constants.of(probe, beta)
    stage = np.searchsorted(np.array([0.0, k.z12, k.z23, k.z34]), z, side="left").astype(np.int8)
    s1, s2 = stage == 1, stage == 2
    u = z - k.lc
    c3, c2, c1, c0 = k.v2c
    f2, f1, f0 = k.f2c
    zz = z * z
    vol = np.where(s1, k.b1 * zz * z, np.where(s2, ((c3 * u + c2) * u + c1) * u + c0, k.v3))
    flux = np.where(s1, 3.0 * k.b1 * zz, np.where(s2, (f2 * u + f1) * u + f0, k.f3))
    area = np.where(s1, k.a1c * zz, k.a3)
    if s2.any():
        area[s2] = a4_strength_area(z[s2], k)
    before = stage == 0
    if before.any():
        vol[before] = flux[before] = area[before] = 0.0
    aft = (2.0 * math.pi * k.rp) * np.clip(u, 0.0, k.lp)
    return Geometry(stage, vol, flux, area, aft)


def geometry_at(z: float, k: Constants) -> tuple[float, float, float, float]:
    """Scalar (V, F, A, A_aft) at one depth, for the ODE right-hand side (no array overhead)."""
    if z <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    aft = 2.0 * math.pi * k.rp * min(max(z - k.lc, 0.0), k.lp)
    if z <= k.z12:
        return k.b1 * z**3, 3.0 * k.b1 * z * z, a2_strength_area(z, k), 0.0
    if z <= k.z23:
        return a3_volume(z, k), a5_flux(z, k) + a6_flux_left_behind(z, k), a4_strength_area(z, k), aft
    return k.v3, k.f3, k.a3, aft
