"""Probe sample messages -> ingest -> ring of raw batches -> impact detector -> closed impacts.

No sockets, no clock: the receive time ``now`` (service clock, s) comes with each call. Who the
probe is is decided before (onboard.service.identity): :meth:`SampleStream.on_batch` and
:meth:`SampleStream.on_imu` take the probe's own messages. The first kind of sample message seen
(batches or HIGHRES_IMU) is the source unless one is configured; the other kind is then dropped
and counted. A board with several ranges (``ranges``: sensor id -> full scale) sends one batch
stream per range; each has its own ingest, and onboard.service.ranges stitches them into the one
stream the detector reads.
"""

from __future__ import annotations

import logging
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from onboard.detect import ImpactDetector
from onboard.errors import LinkError
from onboard.impact import Impact
from onboard.link.codec import BatchFields
from onboard.link.dialect import soilprobe as dialect
from onboard.link.imu import HighresImuAssembler
from onboard.link.messages import msg_to_batch
from onboard.samples import SampleBatch, batches_to_arrays, new_batch
from onboard.service.ingest import Ingest, IngestConfig
from onboard.service.params import Settings
from onboard.service.ranges import RangeMerger, RangeSnapshot

#: Raw batches kept for recordings (at 20 kHz, 115 per batch: about 23 s; bounded whatever comes).
RING_BATCHES = 4096
#: Batches of each further range held per would-be probe while the identity is learned (the
#: identity's 10 batches in a row, with room for reordering).
_HELD_RANGE_BATCHES = 64
#: An impact at rest, its rest held (DetectorConfig.rest_hold_s), is closed when no samples have
#: come for this long (service clock, s): a replay or a board that stops streaming at rest.
HOLD_SILENCE_S = 0.25
_TIME_RESYNC = int(dialect.SOILPROBE_BATCH_FLAGS_TIME_RESYNC)


@dataclass(frozen=True, slots=True)
class ClosedImpact:
    """An impact the detector closed, the raw batches covering its window, ``since_s``: when
    (service clock) it began to be collected, and for a board of several ranges what the merger
    kept (the impact is stitched again from it, cross-calibrated)."""

    impact: Impact
    batches: tuple[SampleBatch, ...]
    since_s: float
    ranges: RangeSnapshot | None = None


class SampleStream:
    """Feed it the probe's sample messages; it returns the impacts they close."""

    def __init__(self, settings: Settings, ingest: IngestConfig, source: str = "auto",
                 sensor_id: int = 0, ranges: tuple[tuple[int, float], ...] = ()) -> None:  # fmt: skip
        self.settings = settings
        self.merger = RangeMerger(ranges) if ranges else None
        # with several ranges the most sensitive one stands for the board (identity, figures)
        self.sensor_id = self.merger.sensor_ids[0] if self.merger is not None else sensor_id
        self.ingest = Ingest(ingest)
        self._range_ingests = self._new_range_ingests()
        self._held_ranges: dict[tuple[int, int], deque[tuple[SampleBatch, bool]]] = {}
        self.imu = HighresImuAssembler(settings.imu)
        self.detector = ImpactDetector(settings.detector)
        self.ring: deque[SampleBatch] = deque(maxlen=RING_BATCHES)
        self.dropped: dict[str, int] = {}
        self.notes: list[tuple[int, str]] = []  # (logging level, line) for the core to log
        self._source_cfg: str | None = None if source == "auto" else source
        self.source = self._source_cfg
        self._since: float | None = None
        self._detector_stale = False
        self._pending: list[SampleBatch] = []  # released by ingest, not yet fed to the detector
        self._last_t = -np.inf
        self._fed_at = -np.inf  # service clock (s) of the last samples fed to the detector
        self._next_impact_id = 1

    @property
    def collecting(self) -> bool:
        return self.detector.collecting

    def on_batch(self, msg: Any, now: float) -> None:
        """A SOILPROBE_SAMPLE_BATCH from the probe (other sensors' and invalid ones are dropped
        and counted). Its samples reach the detector at the next :meth:`poll`, with every batch
        of the loop iteration at once."""
        # the checks inline first: this runs for every frame
        if self.source != "batch" and not self._take("batch"):
            return
        ingest = self.ingest if msg.sensor_id == self.sensor_id else self._range_ingests.get(msg.sensor_id)
        if ingest is None:
            self._drop("other_sensor")
            return
        try:
            batch = msg_to_batch(msg, now, msg._header.srcSystem)
        except LinkError:
            self._drop("invalid_batch")
            return
        self._pending += ingest.push(batch, resync=bool(msg.flags & _TIME_RESYNC))

    def on_frame(self, f: BatchFields, now: float) -> None:
        """:meth:`on_batch` for a batch frame read in bulk (MavCodec.decode_batch: valid)."""
        if self.source != "batch" and not self._take("batch"):
            return
        ingest = self.ingest if f[2] == self.sensor_id else self._range_ingests.get(f[2])
        if ingest is None:
            self._drop("other_sensor")
            return
        batch = new_batch(f[4], f[7], f[5], f[6], f[8], now, f[0], f[2])
        self._pending += ingest.push(batch, resync=bool(f[3] & _TIME_RESYNC))

    def on_frames(self, fs: list[BatchFields], now: float) -> None:
        """:meth:`on_frame` of each frame in turn: the first range's frames without TIME_RESYNC
        (all of them, as a rule) go to its ingest together."""
        if self.source != "batch":
            for f in fs:
                self.on_frame(f, now)
            return
        sensor = self.sensor_id
        run: list[SampleBatch] = []
        for f in fs:
            if f[2] == sensor and not f[3] & _TIME_RESYNC:
                run.append(new_batch(f[4], f[7], f[5], f[6], f[8], now, f[0], sensor))
                continue
            if run:
                self._pending += self.ingest.push_many(run)
                run = []
            self.on_frame(f, now)
        if run:
            self._pending += self.ingest.push_many(run)

    def check_batch(self, msg: Any, now: float) -> tuple[SampleBatch, bool] | None:
        """A SOILPROBE_SAMPLE_BATCH from a sender that is not (yet) the probe: the batch and its
        TIME_RESYNC flag if it is valid and plausible, else None (dropped and counted by reason,
        as the probe's own would be)."""
        if self.source == "highres_imu":
            self._drop("not_highres_imu")
            return None
        other_range = msg.sensor_id in self._range_ingests
        if msg.sensor_id != self.sensor_id and not other_range:
            self._drop("other_sensor")
            return None
        try:
            batch = msg_to_batch(msg, now, msg._header.srcSystem)
        except LinkError:
            self._drop("invalid_batch")
            return None
        checked = self._plausible(batch, bool(msg.flags & _TIME_RESYNC))
        if other_range:  # the identity follows the first range; the others wait with it
            if checked is not None:
                self._hold((msg._header.srcSystem, msg._header.srcComponent), checked)
            return None
        return checked

    def check_frame(self, f: BatchFields, now: float) -> tuple[SampleBatch, bool] | None:
        """:meth:`check_batch` for a batch frame read in bulk."""
        if self.source == "highres_imu":
            self._drop("not_highres_imu")
            return None
        other_range = f[2] in self._range_ingests
        if f[2] != self.sensor_id and not other_range:
            self._drop("other_sensor")
            return None
        batch = new_batch(f[4], f[7], f[5], f[6], f[8], now, f[0], f[2])
        checked = self._plausible(batch, bool(f[3] & _TIME_RESYNC))
        if other_range:
            if checked is not None:
                self._hold((f[0], f[1]), checked)
            return None
        return checked

    def _hold(self, sender: tuple[int, int], checked: tuple[SampleBatch, bool]) -> None:
        """A further range's batch from a sender not yet confirmed as the probe: kept (at most 64
        per sender, 4 senders) until :meth:`release_ranges`, or dropped as ``unconfirmed``."""
        held = self._held_ranges.setdefault(sender, deque())
        if len(held) >= _HELD_RANGE_BATCHES:
            held.popleft()
            self._drop("unconfirmed")
        held.append(checked)
        if len(self._held_ranges) > 4:  # many would-be probes: forget the oldest
            first = next(iter(self._held_ranges))
            self.drop("unconfirmed", len(self._held_ranges.pop(first)))

    def release_ranges(self, sender: tuple[int, int]) -> None:
        """``sender`` is now the probe: its further ranges' held batches go to their ingests."""
        for other, held in list(self._held_ranges.items()):
            if other != sender:
                self.drop("unconfirmed", len(held))
        held = self._held_ranges.pop(sender, deque())
        self._held_ranges.clear()
        for b, resync in held:
            self._pending += self._range_ingests[b.sensor_id].push(b, resync=resync)

    def _plausible(self, batch: SampleBatch, resync: bool) -> tuple[SampleBatch, bool] | None:
        reason = self.ingest.config.implausible(batch.rate_hz, batch.scale_mps2)
        if reason:
            self.ingest.stats.dropped[reason] += 1
            return None
        return batch, resync

    def push(self, batches: tuple[tuple[SampleBatch, bool], ...] | list[tuple[SampleBatch, bool]]) -> None:
        """Batches checked by :meth:`check_batch` whose sender is now the probe, oldest first."""
        if batches and not self._take("batch"):
            return
        for b, resync in batches:
            self._pending += self.ingest.push(b, resync=resync)

    def on_imu(self, msg: Any, now: float) -> None:
        """A HIGHRES_IMU from the probe (one sample of the configured axis and instance)."""
        if not self._take("highres_imu"):
            return
        for b in self.imu.push(msg, now):
            self._pending += self.ingest.push(b)

    def restart(self) -> None:
        """A new probe: a fresh ingest and HIGHRES_IMU assembler (what is pending still goes to
        the detector; its own restart follows from the new stream's time)."""
        self.ingest = Ingest(self.ingest.config, self.ingest.stats)
        self._range_ingests = self._new_range_ingests()
        self._held_ranges.clear()
        if self.merger is not None:
            self.merger.restart()
        self.imu = HighresImuAssembler(self.settings.imu)
        if self._source_cfg is None:
            self.source = None

    def drop(self, reason: str, n: int = 1) -> None:
        """Count ``n`` sample messages dropped for ``reason`` (e.g. by the probe identity)."""
        self.dropped[reason] = self.dropped.get(reason, 0) + n

    def poll(self, now: float) -> list[ClosedImpact]:
        """Feed the detector with the batches released since the last poll (those behind a gap
        held too long included); returns the impacts they closed, and the one at rest whose
        stream has gone silent (HOLD_SILENCE_S): the rest held after the stop needs no more."""
        released, self._pending = self._pending + self.ingest.poll(now), []
        for ingest in self._range_ingests.values():
            released += ingest.poll(now)
        out = self.feed(released, now)
        if not out and self.detector.holding and now - self._fed_at >= HOLD_SILENCE_S:
            out = self._close_held(now)
        return out

    def _new_range_ingests(self) -> dict[int, Ingest]:
        """An ingest for every range but the first (``self.ingest``), sharing its counters."""
        if self.merger is None:
            return {}
        return {s: Ingest(self.ingest.config, self.ingest.stats) for s in self.merger.sensor_ids
                if s != self.sensor_id}  # fmt: skip

    def _merged(self, batches: list[SampleBatch]) -> tuple[np.ndarray, np.ndarray]:
        """Several ranges' batches -> the stitched samples now ready (time s, m/s^2)."""
        assert self.merger is not None
        run: list[SampleBatch] = []
        for b in batches:  # consecutive batches of one range go in together
            if run and b.sensor_id != run[0].sensor_id:
                self.merger.push(run[0].sensor_id, run)
                run = []
            run.append(b)
        if run:
            self.merger.push(run[0].sensor_id, run)
        out = self.merger.pop()
        for reason, n in self.merger.dropped.items():  # samples (not frames) it could not place
            if n:
                self.dropped[f"range_{reason}_samples"] = n
        return out

    def apply(self, settings: Settings) -> None:
        """New parameters; the detector takes them once no impact is open."""
        self.settings = settings
        self.imu.config = settings.imu
        if self.detector.collecting:
            self._detector_stale = True  # never change the trigger under an open impact
        else:
            self.detector.config = settings.detector

    def _take(self, source: str) -> bool:
        if self.source == source:
            return True
        if self.source is None:
            self.source = source
            self.notes.append((logging.INFO, f"sample source: {source}"))
        if self.source != source:
            self._drop(f"not_{self.source}")
            return False
        return True

    def _drop(self, reason: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1

    def feed(self, batches: list[SampleBatch], now: float) -> list[ClosedImpact]:
        """Released batches -> the ring and the detector; returns the impacts they closed."""
        if not batches:
            return []
        self.ring.extend(batches)
        t, a = batches_to_arrays(batches) if self.merger is None else self._merged(batches)
        if t.size == 0:  # ranges: waiting for another range's samples of the same time
            return []
        out: list[ClosedImpact] = []
        if t[0] <= self._last_t:  # the stream restarted its clock: a fresh detector
            self.notes.append((logging.WARNING, f"sample time went back {self._last_t - t[0]:.3f} s: "
                                                "restarting detection"))  # fmt: skip
            if self.detector.holding:  # an impact at rest is whole: it is reported
                out += self._close_held(now)
            self.detector = ImpactDetector(self.settings.detector, self._next_impact_id)
            self._since = None
        self._last_t = float(t[-1])
        self._fed_at = now
        since = self._since if self._since is not None else now
        for imp in self.detector.push(t, a):
            out += self._closed(imp, since)
            since = now  # a second impact in one block started after the first closed
        if not self.detector.collecting:
            self._since = None
        elif out or self._since is None:
            self._since = since
        if self._detector_stale and not self.detector.collecting:
            self.detector.config = self.settings.detector
            self._detector_stale = False
        return out

    def _close_held(self, now: float) -> list[ClosedImpact]:
        """The impact held at rest, closed now (its rest is whole): collected since ``_since``."""
        out = self._closed(self.detector.flush(), self._since if self._since is not None else now)
        self._since = None
        return out

    def _closed(self, imp: Impact | None, since: float) -> list[ClosedImpact]:
        """A closed impact (none: []) with the batches covering it, collected since ``since``."""
        if imp is None:
            return []
        self._next_impact_id = imp.impact_id + 1
        ranges = self.merger.snapshot() if self.merger is not None else None
        return [ClosedImpact(imp, self._covering(imp), since, ranges)]

    def _covering(self, imp: Impact) -> tuple[SampleBatch, ...]:
        t0, t1 = float(imp.t_s[0]), float(imp.t_s[-1])
        return tuple(b for b in self.ring if b.t_first_us * 1e-6 <= t1
                     and b.t_first_us * 1e-6 + b.counts.size / b.rate_hz >= t0)  # fmt: skip
