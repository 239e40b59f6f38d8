"""The onboard service: the MAVLink component that turns probe samples into soil reports."""
