"""Trace CSV files (``time_s,accel_mps2``; ``accel_g`` for values in standard g, ``time_ms`` or
``time_us`` for a logger's clock): the one place that reads and writes them.

A board with several accelerometer ranges writes one column per range instead of ``accel_mps2``:
``time_s,accel_18g_mps2,accel_250g_mps2`` (the full scale in g in the name), which ``onboard
analyze`` stitches into one trace as it does a BlueDrop log's ranges."""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from onboard.errors import TraceError
from onboard.units import G0_MPS2

HEADER = ("time_s", "accel_mps2")
#: the column of a trace written in g (standard gravity, 9.80665 m/s^2) instead of m/s^2
G_COLUMN = "accel_g"
#: time columns a trace may carry (a logger's clock in ms or us: the unit is the name's ending)
TIME_COLUMNS = ("time_s", "time_ms", "time_us")
#: The column of one range in a multi-range trace: its full scale in g.
RANGE_COLUMN = re.compile(r"accel_(\d+(?:\.\d+)?)g_mps2")


def range_column(full_scale_g: float) -> str:
    return f"accel_{full_scale_g:g}g_mps2"


def write_trace_csv(dest: str | Path | IO[str], t_s: NDArray[np.float64],
                    accel_mps2: NDArray[np.float64]) -> None:
    """Write a trace to a path or a text stream (times to 1 ns, accelerations to 1e-6 m/s^2)."""
    if isinstance(dest, (str, Path)):
        with open(dest, "w", newline="") as f:
            write_trace_csv(f, t_s, accel_mps2)
        return
    dest.write(",".join(HEADER) + "\n")
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([t_s, accel_mps2]), fmt=("%.9f", "%.6f"), delimiter=",")
    dest.write(buf.getvalue())


def read_trace_csv(src: str | Path | IO[str], notes: list[str] | None = None,
                   columns: CsvColumns | None = None
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Read (t_s, accel_mps2), from an ``accel_mps2`` column or an ``accel_g`` one, and a
    ``time_s``, ``time_ms`` or ``time_us`` one (converted); or from the columns ``columns``
    names. A spreadsheet's export reads too (:func:`_table`); times that repeat are rebuilt
    (:func:`_numbers`, a line to ``notes``). Raises TraceError with one line naming the
    problem."""
    names, lines, rows = _table(src)
    if columns is not None:
        for c in (columns.time, columns.accel):
            if c not in names:
                raise TraceError(_where(src, f"no column {c!r} (the file has {','.join(names)})"))
        time, accel = columns.time, columns.accel
        t_scale, a_scale = columns.scales()
    else:
        found_a = next((c for c in (HEADER[1], G_COLUMN) if c in names), None)
        found_t = next((c for c in TIME_COLUMNS if c in names), None)
        if found_t is None or found_a is None:
            raise TraceError(_where(src, f"no header: expected columns 'time_s,accel_mps2' (or "
                                         f"time_ms / time_us, accel_g; --columns names others), "
                                         f"got {','.join(names)!r}"))
        time, accel = found_t, found_a
        t_scale, a_scale = CsvColumns(time, accel).scales()
    data = _numbers(src, lines, rows, [names.index(time), names.index(accel)], notes, t_scale)
    return data[:, 0].copy(), data[:, 1] * a_scale


#: units a trace column may be read in, and their scale to s and to m/s^2
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
ACCEL_UNITS = {"mps2": 1.0, "g": G0_MPS2}


@dataclass(frozen=True, slots=True)
class CsvColumns:
    """The time and acceleration columns of a trace CSV that does not name them the usual way,
    and their units: given, or read from the names' endings (``_ms``, ``_us``, else s; ``_g``,
    else m/s^2)."""

    time: str
    accel: str
    time_unit: str | None = None
    accel_unit: str | None = None

    def __post_init__(self) -> None:
        if self.time_unit is not None and self.time_unit not in TIME_UNITS:
            raise TraceError(f"unknown time unit {self.time_unit!r} (known: {', '.join(TIME_UNITS)})")
        if self.accel_unit is not None and self.accel_unit not in ACCEL_UNITS:
            raise TraceError(f"unknown acceleration unit {self.accel_unit!r} "
                             f"(known: {', '.join(ACCEL_UNITS)})")

    def scales(self) -> tuple[float, float]:
        """(to s, to m/s^2)."""
        tu = self.time_unit or next((u for u in ("ms", "us") if self.time.endswith("_" + u)), "s")
        au = self.accel_unit or ("g" if self.accel.endswith("_g") else "mps2")
        return TIME_UNITS[tu], ACCEL_UNITS[au]


def write_ranges_csv(dest: str | Path | IO[str], t_s: NDArray[np.float64],
                     ranges: Sequence[tuple[float, NDArray[np.float64]]]) -> None:
    """A multi-range trace: ``ranges`` as (full scale g, values m/s^2); times to 1 ns, values to
    1e-9 m/s^2 (so that counts times a scale come back as they were sent)."""
    if isinstance(dest, (str, Path)):
        with open(dest, "w", newline="") as f:
            write_ranges_csv(f, t_s, ranges)
        return
    dest.write(",".join(["time_s", *(range_column(g) for g, _ in ranges)]) + "\n")
    buf = io.StringIO()
    cols = [t_s, *(v for _, v in ranges)]
    np.savetxt(buf, np.column_stack(cols), fmt=["%.9f"] + ["%.9f"] * len(ranges), delimiter=",")
    dest.write(buf.getvalue())


def csv_ranges(src: str | Path) -> tuple[float, ...]:
    """The full scales (g) of a multi-range trace's columns, () for a plain trace or no header."""
    try:
        names, _, _ = _table(src)
    except TraceError:
        return ()
    return tuple(float(m.group(1)) for h in names if (m := RANGE_COLUMN.fullmatch(h)))


def read_ranges_csv(src: str | Path, notes: list[str] | None = None
                    ) -> tuple[NDArray[np.float64], list[tuple[float, NDArray[np.float64]]]]:
    """Read a multi-range trace: (t_s, [(full scale g, values m/s^2), ...]); rows left out or
    times rebuilt as :func:`_numbers` does, with a line to ``notes``. TraceError naming the
    problem (a non-numeric cell, time not increasing, fewer than two ranges)."""
    names, lines, rows = _table(src)
    cols = [h for h in names if RANGE_COLUMN.fullmatch(h)]
    if "time_s" not in names or len(cols) < 2:
        raise TraceError(f"{src}: a multi-range trace needs time_s and two or more "
                         f"accel_<N>g_mps2 columns, got {','.join(names)!r}")
    arr = _numbers(src, lines, rows, [names.index("time_s"), *(names.index(c) for c in cols)],
                   notes)
    scales = [float(m.group(1)) for c in cols if (m := RANGE_COLUMN.fullmatch(c))]
    return arr[:, 0].copy(), [(g, arr[:, 1 + i].copy()) for i, g in enumerate(scales)]


#: Lines before the header that start with this are a logger's notes, not data.
COMMENT = "#"
#: Separators a header may use, in the order they are looked for (a spreadsheet in a locale with
#: decimal commas writes ';'; some loggers write tabs).
SEPARATORS = (",", ";", "\t")


def _where(src: str | Path | IO[str], text: str) -> str:
    return f"{src}: {text}" if isinstance(src, (str, Path)) else text


def _table(src: str | Path | IO[str]) -> tuple[list[str], list[int], list[list[str]]]:
    """The header's names and the data rows with their line numbers (1-based) of a trace CSV (a
    path or a text stream). Read as well: a byte-order mark, comment lines (#) and blank lines
    before the header, ';' or tab separators (the header says which). TraceError if unreadable
    or empty."""
    if isinstance(src, (str, Path)):
        try:
            with open(src, newline="", encoding="utf-8") as f:
                text = f.read()
        except OSError as e:
            raise TraceError(f"{src}: cannot read ({e.strerror})") from None
        except UnicodeDecodeError:
            raise TraceError(f"{src}: not a text CSV file") from None
    else:
        text = src.read()
    lines = text.lstrip("\ufeff").splitlines()
    first = next((n for n, x in enumerate(lines) if x.strip() and not x.lstrip().startswith(COMMENT)),
                 None)
    if first is None:
        raise TraceError(_where(src, "empty file: expected the header 'time_s,accel_mps2'"))
    sep = next((c for c in SEPARATORS if c in lines[first]), ",")
    parsed = list(csv.reader(lines[first:], delimiter=sep))
    names = [h.strip() for h in parsed[0]]
    # blank lines and rows of empty cells are no samples
    keep = [n for n, row in enumerate(parsed) if n and any(c.strip() for c in row)]
    rows = [parsed[n] for n in keep]
    if sep != ",":  # a decimal comma goes with a ';' or tab separator
        rows = [[c.replace(",", ".") for c in row] for row in rows]
    return names, [first + 1 + n for n in keep], rows


def _numbers(src: str | Path | IO[str], lines: list[int], rows: list[list[str]],
             cols: list[int], notes: list[str] | None = None, time_scale: float = 1.0
             ) -> NDArray[np.float64]:
    """Columns ``cols`` of ``rows`` as floats (n, len(cols)), the first being time, which must
    increase, in s once times ``time_scale`` (a clock coarser than the sampling, whose stamps
    repeat, is rebuilt at a steady rate: a line for it goes to ``notes``); rows whose reading is
    empty or NaN are left out as missing samples (a line to ``notes``). TraceError naming the
    line of a non-numeric or missing cell, a non-finite time or an infinite reading, or a time
    that goes back."""
    if not rows:
        raise TraceError(_where(src, "empty file: a header but no samples"))

    def cell(row: list[str], k: int) -> str:
        # a reading left empty (a logger's dropout) is a missing sample, not a broken file
        x = row[cols[k]]
        return x if k == 0 or x.strip() else "nan"

    try:
        out = np.column_stack([np.array([cell(row, k) for row in rows], dtype=np.float64)
                               for k in range(len(cols))])
    except (ValueError, IndexError):
        for n, row in zip(lines, rows, strict=True):  # which line: only once the fast way failed
            try:
                [float(cell(row, k)) for k in range(len(cols))]
            except (ValueError, IndexError):
                raise TraceError(_where(src, f"line {n}: non-numeric or missing cell in "
                                             f"{','.join(row)!r}")) from None
        raise
    # a time that is not a number, or an infinite reading (no logger writes one for a dropout),
    # is a broken file; a NaN or empty reading a missing sample
    broken = ~np.isfinite(out[:, 0]) | np.isinf(out[:, 1:]).any(axis=1)
    if broken.any():
        raise TraceError(_where(src, f"line {lines[int(np.argmax(broken))]}: non-finite value"))
    missing = np.isnan(out[:, 1:]).any(axis=1)
    if missing.all():
        raise TraceError(_where(src, "no readings: every acceleration cell is empty or NaN"))
    if missing.any():
        gone = [lines[i] for i in np.flatnonzero(missing)]
        if notes is not None:
            shown = ", ".join(map(str, gone[:5])) + (", ..." if len(gone) > 5 else "")
            notes.append(f"{len(gone)} rows without a reading (empty or NaN; lines {shown}) left "
                         f"out: the analysis sees them as missing samples")
        out = out[~missing]
        lines = [lines[i] for i in np.flatnonzero(~missing)]
    out[:, 0] *= time_scale
    bad = np.flatnonzero(np.diff(out[:, 0]) <= 0)
    if bad.size:
        coarse = _coarse_clock(out[:, 0])
        if coarse is None:
            b = int(bad[0])
            raise TraceError(_where(src, f"line {lines[b + 1]}: time not increasing "
                                         f"({out[b, 0]} -> {out[b + 1, 0]})"))
        rebuilt, tick = coarse
        if notes is not None:
            notes.append(f"{bad.size} samples repeat the time before them (a clock ticking every "
                         f"{tick:g} s, coarser than the sampling): times rebuilt from the sample "
                         f"count at {1.0 / float(rebuilt[1] - rebuilt[0]):.6g} Hz")
        out[:, 0] = rebuilt
    return out


def _coarse_clock(t: NDArray[np.float64]) -> tuple[NDArray[np.float64], float] | None:
    """Times that repeat (never go back) from a clock coarser than the sampling: a steady rate
    fitted to the sample count, where it stays within one tick of every stamp, and that tick (s);
    else None."""
    d = np.diff(t)
    if np.any(d < 0) or not np.any(d > 0) or t.size < 10:
        return None
    tick = float(np.min(d[d > 0]))
    k = np.arange(t.size, dtype=np.float64)
    slope, icpt = np.polyfit(k, t, 1)
    fit = icpt + slope * k
    # the stamps truncate (or round) the true times: within a tick of a steady rate, or samples
    # were lost or the rate changed, and the stamps cannot be rebuilt
    return (fit, tick) if slope > 0 and float(np.max(np.abs(t - fit))) <= tick else None
