"""Version 2 of the soil report on the wire (the field outputs as MAVLink 2 extension fields) and
the depth profile after it (SOILPROBE_DEPTH_PROFILE), through an in-memory link into the ground
station's state: what the service sends is what the ground station shows and logs."""

from __future__ import annotations

import importlib.util
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from groundstation import station as st
from groundstation.display import format_profile, format_report
from groundstation.log import record_line, report_record
from onboard.link import generate
from onboard.link import messages as lm
from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.link.profile import DEPTHS_PER_FRAME, ProfileAssembler, profile_to_msgs
from onboard.link.transport import MemoryBus
from onboard.profile import DepthProfile
from onboard.report import SoilClass, SoilReport

#: The version-1 payload of SOILPROBE_SOIL_REPORT (docs/wire.md section 7), as an old ground
#: station's generated code unpacks it: 153 bytes.
V1_FORMAT = "<QI" + "f" * 15 + "II" + "f" * 14 + "B16s"
FIELD_OUTPUTS = {"q_dyn_max_pa": 812e3, "q_sbc_max_pa": 245.5e3, "depth_at_q_sbc_max_m": 0.23,
                 "s_u_max_pa": 19.75e3, "relative_density_max_pct": 41.0,
                 "relative_density_albatal_pct": 35.5, "q_white_max_pa": None,
                 "firmness_factor_per_m": 3.25, "tilt_impact_deg": 2.5, "tilt_rest_deg": 4.0}


def _f32(x: float) -> float:
    return float(np.float32(x))


def _profile(n: int, step: float = 0.01) -> DepthProfile:
    z = step * np.arange(1, n + 1)
    q = 1e5 + 4e5 * z
    return DepthProfile(step, tuple(q), tuple(q / 2.5), tuple(np.maximum(q / 2.5 - 6e3 * z, 0) / 12))


def _report(**kw: Any) -> SoilReport:
    base: dict[str, Any] = dict(
        impact_id=5, t_contact_s=31.25, soil_class=SoilClass.COHESIVE, class_confidence=0.8,
        impact_velocity_mps=4.2, penetration_depth_m=0.5, peak_decel_g=5.1, duration_s=0.21,
        rho0_kgm3=None, rho_f_kgm3=1600.0, beta=0.05, fractional_density=0.6, sigma_c_pa=30e3,
        phi_deg=None, grain_size_mm=None, cbr=None, resilient_modulus_mpa=None,
        intervals={"sigma_c_pa": [25e3, 35e3]}, fit_rms_g=0.05, flags=[], missing_samples=0,
        profile=_profile(50), **FIELD_OUTPUTS)  # fmt: skip
    base.update(kw)
    return SoilReport(**base)


def _send(msgs: list[Any], tx: MavCodec, order: list[int] | None = None) -> list[Any]:
    """Through a MemoryBus, one frame per datagram (in ``order`` if given), decoded on the ground."""
    bus = MemoryBus()
    a, b = bus.endpoint("service"), bus.endpoint("gcs")
    frames = [tx.encode(m) for m in msgs]
    for i in order if order is not None else range(len(frames)):
        a.send(frames[i])
    rx, out = MavCodec(255, 190), []
    while (got := b.recv(0.0)) is not None:
        out += rx.decode(got[0])
    return out


def _feed(s: st.Station, msgs: list[Any], t: float = 0.0) -> list[st.Event]:
    out: list[st.Event] = []
    for m in msgs:
        out += s.feed(m, t, ("127.0.0.1", 5000))
    return out


def test_report_v2_round_trip_with_the_field_outputs() -> None:
    tx = MavCodec(1, 191)
    rep = _report()
    (msg,) = _send([lm.report_to_msg(tx, rep)], tx)
    assert msg.report_version == lm.REPORT_VERSION >= 2 and msg.profile_chunks == 3
    back = lm.msg_to_report(msg)
    for name, value in FIELD_OUTPUTS.items():
        got = getattr(back, name)
        assert (got is None) if value is None else got == _f32(value), name
    assert back.profile is None  # the profile travels in frames of its own


def test_an_old_ground_station_reads_the_v2_frame_as_version_1() -> None:
    """The extension adds bytes after the 153 of version 1 and leaves CRC_EXTRA as it was, so a
    receiver generated from the version-1 XML checks the CRC and unpacks its own 153 bytes."""
    tx = MavCodec(1, 191)
    rep = _report()
    frame = tx.encode(lm.report_to_msg(tx, rep))
    payload = frame[10 : 10 + frame[1]]
    assert len(payload) > 153
    old = struct.unpack(V1_FORMAT, payload[:153])
    v1 = lm.report_to_msg(tx, rep)  # the same message unpacked by the current dialect
    assert old[0] == v1.t_contact_us and old[1] == 5
    assert old[2:7] == tuple(_f32(x) for x in (0.8, 4.2, 0.5, 5.1, 0.21))
    assert dialect.MAVLink_soilprobe_soil_report_message.crc_extra == 110  # as in version 1


def test_a_version_1_sender_leaves_the_field_outputs_unknown_not_zero() -> None:
    tx = MavCodec(1, 191)
    msg = lm.report_to_msg(tx, _report())
    # what a version-1 service sends: no extension bytes (the receiver zero-fills them)
    for name in ("report_version", "profile_chunks"):
        setattr(msg, name, 0)
    for w in ("q_dyn_max", "q_sbc_max", "depth_at_q_sbc_max", "s_u_max", "relative_density_max",
              "relative_density_albatal", "q_white_max", "firmness_factor", "tilt_impact", "tilt_rest",
              "accel_gain", *(f"{p}_{e}" for p in lm.V3_INTERVALS.values() for e in ("lo", "hi"))):
        setattr(msg, w, 0.0)
    frame = tx.encode(msg)
    assert frame[1] <= 153  # MAVLink 2 cut the zero extension: the frame a version-1 sender makes
    (got,) = MavCodec(255, 190).decode(frame)
    back = lm.msg_to_report(got)
    assert all(getattr(back, n) is None for n in FIELD_OUTPUTS)
    assert lm.msg_profile_chunks(got) == 0
    s = st.Station()
    (ev,) = [e for e in _feed(s, [got]) if isinstance(e, st.ReportReceived)]  # shown at once
    assert ev.report.profile is None and "profile_incomplete" not in ev.report.flags


@pytest.mark.parametrize("n", [1, 19, 20, 21, 50, 100])
def test_profile_chunks(n: int) -> None:
    tx = MavCodec(1, 191)
    prof = _profile(n, 0.02)
    msgs = _send(profile_to_msgs(tx, 7, prof), tx)
    assert [m.get_type() for m in msgs] == ["SOILPROBE_DEPTH_PROFILE"] * math.ceil(n / DEPTHS_PER_FRAME)
    assert [m.chunk_index for m in msgs] == list(range(len(msgs)))
    assert {m.chunk_count for m in msgs} == {len(msgs)} and {m.total for m in msgs} == {n}
    assert sum(m.count for m in msgs) == n and {m.impact_id for m in msgs} == {7}
    asm = ProfileAssembler(7, len(msgs))
    done = [asm.add(m) for m in reversed(msgs)]  # any order
    assert done[-1] and not any(done[:-1])
    back = asm.profile()
    assert back is not None and back.size == n and back.step_m == _f32(0.02)
    for q in ("q_dyn_pa", "q_sbc_pa", "s_u_pa"):
        assert back.values(q) == tuple(_f32(x) for x in prof.values(q)), q


def test_the_ground_station_shows_and_logs_the_report_with_its_profile() -> None:
    tx = MavCodec(1, 191)
    rep = _report()
    msgs = _send(lm.report_to_msgs(tx, rep), tx)
    types = [m.get_type() for m in msgs]
    assert types[:4] == ["SOILPROBE_SOIL_REPORT"] + ["SOILPROBE_DEPTH_PROFILE"] * 3
    floats = {m.name: m.value for m in msgs if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert floats["QSBC_MAX"] == _f32(245.5e3) and floats["SU_MAX"] == _f32(19.75e3)
    assert floats["FIRMNESS"] == _f32(3.25) and floats["TILT_IMP"] == 2.5
    assert "QWHITE_MAX" not in floats  # None is not sent
    s = st.Station()
    reports = [e for e in _feed(s, msgs[:3], 1.0) if isinstance(e, st.ReportReceived)]
    assert reports == []  # held until its last profile frame
    (ev,) = [e for e in _feed(s, msgs[3:], 1.01) if isinstance(e, st.ReportReceived)]
    got = ev.report
    assert got.profile is not None and got.profile.size == 50 and got.flags == []
    assert got.profile.q_sbc_pa == tuple(_f32(x) for x in rep.profile.q_sbc_pa)  # type: ignore[union-attr]
    assert s.status(1.02)[0].reports == 1
    text = format_report(got, 1)
    assert "q_sbc max" in text and "245.5 kPa" in text and "depth profile, step 1 cm, 50 depths" in text
    line = record_line(report_record(got, 1, 1_797_000_000.0))
    back = SoilReport.from_dict({k: v for k, v in report_record(got, 1, 0.0).items()
                                 if k not in ("received_utc", "system_id")})  # fmt: skip
    assert '"q_sbc_pa": [' in line and back.profile == got.profile


def test_a_lost_profile_frame_shows_the_report_flagged_after_the_wait() -> None:
    tx = MavCodec(1, 191)
    msgs = _send(lm.report_to_msgs(tx, _report()), tx)
    s = st.Station()
    kept = [m for m in msgs if not (m.get_type() == "SOILPROBE_DEPTH_PROFILE" and m.chunk_index == 1)]
    assert not [e for e in _feed(s, kept, 10.0) if isinstance(e, st.ReportReceived)]
    assert s.expire(10.0 + st.PROFILE_WAIT_S / 2) == []
    (ev,) = s.expire(10.0 + st.PROFILE_WAIT_S)
    assert isinstance(ev, st.ReportReceived) and st.PROFILE_INCOMPLETE in ev.report.flags
    prof = ev.report.profile
    assert prof is not None and prof.size == 50
    assert all(math.isnan(x) for x in prof.q_dyn_pa[20:40])
    assert all(math.isfinite(x) for x in prof.q_dyn_pa[:20] + prof.q_dyn_pa[40:])
    assert "-" in format_profile(prof, max_rows=50)


def test_a_new_report_releases_the_one_held_before() -> None:
    tx = MavCodec(1, 191)
    first = _send([lm.report_to_msg(tx, _report(impact_id=1))], tx)
    second = _send(lm.report_to_msgs(tx, _report(impact_id=2)), tx)
    s = st.Station()
    assert not [e for e in _feed(s, first) if isinstance(e, st.ReportReceived)]
    evs = [e for e in _feed(s, second) if isinstance(e, st.ReportReceived)]
    assert [(e.report.impact_id, st.PROFILE_INCOMPLETE in e.report.flags) for e in evs] == [
        (1, True), (2, False)]


def _version_1_dialect(tmp: Path) -> Any:
    """The dialect as version 1 had it (the report without its extension, no profile message),
    generated by mavgen as an old ground station's code would be."""
    src = Path(generate.DIALECT_XML).read_text(encoding="utf-8")
    head, rest = src.split("      <extensions/>", 1)
    tail = rest[rest.index("    </message>") :]
    tail = tail[: tail.index('    <message id="59802"')] + tail[tail.index("  </messages>") :]
    for name in ("common.xml", "standard.xml", "minimal.xml"):
        (tmp / name).write_text((generate.DIALECT_DIR / name).read_text(encoding="utf-8"))
    xml = tmp / "soilprobe.xml"
    xml.write_text(head + tail, encoding="utf-8")
    out = generate.generate(tmp / "soilprobe_v1.py", xml)
    spec = importlib.util.spec_from_file_location("soilprobe_v1", out)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_generated_version_1_receiver_and_sender_interoperate(tmp_path: Path) -> None:
    old = _version_1_dialect(tmp_path)
    assert not hasattr(old, "MAVLink_soilprobe_depth_profile_message")
    assert old.MAVLink_soilprobe_soil_report_message.crc_extra == 110
    tx = MavCodec(1, 191)
    rep = _report()
    frames = [tx.encode(m) for m in lm.report_to_msgs(tx, rep)]
    rx = old.MAVLink(None, 255, 190)
    rx.robust_parsing = True
    got = [m for f in frames for m in (rx.parse_buffer(f) or [])]
    kinds = [m.get_type() for m in got]
    # the old receiver reads the report and the named values; the profile frames are unknown to it
    assert kinds[0] == "SOILPROBE_SOIL_REPORT" and "NAMED_VALUE_FLOAT" in kinds
    assert "SOILPROBE_DEPTH_PROFILE" not in kinds
    r = got[0]
    assert (r.impact_id, r.impact_velocity, r.sigma_c) == (5, _f32(4.2), _f32(30e3))
    assert not hasattr(r, "q_sbc_max")
    # and a version-1 service's report reaches a new ground station with the outputs unknown
    old_tx = old.MAVLink(None, 1, 191)
    frame = lm.report_to_msg(tx, rep)
    kw = {k: getattr(frame, k) for k in old.MAVLink_soilprobe_soil_report_message.fieldnames}
    kw["model_version"] = b"paper-1"
    v1 = old.MAVLink_soilprobe_soil_report_message(**kw)
    (back,) = MavCodec(255, 190).decode(v1.pack(old_tx))
    report = lm.msg_to_report(back)
    assert report.sigma_c_pa == _f32(30e3) and report.q_sbc_max_pa is None and report.profile is None
