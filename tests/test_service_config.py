"""Service configuration (file + overrides) and the parameter table's validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from onboard.analysis.uncertainty import ConstantsUncertainty
from onboard.errors import ConfigError
from onboard.service.config import PAPER_PROBE, load_config
from onboard.service.params import NAMES, ParamTable

ROOT = Path(__file__).resolve().parents[1]


def test_example_config_loads_and_flags_override() -> None:
    cfg = load_config(ROOT / "examples" / "service.toml")
    assert cfg.settings.probe == PAPER_PROBE
    assert (cfg.system_id, cfg.component_id, cfg.probe_bind) == (1, 191, ("127.0.0.1", 14580))
    assert cfg.gcs == (("127.0.0.1", 14550),) and not cfg.shared_socket
    cfg = load_config(ROOT / "examples" / "service.toml", {
        "gcs": ["10.0.0.2:14550", "10.0.0.3:14551"], "probe_file": str(ROOT / "examples/probe_small.toml"),
        "gravity_mps2": 1.62, "rho0_kgm3": 1600.0, "gcs_bind": "127.0.0.1:14580", "system_id": 7,
    })  # fmt: skip
    assert cfg.gcs == (("10.0.0.2", 14550), ("10.0.0.3", 14551))
    assert cfg.settings.probe.mass_kg == 2.5 and cfg.system_id == 7 and cfg.shared_socket
    assert cfg.settings.gravity_mps2 == cfg.settings.detector.gravity_mps2 == 1.62
    assert cfg.settings.rho0_kgm3 == 1600.0
    assert load_config(None, {"gcs": []}).gcs == ()


@pytest.mark.parametrize(("text", "field"), [
    ("[detector]\ntrigger_g = -1.0\n", "trigger_g"),
    ("[service]\nprobe_bind = 'nowhere'\n", "probe_bind"),
    ("[service]\nsystem_id = 0\n", "system_id"),
    ("[service]\nsource = 'radio'\n", "source"),
    ("[service]\nbogus = 1\n", "service.bogus"),
    ("[analysis]\ngravity_mps2 = 0.0\n", "gravity_mps2"),
    ("[probe]\nmass_kg = 8.0\n", "diameter_m"),
    ("[imu]\naxis = 'w'\n", "axis"),
    ("[service]\nkey_file = 'missing.key'\n", "key"),
    ("[service]\nprobe_component_id = 256\n", "probe_component_id"),
    ("[service]\nprobe_system_id = 'one'\n", "probe_system_id"),
    ("[service]\nsource = 'highres_imu'\nprobe_system_id = 1\n", "source"),
    ("[analysis]\nprofile_step_m = 0.0\n", "profile_step_m"),
    ("[analysis]\nprofile_step_m = 'fine'\n", "analysis.profile_step_m"),
    ("[analysis]\nmedium = 'mud'\n", "medium"),
    ("[analysis]\nn_kt = 0.5\n", "n_kt"),
    ("[service]\nsensor_ranges = {0 = 18.0}\n", "sensor_ranges"),
    ("[service]\nsensor_ranges = {0 = 18.0, x = 250.0}\n", "sensor_ranges"),
    ("[service]\nsensor_ranges = [18.0, 250.0]\n", "sensor_ranges"),
    ("[analysis]\nrate_law = 'cubic'\n", "rate_law"),
    ("[analysis]\nrate_k = 9.0\n", "rate_k"),
    ("[analysis]\nv_ref_mps = 0.0\n", "v_ref_mps"),
    ("[analysis]\nunit_weight_knm3 = 40.0\n", "unit_weight_knm3"),
    ("[analysis]\nbuoyancy_share = 1.0\n", "buoyancy_share"),
    ("[analysis]\nphi_range_deg = [45.0, 27.0]\n", "analysis.phi_range_deg"),
    ("[analysis]\nphi_range_deg = 45.0\n", "analysis.phi_range_deg"),
])  # fmt: skip
def test_bad_config_names_the_field(tmp_path: Path, text: str, field: str) -> None:
    f = tmp_path / "svc.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert e.value.field == field


def test_field_settings_and_ranges_from_the_file_and_the_flags(tmp_path: Path) -> None:
    cfg = load_config(ROOT / "examples" / "service.toml")
    fs = cfg.field_settings
    assert (fs.profile_step_m, fs.medium, fs.n_kt, cfg.sensor_ranges) == (0.01, None, 12.0, ())
    f = tmp_path / "svc.toml"
    f.write_text("[analysis]\nprofile_step_m = 0.02\nmedium = 'water'\nn_kt = 15\n"
                 "[service]\nsensor_ranges = {1 = 250.0, 0 = 18.0}\n")
    cfg = load_config(f)
    fs = cfg.field_settings
    assert (fs.profile_step_m, fs.medium, fs.n_kt) == (0.02, "water", 15.0)
    assert cfg.sensor_ranges == ((0, 18.0), (1, 250.0))
    cfg = load_config(f, {"profile_step_m": 0.005, "medium": "auto", "sensor_ranges": "2:2,3:50",
                          "rate_law": "asinh", "rate_k": 0.4, "v_ref_mps": 0.01,
                          "unit_weight_knm3": 7.5, "buoyancy_share": 0.3})  # fmt: skip
    fs = cfg.field_settings
    assert (fs.profile_step_m, fs.medium, fs.n_kt) == (0.005, None, 15.0)
    assert (fs.rate.law.value, fs.rate.k, fs.rate.v_ref_mps) == ("asinh", 0.4, 0.01)
    assert (fs.unit_weight_npm3, fs.buoyancy_share) == (7500.0, 0.3)
    assert cfg.sensor_ranges == ((2, 2.0), (3, 50.0))
    # a sand's phi range: the default, the file's, the flag's (the job's analysis takes it)
    assert load_config(None).phi_range_deg == (27.0, 45.0)
    f.write_text("[analysis]\nphi_range_deg = [30, 50]\n")
    assert load_config(f).phi_range_deg == (30.0, 50.0)
    assert load_config(f, {"phi_range_deg": "27,48"}).phi_range_deg == (27.0, 48.0)


def test_probe_ids_from_the_file_and_the_flags(tmp_path: Path) -> None:
    assert load_config(None).identity.fixed is None  # learned by default
    f = tmp_path / "svc.toml"
    f.write_text("[service]\nprobe_system_id = 1\nprobe_component_id = 0\nsource = 'batch'\n")
    ident = load_config(f).identity
    assert (ident.system_id, ident.component_id, ident.fixed) == (1, None, None)
    ident = load_config(f, {"probe_component_id": 158}).identity
    assert ident.fixed == (1, 158)
    f.write_text("[service]\nprobe_system_id = 1\nprobe_component_id = 158\nsource = 'highres_imu'\n")
    assert load_config(f).source == "highres_imu"


def test_the_probe_files_stated_uncertainties_reach_the_analysis(tmp_path: Path) -> None:
    # onboard analyze reads them from the probe file; the service took the defaults, so the same
    # probe file gave other intervals live
    assert load_config(None).uncertainty == ConstantsUncertainty()
    probe = tmp_path / "probe.toml"
    probe.write_text((ROOT / "examples" / "probe_paper.toml").read_text()
                     + "k0_uncertainty = 0.05\ngain_uncertainty = 0.02\nsensor_delay_s = 1e-4\n")
    f = tmp_path / "svc.toml"
    f.write_text(f"[service]\nprobe_file = '{probe}'\n")
    u = load_config(f).uncertainty
    assert (u.friction_rel, u.k0_rel, u.gain_rel, u.sensor_delay_s) == (0.2, 0.05, 0.02, 1e-4)
    f.write_text("[probe]\nmass_kg = 8.0\ndiameter_m = 0.051\ncone_half_angle_deg = 30.0\n"
                 "aftbody_length_m = 0.4\nfriction_coefficient = 0.3\nk0 = 0.5\n"
                 "friction_coefficient_uncertainty = 0.1\n")
    assert load_config(f).uncertainty.friction_rel == 0.1
    f.write_text(f"[service]\nprobe_file = '{probe}'\n[probe]\nmass_kg = 8.0\n")
    with pytest.raises(ConfigError, match="probe"):
        load_config(f)


def test_key_file_hex_or_raw(tmp_path: Path) -> None:
    (tmp_path / "hex.key").write_text("ab" * 32 + "\n")
    (tmp_path / "raw.key").write_bytes(bytes(range(32)))
    (tmp_path / "svc.toml").write_text("[service]\nkey_file = 'hex.key'\n")
    assert load_config(tmp_path / "svc.toml").signing_key == b"\xab" * 32
    assert load_config(None, {"key_file": str(tmp_path / "raw.key")}).signing_key == bytes(range(32))
    assert "signing_key" not in repr(load_config(None, {"key_file": str(tmp_path / "raw.key")}))


def test_param_table_refuses_what_does_not_construct() -> None:
    table = ParamTable(load_config(None).settings)
    assert [n for _, n, _ in table.items()] == list(NAMES)
    ok = table.set("PRB_MASS_KG", 9.5)
    assert ok.accepted and table.settings.probe.mass_kg == 9.5
    for name, value, why in [("PRB_MASS_KG", -1.0, "mass_kg"), ("PRB_CONE_DEG", 90.0, "cone"),
                             ("PRB_AFT_LEN_M", 0.01, "aftbody"), ("TRIG_G", float("nan"), "trigger_g"),
                             ("IMU_AXIS", 3.0, "IMU_AXIS"), ("IMU_SIGN", 0.5, "sign"),
                             ("GRAVITY", 0.0, "GRAVITY"), ("RHO0_KGM3", 50.0, "RHO0_KGM3")]:
        before = table.as_dict()
        r = table.set(name, value)
        assert not r.accepted and r.value == before[name] and table.as_dict() == before
        assert r.error.startswith(name) and why in r.error
    assert not table.set("NOPE", 1.0).accepted
    g = table.set("GRAVITY", 3.71)
    assert g.accepted and table.settings.detector.gravity_mps2 == 3.71
    assert table.set("RHO0_KGM3", 0.0).accepted and table.settings.rho0_kgm3 is None
    assert table.set("IMU_AXIS", 0.0).accepted and table.settings.imu.axis == "x"
