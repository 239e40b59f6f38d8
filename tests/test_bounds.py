"""One table of physical bounds (onboard.bounds), refused the same way by every source: PARAM_SET
(ParamTable here; the real service in test_reliability_config and below, through the ground
station), the service's config file, probe and soil files, and the flags of onboard run / analyze /
forward, sim_sitl trace / hardware / replay and groundstation. docs/service.md shows the table."""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from procs import start_service, stop_all

from groundstation.__main__ import main as gcs_main
from onboard.__main__ import main as onboard_main
from onboard.bounds import BOUNDS, BY_FIELD, BY_PARAM, check, markdown_table
from onboard.configfiles import load_probe, load_soil
from onboard.detect import DetectorConfig
from onboard.errors import ConfigError
from onboard.physics import Probe
from onboard.service.config import load_config
from onboard.service.params import PARAMS, ParamTable
from onboard.tracefile import write_trace_csv
from sim_sitl.__main__ import main as sim_main
from sim_sitl.procs import free_udp_ports

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "probe_paper.toml"
SOIL = ROOT / "examples" / "soil_clay.toml"


def test_docs_service_md_shows_the_table_of_the_code() -> None:
    text = (ROOT / "docs" / "service.md").read_text()
    m = re.search(r"<!-- bounds-table:[^\n]*-->\n(.*?)\n<!-- /bounds-table -->", text, re.S)
    assert m is not None, "docs/service.md has no bounds-table block"
    assert m.group(1) == markdown_table()
    rows = [r for r in m.group(1).splitlines()[2:]]
    assert len(rows) == len(BOUNDS)
    for row, b in zip(rows, BOUNDS, strict=True):  # the cells say the numbers the code checks
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[0] == f"`{b.field}`"
        assert float(cells[3].split()[-1]) == b.lo and float(cells[4]) == b.hi


def test_every_continuous_setting_has_a_bound() -> None:
    probe_fields = {f.name for f in dataclasses.fields(Probe)}
    det_fields = {f.name for f in dataclasses.fields(DetectorConfig)}
    assert probe_fields | det_fields <= set(BY_FIELD)
    continuous = {p.name for p in PARAMS if not p.name.startswith("IMU_")}
    assert continuous == set(BY_PARAM)
    for b in BOUNDS:
        assert b.lo < b.hi and b.why
        assert b.check(b.lo) == b.lo and b.check(b.hi) == b.hi  # closed range
        for bad in (math.nextafter(b.lo, -math.inf), math.nextafter(b.hi, math.inf), math.nan,
                    math.inf):
            if b.zero_means_unknown and bad == 0:
                continue
            with pytest.raises(ConfigError):
                b.check(bad)
    assert check("rho0_kgm3", 0.0) == 0.0  # 0 = unknown


def test_small_bodies_and_heavy_probes_inside_typos_outside() -> None:
    assert check("gravity_mps2", 1e-3) == 1e-3 and check("gravity_mps2", 24.8) == 24.8
    Probe(0.1, 0.005, 30.0, 0.05)
    Probe(1000.0, 1.0, 60.0, 3.0)
    with pytest.raises(ConfigError) as e:
        Probe(1e30, 0.051, 30.0, 0.4)
    assert e.value.field == "mass_kg" and "[0.1, 1000] kg" in e.value.message
    assert "got 1e+30" in e.value.message


def test_param_set_out_of_range_is_refused_with_the_old_value() -> None:
    table = ParamTable(load_config(None).settings)
    cases = [("PRB_MASS_KG", 1e30, "[0.1, 1000] kg"), ("PRB_DIAM_M", 2.0, "[0.005, 1] m"),
             ("PRB_CONE_DEG", 2.0, "[5, 85] deg"), ("PRB_AFT_LEN_M", 50.0, "[0, 10] m"),
             ("PRB_MU", 3.0, "[0, 1.5]"), ("PRB_K0", 10.0, "[0, 3]"),
             ("GRAVITY", 1e-4, "[0.001, 30] m/s^2"), ("GRAVITY", 50.0, "[0.001, 30] m/s^2"),
             ("RHO0_KGM3", 9000.0, "0 (unknown) or [100, 6000] kg/m^3"),
             ("TRIG_G", 5000.0, "[0.2, 1000] g"), ("REST_TOL_G", 0.001, "[0.01, 5] g"),
             ("REST_WIN_S", 5.0, "[0.005, 2] s"), ("PRE_S", 10.0, "[0.005, 5] s"),
             ("MAX_IMP_S", 100.0, "[0.05, 60] s"), ("REST_HOLD_S", 6.0, "[0, 5] s")]  # fmt: skip
    assert {n for n, _, _ in cases} == set(BY_PARAM)
    for name, value, rng in cases:
        before = table.as_dict()
        r = table.set(name, value)
        assert not r.accepted and r.value == before[name] and table.as_dict() == before, name
        assert r.error.startswith(f"{name}: ") and rng in r.error and f"got {value:g}" in r.error, r.error
    assert table.set("GRAVITY", 1e-3).accepted and table.settings.gravity_mps2 == 1e-3
    assert table.set("PRB_MASS_KG", 1000.0).accepted


@pytest.mark.parametrize(("text", "field"), [
    ("[probe]\nmass_kg = 1e30\ndiameter_m = 0.051\ncone_half_angle_deg = 30.0\n"
     "aftbody_length_m = 0.4\nfriction_coefficient = 0.3\nk0 = 0.5\n", "mass_kg"),
    ("[analysis]\ngravity_mps2 = 50.0\n", "gravity_mps2"),
    ("[analysis]\nrho0_kgm3 = 9000.0\n", "rho0_kgm3"),
    ("[detector]\ntrigger_g = 5000.0\n", "trigger_g"),
    ("[detector]\nmax_impact_s = 600.0\n", "max_impact_s"),
])  # fmt: skip
def test_config_file_out_of_range(tmp_path: Path, text: str, field: str) -> None:
    f = tmp_path / "svc.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert e.value.field == field and BY_FIELD[field].describe() in e.value.message


def test_probe_and_soil_files_out_of_range(tmp_path: Path) -> None:
    probe = tmp_path / "p.toml"
    probe.write_text(PAPER.read_text().replace("diameter_m = 0.051", "diameter_m = 1.5"))
    with pytest.raises(ConfigError) as e:
        load_probe(probe)
    assert e.value.field == "diameter_m" and "[0.005, 1] m" in e.value.message
    soil = tmp_path / "s.toml"
    soil.write_text("rho0_kgm3 = 9000.0\nbeta = 0.05\nsigma_c_pa = 0.0\nphi_deg = 30.0\n")
    with pytest.raises(ConfigError) as e:
        load_soil(soil)
    assert e.value.field == "rho0_kgm3"
    soil.write_text("rho0_kgm3 = 1700.0\nbeta = 0.05\nsigma_c_pa = 0.0\nphi_deg = 75.0\n")
    with pytest.raises(ConfigError) as e:
        load_soil(soil)
    assert e.value.field == "phi_deg" and "[0, 60] deg" in e.value.message


def _files(tmp: Path) -> dict[str, Path]:
    heavy = tmp / "heavy.toml"
    heavy.write_text(PAPER.read_text().replace("mass_kg = 8.0", "mass_kg = 1e30"))
    dense = tmp / "dense.toml"
    dense.write_text("rho0_kgm3 = 9000.0\nbeta = 0.05\nsigma_c_pa = 0.0\nphi_deg = 30.0\n")
    trace = tmp / "rest.csv"
    write_trace_csv(trace, np.arange(200) / 1e4, np.full(200, 9.81))
    return {"heavy": heavy, "dense": dense, "trace": trace, "out": tmp / "out.csv"}


Runner = Callable[[list[str]], int]
#: (runner, argv with {names} of _files, the name the line must carry, the range it must say)
CLI_CASES: list[tuple[Runner, str, str, str]] = [
    (onboard_main, "run --gravity 1e-4 --no-recordings --probe-bind 127.0.0.1:1", "gravity_mps2",
     "[0.001, 30] m/s^2"),
    (onboard_main, "run --rho0 9000 --no-recordings --probe-bind 127.0.0.1:1", "rho0_kgm3",
     "[100, 6000] kg/m^3"),
    (onboard_main, "run --probe {heavy} --no-recordings --probe-bind 127.0.0.1:1", "mass_kg",
     "[0.1, 1000] kg"),
    (onboard_main, "analyze {trace} --probe {heavy}", "mass_kg", "[0.1, 1000] kg"),
    (onboard_main, f"analyze {{trace}} --probe {PAPER} --gravity 50", "--gravity", "[0.001, 30]"),
    (onboard_main, f"analyze {{trace}} --probe {PAPER} --rho0 9000", "--rho0", "[100, 6000]"),
    (onboard_main, f"analyze {{trace}} --probe {PAPER} --trigger-g 5000", "--trigger-g",
     "[0.2, 1000] g"),
    (onboard_main, f"forward --probe {PAPER} --soil {SOIL} --v0 500", "--v0", "[0.1, 100] m/s"),
    (onboard_main, f"forward --probe {PAPER} --soil {{dense}} --v0 5", "rho0_kgm3", "[100, 6000]"),
    (onboard_main, f"forward --probe {PAPER} --soil {SOIL} --v0 5 --gravity 0", "--gravity",
     "[0.001, 30]"),
    (sim_main, f"trace --soil clay --probe {PAPER} --v0 5 --gravity 50 --out {{out}}", "--gravity",
     "[0.001, 30]"),
    (sim_main, "trace --soil clay --probe {heavy} --v0 5 --out {out}", "mass_kg", "[0.1, 1000]"),
    (sim_main, f"trace --soil {{dense}} --probe {PAPER} --v0 5 --out {{out}}", "rho0_kgm3",
     "[100, 6000]"),
    (sim_main, "hardware --gravity 1e-5 --duration 1", "--gravity", "[0.001, 30]"),
    (sim_main, "hardware --probe {heavy} --duration 1", "mass_kg", "[0.1, 1000]"),
    (sim_main, "replay {trace} --gravity 100", "--gravity", "[0.001, 30]"),
    (gcs_main, "--drop cohesive --gravity 50 --timeout 1", "--gravity", "[0.001, 30]"),
]


@pytest.mark.parametrize("case", range(len(CLI_CASES)))
def test_command_line_out_of_range_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], case: int
) -> None:
    runner, argv, name, rng = CLI_CASES[case]
    files = {k: str(v) for k, v in _files(tmp_path).items()}
    assert runner(argv.format(**files).split()) == 2
    err = capsys.readouterr().err.strip().splitlines()
    line = err[-1]
    assert "error: " in line and name in line and rng in line and "got " in line, line
    assert not Path(files["out"]).exists()


def test_ground_station_set_out_of_range_is_refused_by_the_real_service(tmp_path: Path) -> None:
    gcs_port, gcs_bind = free_udp_ports(2)
    svc, _ = start_service(tmp_path, gcs_port, "--gcs-bind", f"127.0.0.1:{gcs_bind}",
                           "--no-recordings", "--duration", "30")  # fmt: skip
    try:
        p = subprocess.run([sys.executable, "-m", "groundstation", "--listen", f"127.0.0.1:{gcs_port}",
                            "--connect", f"127.0.0.1:{gcs_bind}", "--set", "PRB_MASS_KG=1e30",
                            "--set", "GRAVITY=3.71", "--timeout", "15", "--status-interval", "0"],
                           capture_output=True, text=True, timeout=30, cwd=ROOT)  # fmt: skip
        svc.popen.terminate()
        assert svc.finish(15.0).clean
    finally:
        stop_all([svc])
    assert p.returncode == 4, p.stdout + p.stderr  # 4: a set was refused
    lines = p.stdout.splitlines()
    assert "PRB_MASS_KG refused, still 8" in lines, lines
    assert any(x.startswith("GRAVITY = 3.71") and "(ok)" in x for x in lines), lines
    refusal = [x for x in lines if "PRB_MASS_KG" in x and "[0.1, 1000] kg" in x]
    assert refusal and "1e+30" in refusal[0], lines
