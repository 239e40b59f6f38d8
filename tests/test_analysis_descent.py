"""A steady descent in air (a drogue or a tether held the probe at its speed): the brake goes on
acting through the penetration, and the probe's dv/dt in the added-mass term is g minus the whole
reading, brake included (as under water), not g minus the soil's share alone."""

from __future__ import annotations

from pathlib import Path

import pytest

from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
from onboard.configfiles import load_probe
from sim_sitl.presets import get_preset
from sim_sitl.synth import synthesize

PROBE = load_probe(Path(__file__).resolve().parents[1] / "examples" / "probe_paper.toml")


@pytest.mark.parametrize("v0", [4.0, 8.0])
def test_a_steady_descent_in_air_reads_the_sand(v0: float) -> None:
    tr = synthesize(get_preset("frictional"), PROBE, v0, seed=3, descent="steady")
    cfg = AnalysisConfig(PROBE, 9.81, rho0_kgm3=tr.truth["rho0_kgm3"], resimulate=False)
    (a,) = analyze_trace(tr.t_s, tr.accel_mps2, cfg)
    rep = a.report
    assert rep.soil_class == "frictional"
    # measured: rho_f 1755 (truth 1755) and phi 40.0 deg; with dv/dt from the soil's share alone
    # they read 1757 and 40.2 at 4 m/s
    assert rep.rho_f_kgm3 == pytest.approx(tr.truth["rho_f_kgm3"], rel=0.0005)
    assert rep.phi_deg == pytest.approx(tr.truth["phi_deg"], abs=0.1)
