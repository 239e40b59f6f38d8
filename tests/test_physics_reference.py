"""The forward model against the reference numbers of model.md §9 (paper case, reading `paper`)."""

from __future__ import annotations

import pytest

from onboard.physics import Probe, Soil, simulate


def test_paper_case_depth_peak_shares(paper_probe: Probe, paper_soil: Soil) -> None:
    r = simulate(paper_probe, paper_soil, 15.2, 9.81, weight=False)
    assert r.stopped
    assert r.penetration_depth_m == pytest.approx(0.290, abs=0.002)
    assert r.peak_decel_g == pytest.approx(142.0, abs=3.0)
    sh = r.shares_impulse
    assert sh.inertia == pytest.approx(0.55, abs=0.02)
    assert sh.friction == pytest.approx(0.35, abs=0.02)
    assert sh.strength == pytest.approx(0.10, abs=0.02)
    # §9 summary: stop at 98.7 ms, peak at Z = 0.0488 m, t = 3.3 ms; work shares 0.631/0.344/0.025
    assert r.duration_s == pytest.approx(0.0987, abs=0.0005)
    assert r.depth_peak_m == pytest.approx(0.0488, abs=0.0005)
    assert r.t_peak_s == pytest.approx(3.34e-3, abs=0.1e-3)
    assert r.shares_work.inertia == pytest.approx(0.631, abs=0.005)
    assert r.shares_work.strength == pytest.approx(0.025, abs=0.003)
    assert r.shares_peak.inertia == pytest.approx(0.655, abs=0.005)


def test_stage_entries_match_reference(paper_probe: Probe, paper_soil: Soil) -> None:
    r = simulate(paper_probe, paper_soil, 15.2, 9.81, weight=False)
    e2, e3 = r.stage_entries[1], r.stage_entries[2]
    assert (e2.stage, e3.stage) == (2, 3)
    assert e2.t_s == pytest.approx(2.99e-3, abs=0.02e-3)
    assert e2.v_mps == pytest.approx(13.57, abs=0.01)
    assert e3.depth_m == pytest.approx(0.0589, abs=0.0001)
    assert e3.v_mps == pytest.approx(12.00, abs=0.01)
    assert len(r.stage_entries) == 3  # stage 4 is never reached


# model.md §9, `paper`, Lp = 0.4, Euler dt = 2e-6 (converged to ~1e-5 m)
BETA_SWEEP = [(0.26, 1.501), (0.20, 1.325), (0.14, 1.099), (0.10, 0.908), (0.06, 0.665),
              (0.016, 0.290)]


@pytest.mark.parametrize(("beta", "depth_m"), BETA_SWEEP)
def test_beta_sweep_within_one_percent(paper_probe: Probe, beta: float, depth_m: float) -> None:
    r = simulate(paper_probe, Soil(1730.0, beta, 0.0, 45.0), 15.2, 9.81, weight=False)
    assert r.penetration_depth_m == pytest.approx(depth_m, rel=0.01)


PEAKS_G = [(0.26, 14.6), (0.20, 18.7), (0.14, 26.1), (0.10, 35.4), (0.06, 55.0)]


@pytest.mark.parametrize(("beta", "peak_g"), PEAKS_G)
def test_beta_sweep_peaks(paper_probe: Probe, beta: float, peak_g: float) -> None:
    r = simulate(paper_probe, Soil(1730.0, beta, 0.0, 45.0), 15.2, 9.81, weight=False)
    assert r.peak_decel_g == pytest.approx(peak_g, rel=0.01)


def test_weight_on(paper_probe: Probe, paper_soil: Soil) -> None:
    r = simulate(paper_probe, paper_soil, 15.2, 9.81, weight=True)
    assert r.penetration_depth_m == pytest.approx(0.308, abs=0.003)


@pytest.mark.parametrize(("lp", "depth_m"), [(0.3, 0.290), (0.5, 0.290)])
def test_depth_independent_of_lp_at_small_beta(paper_soil: Soil, lp: float, depth_m: float) -> None:
    probe = Probe(8.0, 0.051, 30.0, lp, 0.3, 0.5)
    assert simulate(probe, paper_soil, 15.2, 9.81, weight=False).penetration_depth_m == \
        pytest.approx(depth_m, abs=0.001)


def test_sensitivities(paper_soil: Soil) -> None:
    # model.md §9 "Sensitivity of depth": mu = 0.4 -> 0.271 m, K0 = 1.0 -> 0.259 m, v0 15.0 -> 0.289
    mu04 = Probe(8.0, 0.051, 30.0, 0.4, 0.4, 0.5)
    k01 = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 1.0)
    assert simulate(mu04, paper_soil, 15.2, weight=False).penetration_depth_m == \
        pytest.approx(0.271, abs=0.001)
    assert simulate(k01, paper_soil, 15.2, weight=False).penetration_depth_m == \
        pytest.approx(0.259, abs=0.001)


def test_depth_converged_to_a_tenth_of_a_millimetre(paper_probe: Probe, paper_soil: Soil) -> None:
    loose = simulate(paper_probe, paper_soil, 15.2, weight=False, rtol=1e-6).penetration_depth_m
    tight = simulate(paper_probe, paper_soil, 15.2, weight=False, rtol=1e-12).penetration_depth_m
    assert abs(loose - tight) < 1e-4
    # §9 time-step convergence: Euler 2e-7 and RK4 1e-6 give 0.289746 / 0.289745 m
    assert tight == pytest.approx(0.289745, abs=2e-6)


def test_lunar_gravity_penetrates_deeper_than_earth(paper_probe: Probe, paper_soil: Soil) -> None:
    # Overburden strength scales with g: on the Moon the same sand is weaker.
    earth = simulate(paper_probe, paper_soil, 15.2, 9.81, weight=True).penetration_depth_m
    moon = simulate(paper_probe, paper_soil, 15.2, 1.62, weight=True).penetration_depth_m
    assert moon > earth
