"""A clipped peak: the pinned runs, the parabola's fill and the fitted model's."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.analysis.clipping import fill_clipped, pinned_runs, refill


def _peak(rail: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(200) * 1e-4
    true = 300.0 * np.exp(-(((t - 0.01) / 0.003) ** 2))
    return t, true, np.minimum(true, rail)


def test_the_models_fill_takes_its_reading_never_below_the_rail() -> None:
    t, true, raw = _peak(200.0)
    runs = pinned_runs(raw, 200.0)
    assert len(runs) == 1
    clip = fill_clipped(t, raw, runs)
    i0, i1 = runs[0]
    # a model reading a little under the rail at the run's edges, the truth inside
    model = true.copy()
    model[i0] = 150.0
    got = refill(t, raw, clip, model, 0.25)
    assert got.runs == clip.runs and got.rail_area_mps == clip.rail_area_mps
    assert got.accel_mps2[i0] == 200.0  # never below the rail
    assert np.allclose(got.accel_mps2[i0 + 1:i1], true[i0 + 1:i1])
    assert np.array_equal(got.accel_mps2[:i0], raw[:i0]) and np.array_equal(got.accel_mps2[i1:], raw[i1:])
    hidden = float(np.sum(true[i0 + 1:i1] - 200.0)) * 1e-4
    assert got.added_mps == pytest.approx(hidden)
    assert got.velocity_sd_mps == pytest.approx(0.25 * hidden)
    # the parabola's sd is at least half the area under the rail: far wider
    assert clip.velocity_sd_mps > 5 * got.velocity_sd_mps


def test_a_long_clip_on_a_2khz_logger_settles_between_the_fills() -> None:
    """The free-fall-penetrometer logger preset (2 kHz, 18 g channel) on the demo's clay at 3 m/s:
    its plateau (20 g) is clipped for 11 ms. A larger fill raises the speed and the fit to the
    faster kinematics reads less in the clip: the plain iteration swung between two fills (223,
    179, 221, 180 m/s^2) and stopped on the low one, 4.6 % slow with an interval that missed the
    truth. Damped once the speed turns back, it settles near 199 m/s^2."""
    from pathlib import Path

    from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
    from onboard.configfiles import load_probe
    from sim_sitl.presets import get_preset
    from sim_sitl.sensor_presets import SENSOR_PRESETS
    from sim_sitl.synth import synthesize

    probe = load_probe(Path(__file__).resolve().parents[1] / "examples" / "probe_paper.toml")
    tr = synthesize(get_preset("cohesive"), probe, 3.0, sensor=SENSOR_PRESETS["ffp_logger_2khz"].model,
                    seed=0, pre_s=0.05, post_s=0.1)
    (res,) = analyze_trace(tr.t_s, tr.accel_mps2, AnalysisConfig(probe, 9.81, resimulate=False))
    rep = res.report
    assert "saturated" in rep.flags
    lo, hi = rep.intervals["impact_velocity_mps"]
    assert lo <= 3.0 <= hi
    # measured: 3.020 m/s, depth 0.0551 m against 0.0546
    assert rep.impact_velocity_mps == pytest.approx(3.0, rel=0.015)
    assert rep.penetration_depth_m == pytest.approx(tr.truth["penetration_depth_m"], rel=0.02)


def test_a_model_the_pinned_samples_refute_cannot_say_what_was_hidden() -> None:
    # a model reading under the rail where the ADC sat at it: the truth there lies beyond the
    # rail, so the model's fill (nothing added) is no estimate, and its sd is the rail's own
    t, true, raw = _peak(200.0)
    runs = pinned_runs(raw, 200.0)
    clip = fill_clipped(t, raw, runs)
    i0, i1 = runs[0]
    low = np.minimum(true, 180.0)  # under the rail across the whole run
    got = refill(t, raw, clip, low, 0.25)
    assert got.added_mps == 0.0
    assert got.velocity_sd_mps == pytest.approx(clip.rail_sd_mps) and got.velocity_sd_mps > 0.0
    hidden = float(np.sum(true[i0:i1] - 200.0)) * 1e-4
    assert 1.645 * got.velocity_sd_mps > hidden  # the 90 % interval reaches the truth
    # refuted on half the run: half the rail's sd, unless the added area says more
    half = low.copy()
    half[i0:i0 + (i1 - i0) // 2] = true[i0:i0 + (i1 - i0) // 2]
    got = refill(t, raw, clip, half, 0.25)
    share = (i1 - i0 - (i1 - i0) // 2) / (i1 - i0)
    assert got.velocity_sd_mps == pytest.approx(max(0.25 * got.added_mps, share * clip.rail_sd_mps))


def test_a_rail_stated_as_32768_codes_is_met_at_32767() -> None:
    # a 16-bit reading tops at 32767 codes: a full scale given as 32768 of them is one code above
    t, true, raw = _peak(200.0)
    runs = pinned_runs(raw, 200.0)
    assert pinned_runs(raw * 32767 / 32768, 200.0) == runs
    assert pinned_runs(raw * 0.999, 200.0) == []  # 33 codes under: no rail


def test_a_dip_just_under_the_rail_inside_a_pinned_run_is_the_runs() -> None:
    # an ADC that clips ahead of a digital anti-alias filter rings: one sample of an 11 ms run read
    # 17.96 g on an 18 g rail, and the run split in two (the second too short to count), leaving
    # its last pinned samples in the fit as data
    t, true, raw = _peak(200.0)
    runs = pinned_runs(raw, None)
    assert len(runs) == 1
    i0, i1 = runs[0]
    dipped = raw.copy()
    dipped[i1 - 3] = 199.6  # within 1 % of the rail
    assert pinned_runs(dipped, None) == runs
    assert pinned_runs(dipped, 200.0) == pinned_runs(raw, 200.0)
    # a sample well under the rail is a real gap
    dipped[i1 - 3] = 180.0
    assert pinned_runs(dipped, None) != runs



def test_a_run_left_by_a_sample_a_code_under_the_rail_is_pinned() -> None:
    """Without the full scale: the sample that leaves the rail (or reaches it) may read a code or
    two under it, and the jump follows one sample later (a fresh draw's 19.4 m/s drop, 32 samples
    pinned: missed, its speed read 13.7 % low with no flag). A noisy smooth peak that touches its
    top twice, with a near sample between them and its neighbours creeping, is still no clip."""
    lsb = 0.06
    t, true, raw = _peak(200.0)
    raw = np.round(raw / lsb) * lsb
    (i0, i1), = pinned_runs(raw, None)
    for edge in (i0 - 1, i1):
        off = raw.copy()
        off[edge] = raw[i0] - 2 * lsb  # two codes under the rail, the jump one sample further
        assert pinned_runs(off, None) == [(i0, i1)]
    off[i0 - 1] = raw[i0] - 2 * lsb
    assert pinned_runs(off, None) == [(i0, i1)]
    # a smooth noisy peak: at its top twice, a sample 2 codes under between, then 3 and 5 under
    top = 394.44
    peak = np.array([-23, -13, -4, 0, -2, 0, -3, -5, -8, -16, -30], dtype=float) * lsb + top
    smooth = np.concatenate((np.linspace(0.0, top - 40 * lsb, 50), peak,
                             np.linspace(top - 40 * lsb, 0.0, 50)))
    assert pinned_runs(smooth, None) == []

@pytest.mark.parametrize("seed", [0, 1, 6, 7])
def test_a_clipped_clay_on_the_2khz_logger_gives_no_confident_soil_at_a_bound(seed: int) -> None:
    """The logger on the demo's clay at 3 m/s (plateau 20 g on an 18 g channel, 23 of 54 samples
    pinned): some seeds' fits ended on rho_f's lower bound and phi's upper one, reporting rho0 525
    [482, 568], phi 50 [50, 50] and sigma_c 10 kPa [9.6, 11.1] against 1750, 0 and 40 kPa. The
    soil is now either null or its intervals are wide."""
    from pathlib import Path

    from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
    from onboard.configfiles import load_probe
    from sim_sitl.presets import get_preset
    from sim_sitl.sensor_presets import SENSOR_PRESETS
    from sim_sitl.synth import synthesize

    probe = load_probe(Path(__file__).resolve().parents[1] / "examples" / "probe_paper.toml")
    tr = synthesize(get_preset("cohesive"), probe, 3.0, sensor=SENSOR_PRESETS["ffp_logger_2khz"].model,
                    seed=seed, pre_s=0.05, post_s=0.1)
    (res,) = analyze_trace(tr.t_s, tr.accel_mps2, AnalysisConfig(probe, 9.81, resimulate=False))
    rep = res.report
    assert "saturated" in rep.flags
    if rep.sigma_c_pa is None:
        assert rep.rho0_kgm3 is None and rep.phi_deg is None and "rho0_kgm3" not in rep.intervals
        return
    lo, hi = rep.intervals["rho0_kgm3"]
    assert hi / max(lo, 1.0) > 2.0  # measured 3.7 or more
    s_lo, s_hi = rep.intervals["sigma_c_pa"]
    assert s_hi / max(s_lo, 1.0) > 2.0
