"""Bad configuration is refused with a message that names the field, and the previous valid value
stays in force: PARAM_SET to the real service process (signed, with a key), and the config file,
probe file, key file and flags of ``onboard run`` (one ``error:`` line, exit 2)."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from procs import KEY, Gcs, start_service, stop_all, write_key

from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.service.params import f32
from sim_sitl.procs import free_udp_ports

REAL32 = int(dialect.MAV_PARAM_TYPE_REAL32)
#: (param, bad value, the field the refusal must name)
BAD_SETS = [
    ("PRB_DIAM_M", -0.05, "diameter_m"),
    ("PRB_MASS_KG", math.nan, "mass_kg"),
    ("PRB_MASS_KG", 1e30, "[0.1, 1000] kg"),  # finite but no probe: outside the physical bounds
    ("PRB_CONE_DEG", 95.0, "cone_half_angle_deg"),
    ("PRB_MU", math.inf, "friction"),
    ("GRAVITY", 1000.0, "GRAVITY"),
    ("TRIG_G", -1.0, "trigger_g"),
    ("REST_WIN_S", -0.1, "rest_window_s"),
    ("MAX_IMP_S", math.nan, "max_impact_s"),
    ("IMU_AXIS", 5.0, "IMU_AXIS"),
]


def test_bad_param_sets_are_refused_by_field_and_the_old_value_stays(tmp_path: Path) -> None:
    key_file = write_key(tmp_path / "key.hex")
    gcs_bind = free_udp_ports(1)[0]
    gcs = Gcs(MavCodec(255, 190, KEY))
    svc, _ = start_service(tmp_path, gcs.port, "--gcs-bind", f"127.0.0.1:{gcs_bind}", "--key",
                           str(key_file), "--no-recordings", "--duration", "30")  # fmt: skip
    try:
        assert gcs.listen(5.0, lambda h: bool(gcs.of("HEARTBEAT")))
        gcs.send(gcs.codec.mav.param_request_list_encode(1, 191), gcs_bind)
        assert gcs.listen(3.0, lambda h: _all_params(gcs, 0.0))
        before = {p.param_id: p.param_value for p in gcs.of("PARAM_VALUE")}
        for name, value, field in BAD_SETS:
            t = time.monotonic()
            gcs.send(gcs.codec.mav.param_set_encode(1, 191, name.encode(), value, REAL32), gcs_bind)
            assert gcs.listen(3.0, lambda h, n=name, s=t: bool(
                [p for p in gcs.of("PARAM_VALUE", s) if p.param_id == n])), name
            (echo,) = [p for p in gcs.of("PARAM_VALUE", t) if p.param_id == name]
            assert echo.param_value == before[name], (name, echo.param_value)  # old value in force
            assert gcs.listen(1.0, lambda h, n=name, s=t: any(x.startswith(f"param {n} refused: ")
                                                              for x in gcs.texts(s)))
            text = next(x for x in gcs.texts(t) if x.startswith(f"param {name} refused: "))
            assert field in text, text
        t = time.monotonic()  # an unknown name is named too
        gcs.send(gcs.codec.mav.param_set_encode(1, 191, b"NO_SUCH", 1.0, REAL32), gcs_bind)
        assert gcs.listen(2.0, lambda h: "param NO_SUCH: unknown" in gcs.texts(t))
        t = time.monotonic()  # and a good value after all that is taken
        gcs.send(gcs.codec.mav.param_set_encode(1, 191, b"PRB_DIAM_M", 0.06, REAL32), gcs_bind)
        assert gcs.listen(2.0, lambda h: any(p.param_value == f32(0.06)
                                             for p in gcs.of("PARAM_VALUE", t)))
        t = time.monotonic()
        gcs.send(gcs.codec.mav.param_request_list_encode(1, 191), gcs_bind)
        assert gcs.listen(3.0, lambda h: _all_params(gcs, t))
        after = {p.param_id: p.param_value for p in gcs.of("PARAM_VALUE", t)}
        svc.popen.terminate()
        assert svc.finish(15.0).clean
    finally:
        stop_all([svc])
        gcs.close()
    assert after == {**before, "PRB_DIAM_M": f32(0.06)}


def _all_params(gcs: Gcs, since: float) -> bool:
    """Has every parameter of the table (PARAM_VALUE.param_count of them) come since ``since``?
    (Waiting for a fixed 16 took the snapshot before the table's last two had arrived.)"""
    got = gcs.of("PARAM_VALUE", since)
    return bool(got) and len({p.param_id for p in got}) >= got[0].param_count


def _run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    port = free_udp_ports(1)[0]
    return subprocess.run([sys.executable, "-m", "onboard", "run", "--probe-bind", f"127.0.0.1:{port}",
                           "--no-recordings", "--duration", "3", *args],
                          capture_output=True, text=True, timeout=30, cwd=tmp_path)  # fmt: skip


def _files(tmp: Path) -> dict[str, list[str]]:
    """Each bad case: the flags to pass (files written here) and the field its error must name."""
    (tmp / "thin.toml").write_text((Path(__file__).parents[1] / "examples" / "probe_paper.toml")
                                   .read_text().replace("diameter_m = 0.051", "diameter_m = -0.05"))
    (tmp / "cone.toml").write_text("[probe]\nmass_kg = 8.0\ndiameter_m = 0.051\n"
                                   "cone_half_angle_deg = 95.0\naftbody_length_m = 0.4\n"
                                   "friction_coefficient = 0.3\nk0 = 0.5\n")
    (tmp / "trig.toml").write_text("[detector]\nrest_window_s = nan\n")
    (tmp / "short.key").write_bytes(b"\x01" * 31)
    (tmp / "hex.key").write_text("zz" * 32 + "\n")
    (tmp / "keycfg.toml").write_text('[service]\nkey_file = "hex.key"\n')
    return {
        "diameter_m": ["--probe", str(tmp / "thin.toml")],
        "cone_half_angle_deg": ["--config", str(tmp / "cone.toml")],
        "rest_window_s": ["--config", str(tmp / "trig.toml")],
        "gravity_mps2": ["--gravity", "0"],
        "rho0_kgm3": ["--rho0", "-5"],
        "system_id": ["--system-id", "0"],
        "probe_system_id": ["--probe-system-id", "300"],
        "key": ["--key", str(tmp / "short.key")],
        "key ": ["--key", str(tmp / "missing.key")],
        "key  ": ["--config", str(tmp / "keycfg.toml")],
    }


@pytest.mark.parametrize("case", list(range(10)))
def test_bad_file_or_flag_is_one_line_naming_the_field_exit_2(tmp_path: Path, case: int) -> None:
    field, args = list(_files(tmp_path).items())[case]
    r = _run(tmp_path, *args)
    assert r.returncode == 2, r.stderr[-1500:]
    assert "Traceback" not in r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert re.match(rf"error: .*{re.escape(field.strip())}", line), line
    assert KEY.hex() not in r.stderr
