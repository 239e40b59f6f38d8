"""Drops from fresh draws of the acceptance distribution (validation/cases, see its README) that
the committed set did not hold: a lunar sand whose last creep the detector's rest window took for
rest, a clay whose stop read as a grain, and a sand at speed whose cohesive fit found a strength
no clay has."""

from __future__ import annotations

import dataclasses
import gzip
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from onboard.analysis.classify import SIGMA_C_SOIL_MIN_PA, classify
from onboard.analysis.inversion import InversionResult, StrengthLaw
from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
from onboard.analysis.spikes import Spikes
from onboard.analysis.uncertainty import ConstantsUncertainty
from onboard.configfiles import load_probe, load_probe_file
from onboard.report import SoilClass, SoilReport
from onboard.tracefile import read_trace_csv

CASES = Path(__file__).resolve().parents[1] / "validation" / "cases"
SET = CASES.parent / "set"


def _report(name: str, stated: bool = False) -> tuple[SoilReport, dict[str, Any]]:
    """The case's report, its probe's constants with the default uncertainty, or (``stated``)
    the uncertainty its probe file states (the 5151 cases' state them exact)."""
    truth = json.loads((CASES / f"{name}.json").read_text())
    t, a = read_trace_csv(CASES / f"{name}.csv")
    if stated:
        probe, unc = load_probe_file(CASES / f"{name}_probe.toml")
    else:
        probe, unc = load_probe(CASES / f"{name}_probe.toml"), ConstantsUncertainty()
    (res,) = analyze_trace(t, a, AnalysisConfig(probe, truth["gravity_mps2"], resimulate=False,
                                                uncertainty=unc))
    return res.report, truth


def test_a_creep_in_the_rest_window_is_not_taken_for_bias() -> None:
    # a sand on the Moon at 12 m/s: the detector's 30 ms rest window begins 26 ms before the stop,
    # where the probe still brakes at 2.7 m/s^2; averaged in as bias (1.3 m/s^2 against a true
    # 0.12) it took the speed 2.9 % and the depth 16.7 % short
    rep, truth = _report("777001-089")
    # measured: -0.34 % and -1.27 %
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.01)
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.03)
    assert rep.soil_class == "frictional"


def test_a_creep_past_the_rest_window_is_seen_in_the_rest_held_after_it() -> None:
    # a sand on the Moon at 16.7 m/s: the last creep (4-7 m/s^2 over g on 1.5 g of noise) passed
    # the detector's 30 ms window for rest 96 ms before the stop, and the record ended there: the
    # depth came out 19 % short, outside its interval. The rest held after the window shows the
    # step down to rest, 11 ms after the true stop
    rep, truth = _report("777001-008")
    # measured: +1.2 % and +10.9 % (the bias, from a rest whose mean reads 2.3 sd low, is
    # 0.75 m/s^2 off over 0.27 s), 1.15 half-widths of the interval out (a 1.9 sd miss; inside
    # until the kinematics took the noise's measured correlation, 1 sample, for the default 4)
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.02)
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.13)
    lo, hi = rep.intervals["penetration_depth_m"]
    assert rep.penetration_depth_m - truth["depth_m"] < 1.3 * (rep.penetration_depth_m - lo)
    assert rep.soil_class == "frictional"


def test_an_onset_its_own_sd_does_not_place_gives_way_to_the_sharper_one() -> None:
    # a clipped lunar gravel at 17 m/s whose first grain comes 0.38 ms after contact: on the onset
    # window the robust fit took a contact 1.7 ms early, with a 1 sd of 0.58 ms (12 samples); the
    # twice as long window places it to 7 us, and the contact came out 1.5 ms early
    rep, truth = _report("777005-040")
    dt = 1.0 / truth["sensor"]["fs_hz"]
    # measured: 0.014 ms early (0.3 samples)
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= max(1e-4, 2.0 * dt)
    assert rep.soil_class == "gravel"


@pytest.mark.parametrize("name", ["777005-030", "777010-070"])
def test_a_smooth_rise_before_the_first_grain_places_the_contact(name: str) -> None:
    # 030: a mixed soil on a 107 kPa clay at 12.9 m/s whose first grain (1050 m/s^2) comes 1.3 ms
    # after contact; 070: a gravel at 16.7 m/s, first grain 0.4 ms after it. With the pulse left
    # out, too little of the window's rise was left for the onset fit's rule, and the first
    # sample 6 sd clear of the noise put the contact 8 samples late (030, depth -6.1 %, and the
    # soil fit did not bring it back) or the soil fit 3 samples early (070)
    rep, truth = _report(name)
    dt = 1.0 / truth["sensor"]["fs_hz"]
    # measured: +0.05 and -0.38 samples; depth -0.56 % and +0.20 %; speed -0.58 % and -0.01 %.
    # Their probe files state nothing, so the gain is the default 1 % and read off the trace:
    # 030's reading (+0.68 %, sd 0.95 %) moves its speed as much, inside its range (-1.7 to
    # +0.6 %); before a mixed soil's clay matrix could hold pore water its fit read rho_f at the
    # dry packing's cap (1915 against 2171), phi 50 deg, and the gain -0.45 %: speed +0.12 %
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= 0.5 * max(1e-4, 2.0 * dt)
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.01)
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.01)
    lo, hi = rep.intervals["impact_velocity_mps"]
    assert lo <= truth["v0_mps"] <= hi
    assert rep.soil_class == truth["soil_class"]


def test_a_lone_grain_at_entry_is_no_onset_two_ms_early() -> None:
    # the committed set's 091 with its perturbed probe file (and gain): a gravel on Mars at
    # 17.9 m/s whose first grain is its onset. With the pulse left out only noise remained, and
    # the onset fit took the window's start, 2.2 ms early: the soil fit kept it (-19.9 samples)
    # and the depth came out 11 % long, with no flag
    d = SET
    truth = json.loads((d / "091.json").read_text())
    with gzip.open(d / "091_perturbed.csv.gz", "rt", newline="") as f:
        t, a = read_trace_csv(f)
    probe = load_probe(d / "091_probe_perturbed.toml")
    (res,) = analyze_trace(t, a, AnalysisConfig(probe, truth["gravity_mps2"], resimulate=False))
    rep = res.report
    dt = 1.0 / truth["sensor"]["fs_hz"]
    # measured: +0.43 samples; depth +2.0 % (the gain is off by 1 % here: v +1.4 %)
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= max(1e-4, 2.0 * dt)
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.04)


def test_a_clay_stop_is_no_grain() -> None:
    # where a clay's strength lets go the reading falls by 700 m/s^2 within the filter's smear;
    # the residual's running base, dragged down by the fall, raised a "pulse" 1 ms before the
    # stop, read as a 106 mm grain: mixed at 0.68
    rep, truth = _report("777003-099")
    assert truth["soil_class"] == "cohesive"
    assert rep.soil_class == "cohesive" and rep.grain_size_mm is None  # measured 0.64
    assert rep.sigma_c_pa == pytest.approx(truth["sigma_c_pa"], rel=0.15)  # measured 107 kPa


def test_a_clay_stop_the_kinematics_ran_past_is_no_grain() -> None:
    # the speed integrated back from the rest hovers about 0 for 5.7 ms past this clay's stop, so
    # the stop's pulse stood 5.8 ms before the end of the kinematics, clear of a guard counted
    # from there (mixed, a 102 mm grain): the guard counts from the last moving sample
    rep, truth = _report("777004-019")
    assert rep.soil_class == "cohesive" and rep.grain_size_mm is None
    # measured 135 kPa against 111 (+22 %), its interval [95, 165]: rho_f runs up the rho0/beta
    # valley to near a clay's saturated bound (2191 kg/m^3 against 1672); capped at the dry
    # packing (1915) it read within 15 %, but over the eleven sets' clays the raised bound is the
    # better (docs/analysis.md §3)
    assert rep.sigma_c_pa == pytest.approx(truth["sigma_c_pa"], rel=0.3)
    lo, hi = rep.intervals["sigma_c_pa"]
    assert lo <= truth["sigma_c_pa"] <= hi


def test_a_sand_at_speed_is_no_clay_weaker_than_its_liquid_limit() -> None:
    # a sand at 9.7 m/s whose friction the inertia swamps: the cohesive law fitted it better, with
    # sigma_c 430 Pa (s_u 0.2 kPa: a slurry), and the report said cohesive at 0.85
    rep, truth = _report("777003-113")
    assert truth["soil_class"] == "frictional"
    assert rep.soil_class == "frictional"
    assert "low_confidence_class" in rep.flags and rep.class_confidence <= 0.5
    assert rep.phi_deg == pytest.approx(truth["phi_deg"], abs=3.0)  # measured 37.8 against 37.4


def _fit(law: StrengthLaw, chi2: float, sigma_c_pa: float) -> InversionResult:
    return InversionResult(True, "converged", law, beta=0.05, rho_f_kgm3=1700.0, rho0_kgm3=1615.0,
                           sigma_c_pa=sigma_c_pa, phi_deg=0.0 if sigma_c_pa else 35.0,
                           chi2=chi2, sigma_eff_mps2=1.0)


@pytest.mark.parametrize("sigma_c_pa", [500.0, 3000.0, 20000.0])
def test_the_softest_clay_bound(sigma_c_pa: float) -> None:
    # the cohesive law fits markedly better (delta chi2 of 20 noise variances)
    fits = {StrengthLaw.FRICTIONAL: _fit(StrengthLaw.FRICTIONAL, 1020.0, 0.0),
            StrengthLaw.COHESIVE: _fit(StrengthLaw.COHESIVE, 1000.0, sigma_c_pa)}
    none = Spikes(np.zeros(0), np.zeros(0), 1.0, 0.0)
    cls = classify(fits, none, 0.5)
    if sigma_c_pa < SIGMA_C_SOIL_MIN_PA:
        assert cls.soil_class is SoilClass.FRICTIONAL and cls.law is StrengthLaw.FRICTIONAL
        assert cls.confidence <= 0.5
    else:
        assert cls.soil_class is SoilClass.COHESIVE and cls.confidence > 0.9
    # under water (fluid mud is ground there) the bound is off
    wet = classify(fits, none, 0.5, min_sigma_c_pa=0.0)
    assert wet.soil_class is SoilClass.COHESIVE and wet.confidence > 0.9


def test_a_clipped_grainy_drop_refilled_then_reanchored() -> None:
    # a clipped mixed soil (a fresh draw's perturbed probe file): the grains' samples, found on
    # the first measurement's grid, were carried onto the re-anchored one from the refilled
    # measurement's grid instead, and np.interp raised (the pipeline must never raise)
    truth = json.loads((CASES / "777005-051.json").read_text())
    t, a = read_trace_csv(CASES / "777005-051_perturbed.csv")
    probe = load_probe(CASES / "777005-051_probe_perturbed.toml")
    for rho0 in (None, truth["rho0_kgm3"]):
        (res,) = analyze_trace(t, a, AnalysisConfig(probe, truth["gravity_mps2"], rho0_kgm3=rho0,
                                                    resimulate=False))
        rep = res.report
        assert "saturated" in rep.flags
        # the gain is off by -1.9 % here: measured v -1.5 / -2.0 %, z -0.8 / -1.4 %
        assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.025)
        assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.025)


@pytest.mark.parametrize("name", ["777010-062", "777010-073"])
def test_a_grain_met_as_the_cone_enters_stays_out_of_the_matrix_fit(name: str) -> None:
    # fast gravels whose first grain touches within 0.5 ms of the cone (073: at once): the pulse
    # has no grid samples before it, and the spike test, wanting some, let it into the matrix fit,
    # which moved the contact 0.2-0.34 ms early to take it in (tolerance 0.2 ms at 10 kHz)
    rep, truth = _report(name)
    assert rep.soil_class == "gravel"
    tol = max(1e-4, 2.0 / truth["sensor"]["fs_hz"])
    # measured: 0.04 ms late on both (about the anti-alias filter's delay)
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= 0.5 * tol
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.01)


def test_grains_close_by_chance_in_a_clay_make_no_gravel() -> None:
    # two 28 mm grains 0.1 m apart in a 60 kPa clay: their spacing over their impulse diameter
    # (1.4) said grain-supported, so the matrix was fitted with a gravel's frictional law (phi at
    # its 50 deg bound, RMS 17.8 g against the cohesive law's 0.04 g), the contact 11 samples
    # early and no flag; a matrix no frictional law can follow is a clay's
    rep, truth = _report("777001-048")
    assert truth["soil_class"] == "mixed" and truth["matrix_class"] == "cohesive"
    assert rep.soil_class == "mixed"
    # measured: sigma_c 60.7 kPa (truth 60.6), RMS 0.038 g, the contact 0.008 ms late
    assert rep.sigma_c_pa == pytest.approx(truth["sigma_c_pa"], rel=0.05)
    assert rep.fit_rms_g is not None and rep.fit_rms_g < 0.1
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= max(1e-4, 2.0 / truth["sensor"]["fs_hz"])


def test_a_grainy_fit_that_explains_nothing_is_flagged(monkeypatch: pytest.MonkeyPatch) -> None:
    # the same drop with its matrix forced to a gravel's frictional law, as before the clay-matrix
    # rule: the fit leaves most of the deceleration (RMS 17.8 g of a 31 g peak), and says so
    import onboard.analysis.pipeline as pipeline

    def as_gravel(*args: Any, **kw: Any) -> Any:
        c = classify(*args, **kw)
        return dataclasses.replace(c, soil_class=SoilClass.GRAVEL, law=StrengthLaw.FRICTIONAL)

    monkeypatch.setattr(pipeline, "classify", as_gravel)
    rep, _ = _report("777001-048")
    assert rep.soil_class == "gravel" and rep.fit_rms_g is not None and rep.fit_rms_g > 10.0
    assert "fit_poor" in rep.flags


def test_a_gravel_whose_every_other_contact_went_unseen_is_no_mixed_soil() -> None:
    # 8 of a 8.7 mm gravel's 54 contacts stand 5 noise rms clear: the close gaps between those
    # seen are two spacings wide, 2.32 impulse diameters, which the split at 2 read as a
    # matrix-supported mixed soil; a gravel's doubled spacing reaches 2 x 1.25 = 2.5 diameters
    rep, truth = _report("777007-023")
    assert truth["soil_class"] == "gravel" and truth["grain"]["n_visible"] == 8
    assert rep.soil_class == "gravel"


@pytest.mark.parametrize(("ratio", "cls"), [(1.0, SoilClass.GRAVEL), (2.5, SoilClass.GRAVEL),
                                            (3.0, SoilClass.MIXED), (4.0, SoilClass.MIXED)])
def test_the_spacing_splits_a_gravel_from_a_mixed_soil(ratio: float, cls: SoilClass) -> None:
    fits = {StrengthLaw.FRICTIONAL: _fit(StrengthLaw.FRICTIONAL, 1000.0, 0.0),
            StrengthLaw.COHESIVE: _fit(StrengthLaw.COHESIVE, 1020.0, 20000.0)}
    three = Spikes(np.array([0.05, 0.08, 0.11]), np.full(3, 50.0), 10.0, 0.3)
    got = classify(fits, three, 0.0, spacing_ratio=ratio)
    assert got.soil_class is cls


def test_the_stop_band_takes_the_bias_error_the_bias_has() -> None:
    # a clay at 16.5 m/s on 1.6 g of noise whose rest reads high: the bias comes from the free
    # fall alone, but the stop band counted the whole steady rest in the bias's error, too narrow
    # a band: the stop came 10.4 ms late, the depth 1.9 % long
    rep, truth = _report("777012-091")
    # measured: 0.06 ms and +1.7 %
    assert abs(rep.duration_s - truth["duration_s"]) <= 0.001
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.025)


def test_noise_under_one_adc_step_makes_no_onset_of_a_one_step_flip() -> None:
    # a gravel at 3.7 m/s read with a tenth of the distribution's noise (0.034 m/s^2 on a 0.15
    # m/s^2 step): the free fall's MAD read 0 and a one-step flip 17.5 ms before contact was
    # the onset, the speed 4.3 % and the depth 22.7 % off
    rep, truth = _report("5151-031", stated=True)
    # measured: -0.18 samples, +0.012 %, +0.037 %
    assert abs(rep.t_contact_s - truth["t_contact_s"]) < 1e-4
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.001)
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.005)
    assert rep.soil_class == "gravel"


@pytest.mark.parametrize("name", ["5151-056", "5151-058"])
def test_a_sand_on_a_quiet_sensor_has_no_grains(name: str) -> None:
    # sands read with a tenth of the distribution's noise: the fit's own bump at the cone's
    # burial (1 % of the peak, 14 noise rms) read as a grain (056, mixed), and the added-mass
    # term fed back with its noise multiplied by 2.6 a pass left a dozen "pulses" of 5-8 noise
    # rms (058, gravel; its RMS 11 noise rms, flagged fit_poor)
    rep, truth = _report(name, stated=True)
    # measured: frictional at 0.71 and 0.92, no flags; phi 44.3 (40.7) and 38.1 (38.2) deg,
    # inside their intervals (rho0 unknown: 056's runs along the rho0/beta valley)
    assert rep.soil_class == "frictional" and rep.grain_size_mm is None
    assert "fit_poor" not in rep.flags
    lo, hi = rep.intervals["phi_deg"]
    assert lo <= truth["phi_deg"] <= hi


@pytest.mark.parametrize("name", ["5151b12-033", "5151b12-077"])
def test_a_rest_that_flickers_by_one_adc_step_is_a_rest(name: str) -> None:
    # mixed soils (on the Moon, on Earth) read by a 12-bit ADC over +-500 g: a step of 0.96 or
    # 2.4 m/s^2 over 0.47 or 0.76 m/s^2 of noise. The quiet stream's MAD read 0, the rest's
    # flicker by a step either side of +g broke the detector's band, and the impact closed
    # no_rest; its rest's flicker then read as grains 0.15-0.28 mm apart (a gravel)
    rep, truth = _report(name, stated=True)
    # measured: mixed at 0.88 and 0.65, grain 15.9 mm (16.0) and 9.7 mm (9.5), v -0.03 and
    # -0.09 %, no flags
    assert "no_rest" not in rep.flags and rep.soil_class == "mixed"
    assert rep.grain_size_mm == pytest.approx(truth["grain"]["d_mm"], rel=0.1)
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.005)


def test_a_layer_read_as_grains_is_not_a_confident_gravel() -> None:
    """A sand over a clay met 4 mm above the stop: the clay's rise at the end reads as grain
    contacts. The fit leaves 25 % of the peak (in-model grainy fits under 5.3 %): fit_poor, and
    the class at most 0.4 (it was gravel at 1.0, nothing flagged)."""
    rep, truth = _report("880001-o21")
    assert truth["soil_class"] == "layered"
    # measured: gravel at 0.4, fit_poor and low_confidence_class
    assert "fit_poor" in rep.flags and "low_confidence_class" in rep.flags
    assert rep.class_confidence <= 0.4
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.01)


def test_a_pinned_run_left_a_code_under_the_rail_is_a_clip() -> None:
    """A clay at 19.4 m/s pinned for 21 samples, the sample leaving the rail 3 codes under it: not
    taken for a clip (its jump came a sample later), the contact was 0.31 ms late (tolerance 0.2)
    and the speed 4.4 % low, flagged only as a misfit."""
    rep, truth = _report("777011-088")
    # measured: saturated, the contact 0.05 ms late, the speed -0.07 %, the depth -0.42 %
    assert "saturated" in rep.flags
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= 2e-4
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.01)
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.01)


def test_a_failed_soil_fit_in_air_keeps_the_kinematics_intervals() -> None:
    """A gravel on Mars read with the perturbed probe file (its stated 20/20/1 %): the final fit
    ran to beta's bound (rho_f 532, fit_poor). The contact, speed and depth do not rest on it, but
    in air they had lost their intervals (only water kept them)."""
    truth = json.loads((CASES / "777014-105.json").read_text())
    t, a = read_trace_csv(CASES / "777014-105_perturbed.csv")
    probe, unc = load_probe_file(CASES / "777014-105_probe_perturbed.toml")
    (res,) = analyze_trace(t, a, AnalysisConfig(probe, truth["gravity_mps2"], resimulate=False,
                                                uncertainty=unc))
    rep = res.report
    assert "fit_poor" in rep.flags
    # measured: v +0.59 % in [-1.2, +2.3] %, z +1.13 % in [-2.0, +4.3] %, the contact 0.04 ms late
    for name, true in (("impact_velocity_mps", truth["v0_mps"]), ("penetration_depth_m",
                       truth["depth_m"]), ("t_contact_s", truth["t_contact_s"])):
        lo, hi = rep.intervals[name]
        assert lo <= true <= hi, name


def test_a_misfit_contact_range_reaches_the_onsets() -> None:
    """A clay crust 0.063 m thick over a loose sand at 18 m/s (a fresh draw's out-of-model drop),
    read as a mixed soil flagged model_misfit: the soil fit put the contact 1.4 tolerances early
    with a range 1.3 tolerances wide that left the truth out; the onset's contact was 0.5 late.
    Where the model does not explain the trace, the fitted contact's range reaches the onset's."""
    rep, truth = _report("777017-o00")
    assert "model_misfit" in rep.flags and rep.class_confidence <= 0.5
    # measured: 0.139 ms early, the range 0.35 ms early to 0.09 ms late
    lo, hi = rep.intervals["t_contact_s"]
    assert lo <= truth["t_contact_s"] <= hi
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= 2e-4
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.01)


def test_an_onset_fit_on_the_trigger_is_no_onset() -> None:
    """A gravel at 11.5 m/s behind a heavy anti-alias filter (order 1, fc 0.19 fs), its first grain
    0.57 ms after contact: the onset fit settled on its window's last allowed contact, the
    trigger, 0.39 ms late with a sd of 0.1 ms, the grain's neighbours having taken the rise
    before it; the soil fit, flat in the contact there, left it 1.67 tolerances late, the range
    leaving the truth out. A contact on the trigger is no onset seen: the wider loose fit
    stands."""
    rep, truth = _report("777019-097", stated=True)
    assert rep.soil_class.value == "gravel"
    # measured: 0.01 ms late, the speed +0.03 %, the depth +0.04 %
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= 0.5 * 2e-4
    lo, hi = rep.intervals["t_contact_s"]
    assert lo <= truth["t_contact_s"] <= hi
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.005)



def test_a_mixed_soils_clay_matrix_holds_pore_water() -> None:
    """A mixed soil on a clay matrix (rho0 1994, beta 0.10: rho_f 2221) at 12 m/s: the mixed fit
    (cohesion and friction both free) held rho_f at the dry packing's 1915 while the clay fit
    allowed pore water, so it read 1746 with a range (1602-1937) that left the truth out, and
    sigma_c 6.7 % low. A matrix with cohesion holds water as a clay does."""
    rep, truth = _report("777020-024", stated=True)
    assert rep.soil_class.value == "mixed"
    # measured: rho_f 2145 (-3.4 %), range 1835-2322; sigma_c -0.9 %
    assert rep.rho_f_kgm3 == pytest.approx(truth["rho_f_kgm3"], rel=0.07)
    lo, hi = rep.intervals["rho_f_kgm3"]
    assert lo <= truth["rho_f_kgm3"] <= hi
    assert rep.sigma_c_pa == pytest.approx(truth["sigma_c_pa"], rel=0.03)
