"""``onboard analyze`` over a campaign: many files or folders, each in its format, in parallel.

Each file is one task (read, stitch, detect, analyse, field outputs), run in a process pool of
``--jobs`` workers; the results come back as JSON-ready dicts in the order the files were given. A
file that cannot be read is one error line (naming it) and the others go on; the exit code is then 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from onboard.analysis.field import RateLaw, RateModel
from onboard.analysis.field_impact import Channels, FieldSettings, impact_extras, with_field_outputs
from onboard.analysis.pipeline import AnalysisConfig, analyze_impact
from onboard.analysis.tilt import TILT_LIMIT_DEG
from onboard.cli.campaign_output import field_lines, impact_json, write_table
from onboard.detect import DetectorConfig, detect_impacts
from onboard.detect_diagnosis import g_units_note, why_no_impact
from onboard.errors import SoilprobeError, TraceError
from onboard.formats import FORMATS, format_of, known_extensions, load_trace
from onboard.formats.calibration import Calibration, load_calibration
from onboard.formats.registry import AXES
from onboard.impact import Flag
from onboard.report import SoilReport
from onboard.tracefile import CsvColumns


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The campaign and field-output options of ``onboard analyze``."""
    p.add_argument("--format", choices=tuple(FORMATS), default=None,
                   help="log format of every file (default: by extension, .csv or .bin)")
    p.add_argument("--calibration", metavar="CAL.toml", default=None,
                   help="channel offsets and scales of the instrument (BlueDrop logs)")
    p.add_argument("--axis", choices=AXES, default="axial",
                   help="what the analysis reads of a log with tilt channels: the axial accelerometers "
                        "(default) or the 3-axis resultant")
    p.add_argument("--columns", metavar="TIME,ACCEL", default=None,
                   help="a trace CSV's time and acceleration columns, where it does not name them "
                        "time_s,accel_mps2 (units from the names' endings _ms, _us, _g, or --units)")
    p.add_argument("--units", metavar="TIME,ACCEL", default=None,
                   help="the units of --columns: s, ms or us; mps2 or g (e.g. ms,g)")
    p.add_argument("--invert-axis", action="store_true",
                   help="negate the axial specific force: for an accelerometer mounted to read "
                        "deceleration, and rest, as negative")
    p.add_argument("--medium", choices=("water", "air"), default=None,
                   help="what the probe fell through (default: from the trace's descent); water "
                        "adds buoyancy, drag, added mass and the effective overburden to the model")
    p.add_argument("--rho-w", type=float, default=1025.0, metavar="KGM3",
                   help="the water's density (kg/m^3), default 1025 (sea water)")
    p.add_argument("--jobs", type=int, default=None, help="files analysed in parallel (default: CPUs)")
    p.add_argument("--table", metavar="FILE.csv", default=None,
                   help="write one row per impact to FILE.csv and one JSON line each to FILE.jsonl")
    p.add_argument("--profile-step", type=float, default=0.01, metavar="M",
                   help="depth step of the bearing profiles (m), default 0.01")
    p.add_argument("--rate-law", choices=[r.value for r in RateLaw], default="log",
                   help="strain-rate factor: log (default), brilli, power, asinh or none")
    p.add_argument("--rate-k", type=float, default=1.0,
                   help="K of the log law (K s/m of brilli, beta of power, lambda of asinh), default 1.0")
    p.add_argument("--v-ref", type=float, default=0.02, help="reference rate (m/s), default 0.02 (CPT)")
    p.add_argument("--n-kt", type=float, default=12.0, help="cone factor for s_u, default 12")
    p.add_argument("--unit-weight", type=float, default=None, metavar="KNM3",
                   help="overburden unit weight (kN/m^3; buoyant in water), default 6 water / 17 air")
    p.add_argument("--buoyancy-share", type=float, default=None,
                   help="buoyancy / weight in water (default: the probe's, rho_w volume_m3 / mass_kg; "
                        "0: the descent's +1 g all drag)")
    p.add_argument("--white-ch", type=float, default=None, metavar="M2S",
                   help="sand: coefficient of consolidation (m^2/s) for White et al. (2018)'s "
                        "equivalent static resistance (off unless given)")
    p.add_argument("--white-dr", type=float, default=None, metavar="PCT",
                   help="relative density for --white-ch (default: Albatal et al.'s, from the peak)")
    p.add_argument("--tilt-limit", type=float, default=TILT_LIMIT_DEG,
                   help=f"flag drops tilted more than this (deg), default {TILT_LIMIT_DEG:g}")


@dataclass(frozen=True, slots=True)
class Task:
    path: str
    fmt: str | None
    calibration: Calibration | None
    axis: str
    config: AnalysisConfig
    detector: DetectorConfig
    settings: FieldSettings
    invert_axis: bool = False
    columns: CsvColumns | None = None


@dataclass(slots=True)
class FileResult:
    source: str
    impacts: list[dict[str, Any]] = field(default_factory=list)  # report dict + extras
    error: str | None = None
    notes: list[str] = field(default_factory=list)
    no_impact: str | None = None  # where the file gave no impact: the likeliest cause


def collect_files(paths: Sequence[str], fmt: str | None) -> list[Path]:
    """The files named, and those in named folders (recursively, known extensions, sorted)."""
    out: list[Path] = []
    for name in paths:
        p = Path(name)
        if p.is_dir():
            exts = known_extensions(fmt)
            found = sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in exts)
            if not found:
                raise TraceError(f"{p}: no {' or '.join(exts)} file in this folder")
            out.extend(found)
        else:
            out.append(p)
    return out


def _check(name: str, value: float, lo: float, hi: float, unit: str, lo_open: bool = False) -> None:
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        raise SoilprobeError(f"--{name}: must be within {'(' if lo_open else '['}{lo:g}, {hi:g}] "
                             f"{unit}, got {value}".rstrip())


def plan(args: argparse.Namespace, config: AnalysisConfig, detector: DetectorConfig) -> list[Task]:
    """Tasks for every file; SoilprobeError (one line) for a bad option or calibration."""
    _check("profile-step", args.profile_step, 0.0, 1.0, "m", lo_open=True)
    _check("rate-k", args.rate_k, 0.0, 5.0, "")
    _check("v-ref", args.v_ref, 0.0, 10.0, "m/s", lo_open=True)
    _check("n-kt", args.n_kt, 1.0, 50.0, "")
    if args.buoyancy_share is not None:
        _check("buoyancy-share", args.buoyancy_share, 0.0, 0.95, "")
    _check("rho-w", args.rho_w, 900.0, 1300.0, "kg/m^3")
    _check("tilt-limit", args.tilt_limit, 0.0, 90.0, "deg", lo_open=True)
    if args.unit_weight is not None:
        _check("unit-weight", args.unit_weight, 0.0, 30.0, "kN/m^3")
    if args.white_ch is not None:
        _check("white-ch", args.white_ch, 0.0, 100.0, "m^2/s", lo_open=True)
    if args.white_dr is not None:
        _check("white-dr", args.white_dr, 0.0, 100.0, "%", lo_open=True)
    if args.jobs is not None and not 1 <= args.jobs <= 256:
        raise SoilprobeError(f"--jobs: must be within [1, 256], got {args.jobs}")
    columns = _columns(args.columns, args.units)
    files = collect_files(args.trace, args.format)
    cal = load_calibration(args.calibration) if args.calibration else None
    uw = args.unit_weight * 1e3 if args.unit_weight is not None else None
    settings = FieldSettings(args.medium, RateModel(RateLaw(args.rate_law), args.rate_k, args.v_ref),
                             args.n_kt, uw, args.profile_step, args.buoyancy_share, args.tilt_limit,
                             args.white_ch, args.white_dr, rho_w_kgm3=args.rho_w)
    return [Task(str(f), args.format, cal, args.axis, config, detector, settings, args.invert_axis,
                 columns) for f in files]


def _columns(names: str | None, units: str | None) -> CsvColumns | None:
    """--columns TIME,ACCEL and --units TIME,ACCEL; SoilprobeError (one line) if malformed."""
    if names is None:
        if units is not None:
            raise SoilprobeError("--units: goes with --columns")
        return None
    parts = [x.strip() for x in names.split(",")]
    unit_parts = [x.strip() for x in units.split(",")] if units is not None else [None, None]
    if len(parts) != 2 or not all(parts):
        raise SoilprobeError(f"--columns: expected TIME,ACCEL (two column names), got {names!r}")
    if len(unit_parts) != 2:
        raise SoilprobeError(f"--units: expected TIME,ACCEL (e.g. ms,g), got {units!r}")
    try:
        return CsvColumns(parts[0], parts[1], unit_parts[0] or None, unit_parts[1] or None)
    except TraceError as e:
        raise SoilprobeError(f"--units: {e}") from None


def analyze_file(task: Task) -> FileResult:
    """One file, start to end (the pool's unit of work): never raises for a bad file."""
    res = FileResult(task.path)
    try:
        fmt = format_of(task.path, task.fmt)
        tr = load_trace(task.path, fmt, task.calibration, axis=task.axis, columns=task.columns)
        if task.invert_axis:
            tr = dataclasses.replace(tr, accel_mps2=-tr.accel_mps2, axial_mps2=-tr.axial_mps2,
                                     info={**tr.info, "axis_inverted": True})
    except SoilprobeError as e:  # TraceError and its kinds above all: one line naming the file
        text = str(e)
        res.error = text if text.startswith(task.path) else f"{task.path}: {text}"
        return res
    # under water a buoyant probe's rest reads less than g: no telling g from m/s^2 by it there
    units = None if task.config.medium.water else \
        g_units_note(tr.t_s, tr.accel_mps2, task.config.gravity_mps2)
    res.notes = list(tr.info.get("notes", [])) + ([units] if units else [])
    cfg, g = task.config, task.config.gravity_mps2
    channels = Channels(tr.t_s, tr.axial_mps2, tr.lateral_mps2, tr.pore_kpa) if fmt != "csv" else None
    log = {k: v for k, v in tr.info.items() if k != "notes"}
    knocks = 0
    for imp in detect_impacts(tr.t_s, tr.accel_mps2, task.detector):
        result = analyze_impact(imp, cfg)
        if Flag.NOT_AN_IMPACT.value in result.report.flags:  # a knock on deck: no soil report
            knocks += 1
            continue
        extras = impact_extras(imp, result, cfg.probe, g, task.settings, channels)
        notes = res.notes + extras.pop("notes")
        report = with_field_outputs(result.report, extras)
        res.impacts.append({"report": report.to_dict(), "source_file": task.path, "log": log,
                            **extras, "notes": notes})
    if not res.impacts:
        res.no_impact = why_no_impact(tr.t_s, tr.accel_mps2, task.detector, knocks)
    return res


class Progress:
    """A plain progress bar on a terminal (stderr), silent otherwise."""

    def __init__(self, total: int, stream: IO[str], clock: Callable[[], float] = time.monotonic) -> None:
        self.total, self.stream, self.clock = total, stream, clock
        self.enabled = total > 1 and stream.isatty()
        self.start, self.done, self.impacts = clock(), 0, 0

    def update(self, impacts: int) -> None:
        self.done += 1
        self.impacts += impacts
        if not self.enabled:
            return
        width = 30
        fill = int(width * self.done / max(self.total, 1))
        self.stream.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} files, "
                          f"{self.impacts} impacts, {self.clock() - self.start:.0f} s")
        self.stream.flush()

    def message(self, text: str) -> None:
        if self.enabled:
            self.stream.write("\r\033[K")
        print(text, file=self.stream)

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def run_tasks(tasks: Sequence[Task], jobs: int | None, stream: IO[str] | None = None
              ) -> list[FileResult]:
    """Every task's result, in task order; errors printed (to ``stream``, default stderr) as they
    come."""
    n_jobs = min(jobs or os.cpu_count() or 1, len(tasks))
    bar = Progress(len(tasks), stream if stream is not None else sys.stderr)
    results: list[FileResult | None] = [None] * len(tasks)

    def done(i: int, r: FileResult) -> None:
        results[i] = r
        if r.error:
            bar.message(f"error: {r.error}")
        bar.update(len(r.impacts))

    if n_jobs <= 1:
        for i, t in enumerate(tasks):
            done(i, analyze_file(t))
    else:
        with ProcessPoolExecutor(max_workers=n_jobs) as pool:
            futures = {pool.submit(analyze_file, t): i for i, t in enumerate(tasks)}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    bar.close()
    return [r for r in results if r is not None]


def execute(tasks: Sequence[Task], args: argparse.Namespace,
            format_report: Callable[[SoilReport], str]) -> int:
    """Run the tasks and print (text or --json), write --table; 2 if any file failed."""
    results = run_tasks(tasks, args.jobs)
    impacts = [imp for r in results for imp in r.impacts]
    failed = [r for r in results if r.error]
    if args.table:
        try:
            lines = write_table(args.table, impacts)
        except SoilprobeError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        print(f"table: {args.table} and {lines} ({len(impacts)} impacts)", file=sys.stderr)
    if args.json:
        print(json.dumps({"impacts": [impact_json(i) for i in impacts]}, indent=1))
        for r in results:  # the JSON holds impacts only: why a file gave none goes to stderr
            if not r.error and not r.impacts:
                print(f"note: {r.source}: no impact found: {r.no_impact}", file=sys.stderr)
    else:
        many = len(tasks) > 1
        blocks = []
        for r in results:
            if r.error:
                continue
            head = f"== {r.source} ==\n" if many else ""
            if not r.impacts:
                blocks.append(f"{head}no impact found: {r.no_impact}")
                continue
            body = "\n\n".join(_text(i, format_report) for i in r.impacts)
            blocks.append(head + body)
        if blocks:
            print("\n\n".join(blocks))
    if len(tasks) > 1:
        empty = [r.source for r in results if not r.error and not r.impacts]
        print(f"{len(tasks)} files, {len(impacts)} impacts"
              + (f"; no impact in {len(empty)}: {', '.join(empty)}" if empty else "")
              + (f"; {len(failed)} failed" if failed else ""), file=sys.stderr)
    return 2 if failed else 0


def _text(imp: dict[str, Any], format_report: Callable[[SoilReport], str]) -> str:
    extra = field_lines(imp)
    rep = format_report(SoilReport.from_dict(imp["report"]))
    return rep + ("\n" + extra if extra else "")
