"""A clipped peak: the pinned runs, the parabola's fill and the fitted model's."""

from __future__ import annotations

import numpy as np
import pytest

from onboard.analysis.clipping import fill_clipped, pinned_runs, refill


def _peak(rail: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(200) * 1e-4
    true = 300.0 * np.exp(-(((t - 0.01) / 0.003) ** 2))
    return t, true, np.minimum(true, rail)


def test_the_models_fill_takes_its_reading_never_below_the_rail() -> None:
    t, true, raw = _peak(200.0)
    runs = pinned_runs(raw, 200.0)
    assert len(runs) == 1
    clip = fill_clipped(t, raw, runs)
    i0, i1 = runs[0]
    # a model reading a little under the rail at the run's edges, the truth inside
    model = true.copy()
    model[i0] = 150.0
    got = refill(t, raw, clip, model, 0.25)
    assert got.runs == clip.runs and got.rail_area_mps == clip.rail_area_mps
    assert got.accel_mps2[i0] == 200.0  # never below the rail
    assert np.allclose(got.accel_mps2[i0 + 1:i1], true[i0 + 1:i1])
    assert np.array_equal(got.accel_mps2[:i0], raw[:i0]) and np.array_equal(got.accel_mps2[i1:], raw[i1:])
    hidden = float(np.sum(true[i0 + 1:i1] - 200.0)) * 1e-4
    assert got.added_mps == pytest.approx(hidden)
    assert got.velocity_sd_mps == pytest.approx(0.25 * hidden)
    # the parabola's sd is at least half the area under the rail: far wider
    assert clip.velocity_sd_mps > 5 * got.velocity_sd_mps
