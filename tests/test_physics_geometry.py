"""Appendix-A geometry: closed forms against polygons of revolution, derivatives, continuity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from onboard.physics import Probe, Soil, geometry
from onboard.physics.force import axial_factor, force_basis, resisting_force_n
from onboard.physics.geometry import (
    Constants,
    a3_volume,
    a5_flux,
    a6_flux_left_behind,
    dfg_volume,
)

THETAS = [20.0, 30.0, 45.0]
BETAS = [0.26, 0.06, 0.016]


def probe_at(theta_deg: float) -> Probe:
    return Probe(8.0, 0.051, theta_deg, 0.4, 0.3, 0.5)


def revolve(pts: list[tuple[float, float]]) -> float:
    """Signed volume of revolution of a closed polygon (r, z): (pi/3) sum dz (r_i^2 + r_i r_j + r_j^2)."""
    vol = 0.0
    for (r1, z1), (r2, z2) in zip(pts, pts[1:] + pts[:1], strict=True):
        vol += (z2 - z1) * (r1 * r1 + r1 * r2 + r2 * r2)
    return abs(math.pi / 3.0 * vol)


def points(k: Constants, z: float) -> dict[str, tuple[float, float]]:
    s, c, q = k.s, k.c, k.q
    pts = {"B": (0.0, 0.0), "G": (k.rp, k.lc), "C": (z * s * c / q, z * (1 - s * s / q)),
           "E": (z * k.t, z), "F": (k.rp, z)}
    u = z - k.lc
    pts["D"] = (k.rp + u * k.k, k.lc - u * (1 / q - 1))
    return pts


@pytest.mark.parametrize("theta", THETAS)
@pytest.mark.parametrize("beta", BETAS)
def test_a1_is_triangle_bce(theta: float, beta: float) -> None:
    k = Constants.of(probe_at(theta), beta)
    z = 0.6 * k.lc
    p = points(k, z)
    assert k.b1 * z**3 == pytest.approx(revolve([p["B"], p["C"], p["E"]]), rel=1e-10)


@pytest.mark.parametrize("theta", THETAS)
@pytest.mark.parametrize("beta", BETAS)
def test_a3_is_polygon_bcdg_and_a7_triangle_bcg(theta: float, beta: float) -> None:
    k = Constants.of(probe_at(theta), beta)
    z = 0.5 * (k.z12 + k.z23)
    p = points(k, z)
    assert a3_volume(z, k) == pytest.approx(revolve([p["B"], p["C"], p["D"], p["G"]]), rel=1e-10)
    c3 = (k.rp / k.q, (k.lc / k.c**2) * (1 - k.s**2 / k.q))
    assert k.v3 == pytest.approx(revolve([p["B"], c3, p["G"]]), rel=1e-10)
    assert k.v3 == pytest.approx(math.pi / 3 * ((k.rp / k.q) ** 2 - k.rp**2) * k.lc / k.c**2,
                                 rel=1e-12)


@pytest.mark.parametrize("theta", THETAS)
@pytest.mark.parametrize("beta", BETAS)
def test_a5_a6_are_finite_differences(theta: float, beta: float) -> None:
    k = Constants.of(probe_at(theta), beta)
    h = 1e-7
    for z in np.linspace(k.z12 + 1e-5, k.z23 - 1e-5, 7):
        fd5 = (a3_volume(z + h, k) - a3_volume(z - h, k)) / (2 * h)
        fd6 = (dfg_volume(z + h, k) - dfg_volume(z - h, k)) / (2 * h)
        scale = k.rp**2
        assert a5_flux(z, k) == pytest.approx(fd5, abs=1e-6 * scale, rel=1e-6)
        assert a6_flux_left_behind(z, k) == pytest.approx(fd6, abs=1e-6 * scale, rel=1e-6)


@pytest.mark.parametrize("theta", THETAS)
@pytest.mark.parametrize("beta", BETAS)
def test_v_f_a_continuous_at_stage_boundaries(theta: float, beta: float) -> None:
    probe = probe_at(theta)
    k = Constants.of(probe, beta)
    eps = 1e-10
    for zb in (k.z12, k.z23, k.z34):
        g = geometry([zb - eps, zb + eps], probe, beta)
        for arr in (g.volume_m3, g.flux_m2, g.strength_area_m2, g.aft_area_m2):
            assert arr[0] == pytest.approx(arr[1], rel=1e-6, abs=1e-9)
        assert g.stage[1] == g.stage[0] + 1


def test_force_continuous_with_reference_values(paper_probe: Probe, paper_soil: Soil) -> None:
    # model.md §6.3: at v = 15 m/s, beta = 0.016, Lp = 0.4, the force on the probe Mp R'/M_eff is
    # 13155 N at 1|2, 15699 N at 2|3 and 16032 N at 3|4, equal on both sides.
    probe, soil = paper_probe, paper_soil
    k = Constants.of(probe, soil.beta)
    kk, s = axial_factor(probe), math.sin(probe.theta_rad)
    for zb, expected in ((k.z12, 13155.0), (k.z23, 15699.0), (k.z34, 16032.0)):
        z = np.array([zb * (1 - 1e-12), zb * (1 + 1e-12)])
        g = geometry(z, probe, soil.beta)
        m_eff = probe.mass_kg + kk * soil.rho_f_kgm3 * s * g.volume_m3
        r_static = resisting_force_n(z, [15.0, 15.0], [0.0, 0.0], probe, soil, 9.81)
        force = probe.mass_kg * r_static / m_eff
        assert force[0] == pytest.approx(expected, rel=2e-4)
        assert force[1] == pytest.approx(force[0], rel=1e-8)


def test_stage3_geometry_numbers(paper_probe: Probe) -> None:
    k = Constants.of(paper_probe, 0.016)
    assert k.rp / k.q == pytest.approx(0.2016, abs=1e-4)
    assert (k.lc / k.c**2) * (1 - k.s**2 / k.q) == pytest.approx(-0.0575, abs=1e-4)
    assert k.v3 == pytest.approx(2.466e-3, rel=1e-3)
    assert k.a3 == pytest.approx(0.1328, abs=1e-4)
    assert k.f3 == pytest.approx(0.1256, abs=1e-4)


def test_force_basis_is_linear_in_parameters(paper_probe: Probe) -> None:
    rng = np.random.default_rng(1)
    z = rng.uniform(0, 0.6, 500)
    v = rng.uniform(0, 15, 500)
    a = rng.uniform(-1500, 0, 500)
    soil = Soil(1600.0, 0.05, 12000.0, 30.0)
    b = force_basis(z, v, a, paper_probe, soil.beta, 3.71)
    direct = resisting_force_n(z, v, a, paper_probe, soil, 3.71)
    coef = [soil.rho_f_kgm3, soil.sigma_c_pa, soil.rho0_kgm3 * soil.tan_phi]
    np.testing.assert_allclose(b @ coef, direct, rtol=1e-12)
    assert b.shape == (500, 3)


@pytest.mark.parametrize("theta", THETAS)
@pytest.mark.parametrize("beta", BETAS)
def test_fast_path_equals_printed_closed_forms(theta: float, beta: float) -> None:
    # geometry() evaluates A2, A3 and A5 + A6 as polynomials; they must equal the printed forms.
    probe = probe_at(theta)
    k = Constants.of(probe, beta)
    from onboard.physics.geometry import a2_strength_area, geometry_at
    z = np.linspace(1e-4, k.z34 + 0.1, 2001)
    g = geometry(z, probe, beta)
    ref = np.array([geometry_at(float(x), k) for x in z])
    np.testing.assert_allclose(g.volume_m3, ref[:, 0], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(g.flux_m2, ref[:, 1], rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(g.strength_area_m2, ref[:, 2], rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(g.aft_area_m2, ref[:, 3], rtol=1e-12)
    s1 = z <= k.z12
    np.testing.assert_allclose(g.strength_area_m2[s1], a2_strength_area(z[s1], k), rtol=1e-12)
