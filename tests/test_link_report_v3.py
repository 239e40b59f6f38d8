"""Version 3 of the soil report on the wire: the intervals of the speed, depth, contact time, grain
size and resilient modulus, and the gain the analysis used, as MAVLink 2 extension fields after
version 2's; what the analysis reports is what the ground station gets."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from committed_set import load_drop
from test_link_report_v2 import _report, _send

from groundstation import station as st
from onboard.analysis.pipeline import analyze_trace
from onboard.link import messages as lm
from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect

V3 = {"impact_velocity_mps": [4.13, 4.27], "penetration_depth_m": [0.487, 0.513],
      "t_contact_s": [86400.123401, 86400.123498], "grain_size_mm": [11.5, 15.25],
      "resilient_modulus_mpa": [31.0, 62.5], "accel_gain": [0.9871, 1.0035]}


def _f32(x: float) -> float:
    return float(np.float32(x))


def _v3_report(**kw: Any) -> Any:
    return _report(t_contact_s=86400.12345, accel_gain=0.9953,
                   intervals={"sigma_c_pa": [25e3, 35e3], **V3}, **kw)


def test_report_v3_round_trip_with_the_intervals_and_the_gain() -> None:
    tx = MavCodec(1, 191)
    (msg,) = _send([lm.report_to_msg(tx, _v3_report())], tx)
    assert msg.report_version == lm.REPORT_VERSION == 3
    back = lm.msg_to_report(msg)
    assert back.accel_gain == _f32(0.9953)
    for name, (lo, hi) in V3.items():
        got_lo, got_hi = back.intervals[name]
        if name == "t_contact_s":  # travels as offsets from t_contact_us: to the microsecond
            assert abs(got_lo - lo) < 1e-6 and abs(got_hi - hi) < 1e-6
        else:
            assert (got_lo, got_hi) == (_f32(lo), _f32(hi)), name
    assert back.intervals["sigma_c_pa"] == [_f32(25e3), _f32(35e3)]


def test_an_interval_the_report_lacks_stays_absent() -> None:
    tx = MavCodec(1, 191)
    (msg,) = _send([lm.report_to_msg(tx, _report(intervals={}))], tx)
    assert math.isnan(msg.impact_velocity_lo) and math.isnan(msg.accel_gain)
    back = lm.msg_to_report(msg)
    assert back.intervals == {} and back.accel_gain is None


def test_a_version_2_sender_leaves_the_version_3_fields_unknown_not_zero() -> None:
    tx = MavCodec(1, 191)
    msg = lm.report_to_msg(tx, _v3_report())
    # what a version-2 service sends: no version-3 bytes (the receiver zero-fills them)
    msg.report_version = 2
    msg.accel_gain = 0.0
    for prefix in lm.V3_INTERVALS.values():
        setattr(msg, f"{prefix}_lo", 0.0)
        setattr(msg, f"{prefix}_hi", 0.0)
    frame = tx.encode(msg)
    assert frame[1] <= 195  # MAVLink 2 cut the zeros: the frame a version-2 sender makes
    (got,) = MavCodec(255, 190).decode(frame)
    back = lm.msg_to_report(got)
    assert back.accel_gain is None and not set(V3) & set(back.intervals)
    assert back.q_dyn_max_pa == _f32(812e3)  # version 2's fields still read
    assert back.intervals["sigma_c_pa"] == [_f32(25e3), _f32(35e3)]


def test_the_analysis_report_reaches_the_ground_station_with_its_intervals() -> None:
    """A drop of the committed set through the analysis, the wire and the ground station's state:
    every interval the analysis gave the speed, depth, contact and gain arrives."""
    t, a, cfg, _ = load_drop("003")
    (result,) = analyze_trace(t, a, cfg)
    rep = result.report
    assert rep.accel_gain is not None and set(V3) - {"grain_size_mm", "resilient_modulus_mpa"} \
        <= set(rep.intervals)
    tx = MavCodec(1, 191)
    got = _send(lm.report_to_msgs(tx, rep), tx)
    s = st.Station()
    events = []
    for m in got:
        events += s.feed(m, 0.0, ("127.0.0.1", 5000))
    (ev,) = [e for e in events if isinstance(e, st.ReportReceived)]
    shown = ev.report
    assert shown.accel_gain == _f32(rep.accel_gain)
    for name in rep.intervals:
        if name in V3 and name != "t_contact_s":
            assert shown.intervals[name] == [_f32(x) for x in rep.intervals[name]], name
    lo, hi = rep.intervals["t_contact_s"]
    assert np.allclose(shown.intervals["t_contact_s"], [lo, hi], rtol=0, atol=1e-6)
    assert any(m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "GAIN" for m in got)
    assert dialect.MAVLink_soilprobe_soil_report_message.crc_extra == 110
