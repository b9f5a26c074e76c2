"""Acquisition: the capture state machine, session journal and headless runner."""
