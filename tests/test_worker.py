"""The analysis worker hands the preliminary report over as soon as it exists, while the full
analysis is still being made (not together with it)."""

from __future__ import annotations

import threading
import time

import pytest

import onboard.service.worker as worker_mod
from onboard.analysis.config import AnalysisConfig
from onboard.analysis.pipeline import analyze_impact_stages
from onboard.detect import DetectorConfig, detect_impacts
from onboard.impact import Flag
from onboard.physics import Probe, Soil
from onboard.service.worker import Job, Worker
from sim_sitl.synth import synthesize

PROBE = Probe(8.0, 0.051, 30.0, 0.4, 0.3, 0.5)


def test_the_preliminary_report_leaves_before_the_full_analysis(monkeypatch: pytest.MonkeyPatch
                                                                ) -> None:
    tr = synthesize(Soil(1700.0, 0.03, 0.0, 42.0), PROBE, 8.0, seed=5)
    impact = detect_impacts(tr.t_s, tr.accel_mps2, DetectorConfig())[0]
    full_may_finish = threading.Event()

    def held_stages(imp, cfg):  # type: ignore[no-untyped-def]
        """The real stages, the full one held back until the test has seen the first."""
        for stage in analyze_impact_stages(imp, cfg):
            if Flag.PRELIMINARY.value not in stage.report.flags:
                assert full_may_finish.wait(20.0)
            yield stage

    monkeypatch.setattr(worker_mod, "analyze_impact_stages", held_stages)
    w = Worker(None, lambda since: ())
    try:
        assert w.submit(Job(impact, (), AnalysisConfig(PROBE, resimulate=False), {}, {}, 0.0, 0.0,
                            record=False))
        first: list = []
        deadline = time.monotonic() + 30.0
        while not first and time.monotonic() < deadline:
            first = w.results()
            time.sleep(0.01)
        # the preliminary report is out while the full analysis is still held
        assert [r.preliminary for r in first] == [True]
        assert "preliminary" in first[0].analysis.report.flags
        full_may_finish.set()
        rest: list = []
        while not any(r.done for r in rest) and time.monotonic() < deadline:
            rest += w.results()
            time.sleep(0.01)
        assert [r.preliminary for r in rest] == [False]
        assert "preliminary" not in rest[0].analysis.report.flags
    finally:
        full_may_finish.set()
        assert w.stop(10.0)


def test_the_worker_warms_the_kernels_up_before_its_first_job() -> None:
    """The warm-up runs first on the worker's thread (never on the caller's); a failing one is
    logged, and the jobs still run."""
    calls: list[str] = []

    def warm() -> None:
        calls.append(threading.current_thread().name)
        raise RuntimeError("no compiler here")

    tr = synthesize(Soil(1700.0, 0.03, 0.0, 42.0), PROBE, 8.0, seed=5)
    impact = detect_impacts(tr.t_s, tr.accel_mps2, DetectorConfig())[0]
    w = Worker(None, lambda since: (), warm_up=warm)
    try:
        assert w.submit(Job(impact, (), AnalysisConfig(PROBE, resimulate=False), {}, {}, 0.0, 0.0,
                            record=False))
        done: list = []
        deadline = time.monotonic() + 30.0
        while not any(r.done for r in done) and time.monotonic() < deadline:
            done += w.results()
            time.sleep(0.01)
        assert calls == ["analysis-worker"]
        assert any(r.analysis is not None and not r.preliminary for r in done)
    finally:
        assert w.stop(10.0)


def test_warm_up_runs_a_whole_inversion() -> None:
    from onboard.analysis import inversion

    calls: list[str] = []
    real = inversion.invert

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        res = real(*args, **kwargs)
        calls.append(res.message)
        return res

    inversion.invert = counted  # type: ignore[assignment]
    try:
        inversion.warm_up()
    finally:
        inversion.invert = real  # type: ignore[assignment]
    assert len(calls) == 2 and all(isinstance(m, str) for m in calls)
