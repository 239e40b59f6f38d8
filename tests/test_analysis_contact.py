"""The contact the soil fit moves to (onboard.analysis.second_pass.reanchored): the kinematics are
measured again from it, so that the samples it moved over enter the fit, while the fit converges
on its own contact; where it does not (ground the model does not explain), the first fit stands.
Traces from the independent set (validation/set)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from committed_set import load_drop

from onboard.analysis.kinematics import measure
from onboard.analysis.pipeline import AnalysisConfig, analyze_trace
from onboard.detect import DetectorConfig, detect_impacts


def _load(i: str) -> tuple[np.ndarray, np.ndarray, Any, dict[str, Any]]:
    t, a, cfg, truth = load_drop(i)
    return t, a, cfg.probe, truth


def test_measure_takes_a_given_contact() -> None:
    t, a, probe, truth = _load("054")
    g = truth["gravity_mps2"]
    (imp,) = detect_impacts(t, a, DetectorConfig(gravity_mps2=g))
    own = measure(imp, g, probe.cone_length_m)
    given = measure(imp, g, probe.cone_length_m, contact=(truth["t_contact_s"], 2e-5))
    assert given.t_contact_s == truth["t_contact_s"] and given.contact_sd_s == 2e-5
    assert given.kinematics.t_s[0] == 0.0
    # 1.2 ms earlier: the probe is slower there by what gravity adds less the little soil force
    dt = own.t_contact_s - given.t_contact_s
    assert dt > 1e-3
    assert 0.0 < own.impact_velocity_mps - given.impact_velocity_mps < g * dt
    assert given.penetration_depth_m > own.penetration_depth_m


def test_a_slow_rise_under_the_noise_is_located_by_the_model() -> None:
    # a gravel on Mars at 5.6 m/s, noise 0.87 % of the peak: the cone's rise stays under the noise
    # for about a millisecond and the onset fit comes 1.2 ms late; the fit's first-order shift
    # alone left 0.42 ms
    t, a, probe, truth = _load("054")
    g = truth["gravity_mps2"]
    (imp,) = detect_impacts(t, a, DetectorConfig(gravity_mps2=g))
    onset = measure(imp, g, probe.cone_length_m).t_contact_s - truth["t_contact_s"]
    assert onset > 1e-3
    for rho0 in (None, truth["rho0_kgm3"]):
        (res,) = analyze_trace(t, a, AnalysisConfig(probe, g, rho0_kgm3=rho0, resimulate=False))
        rep = res.report
        # measured: 0.008 ms late (rho0 unknown), 0.022 ms (given); the tolerance is 0.1 ms
        assert abs(rep.t_contact_s - truth["t_contact_s"]) <= 0.05e-3
        # the gain (true here, 1 % stated by default) read off the penetration as 0.9965 +- 0.0054
        # puts the speed and depth 0.33 % high (0.05 % with the quiet segments' reading alone)
        assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.006)
        assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.006)


def test_a_fit_that_does_not_converge_on_its_contact_keeps_the_first() -> None:
    # o03: a layered ground the two-layer fit does not take (flagged model_misfit only). With rho0
    # given, the fit moved the contact 0.4 ms early, then from there 1.2 ms more: rounds that do
    # not shrink the move are not kept (kept, the depth came out 8.5 % deep, 0.0974 m)
    t, a, probe, truth = _load("o03")
    g = truth["gravity_mps2"]
    (res,) = analyze_trace(t, a, AnalysisConfig(probe, g, rho0_kgm3=truth["rho0_kgm3"],
                                                resimulate=False))
    rep = res.report
    assert "model_misfit" in rep.flags
    # measured: 0.0914 m against 0.0898 (1.8 %)
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.03)


def test_a_layered_ground_keeps_the_first_contact() -> None:
    # o01, clay over soft sand: the homogeneous fit moves the contact 4.5 mm early, and from
    # there 4.5 mm again (followed, the contact ran 3.0 ms early and the depth 1.1 % deep); the
    # first fit's shift alone still put it 0.85 ms early: on a misfit the onset's contact stands
    t, a, probe, truth = _load("o01")
    g = truth["gravity_mps2"]
    (res,) = analyze_trace(t, a, AnalysisConfig(probe, g, resimulate=False))
    rep = res.report
    assert "layered" in rep.flags
    # measured: 0.21 ms late, depth 0.8714 m against 0.8652 (+0.71 %; -0.42 % with the bias from
    # 30 ms of rest, +0.71 % from the 130 ms the detector holds: 1.7 and 0.8 sd of the bias's
    # noise over the 0.46 s this drop integrates)
    assert abs(rep.t_contact_s - truth["t_contact_s"]) < 0.25e-3
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.01)
    assert math.isfinite(rep.impact_velocity_mps)
