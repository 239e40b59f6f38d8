"""The independent generator's committed set (validation/set) as the analysis tests read it: a
drop's samples, its analysis configuration (its probe file, its gravity) and its truth."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from onboard.analysis.pipeline import AnalysisConfig
from onboard.configfiles import load_probe
from onboard.tracefile import read_trace_csv

SET = Path(__file__).resolve().parents[1] / "validation" / "set"


def main_ids() -> list[str]:
    """The main subset's drop ids, in set order."""
    index = json.loads((SET / "index.json").read_text())
    return [e["id"] for e in index["traces"] if e["subset"] == "main"]


def truth_of(drop: str) -> dict[str, Any]:
    return dict(json.loads((SET / f"{drop}.json").read_text()))


def load_drop(drop: str) -> tuple[NDArray[np.float64], NDArray[np.float64], AnalysisConfig,
                                  dict[str, Any]]:
    """(time s, reading m/s^2, the analysis configuration, the truth) of ``drop``. The probe's
    constants carry the documented default uncertainty (mu and K0 20 %, the gain 1 %) whatever
    the file states (the main drops' state them exact): the tests on these drops exercise the
    gain's reading off the quiet segments and the constants' refits, which exact constants skip
    (a tilt or a lift in the held rest moves the speed 0.30 % through the gain; 0.01 % stated
    exact)."""
    truth = truth_of(drop)
    t, a = read_trace_csv(SET / f"{drop}.csv")
    cfg = AnalysisConfig(load_probe(SET / f"{drop}_probe.toml"), truth["gravity_mps2"],
                         resimulate=False)
    return t, a, cfg, truth
