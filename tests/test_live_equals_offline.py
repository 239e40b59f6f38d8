"""One answer for the same samples (issue 10, item 9): a real-shaped water drop (deck handling with
knocks, release, descent at +1 g, a slow onset in soft mud, a rebound, rest, recovery) streamed by
``sim_sitl replay`` into a real ``onboard run`` gives the report ``onboard analyze`` gives for the
same CSV. The CSV holds values on the replay's int16 grid, so the two see the same samples; the
live report went through float32 on the wire."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
from live_chain import REPO, replay_into_service

from onboard.tracefile import write_trace_csv
from onboard.units import G0_MPS2
from sim_sitl.bluedrop_log import DropSpec, bluedrop_probe_toml, synthesize_drop
from sim_sitl.replay import DEFAULT_CSV_LSB_MPS2

RATE_HZ = 2000.0
NUMBERS = ("impact_velocity_mps", "penetration_depth_m", "peak_decel_g", "duration_s", "rho_f_kgm3",
           "beta", "sigma_c_pa", "phi_deg", "class_confidence",
           # the field outputs (docs/field.md), on the wire in the report's version 2
           "q_dyn_max_pa", "q_sbc_max_pa", "depth_at_q_sbc_max_m", "s_u_max_pa",
           "relative_density_max_pct", "relative_density_albatal_pct", "firmness_factor_per_m")
PROFILES = ("q_dyn_pa", "q_sbc_pa", "s_u_pa")
#: the field outputs' settings, not the defaults, given alike to analyze and to the service
FIELD_FLAGS = ("--profile-step", "0.02", "--n-kt", "15", "--rate-k", "0.5", "--medium", "water",
               "--buoyancy-share", "0.3")


def _trace(path: Path) -> None:
    log = synthesize_drop(DropSpec(v_impact_mps=4.0), seed=11)
    rng = np.random.default_rng(3)
    a = log.specific_force_g * G0_MPS2 + rng.normal(0.0, 0.015 * G0_MPS2, log.specific_force_g.size)
    counts = np.clip(np.rint(a / DEFAULT_CSV_LSB_MPS2), -32768, 32767)
    write_trace_csv(path, np.arange(a.size) / RATE_HZ, counts * DEFAULT_CSV_LSB_MPS2)


def _close(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(float(a), float(b), rel_tol=2e-5, abs_tol=1e-6)


def test_replayed_live_report_equals_offline_analysis(tmp_path: Path) -> None:
    csv, probe = tmp_path / "drop.csv", tmp_path / "probe.toml"
    _trace(csv)
    # stated uncertainties other than the defaults: the service must read them from the probe
    # file as analyze does (it took the defaults, and its intervals differed); and the sensor's
    # delay, which moves the contact
    probe.write_text(bluedrop_probe_toml() + "friction_coefficient_uncertainty = 0.1\n"
                     "k0_uncertainty = 0.05\ngain_uncertainty = 0.02\nsensor_delay_s = 3e-4\n")
    out = subprocess.run([sys.executable, "-m", "onboard", "analyze", str(csv), "--probe", str(probe),
                          "--json", *FIELD_FLAGS], capture_output=True, text=True, timeout=120,
                         cwd=REPO)  # fmt: skip
    assert out.returncode == 0, out.stderr
    offline = json.loads(out.stdout)["impacts"]
    # the knocks on deck are not impacts: one seabed impact
    assert len(offline) == 1, [(r["t_contact_s"], r["impact_velocity_mps"]) for r in offline]
    assert offline[0]["soil_class"] in ("cohesive", "mixed")

    (live,) = replay_into_service(tmp_path, csv, 90.0, (
        "--probe", str(probe), "--no-recordings", "--exit-after-impacts", "2", *FIELD_FLAGS),
        ("--speed", "4"))
    off = offline[0]
    assert live["soil_class"] == off["soil_class"]
    assert sorted(live["flags"]) == sorted(off["flags"])
    assert abs(live["t_contact_s"] - off["t_contact_s"]) < 2e-6
    for key in NUMBERS:
        assert _close(live[key], off[key]), f"{key}: live {live[key]} vs offline {off[key]}"
    assert off["q_sbc_max_pa"] is not None and off["s_u_max_pa"] is not None
    # the intervals too, which carry the stated uncertainties
    for key in ("rho_f_kgm3", "beta", "sigma_c_pa"):  # the intervals the wire carries
        lo_hi = off["intervals"].get(key)
        assert lo_hi is not None, key
        assert all(_close(x, y) for x, y in zip(live["intervals"][key], lo_hi, strict=True)), \
            f"{key}: live {live['intervals'][key]} vs offline {lo_hi}"
    # the depth profile came in its own frames after the report: every depth, every quantity
    lp, op = live["profile"], off["profile"]
    assert math.isclose(lp["step_m"], 0.02, rel_tol=1e-6) and op["step_m"] == 0.02
    assert len(op["depth_m"]) > 10 and off["field"]["n_kt"] == 15
    for key in PROFILES:
        assert len(lp[key]) == len(op[key]), key
        bad = [i for i, (a, b) in enumerate(zip(lp[key], op[key], strict=True)) if not _close(a, b)]
        assert not bad, f"{key}: depths {bad[:5]} differ"
