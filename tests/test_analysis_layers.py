"""Item 7: the layered preset (40 kPa clay over a dense sand, the interface at 8 cm) through the
whole analysis on the default sensor: flagged, with a low class confidence, and reported as two
layers with the interface and the sand found."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from committed_set import load_drop

from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
from onboard.configfiles import load_probe
from onboard.report import SoilReport
from sim_sitl.presets import LAYER_INTERFACE_M, get_preset
from sim_sitl.synth import synthesize

PROBE = load_probe(Path(__file__).resolve().parents[1] / "examples" / "probe_paper.toml")


@pytest.mark.parametrize("v0", [5.0, 10.0, 20.0])
def test_the_layered_preset_is_flagged_and_reported_as_two_layers(v0: float) -> None:
    tr = synthesize(get_preset("layered"), PROBE, v0, seed=1)
    (a,) = analyze_trace(tr.t_s, tr.accel_mps2, AnalysisConfig(PROBE, 9.81, resimulate=False))
    rep = a.report
    assert {"layered", "model_misfit"} <= set(rep.flags)
    assert rep.class_confidence < 0.5  # measured 0.35-0.37
    top, bottom = rep.layers
    # measured: the interface at 0.078-0.080 m, the sand's phi 39.2-43.5 deg (truth 40; the lower
    # layer's density, which phi is read with, is not sharp: its beta and rho_f trade off)
    assert top["top_m"] == 0.0 and top["bottom_m"] == bottom["top_m"]
    assert bottom["top_m"] == pytest.approx(LAYER_INTERFACE_M, rel=0.05)
    lo, hi = bottom["top_interval_m"]
    assert lo <= LAYER_INTERFACE_M <= hi
    assert bottom["soil_class"] == "frictional" and bottom["phi_deg"] == pytest.approx(40.0, abs=4.5)
    # the gain, read off this sensor's quiet segments to 0.8 %, moves the speed by up to as much
    lo, hi = rep.intervals["impact_velocity_mps"]
    assert lo <= v0 <= hi and rep.impact_velocity_mps == pytest.approx(v0, rel=0.01)


@pytest.mark.parametrize("drop", ["o00", "o01"])
def test_a_thin_clay_over_sand_is_found_with_its_strength(drop: str) -> None:
    """The independent generator's clay crust over sand (0.146 m over 2.19 m of sand, 0.076 m over
    0.79 m): the interface searched over the whole penetration (it lies at 7-9 % of the depth),
    the samples around it in neither layer. Measured: interface 0.156 and 0.075 m, the clay's
    sigma_c 158.9 and 82.3 kPa against 159.2 and 83.4 (before: an interface at 0.20 m and 0.079 m,
    the clay without strength)."""
    t, a, cfg, truth = load_drop(drop)
    (res,) = analyze_trace(t, a, cfg)
    rep = res.report
    assert "layered" in rep.flags
    top, bottom = rep.layers
    z_i = truth["oom"]["z_interface_m"]
    lo, hi = bottom["top_interval_m"]
    assert lo <= z_i <= hi and bottom["top_m"] == pytest.approx(z_i, rel=0.15)
    clay = truth["layers"][0]
    assert top["soil_class"] == "cohesive" and bottom["soil_class"] == "frictional"
    assert top["sigma_c_pa"] == pytest.approx(clay["sigma_c_pa"], rel=0.05)
    s_lo, s_hi = top["intervals"]["sigma_c_pa"]
    assert s_lo <= clay["sigma_c_pa"] <= s_hi
    # the lower layer has no intervals (its beta and density are not sharp enough to have any)
    assert bottom["intervals"] == {}
    # the layers (nested ranges and all) go through the report's JSON form unchanged
    text = json.dumps(rep.to_dict(), sort_keys=True)
    assert json.dumps(SoilReport.from_dict(json.loads(text)).to_dict(), sort_keys=True) == text


@pytest.mark.parametrize("drop", ["025", "084", "088"])
def test_a_grain_near_the_surface_is_not_a_layer(drop: str) -> None:
    """Mixed soils with one or two grains, one of them in the first centimetres: two layers split
    at the grain explain its pulse, but not the trace without it, so no layers (these three were
    reported as sand or clay over a layer at 0.013-0.071 m before the check)."""
    t, a, cfg, truth = load_drop(drop)
    (res,) = analyze_trace(t, a, cfg)
    assert "layered" not in res.report.flags and res.report.soil_class == truth["soil_class"]


def test_a_sand_is_not_split_into_a_weak_clay_and_a_sand() -> None:
    """Committed 071, a sand whose residual shows structure: its layers' fits took a cohesive law
    of 0.5 kPa for one part, which no clay is (the softest clay bound, 3.4 kPa); as a homogeneous
    ground's, such a fit is a sand's, and the sand is no longer reported as two layers."""
    t, a, cfg, truth = load_drop("071")
    (res,) = analyze_trace(t, a, cfg)
    assert "layered" not in res.report.flags and res.report.layers == []
    assert res.report.soil_class == truth["soil_class"] == "frictional"
