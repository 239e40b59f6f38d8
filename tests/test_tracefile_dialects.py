"""Trace CSVs as loggers and spreadsheets write them: a byte-order mark, notes before the header,
';' with decimal commas, tabs, values in g, a clock in ms or us; each read to the same samples, and
a bad cell named by its line in the file."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from onboard.errors import TraceError
from onboard.formats import load_trace
from onboard.tracefile import CsvColumns, read_ranges_csv, read_trace_csv, write_trace_csv
from onboard.units import G0_MPS2

T = np.array([0.0, 0.0001, 0.0002])
A = np.array([0.5, 9.81, -1.25])


def _lines(sep: str, decimal: str = ".") -> list[str]:
    return [sep.join(f"{x:.4f}".replace(".", decimal) for x in (t, a))
            for t, a in zip(T, A, strict=True)]


@pytest.mark.parametrize("text", [
    "time_s,accel_mps2\n" + "\n".join(_lines(",")),
    "\ufefftime_s,accel_mps2\r\n" + "\r\n".join(_lines(",")),  # a spreadsheet's UTF-8 export
    "# logger 42, 20 kHz\n# probe A\n\ntime_s,accel_mps2\n" + "\n".join(_lines(",")),
    "time_s;accel_mps2\n" + "\n".join(_lines(";", ",")),  # a decimal-comma locale
    "time_s\taccel_mps2\n" + "\n".join(_lines("\t")),
    " time_s , accel_mps2 ,gyro_dps\n" + "\n".join(x + ",0" for x in _lines(",")) + "\n\n",
])
def test_dialects_read_alike(text: str) -> None:
    t, a = read_trace_csv(io.StringIO(text))
    np.testing.assert_allclose(t, T, atol=1e-9)
    np.testing.assert_allclose(a, A, atol=1e-9)


def test_values_in_g_are_converted(tmp_path: Path) -> None:
    path = tmp_path / "g.csv"
    rows = (f"{t},{float(a) / G0_MPS2!r}" for t, a in zip(T, A, strict=True))
    path.write_text("time_s,accel_g\n" + "\n".join(rows))
    t, a = read_trace_csv(path)
    np.testing.assert_allclose(a, A, rtol=1e-12)


@pytest.mark.parametrize(("column", "scale"), [("time_ms", 1e3), ("time_us", 1e6)])
def test_a_loggers_clock_in_ms_or_us(column: str, scale: float) -> None:
    rows = (f"{t * scale:.3f},{a}" for t, a in zip(T, A, strict=True))
    t, a = read_trace_csv(io.StringIO(f"{column},accel_mps2\n" + "\n".join(rows)))
    np.testing.assert_allclose(t, T, atol=1e-9)
    np.testing.assert_allclose(a, A)


def test_a_clock_coarser_than_the_sampling_is_rebuilt() -> None:
    # 20 kHz stamped in whole ms (a logger's millis()): 20 samples share each stamp
    t_true = 0.0123 + np.arange(400) / 20000
    rows = "\n".join(f"{np.floor(x * 1e3):.0f},1.0" for x in t_true)
    notes: list[str] = []
    t, _ = read_trace_csv(io.StringIO("time_ms,accel_mps2\n" + rows), notes)
    assert np.allclose(np.diff(t), 5e-5, rtol=1e-3)
    assert np.max(np.abs(t - t_true)) <= 1e-3  # within a tick of the truth
    assert len(notes) == 1 and "rebuilt from the sample count" in notes[0], notes
    assert float(notes[0].split(" at ")[-1].split()[0]) == pytest.approx(20000.0, rel=1e-3)
    # a time that goes back, or stamps no steady rate fits (lost samples), stay errors
    back = "time_s,accel_mps2\n" + "\n".join(f"{x},1" for x in [0.0, 0.1, 0.2, 0.1] * 3)
    with pytest.raises(TraceError, match="time not increasing"):
        read_trace_csv(io.StringIO(back))
    gap = np.concatenate([np.floor(t_true[:200] * 1e3), np.floor((t_true[200:] + 0.05) * 1e3)])
    with pytest.raises(TraceError, match="time not increasing"):
        read_trace_csv(io.StringIO("time_ms,accel_mps2\n" + "\n".join(f"{x:.0f},1" for x in gap)))


def test_a_bad_cell_is_named_by_its_line_in_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.csv"
    path.write_text("# note\ntime_s,accel_mps2\n0.0,1.0\n\n0.1,x\n")
    with pytest.raises(TraceError, match=r"bad\.csv: line 5: non-numeric or missing cell"):
        read_trace_csv(path)
    path.write_text("# note\ntime_s,accel_mps2\n0.0,1.0\n0.2,1.0\n0.1,1.0\n")
    with pytest.raises(TraceError, match=r"line 5: time not increasing \(0\.2 -> 0\.1\)"):
        read_trace_csv(path)
    path.write_text("time_s,accel_mps2\n0.0,1.0\n0.1,inf\n")
    with pytest.raises(TraceError, match="line 3: non-finite value"):
        read_trace_csv(path)
    path.write_text("# only notes\n\n")
    with pytest.raises(TraceError, match="empty file"):
        read_trace_csv(path)


def test_a_multi_range_trace_in_a_decimal_comma_locale(tmp_path: Path) -> None:
    path = tmp_path / "ranges.csv"
    path.write_text("time_s;accel_18g_mps2;accel_250g_mps2\n0;1,5;1,25\n0,0001;2,5;2,75\n")
    t, cols = read_ranges_csv(path)
    np.testing.assert_allclose(t, [0.0, 0.0001])
    assert [g for g, _ in cols] == [18.0, 250.0]
    np.testing.assert_allclose(cols[1][1], [1.25, 2.75])


def test_what_is_written_reads_back(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    t, a = np.arange(1000) / 20000, rng.standard_normal(1000) * 50
    write_trace_csv(tmp_path / "x.csv", t, a)
    t2, a2 = read_trace_csv(tmp_path / "x.csv")
    np.testing.assert_allclose(t2, t, atol=1e-9)
    np.testing.assert_allclose(a2, a, atol=1e-6)


def test_columns_named_by_the_caller_with_units_from_their_names() -> None:
    rows = "\n".join(f"{t * 1e3},{a / G0_MPS2!r},7" for t, a in zip(T, A.tolist(), strict=True))
    text = "stamp_ms,az_g,temp\n" + rows
    t, a = read_trace_csv(io.StringIO(text), columns=CsvColumns("stamp_ms", "az_g"))
    np.testing.assert_allclose(t, T, atol=1e-12)
    np.testing.assert_allclose(a, A, rtol=1e-12)
    # units given override the names' endings
    t, a = read_trace_csv(io.StringIO(text), columns=CsvColumns("stamp_ms", "az_g", "ms", "mps2"))
    np.testing.assert_allclose(a, A / G0_MPS2, rtol=1e-12)
    with pytest.raises(TraceError, match="no column 'az'"):
        read_trace_csv(io.StringIO(text), columns=CsvColumns("stamp_ms", "az"))
    with pytest.raises(TraceError, match="unknown acceleration unit"):
        CsvColumns("t", "a", None, "furlongs")


def test_a_readings_dropout_is_a_missing_sample(tmp_path: Path) -> None:
    # a logger writes an empty cell or NaN where a reading was lost: those rows go, with a note,
    # and the analysis sees a time gap (samples_missing); a time that is no number, or an infinite
    # reading, is still a broken file
    text = "time_s,accel_mps2\n0.0,1.0\n0.0001,\n0.0002,nan\n0.0003,2.0\n0.0004,3.0\n"
    notes: list[str] = []
    t, a = read_trace_csv(io.StringIO(text), notes)
    np.testing.assert_allclose(t, [0.0, 0.0003, 0.0004])
    np.testing.assert_allclose(a, [1.0, 2.0, 3.0])
    assert len(notes) == 1 and notes[0].startswith("2 rows without a reading") and "lines 3, 4" in notes[0]
    with pytest.raises(TraceError, match="line 3: non-finite value"):
        read_trace_csv(io.StringIO("time_s,accel_mps2\n0.0,1.0\nnan,1.0\n"))
    with pytest.raises(TraceError, match="line 2: non-numeric or missing cell"):
        read_trace_csv(io.StringIO("time_s,accel_mps2\n,1.0\n"))
    with pytest.raises(TraceError, match="no readings"):
        read_trace_csv(io.StringIO("time_s,accel_mps2\n0.0,\n0.1,nan\n"))


def test_a_multi_range_traces_dropout_is_noted(tmp_path: Path) -> None:
    # the same rule for a board's several ranges: the row goes, and the loaded trace says so
    path = tmp_path / "ranges.csv"
    path.write_text("time_s,accel_18g_mps2,accel_250g_mps2\n0,1.5,1.25\n0.0001,,2.0\n"
                    "0.0002,2.5,2.75\n")
    notes: list[str] = []
    t, cols = read_ranges_csv(path, notes)
    np.testing.assert_allclose(t, [0.0, 0.0002])
    assert len(notes) == 1 and notes[0].startswith("1 rows without a reading"), notes
    assert notes[0] in load_trace(path).info["notes"]
