"""Accuracy of the whole analysis on a fixed, seeded set of 100 synthetic impacts (issue 3 §6).

The set spreads over every preset, probes of 2-20 kg, 0.03-0.08 m and 20-45 deg, impact speeds of
3-20 m/s and Earth, Moon and Mars gravity; preset soils are jittered so no two are alike. The table of
errors is printed (run with -s to see it). The interval floors of onboard.analysis.inversion were
calibrated on a different seed of the same generator (777), not on this set (2026).
"""

from __future__ import annotations

import functools

import pytest
from accuracy_set import Scores, make_cases, run_case, score

N_TRACES = 100


@functools.cache
def _scores(rho0_known: bool) -> Scores:
    return score([run_case(c, rho0_known=rho0_known) for c in make_cases(N_TRACES, seed=2026)])


def test_accuracy_with_rho0_unknown() -> None:
    s = _scores(False)
    print("\n-- rho0 unknown --\n" + s.table())
    assert s.n >= 100
    assert s.class_accuracy >= 0.95
    e = s.median_error
    assert e["impact velocity"] <= 0.005
    assert e["penetration depth"] <= 0.005
    assert e["rho_f"] <= 0.10
    assert e["sigma_c (cohesive)"] <= 0.10
    assert e["phi (frictional)"] <= 2.0
    assert e["grain size (gravel)"] <= 0.15
    # measured 98.3 % each (95 % while a mixed soil's rho_f was held at the dry packing, whose
    # cap clipped the profile's upper side): these traces lack the model error the intervals
    # carry for the independent ones (validation/), where the same change took them from
    # 84-86 % to 87-88 %; the ceiling is a step above the 98 %
    for name in ("rho_f", "rho0", "beta"):
        assert 0.80 <= s.coverage[name] <= 0.99, (name, s.coverage[name])
    # sigma_c's and phi's intervals carry the model error the independent traces of validation/
    # show with the constants stated exact (analysis/beta_profile.py), which these traces, from the
    # model the analysis fits, do not have: measured 100 % each (90 % without it)
    for name in ("sigma_c (cohesive)", "phi (frictional)"):
        assert s.coverage[name] >= 0.80, (name, s.coverage[name])


def test_accuracy_with_rho0_given() -> None:
    s = _scores(True)
    print("\n-- rho0 given --\n" + s.table())
    assert s.class_accuracy >= 0.95
    assert s.median_error["rho_f"] <= 0.02
    assert s.median_error["sigma_c (cohesive)"] <= 0.10
    # rho_f and beta are the quantities knowing rho0 sharpens; their intervals must still hold.
    # They carry the model error that validation/'s independent traces show (analysis/
    # beta_profile.py: 0.5 % of beta, 0.1 % of rho_f), which these, from the model the analysis
    # fits, do not have: measured 100 % both (97 % without it)
    for name in ("rho_f", "beta"):
        assert s.coverage[name] >= 0.80, (name, s.coverage[name])
    # sigma_c and phi become so sharp that their intervals are conservative: never below 80 %
    for name in ("sigma_c (cohesive)", "phi (frictional)"):
        assert s.coverage[name] >= 0.80


def test_intervals_say_rho0_matters() -> None:
    """With rho0 unknown only rho0/beta is sharp: the rho_f intervals must be much wider than with
    rho0 given, and honestly so (they hold the truth in both cases)."""
    cases = make_cases(20, seed=2026)
    widths = {False: [], True: []}
    for c in cases:
        if c.preset not in ("frictional", "cohesive"):
            continue
        for known in (False, True):
            rep, _ = run_case(c, rho0_known=known)
            assert rep is not None
            lo, hi = rep.intervals["rho_f_kgm3"]
            widths[known].append((hi - lo) / rep.rho_f_kgm3)
    ratio = sorted(u / k for u, k in zip(widths[False], widths[True], strict=True))
    assert ratio[len(ratio) // 2] > 5.0, ratio


@pytest.mark.parametrize("preset", ["frictional", "cohesive", "gravel_fine", "gravel_medium", "mixed"])
def test_every_preset_is_recognised_at_the_paper_probe(preset: str) -> None:
    from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
    from onboard.physics import Probe
    from sim_sitl.presets import get_preset, true_class
    from sim_sitl.synth import synthesize

    probe = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)
    tr = synthesize(get_preset(preset), probe, 10.0, seed=4)
    res = analyze_trace(tr.t_s, tr.accel_mps2, AnalysisConfig(probe))
    assert len(res) == 1
    rep = res[0].report
    assert rep.soil_class.value == true_class(get_preset(preset))
    assert res[0].fit is not None and res[0].fit.t_s.size > 10  # the re-simulated model
