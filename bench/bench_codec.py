"""Encode and decode rate of SOILPROBE_SAMPLE_BATCH frames: our MavCodec against pymavlink's raw
``pack`` / ``parse_buffer`` of the same frames, in the same run (one frame per datagram, as UDP).

    .venv/bin/python bench/bench_codec.py [--frames N]
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import numpy as np

from onboard.link import messages as lm
from onboard.link.codec import MavCodec
from onboard.link.dialect import soilprobe as dialect
from onboard.samples import SampleBatch

N_SAMPLES = lm.MAX_SAMPLES_PER_BATCH


def best_rate(fn: Callable[[], int], repeat: int = 5) -> float:
    """Best items/s of ``fn`` (which returns how many items it handled) over ``repeat`` runs."""
    best = 0.0
    for _ in range(repeat):
        t0 = time.perf_counter()
        n = fn()
        best = max(best, n / (time.perf_counter() - t0))
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--frames", type=int, default=20_000, help="frames per run")
    args = parser.parse_args(argv)
    n = args.frames

    fast = dialect.x25crc is dialect._x25crc_fast
    print(f"CRC: {'fastcrc' if fast else 'pure Python (install fastcrc!)'}")

    rng = np.random.default_rng(0)
    batches = [
        SampleBatch(1000 * i, i % 65536, 10_000.0, 0.06,
                    rng.integers(-3000, 3000, N_SAMPLES).astype(np.int16))
        for i in range(256)
    ]  # fmt: skip
    tx = MavCodec(1, 158)
    msgs = [lm.batch_to_msg(tx, b) for b in batches]
    frames = [tx.encode(m) for m in msgs]
    stream = [frames[i % len(frames)] for i in range(n)]

    raw_tx = dialect.MAVLink(None, srcSystem=1, srcComponent=158)

    def enc_raw() -> int:
        for i in range(n):
            msgs[i & 255].pack(raw_tx)
        return n

    def enc_ours() -> int:
        for i in range(n):
            tx.encode(msgs[i & 255])
        return n

    def enc_ours_full() -> int:
        for i in range(n):
            tx.encode(lm.batch_to_msg(tx, batches[i & 255]))
        return n

    raw_rx = dialect.MAVLink(None, srcSystem=1, srcComponent=191)
    raw_rx.robust_parsing = True
    rx = MavCodec(1, 191)

    def dec_raw() -> int:
        got = 0
        for f in stream:
            got += len(raw_rx.parse_buffer(f) or ())
        return got

    def dec_ours() -> int:
        got = 0
        for f in stream:
            got += len(rx.decode(f))
        return got

    def dec_ours_batch() -> int:
        got = 0
        for f in stream:
            for m in rx.decode(f):
                lm.msg_to_batch(m, 0.0, 1)
                got += 1
        return got

    dfa_tx = dialect.MAVLink(None, srcSystem=1, srcComponent=158)
    dfa = [dfa_tx.debug_float_array_encode(1000 * i, b"ACC", 0, [float(x) for x in range(58)])
           for i in range(256)]  # fmt: skip
    dfa_stream = [dfa[i & 255].pack(dfa_tx) for i in range(n)]

    def dec_raw_dfa() -> int:
        got = 0
        for f in dfa_stream:
            got += len(raw_rx.parse_buffer(f) or ())
        return got

    dfa_rate = best_rate(dec_raw_dfa)
    rows = [
        ("encode", "pymavlink pack", best_rate(enc_raw), None),
        ("encode", "MavCodec.encode", best_rate(enc_ours), 0),
        ("encode", "batch_to_msg + encode", best_rate(enc_ours_full), 0),
        ("decode", "pymavlink parse_buffer", best_rate(dec_raw), None),
        ("decode", "MavCodec.decode", best_rate(dec_ours), 3),
        ("decode", "decode + msg_to_batch", best_rate(dec_ours_batch), 3),
    ]
    base = math.nan
    print(f"{n} frames of {N_SAMPLES} int16 samples ({len(frames[0])} bytes each), best of 5")
    for kind, name, rate, ref in rows:
        if ref is None:
            base = rate
            ratio = ""
        else:
            ratio = f"  {rate / base:5.2f} x pymavlink"
        print(f"{kind} {name:24s} {rate / 1e3:8.1f} k frames/s {rate * N_SAMPLES / 1e6:7.2f} M samples/s"
              f"{ratio}")
    print(f"decode DEBUG_FLOAT_ARRAY, raw   {dfa_rate / 1e3:8.1f} k frames/s "
          f"{dfa_rate * 58 / 1e6:7.2f} M samples/s  (58 float32 per frame, for comparison)")
    assert rx.stats["bad_crc"] == 0 and rx.stats["frames_in"] > 0
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
