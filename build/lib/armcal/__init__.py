"""armcal: acquisition and single-point cone calibration of 6-DOF articulated measuring arms."""

__version__ = "0.1.0"
