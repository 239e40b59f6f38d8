"""SITL replay: stream recorded impacts (MCAP) or trace CSVs over MAVLink as the probe board would.

An MCAP recording is sent as its raw batches, exactly as recorded (counts, scale, rate, seq and
t_first_us unchanged for the first file), in file order. A trace CSV (time_s, accel_mps2) is cut
into batches of 115 on a regular grid (rate = 1 / median dt) and quantised to int16 with the lsb
of a 400 g sensor (400 g / 32767) when its peak fits, else peak / 32767.

A campaign (several files, or a folder: every *.mcap and *.csv in it, by name) is one continuous
stream, as from one board: before each file and after the last, ``gap_s`` of rest (+g, constant,
no noise) is sent at the file's rate and scale, so that sensor time and batch seq never jump
between files. The first file keeps its own times (its lead rest is cut at sensor time 0); each
later file is shifted, by whole microseconds and batch numbers, to start ``gap_s`` after the
previous one ended. Inside a file gaps in seq or time (lost batches) are kept as recorded.

Pacing: a batch is sent when its last sample is due, at sensor time / ``speed``; ``speed`` 0 sends
as fast as the receiver can absorb, in bursts no denser than ``max_frames_per_s``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from onboard.errors import ConfigError, TraceError
from onboard.link.codec import MavCodec
from onboard.link.control import heartbeat_msg
from onboard.link.messages import MAX_SAMPLES_PER_BATCH, batch_to_msg
from onboard.link.transport import Transport
from onboard.recorder import read_recording
from onboard.samples import SampleBatch
from onboard.tracefile import read_trace_csv
from onboard.units import G0_MPS2
from sim_sitl.board import saturation_flags

log = logging.getLogger(__name__)

#: lsb of a trace CSV whose peak fits a 400 g, 16-bit sensor (m/s^2 per count).
DEFAULT_CSV_LSB_MPS2 = 400.0 * G0_MPS2 / 32767
#: Densest sending when --speed 0 (frames/s): loopback UDP keeps up with a paced 20 k/s.
MAX_FRAMES_PER_S = 20_000.0
_SEQ_MOD = 1 << 16


@dataclass(frozen=True, slots=True)
class ReplaySource:
    """One file's batches, in the order to send them."""

    name: str
    batches: tuple[SampleBatch, ...]


@dataclass(frozen=True, slots=True)
class ScheduledBatch:
    """Send ``batch`` ``send_at_s`` sensor seconds after the stream's start."""

    send_at_s: float
    batch: SampleBatch


def _end_us(b: SampleBatch) -> float:
    return b.t_first_us + b.counts.size * 1e6 / b.rate_hz


def trace_batches(t_s: NDArray[np.float64], accel_mps2: NDArray[np.float64],
                  max_samples: int = MAX_SAMPLES_PER_BATCH) -> tuple[SampleBatch, ...]:  # fmt: skip
    """A trace (s, m/s^2) as int16 batches from seq 0; times from max(t_s[0], 0) on a regular
    grid at 1 / median(dt) (to 1 mHz). Quantised as the module docstring says (error <= lsb / 2)."""
    if t_s.size < 2:
        raise TraceError("a trace needs at least 2 samples to give a sample rate")
    # CSV times carry 1 ns; keep the rate to 1 mHz so that 10 kHz reads as 10000, not 10000.0000011
    rate = round(1.0 / float(np.median(np.diff(t_s))), 3)
    peak = float(np.max(np.abs(accel_mps2)))
    lsb = DEFAULT_CSV_LSB_MPS2 if peak <= 32767 * DEFAULT_CSV_LSB_MPS2 else peak / 32767
    counts = np.clip(np.rint(accel_mps2 / lsb), -32768, 32767).astype(np.int16)
    t0 = max(float(t_s[0]), 0.0)
    return tuple(
        SampleBatch(t_first_us=round((t0 + i / rate) * 1e6), seq=k % _SEQ_MOD, rate_hz=rate,
                    scale_mps2=lsb, counts=counts[i : i + max_samples].copy())
        for k, i in enumerate(range(0, counts.size, max_samples))
    )  # fmt: skip


def expand_paths(paths: Iterable[str | Path]) -> list[Path]:
    """Files to replay: each file as given; a folder gives its *.mcap and *.csv, sorted by name."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.is_file() and f.suffix in (".mcap", ".csv"))
            if not found:
                raise ConfigError("FILE", f"{p}: no *.mcap or *.csv in this folder")
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise ConfigError("FILE", f"{p}: no such file or folder")
    return out


def load_source(path: str | Path) -> ReplaySource:
    """An MCAP recording's raw batches, or a trace CSV cut into batches (RecordingError,
    TraceError or ConfigError with one line)."""
    p = Path(path)
    if p.suffix == ".mcap":
        batches = read_recording(p).batches
        if not batches:
            raise ConfigError("FILE", f"{p}: the recording holds no sample batches")
        return ReplaySource(p.name, tuple(batches))
    if p.suffix == ".csv":
        t, a = read_trace_csv(p)
        try:
            return ReplaySource(p.name, trace_batches(t, a))
        except TraceError as e:
            raise TraceError(f"{p}: {e}") from None
    raise ConfigError("FILE", f"{p}: expected a .mcap recording or a .csv trace")


def rest_batches(t_first_us: float, n: int, like: SampleBatch, seq0: int,
                 gravity_mps2: float) -> list[SampleBatch]:  # fmt: skip
    """``n`` samples of rest (+g) from ``t_first_us`` at ``like``'s rate and scale, seq from seq0."""
    value = int(np.clip(round(gravity_mps2 / like.scale_mps2), -32768, 32767))
    out = []
    for k, i in enumerate(range(0, n, MAX_SAMPLES_PER_BATCH)):
        m = min(MAX_SAMPLES_PER_BATCH, n - i)
        out.append(SampleBatch(t_first_us=round(t_first_us + i * 1e6 / like.rate_hz),
                               seq=(seq0 + k) % _SEQ_MOD, rate_hz=like.rate_hz,
                               scale_mps2=like.scale_mps2, counts=np.full(m, value, np.int16),
                               system_id=like.system_id))
    return out


def plan_campaign(sources: Sequence[ReplaySource], gap_s: float = 0.5,
                  gravity_mps2: float = 9.81) -> list[ScheduledBatch]:  # fmt: skip
    """Every batch to send, with its send time (s after the first sample), as one stream."""
    if not (math.isfinite(gap_s) and gap_s >= 0):
        raise ConfigError("--gap-s", f"must be >= 0 s, got {gap_s}")
    stream: list[SampleBatch] = []
    end_us: float | None = None
    next_seq = 0
    for src in sources:
        if not src.batches:
            raise ConfigError("FILE", f"{src.name}: no sample batches to replay")
        first = src.batches[0]
        start_us = min(b.t_first_us for b in src.batches)
        n_pad = round(gap_s * first.rate_hz)
        if end_us is None:
            n_pad = min(n_pad, math.floor(start_us * first.rate_hz / 1e6 + 1e-9))
            t_shift, seq_shift = 0, 0
            pad_seq = first.seq - math.ceil(n_pad / MAX_SAMPLES_PER_BATCH)
            pad_t = start_us - n_pad * 1e6 / first.rate_hz
        else:
            pad_seq, pad_t = next_seq, end_us
            n_pad_batches = math.ceil(n_pad / MAX_SAMPLES_PER_BATCH)
            t_shift = round(end_us + n_pad * 1e6 / first.rate_hz - start_us)
            seq_shift = next_seq + n_pad_batches - first.seq
        stream += rest_batches(pad_t, n_pad, first, pad_seq, gravity_mps2)
        moved = [b if (t_shift, seq_shift) == (0, 0) else
                 replace(b, t_first_us=b.t_first_us + t_shift, seq=(b.seq + seq_shift) % _SEQ_MOD)
                 for b in src.batches]  # fmt: skip
        stream += moved
        end_us = max(_end_us(b) for b in moved)
        next_seq = (max(moved, key=lambda b: b.t_first_us).seq + 1) % _SEQ_MOD
    if end_us is not None and sources:
        last = sources[-1].batches[0]
        stream += rest_batches(end_us, round(gap_s * last.rate_hz), last, next_seq, gravity_mps2)
    if not stream:
        return []
    t0_us = stream[0].t_first_us
    out, due = [], -math.inf
    for b in stream:
        due = max(due, (_end_us(b) - t0_us) * 1e-6)  # never earlier than a batch already sent
        out.append(ScheduledBatch(due, b))
    return out


def replay(plan: Sequence[ScheduledBatch], transport: Transport, codec: MavCodec, *,
           speed: float = 1.0, max_frames_per_s: float = MAX_FRAMES_PER_S,
           heartbeat_period_s: float = 1.0, clock: Callable[[], float] = time.monotonic,
           sleep: Callable[[float], None] = time.sleep,
           stop: Callable[[], bool] | None = None) -> dict[str, int]:  # fmt: skip
    """Send the plan (a heartbeat first, then ~1 Hz) at ``speed`` x real time (0: as fast as
    ``max_frames_per_s`` allows). Returns counts of batches, samples and heartbeats sent."""
    if not (math.isfinite(speed) and speed >= 0):
        raise ConfigError("--speed", f"must be >= 0, got {speed}")
    stats = dict.fromkeys(("batches", "samples", "heartbeats"), 0)
    start = clock()
    next_hb = start
    due = start
    min_gap_s = 1.0 / max_frames_per_s
    for sb in plan:
        if stop is not None and stop():
            break
        paced = start + sb.send_at_s / speed if speed > 0 else start
        due = max(paced, due + min_gap_s)
        while True:
            now = clock()
            if now >= next_hb:
                transport.send(codec.encode(heartbeat_msg(codec)))
                stats["heartbeats"] += 1
                next_hb = max(next_hb + heartbeat_period_s, now)
            wait = due - now
            if wait <= 0.001:  # within a millisecond: send now, in the same burst
                break
            sleep(min(wait, next_hb - now, 0.05))
        b = sb.batch
        flags = saturation_flags(b.counts)
        transport.send(codec.encode(batch_to_msg(codec, b, flags=flags)))
        stats["batches"] += 1
        stats["samples"] += int(b.counts.size)
    return stats
