"""Drops through water for the independent acceptance (issue 12, item 4): the distribution, the
screening, the sensor and the committed files.

    python -m validation.water --out validation/water_set [--n 40] [--seed 20261217] [-v]

The distribution (docs/analysis.md section 9): probe mass 5-12 kg (log-uniform), diameter
0.05-0.1 m, cone half-angle 30 deg, a bulk density 2000-5000 kg/m^3 that sets the displaced volume
(and with it the aftbody length, 0.25-1.5 m), terminal speed 2-7 m/s (the drag coefficient follows,
kept within 0.3-2), impact at 98.5-100 % of it; sampling 2, 2.5, 4 or 5 kHz. Soil: half soft clay
(s_u 1-20 kPa, sigma_c = 2 s_u, rho0 1350-1700 kg/m^3, beta 0.05-0.35), half loose saturated
sand (rho0 1850-1980, beta 0.01-0.08, phi 28-34 deg); rho_f at most 2150 kg/m^3; depth between
1.5 Lc/cos^2(theta) and Lc + Lp (rejection on a coarse screening run). The water: 1025 kg/m^3,
added mass 0.05 rho_w V_p. The reading before contact is the descent's, g - dv/dt (a little under
1 g when the probe is still short of its terminal speed), after the stop the rest's, g.

The model is :mod:`validation.refmodel` with its water terms; the sensor is this module's own
(a Butterworth anti-alias filter started in the descent's steady state, decimation, noise, bias,
16 bits over +-50 g). Nothing here imports onboard/ or sim_sitl/.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfilt, sosfilt_zi

from validation.refmodel import ProbeArrays, Run, SoilArrays, WaterArrays, simulate
from validation.traces import csv_text, folder_mb, set_folder, set_parser, write_json

Arr = NDArray[np.float64]
log = logging.getLogger(__name__)
G = 9.81
G0 = 9.80665
RHO_W = 1025.0
C_A = 0.05  # the water's added mass per displaced mass (axial, slender body)
RATES_HZ = (2000.0, 2500.0, 4000.0, 5000.0)
FULL_SCALE_G = 50.0
FINE_DT_S = 2e-6
SCREEN_DT_S = 2e-5
DEFAULT_SEED = 20261217
RHO_F_MAX = 2150.0


@dataclass(frozen=True, slots=True)
class WaterDrop:
    """One water drop's draws (SI; angles in degrees)."""

    soil_class: str
    mass_kg: float
    diameter_m: float
    theta_deg: float
    aftbody_m: float
    mu: float
    k0: float
    volume_m3: float
    drag_coefficient: float
    v_terminal_mps: float
    v0_mps: float
    rho0_kgm3: float
    beta: float
    sigma_c_pa: float
    phi_deg: float
    fs_hz: float
    aa_fc_hz: float
    noise_u: float
    bias_mps2: float
    descent_s: float
    rest_s: float
    seed: int

    @property
    def cone_length_m(self) -> float:
        return 0.5 * self.diameter_m / math.tan(math.radians(self.theta_deg))

    @property
    def depth_range_m(self) -> tuple[float, float]:
        lc = self.cone_length_m
        return 1.5 * lc / math.cos(math.radians(self.theta_deg)) ** 2, lc + self.aftbody_m

    @property
    def area_m2(self) -> float:
        return math.pi * (0.5 * self.diameter_m) ** 2

    @property
    def c_d_kgpm(self) -> float:
        return 0.5 * RHO_W * self.drag_coefficient * self.area_m2

    @property
    def descent_reading_mps2(self) -> float:
        """g - dv/dt at v0 in the descent: (Mp + m_w) dv/dt = (Mp - rho_w V) g - c_d v0^2."""
        m_w = C_A * RHO_W * self.volume_m3
        dvdt = ((self.mass_kg - RHO_W * self.volume_m3) * G - self.c_d_kgpm * self.v0_mps**2) \
            / (self.mass_kg + m_w)
        return G - dvdt


def _s6(x: float) -> float:
    return float(f"{x:.6g}")


def sample(rng: np.random.Generator, soil_class: str) -> WaterDrop | None:
    """One draw of ``soil_class`` (cohesive or frictional); None where the probe or soil is not
    admissible (it floats, the drag coefficient or aftbody falls outside its range, rho_f too high)."""
    mass = float(np.exp(rng.uniform(np.log(5.0), np.log(12.0))))
    diam = rng.uniform(0.05, 0.10)
    theta = 30.0
    rp = 0.5 * diam
    lc = rp / math.tan(math.radians(theta))
    vol = mass / rng.uniform(2000.0, 5000.0)
    lp = vol / (math.pi * rp * rp) - lc / 3.0
    vt = rng.uniform(2.0, 7.0)
    cd = 2.0 * (mass - RHO_W * vol) * G / (RHO_W * math.pi * rp * rp * vt * vt)
    if soil_class == "cohesive":
        soil = {"rho0_kgm3": rng.uniform(1350, 1700), "beta": rng.uniform(0.05, 0.35),
                "sigma_c_pa": 2.0 * rng.uniform(1e3, 20e3), "phi_deg": 0.0}
    else:
        soil = {"rho0_kgm3": rng.uniform(1850, 1980), "beta": rng.uniform(0.01, 0.08),
                "sigma_c_pa": 0.0, "phi_deg": rng.uniform(28.0, 34.0)}
    fs = float(rng.choice(RATES_HZ))
    drop = WaterDrop(
        soil_class=soil_class, mass_kg=_s6(mass), diameter_m=_s6(diam), theta_deg=theta,
        aftbody_m=_s6(lp), mu=_s6(rng.uniform(0.1, 0.3)), k0=_s6(rng.uniform(0.4, 0.7)),
        volume_m3=_s6(vol), drag_coefficient=_s6(cd), v_terminal_mps=_s6(vt),
        v0_mps=_s6(vt * rng.uniform(0.985, 1.0)), fs_hz=fs, aa_fc_hz=_s6(rng.uniform(0.2, 0.4) * fs),
        noise_u=rng.uniform(0.0, 1.0), bias_mps2=rng.uniform(-0.03, 0.03) * G0,
        descent_s=rng.uniform(0.3, 0.6), rest_s=rng.uniform(0.3, 0.5),
        seed=int(rng.integers(0, 2**31 - 1)), **{k: _s6(v) for k, v in soil.items()})
    ok = (mass > RHO_W * vol and 0.3 <= cd <= 2.0 and 0.25 <= lp <= 1.5
          and drop.rho0_kgm3 / (1 - drop.beta) <= RHO_F_MAX)
    return drop if ok else None


def _arrays(drops: list[WaterDrop]) -> tuple[ProbeArrays, SoilArrays, WaterArrays, Arr]:
    def col(name: str) -> Arr:
        return np.array([getattr(d, name) for d in drops], dtype=np.float64)
    probe = ProbeArrays(col("mass_kg"), col("diameter_m"), col("theta_deg"), col("aftbody_m"),
                        col("mu"), col("k0"))
    soil = SoilArrays(col("rho0_kgm3"), col("beta"), col("sigma_c_pa"), col("phi_deg"))
    vol = col("volume_m3")
    water = WaterArrays(np.full(len(drops), RHO_W), vol, np.array([d.c_d_kgpm for d in drops]),
                        C_A * RHO_W * vol)
    return probe, soil, water, col("v0_mps")


def run(drops: list[WaterDrop], dt_s: float, record: bool, cut_deep: bool = False,
        t_max_s: float = 3.0) -> Run:
    probe, soil, water, v0 = _arrays(drops)
    zmax = np.array([d.depth_range_m[1] for d in drops]) * 1.01 if cut_deep else None
    return simulate(probe, soil, v0, np.full(len(drops), G), dt_s, weight=True, record=record,
                    t_max_s=t_max_s, z_max_m=zmax, water=water)


def noise_rms(drop: WaterDrop, peak_mps2: float) -> float | None:
    """0.2-1 % of the peak reading, kept within 0.003-0.05 g (None if no level meets both)."""
    lo = max(0.002, 0.003 * G0 / peak_mps2)
    hi = min(0.01, 0.05 * G0 / peak_mps2)
    return None if lo > hi else (lo + drop.noise_u * (hi - lo)) * peak_mps2


def draw(rng: np.random.Generator, n: int) -> list[tuple[WaterDrop, float, float]]:
    """n drops, half of each class, that pass the screening: (drop, noise rms, screened stop s)."""
    out: list[tuple[WaterDrop, float, float]] = []
    for cls, want in (("cohesive", n - n // 2), ("frictional", n // 2)):
        got: list[tuple[WaterDrop, float, float]] = []
        for _ in range(200):
            if len(got) >= want:
                break
            cand = [d for d in (sample(rng, cls) for _ in range(60)) if d is not None]
            if not cand:
                continue
            r = run(cand, SCREEN_DT_S, record=False, cut_deep=True)
            for i, d in enumerate(cand):
                lo, hi = d.depth_range_m
                if not (r.stopped[i] and lo * 1.003 <= r.depth_m[i] <= hi * 0.997):
                    continue
                peak = float(r.peak_decel_mps2[i]) + G
                rms = noise_rms(d, peak)
                if rms is not None and len(got) < want:
                    got.append((d, rms, float(r.t_stop_s[i])))
            log.info("%s: %d of %d", cls, len(got), want)
        if len(got) < want:
            raise RuntimeError(f"could not fill {cls}")
        out += got
    return [out[i] for i in rng.permutation(len(out))]


def read_out(fine: Arr, drop: WaterDrop, noise_rms_mps2: float, dt_s: float
             ) -> tuple[Arr, Arr]:
    """(t_s, accel_mps2) as this sensor reads the fine-step signal: Butterworth order 2 started in
    the descent's steady state, decimation, white noise, bias, 16 bits over +-50 g."""
    sos = butter(2, drop.aa_fc_hz, btype="low", fs=1.0 / dt_s, output="sos")
    filt, _ = sosfilt(sos, fine, zi=sosfilt_zi(sos) * fine[0])
    d = round(1.0 / (drop.fs_hz * dt_s))
    idx = np.arange(0, fine.size, d)
    rng = np.random.default_rng(drop.seed + 7)
    x = filt[idx] + noise_rms_mps2 * rng.standard_normal(idx.size) + drop.bias_mps2
    lsb = 2 * FULL_SCALE_G * G0 / 65536
    code = np.clip(np.rint(x / lsb), -32768, 32767)
    return idx * dt_s, code * lsb


def probe_toml(drop: WaterDrop) -> str:
    return "\n".join(["# the true probe (water drop)", f"mass_kg = {drop.mass_kg:.6g}",
                      f"diameter_m = {drop.diameter_m:.6g}", f"cone_half_angle_deg = {drop.theta_deg:.6g}",
                      f"aftbody_length_m = {drop.aftbody_m:.6g}", f"friction_coefficient = {drop.mu:.6g}",
                      f"k0 = {drop.k0:.6g}", f"volume_m3 = {drop.volume_m3:.6g}",
                      f"drag_coefficient = {drop.drag_coefficient:.6g}"]) + "\n"


def write_drop(out: Path, ident: str, drop: WaterDrop, rms: float, column: NDArray[np.float32],
               t_stop: float, depth: float, dt_s: float) -> dict[str, Any]:
    """The drop's CSV, truth and probe file; its index entry."""
    d = round(1.0 / (drop.fs_hz * dt_s))
    offset = int(np.random.default_rng(drop.seed + 3).integers(0, d))
    n_pre = int(round(drop.descent_s * drop.fs_hz)) * d + offset
    n_pen = int(math.ceil(t_stop / dt_s))
    fine = np.concatenate([np.full(n_pre, drop.descent_reading_mps2),
                           column[:n_pen].astype(np.float64), np.full(int(drop.rest_s / dt_s), G)])
    t, a = read_out(fine, drop, rms, dt_s)
    (out / f"{ident}.csv").write_text(csv_text(t, a))
    (out / f"{ident}_probe.toml").write_text(probe_toml(drop))
    truth = {
        "id": ident, "medium": "water", "rho_w_kgm3": RHO_W, "added_mass_coefficient": C_A,
        "soil_class": drop.soil_class, "matrix_class": drop.soil_class, "gravity_mps2": G,
        "v0_mps": drop.v0_mps, "v_terminal_mps": drop.v_terminal_mps, "depth_m": depth,
        "t_contact_s": n_pre * dt_s, "t_stop_s": n_pre * dt_s + t_stop, "duration_s": t_stop,
        "rho0_kgm3": drop.rho0_kgm3, "rho_f_kgm3": drop.rho0_kgm3 / (1 - drop.beta),
        "beta": drop.beta, "sigma_c_pa": drop.sigma_c_pa, "s_u_pa": 0.5 * drop.sigma_c_pa,
        "phi_deg": drop.phi_deg, "grain": None, "layers": None,
        "probe": {"mass_kg": drop.mass_kg, "diameter_m": drop.diameter_m,
                  "cone_half_angle_deg": drop.theta_deg, "aftbody_length_m": drop.aftbody_m,
                  "friction_coefficient": drop.mu, "k0": drop.k0, "volume_m3": drop.volume_m3,
                  "drag_coefficient": drop.drag_coefficient},
        "sensor": {"fs_hz": drop.fs_hz, "aa_order": 2, "aa_fc_hz": drop.aa_fc_hz,
                   "noise_rms_mps2": rms, "bias_mps2": drop.bias_mps2,
                   "full_scale_mps2": FULL_SCALE_G * G0},
        "descent_reading_mps2": drop.descent_reading_mps2,
        "peak_decel_g": float(np.max(column[:n_pen + 1])) / G0, "spec": asdict(drop),
    }
    write_json(out / f"{ident}.json", truth)
    return {"id": ident, "subset": "water", "csv": f"{ident}.csv", "truth": f"{ident}.json",
            "probe": f"{ident}_probe.toml", "soil_class": drop.soil_class, "gravity_mps2": G,
            "oom_kind": None}


def main(argv: list[str] | None = None) -> int:
    p = set_parser("python -m validation.water", __doc__, "validation/water_set", DEFAULT_SEED)
    p.add_argument("--n", type=int, default=40, help="drops (default 40)")
    a = p.parse_args(argv)
    out = set_folder(a)
    t0 = time.monotonic()
    drops = draw(np.random.default_rng(a.seed), a.n)
    entries = []
    order = sorted(range(len(drops)), key=lambda i: drops[i][2])
    for k in range(0, len(order), 20):  # batches of similar duration
        idx = order[k:k + 20]
        t_max = max(drops[i][2] for i in idx) * 1.2 + 0.01
        r = run([drops[i][0] for i in idx], FINE_DT_S, record=True, t_max_s=t_max)
        assert r.specific_force is not None
        for j, i in enumerate(idx):
            if not r.stopped[j]:
                raise RuntimeError(f"drop {i} did not stop within {t_max:.3f} s")
            d, rms, _ = drops[i]
            entries.append(write_drop(out, f"w{i:02d}", d, rms, r.specific_force[:, j],
                                      float(r.t_stop_s[j]), float(r.depth_m[j]), FINE_DT_S))
        log.info("fine batch of %d done, %.0f s", len(idx), time.monotonic() - t0)
    entries.sort(key=lambda e: str(e["id"]))
    command = " ".join(["python -m validation.water", *(argv or sys.argv[1:])])
    write_json(out / "index.json", {"generator": "validation.water", "seed": a.seed, "command": command,
                                    "dt_s": FINE_DT_S, "seconds": round(time.monotonic() - t0, 1),
                                    "traces": entries})
    sys.stdout.write(f"wrote {len(entries)} water drops to {out} ({folder_mb(out):.1f} MB) in "
                     f"{time.monotonic() - t0:.0f} s\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
