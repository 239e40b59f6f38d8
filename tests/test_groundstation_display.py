"""Ground station text (pure): report table, status, parameter and drop lines, log records."""

from __future__ import annotations

import json
import math

from test_groundstation_station import report

from groundstation import display
from groundstation.log import record_line, report_record, utc_iso
from groundstation.station import PayloadStatus
from onboard.link.dialect import soilprobe as dialect
from onboard.report import SoilReport, fields_shown
from onboard.report_schema import Display

ROW_LABELS = ("rho0", "rho_f", "beta", "fractional density", "sigma_c", "phi", "grain size", "CBR",
              "Mr", "fit RMS", "accelerometer gain")  # fmt: skip
#: the field outputs' rows (docs/field.md), after the model's
FIELD_LABELS = tuple(f.spec.label for f in fields_shown(Display.GCS) if f.name.endswith(
    ("_pa", "_pct", "_per_m", "_deg", "_m")) and f.spec.label not in ROW_LABELS)


def test_report_table_headline_rows_and_units() -> None:
    lines = display.format_report(report(), 1).splitlines()
    assert lines[0] == (
        "impact 3 (sys 1)  cohesive (97 %)  v 8.02 m/s  depth 0.213 m  peak 41.2 g  "
        "duration 34.0 ms"
    )
    rows = {}
    for line in lines[1:]:
        labels = (*FIELD_LABELS, *ROW_LABELS, "flags", "missing samples", "model")
        label = next(x for x in labels if line[2:].startswith(x))
        rows[label] = line
    assert [x for x in ROW_LABELS if x not in rows] == []
    assert "40.0 kPa" in rows["sigma_c"] and "90 % [35.0, 45.0]" in rows["sigma_c"]
    assert "1750 kg/m3" in rows["rho0"] and "[1700, 1800]" in rows["rho0"]
    assert "90 %" not in rows["rho_f"]  # no interval sent for it here
    assert rows["phi"].split()[1:] == ["-", "deg"]  # unknown
    assert "46 MPa" in rows["Mr"] and "0.520 g" in rows["fit RMS"]
    assert rows["accelerometer gain"].split()[2] == "-"  # not known to this report
    assert rows["flags"].split() == ["flags", "fit_poor"]
    assert rows["model"].split() == ["model", "paper-1"]
    # the field outputs, unknown here (a report without them, e.g. from a version-1 sender)
    assert len(FIELD_LABELS) == 10 and all(rows[x].split()[-2] == "-" for x in FIELD_LABELS)


def test_the_headline_carries_the_speed_and_depth_intervals() -> None:
    iv = {"impact_velocity_mps": [7.95, 8.09], "penetration_depth_m": [0.2081, 0.2179],
          "accel_gain": [0.9871, 1.0035]}
    lines = display.format_report(report(intervals=iv, accel_gain=0.9953), 1).splitlines()
    assert lines[0] == (
        "impact 3 (sys 1)  cohesive (97 %)  v 8.02 m/s [7.95, 8.09]  depth 0.213 m [0.208, 0.218]"
        "  peak 41.2 g  duration 34.0 ms"
    )
    gain = next(x for x in lines if x[2:].startswith("accelerometer gain"))
    assert gain.split()[2:] == ["0.9953", "90", "%", "[0.9871,", "1.0035]"]


def test_report_table_values_are_aligned() -> None:
    lines = display.format_report(report(), 1).splitlines()[1:11]
    # Values end in the same column (right-aligned), units start in the same column.
    ends = {line.index(" ", 21) for line in lines}
    assert len(ends) == 1


def test_report_table_flags_none_missing_samples_and_nan() -> None:
    r = report(flags=[], missing_samples=4, intervals={}, duration_s=math.nan, cbr=None)
    text = display.format_report(r, 2)
    assert "(sys 2)" in text and "duration - ms" in text and "90 %" not in text
    assert "missing samples    4" in text and "flags              none" in text
    assert [x for x in text.splitlines() if x.split()[0] == "CBR"][0].split()[2] == "-"


def _status(**kw: object) -> PayloadStatus:
    base: dict[str, object] = dict(
        system_id=1, addr=("127.0.0.1", 40000), heartbeat_age_s=0.42, link_ok=True, state="ACTIVE",
        frames=250, frames_per_s=12.04, lost_frames=3, loss_fraction=3 / 253, samples_per_s=10000,
        probe_samples_lost=7, frames_dropped=0, reports=2,
    )  # fmt: skip
    base.update(kw)
    return PayloadStatus(**base)  # type: ignore[arg-type]


def test_status_line() -> None:
    line = display.format_status(_status())
    assert line.startswith("sys 1 127.0.0.1:40000  ok  heartbeat 0.4 s ago (ACTIVE)")
    assert "12.0 frames/s" in line and "loss 1.2 % (3 lost of 253)" in line
    assert "probe 10000 samples/s, 7 lost, 0 frames dropped" in line and line.endswith("reports 2")
    unknown = dict(heartbeat_age_s=None, samples_per_s=None, probe_samples_lost=None,
                   frames_dropped=None, addr=None)  # fmt: skip
    quiet = display.format_status(_status(link_ok=False, **unknown))
    assert "sys 1 ?  LOST  no heartbeat" in quiet and "probe ? samples/s  reports" in quiet


def test_statustext_line() -> None:
    assert display.format_text(2, "SOIL#1 cohesive") == "[sys 2] SOIL#1 cohesive"
    assert display.format_text(2, "cut", complete=False) == "[sys 2] cut..."


def test_param_lines() -> None:
    real, i32 = dialect.MAV_PARAM_TYPE_REAL32, dialect.MAV_PARAM_TYPE_INT32
    assert display.format_param_set("DET_G", 0.1, 0.10000000149011612, real) == "DET_G = 0.1 (ok)"
    assert display.format_param_set("DET_G", 0.2, 0.1, real) == "DET_G refused, still 0.1"
    assert display.format_param_set("RATE", 5.0, 5.0, i32) == "RATE = 5 (ok)"
    assert display.format_param_set("RATE", 5.5, 5.0, i32) == "RATE refused, still 5"
    assert display.format_param_set("NOPE", 1.0, None, real) == "NOPE: no answer"
    table = display.format_params([("A", 1.5, real), ("LONG_NAME", 3.0, i32)]).splitlines()
    assert table == ["A          1.5", "LONG_NAME  3"]


def test_drop_line() -> None:
    assert display.format_drop("cohesive", 1, 1, dialect.MAV_RESULT_ACCEPTED) == (
        "drop cohesive (preset 1) on sys 1: ACCEPTED"
    )
    assert display.format_drop("mixed", 4, 2, None).endswith("sys 2: no answer")
    assert display.format_drop("mixed", 4, 2, dialect.MAV_RESULT_DENIED).endswith("DENIED")


def test_log_record_round_trips_to_a_soil_report() -> None:
    r = report(intervals={"beta": [0.04, math.nan]})
    rec = report_record(r, 2, 1_800_000_000.25)
    assert rec["system_id"] == 2 and rec["received_utc"] == "2027-01-15T08:00:00.250000Z"
    assert rec["intervals"]["beta"] == [0.04, None]  # strict JSON, no NaN
    back = json.loads(record_line(rec))
    assert back == rec
    del back["system_id"], back["received_utc"], back["intervals"]
    assert SoilReport.from_dict(back) == report(intervals={})
    assert utc_iso(0.0) == "1970-01-01T00:00:00.000000Z"
