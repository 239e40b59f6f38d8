"""Acceptance of the analysis on the independent set (issue 10, items 4-6): traces from validation/,
a second implementation of the model with its own grain model and sensor chain (Butterworth
anti-alias filter unknown to the analysis, noise 0.2-1 % of the peak, bias, 16-bit, clipping),
which shares no code with onboard/.

Limits are the issue's targets, tightened to at most twice the medians measured on this set
(docs/analysis.md section 8 gives the figures and the command that prints them).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from validation.metrics import COVERAGE_RANGE, score
from validation.score import analyse, load_subset

SET = Path(__file__).resolve().parents[1] / "validation" / "set"
STRESS_SET = SET.parent / "stress_set"
LAYERED_SET = SET.parent / "layered_set"


@functools.cache
def _run(subset: str) -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]], dict[str, Any]]:
    where = {"stress": STRESS_SET, "layered": LAYERED_SET}.get(subset, SET)
    entries, truths = load_subset(where, "oom" if subset == "layered" else subset)
    results = analyse(where, entries, jobs=2)
    return results, truths, score(results, truths)


def _limit(target: float, measured_median: float) -> float:
    """The issue's target, or twice the measured median where that is tighter."""
    return min(target, 2.0 * measured_median)


def test_main_set_meets_the_targets() -> None:
    """Item 4: the probe files give the true mu and K0 and state them and the gain exact."""
    _, _, s = _run("main")
    assert s["n"] >= 100
    # measured 98.3 % (the grains in the cone's first millimetre seen at 1.25 bars; fourteen fresh
    # draws of the same distribution, constants stated exact: 98.3, 100, 97.5, 96.7, 98.3, 97.5,
    # 100, 98.3, 99.2, 99.2, 95.8, 99.2, 97.5, 98.3 %)
    assert s["class_accuracy"] >= 0.96, s["class_confusion"]
    # measured: v 0.05 %, z 0.12 %, rho_f 6.3 % / 0.01 %, sigma_c 1.7 %, phi 0.28 deg, grain 3.4 %
    assert s["v_rel"] <= _limit(0.005, 0.0005)
    assert s["depth_rel"] <= _limit(0.005, 0.0012)
    assert s["rho_f_rel_unknown"] <= _limit(0.10, 0.063)
    assert s["rho_f_rel_given"] <= _limit(0.02, 0.0001)
    assert s["sigma_c_rel"] <= _limit(0.10, 0.018)
    assert s["phi_abs_deg"] <= _limit(2.0, 0.32)
    assert s["grain_rel"] <= _limit(0.15, 0.034)
    # measured 1.000 (twelve fresh draws: 97.5-100 %, 99.7 % of the 1560 drops of all thirteen: 4 out)
    assert s["contact_within_tol"] >= 0.975
    # the contact's own 90 % interval (the fit's sd, the unknown filter's delay): measured 97.5 %
    # of the truths, median width 0.62 tolerances (1.08 with the default constants' refits)
    assert s["contact_interval_coverage"] >= 0.90
    assert s["contact_interval_width_tol"] <= 2.0 * 0.62
    # measured: pooled 92.1 % / 95.6 % (rho0 unknown / given; seventeen main draws 86.2-92.2 % /
    # 93.6-97.0 % before a mixed soil's rho_f could hold pore water and a gravel's carried its
    # model error, 90.1 % here; 91.0 / 96.5 %
    # before the speed and depth took the noise's measured correlation). Before the model-error
    # terms of sigma_c, phi and (rho0 given) beta and rho_f (analysis/beta_profile.py) these
    # covered 67 %, 75 % and 63 % (measured now 88.9 %, 82.7 %, 89.2 % and 98.3 %). With rho0
    # unknown, rho0, rho_f and beta: 90.0 % each (85.0, 84.2, 85.8 % with a mixed soil's rho_f
    # at the dry packing's cap, 87.5, 86.7, 87.5 % without the gravel's model error, reporting.
    # GRAVEL_MODEL_SD_REL; five fresh draws 73.3-83.3 -> 83.3-90.8 %)
    cov = s["coverage"]
    for mode in ("unknown", "given"):
        assert COVERAGE_RANGE[0] <= cov[mode]["pooled"]["coverage"] <= COVERAGE_RANGE[1], cov[mode]
    assert cov["unknown"]["sigma_c_pa"]["coverage"] >= 0.80
    assert cov["unknown"]["phi_deg"]["coverage"] >= 0.80
    assert cov["given"]["beta"]["coverage"] >= 0.80
    assert cov["given"]["rho_f_kgm3"]["coverage"] >= 0.85
    for name in ("rho0_kgm3", "rho_f_kgm3", "beta"):
        assert cov["unknown"][name]["coverage"] >= 0.88, name


def test_main_set_with_the_default_uncertainties() -> None:
    """A probe file that states nothing: the intervals carry the documented defaults (mu and K0
    20 %, the gain 1 %) around constants exact here, so they cover more than they claim, never
    less; the estimates are as good (the gain read off the quiet segments adds its noise)."""
    entries, truths = load_subset(SET, "main")
    s = score(analyse(SET, entries, jobs=2, constants="defaults"), truths)
    # measured: pooled 96.3 % / 99.4 % (over the range's top with rho0 given; fifteen main draws
    # 95.4-98.2 % / 98.8-100 % before the speed and depth took the noise's measured
    # correlation); class 98.3 %, v 0.15 %, z 0.19 % (0.11 % and 0.21 % before the penetration
    # read the gain too: a gain exact but stated 1 % is read with the reading's own error)
    for mode in ("unknown", "given"):
        assert s["coverage"][mode]["pooled"]["coverage"] >= 0.95, s["coverage"][mode]
    assert s["class_accuracy"] >= 0.96
    assert s["v_rel"] <= _limit(0.005, 0.0015) and s["depth_rel"] <= _limit(0.005, 0.0019)
    assert s["contact_interval_coverage"] >= 0.95


def test_main_set_stops_where_the_probe_stops() -> None:
    """The duration (contact to stop): the speed integrated back over the rest hovers about 0, and
    taking the stop where it first reached exactly 0 put a third of the stops 5-30 ms late."""
    results, truths, _ = _run("main")
    err = np.array([r["unknown"]["duration_s"] - truths[r["id"]]["duration_s"] for r in results
                    if (r.get("unknown") or {}).get("duration_s") is not None])
    assert err.size >= 100
    # measured: median |error| 0.07 ms, 1 of 120 over 5 ms, none over 20 ms (0.50 ms, 40 and 16
    # before)
    assert float(np.median(np.abs(err))) <= 2.0 * 0.07e-3
    assert int(np.sum(np.abs(err) > 5e-3)) <= 3 and int(np.sum(np.abs(err) > 20e-3)) <= 1


def test_constants_off_by_their_uncertainty() -> None:
    """mu and K0 each off by a lognormal 20 % draw in the probe file, the gain by a normal 1 %."""
    _, _, s = _run("perturbed")
    assert s["class_accuracy"] >= 0.90, s["class_confusion"]
    # measured: class 95.8 %, v 0.41 %, z 0.38 %, rho_f 10.9 %, sigma_c 8.2 %, phi 2.65 deg,
    # contact 100 %, pooled coverage 91.0 % (twelve fresh draws: see docs/analysis.md section 8).
    # Before the penetration read the gain (analysis/trace_gain.py): v 0.57 %, z 0.52 %,
    # contact 98.3 %
    assert s["v_rel"] <= _limit(0.01, 0.0041) and s["depth_rel"] <= _limit(0.01, 0.0038)
    assert s["rho_f_rel_unknown"] <= 0.20
    assert s["sigma_c_rel"] <= _limit(0.20, 0.082)
    # (a sand's phi held within 27-45 deg: 3.6 deg without; ten fresh draws 2.0-4.4, 2.0-5.6 without)
    assert s["phi_abs_deg"] <= 5.0
    assert s["contact_within_tol"] >= 0.975
    # measured 99.2 % of the truths in the contact's interval, median width 0.95 tolerances
    assert s["contact_interval_coverage"] >= 0.90
    assert s["contact_interval_width_tol"] <= 2.0 * 0.95
    # the speed's interval, now that the penetration narrows the gain's: measured 93.3 % (90.0 %
    # before, at the stated 1 %)
    assert s["coverage"]["unknown"]["impact_velocity_mps"]["coverage"] >= 0.80
    pooled = s["coverage"]["unknown"]["pooled"]["coverage"]
    assert COVERAGE_RANGE[0] <= pooled <= COVERAGE_RANGE[1], s["coverage"]["unknown"]


def test_the_sensor_envelope_edges() -> None:
    """Item 6's envelope (validation/stress_set, 48 drops): 2, 5 and 50 kHz; noise 0.6-1 % of the
    peak (at most 3 g); bias 0.3-0.5 m/s^2; the gain off by 1-2 % and not stated; 20-25 ms of free
    fall, 50-60 ms of rest. Every drop closes at its rest with a speed, the contact is within its
    tolerance nearly everywhere, and the speed and depth are within item 5's 1 %: the quiet
    segments, this short and noisy, can seldom read the gain, the penetration mostly can
    (analysis/trace_gain.py)."""
    results, _, s = _run("stress")
    assert s["n"] >= 48
    for r in results:
        rep = r.get("unknown") or {}
        assert "no_rest" not in rep.get("flags", []) and rep.get("impact_velocity_mps"), r["id"]
    # measured: contact 100 %, v 0.90 %, z 0.79 %, v's 90 % interval holds 79 % of the truths (a
    # 1-2 % gain error against the default 1 % sd). With the quiet segments' reading alone:
    # v 1.47 %, z 1.24 %, v's interval 71 %
    assert s["contact_within_tol"] >= 0.95
    assert s["contact_interval_coverage"] >= 0.90  # measured 97.9 %
    assert s["v_rel"] <= 0.01 and s["depth_rel"] <= 0.01
    assert s["coverage"]["unknown"]["impact_velocity_mps"]["coverage"] >= 0.75


def _oom(kind: str) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    results, truths, _ = _run("oom")
    out = [(r.get("unknown") or {}, truths[r["id"]]) for r in results]
    return [(r, t) for r, t in out if (t.get("oom") or {}).get("kind") == kind]


@pytest.mark.parametrize("kind", ["no_rest", "clipped", "rebound", "slow_onset"])
def test_out_of_model_never_confidently_wrong(kind: str) -> None:
    """No rest at the end (the record ends 0.5-5 ms after the stop): flagged; where the samples
    after the braking's end read +g (0.3 ms and 4 samples at least) the speed integrated back from
    the end holds the truth in its interval, else no speed, depth or soil. A clipped peak: flagged, the
    speed interval holds the truth and the speed is within 1 %, any soil property has its
    interval. A rebound or a slow onset: the speed interval holds the truth and the depth is
    within 10 %. Every contact keeps its interval, which holds the truth."""
    cases = _oom(kind)
    assert len(cases) >= 3
    if kind == "no_rest":  # measured: 3 of 3 (4.6, 1.8 and 0.6 ms of rest)
        assert sum(1 for rep, _ in cases if rep.get("impact_velocity_mps") is not None) >= 3
    for rep, t in cases:
        v, iv = rep.get("impact_velocity_mps"), rep.get("intervals") or {}
        lo, hi = iv["t_contact_s"]
        assert lo <= t["t_contact_s"] <= hi, (t["id"], lo, t["t_contact_s"], hi)
        if kind == "no_rest":
            assert "no_rest" in rep["flags"]
            if v is None:
                assert rep.get("rho_f_kgm3") is None and rep.get("penetration_depth_m") is None
                continue
        lo, hi = iv["impact_velocity_mps"]
        assert lo <= t["v0_mps"] <= hi, (t["id"], lo, t["v0_mps"], hi)
        if kind == "clipped":
            # the peak is filled with what the fit reads there (measured: within 0.1 %)
            assert "saturated" in rep["flags"]
            assert math.isclose(v, t["v0_mps"], rel_tol=0.01), (t["id"], v, t["v0_mps"])
            for name in ("rho_f_kgm3", "rho0_kgm3", "beta"):  # a soil comes with its interval
                assert rep.get(name) is None or name in iv, (t["id"], name)
        else:
            assert math.isclose(rep["penetration_depth_m"], t["depth_m"], rel_tol=0.10), t["id"]
        if kind == "rebound":
            assert "rebound" in rep["flags"] or "saturated" in rep["flags"], rep["flags"]


def test_a_two_layer_ground_is_flagged_where_the_trace_shows_it() -> None:
    """Clay over sand and sand over clay: at least the one whose residual shows the interface is
    flagged and reported as two layers with the interface in the penetrated range (measured: 2 of
    4, the two clay crusts over sand; the sands over a stiff clay met 21 and 2.5 mm before the
    stop, less than a cone length, read as mixed and gravel with ``model_misfit``)."""
    found = [(rep, t) for rep, t in _oom("layered") if "layered" in rep.get("flags", [])]
    assert len(found) >= 2
    for rep, _t in found:
        assert len(rep["layers"]) == 2 and rep["class_confidence"] < 0.6
        assert 0 < rep["layers"][1]["top_m"] < rep["penetration_depth_m"]


def test_a_misfit_does_not_move_the_contact() -> None:
    """Where the homogeneous model does not explain the trace, the soil fit's contact shift soaks
    up the misfit (2.4-8.5 tolerances early on these four). Where two layers are reported the
    contact is the top layer's fit's, its range reaching the onset's; else the onset's where the
    reanchoring left a shift, its range reaching the fitted one. Measured 0.01-1.08 tolerances
    off; the ranges hold 3 of the 4 truths (o01, a clay crust at 4.2 m/s: the top layer's contact
    0.94 tolerances late, its range 0.19-1.94; the 24 layered drops below hold 24 of 24)."""
    covered = 0
    for rep, t in _oom("layered"):
        assert "model_misfit" in rep["flags"], t["id"]
        tol = max(1e-4, 2.0 / t["sensor"]["fs_hz"])
        assert abs(rep["t_contact_s"] - t["t_contact_s"]) <= 1.5 * tol, t["id"]
        lo, hi = rep["intervals"]["t_contact_s"]
        covered += lo <= t["t_contact_s"] <= hi
    assert covered >= 3


def test_two_layer_grounds_read_from_the_top_layers_contact() -> None:
    """Item 7 on 24 two-layer grounds (validation/layered_set: clay over sand and sand over clay
    in turn, interfaces at 30-70 % of the depth). Where two layers are reported (12 of 24), the
    contact is the top layer's fit's: the homogeneous fit's, which soaks up the layers' misfit,
    erred up to 4.5 tolerances there (5 of 12 beyond one; depth 0.72 % at the median over the 24,
    contacts within tolerance 67 %, their ranges holding 92 %)."""
    results, truths, s = _run("layered")
    assert s["n"] == 24
    layered = [(r["unknown"], truths[r["id"]]) for r in results
               if "layered" in (r.get("unknown") or {}).get("flags", [])]
    # measured: 12, each contact within 0.18 tolerances, the interface's range holding 10
    assert len(layered) >= 10
    for rep, t in layered:
        tol = max(1e-4, 2.0 / t["sensor"]["fs_hz"])
        assert abs(rep["t_contact_s"] - t["t_contact_s"]) <= 0.5 * tol, t["id"]
        lo, hi = rep["intervals"]["t_contact_s"]
        assert lo <= t["t_contact_s"] <= hi, t["id"]
        assert rep["layers"][0]["bottom_m"] == rep["layers"][1]["top_m"]
    held = sum(lo <= t["oom"]["z_interface_m"] <= hi for rep, t in layered
               for lo, hi in [rep["layers"][1]["top_interval_m"]])
    assert held >= len(layered) - 3
    # over all 24 (the others flagged model_misfit, or fit_poor, with the homogeneous fit):
    # measured contacts within tolerance 87.5 %, their ranges 100 %, depth 0.43 % (its range
    # 95.8 %), speed 0.17 %
    assert s["contact_within_tol"] >= 0.83
    assert s["contact_interval_coverage"] >= 0.95
    assert s["depth_rel"] <= 0.009 and s["v_rel"] <= 0.004
    assert s["coverage"]["unknown"]["penetration_depth_m"]["coverage"] >= 0.9
