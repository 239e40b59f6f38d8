"""Run the project's analysis over a subset of the committed set and print the item-4/5 table.

    python -m validation.score --set validation/set --subset main [--jobs 2] [--out results.json]
    python -m validation.score --set validation/water_set --subset water
    python -m validation.score --set validation/stress_set --subset stress

Each trace is analysed twice in process (onboard.analysis.pipeline.analyze_trace): with rho0
unknown and with rho0 given as the truth; gravity and the probe file (true, or perturbed for the
``perturbed`` subset) as recorded. This module imports onboard; the reference itself does not.
"""

from __future__ import annotations

import argparse
import dataclasses
import gzip
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from validation.metrics import COVERAGE_RANGE, TARGETS, passes, score

#: What the analysis takes as the constants' uncertainty: what the probe file states (the
#: documented defaults where it states nothing), exact (0), or the defaults whatever it states.
CONSTANTS = ("file", "exact", "defaults")


def analyse_entry(set_dir: str, entry: dict[str, Any], constants: str = "file") -> dict[str, Any]:
    """Both analyses of one index entry; the impact nearest the true contact is kept.
    ``constants``: one of CONSTANTS."""
    from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
    from onboard.analysis.uncertainty import ConstantsUncertainty
    from onboard.configfiles import load_probe_file
    from onboard.detect import WATER_REST_WINDOW_S, DetectorConfig
    from onboard.errors import SoilprobeError
    from onboard.physics.medium import medium_named
    from onboard.tracefile import read_trace_csv

    d = Path(set_dir)
    truth = json.loads((d / entry["truth"]).read_text())
    row: dict[str, Any] = {"id": entry["id"], "subset": entry["subset"], "csv": entry["csv"]}
    t0 = time.monotonic()
    try:
        path = d / entry["csv"]
        if path.suffix == ".gz":
            with gzip.open(path, "rt", newline="") as f:
                t, a = read_trace_csv(f)
        else:
            t, a = read_trace_csv(path)
        # the probe file's stated uncertainty of its constants, as onboard analyze takes it
        probe, uncertainty = load_probe_file(d / entry["probe"])
        if constants == "exact":
            uncertainty = dataclasses.replace(uncertainty, friction_rel=0.0, k0_rel=0.0,
                                              gain_rel=0.0)
        elif constants == "defaults":
            uncertainty = ConstantsUncertainty(sensor_delay_s=uncertainty.sensor_delay_s)
    except SoilprobeError as e:
        row["error"] = str(e)
        return row
    # a water drop is analysed as onboard analyze --medium water does it
    medium = medium_named(truth.get("medium"), truth.get("rho_w_kgm3", 1025.0))
    det = DetectorConfig(gravity_mps2=truth["gravity_mps2"],
                         **({"rest_window_s": WATER_REST_WINDOW_S} if medium.water else {}))
    for mode, rho0 in (("unknown", None), ("given", truth["rho0_kgm3"])):
        cfg = AnalysisConfig(probe, truth["gravity_mps2"], rho0, resimulate=False, medium=medium,
                             uncertainty=uncertainty)
        reps = [x.report for x in analyze_trace(t, a, cfg, det)]
        row[f"n_impacts_{mode}"] = len(reps)
        best = min(reps, key=lambda r: abs(r.t_contact_s - truth["t_contact_s"])
                   if math.isfinite(r.t_contact_s) else math.inf, default=None)
        row[mode] = best.to_dict() if best is not None else None
    row["seconds"] = round(time.monotonic() - t0, 2)
    return row


def load_subset(set_dir: str | Path, subset: str, ids: list[str] | None = None,
                limit: int | None = None) -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]:
    """The index entries of ``subset`` (optionally only ``ids``, the first ``limit``) and their
    truths by id. Raises OSError / ValueError on an unreadable set."""
    d = Path(set_dir)
    index = json.loads((d / "index.json").read_text())
    entries = [e for e in index["traces"] if e["subset"] == subset
               and (ids is None or e["id"] in ids)][:limit]
    return entries, {e["id"]: json.loads((d / e["truth"]).read_text()) for e in entries}


def analyse(set_dir: str | Path, entries: list[dict[str, Any]], jobs: int = 2,
            constants: str = "file") -> list[dict[str, Any]]:
    """:func:`analyse_entry` over ``entries`` in a pool of ``jobs`` processes, in order."""
    with ProcessPoolExecutor(max_workers=max(jobs, 1)) as ex:
        return list(ex.map(analyse_entry, [str(set_dir)] * len(entries), entries,
                           [constants] * len(entries)))


def _fmt(v: float, pct: bool) -> str:
    if not isinstance(v, (int, float)) or math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf"
    return f"{100 * v:.2f} %" if pct else f"{v:.3g}"


def table(s: dict[str, Any], targets: str) -> str:
    """The score as a text table with the targets and pass/fail marks."""
    ok = passes(s, targets)
    tg = TARGETS[targets]
    lines = [f"n = {s['n']} traces", f"{'quantity':34s} {'median / share':>16s} {'target':>12s}"]
    rows = [("class accuracy", "class_accuracy", True), ("impact velocity |err|", "v_rel", True),
            ("depth |err|", "depth_rel", True), ("rho_f |err|, rho0 unknown", "rho_f_rel_unknown", True),
            ("rho_f |err|, rho0 given", "rho_f_rel_given", True),
            ("rho0 |err| (sand, clay)", "rho0_rel_unknown", True),
            ("beta |err| (sand, clay)", "beta_rel_unknown", True),
            ("sigma_c |err| (clay)", "sigma_c_rel", True),
            ("phi |err| deg (sand)", "phi_abs_deg", False), ("grain size |err| (gravel)", "grain_rel", True),
            ("contact within max(0.1 ms, 2 samples)", "contact_within_tol", True),
            ("contact: its 90 % interval covers", "contact_interval_coverage", True),
            ("contact: interval width / tolerance", "contact_interval_width_tol", False)]
    for label, key, pct in rows:
        if key in tg:
            lim, op = tg[key]
            mark = "n/a" if math.isnan(s[key]) else "ok" if ok.get(key) else "FAIL"
            tgt = f"{op} {_fmt(lim, pct)}"
        else:
            tgt, mark = "", ""
        lines.append(f"{label:34s} {_fmt(s[key], pct):>16s} {tgt:>12s} {mark}")
    lines.append("90 % interval coverage (rho0 unknown | rho0 given), target "
                 f"{COVERAGE_RANGE[0]:.2f}-{COVERAGE_RANGE[1]:.2f}:")
    cu, cg = s["coverage"]["unknown"], s["coverage"]["given"]
    for name in cu:
        g = cg.get(name, {})
        have = f"({cu[name].get('with_interval', cu[name]['n'])}/{cu[name]['n']} have one)" \
            if name != "pooled" else ""
        lines.append(f"  {name:32s} {_fmt(cu[name]['coverage'], True):>10s} | "
                     f"{_fmt(g.get('coverage', math.nan), True):>10s}  {have}")
    mark = "ok" if ok["coverage_pooled"] else "FAIL"
    lines.append(f"  pooled coverage (rho0 unknown): {mark}")
    lines.append("class confusion (truth -> reported: count): " + json.dumps(s["class_confusion"]))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m validation.score", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--set", default="validation/set", help="set folder with index.json")
    p.add_argument("--subset", default="main", choices=("main", "perturbed", "oom", "water", "stress"),
                   help="main, perturbed, oom (validation/set), water (validation/water_set) or "
                        "stress (validation/stress_set)")
    p.add_argument("--ids", nargs="*", default=None, help="only these ids")
    p.add_argument("--limit", type=int, default=None, help="only the first N traces")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--constants", default="file", choices=CONSTANTS,
                   help="the uncertainty of mu, K0 and the gain: what the probe files state "
                        "(default; the documented defaults where they state nothing), exact, or "
                        "the defaults whatever they state")
    p.add_argument("--out", default=None, help="write per-trace results and the score (JSON)")
    a = p.parse_args(argv)
    set_dir = Path(a.set)
    try:
        entries, truths = load_subset(set_dir, a.subset, a.ids, a.limit)
    except (OSError, ValueError, KeyError) as e:
        sys.stderr.write(f"{set_dir}: cannot read the set ({e})\n")
        return 2
    if not entries:
        sys.stderr.write(f"no traces in subset {a.subset!r}\n")
        return 2
    t0 = time.monotonic()
    results = analyse(set_dir, entries, a.jobs, a.constants)
    s = score(results, truths)
    targets = a.subset if a.subset in ("perturbed", "water", "stress") else "main"
    sys.stdout.write(f"subset {a.subset}: analysed in {time.monotonic() - t0:.0f} s "
                     f"({a.jobs} workers)\n{table(s, targets)}\n")
    errors = [r for r in results if "error" in r]
    if errors:
        sys.stdout.write(f"{len(errors)} trace(s) unreadable: {errors[0]['error']}\n")
    if a.out:
        Path(a.out).write_text(json.dumps({"score": s, "results": results}, indent=1,
                                          default=lambda o: None) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
