"""A probe file that states the sensor chain's delay (``sensor_delay_s``, from the datasheet's
anti-alias filter) gets its contacts on the probe's clock: the independent generator's main drops
with their filters' true group delays stated (order 1: 1/(2 pi fc); order 2: sqrt(2)/(2 pi fc))."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from committed_set import load_drop, main_ids

from onboard.analysis.pipeline import analyze_trace
from onboard.analysis.reporting import ASSUMED_DELAY_SAMPLES
from onboard.analysis.uncertainty import ConstantsUncertainty
from onboard.configfiles import load_probe_file
from onboard.errors import ConfigError
from onboard.report import SoilReport

REPO = Path(__file__).resolve().parents[1]


def _group_delay_s(sensor: dict[str, float]) -> float:
    k = 1.0 if sensor["aa_order"] == 1 else math.sqrt(2.0)
    return k / (2.0 * math.pi * sensor["aa_fc_hz"])


def test_a_stated_delay_puts_the_contact_on_the_probes_clock() -> None:
    """Measured on the first 40 main drops, the contact's error in samples, median |e| / largest:
    the true delay stated 0.09 / 0.74; unstated (0.75 of a sample assumed) 0.15 / 0.49; a delay of 0
    stated (a sensor with no filter: the sensor's clock) 0.63 / 1.23, the filter's own delay. The
    intervals hold every truth, stated or not."""
    unknown, stated, zero = [], [], []
    for drop in main_ids()[:40]:
        t, a, cfg, truth = load_drop(drop)
        dt = 1.0 / truth["sensor"]["fs_hz"]
        told = dataclasses.replace(cfg, uncertainty=ConstantsUncertainty(
            sensor_delay_s=_group_delay_s(truth["sensor"])))
        none = dataclasses.replace(cfg, uncertainty=ConstantsUncertainty(sensor_delay_s=0.0))
        for c, errs in ((cfg, unknown), (told, stated), (none, zero)):
            (res,) = analyze_trace(t, a, c)
            rep = res.report
            errs.append((rep.t_contact_s - truth["t_contact_s"]) / dt)
            if c is not none:
                lo, hi = rep.intervals["t_contact_s"]
                assert lo <= truth["t_contact_s"] <= hi, (drop, c.uncertainty.sensor_delay_s)
    assert np.median(np.abs(zero)) > 0.4 and np.median(zero) > 0.4  # late by the filter's delay
    assert np.median(np.abs(stated)) < 0.15
    assert np.median(np.abs(unknown)) < 0.25
    assert np.max(np.abs(stated)) < 1.0 and np.max(np.abs(unknown)) < 1.0


def test_the_stated_delay_moves_only_the_contact() -> None:
    t, a, cfg, truth = load_drop(main_ids()[0])
    dt = 1.0 / truth["sensor"]["fs_hz"]

    def report(delay_s: float | None) -> SoilReport:
        (res,) = analyze_trace(t, a, dataclasses.replace(
            cfg, uncertainty=ConstantsUncertainty(sensor_delay_s=delay_s)))
        return res.report

    zero, told, plain = report(0.0), report(1e-4), report(None)
    assert told.t_contact_s == pytest.approx(zero.t_contact_s - 1e-4, abs=1e-12)
    assert plain.t_contact_s == pytest.approx(zero.t_contact_s - ASSUMED_DELAY_SAMPLES * dt,
                                              abs=1e-12)
    for r in (told, plain):
        assert (r.impact_velocity_mps, r.penetration_depth_m, r.rho_f_kgm3, r.duration_s) == \
            (zero.impact_velocity_mps, zero.penetration_depth_m, zero.rho_f_kgm3, zero.duration_s)
    zlo, zhi = zero.intervals["t_contact_s"]
    # stated, the interval moves whole; unstated, its lower end reaches one sample earlier for the
    # unknown delay and its upper end stays (no delay at all)
    assert told.intervals["t_contact_s"] == pytest.approx([zlo - 1e-4, zhi - 1e-4], abs=1e-12)
    assert plain.intervals["t_contact_s"] == pytest.approx([zlo - dt, zhi], abs=1e-12)


def test_a_bad_delay_is_refused_in_one_line(tmp_path: Path) -> None:
    probe = tmp_path / "probe.toml"
    base = (REPO / "examples" / "probe_paper.toml").read_text()
    probe.write_text(base + "sensor_delay_s = 2e-5\n")
    assert load_probe_file(probe)[1].sensor_delay_s == 2e-5
    for bad in ("-1e-5", "0.5", "'fast'"):
        probe.write_text(base + f"sensor_delay_s = {bad}\n")
        with pytest.raises(ConfigError, match="sensor_delay_s"):
            load_probe_file(probe)
    out = subprocess.run([sys.executable, "-m", "onboard", "analyze", str(REPO / "validation" / "set"
                          / "000.csv"), "--probe", str(probe)], capture_output=True, text=True,
                         timeout=120, cwd=REPO)  # fmt: skip
    assert out.returncode != 0 and "sensor_delay_s" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
