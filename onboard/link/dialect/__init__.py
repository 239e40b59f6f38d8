"""The soilprobe MAVLink dialect: soilprobe.xml and the module generated from it."""
