"""A replay that ends inside the rest the detector holds after the stop (issue 10, item 9): a
committed drop of validation/set has 60-150 ms of rest after its stop, less than the 0.3 s held,
so the live service closes the impact once the samples stop (HOLD_SILENCE_S) and reports what
``onboard analyze`` of the same CSV reports, where the end of the file closes it."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
from live_chain import REPO, replay_into_service

from onboard.tracefile import read_trace_csv, write_trace_csv
from sim_sitl.replay import DEFAULT_CSV_LSB_MPS2

DROP = REPO / "validation" / "set" / "005"  # a clay on Earth, 63 g at its peak, 20 kHz


def test_a_replay_ending_in_the_held_rest_is_reported_as_analyze_reports_it(tmp_path: Path) -> None:
    truth = json.loads(DROP.with_suffix(".json").read_text())
    t, a = read_trace_csv(DROP.with_suffix(".csv"))
    assert t[-1] - (truth["t_contact_s"] + truth["duration_s"]) < 0.3  # ends within the hold
    # on the replay's int16 grid, so that both sides read the same samples
    csv, probe = tmp_path / "drop.csv", Path(f"{DROP}_probe.toml")
    write_trace_csv(csv, t, np.rint(a / DEFAULT_CSV_LSB_MPS2) * DEFAULT_CSV_LSB_MPS2)
    out = subprocess.run([sys.executable, "-m", "onboard", "analyze", str(csv), "--probe", str(probe),
                          "--json"], capture_output=True, text=True, timeout=120, cwd=REPO)  # fmt: skip
    assert out.returncode == 0, out.stderr
    (off,) = json.loads(out.stdout)["impacts"]
    assert "no_rest" not in off["flags"] and off["soil_class"] == "cohesive"

    (live,) = replay_into_service(tmp_path, csv, 60.0, ("--probe", str(probe), "--no-recordings",
                                                        "--exit-after-impacts", "1"))
    assert live["soil_class"] == off["soil_class"] and sorted(live["flags"]) == sorted(off["flags"])
    assert abs(live["t_contact_s"] - off["t_contact_s"]) < 2e-6
    for key in ("impact_velocity_mps", "penetration_depth_m", "duration_s", "rho_f_kgm3",
                "sigma_c_pa"):
        assert math.isclose(live[key], off[key], rel_tol=2e-5), f"{key}: {live[key]} vs {off[key]}"
