"""Ground station: follow soilprobe payloads over MAVLink (``python -m groundstation``)."""
