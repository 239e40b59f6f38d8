"""The service's sample stream closes an impact held at rest when the samples stop: a replay, or a
board that stops streaming once the probe rests, still gets its report."""

from __future__ import annotations

import numpy as np

from onboard.physics import Probe
from onboard.samples import SampleBatch, new_batch
from onboard.service.config import load_config
from onboard.service.ingest import IngestConfig
from onboard.service.stream import HOLD_SILENCE_S, SampleStream
from sim_sitl.presets import get_preset
from sim_sitl.sensor_presets import get_sensor
from sim_sitl.synth import synthesize

LSB_MPS2 = 0.0598  # 200 g over int16


def _batches(post_s: float, recv_s: float) -> list[SampleBatch]:
    """A sand drop and ``post_s`` of rest after it, as 115-sample batches received at ``recv_s``."""
    probe = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)
    tr = synthesize(get_preset("frictional"), probe, 8.0, sensor=get_sensor("ideal_quiet"), seed=1,
                    post_s=post_s)  # PINNED: a quiet sensor, the detector's behaviour alone
    rate = 1.0 / float(np.median(np.diff(tr.t_s)))
    counts = np.clip(np.rint(tr.accel_mps2 / LSB_MPS2), -32768, 32767).astype(np.int16)
    out = []
    for k, i in enumerate(range(0, counts.size - 115 + 1, 115)):
        t_us = int(round((1.0 + i / rate) * 1e6))
        out.append(new_batch(t_us, k, rate, LSB_MPS2, counts[i:i + 115], recv_s, 1, 0))
    return out


def test_a_held_impact_is_closed_when_the_samples_stop() -> None:
    settings = load_config(None, {}).settings
    stream = SampleStream(settings, IngestConfig())
    closed = stream.feed(_batches(0.15, 10.0), 10.0)  # the stream ends 0.12 s into the hold
    assert closed == [] and stream.detector.holding
    assert stream.poll(10.0 + 0.5 * HOLD_SILENCE_S) == []  # not silent long enough yet
    (imp,) = stream.poll(10.0 + HOLD_SILENCE_S)
    assert not imp.impact.flags and imp.since_s == 10.0 and imp.batches
    assert not stream.collecting and stream.poll(20.0) == []


def test_a_stream_that_goes_on_closes_the_hold_by_itself() -> None:
    settings = load_config(None, {}).settings
    stream = SampleStream(settings, IngestConfig())
    (imp,) = stream.feed(_batches(0.6, 10.0), 10.0)
    assert not imp.impact.flags
    # the whole hold in the record: 30 ms of window and 0.3 s held past the rest's start
    t = imp.impact.t_s
    assert t[-1] - t[imp.impact.i_stop] > 0.3
