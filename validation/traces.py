"""A simulated drop as the sensor reads it: free fall, penetration, rest (or an out-of-model
ending), through the sensor chain, and the files of the committed set (CSV, truth JSON, probe TOML).
"""

from __future__ import annotations

import argparse
import gzip
import io
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from validation.distribution import DropSpec
from validation.sensor import SensorSpec, decimation, read_out

Arr = NDArray[np.float64]
FINE_DT_S = 2e-6


def rebound_tail(g_mps2: float, v_up_mps: float, pulse_s: float, rest_s: float, dt_s: float) -> Arr:
    """After the stop: the soil springs back (a half-sine push of impulse v_up per unit mass),
    the probe flies free (specific force 0) for 2 v_up / g, lands (a second half-sine taking v_up),
    then rests at g. Specific force, fine step."""
    n_p = max(int(round(pulse_s / dt_s)), 2)
    ph = np.sin(np.pi * (np.arange(n_p) + 0.5) / n_p)
    push = g_mps2 + ph * v_up_mps * np.pi / (2 * pulse_s)
    fly = np.zeros(int(round(2 * v_up_mps / g_mps2 / dt_s)))
    return np.concatenate([push, fly, push, np.full(int(round(rest_s / dt_s)), g_mps2)])


def fine_signal(spec: DropSpec, penetration: NDArray[np.float32], t_stop_s: float, offset: int,
                rest_s: float, tail: Arr | None = None, dt_s: float = FINE_DT_S) -> tuple[Arr, int]:
    """The whole fine-step specific force and the fine index of the contact. ``offset`` (0 to the
    decimation - 1) puts the contact between two samples."""
    d = decimation(dt_s, spec.fs_hz)
    n_ff = int(round(spec.free_fall_s * spec.fs_hz)) * d + offset
    n_pen = int(math.ceil(t_stop_s / dt_s))
    end = tail if tail is not None else np.full(int(round(rest_s / dt_s)), spec.gravity_mps2)
    sig = np.concatenate([np.zeros(n_ff), penetration[:n_pen].astype(np.float64), end])
    pad = (-sig.size) % d
    return np.concatenate([sig, np.full(pad, sig[-1])]), n_ff


def sensor_of(spec: DropSpec, noise_rms_mps2: float, gain: float = 1.0, bits: int = 16
              ) -> SensorSpec:
    return SensorSpec(spec.fs_hz, spec.aa_order, spec.aa_fc_hz, noise_rms_mps2, spec.bias_mps2,
                      spec.full_scale_mps2, gain, 0, bits)


def read(fine: Arr, sensor: SensorSpec, noise_seed: int, dt_s: float = FINE_DT_S
         ) -> tuple[Arr, Arr, bool]:
    return read_out(fine, dt_s, sensor, noise_seed)


def csv_text(t_s: Arr, a_mps2: Arr) -> str:
    """The project's trace CSV (header time_s,accel_mps2). Times are on the sample grid of 10 or
    20 kHz, so 5 decimals are exact; accelerations to 0.1 mm/s^2 (the LSB is >= 6 cm/s^2)."""
    buf = io.StringIO()
    buf.write("time_s,accel_mps2\n")
    np.savetxt(buf, np.column_stack([t_s, a_mps2]), fmt=("%.5f", "%.4f"), delimiter=",")
    return buf.getvalue()


def write_csv(path: Path, t_s: Arr, a_mps2: Arr) -> None:
    text = csv_text(t_s, a_mps2)
    if path.suffix == ".gz":
        with gzip.open(path, "wt", newline="") as f:  # mtime fixed: same bytes on every run
            f.write(text)
        _fix_gzip_mtime(path)
    else:
        path.write_text(text)


def _fix_gzip_mtime(path: Path) -> None:
    raw = bytearray(path.read_bytes())
    raw[4:8] = b"\0\0\0\0"  # the MTIME field of the gzip header
    path.write_bytes(bytes(raw))


def probe_toml(spec: DropSpec, mu: float | None = None, k0: float | None = None,
               comment: str = "", uncertainty: tuple[float, float, float] | None = None) -> str:
    """A probe file with the keys onboard reads (examples/probe_paper.toml); ``uncertainty``:
    the stated relative 1-sd uncertainty of mu, K0 and the gain (none: the keys left out)."""
    lines = [f"# {comment}"] if comment else []
    lines += [f"mass_kg = {spec.mass_kg:.6g}", f"diameter_m = {spec.diameter_m:.6g}",
              f"cone_half_angle_deg = {spec.theta_deg:.6g}",
              f"aftbody_length_m = {spec.aftbody_m:.6g}",
              f"friction_coefficient = {(spec.mu if mu is None else mu):.6g}",
              f"k0 = {(spec.k0 if k0 is None else k0):.6g}"]
    if uncertainty is not None:
        lines += [f"friction_coefficient_uncertainty = {uncertainty[0]:g}",
                  f"k0_uncertainty = {uncertainty[1]:g}", f"gain_uncertainty = {uncertainty[2]:g}"]
    return "\n".join(lines) + "\n"


def write_json(path: Path, obj: dict[str, Any]) -> None:
    path.write_text(json.dumps(obj, indent=1, sort_keys=True, allow_nan=False) + "\n")


def set_parser(prog: str, doc: str | None, default_out: str, default_seed: int,
               raw_description: bool = True) -> argparse.ArgumentParser:
    """A set generator's command line with what every generator takes: ``--out`` (the folder),
    ``--seed`` and ``-v``; the generator adds its own options."""
    p = argparse.ArgumentParser(prog=prog, description=doc, formatter_class=(
        argparse.RawDescriptionHelpFormatter if raw_description else argparse.HelpFormatter))
    p.add_argument("--out", default=default_out, help=f"output folder (default {default_out})")
    p.add_argument("--seed", type=int, default=default_seed)
    p.add_argument("-v", "--verbose", action="store_true")
    return p


def set_folder(args: argparse.Namespace) -> Path:
    """Logging as ``-v`` asks (INFO, else WARNING), and the output folder ``--out``, made."""
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(message)s")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def folder_mb(out: Path) -> float:
    """The size of the files in ``out`` (MB)."""
    return sum(f.stat().st_size for f in out.iterdir() if f.is_file()) / 1e6
