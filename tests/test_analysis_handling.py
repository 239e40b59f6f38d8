"""The probe handled around its drop (issue 10, items 6 and 9): hung before it was let go (a hand,
a frame, a winch), knocked while it lies still after the stop.

Hung, the record reads +g until the release, then 0 in free fall. Only the free fall sets the
bias; the quiet samples taken for it start after the release (onboard.analysis.level_change).
Drops of the independent generator's committed set whose free fall is shorter than the 50 ms the
bias is read over, with 0.3 s of hanging put before them. A knock at rest is an event of its own
that moved too slowly to penetrate: no report."""

from __future__ import annotations

from typing import Any

import numpy as np
from committed_set import load_drop, main_ids, truth_of

from onboard.analysis.level_change import last_level_start
from onboard.analysis.pipeline import analyze_trace
from onboard.report import SoilReport


def _short_falls(n: int) -> list[str]:
    out = [i for i in main_ids()
           if truth_of(i)["free_fall_s"] < 0.04 and not truth_of(i).get("clipped")]
    return out[:n]


def _hung(drop: str) -> tuple[SoilReport, dict[str, Any]]:
    t, a, cfg, truth = load_drop(drop)
    dt = float(t[1] - t[0])
    n = int(0.3 / dt)
    rest = a[-int(0.02 / dt):]  # what the sensor reads still: +g through its gain, and its bias
    rng = np.random.default_rng(7)
    hang = float(np.mean(rest)) + float(np.std(rest)) * rng.standard_normal(n)
    t2 = np.concatenate([t[0] - dt * np.arange(n, 0, -1), t])
    reps = [r.report for r in analyze_trace(t2, np.concatenate([hang, a]), cfg)]
    assert len(reps) == 1, drop
    return reps[0], truth


def test_a_hang_before_the_release_is_not_free_fall() -> None:
    # before: the hang's +g in the free fall's window read as bias; over main drops 000-039,
    # hung alike, the speed was off by 1.0 % at the median and 17.9 % at most, its interval
    # holding 65 % of the truths. Measured now on these 12: median 0.15 %, at most 1.05 % (a
    # Martian gravel at 15 m/s^2 of noise, where the 3.7 m/s^2 step stands 3.7 sd out), all
    # within their intervals.
    errs = []
    for drop in _short_falls(12):
        rep, truth = _hung(drop)
        errs.append(abs(rep.impact_velocity_mps / truth["v0_mps"] - 1.0))
        lo, hi = rep.intervals["impact_velocity_mps"]
        assert lo <= truth["v0_mps"] <= hi, drop
        assert rep.soil_class == truth["soil_class"], drop
    assert len(errs) == 12
    assert float(np.median(errs)) <= 0.003 and max(errs) <= 0.015


def test_white_noise_has_no_step() -> None:
    rng = np.random.default_rng(1)
    assert all(last_level_start(rng.standard_normal(n), 1e-4) == 0
               for n in (50, 200, 500, 2000) for _ in range(50))


def test_the_last_step_is_found() -> None:
    rng = np.random.default_rng(2)
    x = rng.standard_normal(600) * 0.5
    x[:200] += 9.81  # hanging
    x[100:140] += 30.0  # a knock while it hung
    start = last_level_start(x, 1e-4)
    assert 195 <= start <= 205
    # one level throughout, slowly correlated noise: no step either
    y = np.convolve(rng.standard_normal(700), np.ones(4) / 2.0, mode="valid")
    assert last_level_start(y, 1e-4, corr_samples=4.0) == 0


def test_a_knock_at_rest_is_no_impact() -> None:
    # a 3 g, 1 ms knock 40 ms after the stop: before, a second report came out of these three
    # (class unknown, 0.01 m/s, fit_poor), sent live to the ground station as an impact
    for drop in ("001", "004", "005"):
        t, a, cfg, truth = load_drop(drop)
        dt = float(t[1] - t[0])
        i = int(np.searchsorted(t, truth["t_contact_s"] + truth["duration_s"] + 0.04))
        k = max(int(0.001 / dt), 2)
        a = a.copy()
        a[i:i + k] += 3.0 * 9.81 * np.sin(np.linspace(0.0, np.pi, k))
        reps = [r.report for r in analyze_trace(t, a, cfg)]
        assert len(reps) == 1, (drop, [r.flags for r in reps])
        assert abs(reps[0].impact_velocity_mps / truth["v0_mps"] - 1.0) < 0.01


def test_a_probe_at_rest_tilted_is_no_gain_error() -> None:
    # an axial sensor on a probe come to rest 15 deg off vertical reads g cos 15 (3.4 % low): taken
    # for a gain error (within 4 sd of the stated 1 %), it moved the speed up to 5 % and 13 of 40
    # intervals missed (main drops 000-039). Now a reading that low is a tilt (the free fall alone
    # gives the bias, the speed integrates back from the rest's start), and one less low leaves
    # the stated gain in the interval. Measured on the first 12: median 0.18 %, at most 0.84 %,
    # 11 covered, the twelfth 1.75 sd out (before: at most 3.4 %, 4 of the 12 outside their
    # intervals; with the quiet segments' reading alone, before the penetration read the gain
    # too: median 0.09 %, at most 2.8 %, all covered)
    errs, covered = [], 0
    for drop in main_ids()[:12]:
        t, a, cfg, truth = load_drop(drop)
        i = int(np.searchsorted(t, truth["t_contact_s"] + truth["duration_s"] + 0.005))
        a = a.copy()
        a[i:] -= truth["gravity_mps2"] * (1.0 - np.cos(np.radians(15.0)))  # g cos 15, the noise kept
        (res,) = analyze_trace(t, a, cfg)
        rep = res.report
        errs.append(abs(rep.impact_velocity_mps / truth["v0_mps"] - 1.0))
        lo, hi = rep.intervals["impact_velocity_mps"]
        covered += lo <= truth["v0_mps"] <= hi
    assert covered >= 10
    assert float(np.median(errs)) <= 2 * 0.0018 and max(errs) <= 0.015
