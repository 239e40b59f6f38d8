from __future__ import annotations

import pytest

from onboard.physics import Probe, Soil


@pytest.fixture
def paper_probe() -> Probe:
    return Probe(mass_kg=8.0, diameter_m=0.051, cone_half_angle_deg=30.0, aftbody_length_m=0.4,
                 friction_coefficient=0.3, k0=0.5)


@pytest.fixture
def paper_soil() -> Soil:
    return Soil(rho0_kgm3=1730.0, beta=0.016, sigma_c_pa=0.0, phi_deg=45.0)
