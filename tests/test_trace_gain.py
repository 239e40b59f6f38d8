"""The gain read off the penetration (onboard/analysis/trace_gain.py): the cone's length is known in
metres, so a trace whose gain is off puts the cone's burial at the wrong depth. Checked on drops of
the committed independent set (validation/set, gain exact) read through a gain 2 % off."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pytest
from committed_set import load_drop

from onboard.analysis.fitdata import FitData
from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
from onboard.analysis.trace_gain import trace_gain
from onboard.analysis.uncertainty import ConstantsUncertainty
from onboard.detect import DetectorConfig

#: The first ten sands and clays of the set (the probe files state the constants exact; mu and K0
#: are taken so here, the gain as the documented default, 1 %).
IDS = ("002", "005", "006", "009", "010", "011", "013", "015", "017", "020")


def _load(ident: str) -> tuple[np.ndarray, np.ndarray, Any, dict[str, Any]]:
    t, a, cfg, truth = load_drop(ident)
    return t, a, cfg.probe, truth


@functools.cache
def _report(ident: str, gain: float, gain_rel: float) -> Any:
    t, a, probe, truth = _load(ident)
    unc = ConstantsUncertainty(friction_rel=0.0, k0_rel=0.0, gain_rel=gain_rel)
    cfg = AnalysisConfig(probe, truth["gravity_mps2"], None, resimulate=False, uncertainty=unc)
    reps = [x.report for x in analyze_trace(t, a * gain, cfg,
                                            DetectorConfig(gravity_mps2=truth["gravity_mps2"]))]
    return min(reps, key=lambda r: abs(r.t_contact_s - truth["t_contact_s"]))


def test_scaled_points_are_the_measurement_through_another_gain() -> None:
    n = 5
    d = FitData(np.arange(n) * 1e-4, np.linspace(0.0, 0.1, n), np.linspace(5.0, 4.0, n),
                np.full(n, 300.0), np.ones(n), np.full(n, 290.0), np.full(n, 2.0))
    r = d.scaled(1.0 / 1.02)
    assert np.array_equal(r.t_s, d.t_s) and np.array_equal(r.weight, d.weight)
    for name in ("depth_m", "v_mps", "accel_mps2", "a_smooth_mps2", "fluid_mps2"):
        assert np.allclose(getattr(r, name) * 1.02, getattr(d, name)), name
    assert d.scaled(1.02).fluid_mps2 is not None
    assert FitData(*(d.t_s, d.depth_m, d.v_mps, d.accel_mps2, d.weight, d.a_smooth_mps2)
                   ).scaled(1.02).fluid_mps2 is None


def test_nothing_is_read_where_the_gain_is_stated_exact() -> None:
    """A gain stated exact (sd 0) is the gain: the trace is not asked (and the report is as it
    was: the speed as far off as the gain)."""
    assert trace_gain(FitData(*(np.zeros(0),) * 6), _fit_stub(), None, 9.81, 0.0) is None  # type: ignore[arg-type]
    rep = _report("005", 1.02, 0.0)
    _, _, _, truth = _load("005")
    assert rep.impact_velocity_mps / truth["v0_mps"] - 1 == pytest.approx(0.02, abs=0.003)


def _fit_stub() -> Any:
    from onboard.analysis.inversion import InversionResult, StrengthLaw
    return InversionResult(True, "converged", StrengthLaw.COHESIVE, beta=0.05)


@pytest.mark.parametrize("gain", [1.02, 0.98])
def test_a_gain_two_percent_off_is_read_off_the_penetration(gain: float) -> None:
    """Ten sands and clays read through a gain 2 % off, the default 1 % stated. Without the
    reading only the quiet segments calibrate the gain (measured: median speed error 1.95 % high,
    1.66 % low; the interval holding 5 and 6 of 10); with it, 0.62 % and 0.57 %, holding 9 and 9
    (013 and 015, fast sands and clays whose peaks clip, keep 2.4-2.9 % and 1.6-1.7 %: a clipped
    peak's fill is the model's own, and no gain is read there)."""
    errs, held = [], 0
    for ident in IDS:
        _, _, _, truth = _load(ident)
        rep = _report(ident, gain, 0.01)
        errs.append(abs(rep.impact_velocity_mps / truth["v0_mps"] - 1))
        lo, hi = rep.intervals["impact_velocity_mps"]
        held += lo <= truth["v0_mps"] <= hi
    assert float(np.median(errs)) <= 0.010, errs
    assert held >= 8  # measured 9


def test_the_reading_leaves_a_right_gain_alone() -> None:
    """The same drops at their true gain: the reading adds no error of its own (measured: median
    0.13 %, largest 0.67 %; 0.18 % and 0.74 % with the quiet segments alone)."""
    errs = []
    for ident in IDS:
        _, _, _, truth = _load(ident)
        errs.append(abs(_report(ident, 1.0, 0.01).impact_velocity_mps / truth["v0_mps"] - 1))
    assert float(np.median(errs)) <= 2 * 0.0013 and max(errs) <= 0.008, errs


def test_the_speed_does_not_depend_on_knowing_rho0() -> None:
    """The gain is read with rho0 free whether or not it is given: the ten drops 2 % off give the
    same speed either way, to the contact's own reanchoring (measured: median 0.003 %; 013 differs
    by 0.46 %: its peak clips, no gain is read, and the fill is each fit's own model)."""
    diffs = []
    for ident in IDS:
        t, a, probe, truth = _load(ident)
        unc = ConstantsUncertainty(friction_rel=0.0, k0_rel=0.0, gain_rel=0.01)
        det = DetectorConfig(gravity_mps2=truth["gravity_mps2"])
        cfg = AnalysisConfig(probe, truth["gravity_mps2"], truth["rho0_kgm3"], resimulate=False,
                             uncertainty=unc)
        given = analyze_trace(t, a * 1.02, cfg, det)[0].report.impact_velocity_mps
        diffs.append(abs(given / _report(ident, 1.02, 0.01).impact_velocity_mps - 1))
    assert float(np.median(diffs)) <= 1e-4 and max(diffs) <= 0.006, diffs
