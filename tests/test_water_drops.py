"""Drops through water (issue 12, item 4): the medium's physics, the probe's water keys and their
bounds, the inversion with the effective overburden, the slow-onset trigger, the water entry, the
maker's window, and the simulators (sim_sitl trace --medium water, the board simulator)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from onboard.analysis.maker_window import maker_window
from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
from onboard.configfiles import probe_from_dict
from onboard.detect import WATER_REST_WINDOW_S, DetectorConfig, detect_impacts
from onboard.errors import ConfigError
from onboard.physics import Probe, Soil, simulate
from onboard.physics.medium import AIR, WATER, Medium, MediumKind, medium_named
from onboard.service.config import load_config
from onboard.service.params import ParamTable
from sim_sitl.board import Board
from sim_sitl.sensor import SensorModel
from sim_sitl.synth import probe_for_terminal, synthesize

ROOT = Path(__file__).resolve().parents[1]
BLUEDROP = Probe(7.71, 0.0875, 30.0, 0.5, 0.2, 0.5)
MUD = Soil(1400.0, 0.25, 4000.0, 0.0)
SAND = Soil(1900.0, 0.04, 0.0, 32.0)
G = 9.81
WATER_DET = DetectorConfig(rest_window_s=WATER_REST_WINDOW_S)


def test_air_is_exactly_the_model_as_before() -> None:
    p = Probe(8.0, 0.051, 30.0, 0.4)
    soil = Soil(1730.0, 0.016, 0.0, 45.0)
    a = simulate(p, soil, 15.2, G, weight=False)
    b = simulate(p, soil, 15.2, G, weight=False, medium=AIR)
    assert a.penetration_depth_m == b.penetration_depth_m  # bit for bit
    assert a.penetration_depth_m == pytest.approx(0.2897, abs=1e-4)  # model.md section 9
    assert a.fluid_mps2 is None and a.medium is AIR


def test_water_terms_and_their_defaults() -> None:
    # volume 0 = the solid cone and aftbody; C_d 0.8; rho_w 1025; C_a 0.05
    vol = BLUEDROP.volume_or_default_m3
    assert vol == pytest.approx(BLUEDROP.area_m2 * (BLUEDROP.cone_length_m / 3 + 0.5))
    assert WATER.rho_w_kgm3 == 1025.0 and BLUEDROP.drag_coefficient == 0.8
    assert WATER.buoyancy_n(BLUEDROP, G) == pytest.approx(1025.0 * G * vol)
    assert WATER.added_mass_kg(BLUEDROP) == pytest.approx(0.05 * 1025.0 * vol)
    vt = WATER.terminal_speed_mps(BLUEDROP, G)
    # at terminal speed buoyancy and drag hold the weight
    assert WATER.buoyancy_n(BLUEDROP, G) + WATER.drag_factor_kgpm(BLUEDROP) * vt**2 == \
        pytest.approx(BLUEDROP.mass_kg * G)
    assert AIR.buoyancy_n(BLUEDROP, G) == 0.0 and math.isinf(AIR.terminal_speed_mps(BLUEDROP, G))
    assert medium_named("water", 1000.0).rho_w_kgm3 == 1000.0 and medium_named(None) is AIR
    with pytest.raises(ConfigError):
        Medium(MediumKind.WATER, 2000.0)
    with pytest.raises(ConfigError):
        medium_named("oil")


def test_water_drop_reads_one_g_at_terminal_speed_and_brakes_less() -> None:
    vt = WATER.terminal_speed_mps(BLUEDROP, G)
    w = simulate(BLUEDROP, MUD, vt, G, medium=WATER, rtol=1e-8)
    a = simulate(BLUEDROP, MUD, vt, G, rtol=1e-8)
    assert w.fluid_mps2 is not None
    reading = w.specific_force_mps2 + w.fluid_mps2
    assert reading[0] == pytest.approx(G, rel=1e-6)  # +1 g at contact, descending at terminal
    # the reading is g - dv/dt throughout (buoyancy, drag, added mass and soil together)
    np.testing.assert_allclose(reading[:-1], G - w.dvdt_mps2[:-1], rtol=1e-9, atol=1e-9)
    # buoyancy and the water's brake against less net weight: not the same penetration as in air
    assert w.penetration_depth_m != pytest.approx(a.penetration_depth_m, rel=0.01)


def test_effective_overburden_in_the_strength() -> None:
    # a frictional soil: under water the overburden is (rho0 - rho_w) g Z, so it resists less
    from onboard.physics import resisting_force_n
    z, v, a = np.array([0.2]), np.array([1.0]), np.array([0.0])
    r_air = resisting_force_n(z, v, a, BLUEDROP, SAND, G)
    r_w = resisting_force_n(z, v, a, BLUEDROP, SAND, G, WATER)
    assert r_w[0] < r_air[0]
    no_phi = Soil(1900.0, 0.04, 0.0, 0.0)  # without friction the overburden does not matter
    assert resisting_force_n(z, v, a, BLUEDROP, no_phi, G, WATER)[0] == \
        resisting_force_n(z, v, a, BLUEDROP, no_phi, G)[0]


def test_probe_water_keys_and_bounds() -> None:
    base = {"mass_kg": 7.71, "diameter_m": 0.0875, "cone_half_angle_deg": 30.0,
            "aftbody_length_m": 0.5, "friction_coefficient": 0.2, "k0": 0.5}
    p = probe_from_dict({**base, "volume_m3": 0.003, "drag_coefficient": 1.1})
    assert p.volume_m3 == 0.003 and p.volume_or_default_m3 == 0.003 and p.drag_coefficient == 1.1
    for key, bad in (("volume_m3", 5.0), ("volume_m3", -1e-3), ("drag_coefficient", 0.0),
                     ("drag_coefficient", 10.0)):
        with pytest.raises(ConfigError) as e:
            probe_from_dict({**base, key: bad})
        assert e.value.field == key


def test_param_set_keeps_the_probes_water_keys() -> None:
    cfg = load_config(None)
    probe = Probe(7.71, 0.0875, 30.0, 0.5, 0.2, 0.5, volume_m3=0.0023, drag_coefficient=0.97)
    from dataclasses import replace
    table = ParamTable(replace(cfg.settings, probe=probe))
    assert table.settings.probe.volume_m3 == 0.0023
    table.set("PRB_MU", 0.25)
    assert table.settings.probe.friction_coefficient == 0.25
    assert table.settings.probe.volume_m3 == 0.0023 and table.settings.probe.drag_coefficient == 0.97


@pytest.mark.parametrize(("soil", "cls"), [(MUD, "cohesive"), (SAND, "frictional")])
def test_a_water_drop_is_analysed_with_the_water_physics(soil: Soil, cls: str) -> None:
    tr = synthesize(soil, BLUEDROP, 4.2, G, SensorModel(rate_hz=4000.0), seed=3, pre_s=0.3,
                    post_s=0.3, medium=WATER)
    assert tr.truth["descent"] == "steady" and tr.truth["medium"] == "water"
    cfg = AnalysisConfig(BLUEDROP, G, medium=WATER, resimulate=False)
    (res,) = analyze_trace(tr.t_s, tr.accel_mps2, cfg, WATER_DET)
    r = res.report
    assert r.soil_class.value == cls
    assert r.impact_velocity_mps == pytest.approx(4.2, rel=0.01)
    assert r.penetration_depth_m == pytest.approx(tr.truth["penetration_depth_m"], rel=0.02)
    assert r.t_contact_s == pytest.approx(tr.truth["t_contact_s"], abs=1e-3)
    lo, hi = r.intervals["t_contact_s"]
    assert lo < hi  # the mudline comes with its uncertainty
    if cls == "cohesive":
        assert r.sigma_c_pa == pytest.approx(4000.0, rel=0.1)
    else:  # the effective overburden: phi from (rho0 - rho_w) g Z, not rho0 g Z (rho0 known)
        known = AnalysisConfig(BLUEDROP, G, rho0_kgm3=1900.0, medium=WATER, resimulate=False)
        (res_w,) = analyze_trace(tr.t_s, tr.accel_mps2, known, WATER_DET)
        assert res_w.report.phi_deg == pytest.approx(32.0, abs=2.0)
        # (the fit's own phi: a sand's range of angles would hold it at 27)
        air = AnalysisConfig(BLUEDROP, G, rho0_kgm3=1900.0, resimulate=False, phi_range_deg=(0.0, 90.0))
        (res_air,) = analyze_trace(tr.t_s, tr.accel_mps2, air, WATER_DET)
        assert res_air.report.phi_deg is not None and res_air.report.phi_deg < 25.0


def test_slow_onset_arms_the_detector_and_a_knock_does_not() -> None:
    fs = 2000.0
    t = np.arange(int(3.0 * fs)) / fs
    a = np.full(t.size, G)
    # a soft-mud onset: +1 g to 2.6 g over 40 ms, held 150 ms (never 3 g above the level)
    on = (t >= 1.0) & (t < 1.04)
    a[on] = G * (1.0 + 1.6 * (t[on] - 1.0) / 0.04)
    a[(t >= 1.04) & (t < 1.19)] = 2.6 * G
    knock = np.abs(t - 2.0) < 0.003
    a[knock] = 3.5 * G  # a 6 ms knock on deck, 2.5 g above the level
    rng = np.random.default_rng(0)
    a = a + rng.normal(0, 0.01 * G, t.size)
    imps = detect_impacts(t, a, DetectorConfig())
    assert len(imps) == 1
    assert 1.0 <= imps[0].t_s[imps[0].i_contact] <= 1.04
    assert not detect_impacts(t, a, DetectorConfig(slow_trigger_g=0.0))  # off: 3 g is never reached
    # the same impact whatever the block size
    for block in (7, 115, 1000):
        det = detect_impacts(t, a, DetectorConfig(), block=block)
        assert [d.t_s[d.i_contact] for d in det] == [imps[0].t_s[imps[0].i_contact]]


def test_the_water_entry_after_a_free_fall_is_not_an_impact() -> None:
    fs = 2000.0
    t = np.arange(int(2.0 * fs)) / fs
    a = np.where(t < 0.5, G, 0.0)  # hanging, then released: free fall
    a = np.where(t >= 0.65, G, a)  # in the water at 1.5 m/s: the descent reads about +1 g
    slam = (t >= 0.65) & (t < 0.68)
    a[slam] += 0.8 * G
    a = a + np.random.default_rng(1).normal(0, 0.01 * G, t.size)
    cfg = AnalysisConfig(BLUEDROP, G, medium=WATER, resimulate=False)
    assert analyze_trace(t, a, cfg, WATER_DET) == []


def test_makers_window_on_a_known_deceleration() -> None:
    fs = 2000.0
    t = np.arange(int(1.0 * fs)) / fs
    a = np.full(t.size, G)
    during = (t >= 0.4) & (t < 0.6)
    a[during] = G + 20.0  # 20 m/s^2 of deceleration for 0.2 s: v0 = 4 m/s, z = 0.4 m
    mw = maker_window(t, a, G)
    assert mw.t_start_s == pytest.approx(0.4, abs=0.005)  # the 5 ms smoothing leads the step
    assert mw.impact_velocity_mps == pytest.approx(4.0, rel=0.02)
    # the window opens a few ms early (the smoothing): the speed is right, the depth a little long
    assert mw.penetration_depth_m == pytest.approx(0.4, rel=0.05)
    assert math.isnan(maker_window(t[:5], a[:5], G).impact_velocity_mps)
    # a slow onset (1 g to 2.2 g over 0.1 s, 12 g/s) in a record that starts in the descent: the
    # window opens at the rise, not at the record's first sample
    slow = np.full(t.size, G)
    ramp = (t >= 0.4) & (t < 0.5)
    slow[ramp] = G + 1.2 * G * (t[ramp] - 0.4) / 0.1
    slow[(t >= 0.5) & (t < 0.6)] = 2.2 * G
    mw = maker_window(t[700:], slow[700:], G)  # from 0.35 s
    assert 0.4 <= mw.t_start_s <= 0.41


def test_sim_trace_medium_water_cli(tmp_path: Path) -> None:
    probe = tmp_path / "p.toml"
    probe.write_text("mass_kg = 7.71\ndiameter_m = 0.0875\ncone_half_angle_deg = 30.0\n"
                     "aftbody_length_m = 0.5\nfriction_coefficient = 0.2\nk0 = 0.5\n")
    out = tmp_path / "w.csv"
    r = subprocess.run([sys.executable, "-m", "sim_sitl", "trace", "--soil", "cohesive",
                        "--probe", str(probe), "--v0", "3.5", "--medium", "water",
                        "--pre-s", "0.3", "--post-s", "0.3",
                        "--out", str(out)], capture_output=True, text=True, timeout=60, cwd=ROOT)  # fmt: skip
    assert r.returncode == 0, r.stderr
    truth = json.loads(out.with_suffix(".json").read_text())
    assert truth["medium"] == "water" and truth["descent"] == "steady"
    r = subprocess.run([sys.executable, "-m", "onboard", "analyze", str(out), "--probe", str(probe),
                        "--medium", "water", "--json"], capture_output=True, text=True, timeout=120,
                       cwd=ROOT)  # fmt: skip
    assert r.returncode == 0, r.stderr
    (imp,) = json.loads(r.stdout)["impacts"]
    assert imp["impact_velocity_mps"] == pytest.approx(3.5, rel=0.01)
    assert imp["penetration_depth_m"] == pytest.approx(truth["penetration_depth_m"], rel=0.01)


def test_the_board_simulator_makes_water_drops() -> None:
    board = Board(BLUEDROP, G, SensorModel(rate_hz=2000.0, noise_rms_g=0.01), seed=4, medium=WATER,
                  post_s=0.4)
    truth = board.start_drop("cohesive", 4.0, at_t_s=0.5)
    t, counts, lsb = board.samples_until(truth.t_end_s + 0.5)
    a = counts.astype(np.float64) * lsb
    cfg = AnalysisConfig(BLUEDROP, G, medium=WATER, resimulate=False)
    (res,) = analyze_trace(t, a, cfg, WATER_DET)
    assert res.report.impact_velocity_mps == pytest.approx(4.0, rel=0.02)
    assert res.report.penetration_depth_m == pytest.approx(truth.penetration_depth_m, rel=0.02)
    assert truth.t_release_s == truth.t_contact_s  # no fall: it descends to the bed
    with pytest.raises(ConfigError):  # a probe that floats has no terminal speed
        probe_for_terminal(Probe(1.0, 0.1, 30.0, 0.5), WATER, 3.0, G)
