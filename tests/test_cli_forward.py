"""`python -m onboard forward`: outputs and one-line errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from onboard.__main__ import main

ROOT = Path(__file__).resolve().parents[1]
PROBE = ROOT / "examples" / "probe_paper.toml"
SOIL = ROOT / "examples" / "soil_paper_sand.toml"


def test_json_paper_case_as_subprocess() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "onboard", "forward", "--probe", str(PROBE), "--soil", str(SOIL),
         "--v0", "15.2", "--json"], capture_output=True, text=True, timeout=60, check=True)
    d = json.loads(out.stdout)
    assert d["penetration_depth_m"] == pytest.approx(0.290, abs=0.002)
    assert d["peak_decel_g"] == pytest.approx(142, abs=3)
    assert set(d["shares"]) == {"inertia", "friction", "strength"}
    assert d["shares"]["inertia"] == pytest.approx(0.55, abs=0.02)


def test_weight_flag_and_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_csv = tmp_path / "hist.csv"
    rc = main(["forward", "--probe", str(PROBE), "--soil", str(SOIL), "--v0", "15.2", "--weight",
               "--json", "--csv", str(out_csv)])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["penetration_depth_m"] == pytest.approx(0.308, abs=0.003)
    rows = list(csv.DictReader(out_csv.open()))
    assert {"time_s", "depth_m", "v_mps", "decel_g", "inertia_g", "friction_g", "strength_g"} \
        <= set(rows[0])
    assert float(rows[-1]["depth_m"]) == pytest.approx(d["penetration_depth_m"], abs=1e-9)
    assert float(rows[-1]["v_mps"]) == 0.0


def test_readable_summary(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["forward", "--probe", str(PROBE), "--soil", str(SOIL), "--v0", "15.2"]) == 0
    text = capsys.readouterr().out
    assert "penetration depth  0.2897 m" in text
    assert "peak deceleration  142.3 g" in text


PAPER_PROBE = dict(mass_kg=8.0, diameter_m=0.051, cone_half_angle_deg=30.0, aftbody_length_m=0.4,
                   friction_coefficient=0.3, k0=0.5)


def _toml(path: Path, d: dict[str, object]) -> Path:
    path.write_text("".join(f"{k} = {v!r}\n" for k, v in d.items()))
    return path


@pytest.mark.parametrize(("change", "field"), [
    ({"mass_kg": -8.0}, "mass_kg"),
    ({"cone_half_angle_deg": 90.0}, "cone_half_angle_deg"),
    ({"cone_half_angle_deg": 0.0}, "cone_half_angle_deg"),
    ({"diameter_m": "wide"}, "diameter_m"),
    ({"colour": 3.0}, "colour"),
])
def test_bad_probe_names_the_field(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                   change: dict[str, object], field: str) -> None:
    probe = _toml(tmp_path / "p.toml", {**PAPER_PROBE, **change})
    assert main(["forward", "--probe", str(probe), "--soil", str(SOIL), "--v0", "15"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert field in err


def test_missing_key_and_bad_beta_and_not_toml(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    no_k0 = {k: v for k, v in PAPER_PROBE.items() if k != "k0"}
    cases = [
        (_toml(tmp_path / "a.toml", no_k0), SOIL, "k0"),
        (PROBE, _toml(tmp_path / "s.toml", dict(rho0_kgm3=1700.0, beta=1.2, sigma_c_pa=0.0,
                                                phi_deg=30.0)), "beta"),
        (PROBE, _toml(tmp_path / "s2.toml", dict(rho0_kgm3=1700.0, sigma_c_pa=0.0, phi_deg=3.0)),
         "beta"),
    ]
    junk = tmp_path / "junk.toml"
    junk.write_text("this is = = not toml [")
    cases.append((junk, SOIL, "junk.toml"))
    for probe, soil, field in cases:
        assert main(["forward", "--probe", str(probe), "--soil", str(soil), "--v0", "15"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and field in err, err


def test_rho_f_instead_of_beta(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    soil = _toml(tmp_path / "s.toml", dict(rho0_kgm3=1730.0, rho_f_kgm3=1730.0 / (1 - 0.016),
                                           sigma_c_pa=0.0, phi_deg=45.0))
    assert main(["forward", "--probe", str(PROBE), "--soil", str(soil), "--v0", "15.2",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["penetration_depth_m"] == pytest.approx(0.2897,
                                                                                     abs=1e-4)
