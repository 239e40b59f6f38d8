"""The onboard service's main loop: ingest -> buffer -> impact detection -> worker (analysis,
recording) -> soil report to the ground; heartbeat, figures, parameters and commands.

One thread does all the I/O with an injected clock. Each :meth:`ServiceLoop.step` polls both links,
decodes and dispatches what came, feeds the released samples to the detector, hands closed impacts
to the worker and sends the reports of finished ones. Analysis and recording run on the worker
thread only, so no sample is lost while an inversion runs. :meth:`_guarded` is the one place
that logs an error and carries on.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from functools import partial
from typing import Any

from onboard.analysis.pipeline import AnalysisConfig
from onboard.errors import SoilprobeError
from onboard.link.control import COMPID_BOARD, heartbeat_msg, is_for_me
from onboard.link.dialect import soilprobe as dialect
from onboard.link.messages import report_summary, report_to_msgs, statustext_msgs
from onboard.link.transport import Addr
from onboard.recorder import Recorder
from onboard.service import commands
from onboard.service.config import ServiceConfig
from onboard.service.links import Links
from onboard.service.logcapture import LogCapture
from onboard.service.params import ParamTable
from onboard.service.status import RateLimiter, ServiceStats, system_status
from onboard.service.stream import ClosedImpact, SampleStream
from onboard.service.worker import Job, JobResult, Worker

log = logging.getLogger(__name__)

#: The interpreter's GIL switch interval the service runs with (``onboard run`` sets it): the
#: analysis thread computes for whole milliseconds, and the loop waiting for the GIL (to take
#: samples, to send a report) waits at most one interval.
GIL_SWITCH_INTERVAL_S = 0.001
_BUSY_WAIT_S = 0.0005  # the idle wait while the worker has a job (its result is polled for)
_MAX_DRAIN = 512  # datagrams read from one link per step before looking at the other
_SEV = {"info": int(dialect.MAV_SEVERITY_INFO), "warning": int(dialect.MAV_SEVERITY_WARNING),
        "error": int(dialect.MAV_SEVERITY_ERROR)}  # fmt: skip
_REFUSED_TEXT_PERIOD_S = 5.0
_BATCH_MSG = dialect.MAVLink_soilprobe_sample_batch_message
_CODEC_DROPS = ("bad_prefix", "bad_crc", "bad_length", "bad_flags", "bad_payload", "bad_signature",
                "unsigned", "truncated", "bad_other")  # fmt: skip
DIALECT_VERSION = (f"soilprobe crc {dialect.MAVLink_soilprobe_sample_batch_message.crc_extra}/"
                   f"{dialect.MAVLink_soilprobe_soil_report_message.crc_extra}")


class ServiceLoop:
    """The service over ``links``; ``recorder`` None: no recordings. ``clock`` (s, monotonic) is
    the only time source; ``capture`` supplies each recording's log lines."""

    def __init__(self, cfg: ServiceConfig, links: Links, recorder: Recorder | None,
                 clock: Callable[[], float] = time.monotonic,
                 capture: LogCapture | None = None) -> None:  # fmt: skip
        self.cfg = cfg
        self.links = links
        self.clock = clock
        self.recorder = recorder
        self.capture = capture if capture is not None else LogCapture(clock)
        self.params = ParamTable(cfg.settings)
        self.stream = SampleStream(self.params.settings, cfg.ingest, cfg.source, cfg.sensor_id)
        self.stats = ServiceStats()
        self.worker = Worker(recorder, self.capture.lines_since, cfg.worker_queue)
        self.last_report: Any | None = None
        self.recording_failed = False
        self._t_start = clock()
        self._last_probe_s: float | None = None
        self._next_heartbeat = self._t_start
        self._next_figures = self._t_start + 1.0
        self._samples_at_figures = 0
        self._refused_seen = 0
        self._refused_text = RateLimiter(_REFUSED_TEXT_PERIOD_S)
        self._texts: list[tuple[str, str]] = []  # (severity, text) waiting for the first heartbeat

    # -- life cycle ------------------------------------------------------------------------------

    def start(self) -> None:
        """Salvage recordings a crash cut short; say so on the link after the first heartbeat."""
        if self.recorder is not None:
            for line in self.recorder.recover():
                self._texts.append(("warning", f"recover: {line}"))

    def run(self, stop: Callable[[], bool], idle_wait_s: float = 0.002) -> None:
        """Step until ``stop()``, ``duration_s`` or ``exit_after_impacts`` reports."""
        cfg = self.cfg
        while not stop():
            if cfg.duration_s is not None and self.clock() - self._t_start >= cfg.duration_s:
                break
            if cfg.exit_after_impacts is not None and self.stats.reports_sent >= cfg.exit_after_impacts:
                break
            # while an analysis runs its report is waited for: wake often enough to send it at once
            self.step(min(idle_wait_s, _BUSY_WAIT_S) if self.worker.busy else idle_wait_s)

    def shutdown(self, timeout_s: float = 10.0) -> None:
        """Stop accepting, let the worker finish (at most ``timeout_s``), send what it finished
        and a last heartbeat (MAV_STATE_POWEROFF)."""
        if not self.worker.stop(timeout_s):
            log.warning("analysis worker still busy after %.1f s; its impact is not reported", timeout_s)
        self._guarded("results", self._handle_results)
        self._guarded("heartbeat", lambda: self.links.to_gcs(
            [heartbeat_msg(self.links.gcs_codec, state=int(dialect.MAV_STATE_POWEROFF))]))
        log.info("dropped by reason: %s; refused %d unsigned or badly signed frames",
                 self.drop_summary(), self.stats.refused_unsigned)

    def drop_summary(self) -> str:
        """``reason=count`` for every probe frame or batch dropped so far ("none" if none)."""
        st, pc = self.current_stats(), self.links.probe_codec.stats
        bad = {k: pc[k] for k in _CODEC_DROPS if pc[k]}
        return ", ".join(f"{k}={n}" for k, n in {**bad, **st.dropped_by_reason}.items()) or "none"

    # -- one iteration ---------------------------------------------------------------------------

    def step(self, idle_wait_s: float = 0.0) -> None:
        """Poll the links (waiting up to ``idle_wait_s`` if nothing came), dispatch, detect, send."""
        got = self._drain(self.links.probe, probe=True)
        if not self.links.shared:
            got += self._drain(self.links.gcs_transport, probe=False)
        if got == 0 and idle_wait_s > 0:
            item = self.links.probe.recv(idle_wait_s)
            if item is not None:
                self._dispatch(item[0], item[1], probe=True)
        now = self.clock()
        self._submit(self.stream.poll(now), now)
        self._guarded("results", self._handle_results)
        self._periodic(now)
        self.stats.iterations += 1

    def _drain(self, transport: Any, probe: bool) -> int:
        if probe and not self.links.shared:
            return self._drain_probe(transport)
        recv, dispatch = transport.recv, self._dispatch
        n = 0
        while n < _MAX_DRAIN:
            item = recv(0.0)
            if item is None:
                break
            dispatch(item[0], item[1], probe)
            n += 1
        return n

    def _drain_probe(self, transport: Any) -> int:
        """_dispatch for a probe link of its own, with what it looks up hoisted out of the loop:
        tens of thousands of sample batches a second come this way. One receive time (service
        clock) stands for the whole drain."""
        recv, decode, on_batch = transport.recv, self.links.probe_codec.decode, self.stream.on_batch
        now = self.clock()
        n = 0
        board: Addr | None = None
        while n < _MAX_DRAIN:
            item = recv(0.0)
            if item is None:
                break
            n += 1
            data, addr = item
            try:
                for msg in decode(data):
                    self._last_probe_s = now
                    if type(msg) is _BATCH_MSG:
                        board = addr
                        on_batch(msg, now)
                    else:
                        self._on_probe(msg, addr, now)
            except Exception as exc:  # logged and counted in _failed, as in _dispatch
                self._failed(f"datagram from {addr[0]}:{addr[1]}", exc)
        self.stats.datagrams_probe += n
        if board is not None:
            self.links.board_addr = board
        return n

    def _guarded(self, what: str, fn: Callable[[], None]) -> None:
        """Run ``fn``; an error is logged with its context and counted, and the loop goes on."""
        try:
            fn()
        except Exception as exc:  # the one place that logs and carries on
            self._failed(what, exc)

    def _failed(self, what: str, exc: Exception) -> None:
        self.stats.dispatch_errors += 1
        if isinstance(exc, SoilprobeError):
            log.warning("%s: %s", what, exc)
        else:
            log.error("%s failed", what, exc_info=exc)

    def _dispatch(self, data: bytes, addr: Addr, probe: bool) -> None:
        # Inline rather than through _guarded: this runs once per datagram.
        try:
            if probe:
                self.stats.datagrams_probe += 1
                codec = self.links.probe_codec
            else:
                self.stats.datagrams_gcs += 1
                codec = self.links.gcs_codec
            msgs = codec.decode(data)
            if msgs:
                now = self.clock()
                shared = self.links.shared
                for msg in msgs:
                    if probe and (not shared or self._is_probe_msg(msg)):
                        self._on_probe(msg, addr, now)
                    else:
                        self._on_gcs(msg, addr, now)
            if not probe or self.links.shared:
                self._count_refused()
        except Exception as exc:  # logged and counted in _failed
            self._failed(f"datagram from {addr[0]}:{addr[1]}", exc)

    @staticmethod
    def _is_probe_msg(msg: Any) -> bool:
        return msg.get_srcComponent() == COMPID_BOARD or msg.get_type() in (
            "SOILPROBE_SAMPLE_BATCH", "HIGHRES_IMU")

    # -- the probe link --------------------------------------------------------------------------

    def _on_probe(self, msg: Any, addr: Addr, now: float) -> None:
        self._last_probe_s = now
        if type(msg) is _BATCH_MSG:  # the hot path: tens of thousands a second
            self.links.board_addr = addr
            self.stream.on_batch(msg, now)
            return
        kind = msg.get_type()
        if msg.get_srcComponent() == COMPID_BOARD:
            self.links.board_addr = addr
        if kind == "HIGHRES_IMU":
            self.stats.highres_imu += 1
            self.stream.on_imu(msg, now)
        elif kind == "COMMAND_ACK" and not self.links.shared:
            self.links.forward_to_gcs(msg)
            self.stats.acks_forwarded += 1

    def _submit(self, closed: list[ClosedImpact], now: float) -> None:
        for c in closed:
            imp = c.impact
            self.stats.impacts += 1
            s = self.params.settings
            job = Job(imp, c.batches, AnalysisConfig(s.probe, s.gravity_mps2, s.rho0_kgm3),
                      self.params.as_dict(), self._metadata(), c.since_s, now)  # fmt: skip
            log.info("impact %d closed: %d samples, %.3f s, %d missing", imp.impact_id, imp.t_s.size,
                     float(imp.t_s[-1] - imp.t_s[0]), imp.missing_samples)  # fmt: skip
            if not self.worker.submit(job):
                self.stats.impacts_dropped += 1
                text = f"impact {imp.impact_id} not analysed: analysis queue full"
                log.warning("%s", text)
                self._text("error", text)

    def _metadata(self) -> dict[str, str]:
        return {"model_reading": "paper", "dialect_version": DIALECT_VERSION,
                "service": f"sys {self.cfg.system_id} comp {self.cfg.component_id}"}  # fmt: skip

    # -- results ---------------------------------------------------------------------------------

    def _handle_results(self) -> None:
        for res in self.worker.results():
            self._guarded(f"impact {res.job.impact.impact_id}", partial(self._on_result, res))

    def _on_result(self, res: JobResult) -> None:
        imp_id = res.job.impact.impact_id
        if res.recorded:  # the report went out with the first result of this job
            self._on_recorded(res)
            return
        if res.analysis is None:
            self.stats.dispatch_errors += 1
            err = res.error
            log.error("impact %d: analysis failed: %s: %s", imp_id, type(err).__name__, err,
                      exc_info=(type(err), err, err.__traceback__) if err is not None else None)
            self._text("error", f"impact {imp_id}: analysis failed ({type(err).__name__})")
            return
        report = res.analysis.report
        msgs = report_to_msgs(self.links.gcs_codec, report)
        self.links.to_gcs(msgs)
        self.last_report = msgs[0]
        self.stats.reports_sent += 1
        latency = self.clock() - res.job.closed_s
        self.stats.last_report_latency_s = latency
        self.stats.max_report_latency_s = max(self.stats.max_report_latency_s, latency)
        log.info("report %s (%.0f ms after the impact closed)", report_summary(report), latency * 1e3)

    def _on_recorded(self, res: JobResult) -> None:
        if res.recording_error:
            self.stats.recording_failures += 1
            self.recording_failed = True
            log.error("recording failed: %s", res.recording_error)
            self._text("error", f"recording failed: {res.recording_error}")
        elif res.recording is not None:
            self.stats.recordings += 1
            self.recording_failed = False

    # -- the GCS link ----------------------------------------------------------------------------

    def _on_gcs(self, msg: Any, addr: Addr, now: float) -> None:
        kind = msg.get_type()
        sysid, compid, codec = self.cfg.system_id, self.cfg.component_id, self.links.gcs_codec
        if kind == "PARAM_REQUEST_LIST" and is_for_me(msg, sysid, compid):
            self.links.reply(commands.param_list(codec, self.params), addr)
        elif kind == "PARAM_REQUEST_READ" and is_for_me(msg, sysid, compid):
            self.links.reply(commands.param_read(codec, self.params, msg), addr)
        elif kind == "PARAM_SET" and is_for_me(msg, sysid, compid):
            self._param_set(msg, addr)
        elif kind == "COMMAND_LONG":
            self._command(msg, addr)
        elif kind == "COMMAND_INT" and int(msg.target_component) == compid and is_for_me(msg, sysid, compid):
            self.stats.commands += 1
            self.links.reply([codec.mav.command_ack_encode(
                int(msg.command), int(dialect.MAV_RESULT_UNSUPPORTED), 0, 0,
                msg.get_srcSystem(), msg.get_srcComponent())], addr)  # fmt: skip

    def _param_set(self, msg: Any, addr: Addr) -> None:
        out, result = commands.param_set(self.links.gcs_codec, self.params, msg)
        self.links.reply(out, addr)
        if result.accepted:
            self.stats.param_sets += 1
            log.info("param %s = %g", result.name, result.value)
            self.stream.apply(self.params.settings)
            if addr not in self.links.gcs:  # the other ground stations see the change too
                self.links.to_gcs(out[:1])
        else:
            self.stats.param_refused += 1
            log.warning("param set refused: %s", result.error)

    def _command(self, msg: Any, addr: Addr) -> None:
        sysid, compid = self.cfg.system_id, self.cfg.component_id
        target = int(msg.target_component)
        if int(msg.target_system) not in (0, sysid):
            return
        if target in (COMPID_BOARD, 0) and not self.links.shared:
            if self.links.forward_to_board(msg, addr):
                self.stats.commands_forwarded += 1
            elif target == COMPID_BOARD:
                self._text("warning", "command for the probe board: no board heard yet")
        if target not in (compid, 0):
            return
        reply = commands.command_reply(self.links.gcs_codec, msg, lambda: self.last_report,
                                       self._status())  # fmt: skip
        if target == 0 and reply.result == int(dialect.MAV_RESULT_UNSUPPORTED):
            return  # a broadcast command we do not know is someone else's to answer
        self.stats.commands += 1
        self.links.reply(reply.msgs, addr)

    def _count_refused(self) -> None:
        st = self.links.gcs_codec.stats
        refused = st["unsigned"] + st["bad_signature"]
        if refused > self._refused_seen:
            self.stats.refused_unsigned += refused - self._refused_seen
            self._refused_seen = refused
            if self._refused_text.allow(self.clock()):
                text = f"refused {self.stats.refused_unsigned} unsigned or badly signed frames"
                log.warning("%s", text)
                self._text("warning", text)

    # -- periodic --------------------------------------------------------------------------------

    def _status(self) -> int:
        now = self.clock()
        heard = self._last_probe_s is not None
        return system_status(
            probe_heard=heard, since_probe_s=now - self._last_probe_s if heard else 0.0,  # type: ignore[operator]
            since_start_s=now - self._t_start, silent_s=self.cfg.probe_silent_s,
            recording_failed=self.recording_failed,
            busy=self.stream.collecting or self.worker.busy)  # fmt: skip

    def _periodic(self, now: float) -> None:
        links = self.links
        if now >= self._next_heartbeat:
            hb = heartbeat_msg(links.gcs_codec, state=self._status())
            self._guarded("heartbeat", lambda: links.to_gcs([hb]))
            if not links.shared:  # routers and the board learn of us too
                self._guarded("heartbeat", lambda: self._to_board([hb]))
            self.stats.heartbeats += 1
            self._next_heartbeat = max(self._next_heartbeat + self.cfg.heartbeat_period_s, now)
            texts, self._texts = self._texts, []
            for sev, text in texts:
                self._guarded("statustext", partial(self._text, sev, text))
        if now >= self._next_figures:
            self._guarded("figures", lambda: self._figures(now))

    def _to_board(self, msgs: list[Any]) -> None:
        self.links.to_board(msgs)

    def current_stats(self) -> ServiceStats:
        """The counters, brought up to date with the ingest's and the probe codec's."""
        ist, st = self.stream.ingest.stats, self.stats
        pc = self.links.probe_codec.stats
        bad = sum(pc[k] for k in _CODEC_DROPS if k != "unsigned")
        if not self.links.shared:  # shared: unsigned frames are the GCS side's refusals
            bad += pc["unsigned"]
        st.batches, st.samples, st.samples_lost = ist.batches, ist.samples, ist.samples_lost
        sd = self.stream.dropped
        st.frames_dropped = bad + ist.dropped_total + sd.get("invalid_batch", 0) + sd.get("other_system", 0)
        st.dropped_by_reason = {k: n for k, n in {**ist.dropped, **self.stream.dropped}.items() if n}
        return st

    def _figures(self, now: float) -> None:
        st = self.current_stats()
        ist = self.stream.ingest.stats
        dt = now - (self._next_figures - 1.0)
        rate = round((ist.samples - self._samples_at_figures) / max(dt, 1e-3))
        self._samples_at_figures = ist.samples
        self._next_figures = max(self._next_figures + 1.0, now)
        t_ms = round((now - self._t_start) * 1e3) % 2**32
        mav = self.links.gcs_codec.mav
        self.links.to_gcs([mav.named_value_int_encode(t_ms, b"SMP_RATE", min(rate, 2**31 - 1)),
                           mav.named_value_int_encode(t_ms, b"SMP_LOST", min(st.samples_lost, 2**31 - 1)),
                           mav.named_value_int_encode(t_ms, b"FRM_DROP", min(st.frames_dropped, 2**31 - 1))])

    def _text(self, severity: str, text: str) -> None:
        """A STATUSTEXT now, or after the first heartbeat if none has gone out yet."""
        if self.stats.heartbeats == 0:
            self._texts.append((severity, text))
        else:
            self.links.to_gcs(statustext_msgs(self.links.gcs_codec, text, _SEV[severity]))
