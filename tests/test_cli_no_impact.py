"""A trace read the wrong way round says so: why no impact was found (an inverted axis, values in g,
a log that starts inside the impact, a rise under the trigger), ``--invert-axis`` and ``accel_g``
columns that read such logs, on a trace of the independent generator (validation/set)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from onboard.__main__ import main
from onboard.detect import DetectorConfig
from onboard.detect_diagnosis import g_units_note, why_no_impact
from onboard.tracefile import read_trace_csv, write_trace_csv
from onboard.units import G0_MPS2

SET = Path(__file__).resolve().parents[1] / "validation" / "set"
ID = "002"  # a sand on Earth: 25-60 ms of free fall, the impact, 60-150 ms of rest


@pytest.fixture(scope="module")
def trace() -> tuple[np.ndarray, np.ndarray]:
    return read_trace_csv(SET / f"{ID}.csv")


def _analyze(path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, str, str]:
    rc = main(["analyze", str(path), "--probe", str(SET / f"{ID}_probe.toml"), *extra])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _json(path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> list[dict[str, object]]:
    rc, out, _ = _analyze(path, capsys, "--json", *extra)
    assert rc == 0
    return list(json.loads(out)["impacts"])


def test_inverted_axis_named_and_read(tmp_path: Path, trace: tuple[np.ndarray, np.ndarray],
                                      capsys: pytest.CaptureFixture[str]) -> None:
    t, a = trace
    neg = tmp_path / "neg.csv"
    write_trace_csv(neg, t, -a)
    rc, out, _ = _analyze(neg, capsys)
    assert rc == 0
    assert out.startswith("no impact found: the largest excursion is downward"), out
    assert "--invert-axis" in out and "ends at -1.0" in out, out
    flipped = _json(neg, capsys, "--invert-axis")
    plain = _json(SET / f"{ID}.csv", capsys)
    assert len(flipped) == len(plain) == 1
    assert flipped[0].pop("log") == {"format": "csv", "axis_inverted": True}
    assert plain[0].pop("log") == {"format": "csv"}
    flipped[0].pop("source_file")
    plain[0].pop("source_file")
    assert flipped[0] == plain[0]


def test_values_in_g(tmp_path: Path, trace: tuple[np.ndarray, np.ndarray],
                     capsys: pytest.CaptureFixture[str]) -> None:
    t, a = trace
    # under the m/s^2 header: the detector sees a knock 9.8 times too small, and says why
    wrong = tmp_path / "wrong.csv"
    write_trace_csv(wrong, t, a / G0_MPS2)
    rc, out, _ = _analyze(wrong, capsys)
    assert rc == 0 and out.startswith("no impact found: "), out
    assert "look like g, not m/s^2" in out and "accel_g" in out, out
    # named accel_g: read in g, the same report as the m/s^2 file's (to the CSV's 1e-6 g rounding)
    right = tmp_path / "right.csv"
    with open(right, "w") as f:
        f.write("time_s,accel_g\n")
        np.savetxt(f, np.column_stack([t, a / G0_MPS2]), fmt=("%.9f", "%.9f"), delimiter=",")
    in_g, plain = _json(right, capsys), _json(SET / f"{ID}.csv", capsys)
    assert len(in_g) == len(plain) == 1
    assert in_g[0]["soil_class"] == plain[0]["soil_class"]
    for key in ("impact_velocity_mps", "penetration_depth_m", "t_contact_s", "rho_f_kgm3"):
        assert in_g[0][key] == pytest.approx(plain[0][key], rel=1e-4), key


def test_g_units_note_only_on_a_trace_in_g(trace: tuple[np.ndarray, np.ndarray]) -> None:
    t, a = trace
    note = g_units_note(t, a / G0_MPS2, 9.81)
    assert note is not None and "look like g" in note
    assert g_units_note(t, a, 9.81) is None
    assert g_units_note(t, a / G0_MPS2, 1.625) is None  # the Moon's rest in g reads 0.166, not 1


def test_json_mode_says_why_on_stderr(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    quiet = tmp_path / "rest.csv"
    t = np.arange(4000) / 20000
    write_trace_csv(quiet, t, 9.81 + 0.1 * np.random.default_rng(0).standard_normal(t.size))
    rc, out, err = _analyze(quiet, capsys, "--json")
    assert rc == 0 and json.loads(out) == {"impacts": []}
    assert err.startswith(f"note: {quiet}: no impact found: the largest rise"), err
    assert "under the trigger's 3 g" in err, err


def test_why_starts_inside_the_impact(trace: tuple[np.ndarray, np.ndarray]) -> None:
    t, a = trace
    truth = json.loads((SET / f"{ID}.json").read_text())
    i = int(np.searchsorted(t, truth["t_contact_s"] + 0.3 * truth["duration_s"]))
    cut_t, cut_a = t[i:], a[i:]
    why = why_no_impact(cut_t, cut_a, DetectorConfig())
    assert why.startswith("the trace starts inside the impact"), why


def test_why_below_trigger_and_too_short() -> None:
    t = np.arange(2000) / 10000
    a = 0.02 * np.random.default_rng(1).standard_normal(t.size)  # free fall
    a[1000:1010] += 2.0  # a 0.2 g wobble, under free fall's 0.5 g trigger
    why = why_no_impact(t, a, DetectorConfig())
    assert why.startswith("the largest rise above the quiet level (+0.00 g) is 0.2"), why
    assert "under the trigger's 0.5 g" in why
    assert "too few" in why_no_impact(t[:1], a[:1], DetectorConfig())


def test_columns_named_on_the_command_line(tmp_path: Path, trace: tuple[np.ndarray, np.ndarray],
                                           capsys: pytest.CaptureFixture[str]) -> None:
    # an IMU's log: time in ms, three axes in g, none named the usual way
    t, a = trace
    imu = tmp_path / "imu.csv"
    with open(imu, "w") as f:
        f.write("t,ax,az\n")
        np.savetxt(f, np.column_stack([t * 1e3, np.zeros_like(t), a / G0_MPS2]),
                   fmt=("%.6f", "%.3f", "%.9f"), delimiter=",")
    rc, _, err = _analyze(imu, capsys)
    assert rc == 2 and "--columns names others" in err and "t,ax,az" in err, err
    got = _json(imu, capsys, "--columns", "t,az", "--units", "ms,g")
    plain = _json(SET / f"{ID}.csv", capsys)
    assert len(got) == len(plain) == 1
    for key in ("impact_velocity_mps", "penetration_depth_m", "t_contact_s"):
        assert got[0][key] == pytest.approx(plain[0][key], rel=1e-4), key
    for extra, needle in ((["--columns", "t,aq"], "no column 'aq' (the file has t,ax,az)"),
                          (["--columns", "t,az", "--units", "min,g"], "--units: unknown time unit"),
                          (["--units", "ms,g"], "--units: goes with --columns"),
                          (["--columns", "t"], "--columns: expected TIME,ACCEL")):
        rc, _, err = _analyze(imu, capsys, *extra)
        assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1, (extra, err)
