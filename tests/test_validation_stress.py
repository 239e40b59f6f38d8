"""The committed stress set (validation/stress_set, issue 10 item 6) is what validation/stress.py
says it is: item 6's sensor edges over drops of the item-3 distribution."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from validation.distribution import G0_MPS2
from validation.stress import BIAS_MPS2, GAIN_OFF, NOISE_CAP_G, NOISE_FRAC

SET = Path(__file__).resolve().parents[1] / "validation" / "stress_set"


def _truths() -> list[dict]:  # type: ignore[type-arg]
    index = json.loads((SET / "index.json").read_text())
    assert index["generator"] == "validation.stress"
    return [json.loads((SET / e["truth"]).read_text()) for e in index["traces"]]


def test_the_stress_set_holds_the_sensor_edges() -> None:
    truths = _truths()
    assert len(truths) == 48
    rates = Counter(t["sensor"]["fs_hz"] for t in truths)
    assert rates == {2000.0: 16, 5000.0: 16, 50000.0: 16}
    for t in truths:
        s = t["sensor"]
        assert BIAS_MPS2[0] <= abs(s["bias_mps2"]) <= BIAS_MPS2[1]
        assert GAIN_OFF[0] <= abs(s["gain"] - 1.0) <= GAIN_OFF[1] and s["gain"] == t["stress"]["gain"]
        # the noise was set from the screening run's peak: within the cap of the filtered one too
        assert s["noise_rms_mps2"] <= NOISE_CAP_G * G0_MPS2 * (1 + 1e-9)
        assert s["noise_rms_mps2"] <= 1.2 * NOISE_FRAC * s["peak_filtered_mps2"]
        assert 0.020 <= t["free_fall_s"] <= 0.025
        csv = (SET / f"{t['id']}.csv").read_text().splitlines()
        rest_s = float(csv[-1].split(",")[0]) - t["t_stop_s"]
        assert 0.050 - 1.0 / s["fs_hz"] <= rest_s <= 0.061
        if s["fs_hz"] == 2000.0:  # no grain pulse resolvable at 2 kHz
            assert t["soil_class"] in ("frictional", "cohesive")


@pytest.mark.parametrize("cls", ["frictional", "cohesive", "gravel", "mixed"])
def test_every_class_is_there(cls: str) -> None:
    assert sum(t["soil_class"] == cls for t in _truths()) >= 8
