"""Simulated arm, simulated encoder devices and recorded data sets."""
