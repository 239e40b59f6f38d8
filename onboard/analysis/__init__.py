"""From an impact's samples to a soil report (pure: numpy arrays and dataclasses only)."""
