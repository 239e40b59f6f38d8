"""``python -m onboard analyze LOG... --probe PROBE.toml``: soil reports from recorded traces.

LOG is a trace CSV, a BlueDrop log (.bin, with ``--calibration CAL.toml``) or a folder of them; many
files run in parallel (``onboard.cli.campaign``)."""

from __future__ import annotations

import argparse
import sys

from onboard.analysis.config import SAND_PHI_RANGE_DEG, parse_phi_range
from onboard.analysis.pipeline import AnalysisConfig
from onboard.bounds import check
from onboard.cli import campaign
from onboard.configfiles import load_probe_file
from onboard.detect import WATER_REST_WINDOW_S, DetectorConfig
from onboard.errors import SoilprobeError
from onboard.physics.medium import medium_named
from onboard.report import SoilReport, fields_shown, report_field
from onboard.report_schema import Display


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("trace", metavar="LOG", nargs="+",
                   help="trace CSV (time_s,accel_mps2), BlueDrop .bin log, or a folder of them")
    p.add_argument("--probe", required=True, help="PROBE.toml")
    p.add_argument("--gravity", type=float, default=9.81, help="gravity (m/s^2), default 9.81")
    p.add_argument("--rho0", type=float, default=None, metavar="KGM3",
                   help="initial soil density if known (kg/m^3, 0 = unknown): sharpens rho_f")
    p.add_argument("--trigger-g", type=float, default=None, help="impact trigger above +g (g)")
    p.add_argument("--json", action="store_true", help='print {"impacts": [report, ...]}')
    p.add_argument("--phi-range", metavar="LO,HI", default=None,
                   help="friction angles a sand's phi is reported within where the data leave it "
                        f"there (deg), default {SAND_PHI_RANGE_DEG[0]:g},{SAND_PHI_RANGE_DEG[1]:g} "
                        "(e.g. 27,50 for lunar regolith)")
    campaign.add_arguments(p)


def format_report(r: SoilReport) -> str:
    """A headline, then one row per field the report schema shows in ``analyze``: label, value in
    display units, unit and the 90 % interval where there is one."""
    conf = report_field("class_confidence")
    lines = [f"impact {r.impact_id} at t = {r.t_contact_s:.6f} s: {r.soil_class.value} "
             f"(confidence {conf.text(r.class_confidence)} {conf.unit})"]
    for f in fields_shown(Display.ANALYZE):
        iv = f.interval_text(r.intervals)
        row = f"  {f.spec.label:20s} {f.text(getattr(r, f.name))} {f.unit}".rstrip()
        lines.append(row + (f"  {iv}" if iv else ""))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    try:
        probe, uncertainty = load_probe_file(args.probe)
        check("gravity_mps2", args.gravity, "--gravity")
        rho0 = None if args.rho0 is None else check("rho0_kgm3", args.rho0, "--rho0")
        rho0 = rho0 or None  # 0 = unknown, as RHO0_KGM3
        if args.trigger_g is not None:
            check("trigger_g", args.trigger_g, "--trigger-g")
        medium = medium_named(args.medium, args.rho_w)
        det_kw = {} if args.trigger_g is None else {"trigger_g": args.trigger_g}
        if medium.water:  # a longer rest: the bias comes from it alone, past the rebound
            det_kw["rest_window_s"] = WATER_REST_WINDOW_S
        det = DetectorConfig(gravity_mps2=args.gravity, **det_kw)
        phi_range = SAND_PHI_RANGE_DEG if args.phi_range is None else \
            parse_phi_range(args.phi_range, "--phi-range")
        cfg = AnalysisConfig(probe, args.gravity, rho0, resimulate=False, uncertainty=uncertainty,
                             medium=medium, phi_range_deg=phi_range)
        tasks = campaign.plan(args, cfg, det)
    except SoilprobeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return campaign.execute(tasks, args, format_report)
