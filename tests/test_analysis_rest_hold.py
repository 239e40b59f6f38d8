"""The rest the detector holds after its window (issue 10, item 6: a still end): the analysis moves
the stop to where a last creep steps down to rest, but not to where a probe at rest tilts or is
lifted, and takes the bias from the rest's steady part only."""

from __future__ import annotations

import numpy as np
import pytest
from committed_set import load_drop

from onboard.analysis.pipeline import analyze_trace
from onboard.analysis.rest_stop import first_stop, steady_end

G = 1.625  # the Moon's, m/s^2
RATE_HZ = 10_000.0


def _creep_then_rest(creep_mps2: float, creep_s: float, rest_s: float, seed: int = 1,
                     noise_g: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A lunar probe's last creep (g + creep_mps2) then its rest (g), on white noise."""
    rng = np.random.default_rng(seed)
    n_c, n_r = int(creep_s * RATE_HZ), int(rest_s * RATE_HZ)
    a = np.concatenate([np.full(n_c, G + creep_mps2), np.full(n_r, G)])
    a = a + rng.normal(0.0, noise_g * 9.80665, a.size)
    return np.arange(a.size) / RATE_HZ, a


def test_a_creep_that_passed_for_rest_is_followed_to_its_step_down() -> None:
    t, a = _creep_then_rest(4.0, 0.15, 0.2)
    j = first_stop(a, 0, 1 / RATE_HZ, rest_ref=(G, 0.05))
    assert abs(t[j] - 0.15) < 0.01
    # without the free fall's level too (a steady descent)
    assert abs(t[first_stop(a, 0, 1 / RATE_HZ)] - 0.15) < 0.01


def test_a_rest_that_steps_down_later_is_no_creep() -> None:
    # a rest at g on 0.05 g of noise, then 0.15 s in it reads 0.6 m/s^2 low (a probe tilting):
    # a clear step down, but before it the probe read what rest reads after the free fall
    t, a = _creep_then_rest(0.0, 0.15, 0.2, noise_g=0.05)
    a[t >= 0.15] -= 0.6
    assert abs(t[first_stop(a, 0, 1 / RATE_HZ)] - 0.15) < 0.01  # the step alone: it would move there
    assert first_stop(a, 0, 1 / RATE_HZ, rest_ref=(G, 0.02)) == 0
    # and pure noise is no step
    t, a = _creep_then_rest(0.0, 0.0, 0.35, seed=2)
    assert first_stop(a, 0, 1 / RATE_HZ) == 0


def test_the_bias_comes_from_the_rest_before_a_lift() -> None:
    rng = np.random.default_rng(4)
    x = 9.81 + rng.normal(0.0, 1.0, 3000)  # 0.15 s at 20 kHz, 0.1 g of noise
    dt = 5e-5
    assert steady_end(x, dt, 1.0) == x.size
    y = x.copy()
    y[1300:] += 0.5  # lifted 65 ms in: the 30 ms window it begins in reads 0.42 high
    # (tolerance 0.23): the rest ends a window before that, which may hold the change's start
    assert steady_end(y, dt, 1.0) == 600


@pytest.mark.parametrize("drop", ["043", "089"])
@pytest.mark.parametrize("after", ["tilt", "lift"])
def test_a_tilt_or_a_lift_in_the_held_rest_leaves_speed_and_depth(drop: str, after: str) -> None:
    # committed sands on Earth (0.12 and 0.2 g of noise): 60 ms after the stop the probe tilts
    # 20 degrees (reads 6 % low) or is lifted at 0.05 g. With the rest held 0.3 s and all of it
    # taken for the bias, the lift took the speed 1.1 and 3.3 % off
    t, a, cfg, truth = load_drop(drop)
    g = truth["gravity_mps2"]
    after_stop = t > truth["t_contact_s"] + truth["duration_s"] + 0.06
    a = a.copy()
    a[after_stop] += -g * (1.0 - np.cos(np.radians(20.0))) if after == "tilt" else 0.05 * 9.80665
    (res,) = analyze_trace(t, a, cfg)
    rep = res.report
    # measured: 043 -0.30 % and -0.37 % either way, 089 +0.05 % and +0.10 %
    assert rep.impact_velocity_mps == pytest.approx(truth["v0_mps"], rel=0.005)
    assert rep.penetration_depth_m == pytest.approx(truth["depth_m"], rel=0.006)
