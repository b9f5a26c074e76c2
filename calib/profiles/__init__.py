"""Packaged arm profiles (TOML)."""
