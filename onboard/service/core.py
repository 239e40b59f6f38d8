"""The onboard service as a protocol engine without I/O (in the manner of h11).

Events in, as method calls, each with its time (service clock, s):

* :meth:`ServiceCore.probe_datagrams` / :meth:`ServiceCore.gcs_datagrams`: datagrams received on
  a link, with their senders;
* :meth:`ServiceCore.tick`: time passed (held batches are released, heartbeat and figures fall due);
* :meth:`ServiceCore.job_finished` / :meth:`ServiceCore.job_refused`: what the analysis worker did
  with a job;
* :meth:`ServiceCore.started` / :meth:`ServiceCore.stopping`: the service's life cycle.

Actions out (onboard.service.actions), collected by :meth:`ServiceCore.actions`: frames to send
and where, analysis jobs, log lines. No sockets, threads or clocks here: the codecs turn bytes
into messages and back, and the signing timestamp's wall clock is injected. The core decides the
ingest routing, the probe identity, parameters, commands, the signing policy, status and
figures; its parts: onboard.service.probe_link (the probe link's datagrams, the hot path),
.requests (the ground station's requests), .jobs (analysis jobs and their results), .signing
(the codecs' signing policy), .identity (who the probe is).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any

from onboard.errors import SoilprobeError
from onboard.link.control import heartbeat_msg
from onboard.link.dialect import soilprobe as dialect
from onboard.link.messages import statustext_msgs
from onboard.link.transport import Addr
from onboard.service.actions import Action, Link, Log, Send, StartJob
from onboard.service.config import ServiceConfig
from onboard.service.identity import ProbeIdentity
from onboard.service.jobs import Jobs
from onboard.service.params import ParamTable
from onboard.service.probe_link import ProbeLink
from onboard.service.requests import Requests
from onboard.service.service_params import ServiceParams
from onboard.service.signing import make_codecs
from onboard.service.status import ServiceStats, system_status
from onboard.service.stream import SampleStream
from onboard.service.worker import Job, JobResult

_SEV = {"info": int(dialect.MAV_SEVERITY_INFO), "warning": int(dialect.MAV_SEVERITY_WARNING),
        "error": int(dialect.MAV_SEVERITY_ERROR)}  # fmt: skip
_LEVEL = {"info": logging.INFO, "warning": logging.WARNING, "error": logging.ERROR}
_BATCH_MSG = dialect.MAVLink_soilprobe_sample_batch_message
_CODEC_DROPS = ("bad_prefix", "bad_crc", "bad_length", "bad_flags", "bad_payload", "bad_signature",
                "unsigned", "truncated", "bad_other")  # fmt: skip
#: Stream drop reasons that count in FRM_DROP (besides the codec's and the ingest's).
_STREAM_DROPS = ("invalid_batch", "other_sender", "unconfirmed")


class ServiceCore:
    """The service's decisions for ``cfg``; ``shared``: one socket for both links; ``record``:
    recordings are written; ``t0_s`` the service clock at start."""

    def __init__(self, cfg: ServiceConfig, t0_s: float, *, shared: bool = False, record: bool = True,
                 wall_clock: Callable[[], float] = time.time) -> None:  # fmt: skip
        self.cfg = cfg
        self.shared = shared
        self.record = record
        self.probe_codec, self.gcs_codec = make_codecs(
            cfg.system_id, cfg.component_id, cfg.signing_key, cfg.require_signed_samples, shared,
            wall_clock)  # fmt: skip
        self.params = ServiceParams(ParamTable(cfg.settings), cfg.identity)
        self.identity = ProbeIdentity(cfg.identity)
        self.stream = SampleStream(self.params.settings, cfg.ingest, cfg.source, cfg.sensor_id,
                                   cfg.sensor_ranges)
        self.stats = ServiceStats()
        self.requests = Requests(self)
        self.probe_link = ProbeLink(self)
        self.jobs = Jobs(self)
        self.board_addr: Addr | None = None
        self.last_report: Any | None = None
        self.last_report_frames: list[Any] = []  # the last report and its depth-profile frames
        self.recording_failed = False
        self.jobs_out = 0  # started, last result not yet in
        self._out: list[Action] = []
        self._t_start = t0_s
        self.last_probe_s: float | None = None
        self._next_heartbeat = t0_s
        self._next_figures = t0_s + 1.0
        self._samples_at_figures = 0
        self._texts: list[tuple[str, str]] = []  # (severity, text) waiting for the first heartbeat

    # -- events ----------------------------------------------------------------------------------

    def probe_datagrams(self, items: Sequence[tuple[bytes, Addr]], now: float) -> None:
        """Datagrams received on the probe link (all at ``now``): onboard.service.probe_link."""
        self.probe_link.datagrams(items, now)

    def gcs_datagrams(self, items: Sequence[tuple[bytes, Addr]], now: float) -> None:
        """Datagrams received on the GCS link (a link of its own)."""
        for data, addr in items:
            self.stats.datagrams_gcs += 1
            try:
                for msg in self.gcs_codec.decode(data):
                    self.requests.on_msg(msg, addr, now)
            except Exception as exc:  # logged and counted in failed
                self.failed(f"datagram from {addr[0]}:{addr[1]}", exc)
            self.requests.count_refused(now)

    def tick(self, now: float) -> None:
        """Release what waits behind a gap, start the jobs of closed impacts, send what is due."""
        self._guarded("stream", lambda: self.jobs.submit(self.stream.poll(now), now))
        if self.stream.notes:
            for level, line in self.stream.notes:
                self.log(level, line)
            self.stream.notes.clear()
        if now >= self._next_heartbeat:
            self._guarded("heartbeat", lambda: self._heartbeat(now))
        if now >= self._next_figures:
            self._guarded("figures", lambda: self._figures(now))
        self.stats.iterations += 1

    def job_finished(self, res: JobResult, now: float) -> None:
        """A result of a job (its report, or its recording); ``res.done``: the job is over."""
        if res.done:
            self.jobs_out -= 1
        self._guarded(f"impact {res.job.impact.impact_id}", lambda: self.jobs.on_result(res, now))

    def job_refused(self, job: Job, now: float) -> None:
        """The worker's queue was full: that impact is lost (counted and told)."""
        self.jobs_out -= 1
        self.stats.impacts_dropped += 1
        self.text("error", f"impact {job.impact.impact_id} not analysed: analysis queue full")

    def started(self, recovered: Sequence[str]) -> None:
        """The service starts; ``recovered``: what salvaging the recordings a crash cut short did."""
        for line in recovered:
            self._texts.append(("warning", f"recover: {line}"))

    def stopping(self, now: float) -> None:
        """The service stops: a last heartbeat (MAV_STATE_POWEROFF) and the drop summary."""
        self._guarded("heartbeat", lambda: self.to_gcs(
            [heartbeat_msg(self.gcs_codec, state=int(dialect.MAV_STATE_POWEROFF))]))
        self.log(logging.INFO, f"dropped by reason: {self.drop_summary()}; refused "
                               f"{self.stats.refused_unsigned} unsigned or badly signed frames")

    def actions(self) -> list[Action]:
        """The actions made since the last call, in order."""
        out, self._out = self._out, []
        return out

    # -- what the driver asks --------------------------------------------------------------------

    @property
    def busy(self) -> bool:
        """A job is out (its report may be waited for)."""
        return self.jobs_out > 0

    def should_exit(self, now: float) -> bool:
        """``duration_s`` has passed or ``exit_after_impacts`` reports have been sent."""
        cfg = self.cfg
        if cfg.duration_s is not None and now - self._t_start >= cfg.duration_s:
            return True
        return cfg.exit_after_impacts is not None and self.stats.reports_sent >= cfg.exit_after_impacts

    def status(self, now: float) -> int:
        """The heartbeat's MAV_STATE now (see onboard.service.status)."""
        heard = self.last_probe_s is not None
        return system_status(
            probe_heard=heard, since_probe_s=now - self.last_probe_s if heard else 0.0,  # type: ignore[operator]
            since_start_s=now - self._t_start, silent_s=self.cfg.probe_silent_s,
            recording_failed=self.recording_failed,
            busy=self.stream.collecting or self.busy)  # fmt: skip

    def drop_summary(self) -> str:
        """``reason=count`` for every probe frame or batch dropped so far ("none" if none)."""
        st, pc = self.current_stats(), self.probe_codec.stats
        bad = {k: pc[k] for k in _CODEC_DROPS if pc[k]}
        return ", ".join(f"{k}={n}" for k, n in {**bad, **st.dropped_by_reason}.items()) or "none"

    def current_stats(self) -> ServiceStats:
        """The counters, brought up to date with the ingest's, the probe codec's and the identity's."""
        ist, st = self.stream.ingest.stats, self.stats
        pc = self.probe_codec.stats
        bad = sum(pc[k] for k in _CODEC_DROPS if k != "unsigned")
        if not self.shared:  # shared: unsigned frames are the GCS side's refusals
            bad += pc["unsigned"]
        st.batches, st.samples, st.samples_lost = ist.batches, ist.samples, ist.samples_lost
        sd = self.stream.dropped
        st.frames_dropped = bad + ist.dropped_total + sum(sd.get(k, 0) for k in _STREAM_DROPS)
        st.dropped_by_reason = {k: n for k, n in {**ist.dropped, **sd}.items() if n}
        st.probe = self.identity.probe
        st.probe_candidates = len(self.identity.second_candidates)
        return st

    # -- actions the parts make ------------------------------------------------------------------

    def log(self, level: int, text: str, exc: BaseException | None = None) -> None:
        self._out.append(Log(level, text, exc))

    def to_gcs(self, msgs: list[Any]) -> None:
        """Encode and send to every configured GCS address (none configured: every peer seen)."""
        for msg in msgs:
            self._out.append(Send(Link.GCS, self.gcs_codec.encode(msg), self.cfg.gcs))

    def reply(self, msgs: list[Any], addr: Addr) -> None:
        """Encode and send to the one peer that asked (on the GCS link)."""
        for msg in msgs:
            self._out.append(Send(Link.GCS, self.gcs_codec.encode(msg), (addr,)))

    def to_board(self, msgs: list[Any]) -> bool:
        """Encode and send to the board; False if no board has been heard yet."""
        if self.board_addr is None:
            return False
        for msg in msgs:
            self._out.append(Send(Link.PROBE, self.probe_codec.encode(msg), (self.board_addr,)))
        return True

    def start_job(self, job: Job) -> None:
        self.jobs_out += 1
        self._out.append(StartJob(job))

    def raw(self, link: Link, data: bytes, to: tuple[Addr, ...]) -> None:
        """Send a frame unchanged (forwarding)."""
        self._out.append(Send(link, data, to))

    def text(self, severity: str, text: str) -> None:
        """Log ``text`` and send it as a STATUSTEXT now, or after the first heartbeat if none has
        gone out yet."""
        self.log(_LEVEL[severity], text)
        if self.stats.heartbeats == 0:
            self._texts.append((severity, text))
        else:
            self._statustext(severity, text)

    def restart_stream(self) -> None:
        """The probe changed (a parameter): a fresh ingest; the old probe's address is forgotten."""
        self.stream.restart()
        self.board_addr = None

    # -- periodic --------------------------------------------------------------------------------

    def _heartbeat(self, now: float) -> None:
        hb = heartbeat_msg(self.gcs_codec, state=self.status(now))
        self.to_gcs([hb])
        if not self.shared:  # routers and the board learn of us too
            self.to_board([hb])
        self.stats.heartbeats += 1
        self._next_heartbeat = max(self._next_heartbeat + self.cfg.heartbeat_period_s, now)
        texts, self._texts = self._texts, []
        for sev, text in texts:
            self._guarded("statustext", partial(self._statustext, sev, text))

    def _statustext(self, severity: str, text: str) -> None:
        self.to_gcs(statustext_msgs(self.gcs_codec, text, _SEV[severity]))

    def _figures(self, now: float) -> None:
        st = self.current_stats()
        dt = now - (self._next_figures - 1.0)
        rate = round((st.samples - self._samples_at_figures) / max(dt, 1e-3))
        self._samples_at_figures = st.samples
        self._next_figures = max(self._next_figures + 1.0, now)
        t_ms = round((now - self._t_start) * 1e3) % 2**32
        probe_id = 0 if st.probe is None else st.probe[0] * 256 + st.probe[1]
        mav, cap = self.gcs_codec.mav, 2**31 - 1
        self.to_gcs([mav.named_value_int_encode(t_ms, b"SMP_RATE", min(rate, cap)),
                     mav.named_value_int_encode(t_ms, b"SMP_LOST", min(st.samples_lost, cap)),
                     mav.named_value_int_encode(t_ms, b"FRM_DROP", min(st.frames_dropped, cap)),
                     mav.named_value_int_encode(t_ms, b"PROBE_ID", probe_id),
                     mav.named_value_int_encode(t_ms, b"PROBE_CAND", st.probe_candidates)])  # fmt: skip

    # -- errors ----------------------------------------------------------------------------------

    def _guarded(self, what: str, fn: Callable[[], None]) -> None:
        """Run ``fn``; an error is logged with its context and counted, and the service goes on."""
        try:
            fn()
        except Exception as exc:  # the one place (with the datagram loops) that logs and goes on
            self.failed(what, exc)

    def failed(self, what: str, exc: Exception) -> None:
        """Log an error of ``what`` (a SoilprobeError as a warning) and count it."""
        self.stats.dispatch_errors += 1
        if isinstance(exc, SoilprobeError):
            self.log(logging.WARNING, f"{what}: {exc}")
        else:
            self.log(logging.ERROR, f"{what} failed", exc)
