"""``python -m onboard run [--config FILE]``: the onboard service (a MAVLink component).

Listens for the probe board's sample batches on ``--probe-bind``, detects impacts, analyses and
records each one on a worker thread, and sends soil reports, heartbeat and link figures to
``--gcs``. Flags override the config file. SIGINT/SIGTERM: stop, let the analysis in progress
finish (bounded), exit 0. See docs/service.md.
"""

from __future__ import annotations

import argparse
import gc
import logging
import signal
import sys
from types import FrameType
from typing import Any

from onboard.analysis.config import SAND_PHI_RANGE_DEG
from onboard.errors import ConfigError, SoilprobeError
from onboard.link.transport import UdpTransport
from onboard.recorder import Recorder
from onboard.service.config import ServiceConfig, load_config, parse_addr
from onboard.service.links import Links
from onboard.service.logcapture import LogCapture
from onboard.service.loop import GIL_SWITCH_INTERVAL_S, ServiceLoop

log = logging.getLogger("onboard.service")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="service TOML (see examples/service.toml)")
    p.add_argument("--probe", metavar="PROBE.toml", help="probe geometry and mass")
    p.add_argument("--probe-bind", metavar="HOST:PORT", help="probe link (default 127.0.0.1:14580)")
    p.add_argument("--gcs", metavar="HOST:PORT", action="append",
                   help="ground station address, repeatable (default 127.0.0.1:14550); "
                        "'peers': every peer heard on the GCS socket")
    p.add_argument("--gcs-bind", metavar="HOST:PORT",
                   help="GCS socket (default 127.0.0.1:0; equal to --probe-bind: one socket)")
    p.add_argument("--system-id", type=int, help="MAVLink system id (default 1)")
    p.add_argument("--component-id", type=int, help="MAVLink component id (default 191)")
    p.add_argument("--probe-system-id", type=int, metavar="N",
                   help="the probe board's MAVLink system id (default: learned from its batches)")
    p.add_argument("--probe-component-id", type=int, metavar="N",
                   help="the probe board's MAVLink component id (default: learned from its batches)")
    p.add_argument("--recordings", metavar="DIR", help="recordings folder (default ./recordings)")
    p.add_argument("--no-recordings", action="store_true", help="do not record impacts")
    p.add_argument("--gravity", type=float, help="gravity, m/s^2 (default 9.81)")
    p.add_argument("--rho0", type=float, help="known in situ density, kg/m^3 (0 = unknown)")
    p.add_argument("--profile-step", type=float, metavar="M",
                   help="depth step of the bearing profiles, m (default 0.01)")
    p.add_argument("--medium", choices=("auto", "air", "water"), default=None,
                   help="what the probe falls through (default auto: air for the physics, the "
                        "field outputs' medium from the trace's descent); water: buoyancy, drag, "
                        "added mass and the effective overburden in the analysis")
    p.add_argument("--rho-w", type=float, default=None, help="water density, kg/m^3 (default 1025)")
    p.add_argument("--n-kt", type=float, help="cone factor N_kt of s_u (default 12)")
    p.add_argument("--rate-law", choices=("log", "brilli", "power", "asinh", "none"),
                   help="strain-rate factor of q_sbc, as onboard analyze's (default log)")
    p.add_argument("--rate-k", type=float, help="its parameter K (default 1.0)")
    p.add_argument("--v-ref", type=float, help="its reference rate, m/s (default 0.02, CPT)")
    p.add_argument("--phi-range", metavar="LO,HI",
                   help="friction angles a sand's phi is reported within, deg (default "
                        f"{SAND_PHI_RANGE_DEG[0]:g},{SAND_PHI_RANGE_DEG[1]:g})")
    p.add_argument("--unit-weight", type=float, metavar="KNM3",
                   help="overburden unit weight, kN/m^3 (default 6 water / 17 air)")
    p.add_argument("--buoyancy-share", type=float, help="buoyancy / weight in water (default 0)")
    p.add_argument("--sensor-ranges", metavar="ID:G,...",
                   help="a board with several ranges: sensor id and full scale (g) of each, "
                        "e.g. 0:18,1:250; the service stitches them into one trace")
    p.add_argument("--key", metavar="FILE", help="MAVLink 2 signing key (32 raw bytes or 64 hex)")
    p.add_argument("--require-signed-samples", action="store_true", default=None,
                   help="with --key: refuse unsigned sample frames too")
    p.add_argument("--exit-after-impacts", type=int, metavar="N",
                   help="exit 0 once N soil reports have been sent")
    p.add_argument("--duration", type=float, metavar="S", help="exit 0 after S seconds")
    p.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    ov: dict[str, Any] = {
        "probe_file": args.probe, "probe_bind": args.probe_bind, "gcs": args.gcs,
        "gcs_bind": args.gcs_bind, "system_id": args.system_id, "component_id": args.component_id,
        "recordings": "" if args.no_recordings else args.recordings, "gravity_mps2": args.gravity,
        "rho0_kgm3": args.rho0, "key_file": args.key, "medium": args.medium,
        "rho_w_kgm3": args.rho_w,
        "require_signed_samples": args.require_signed_samples,
        "exit_after_impacts": args.exit_after_impacts, "duration_s": args.duration,
        "probe_system_id": args.probe_system_id, "probe_component_id": args.probe_component_id,
        "profile_step_m": args.profile_step, "n_kt": args.n_kt,
        "rate_law": args.rate_law, "rate_k": args.rate_k, "v_ref_mps": args.v_ref,
        "unit_weight_knm3": args.unit_weight, "buoyancy_share": args.buoyancy_share,
        "sensor_ranges": args.sensor_ranges, "phi_range_deg": args.phi_range,
    }  # fmt: skip
    if args.gcs == ["peers"]:
        ov["gcs"] = []
    return ov


def _open(cfg: ServiceConfig) -> tuple[Links, list[UdpTransport]]:
    probe = UdpTransport(cfg.probe_bind, None)
    if cfg.shared_socket:
        return Links(probe, None), [probe]
    try:
        gcs = UdpTransport(cfg.gcs_bind, None, rcvbuf_bytes=1 << 20)
    except SoilprobeError:
        probe.close()
        raise
    return Links(probe, gcs), [probe, gcs]


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=args.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        if args.gcs and args.gcs != ["peers"]:
            for a in args.gcs:
                parse_addr("--gcs", a)
        cfg = load_config(args.config, _overrides(args))
        links, sockets = _open(cfg)
    except ConfigError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2
    except SoilprobeError as e:  # e.g. the port is taken
        sys.stderr.write(f"error: {e}\n")
        return 2
    capture = LogCapture()
    capture.attach()
    recorder = Recorder(cfg.recordings) if cfg.recordings is not None else None
    loop = ServiceLoop(cfg, links, recorder, capture=capture)
    stopping: list[int] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stopping.append(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    gcs_addr = sockets[-1].local_addr
    fixed = cfg.identity.fixed
    log.info("service sys %d comp %d: probe link %s:%d, GCS link %s:%d -> %s; probe %s%s",
             cfg.system_id, cfg.component_id, *cfg.probe_bind, *gcs_addr,
             ", ".join(f"{h}:{p}" for h, p in cfg.gcs) or "peers seen",
             f"sys {fixed[0]} comp {fixed[1]}" if fixed else "learned from its batches",
             ", signing on" if cfg.signing_key is not None else "")  # fmt: skip
    try:
        loop.start()
        # What start-up made (modules, the dialect's thousand classes) lives for good: frozen, it
        # is no longer walked by every collection of what the loop makes (about 1 us a frame).
        gc.freeze()
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)  # 1 ms, not 5: see its comment
        loop.run(stop=lambda: bool(stopping))
    finally:
        loop.shutdown()
        for s, h in old.items():
            signal.signal(s, h)
        for sock in sockets:
            sock.close()
        capture.detach()
    st = loop.current_stats()
    log.info("exit: %d samples, %d lost, %d frames dropped, %d impacts, %d reports, %d recordings, "
             "%d recording failures", st.samples, st.samples_lost, st.frames_dropped, st.impacts,
             st.reports_sent, st.recordings, st.recording_failures)  # fmt: skip
    return 0
