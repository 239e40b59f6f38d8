"""Trace CSV files (``time_s,accel_mps2``, or ``time_s,accel_g`` for values in standard g): the one
place that reads and writes them.

A board with several accelerometer ranges writes one column per range instead of ``accel_mps2``:
``time_s,accel_18g_mps2,accel_250g_mps2`` (the full scale in g in the name), which ``onboard
analyze`` stitches into one trace as it does a BlueDrop log's ranges."""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import IO

import numpy as np
from numpy.typing import NDArray

from onboard.errors import TraceError
from onboard.units import G0_MPS2

HEADER = ("time_s", "accel_mps2")
#: the column of a trace written in g (standard gravity, 9.80665 m/s^2) instead of m/s^2
G_COLUMN = "accel_g"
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


def read_trace_csv(src: str | Path | IO[str]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Read (t_s, accel_mps2), from an ``accel_mps2`` column or an ``accel_g`` one (converted). Raises
    TraceError with one line naming the problem."""
    if isinstance(src, (str, Path)):
        try:
            with open(src, newline="") as f:
                return read_trace_csv(f)
        except OSError as e:
            raise TraceError(f"{src}: cannot read ({e.strerror})") from None
        except UnicodeDecodeError:
            raise TraceError(f"{src}: not a text CSV file") from None
    rows = csv.reader(src)
    header = next(rows, None)
    if header is None:
        raise TraceError("empty file: expected the header 'time_s,accel_mps2'")
    names = [h.strip() for h in header]
    accel = next((c for c in (HEADER[1], G_COLUMN) if c in names), None)
    if "time_s" not in names or accel is None:
        raise TraceError(f"no header: expected columns 'time_s,accel_mps2' (or 'time_s,accel_g'), "
                         f"got {','.join(names)!r}")
    it, ia = names.index("time_s"), names.index(accel)
    t: list[float] = []
    a: list[float] = []
    for n, row in enumerate(rows, start=2):
        if not row or all(not c.strip() for c in row):
            continue
        try:
            tv, av = float(row[it]), float(row[ia])
        except (ValueError, IndexError):
            raise TraceError(f"line {n}: non-numeric or missing cell in {','.join(row)!r}") from None
        if not (math.isfinite(tv) and math.isfinite(av)):
            raise TraceError(f"line {n}: non-finite value")
        t.append(tv)
        a.append(av)
    if not t:
        raise TraceError("empty file: a header but no samples")
    ta = np.asarray(t)
    bad = np.flatnonzero(np.diff(ta) <= 0)
    if bad.size:
        raise TraceError(f"line {int(bad[0]) + 3}: time not increasing ({ta[bad[0]]} -> {ta[bad[0] + 1]})")
    aa = np.asarray(a)
    return ta, aa * G0_MPS2 if accel == G_COLUMN else aa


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
        with open(src, newline="") as f:
            header = next(csv.reader(f), None)
    except (OSError, UnicodeDecodeError):
        return ()
    if not header:
        return ()
    return tuple(float(m.group(1)) for h in header if (m := RANGE_COLUMN.fullmatch(h.strip())))


def read_ranges_csv(src: str | Path) -> tuple[NDArray[np.float64], list[tuple[float, NDArray[np.float64]]]]:
    """Read a multi-range trace: (t_s, [(full scale g, values m/s^2), ...]). TraceError naming the
    problem (a non-numeric cell, time not increasing, fewer than two ranges)."""
    try:
        with open(src, newline="") as f:
            rows = csv.reader(f)
            header = [h.strip() for h in next(rows, [])]
            idx = {h: i for i, h in enumerate(header)}
            cols = [h for h in header if RANGE_COLUMN.fullmatch(h)]
            if "time_s" not in idx or len(cols) < 2:
                raise TraceError(f"{src}: a multi-range trace needs time_s and two or more "
                                 f"accel_<N>g_mps2 columns, got {','.join(header)!r}")
            data: list[list[float]] = []
            for n, row in enumerate(rows, start=2):
                if not row or all(not c.strip() for c in row):
                    continue
                try:
                    vals = [float(row[idx["time_s"]]), *(float(row[idx[c]]) for c in cols)]
                except (ValueError, IndexError):
                    raise TraceError(f"{src}: line {n}: non-numeric or missing cell") from None
                if not all(math.isfinite(v) for v in vals):
                    raise TraceError(f"{src}: line {n}: non-finite value")
                data.append(vals)
    except OSError as e:
        raise TraceError(f"{src}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError:
        raise TraceError(f"{src}: not a text CSV file") from None
    if not data:
        raise TraceError(f"{src}: a header but no samples")
    arr = np.asarray(data)
    bad = np.flatnonzero(np.diff(arr[:, 0]) <= 0)
    if bad.size:
        raise TraceError(f"{src}: line {int(bad[0]) + 3}: time not increasing")
    scales = [float(m.group(1)) for c in cols if (m := RANGE_COLUMN.fullmatch(c))]
    return arr[:, 0].copy(), [(g, arr[:, 1 + i].copy()) for i, g in enumerate(scales)]
