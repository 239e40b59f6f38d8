"""The analysis worker: impacts in through a bounded queue, analysis + recording on its own thread,
results out through a queue the main loop drains. The I/O thread never analyses nor writes files."""

from __future__ import annotations

import dataclasses
import logging
import queue
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from onboard.analysis.field_impact import FieldSettings, impact_extras, with_field_outputs
from onboard.analysis.pipeline import AnalysisConfig, analyze_impact_stages, model_fit
from onboard.analysis.result import ImpactAnalysis
from onboard.errors import RecordingError
from onboard.impact import Flag, Impact
from onboard.recorder import ImpactRecord, LogLine, Recorder
from onboard.samples import SampleBatch
from onboard.service.ranges import RangeSnapshot, restitch

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Job:
    """One closed impact: its samples, the raw batches covering it, the settings in force, and
    ``since_s`` (service clock) from which its log lines are kept; ``closed_s`` when it closed;
    ``record``: write its recording after the report; ``field``: the settings of the field outputs
    (bearing capacities, s_u, the depth profile) the full report carries; ``ranges``: for a
    board of several ranges, the samples the impact is stitched again from, cross-calibrated
    (onboard.service.ranges.restitch)."""

    impact: Impact
    batches: tuple[SampleBatch, ...]
    analysis: AnalysisConfig
    params: dict[str, float]
    metadata: dict[str, str]
    since_s: float
    closed_s: float
    record: bool = True
    field: FieldSettings = dataclasses.field(default_factory=FieldSettings)
    ranges: RangeSnapshot | None = None  # a board of several ranges: what the merger kept


@dataclass(frozen=True, slots=True)
class JobResult:
    """What came of a Job: the analysis (None only if it crashed: ``error``), the recording's
    path or ``recording_error`` (RecordingError text; "" if fine or not recording).

    A job yields its report (``recorded`` False; ``preliminary`` True if a fuller report of the
    same impact follows), then, if it records, the recording (``recorded`` True). ``done`` marks
    the job's last result."""

    job: Job
    analysis: ImpactAnalysis | None
    recording: Path | None = None
    recording_error: str = ""
    error: BaseException | None = field(default=None, repr=False)
    recorded: bool = False  # False: the report is ready (send it); True: the recording is done
    preliminary: bool = False
    done: bool = False


class Worker:
    """Runs ``analyze_impact`` then ``Recorder.record`` for each submitted Job, one at a time.

    ``lines_since(t_s)`` supplies the log lines recorded with each impact. :meth:`submit` never
    blocks: False if the queue is full (the caller counts the lost impact).
    """

    def __init__(self, recorder: Recorder | None, lines_since: Callable[[float], tuple[LogLine, ...]],
                 queue_len: int = 4, warm_up: Callable[[], None] | None = None) -> None:  # fmt: skip
        self._warm_up = warm_up  # run first on the thread (the analysis's compiled kernels)
        self._recorder = recorder
        self._lines_since = lines_since
        self._jobs: queue.Queue[Job | None] = queue.Queue(maxsize=queue_len)
        self._results: queue.Queue[JobResult] = queue.Queue()
        self._lock = threading.Lock()
        self._outstanding = 0  # submitted, result not yet put
        self._thread = threading.Thread(target=self._run, name="analysis-worker", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        """True while a job is queued or being worked on."""
        with self._lock:
            return self._outstanding > 0

    def submit(self, job: Job) -> bool:
        with self._lock:
            try:
                self._jobs.put_nowait(job)
            except queue.Full:
                return False
            self._outstanding += 1
        return True

    def results(self) -> list[JobResult]:
        """The results finished since the last call (never blocks)."""
        out: list[JobResult] = []
        while True:
            try:
                out.append(self._results.get_nowait())
            except queue.Empty:
                return out

    def stop(self, timeout_s: float) -> bool:
        """Finish the queued jobs (at most ``timeout_s``), then end the thread; True if it ended."""
        try:
            self._jobs.put(None, timeout=timeout_s)
        except queue.Full:
            return False
        self._thread.join(timeout_s)
        return not self._thread.is_alive()

    def _run(self) -> None:
        if self._warm_up is not None:
            try:
                self._warm_up()
            except Exception:  # noqa: BLE001 - the first analysis then compiles what it needs
                log.exception("warming up the analysis failed")
            else:
                log.info("analysis kernels ready")
        while True:
            job = self._jobs.get()
            if job is None:
                return
            try:
                for res in self._work(job):
                    self._results.put(res)
            finally:
                with self._lock:
                    self._outstanding -= 1

    def _work(self, job: Job) -> Iterator[JobResult]:
        """The report first (it is what the ground waits for), then the re-simulated model and the
        recording."""
        cfg = dataclasses.replace(job.analysis, resimulate=False)
        if job.ranges is not None:
            job = _restitched(job)
        analysis = None
        try:
            # a preliminary report (once the class is known) goes out at once, before the full
            # analysis is made (the stage is known by its flag, not by the next one's arrival)
            for stage in analyze_impact_stages(job.impact, cfg):
                if Flag.PRELIMINARY.value in stage.report.flags:
                    yield JobResult(job, stage, preliminary=True)
                else:
                    analysis = stage
        except Exception as exc:  # noqa: BLE001 - handed to the loop, which logs it with context
            yield JobResult(job, None, error=exc, done=True)
            return
        assert analysis is not None
        analysis = _with_field_outputs(job, analysis)
        recorder = self._recorder if job.record else None
        yield JobResult(job, analysis, done=recorder is None)
        if recorder is None:
            return
        if job.analysis.resimulate:
            fit = model_fit(analysis.report, job.analysis, analysis.kinematics)
            analysis = ImpactAnalysis(analysis.report, analysis.kinematics, fit)
        record = ImpactRecord(job.impact, analysis, job.batches, job.params,
                              self._lines_since(job.since_s), job.metadata)  # fmt: skip
        try:
            path = recorder.record(record)
        except RecordingError as exc:
            yield JobResult(job, analysis, recording_error=str(exc), recorded=True, done=True)
            return
        except Exception as exc:  # noqa: BLE001 - the report went out already; the loop logs it
            yield JobResult(job, analysis, recording_error=f"{type(exc).__name__}: {exc}", error=exc,
                            recorded=True, done=True)
            return
        yield JobResult(job, analysis, recording=path, recorded=True, done=True)


def _with_field_outputs(job: Job, analysis: ImpactAnalysis) -> ImpactAnalysis:
    """The full analysis with the field outputs in its report, as ``onboard analyze`` computes them
    (onboard.analysis.field_impact); if they fail, the report goes out without them."""
    cfg = job.analysis
    try:
        extras = impact_extras(job.impact, analysis, cfg.probe, cfg.gravity_mps2, job.field)
        report = with_field_outputs(analysis.report, extras)
    except (ValueError, ArithmeticError) as exc:
        log.warning("impact %d: no field outputs (%s)", job.impact.impact_id, exc)
        return analysis
    return dataclasses.replace(analysis, report=report)


def _restitched(job: Job) -> Job:
    """The job with its impact stitched from cross-calibrated ranges, as ``onboard analyze``
    stitches a file of the same samples (kept as detected if the history no longer holds it)."""
    assert job.ranges is not None
    try:
        got = restitch(job.impact, job.ranges)
    except ValueError as exc:
        log.warning("impact %d: ranges not stitched again (%s)", job.impact.impact_id, exc)
        return job
    if got is None:
        log.warning("impact %d: its samples are no longer all kept: stitched without "
                    "cross-calibration", job.impact.impact_id)
        return job
    impact, cals = got
    log.info("impact %d: ranges cross-calibrated on %d samples: %s", impact.impact_id,
             job.ranges.t_s.size, ", ".join(f"{c.name} bias {c.bias:+.4f} g gain {c.gain:.4f} "
                                            f"({c.fit.value})" for c in cals))  # fmt: skip
    return dataclasses.replace(job, impact=impact)
