from __future__ import annotations

import io

import pytest

from onboard.physics import Probe, Soil
from onboard.recorder import ImpactRecord, write_impact
from onboard.recorder.sample_record import paper_record


@pytest.fixture
def paper_probe() -> Probe:
    return Probe(mass_kg=8.0, diameter_m=0.051, cone_half_angle_deg=30.0, aftbody_length_m=0.4,
                 friction_coefficient=0.3, k0=0.5)


@pytest.fixture
def paper_soil() -> Soil:
    return Soil(rho0_kgm3=1730.0, beta=0.016, sigma_c_pa=0.0, phi_deg=45.0)


@pytest.fixture(scope="module")
def record() -> ImpactRecord:
    """The paper case as a recorded impact (impact 42), for the recorder tests."""
    return paper_record(impact_id=42)


@pytest.fixture(scope="module")
def mcap_bytes(record: ImpactRecord) -> bytes:
    buf = io.BytesIO()
    write_impact(buf, record)
    return buf.getvalue()
