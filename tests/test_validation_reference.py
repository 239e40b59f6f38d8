"""The independent acceptance reference (validation/): model.md section 9, its geometry against the
printed closed forms, its isolation from onboard/ and sim_sitl/, the committed set, the scorer."""

from __future__ import annotations

import ast
import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from validation.geometry import Cone, geometry
from validation.metrics import passes, score
from validation.refmodel import ProbeArrays, SoilArrays, simulate
from validation.sensor import SensorSpec, read_out
from validation.stagepoly import evaluate, stage_polys

ROOT = Path(__file__).resolve().parents[1]
SET = ROOT / "validation" / "set"
G0 = 9.80665


def _paper(n: int) -> ProbeArrays:
    one = np.ones(n)
    return ProbeArrays(8.0 * one, 0.051 * one, 30.0 * one, 0.4 * one, 0.3 * one, 0.5 * one)


def _sand(betas: list[float]) -> SoilArrays:
    one = np.ones(len(betas))
    return SoilArrays(1730.0 * one, np.array(betas), 0.0 * one, 45.0 * one)


def test_section9_peak_and_stages_at_the_real_step() -> None:
    # the paper case, no probe weight, Euler dt = 2 us (the step of the committed set), over the
    # first 6 ms: the peak (142.3 g at 3.3 ms) and the stage entries
    r = simulate(_paper(1), _sand([0.016]), np.full(1, 15.2), np.full(1, 9.81), 2e-6, weight=False,
                 t_max_s=6e-3)
    assert not r.stopped[0]
    assert r.peak_decel_mps2[0] / G0 == pytest.approx(142.3, abs=0.3)
    assert r.stage_entry_s[2][0] == pytest.approx(2.99e-3, abs=2e-5)
    assert r.stage_entry_s[3][0] == pytest.approx(4.15e-3, abs=2e-5)
    assert math.isnan(r.stage_entry_s[4][0])


def test_section9_depths_coarse_step() -> None:
    # model.md: converged to ~2e-5 m at dt = 1e-5 s (0.289765 against 0.289747 at 2e-6). The
    # paper case without and with the weight (0.2897, 0.308 m), and the rows beta = 0.26, 0.06
    # (Lp 0.4) without and with it
    betas = [0.016, 0.016, 0.26, 0.06, 0.26, 0.06]
    r = simulate(_paper(6), _sand(betas), np.full(6, 15.2), np.full(6, 9.81), 1e-5,
                 weight=np.array([False, True, False, False, True, True]))
    assert r.stopped.all()
    assert r.depth_m[0] == pytest.approx(0.28975, abs=5e-5)
    assert r.t_stop_s[0] == pytest.approx(0.0987, abs=5e-4)
    assert r.depth_m[1:] == pytest.approx([0.308, 1.501, 0.665, 1.672, 0.729], abs=1.5e-3)
    assert r.peak_decel_mps2[2:4] / G0 == pytest.approx([14.6, 55.0], abs=0.3)
    assert math.isnan(r.stage_entry_s[4][0]) and r.stage_entry_s[4][2] > 0  # buried at 0.26 only


@pytest.mark.parametrize("theta", [20.0, 30.0, 45.0])
@pytest.mark.parametrize("beta", [0.26, 0.06, 0.016])
def test_geometry_matches_printed_closed_forms_and_is_continuous(theta: float, beta: float) -> None:
    rp = 0.0255
    th = math.radians(theta)
    cone = Cone(np.array([rp]), np.array([th]), np.array([0.4]), np.array([beta]))
    s, c, q = math.sin(th), math.cos(th), math.sqrt(beta)
    lc = rp / math.tan(th)
    b1 = math.pi / 3 * s * s * (1 / q - 1) * (1 / q + 1 / c ** 2)  # A1, simplified form
    z = np.array([0.6 * lc])
    assert geometry(cone, z).volume_m3[0] == pytest.approx(b1 * z[0] ** 3, rel=1e-12)
    rmax = rp / q
    v3 = math.pi / 3 * (rmax ** 2 - rp ** 2) * lc / c ** 2  # A7 as the triangle B-C-G
    zc = lc / c ** 2 * (1 - s * s / q)
    a8 = math.pi * rmax * math.hypot(rmax, zc)  # A8
    g3 = geometry(cone, np.array([2 * lc / c ** 2]))
    assert g3.volume_m3[0] == pytest.approx(v3, rel=1e-12)
    assert g3.area_m2[0] == pytest.approx(a8, rel=1e-12)
    assert g3.flux_m2[0] == pytest.approx(math.pi * rp * rp * (1 / beta - 1), rel=1e-12)
    for zb in (lc, lc / c ** 2):  # V, F and A continuous at the 1|2 and 2|3 boundaries
        lo, hi = geometry(cone, np.array([zb * (1 - 1e-9)])), geometry(cone, np.array([zb * (1 + 1e-9)]))
        for f in ("volume_m3", "flux_m2", "area_m2"):
            assert getattr(hi, f)[0] == pytest.approx(getattr(lo, f)[0], rel=1e-6)
    # stage 2: F = dV_BCDG2/dZp + F_DFG2, F_DFG2 = d/dZp of the printed D-F-G solid (A6)
    k = (c / s) * (1 - q) / q

    def dfg(zz: float) -> float:
        u = zz - lc
        r1 = rp + k * u
        return math.pi / 3 * u * (rp * rp + rp * r1 + r1 * r1) - math.pi * rp * rp * u

    h = 1e-7
    for zz in np.linspace(lc * 1.01, lc / c ** 2 * 0.99, 5):
        dv = (geometry(cone, np.array([zz + h])).volume_m3[0]
              - geometry(cone, np.array([zz - h])).volume_m3[0]) / (2 * h)
        f_dfg = (dfg(zz + h) - dfg(zz - h)) / (2 * h)
        assert geometry(cone, np.array([zz])).flux_m2[0] == pytest.approx(dv + f_dfg, rel=1e-5)


def test_stage_polynomials_equal_the_point_geometry() -> None:
    rng = np.random.default_rng(3)
    n = 50
    cone = Cone(rng.uniform(0.015, 0.04, n), np.radians(rng.uniform(20, 45, n)),
                rng.uniform(0.2, 0.6, n), rng.uniform(0.01, 0.2, n))
    polys = stage_polys(cone)
    for frac in np.linspace(0.01, 3.0, 40):
        z = cone.z23_m * frac
        g = geometry(cone, z)
        for st in (1, 2, 3):
            m = np.minimum(g.stage, 3) == st
            if m.any():
                vol, flux, area = evaluate({k: v[m] for k, v in polys[st].coef.items()},
                                           z[m] / polys[st].z_ref_m[m])
                assert vol == pytest.approx(g.volume_m3[m], rel=1e-9)
                assert flux == pytest.approx(g.flux_m2[m], rel=1e-9)
                assert area == pytest.approx(g.area_m2[m], rel=1e-9)


def test_validation_imports_nothing_from_onboard_or_sim_sitl() -> None:
    files = sorted((ROOT / "validation").glob("*.py"))
    assert len(files) >= 8
    for path in files:
        if path.name == "score.py":  # the scorer runs the project's analysis on purpose
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                top = name.split(".")[0]
                assert top not in ("onboard", "sim_sitl", "tests"), f"{path.name} imports {name}"


def test_sensor_quantises_saturates_and_adds_bias() -> None:
    dt = 2e-6
    fine = np.concatenate([np.zeros(5000), np.full(5000, 3000.0), np.full(5000, 9.81)])
    spec = SensorSpec(10e3, 2, 3e3, 0.0, 0.4, 200 * G0)
    t, a, clipped = read_out(fine, dt, spec, noise_seed=1)
    lsb = 2 * 200 * G0 / 65536
    assert clipped and a.max() == pytest.approx(200 * G0 - lsb, abs=1e-9)
    assert np.allclose(a / lsb, np.rint(a / lsb))
    assert a[-10:] == pytest.approx(9.81 + 0.4, abs=lsb)
    assert np.diff(t) == pytest.approx(np.full(t.size - 1, 1e-4))
    # a 12-bit ADC (make_set --adc-bits 12): 16 times the step, the same rail
    _, a12, clipped12 = read_out(fine, dt, dataclasses.replace(spec, bits=12), noise_seed=1)
    lsb12 = 2 * 200 * G0 / 4096
    assert clipped12 and a12.max() == pytest.approx(200 * G0 - lsb12, abs=1e-9)
    assert np.allclose(a12 / lsb12, np.rint(a12 / lsb12))
    assert a12[-10:] == pytest.approx(9.81 + 0.4, abs=lsb12 / 2)


def _index() -> dict:
    return json.loads((SET / "index.json").read_text())


def test_committed_set_matches_its_index() -> None:
    idx = _index()
    subsets = {s: [e for e in idx["traces"] if e["subset"] == s] for s in ("main", "perturbed", "oom")}
    assert len(subsets["main"]) >= 120 and len(subsets["oom"]) >= 12
    assert len(subsets["perturbed"]) == len(subsets["main"])
    need = ("soil_class", "matrix_class", "gravity_mps2", "v0_mps", "depth_m", "t_contact_s",
            "rho0_kgm3", "rho_f_kgm3", "beta", "sigma_c_pa", "phi_deg", "grain", "probe", "sensor",
            "clipped", "layers")
    classes: dict[str, int] = {}
    for e in idx["traces"]:
        for key in ("csv", "truth", "probe"):
            assert (SET / e[key]).is_file(), e[key]
        truth = json.loads((SET / e["truth"]).read_text())
        assert all(k in truth for k in need), e["id"]
        probe = (SET / e["probe"]).read_text()
        assert "friction_coefficient" in probe and "k0" in probe
        if e["subset"] == "main":
            classes[truth["soil_class"]] = classes.get(truth["soil_class"], 0) + 1
            lo, hi = truth["depth_range_m"]
            assert lo <= truth["depth_m"] <= hi
            assert "perturbed" in truth and (SET / truth["perturbed"]["csv"]).is_file()
            if truth["soil_class"] in ("gravel", "mixed"):
                assert truth["grain"]["n_visible"] >= 2
    assert set(classes) == {"frictional", "cohesive", "gravel", "mixed"}
    assert max(classes.values()) - min(classes.values()) <= 1


def test_committed_csvs_parse_and_hold_the_contact() -> None:
    idx = _index()
    for e in [x for x in idx["traces"] if x["subset"] in ("main", "oom")][::7]:
        truth = json.loads((SET / e["truth"]).read_text())
        with open(SET / e["csv"], newline="") as f:
            rows = list(csv.reader(f))
        assert rows[0] == ["time_s", "accel_mps2"]
        t = np.array([float(r[0]) for r in rows[1:]])
        assert np.all(np.diff(t) > 0)
        assert t[0] < truth["t_contact_s"] < truth["t_stop_s"] <= t[-1]


def _perfect(truth: dict) -> dict:
    iv = {"impact_velocity_mps": truth["v0_mps"], "penetration_depth_m": truth["depth_m"],
          "rho0_kgm3": truth["rho0_kgm3"], "rho_f_kgm3": truth["rho_f_kgm3"], "beta": truth["beta"],
          "sigma_c_pa": truth["sigma_c_pa"], "phi_deg": truth["phi_deg"],
          "grain_size_mm": truth["grain"]["d_mm"] if truth["grain"] else None}
    rep = dict(iv, soil_class=truth["soil_class"], t_contact_s=truth["t_contact_s"])
    rep["intervals"] = {k: [0.99 * v, 1.01 * v + 1e-9] for k, v in iv.items() if v is not None}
    return rep


def test_score_of_perfect_and_of_wrong_reports() -> None:
    idx = _index()
    entries = [e for e in idx["traces"] if e["subset"] == "main"][:40]
    truths = {e["id"]: json.loads((SET / e["truth"]).read_text()) for e in entries}
    good = [{"id": i, "unknown": _perfect(t), "given": _perfect(t)} for i, t in truths.items()]
    s = score(good, truths)
    assert s["class_accuracy"] == 1.0 and s["depth_rel"] == 0.0 and s["contact_within_tol"] == 1.0
    assert s["coverage"]["unknown"]["pooled"]["coverage"] == 1.0
    ok = passes(s)
    assert all(v for k, v in ok.items() if k != "coverage_pooled") and not ok["coverage_pooled"]
    ids = list(truths)
    wrong = [{"id": i, "unknown": _perfect(truths[ids[(k + 1) % len(ids)]]), "given": None}
             for k, i in enumerate(ids)]
    w = score(wrong, truths)
    assert w["depth_rel"] > 0.05 and w["rho_f_rel_given"] == math.inf
    assert not passes(w)["depth_rel"]
