"""Test helper: the board, the service and a collecting ground station as real processes over
loopback UDP (separate processes, free ports), run to their own clean exits."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from procs import start_service

from sim_sitl.procs import Child, Ending, free_udp_ports

HOST = "127.0.0.1"
REPO = Path(__file__).resolve().parents[1]
PROBE_TOML = REPO / "examples" / "probe_paper.toml"
_EXIT_LINE = re.compile(r"exit: (\d+) samples, (\d+) lost, (\d+) frames dropped, (\d+) impacts, "
                        r"(\d+) reports, (\d+) recordings")  # fmt: skip


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


@dataclass
class ChainRun:
    """What one run left: the true drops, the reports the ground station logged, how each process
    ended, the service's exit figures and output, the recordings and the board's sent samples."""

    truths: list[dict[str, Any]]
    reports: list[dict[str, Any]]
    endings: list[Ending]
    service_figures: dict[str, int]
    service_log: str
    recordings: list[Path]
    sent_csv: Path


def service_figures(log: str) -> dict[str, int]:
    """The counters of the service's exit log line (empty if it has none)."""
    m = _EXIT_LINE.search(log)
    if m is None:
        return {}
    keys = ("samples", "lost", "frames_dropped", "impacts", "reports", "recordings")
    return dict(zip(keys, map(int, m.groups()), strict=True))


def start_collector_and_service(work: Path, count: int, log: Path, life_s: float,
                                *service_args: str) -> tuple[Child, Child, int]:
    """A ground station that logs ``count`` reports to ``log`` (JSON lines) within ``life_s``, and
    an ``onboard run`` sending to it, started in that order; returns (collector, service, the
    service's probe port) once the service says it is up. The caller stops both."""
    probe_port, gcs_port = free_udp_ports(2)
    collector = Child("collector", [
        "groundstation", "--listen", f"{HOST}:{gcs_port}", "--json", "--count", str(count),
        "--log", str(log), "--timeout", f"{life_s:.0f}", "--status-interval", "0"], work)
    try:
        # on a loaded machine a child's imports alone take 10 s: start_service waits up to 60
        service, _ = start_service(work, gcs_port, *service_args, probe_port=probe_port)
    except BaseException:
        collector.stop()
        raise
    return collector, service, probe_port


def replay_into_service(work: Path, csv: Path, life_s: float, service_args: tuple[str, ...],
                        replay_args: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """``sim_sitl replay`` of ``csv`` into an ``onboard run`` (``service_args``), with a ground
    station logging one report: the reports it logged, once replay and station ended cleanly."""
    log = work / "live.jsonl"
    children = []
    try:
        collector, service, probe_port = start_collector_and_service(
            work, 1, log, life_s, *service_args, "--duration", f"{life_s:.0f}")
        children += [collector, service]
        replay = Child("replay", ["sim_sitl", "replay", str(csv), "--target", f"{HOST}:{probe_port}",
                                  *replay_args], work)  # fmt: skip
        children.append(replay)
        for c in (replay, collector):
            end = c.finish(life_s)
            assert end.clean, end.describe()
    finally:
        for c in children:
            c.stop()
    return read_jsonl(log)


def run_chain(work: Path, schedule: str, n_drops: int, timeout_s: float = 40.0,
              board_args: tuple[str, ...] = (), service_args: tuple[str, ...] = ()) -> ChainRun:  # fmt: skip
    """Board with ``--schedule`` -> service -> ground station (``--count n_drops``); every child is
    ended in the end, by itself if it can (the caller checks ``endings``)."""
    logs, rec = work / "logs", work / "recordings"
    logs.mkdir(parents=True, exist_ok=True)
    truth_log, report_log, sent = work / "drops.jsonl", work / "reports.jsonl", work / "sent.csv"
    life = f"{timeout_s:.0f}"
    children: list[Child] = []
    try:
        collector, service, probe_port = start_collector_and_service(
            logs, n_drops, report_log, timeout_s, "--recordings", str(rec),
            "--exit-after-impacts", str(n_drops), "--duration", life, *service_args)
        children += [collector, service]
        children.append(Child("board", [
            "sim_sitl", "hardware", "--target", f"{HOST}:{probe_port}", "--schedule", schedule,
            "--truth-log", str(truth_log), "--record-csv", str(sent),
            "--exit-after-drops", str(n_drops), "--duration", life, *board_args], logs))
        assert children[2].wait_for_text("board sys", 60.0), children[2].output()
        endings = [c.finish(timeout_s) for c in (children[2], children[1], children[0])]
    finally:
        for c in children:
            c.stop()
    return ChainRun(read_jsonl(truth_log), read_jsonl(report_log), endings,
                    service_figures(service.stderr()), service.stderr(),
                    sorted(rec.glob("*.mcap")), sent)  # fmt: skip
