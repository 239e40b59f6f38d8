"""The live chain's figures, with the onboard service as its own process on loopback UDP:

(a) zero loss at 20 kHz sustained (board process -> service; the service's SMP_LOST and exit line),
(b) the highest sustainable sample rate through the service's ingest (pre-encoded batch frames
    sent at rising rates, in steps of 5 % of pymavlink's raw parse rate of the same frames
    measured in this run, until the service falls behind or loses samples),
(c) latency from the probe's stop (the board's true t_stop, board time mapped to wall time; the
    board runs in this process so the mapping is exact) to the report arriving at a GCS socket,
    p50/p95 over many drops, minus the detector's rest window and hold,
(d) the service process's peak RSS (VmHWM).

    .venv/bin/python bench/bench_live.py [--seconds-a 20] [--drops 20] [--skip a,b,c]

Exits 1 when a goal fails (each is printed with PASS or FAIL), 0 when all that ran pass.
"""

from __future__ import annotations

import argparse
import os
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from onboard.detect import DetectorConfig
from onboard.link.codec import MavCodec
from onboard.link.control import COMPID_BOARD
from onboard.link.dialect import soilprobe as dialect
from onboard.link.dialect.soilprobe import SOILPROBE_REPORT_FLAGS_PRELIMINARY
from onboard.link.messages import batch_to_msg
from onboard.link.transport import UdpTransport
from onboard.physics import Probe
from onboard.samples import SampleBatch
from sim_sitl.board import Board
from sim_sitl.hardware import HardwareLoop, ScheduledDrop
from sim_sitl.procs import Child, free_udp_ports

HOST = "127.0.0.1"
PROBE = Probe(8.0, 0.051, 30.0, 0.4, friction_coefficient=0.3, k0=0.5)
LOGS = Path(tempfile.mkdtemp(prefix="bench-live-"))


class Gcs:
    """A GCS socket on a thread: the service's named values and the reports, with arrival times."""

    def __init__(self) -> None:
        self.transport = UdpTransport((HOST, 0), None, rcvbuf_bytes=1 << 22)
        self.port = self.transport.local_addr[1]
        self.codec = MavCodec(255, 190)
        self.values: dict[str, int] = {}
        self.rates: list[int] = []
        self.reports: list[tuple[float, float]] = []  # (arrival monotonic s, t_contact s)
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            got = self.transport.recv(0.05)
            if got is None:
                continue
            now = time.monotonic()
            for m in self.codec.decode(got[0]):
                kind = m.get_type()
                if kind == "NAMED_VALUE_INT":
                    name = str(m.name).rstrip("\x00")
                    self.values[name] = int(m.value)
                    if name == "SMP_RATE":
                        self.rates.append(int(m.value))
                elif kind == "SOILPROBE_SOIL_REPORT":
                    self.reports.append((now, m.t_contact_us / 1e6, int(m.flags)))

    def close(self) -> None:
        self._stop = True
        self._thread.join(1.0)
        self.transport.close()


class Hwm:
    """Polls a process's VmHWM (peak RSS, kB) until it ends; ``peak_mb`` the last value read."""

    def __init__(self, pid: int) -> None:
        self.pid, self.peak_kb, self._stop = pid, 0, False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            try:
                text = Path(f"/proc/{self.pid}/status").read_text()
            except OSError:
                return
            m = re.search(r"VmHWM:\s+(\d+) kB", text)
            if m:
                self.peak_kb = max(self.peak_kb, int(m.group(1)))
            time.sleep(0.2)

    @property
    def peak_mb(self) -> float:
        self._stop = True
        self._thread.join(1.0)
        return self.peak_kb / 1024


def start_service(name: str, probe_port: int, gcs_port: int, *extra: str) -> tuple[Child, Hwm]:
    svc = Child(name, ["onboard", "run", "--probe-bind", f"{HOST}:{probe_port}",
                       "--gcs", f"{HOST}:{gcs_port}", "--no-recordings", *extra], LOGS)  # fmt: skip
    if not svc.wait_for_text("service sys", 20.0):
        sys.exit(f"service did not start: {svc.stderr()[-1000:]}")
    return svc, Hwm(svc.pid)


# -- (a) ----------------------------------------------------------------------------------------


def bench_sustained(seconds: float) -> dict[str, float]:
    gcs = Gcs()
    (probe_port,) = free_udp_ports(1)
    # the service ends when the board has (SIGTERM): a loaded machine may take seconds to start it
    svc, hwm = start_service("svc-a", probe_port, gcs.port, "--duration", f"{seconds + 120:.0f}")
    board = Child("board-a", ["sim_sitl", "hardware", "--target", f"{HOST}:{probe_port}",
                              "--rate-hz", "20000", "--duration", f"{seconds:g}"], LOGS)  # fmt: skip
    board.finish(seconds + 60)
    time.sleep(2.2)  # the last datagrams and two more figures
    svc.finish(0.0)
    gcs.close()
    sent = int(re.search(r"sent (\d+) samples", board.stdout()).group(1))  # type: ignore[union-attr]
    m = re.search(r"exit: (\d+) samples, (\d+) lost, (\d+) frames dropped", svc.stderr())
    got, lost, dropped = (int(x) for x in m.groups()) if m else (0, -1, -1)
    running = [r for r in gcs.rates if r > 0]
    steady = running[1:-1] or running or [0]
    return {"sent": sent, "received": got, "lost": lost, "frames_dropped": dropped,
            "smp_lost_last": gcs.values.get("SMP_LOST", -1), "rate_hz_median": float(np.median(steady)),
            "peak_rss_mb": hwm.peak_mb}  # fmt: skip


# -- (b) ----------------------------------------------------------------------------------------


class FrameSource:
    """A continuous 20 kHz rest stream as pre-encoded batch frames (115 samples each)."""

    def __init__(self) -> None:
        self.codec = MavCodec(1, COMPID_BOARD)
        self.seq, self.t_us = 0, 0
        self.rng = np.random.default_rng(0)

    def frames(self, n: int) -> list[bytes]:
        out = []
        counts = (164 + self.rng.normal(0, 3, (n, 115))).astype(np.int16)
        for row in counts:
            b = SampleBatch(self.t_us, self.seq, 20_000.0, 0.0598, row)
            out.append(self.codec.encode(batch_to_msg(self.codec, b)))
            self.seq, self.t_us = (self.seq + 1) % 65536, self.t_us + 5750
        return out


def raw_parse_rate(frames: list[bytes]) -> float:
    """pymavlink alone: samples/s parsed, one datagram per parse_buffer call."""
    mav = dialect.MAVLink(None)
    mav.robust_parsing = True
    t0 = time.perf_counter()
    for d in frames:
        mav.parse_buffer(d)
    return len(frames) * 115 / (time.perf_counter() - t0)


def send_paced(sock: socket.socket, frames: list[bytes], addr: tuple[str, int], rate_sps: float) -> float:
    """Send at ``rate_sps`` samples/s in 1 ms bursts; the achieved rate."""
    per_s = rate_sps / 115
    t0 = time.perf_counter()
    i = 0
    while i < len(frames):
        due = min(len(frames), int((time.perf_counter() - t0) * per_s) + 1)
        while i < due:
            sock.sendto(frames[i], addr)
            i += 1
        time.sleep(0.0005)
    return len(frames) * 115 / (time.perf_counter() - t0)


#: The rate ladder of (b), as fractions of pymavlink's raw parse rate: steps of 5 % of it, up to
#: twice it (the bulk decoder takes batch frames faster than pymavlink parses them).
LADDER = tuple(round(0.05 * k, 2) for k in range(2, 41))


def bench_max_rate(step_s: float = 2.5) -> dict[str, object]:
    src = FrameSource()
    sample = src.frames(20_000)
    raw = max(raw_parse_rate(sample) for _ in range(3))
    gcs = Gcs()
    (probe_port,) = free_udp_ports(1)
    svc, hwm = start_service("svc-b", probe_port, gcs.port, "--duration", "300")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    steps: list[tuple[float, float, int, int]] = []
    best = 0.0
    try:
        for rate in (f * raw for f in LADDER):
            frames = src.frames(int(rate * step_s / 115))
            lost0 = gcs.values.get("SMP_LOST", 0)
            n0 = len(gcs.rates)
            achieved = send_paced(sock, frames, (HOST, probe_port), rate)
            time.sleep(2.2)  # two 1 Hz figures after the step
            lost = gcs.values.get("SMP_LOST", 0) - lost0
            peak = max(gcs.rates[n0:], default=0)
            steps.append((rate, achieved, peak, lost))
            keeps_up = lost == 0 and peak >= 0.9 * achieved
            if not keeps_up:
                break
            best = achieved
    finally:
        sock.close()
        svc.finish(0.0)
        gcs.close()
    return {"raw_parse_sps": raw, "best_sps": best, "steps": steps, "peak_rss_mb": hwm.peak_mb}


# -- (c) ----------------------------------------------------------------------------------------


def bench_latency(n_drops: int, spacing_s: float = 1.6, v0: float = 5.0) -> dict[str, object]:
    presets = ("frictional", "cohesive", "gravel", "mixed")
    gcs = Gcs()
    (probe_port,) = free_udp_ports(1)
    svc, hwm = start_service("svc-c", probe_port, gcs.port, "--exit-after-impacts", str(n_drops),
                             "--duration", f"{n_drops * spacing_s + 20:.0f}")  # fmt: skip
    board = Board(PROBE, 9.81, seed=1)
    transport = UdpTransport((HOST, 0), (HOST, probe_port), rcvbuf_bytes=1 << 20)
    schedule = tuple(ScheduledDrop(presets[i % 4], 0.5 + i * spacing_s) for i in range(n_drops))
    loop = HardwareLoop(board, transport, MavCodec(1, COMPID_BOARD), schedule=schedule, v0_mps=v0)
    loop.run(duration_s=n_drops * spacing_s + 1.5)
    t_start = loop._t_start  # the wall (monotonic) time of board time t0
    assert t_start is not None
    svc.finish(15.0)
    transport.close()
    time.sleep(0.2)
    gcs.close()
    # the rest the detector waits for after the stop: the window, then the rest it holds
    det = DetectorConfig()
    rest = det.rest_window_s + det.rest_hold_s
    analysis = [float(x) / 1e3 for x in re.findall(r"\((\d+) ms after the impact closed\)", svc.stderr())]
    # each impact's first report (the preliminary one where the analysis sends one) is its latency
    first: dict[int, float] = {}
    for arrival, t_contact, _flags in gcs.reports:
        truth = min(board.drops, key=lambda d: abs(d.t_contact_s - t_contact))
        k_drop = board.drops.index(truth)
        first.setdefault(k_drop, arrival - (t_start + truth.t_stop_s - board.t0_s))
    lat = [first[k] for k in sorted(first)]
    full = sum(1 for *_, flags in gcs.reports if not flags & SOILPROBE_REPORT_FLAGS_PRELIMINARY)
    beyond = np.array(lat) - rest
    k = min(len(lat), len(analysis))
    chain = beyond[:k] - np.array(analysis[:k])  # reports and log lines are both in impact order
    return {"drops": len(board.drops), "reports": full, "reported": len(first), "rest_s": rest,
            "p50_ms": float(np.percentile(beyond, 50) * 1e3) if lat else float("nan"),
            "p95_ms": float(np.percentile(beyond, 95) * 1e3) if lat else float("nan"),
            "max_ms": float(beyond.max() * 1e3) if lat else float("nan"),
            "analysis_p50_ms": float(np.percentile(analysis, 50) * 1e3) if analysis else float("nan"),
            "analysis_p95_ms": float(np.percentile(analysis, 95) * 1e3) if analysis else float("nan"),
            "chain_p95_ms": float(np.percentile(chain, 95) * 1e3) if chain.size else float("nan"),
            "late_ticks": loop.stats["late_ticks"], "peak_rss_mb": hwm.peak_mb}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seconds-a", type=float, default=20.0)
    p.add_argument("--drops", type=int, default=20)
    p.add_argument("--skip", default="", help="comma-separated parts to skip: a,b,c")
    p.add_argument("--pycache", metavar="DIR",
                   help="let the children cache bytecode in DIR (PYTHONPYCACHEPREFIX): without it, "
                        "under PYTHONDONTWRITEBYTECODE=1 each start compiles the 1.8 MB dialect")
    args = p.parse_args(argv)
    if args.pycache:
        os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
        os.environ["PYTHONPYCACHEPREFIX"] = args.pycache
        for mod in ("onboard.cli.run", "sim_sitl.cli_hardware"):  # warm the cache
            subprocess.run([sys.executable, "-c", f"import {mod}"], check=True)
    print(f"children: PYTHONDONTWRITEBYTECODE={os.environ.get('PYTHONDONTWRITEBYTECODE', '')!r}, "
          f"PYTHONPYCACHEPREFIX={os.environ.get('PYTHONPYCACHEPREFIX', '')!r}", flush=True)
    skip = set(args.skip.split(","))
    rss: list[float] = []
    failed: list[str] = []
    if "a" not in skip:
        a = bench_sustained(args.seconds_a)
        rss.append(a["peak_rss_mb"])
        print(f"(a) 20 kHz for {args.seconds_a:g} s: sent {a['sent']:.0f}, received {a['received']:.0f} "
              f"({a['received'] / max(a['sent'], 1):.4f} of sent), lost {a['lost']:.0f} "
              f"(SMP_LOST {a['smp_lost_last']:.0f}), frames dropped {a['frames_dropped']:.0f}, "
              f"SMP_RATE median {a['rate_hz_median']:.0f}/s (goal: all received, none lost) -> "
              f"{'PASS' if _sustained_ok(a) else 'FAIL'}", flush=True)  # fmt: skip
        if not _sustained_ok(a):
            failed.append("(a) samples lost at 20 kHz")
    if "b" not in skip:
        b = bench_max_rate()
        rss.append(float(b["peak_rss_mb"]))  # type: ignore[arg-type]
        for rate, achieved, peak, lost in b["steps"]:  # type: ignore[attr-defined]
            print(f"    offered {rate / 1e6:.2f} M/s (sent {achieved / 1e6:.2f}): service peak "
                  f"{peak / 1e6:.2f} M/s, lost {lost}")  # fmt: skip
        best, raw = float(b["best_sps"]), float(b["raw_parse_sps"])  # type: ignore[arg-type]
        ok = best >= 1e6 and best >= raw / 2
        print(f"(b) sustainable ingest {best / 1e6:.2f} M samples/s; pymavlink raw parse "
              f"{raw / 1e6:.2f} M samples/s (same frames, this run); ratio {best / raw:.2f} "
              f"(ladder in steps of 5 % of the raw rate; goal >= 1 M/s and >= 0.5) -> "
              f"{'PASS' if ok else 'FAIL'}", flush=True)  # fmt: skip
        if not ok:
            failed.append(f"(b) ingest {best / 1e6:.2f} M samples/s, ratio {best / raw:.2f}")
    if "c" not in skip:
        c = bench_latency(args.drops)
        rss.append(float(c["peak_rss_mb"]))  # type: ignore[arg-type]
        rest_ms = float(c["rest_s"]) * 1e3  # type: ignore[arg-type]
        print(f"(c) stop -> 1st report at the GCS, beyond the {rest_ms:.0f} ms of rest (window and "
              f"hold), {c['reports']} full reports of {c['drops']} drops: p50 {c['p50_ms']:.1f} ms, "
              f"p95 {c['p95_ms']:.1f} ms, max {c['max_ms']:.1f} ms (goal p95 <= 50, every drop "
              f"reported) -> {'PASS' if _latency_ok(c) else 'FAIL'}", flush=True)
        if not _latency_ok(c):
            failed.append(f"(c) stop-to-report p95 {float(c['p95_ms']):.1f} ms, "  # type: ignore[arg-type]
                          f"{c['reports']} reports of {c['drops']} drops")
        print(f"    of which analysis (impact closed -> report sent, service log): p50 "
              f"{c['analysis_p50_ms']:.0f} ms, p95 {c['analysis_p95_ms']:.0f} ms; the rest of the chain "
              f"(batching, UDP, detection, sending) p95 {c['chain_p95_ms']:.1f} ms", flush=True)
    if rss:
        print(f"(d) service peak RSS (VmHWM) {max(rss):.1f} MB over the runs above "
              f"({', '.join(f'{r:.1f}' for r in rss)}) (goal <= 100) -> "
              f"{'PASS' if max(rss) <= 100 else 'FAIL'}")  # fmt: skip
        if max(rss) > 100:
            failed.append(f"(d) peak RSS {max(rss):.1f} MB")
    print(f"process output in {LOGS}")
    if failed:
        print(f"goals failed: {'; '.join(failed)}")
        return 1
    return 0


def _sustained_ok(a: dict[str, float]) -> bool:
    return a["lost"] == 0 and a["received"] == a["sent"]


def _latency_ok(c: dict[str, object]) -> bool:
    p95 = float(c["p95_ms"])  # type: ignore[arg-type]
    return p95 <= 50 and c["reports"] == c["drops"]


if __name__ == "__main__":
    sys.exit(main())
