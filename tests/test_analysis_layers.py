"""Item 7: the layered preset (40 kPa clay over a dense sand, the interface at 8 cm) through the
whole analysis on the default sensor: flagged, with a low class confidence, and reported as two
layers with the interface and the sand found."""

from __future__ import annotations

from pathlib import Path

import pytest

from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
from onboard.configfiles import load_probe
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
    # measured: the interface at 0.077-0.100 m, the sand's phi 39 deg (truth 40)
    assert top["top_m"] == 0.0 and top["bottom_m"] == bottom["top_m"]
    assert bottom["top_m"] == pytest.approx(LAYER_INTERFACE_M, rel=0.3)
    assert bottom["soil_class"] == "frictional" and bottom["phi_deg"] == pytest.approx(40.0, abs=3.0)
    # the gain, read off this sensor's quiet segments to 0.8 %, moves the speed by up to as much
    lo, hi = rep.intervals["impact_velocity_mps"]
    assert lo <= v0 <= hi and rep.impact_velocity_mps == pytest.approx(v0, rel=0.01)
