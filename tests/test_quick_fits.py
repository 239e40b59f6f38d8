"""Quick fits of several laws sharing their bracketing grid give exactly the fits made one by one."""

from __future__ import annotations

import math

from onboard.analysis.fitdata import prepare
from onboard.analysis.inversion import StrengthLaw, invert, quick_fits
from onboard.analysis.kinematics import measure
from onboard.detect import DetectorConfig, detect_impacts
from onboard.physics import Probe, Soil
from sim_sitl.synth import synthesize

PROBE = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)


def test_shared_grid_fits_equal_separate_ones() -> None:
    laws = (StrengthLaw.FRICTIONAL, StrengthLaw.COHESIVE)
    for soil, v0, seed in ((Soil(1700.0, 0.03, 0.0, 44.0), 12.0, 11),
                           (Soil(1750.0, 0.02, 12e3, 0.0), 9.0, 12)):
        tr = synthesize(soil, PROBE, v0, seed=seed)
        imp = detect_impacts(tr.t_s, tr.accel_mps2, DetectorConfig())[0]
        m = measure(imp, 9.81, PROBE.cone_length_m)
        data = prepare(m.kinematics, PROBE, m.kinematics.accel_mps2)
        shared = quick_fits(data, PROBE, 9.81, laws)
        for law in laws:
            alone = invert(data, PROBE, 9.81, law, intervals=False)
            got = shared[law]
            assert got.success and alone.success
            for name in ("beta", "rho_f_kgm3", "sigma_c_pa", "phi_deg", "chi2"):
                a, b = getattr(got, name), getattr(alone, name)
                assert a == b or (math.isnan(a) and math.isnan(b)), (law, name, a, b)


def test_a_full_search_without_intervals_is_the_full_fit_less_its_profile() -> None:
    """invert(intervals=False, full_search=True), what the two-layer fit's lower layer takes: the
    fit invert(intervals=True) makes, to the last bit, with no intervals and no profile beyond
    the search; a quick fit (no full search) settles elsewhere."""
    for law, (soil, v0, seed) in ((StrengthLaw.FRICTIONAL, (Soil(1700.0, 0.03, 0.0, 44.0), 12.0, 11)),
                                  (StrengthLaw.COHESIVE, (Soil(1750.0, 0.02, 12e3, 0.0), 9.0, 12))):
        tr = synthesize(soil, PROBE, v0, seed=seed)
        imp = detect_impacts(tr.t_s, tr.accel_mps2, DetectorConfig())[0]
        m = measure(imp, 9.81, PROBE.cone_length_m)
        data = prepare(m.kinematics, PROBE, m.kinematics.accel_mps2)
        full = invert(data, PROBE, 9.81, law)
        searched = invert(data, PROBE, 9.81, law, intervals=False, full_search=True)
        quick = invert(data, PROBE, 9.81, law, intervals=False)
        assert full.intervals and not searched.intervals
        for name in ("beta", "rho_f_kgm3", "sigma_c_pa", "phi_deg", "chi2", "sigma_eff_mps2",
                     "contact_shift_m"):
            a, b = getattr(searched, name), getattr(full, name)
            assert a == b or (math.isnan(a) and math.isnan(b)), (law, name, a, b)
        assert quick.beta != full.beta
        assert searched.n_evals < full.n_evals  # the profile's evaluations are left out
