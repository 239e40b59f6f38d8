"""The onboard service's main loop: a thin driver of the service core (onboard.service.core) over
the transports, the analysis worker and the logger.

One thread does all the I/O with an injected clock. Each :meth:`ServiceLoop.step` reads what
waits on both links and hands it to the core as events, hands it the worker's finished results
and a tick, and carries out the actions it made: frames sent, jobs started, lines logged.
Analysis and recording run on the worker thread only, so no sample is lost while an inversion
runs.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from onboard.analysis.inversion import warm_up
from onboard.link.transport import Addr, Transport
from onboard.recorder import Recorder
from onboard.service.actions import Log, Send, StartJob
from onboard.service.config import ServiceConfig
from onboard.service.core import ServiceCore
from onboard.service.links import Links
from onboard.service.logcapture import LogCapture
from onboard.service.status import ServiceStats
from onboard.service.worker import Worker

log = logging.getLogger(__name__)

#: The interpreter's GIL switch interval the service runs with (``onboard run`` sets it): the
#: analysis thread computes for whole milliseconds, and the loop waiting for the GIL (to take
#: samples, to send a report) waits at most one interval.
GIL_SWITCH_INTERVAL_S = 0.001
_BUSY_WAIT_S = 0.0005  # the idle wait while the worker has a job (its result is polled for)
_MAX_DRAIN = 512  # datagrams read from one link per step before looking at the other


class ServiceLoop:
    """The service over ``links``; ``recorder`` None: no recordings. ``clock`` (s, monotonic) is
    the only time source; ``wall_clock`` (Unix s) only stamps signed frames; ``capture``
    supplies each recording's log lines."""

    def __init__(self, cfg: ServiceConfig, links: Links, recorder: Recorder | None,
                 clock: Callable[[], float] = time.monotonic, capture: LogCapture | None = None,
                 wall_clock: Callable[[], float] = time.time) -> None:  # fmt: skip
        self.cfg = cfg
        self.links = links
        self.clock = clock
        self.recorder = recorder
        self.capture = capture if capture is not None else LogCapture(clock)
        self.core = ServiceCore(cfg, clock(), shared=links.shared, record=recorder is not None,
                                wall_clock=wall_clock)  # fmt: skip
        # the worker loads the inversion's compiled kernels first, while the loop takes samples
        self.worker = Worker(recorder, self.capture.lines_since, cfg.worker_queue, warm_up=warm_up)

    @property
    def stats(self) -> ServiceStats:
        return self.core.stats

    def current_stats(self) -> ServiceStats:
        return self.core.current_stats()

    # -- life cycle ------------------------------------------------------------------------------

    def start(self) -> None:
        """Salvage recordings a crash cut short; the core says so after the first heartbeat."""
        self.core.started(self.recorder.recover() if self.recorder is not None else [])

    def run(self, stop: Callable[[], bool], idle_wait_s: float = 0.002) -> None:
        """Step until ``stop()``, ``duration_s`` or ``exit_after_impacts`` reports."""
        while not stop() and not self.core.should_exit(self.clock()):
            # while an analysis runs its report is waited for: wake often enough to send it at once
            self.step(min(idle_wait_s, _BUSY_WAIT_S) if self.core.busy else idle_wait_s)

    def shutdown(self, timeout_s: float = 10.0) -> None:
        """Stop accepting, let the worker finish (at most ``timeout_s``), send what it finished
        and a last heartbeat (MAV_STATE_POWEROFF)."""
        if not self.worker.stop(timeout_s):
            log.warning("analysis worker still busy after %.1f s; its impact is not reported", timeout_s)
        now = self.clock()
        for res in self.worker.results():
            self.core.job_finished(res, now)
        self.core.stopping(now)
        self._act()

    # -- one iteration ---------------------------------------------------------------------------

    def step(self, idle_wait_s: float = 0.0) -> None:
        """Poll the links (waiting up to ``idle_wait_s`` if nothing came), hand what came, the
        finished results and a tick to the core, carry out its actions."""
        core, links = self.core, self.links
        got = self._drain(links.probe)
        if got:
            core.probe_datagrams(got, self.clock())
        if not links.shared:
            gcs = self._drain(links.gcs_transport)
            if gcs:
                core.gcs_datagrams(gcs, self.clock())
                got += gcs
        if not got and idle_wait_s > 0:
            item = links.probe.recv(idle_wait_s)
            if item is not None:  # with what came right after it: one step for the burst
                core.probe_datagrams([item, *self._drain(links.probe)], self.clock())
        now = self.clock()
        for res in self.worker.results():
            core.job_finished(res, now)
        core.tick(now)
        self._act()

    @staticmethod
    def _drain(transport: Transport) -> list[tuple[bytes, Addr]]:
        return transport.recv_many(_MAX_DRAIN)

    def _act(self) -> None:
        """Carry out the core's actions, in order (a refused job makes more); a failed send is
        counted by its transport."""
        while acts := self.core.actions():
            for act in acts:
                if type(act) is Send:
                    self.links.send(act)
                elif type(act) is StartJob:
                    if not self.worker.submit(act.job):
                        self.core.job_refused(act.job, self.clock())
                elif type(act) is Log:
                    log.log(act.level, "%s", act.text, exc_info=act.exc)
