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
from onboard.analysis.uncertainty import ConstantsUncertainty
from onboard.configfiles import load_probe_file
from onboard.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


def _group_delay_s(sensor: dict[str, float]) -> float:
    k = 1.0 if sensor["aa_order"] == 1 else math.sqrt(2.0)
    return k / (2.0 * math.pi * sensor["aa_fc_hz"])


def test_a_stated_delay_puts_the_contact_on_the_probes_clock() -> None:
    """Measured on the first 40 main drops: the contact's median error 0.63 samples (the filter's
    delay) unstated, 0.09 stated; the largest 1.23 and 0.74; every interval holds the truth."""
    unknown, stated = [], []
    for drop in main_ids()[:40]:
        t, a, cfg, truth = load_drop(drop)
        dt = 1.0 / truth["sensor"]["fs_hz"]
        told = dataclasses.replace(cfg, uncertainty=ConstantsUncertainty(
            sensor_delay_s=_group_delay_s(truth["sensor"])))
        for c, errs in ((cfg, unknown), (told, stated)):
            (res,) = analyze_trace(t, a, c)
            rep = res.report
            errs.append((rep.t_contact_s - truth["t_contact_s"]) / dt)
            lo, hi = rep.intervals["t_contact_s"]
            assert lo <= truth["t_contact_s"] <= hi, (drop, c.uncertainty.sensor_delay_s)
    assert np.median(np.abs(unknown)) > 0.4
    assert np.median(np.abs(stated)) < 0.2
    assert np.max(np.abs(stated)) < 1.0


def test_the_stated_delay_moves_only_the_contact() -> None:
    t, a, cfg, _ = load_drop(main_ids()[0])
    (plain,) = analyze_trace(t, a, cfg)
    (told,) = analyze_trace(t, a, dataclasses.replace(
        cfg, uncertainty=ConstantsUncertainty(sensor_delay_s=1e-4)))
    p, q = plain.report, told.report
    assert q.t_contact_s == pytest.approx(p.t_contact_s - 1e-4, abs=1e-12)
    assert (q.impact_velocity_mps, q.penetration_depth_m, q.rho_f_kgm3, q.duration_s) == \
        (p.impact_velocity_mps, p.penetration_depth_m, p.rho_f_kgm3, p.duration_s)
    lo, hi = q.intervals["t_contact_s"]
    plo, phi = p.intervals["t_contact_s"]
    # unstated, the interval reaches one sample earlier for the unknown delay; stated, it moves
    # whole, without that allowance
    assert hi == pytest.approx(phi - 1e-4, abs=1e-12) and lo > plo - 1e-4 + 1e-12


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
