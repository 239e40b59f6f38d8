"""The service core's analysis jobs: closed impacts become StartJob actions, and the worker's
results become the soil report's frames to the ground and the recording status (no I/O)."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from onboard.analysis.pipeline import AnalysisConfig
from onboard.impact import Flag
from onboard.link.dialect import soilprobe as dialect
from onboard.link.messages import report_summary, report_to_msgs
from onboard.service.stream import ClosedImpact
from onboard.service.worker import Job, JobResult

_REPORT_FRAMES = (dialect.MAVLink_soilprobe_soil_report_message,
                  dialect.MAVLink_soilprobe_depth_profile_message)

if TYPE_CHECKING:
    from onboard.service.core import ServiceCore

DIALECT_VERSION = (f"soilprobe crc {dialect.MAVLink_soilprobe_sample_batch_message.crc_extra}/"
                   f"{dialect.MAVLink_soilprobe_soil_report_message.crc_extra}/"
                   f"{dialect.MAVLink_soilprobe_depth_profile_message.crc_extra}")


class Jobs:
    """The jobs of ``core``."""

    def __init__(self, core: ServiceCore) -> None:
        self.core = core

    def submit(self, closed: list[ClosedImpact], now: float) -> None:
        """Closed impacts -> StartJob actions, with the settings in force."""
        core = self.core
        for c in closed:
            imp = c.impact
            core.stats.impacts += 1
            s = core.params.settings
            job = Job(imp, c.batches, AnalysisConfig(s.probe, s.gravity_mps2, s.rho0_kgm3,
                                                     medium=core.cfg.medium,
                                                     uncertainty=core.cfg.uncertainty,
                                                     phi_range_deg=core.cfg.phi_range_deg),
                      core.params.as_dict(), self._metadata(), c.since_s, now, core.record,
                      core.cfg.field_settings, c.ranges)  # fmt: skip
            core.log(logging.INFO, f"impact {imp.impact_id} closed: {imp.t_s.size} samples, "
                                   f"{float(imp.t_s[-1] - imp.t_s[0]):.3f} s, "
                                   f"{imp.missing_samples} missing")  # fmt: skip
            core.start_job(job)

    def _metadata(self) -> dict[str, str]:
        core = self.core
        p = core.identity.probe
        meta = {"model_reading": "paper", "dialect_version": DIALECT_VERSION,
                "service": f"sys {core.cfg.system_id} comp {core.cfg.component_id}",
                "probe": f"sys {p[0]} comp {p[1]}" if p else "unknown"}  # fmt: skip
        f = core.cfg.field_settings
        meta["field_settings"] = (
            f"medium {f.medium or 'auto'}, step {f.profile_step_m:g} m, N_kt {f.n_kt:g}, rate law "
            f"{f.rate.law.value} K {f.rate.k:g} v_ref {f.rate.v_ref_mps:g} m/s, unit weight "
            f"{'default' if f.unit_weight_npm3 is None else f'{f.unit_weight_npm3:g} N/m^3'}, "
            f"buoyancy share {f.buoyancy_share:g}")  # fmt: skip
        if core.cfg.sensor_ranges:  # which sensor id is which range (recordings export)
            meta["sensor_ranges"] = ",".join(f"{i}:{g:g}" for i, g in core.cfg.sensor_ranges)
        return meta

    def on_result(self, res: JobResult, now: float) -> None:
        """A job's report goes to the ground (the first of an impact is counted and timed); its
        recording's outcome sets the status."""
        core = self.core
        imp_id = res.job.impact.impact_id
        if res.recorded:  # the report went out with an earlier result of this job
            self._on_recorded(res)
            return
        if res.analysis is None:
            core.stats.dispatch_errors += 1
            err = res.error
            core.log(logging.ERROR, f"impact {imp_id}: analysis failed: {type(err).__name__}: {err}", err)
            core.text("error", f"impact {imp_id}: analysis failed ({type(err).__name__})")
            return
        report = res.analysis.report
        if Flag.NOT_AN_IMPACT.value in report.flags:  # a knock: recorded, but no soil to report
            core.log(logging.INFO, f"event {imp_id} was not an impact (speed "
                                   f"{report.impact_velocity_mps:.2f} m/s): no report")
            return
        msgs = report_to_msgs(core.gcs_codec, report)
        core.to_gcs(msgs)
        first = core.last_report is None or int(core.last_report.impact_id) != imp_id % 2**32
        core.last_report = msgs[0]
        core.last_report_frames = [m for m in msgs if type(m) in _REPORT_FRAMES]
        if not first:  # the full report after a preliminary one: the impact is counted once
            core.log(logging.INFO, f"full report {report_summary(report)}")
            return
        core.stats.reports_sent += 1
        latency = now - res.job.closed_s
        core.stats.last_report_latency_s = latency
        core.stats.max_report_latency_s = max(core.stats.max_report_latency_s, latency)
        core.log(logging.INFO, f"report {report_summary(report)} ({latency * 1e3:.0f} ms after the "
                               f"impact closed)")  # fmt: skip

    def _on_recorded(self, res: JobResult) -> None:
        core = self.core
        if res.recording_error:
            core.stats.recording_failures += 1
            core.recording_failed = True
            core.text("error", f"recording failed: {res.recording_error}")
        elif res.recording is not None:
            core.stats.recordings += 1
            core.recording_failed = False
