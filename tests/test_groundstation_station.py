"""Ground station state (pure): payloads, per-source packet loss, reports, texts, params, acks."""

from __future__ import annotations

from typing import Any

import pytest

from groundstation import station as st
from onboard.link import control
from onboard.link import messages as lm
from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.report import SoilClass, SoilReport

GCS = MavCodec(255, 190)


def report(**kw: Any) -> SoilReport:
    base: dict[str, Any] = dict(
        impact_id=3, t_contact_s=12.5, soil_class=SoilClass.COHESIVE, class_confidence=0.97,
        impact_velocity_mps=8.02, penetration_depth_m=0.213, peak_decel_g=41.2, duration_s=0.034,
        rho0_kgm3=1750.0, rho_f_kgm3=1838.0, beta=0.05, fractional_density=0.691,
        sigma_c_pa=40e3, phi_deg=None, grain_size_mm=None, cbr=4.5, resilient_modulus_mpa=46.0,
        intervals={"sigma_c_pa": [35e3, 45e3], "rho0_kgm3": [1700.0, 1800.0]}, fit_rms_g=0.52,
        flags=["fit_poor"], missing_samples=0,
    )  # fmt: skip
    base.update(kw)
    return SoilReport(**base)


def wire(tx: MavCodec, msg: Any) -> Any:
    """``msg`` as it arrives: encoded by ``tx`` and decoded by the ground station's codec."""
    (out,) = GCS.decode(tx.encode(msg))
    return out


def feed(s: st.Station, tx: MavCodec, msg: Any, t: float = 0.0) -> list[st.Event]:
    return s.feed(wire(tx, msg), t, ("127.0.0.1", 5000 + tx.system_id))


def test_new_payloads_in_order_heard_and_heartbeat_state() -> None:
    s = st.Station()
    a, b = MavCodec(2, 191), MavCodec(1, 191)
    ev = feed(s, a, control.heartbeat_msg(a, state=dialect.MAV_STATE_STANDBY), 1.0)
    assert ev == [st.PayloadHeard(2, 191, ("127.0.0.1", 5002))]
    assert feed(s, a, control.heartbeat_msg(a), 2.0) == []
    feed(s, b, control.heartbeat_msg(b), 2.5)
    assert s.system_ids == [2, 1]
    assert s.addr_of(1) == ("127.0.0.1", 5001) and s.addr_of(9) is None
    (sa, sb) = s.status(3.0)
    assert sa.system_id == 2 and sa.state == "ACTIVE" and sa.heartbeat_age_s == pytest.approx(1.0)
    assert sa.link_ok and sb.link_ok
    assert not s.status(6.0)[0].link_ok  # 4 s without heartbeat > 3 s


def test_own_system_id_ignored() -> None:
    s = st.Station(own_system_id=255)
    other_gcs = MavCodec(255, 191)
    assert feed(s, other_gcs, control.heartbeat_msg(other_gcs)) == []
    assert s.system_ids == []


def test_packet_loss_from_seq_gaps_per_source() -> None:
    s = st.Station()
    svc, board = MavCodec(1, 191), MavCodec(1, 158)
    for i in range(10):
        if i in (3, 7):
            svc.mav.seq = (svc.mav.seq + 2) % 256  # two frames "lost" each time
        feed(s, svc, control.heartbeat_msg(svc), 0.1 * i)
        feed(s, board, control.heartbeat_msg(board), 0.1 * i)  # its own seq: no loss
    (status,) = s.status(1.0)
    assert status.frames == 20 and status.lost_frames == 4
    assert status.loss_fraction == pytest.approx(4 / 24)


def test_seq_wraps_without_loss_and_big_jump_is_a_restart() -> None:
    s = st.Station()
    svc = MavCodec(1, 191)
    svc.mav.seq = 250
    for _ in range(12):  # 250 .. 255, 0 .. 5
        feed(s, svc, control.heartbeat_msg(svc))
    svc.mav.seq = (svc.mav.seq + 200) % 256  # a restart, not 200 lost frames
    feed(s, svc, control.heartbeat_msg(svc))
    assert s.status(0.0)[0].lost_frames == 0


def test_frame_rate_over_window() -> None:
    s = st.Station(rate_window_s=2.0)
    svc = MavCodec(1, 191)
    for i in range(40):  # 10 frames/s for 4 s
        feed(s, svc, control.heartbeat_msg(svc), 0.1 * i)
    assert s.status(3.95)[0].frames_per_s == pytest.approx(10.0, abs=0.6)
    assert s.status(100.0)[0].frames_per_s == 0.0


def test_report_and_link_figures() -> None:
    s = st.Station()
    svc = MavCodec(1, 191)
    events = [e for m in lm.report_to_msgs(svc, report()) for e in feed(s, svc, m, 5.0)]
    reports = [e for e in events if isinstance(e, st.ReportReceived)]
    assert len(reports) == 1 and reports[0].system_id == 1 and reports[0].recv_time_s == 5.0
    r = reports[0].report
    assert r.impact_id == 3 and r.soil_class is SoilClass.COHESIVE and r.phi_deg is None
    assert r.sigma_c_pa == pytest.approx(40e3) and r.flags == ["fit_poor"]
    texts = [e for e in events if isinstance(e, st.TextReceived)]
    assert [t.text for t in texts] == [lm.report_summary(r)]
    for name, value in (("SMP_RATE", 9980), ("SMP_LOST", 12), ("FRM_DROP", 1), ("OTHER", 5)):
        feed(s, svc, svc.mav.named_value_int_encode(0, name.encode(), value), 6.0)
    status = s.status(6.0)[0]
    assert (status.samples_per_s, status.probe_samples_lost, status.frames_dropped) == (9980, 12, 1)
    assert status.reports == 1 and status.heartbeat_age_s is None and not status.link_ok


def test_statustext_chunks_reassembled_per_source() -> None:
    s = st.Station()
    a, b = MavCodec(1, 191), MavCodec(2, 191)
    long_a, long_b = "A" * 60 + " end", "b" * 100  # 2 chunks; 100 = 2 full chunks + empty marker
    ma = lm.statustext_msgs(a, long_a, dialect.MAV_SEVERITY_WARNING)
    mb = lm.statustext_msgs(b, long_b, dialect.MAV_SEVERITY_INFO)
    assert len(ma) == 2 and len(mb) == 3
    out = []
    for x, y in zip(ma + [None], mb, strict=False):  # interleaved
        if x is not None:
            out += feed(s, a, x)
        out += feed(s, b, y)
    texts = {
        (e.system_id, e.text, e.severity, e.complete) for e in out if isinstance(e, st.TextReceived)
    }
    assert texts == {(1, long_a, dialect.MAV_SEVERITY_WARNING, True), (2, long_b, 6, True)}


def test_statustext_cut_short_is_shown_incomplete() -> None:
    s = st.Station()
    a = MavCodec(1, 191)
    first = lm.statustext_msgs(a, "x" * 120, 6)[0]
    assert feed(s, a, first) == [st.PayloadHeard(1, 191, ("127.0.0.1", 5001))]
    (cut, short) = feed(s, a, lm.statustext_msgs(a, "next", 6)[0])
    assert cut == st.TextReceived(1, 191, 6, "x" * 50, complete=False)
    assert short.text == "next" and short.complete


def test_param_value_and_command_ack_events() -> None:
    s = st.Station()
    svc, board = MavCodec(1, 191), MavCodec(1, 158)
    pv_msg = svc.mav.param_value_encode(b"DET_THRESH_G", 3.5, dialect.MAV_PARAM_TYPE_REAL32, 7, 2)
    (_, pv) = feed(s, svc, pv_msg)
    assert pv == st.ParamValue(1, 191, "DET_THRESH_G", 3.5, dialect.MAV_PARAM_TYPE_REAL32, 2, 7)
    assert s.params_of(1)["DET_THRESH_G"].value == 3.5 and s.params_of(3) == {}
    cmd = GCS.decode(GCS.encode(control.drop_preset_msg(GCS, 1, 158, control.DropPreset(1))))[0]
    (ack,) = feed(s, board, control.command_ack_msg(board, cmd, dialect.MAV_RESULT_ACCEPTED))
    assert ack == st.AckReceived(
        1, 158, control.CMD_DROP_PRESET, dialect.MAV_RESULT_ACCEPTED, 255, 190
    )


def test_frame_rate_of_a_payload_heard_for_less_than_the_window() -> None:
    s = st.Station(rate_window_s=5.0)
    svc = MavCodec(1, 191)
    for i in range(40):  # 20 frames/s for 2 s
        feed(s, svc, control.heartbeat_msg(svc), 10.0 + 0.05 * i)
    assert s.status(12.0)[0].frames_per_s == pytest.approx(20.0, abs=1.0)
    young = st.Station(rate_window_s=5.0)
    for i in range(3):
        feed(young, svc, control.heartbeat_msg(svc), 10.0 + 0.05 * i)
    assert young.status(10.1)[0].frames_per_s == pytest.approx(3.0)  # 1 s floor, not 60/s
