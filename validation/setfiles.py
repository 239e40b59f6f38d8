"""One drop of the committed set on disk: its CSV(s), truth JSON and probe file(s); and index.json."""

from __future__ import annotations

import datetime as dt_
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from validation.batch import Screened
from validation.distribution import G0_MPS2
from validation.grains import SPACING, effective_mass_kg
from validation.sensor import anti_alias, decimation
from validation.traces import fine_signal, probe_toml, read, rebound_tail, sensor_of, write_csv, write_json

PERTURB_SIGMA = 0.2  # lognormal sigma of the mu and K0 errors
GAIN_SD = 0.01


@dataclass(frozen=True, slots=True)
class DropOut:
    """A fine-run drop to write: id, screened spec, specific force column (from contact),
    stop time and depth of the fine run, grain log rows, out-of-model kind and parameters."""

    ident: str
    drop: Screened
    column: NDArray[np.float32]
    t_stop_s: float
    depth_m: float
    grain_rows: list[tuple[Any, ...]]
    perturbed: bool = False
    kind: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    noise_scale: float = 1.0  # the sensor's noise over the distribution's (a quieter part: < 1)
    adc_bits: int = 16  # the ADC's bits (the distribution's: 16)


def truth_of(d: DropOut, t_contact: float, sensor: dict[str, Any], peak_f: float, clipped: bool
           ) -> dict[str, Any]:
    s = d.drop.spec
    grain = None
    if s.grain_d_m is not None:
        vis = [r for r in d.grain_rows if r[7]]
        grain = {"d_mm": s.grain_d_m * 1e3, "spacing_over_d": list(SPACING[s.soil_class]),
                 "m_eff_kg": effective_mass_kg(s.grain_d_m), "n_contacts": len(d.grain_rows),
                 "n_visible": len(vis), "visible_t_s": [t_contact + r[1] for r in vis],
                 "visible_depth_m": [r[2] for r in vis], "visible_peak_mps2": [r[5] for r in vis],
                 "visible_tau_s": [r[6] for r in vis], "min_visible_peak_mps2": d.drop.min_accel_mps2}
    layers = None
    if d.kind == "layered":
        top = {"class": s.matrix_class, "rho0_kgm3": s.rho0_kgm3, "beta": s.beta,
               "sigma_c_pa": s.sigma_c_pa, "phi_deg": s.phi_deg}
        bot = dict(d.params["bottom"], **{"class": d.params["bottom_class"]})
        layers = [dict(top, top_m=0.0), dict(bot, top_m=d.params["z_interface_m"])]
    return {
        "id": d.ident, "soil_class": "layered" if layers else s.soil_class,
        "matrix_class": s.matrix_class, "gravity_body": s.body, "gravity_mps2": s.gravity_mps2,
        "v0_mps": s.v0_mps, "depth_m": d.depth_m, "t_contact_s": t_contact,
        "t_stop_s": t_contact + d.t_stop_s, "duration_s": d.t_stop_s,
        "rho0_kgm3": s.rho0_kgm3, "rho_f_kgm3": s.rho0_kgm3 / (1 - s.beta), "beta": s.beta,
        "sigma_c_pa": s.sigma_c_pa, "phi_deg": s.phi_deg, "grain": grain, "layers": layers,
        "probe": {"mass_kg": s.mass_kg, "diameter_m": s.diameter_m, "cone_half_angle_deg": s.theta_deg,
                  "aftbody_length_m": s.aftbody_m, "friction_coefficient": s.mu, "k0": s.k0},
        "depth_range_m": list(s.depth_range_m),
        "sensor": dict(sensor, peak_filtered_mps2=peak_f,
                       noise_frac_of_peak=sensor["noise_rms_mps2"] / peak_f),
        "peak_decel_g": float(np.max(d.column[:int(math.ceil(d.t_stop_s / 2e-6)) + 1]) / G0_MPS2),
        "clipped": clipped, "free_fall_s": s.free_fall_s, "weight": True,
        "oom": None if d.kind is None else dict(d.params, kind=d.kind),
        "spec_seed": s.seed,
    }


def write_drop(out: Path, d: DropOut, dt_s: float) -> list[dict[str, Any]]:
    """Write one drop's files; returns its index entries (main + perturbed, or oom)."""
    s = d.drop.spec
    offset = int(np.random.default_rng(s.seed + 3).integers(0, decimation(dt_s, s.fs_hz)))
    rest = d.params.get("rest_s", s.rest_s) if d.kind == "no_rest" else s.rest_s
    tail = (rebound_tail(s.gravity_mps2, d.params["v_up_mps"], d.params["pulse_s"], s.rest_s, dt_s)
            if d.kind == "rebound" else None)
    fine, n_ff = fine_signal(s, d.column, d.t_stop_s, offset, rest, tail, dt_s)
    noise = d.noise_scale * d.drop.noise_rms_mps2
    sensor = sensor_of(s, noise, bits=d.adc_bits)
    t, a, clipped = read(fine, sensor, s.seed + 7, dt_s)
    peak_f = float(np.max(anti_alias(fine, dt_s, sensor)))
    truth = truth_of(d, n_ff * dt_s, sensor.to_dict(), peak_f, clipped)
    subset = "oom" if d.kind is not None else "main"
    write_csv(out / f"{d.ident}.csv", t, a)
    # item 4: the true mu and K0 and the gain, stated exact (item 5's perturbed files below state
    # what they are known to); the out-of-model drops' files state nothing (a user's defaults)
    (out / f"{d.ident}_probe.toml").write_text(
        probe_toml(s, comment="the true probe: mu, K0 and the gain exact",
                   uncertainty=(0.0, 0.0, 0.0)) if subset == "main"
        else probe_toml(s, comment="the true probe"))
    entries = [{"id": d.ident, "subset": subset, "csv": f"{d.ident}.csv", "truth": f"{d.ident}.json",
                "probe": f"{d.ident}_probe.toml", "soil_class": truth["soil_class"],
                "gravity_mps2": s.gravity_mps2, "oom_kind": d.kind}]
    if d.perturbed:
        rng = np.random.default_rng(s.seed + 5)
        gain = 1.0 + GAIN_SD * float(rng.standard_normal())
        mu_f, k0_f = (float(np.exp(PERTURB_SIGMA * rng.standard_normal())) for _ in range(2))
        tp, ap, clipped_p = read(fine, sensor_of(s, noise, gain, d.adc_bits), s.seed + 7, dt_s)
        write_csv(out / f"{d.ident}_perturbed.csv.gz", tp, ap)
        mu_p, k0_p = float(f"{s.mu * mu_f:.6g}"), float(f"{s.k0 * k0_f:.6g}")
        (out / f"{d.ident}_probe_perturbed.toml").write_text(probe_toml(
            s, mu_p, k0_p, comment=f"mu x {mu_f:.4f}, k0 x {k0_f:.4f} off the truth",
            uncertainty=(PERTURB_SIGMA, PERTURB_SIGMA, GAIN_SD)))
        truth["perturbed"] = {"gain": gain, "mu_factor": mu_f, "k0_factor": k0_f,
                              "friction_coefficient": mu_p, "k0": k0_p, "clipped": clipped_p,
                              "csv": f"{d.ident}_perturbed.csv.gz"}
        entries.append({"id": d.ident, "subset": "perturbed", "csv": f"{d.ident}_perturbed.csv.gz",
                        "truth": f"{d.ident}.json", "probe": f"{d.ident}_probe_perturbed.toml",
                        "soil_class": truth["soil_class"], "gravity_mps2": s.gravity_mps2,
                        "oom_kind": None})
    write_json(out / f"{d.ident}.json", truth)
    return entries


def write_index(out: Path, entries: list[dict[str, Any]], seed: int, argv: list[str],
                seconds: dict[str, float], dt_s: float, generator: str = "validation.make_set") -> None:
    write_json(out / "index.json", {
        "generator": generator, "seed": seed, "command": " ".join(argv), "dt_s": dt_s,
        "generated_utc": dt_.datetime.now(dt_.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "seconds": seconds, "traces": entries})
