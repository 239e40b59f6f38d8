"""How fast the board simulator makes its stream: generation (Board.samples_until) + batching +
MAVLink encoding, in 5 ms ticks as the real-time loop does, against the 20 kHz real-time need;
plus the cost of precomputing one drop, and the loop's own rate through a real UDP socket.

    .venv/bin/python bench/bench_board.py [--seconds S] [--rate-hz R]
"""

from __future__ import annotations

import argparse
import time

from onboard.link.codec import MavCodec
from onboard.link.control import COMPID_BOARD
from onboard.link.messages import batch_to_msg
from onboard.link.transport import UdpTransport
from onboard.physics import Probe
from sim_sitl.board import Batcher, Board
from sim_sitl.hardware import HardwareLoop
from sim_sitl.presets import PRESETS
from sim_sitl.sensor import SensorModel

PROBE = Probe(8.0, 0.051, 30.0, 0.4, friction_coefficient=0.3, k0=0.5)


def generate_encode(rate_hz: float, seconds: float, tick_s: float = 0.005) -> float:
    """Samples/s of generation + batching + encoding (no socket), with one drop in it."""
    board = Board(PROBE, 9.81, SensorModel(rate_hz=rate_hz), seed=0)
    batcher = Batcher(rate_hz, board.lsb_mps2)
    codec = MavCodec(1, COMPID_BOARD)
    n = 0
    t0 = time.perf_counter()
    board.start_drop("gravel", 8.0, at_t_s=0.1)
    k = 1
    while k * tick_s <= seconds:
        _, counts, _ = board.samples_until(k * tick_s)
        for b in batcher.push(counts):
            codec.encode(batch_to_msg(codec, b))
            n += int(b.counts.size)
        k += 1
    return n / (time.perf_counter() - t0)


def drop_precompute_s(rate_hz: float) -> dict[str, float]:
    out = {}
    for name in PRESETS:
        board = Board(PROBE, 9.81, SensorModel(rate_hz=rate_hz), seed=0)
        t0 = time.perf_counter()
        board.start_drop(name, 8.0)
        out[name] = time.perf_counter() - t0
    return out


def live_loop(rate_hz: float, seconds: float) -> dict[str, int]:
    """The real HardwareLoop in real time to a local UDP socket nobody reads (send side only)."""
    with UdpTransport(("127.0.0.1", 0), None) as sink, \
            UdpTransport(("127.0.0.1", 0), sink.local_addr) as tx:  # fmt: skip
        board = Board(PROBE, 9.81, SensorModel(rate_hz=rate_hz), seed=0)
        loop = HardwareLoop(board, tx, MavCodec(1, COMPID_BOARD))
        loop.board.start_drop("frictional", 8.0, at_t_s=0.2)
        loop.run(duration_s=seconds)
        return loop.stats


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seconds", type=float, default=5.0, help="board time to generate (s)")
    p.add_argument("--rate-hz", type=float, default=20_000.0)
    args = p.parse_args(argv)
    rate = generate_encode(args.rate_hz, args.seconds)
    print(f"generate + batch + encode: {rate / 1e3:.0f} k samples/s = "
          f"{rate / args.rate_hz:.1f} x the {args.rate_hz / 1e3:g} kHz real-time need")
    for name, s in drop_precompute_s(args.rate_hz).items():
        print(f"precompute drop into {name:14s} {s * 1e3:6.1f} ms")
    t0, c0 = time.perf_counter(), time.process_time()
    st = live_loop(args.rate_hz, 3.0)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"live loop 3 s: {st['samples']} samples ({st['samples'] / 3.0 / 1e3:.2f} k/s expected "
          f"{args.rate_hz / 1e3:g} k/s) in {wall:.2f} s wall, {st['batches']} datagrams, "
          f"{st['late_ticks']} late ticks, CPU {100 * cpu / wall:.0f} % of one core")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
