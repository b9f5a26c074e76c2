"""Kinematics, objective, optimisers, identifiability and parameter files. No I/O to devices."""
