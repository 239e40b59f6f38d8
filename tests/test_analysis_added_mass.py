"""The added-mass term's dv/dt in the fit (BetaProblem.consistent_accel): the model's own, solved
with it, so the measured noise does not come back amplified by the added mass."""

from __future__ import annotations

import math

import numpy as np

from onboard.analysis.beta_problem import BetaProblem
from onboard.analysis.fitdata import FitData
from onboard.physics import Probe, Soil, simulate


def _loose_sand() -> tuple[Probe, Soil, FitData, np.ndarray]:
    """A wide cone into a loose sand on the Moon (beta 0.0137: the compacted zone reaches 8.5
    radii, its added mass 2.6x the probe's, as validation/cases/5151-058), sampled at 10 kHz."""
    probe = Probe(4.118, 0.0775, 43.72, 0.565, 0.447, 0.419)
    soil = Soil(1726.0, 0.0137, 0.0, 38.2)
    r = simulate(probe, soil, 6.13, 1.62, weight=True, dt_out_s=1e-4, rtol=1e-10)
    keep = slice(1, int(0.9 * r.t_s.size))
    a = r.specific_force_mps2[keep]
    data = FitData(r.t_s[keep], r.depth_m[keep], r.v_mps[keep], a, np.ones(a.size), a)
    return probe, soil, data, a


def test_the_consistent_acceleration_is_the_forward_models() -> None:
    probe, soil, data, a = _loose_sand()
    prob = BetaProblem(data, probe, 1.62, soil.rho0_kgm3)
    x = np.array([soil.rho0_kgm3 / (1 - soil.beta), 0.0,
                  soil.rho0_kgm3 * math.tan(math.radians(soil.phi_deg))])
    got = prob.consistent_accel(soil.beta, x)
    # measured: 1e-13 of the peak (the forward run solves the same balance at each state)
    assert np.max(np.abs(got - a)) < 1e-5 * np.max(a)


def test_noise_in_the_measured_acceleration_is_not_fed_back() -> None:
    """With 0.3 m/s^2 of noise in a_tilde the model fed it back (the old iteration) holds it times
    the added mass over the probe's, 2.6 here, and each pass multiplied it again; the consistent
    acceleration holds none."""
    probe, soil, data, a = _loose_sand()
    prob = BetaProblem(data, probe, 1.62, soil.rho0_kgm3)
    x = np.array([soil.rho0_kgm3 / (1 - soil.beta), 0.0,
                  soil.rho0_kgm3 * math.tan(math.radians(soil.phi_deg))])
    noisy = a + np.random.default_rng(7).normal(0.0, 0.3, a.size)
    prob.a_tilde = noisy
    fed_back = prob.model(soil.beta, x) - a
    late = data.depth_m > 2 * probe.cone_length_m
    # measured: 0.79 m/s^2 rms late in the penetration, 2.6x the noise
    assert float(np.std(fed_back[late])) > 2 * 0.3
    prob.a_tilde = noisy
    assert np.max(np.abs(prob.consistent_accel(soil.beta, x) - a)) < 1e-5 * np.max(a)
