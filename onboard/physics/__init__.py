"""The penetration model of model.md (reading ``paper``): pure functions on numpy arrays."""

from onboard.physics.force import Partition, force_basis, partition, resisting_force_n
from onboard.physics.forward import ForwardResult, Shares, simulate
from onboard.physics.geometry import Geometry, geometry
from onboard.physics.params import Probe, Soil

MODEL_VERSION = "paper-1"

__all__ = [
    "MODEL_VERSION", "ForwardResult", "Geometry", "Partition", "Probe", "Shares", "Soil",
    "force_basis", "geometry", "partition", "resisting_force_n", "simulate",
]
