"""Acceptance of the analysis on independent drops through water (issue 12, item 4): traces from
validation/water.py (the reference model with its own water terms and sensor, no code shared with
onboard/), analysed as ``onboard analyze --medium water`` analyses them.

Targets: impact velocity and penetration within 2 %, the class right. The limits are the targets,
tightened to at most twice the medians measured on this set (docs/analysis.md section 9 gives the
figures and the command that prints them).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

from validation.metrics import score
from validation.score import analyse, load_subset

SET = Path(__file__).resolve().parents[1] / "validation" / "water_set"


@functools.cache
def _run() -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]], dict[str, Any]]:
    entries, truths = load_subset(SET, "water")
    results = analyse(SET, entries, jobs=2)
    return results, truths, score(results, truths)


def _limit(target: float, measured_median: float) -> float:
    return min(target, 2.0 * measured_median)


def test_the_water_set_is_the_stated_distribution() -> None:
    index = json.loads((SET / "index.json").read_text())
    truths = [json.loads((SET / e["truth"]).read_text()) for e in index["traces"]]
    assert len(truths) >= 40
    assert {t["soil_class"] for t in truths} == {"cohesive", "frictional"}
    for t in truths:
        p, s = t["probe"], t["sensor"]
        assert t["medium"] == "water" and t["rho_w_kgm3"] == 1025.0
        assert 5.0 <= p["mass_kg"] <= 12.0 and 0.05 <= p["diameter_m"] <= 0.1
        assert p["cone_half_angle_deg"] == 30.0 and 2000 <= s["fs_hz"] <= 5000
        assert 2.0 <= t["v_terminal_mps"] <= 7.0 and t["v0_mps"] <= t["v_terminal_mps"]
        if t["soil_class"] == "cohesive":
            assert 1e3 <= t["s_u_pa"] <= 20e3 and t["phi_deg"] == 0.0
        else:
            assert t["sigma_c_pa"] == 0.0 and 28.0 <= t["phi_deg"] <= 34.0
        # the descent before contact reads a little under +1 g where the probe is short of terminal
        assert 0.95 * 9.81 <= t["descent_reading_mps2"] <= 9.81 * 1.0001


def test_water_drops_meet_the_targets() -> None:
    results, _, s = _run()
    assert s["n"] >= 40
    assert all(r.get("n_impacts_unknown") == 1 for r in results), \
        [(r["id"], r.get("n_impacts_unknown")) for r in results if r.get("n_impacts_unknown") != 1]
    assert s["class_accuracy"] >= 0.95, s["class_confusion"]
    # measured: v 0.04 %, z 0.07 %, contact 100 %, sigma_c 0.7 %, phi 2.3 deg, class 100 %
    assert s["v_rel"] <= _limit(0.02, 0.0004)
    assert s["depth_rel"] <= _limit(0.02, 0.0008)
    assert s["contact_within_tol"] >= 0.9
    assert s["sigma_c_rel"] <= 0.05  # not a target of the issue; measured 0.7 %
    for name in ("impact_velocity_mps", "penetration_depth_m"):
        assert s["coverage"]["unknown"][name]["coverage"] >= 0.8, s["coverage"]["unknown"][name]
