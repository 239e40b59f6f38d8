"""A record without a rest window (issue 10 item 6), on drops of the independent generator's
committed set cut short: one that ends a millisecond after the stop still gives the whole report
(the speed integrated back from its end, its still samples reading +g), flagged ``no_rest``; one
cut while the probe still brakes gives no speed, depth or soil, but keeps its contact."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from committed_set import load_drop, main_ids, truth_of

from onboard.analysis.pipeline import analyze_trace
from onboard.report import SoilReport


def _drops(cls: str, n: int) -> list[str]:
    return [i for i in main_ids() if truth_of(i)["soil_class"] == cls][:n]


def _cut(drop: str, end_after_contact_s: float) -> tuple[SoilReport, dict[str, Any]]:
    """The report of ``drop`` with its record ending this long after the true contact."""
    t, a, cfg, truth = load_drop(drop)
    keep = t <= truth["t_contact_s"] + end_after_contact_s
    reps = [r.report for r in analyze_trace(t[keep], a[keep], cfg)]
    assert len(reps) == 1, drop
    return reps[0], truth


@pytest.mark.parametrize("drop", _drops("frictional", 2) + _drops("cohesive", 2))
def test_a_record_ending_soon_after_the_stop_keeps_its_report(drop: str) -> None:
    _, truth = _cut(drop, math.inf)
    rep, truth = _cut(drop, truth["duration_s"] + 0.002)  # 2 ms of the rest left
    assert "no_rest" in rep.flags
    # without a rest the quiet segments cannot read the gain, the penetration can (to about
    # 0.5 %, 1 sd): measured 0.04-0.84 % off, within 1.75 sd of the speed's own (009)
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.01)
    lo, hi = rep.intervals["impact_velocity_mps"]
    sd = (hi - lo) / (2 * 1.645)
    assert abs(rep.impact_velocity_mps - truth["v0_mps"]) <= 2.5 * sd
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.02)
    assert rep.soil_class == truth["soil_class"] and rep.rho_f_kgm3 is not None


@pytest.mark.parametrize("share", [0.5, 0.9])
@pytest.mark.parametrize("drop", _drops("frictional", 1) + _drops("cohesive", 1))
def test_a_record_cut_while_braking_gives_no_speed(drop: str, share: float) -> None:
    _, truth = _cut(drop, math.inf)
    rep, truth = _cut(drop, share * truth["duration_s"])
    assert "no_rest" in rep.flags
    assert not np.isfinite(rep.impact_velocity_mps) and not np.isfinite(rep.penetration_depth_m)
    assert rep.rho_f_kgm3 is None and rep.sigma_c_pa is None and rep.phi_deg is None
    # the contact needs no rest: it stays, with its interval
    tol = max(1e-4, 2.0 / truth["sensor"]["fs_hz"])
    assert abs(rep.t_contact_s - truth["t_contact_s"]) <= 2 * tol
    lo, hi = rep.intervals["t_contact_s"]
    assert lo < rep.t_contact_s < hi
