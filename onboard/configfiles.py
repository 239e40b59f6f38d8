"""Probe and soil TOML files and signing-key files: the one place that reads them.

PROBE.toml keys: mass_kg, diameter_m, cone_half_angle_deg, aftbody_length_m, friction_coefficient, k0;
optional: friction_coefficient_uncertainty, k0_uncertainty, gain_uncertainty (relative 1 sd; defaults
0.2, 0.2, 0.01); sensor_delay_s (the sensor chain's group delay, s, from its datasheet: the contact
is then reported on the probe's clock; unstated, 0.75 of a sample is assumed); for water drops
volume_m3 (default: the solid cone and aftbody) and drag_coefficient (default 0.8).
SOIL.toml keys: rho0_kgm3, beta (or rho_f_kgm3), sigma_c_pa, phi_deg.
Every value must lie within its physical bounds (onboard.bounds).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from onboard.analysis.uncertainty import ConstantsUncertainty
from onboard.bounds import check
from onboard.errors import ConfigError
from onboard.physics.params import Probe, Soil

PROBE_KEYS = ("mass_kg", "diameter_m", "cone_half_angle_deg", "aftbody_length_m",
              "friction_coefficient", "k0")
#: optional probe-file keys for drops through water (onboard.physics.medium): the displaced volume
#: (m^3, default the solid cone and aftbody) and the axial drag coefficient (default 0.8)
WATER_KEYS = ("volume_m3", "drag_coefficient")
#: optional probe-file keys: relative 1-sd uncertainty of the constants the inversion takes as known
UNCERTAINTY_KEYS = {"friction_coefficient_uncertainty": "friction_rel", "k0_uncertainty": "k0_rel",
                    "gain_uncertainty": "gain_rel", "sensor_delay_s": "sensor_delay_s"}
SOIL_KEYS = ("rho0_kgm3", "beta", "rho_f_kgm3", "sigma_c_pa", "phi_deg")


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; ConfigError names the file on any problem."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except OSError as e:
        raise ConfigError(str(path), f"cannot read ({e.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ConfigError(str(path), f"not a valid TOML file ({e})") from None


def _numbers(d: dict[str, Any], allowed: tuple[str, ...], where: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, val in d.items():
        if key not in allowed:
            raise ConfigError(key, f"unknown key in {where} (allowed: {', '.join(allowed)})")
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            raise ConfigError(key, f"must be a finite number, got {val!r}")
        out[key] = float(val)
    return out


def probe_from_dict(d: dict[str, Any], where: str = "probe") -> Probe:
    v = _numbers(d, PROBE_KEYS + WATER_KEYS + tuple(UNCERTAINTY_KEYS), where)
    for key in UNCERTAINTY_KEYS:
        v.pop(key, None)
    for key in PROBE_KEYS:
        if key not in v:
            raise ConfigError(key, f"missing in {where}")
    return Probe(**v)


def soil_from_dict(d: dict[str, Any], where: str = "soil") -> Soil:
    v = _numbers(d, SOIL_KEYS, where)
    for key, val in v.items():
        check(key, val)  # a probe's bounds are checked by Probe itself
    for key in ("rho0_kgm3", "sigma_c_pa", "phi_deg"):
        if key not in v:
            raise ConfigError(key, f"missing in {where}")
    if ("beta" in v) == ("rho_f_kgm3" in v):
        raise ConfigError("beta", f"give exactly one of beta or rho_f_kgm3 in {where}")
    if "rho_f_kgm3" in v:
        return Soil.from_final_density(v["rho0_kgm3"], v["rho_f_kgm3"], v["sigma_c_pa"], v["phi_deg"])
    return Soil(v["rho0_kgm3"], v["beta"], v["sigma_c_pa"], v["phi_deg"])


def load_signing_key(path: str | Path, field: str = "key") -> bytes:
    """A MAVLink 2 signing key file: 32 raw bytes or 64 hex characters (whitespace ignored).
    ConfigError names ``field`` (the option or setting that gave the path); the key is never shown."""
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise ConfigError(field, f"cannot read {path} ({e.strerror})") from None
    if len(data) == 32:
        return data
    text = data.decode("ascii", "replace").strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    raise ConfigError(field, f"{path}: expected 32 raw bytes or 64 hex characters")


def load_probe(path: str | Path) -> Probe:
    return probe_from_dict(read_toml(path), where=str(path))


def uncertainty_from_dict(d: dict[str, Any], where: str = "probe") -> ConstantsUncertainty:
    """The probe file's optional uncertainty keys (the other keys are the probe's)."""
    v = _numbers({k: d[k] for k in UNCERTAINTY_KEYS if k in d}, tuple(UNCERTAINTY_KEYS), where)
    return ConstantsUncertainty(**{UNCERTAINTY_KEYS[k]: val for k, val in v.items()})


def load_probe_file(path: str | Path) -> tuple[Probe, ConstantsUncertainty]:
    """A probe file: the probe and the stated uncertainty of its constants (defaults where absent)."""
    d = read_toml(path)
    return probe_from_dict(d, where=str(path)), uncertainty_from_dict(d, where=str(path))


def load_soil(path: str | Path) -> Soil:
    return soil_from_dict(read_toml(path), where=str(path))
